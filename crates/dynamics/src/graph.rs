//! Building the dynamics factor graph, planning it, and filling its values on every solve.

use crate::loops::{loop_value, LoopVars};
use crate::{DynamicsError, FactorRole, Known, LoopProblem, Ordering};
use fgdyn_elim::{self as elim, ElimError, FactorId, Graph, Plan, VarId};
use fgdyn_model::floating::{self, ROOT_NQ, ROOT_NV};
use fgdyn_model::Robot;
use fgdyn_spatial::{Mat6, OriginInertia, Pose, Twist, Vec3, Wrench};

/// The kind of a graph variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VarKind {
    /// Twist acceleration `V̇_i` of body `i` (6).
    TwistAccel,
    /// Wrench `F_i` through joint `i` (6).
    Wrench,
    /// Joint acceleration `q̈_j` (1).
    Qdd,
    /// Joint torque `τ_j` (1).
    Tau,
    /// Wrench `Floop[k]` transmitted by loop-closing joint `k` (6).
    LoopWrench,
    /// Acceleration `θ̈_k` of loop-closing joint `k` (1).
    LoopQdd,
    /// Torque `τ_k` of loop-closing joint `k` (1).
    LoopTau,
    /// `μ` (6): the multiplier of the floating base's equations in the minimum-norm contact
    /// wrenches of inverse dynamics with contacts (`λ_k = S_k Ad(T_{C_k,0}) μ`).
    ContactMultiplier,
}

impl VarKind {
    /// The prefix of the variable names: `Vdot`, `F`, `qdd`, `tau`, `Floop`, `qdd_loop`,
    /// `tau_loop`.
    pub fn prefix(self) -> &'static str {
        match self {
            VarKind::TwistAccel => "Vdot",
            VarKind::Wrench => "F",
            VarKind::Qdd => "qdd",
            VarKind::Tau => "tau",
            VarKind::LoopWrench => "Floop",
            VarKind::LoopQdd => "qdd_loop",
            VarKind::LoopTau => "tau_loop",
            VarKind::ContactMultiplier => "mu",
        }
    }
    /// Whether it belongs to a loop-closing joint.
    pub fn is_loop(self) -> bool {
        matches!(
            self,
            VarKind::LoopWrench | VarKind::LoopQdd | VarKind::LoopTau
        )
    }
}

/// The dynamics factor graph of eqs. (5)–(7) for one robot — a tree, or a mechanism with any
/// number of loop-closing joints ([`crate::loops`]) — and one choice of what is given at every
/// joint.
///
/// Variables are named after the paper with 1-based indices: `Vdot[i]`, `F[i]`, and for each
/// joint the unknown ones of `qdd[j]`, `tau[j]` (body `i` is moved by joint `j = i`); per loop
/// joint `Floop[k]` and the unknown ones of `qdd_loop[k]`, `tau_loop[k]`. Every factor knows
/// its equation ([`DynamicsGraph::factor_role`]).
#[derive(Clone, Debug)]
pub struct DynamicsGraph {
    pub(crate) robot: Robot,
    /// q̈ given ([`Known::Qdd`]) or not ([`Known::Tau`]) per tree joint: the vocabulary of tree
    /// problems, exact when [`DynamicsGraph::is_tree_problem`].
    pub(crate) known: Vec<Known>,
    /// What is given at every joint, tree and loop.
    pub(crate) problem: LoopProblem,
    pub(crate) graph: Graph,
    /// The kind and body/joint/loop index of every variable.
    pub(crate) var_kind: Vec<(VarKind, usize)>,
    pub(crate) twist_accel: Vec<VarId>,
    pub(crate) wrench: Vec<VarId>,
    /// `qdd[j]` where q̈_j is not given, `tau[j]` where τ_j is not given.
    pub(crate) qdd: Vec<Option<VarId>>,
    pub(crate) tau: Vec<Option<VarId>>,
    pub(crate) accel_factor: Vec<FactorId>,
    pub(crate) wrench_factor: Vec<FactorId>,
    pub(crate) torque_factor: Vec<FactorId>,
    /// Soft `τ = 0` factors of redundant actuation (minimum-norm torques).
    pub(crate) soft_tau: Vec<FactorId>,
    /// Minimum-norm contact wrenches (inverse dynamics with contacts): `μ` (with a floating
    /// base) and per world-fixed loop its factor `λ_k − S_k Ad(T_{C_k,0}) μ = 0` (or `λ_k = 0`).
    pub(crate) contact_min_norm: Option<ContactMinNorm>,
    /// The equation of every factor, by factor id.
    pub(crate) roles: Vec<FactorRole>,
    /// Per body: the loops whose Floop enters its wrench balance, with the block index and sign
    /// (+1 parent side, −1 child side).
    pub(crate) body_loops: Vec<Vec<(usize, usize, f64)>>,
    pub(crate) loops: Vec<LoopVars>,
    /// The floating base's variables and factor (`None` for a fixed base).
    pub(crate) base: Option<BaseVars>,
    pub(crate) mobility: i64,
}

/// `μ` (with a floating base) and the minimum-norm factor of every world-fixed loop (by loop
/// index) of inverse dynamics with contacts.
pub(crate) type ContactMinNorm = (Option<VarId>, Vec<(usize, FactorId)>);

/// A floating base in the graph: "link 0", a body with no parent joint. Its twist `V_0` is
/// given (`q̇_root`); `V̇_0` is unknown unless the root's q̈ is given, `F_0` (the wrench through
/// the root joint, `τ_root`) unknown unless the root's τ is given. Eq. (6) of the base:
/// `−F_0 + Σ_c Ad(T_{c,0})ᵀ F_c + G_0 V̇_0 = ad(V_0)ᵀ G_0 V_0 + G_0 [0; g_0] + F^ext_0`, known
/// terms moved to the right; its children's eq. (5) hold `−Ad(T_{c,0}) V̇_0` (on the right when
/// known). The permutation to Pinocchio's `[v; ω]`, `[f; m]` happens in
/// `fgdyn_model::floating`, when reading the input and writing the output.
#[derive(Clone, Debug)]
pub(crate) struct BaseVars {
    /// `Vdot[0]`, where the root's q̈ is not given.
    pub(crate) twist_accel: Option<VarId>,
    /// `F[0]`, where the root's τ is not given.
    pub(crate) wrench: Option<VarId>,
    /// Eq. (6) of the base.
    pub(crate) factor: FactorId,
}

/// What the fill of the base's factor needs.
#[derive(Clone, Debug)]
struct BaseFill {
    wrench_rhs: usize,
    qdd_known: bool,
    tau_known: bool,
    inertia: OriginInertia,
    /// Solution offsets of `V̇_0`, `F_0` where they are variables.
    solution: [Option<usize>; 2],
}

/// Offsets into the value arena, computed once per graph.
#[derive(Clone, Debug)]
struct Layout {
    /// Everything the fill of one joint reads, in one place.
    fill: Vec<FillJoint>,
    /// Solution offsets of V̇_i, F_i and the unknown joint variable of joint i (tree problems;
    /// the lane executor and the derivatives read it).
    solution: Vec<[usize; 3]>,
    /// Solution offsets of q̈_i and τ_i where they are variables (every problem).
    joint_solution: Vec<[Option<usize>; 2]>,
    /// The floating base, if any.
    base: Option<BaseFill>,
}

/// What the fill of joint/body `i` needs besides the state: offsets and constants.
#[derive(Clone, Debug)]
struct FillJoint {
    parent: Option<usize>,
    /// (−Ad block on V̇_p in (5), Adᵀ block on F_i in the parent's (6)), if there is a parent
    /// (the floating base with `V̇_0` unknown included).
    adjoint: Option<(usize, usize)>,
    /// The Adᵀ block on F_i in the floating base's (6) where `V̇_0` is given (no −Ad block).
    base_tr: Option<usize>,
    accel_rhs: usize,
    wrench_rhs: usize,
    torque_rhs: usize,
    qdd_known: bool,
    tau_known: bool,
    /// The screw axis A_i = [A_ω; A_v].
    axis_ang: Vec3,
    axis_lin: Vec3,
    inertia: OriginInertia,
}

/// One symbolic elimination of a [`DynamicsGraph`]: reuse it for any number of solves.
#[derive(Clone, Debug)]
pub struct DynamicsPlan {
    /// Unique per [`DynamicsGraph::plan`] call (clones share it): workspaces carry it.
    pub(crate) id: u64,
    graph: DynamicsGraph,
    ordering_name: String,
    plan: Plan,
    layout: Layout,
}

/// Per-call buffers of a [`DynamicsPlan`]: make one with [`DynamicsPlan::new_workspace`] and
/// reuse it; [`DynamicsPlan::solve_into`] then allocates nothing.
#[derive(Clone, Debug)]
pub struct Workspace {
    /// The [`DynamicsPlan::id`] it was made for.
    plan_id: u64,
    values: Vec<f64>,
    elim: elim::Workspace,
    solution: Vec<f64>,
    /// Gravity in each body's frame.
    gravity_body: Vec<Vec3>,
    /// World poses of the bodies (graphs with loops only; empty otherwise).
    world_T_body: Vec<Pose>,
}

/// The known quantities of one solve.
#[derive(Clone, Copy, Debug)]
pub struct Input<'a> {
    /// Joint positions.
    pub q: &'a [f64],
    /// Joint velocities.
    pub qd: &'a [f64],
    /// Joint accelerations; read where q̈ is known.
    pub qdd: &'a [f64],
    /// Joint torques; read where τ is known.
    pub tau: &'a [f64],
    /// Gravity in the world frame.
    pub gravity: Vec3,
    /// Twist acceleration of the base `V̇_0` in the world (root) frame.
    pub base_accel: Twist,
    /// External wrench on every body, in its frame (see `Robot::external_wrench_on_body`).
    pub ext: Option<&'a [Wrench]>,
}

impl Workspace {
    /// The factor values of the last solve (the arena of [`fgdyn_elim::Graph::new_values`]),
    /// e.g. to export the linear system to another solver.
    pub fn values(&self) -> &[f64] {
        &self.values
    }
    /// The flat solution of the last solve (see [`fgdyn_elim::Graph::var_offset`]).
    pub fn solution(&self) -> &[f64] {
        &self.solution
    }
}

impl<'a> Input<'a> {
    /// Gravity (0, 0, −9.81), a fixed base, no external wrenches.
    pub fn new(q: &'a [f64], qd: &'a [f64], qdd: &'a [f64], tau: &'a [f64]) -> Self {
        Input {
            q,
            qd,
            qdd,
            tau,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            base_accel: Twist::zeros(),
            ext: None,
        }
    }
}

fn elim_err(graph: &DynamicsGraph, what: &str, e: ElimError) -> DynamicsError {
    let vars: Vec<String> = match &e {
        ElimError::RankDeficient { variables }
        | ElimError::Inconsistent { variables, .. }
        | ElimError::Underdetermined { variables, .. }
        | ElimError::NonFinite { variables } => variables.clone(),
        _ => Vec::new(),
    };
    let mut context = format!("{what} of robot \"{}\"", graph.robot.name);
    if !vars.is_empty() {
        let described: Vec<String> = vars.iter().map(|v| graph.describe_var(v)).collect();
        context.push_str(&format!(" (involving {})", described.join(", ")));
    }
    if matches!(e, ElimError::RankDeficient { .. }) {
        context.push_str(&graph.loop_hint());
    }
    DynamicsError::Elim { context, source: e }
}

/// Writes `[a; b]` into `dst[off..off + 6]`.
#[inline(always)]
fn put_pair(dst: &mut [f64], off: usize, a: &Vec3, b: &Vec3) {
    let dst: &mut [f64; 6] = (&mut dst[off..off + 6]).try_into().expect("6 entries");
    *dst = [a.x, a.y, a.z, b.x, b.y, b.z];
}

/// Reads a 6-vector from `src[..6]`.
#[inline(always)]
fn get_vec6(src: &[f64]) -> Twist {
    let s: &[f64; 6] = (&src[..6]).try_into().expect("6 entries");
    Twist::new(s[0], s[1], s[2], s[3], s[4], s[5])
}

/// Writes the blocks of `Ad = Ad(T_{i,p})`, `T_{i,p} = parent_T_body⁻¹ = (Rᵀ, −Rᵀ p)`:
/// `−Ad` at `neg_off` and `Adᵀ` at `tr_off` (6×6, column-major), from `R` and `p` without
/// forming the inverse or the 6×6 matrix. `Ad = [Rᵀ 0; L Rᵀ]` with `L = ([p] R)ᵀ`, i.e. row `r`
/// of `L` is `u_r = p × R e_r`. The zero blocks (upper right of `Ad`, lower left of `Adᵀ`) are
/// not written: they hold the zeros of [`Graph::new_values`] and nothing else writes there.
#[inline(always)]
fn put_adjoint_pair(values: &mut [f64], neg_off: usize, tr_off: usize, parent_T_body: &Pose) {
    let u = adjoint_u(parent_T_body);
    let r = &parent_T_body.rot;
    let neg: &mut [f64; 36] = (&mut values[neg_off..neg_off + 36])
        .try_into()
        .expect("6×6 block");
    for c in 0..3 {
        for k in 0..3 {
            // column c: rows 0..3 = −(Rᵀ) e_c = −(row c of R), rows 3..6 = −L e_c.
            neg[k + 6 * c] = -r[(c, k)];
            neg[3 + k + 6 * c] = -u[k][c];
            // column 3 + c: rows 3..6 = −(row c of R).
            neg[3 + k + 6 * (3 + c)] = -r[(c, k)];
        }
    }
    put_adjoint_tr(values, tr_off, r, &u);
}

/// Rows `u_r = p × R e_r` of `L` (see [`put_adjoint_pair`]).
#[inline(always)]
fn adjoint_u(parent_T_body: &Pose) -> [Vec3; 3] {
    let (r, p) = (&parent_T_body.rot, &parent_T_body.trans);
    let col = |c: usize| Vec3::new(r[(0, c)], r[(1, c)], r[(2, c)]);
    [p.cross(&col(0)), p.cross(&col(1)), p.cross(&col(2))]
}

/// The `Adᵀ` block of [`put_adjoint_pair`] alone.
#[inline(always)]
fn put_adjoint_tr(values: &mut [f64], tr_off: usize, r: &fgdyn_spatial::Mat3, u: &[Vec3; 3]) {
    let tr: &mut [f64; 36] = (&mut values[tr_off..tr_off + 36])
        .try_into()
        .expect("6×6 block");
    for c in 0..3 {
        for k in 0..3 {
            // Adᵀ column c: rows 0..3 = R e_c; column 3 + c: rows 0..3 = u_c, rows 3..6 = R e_c.
            tr[k + 6 * c] = r[(k, c)];
            tr[k + 6 * (3 + c)] = u[c][k];
            tr[3 + k + 6 * (3 + c)] = r[(k, c)];
        }
    }
}

/// The bias of eq. (6): `ad(V)ᵀ G V + G [0; g]` as (moment, force), with `G V = (m_o, f) =
/// [I_o ω + h × v; m v − h × ω]`, `ad(V)ᵀ (m_o, f) = [−ω × m_o − v × f; −ω × f]` and
/// `G [0; g] = [h × g; m g]`.
#[inline(always)]
fn wrench_bias(gi: &OriginInertia, w: &Vec3, v: &Vec3, gravity: &Vec3) -> (Vec3, Vec3) {
    let mo = gi.io * w + gi.h.cross(v);
    let fl = v * gi.mass - gi.h.cross(w);
    (
        gi.h.cross(gravity) - w.cross(&mo) - v.cross(&fl),
        gravity * gi.mass - w.cross(&fl),
    )
}

/// Writes `m` column-major into `dst` (a 6×6 block), scaled by `s`.
#[inline]
pub(crate) fn put6(dst: &mut [f64], m: &Mat6, s: f64) {
    for (d, x) in dst[..36].iter_mut().zip(m.as_slice()) {
        *d = s * x;
    }
}

/// A new plan id (unique per process): workspaces carry their plan's id.
pub(crate) fn next_plan_id() -> u64 {
    static NEXT_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    NEXT_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

impl DynamicsGraph {
    /// The robot (for a mechanism with loops: its spanning tree and loop joints).
    pub fn robot(&self) -> &Robot {
        &self.robot
    }
    /// Which quantity is known at each tree joint, in the vocabulary of tree problems (q̈ given:
    /// [`Known::Qdd`]); exact when [`DynamicsGraph::is_tree_problem`], see
    /// [`DynamicsGraph::problem`] for every joint's choice.
    pub fn known(&self) -> &[Known] {
        &self.known
    }
    /// What is given at every joint, tree and loop.
    pub fn problem(&self) -> &LoopProblem {
        &self.problem
    }
    /// The underlying generic factor graph.
    pub fn graph(&self) -> &Graph {
        &self.graph
    }
    /// `V̇_i` of every body.
    pub fn twist_accel_vars(&self) -> &[VarId] {
        &self.twist_accel
    }
    /// `F_i` of every body.
    pub fn wrench_vars(&self) -> &[VarId] {
        &self.wrench
    }
    /// The unknown `qdd[j]` and `tau[j]` of joint `j` (`None` where the value is given).
    pub fn joint_unknowns(&self, j: usize) -> (Option<VarId>, Option<VarId>) {
        (self.qdd[j], self.tau[j])
    }
    /// Factors (5), (6), (7) of body/joint `i`.
    pub fn factors_of(&self, i: usize) -> [FactorId; 3] {
        [
            self.accel_factor[i],
            self.wrench_factor[i],
            self.torque_factor[i],
        ]
    }
    /// The equation factor `f` stands for.
    pub fn factor_role(&self, f: FactorId) -> FactorRole {
        self.roles[f.0]
    }

    /// The elimination order `ordering` gives on this graph.
    pub fn ordering(&self, ordering: &Ordering) -> Result<elim::Ordering, DynamicsError> {
        crate::orderings::order(self, ordering)
    }

    /// Symbolic elimination under `ordering`: the plan for any number of numeric solves.
    /// `ordering` is an [`Ordering`] or a generic [`fgdyn_elim::OrderingMethod`].
    pub fn plan<O: crate::orderings::ToOrdering + ?Sized>(
        &self,
        ordering: &O,
    ) -> Result<DynamicsPlan, DynamicsError> {
        let ordering = ordering.to_ordering();
        let order = self.ordering(&ordering)?;
        self.plan_order(&order, ordering.name())
    }

    /// Symbolic elimination under an explicit variable order, named `name` in reports.
    pub fn plan_order(
        &self,
        order: &elim::Ordering,
        name: &str,
    ) -> Result<DynamicsPlan, DynamicsError> {
        let plan = Plan::with_options(&self.graph, order, self.plan_options(name))
            .map_err(|e| elim_err(self, &format!("planning ordering {name}"), e))?;
        Ok(DynamicsPlan {
            id: next_plan_id(),
            layout: self.layout(),
            graph: self.clone(),
            ordering_name: name.to_string(),
            plan,
        })
    }

    /// Dense-LU pivots everywhere, except for a floating base under a generic or custom
    /// ordering: there a gathered square factor is often the wrench balance of a light link
    /// (its `G_i` block ill-conditioned against the other rows), and the structural LU pivot
    /// lost up to 1e-8 relative against Pinocchio on Solo-12 (`nd`); Householder QR of the
    /// stacked rows keeps 2e-10. The named orderings pivot on identities and articulated
    /// inertias and keep LU (and the compiled executor).
    /// Rigid contacts (world-fixed loops) always take QR: with LU the named orderings lost up
    /// to 5e-9 relative on Solo-12's four feet.
    fn plan_options(&self, ordering_name: &str) -> elim::PlanOptions {
        let named = ["rnea", "crba", "aba"].contains(&ordering_name);
        let contacts = self.loops.iter().any(|l| l.spec.is_world_fixed());
        elim::PlanOptions {
            dense_lu: (self.base.is_none() || named) && !contacts,
            ..Default::default()
        }
    }

    fn layout(&self) -> Layout {
        let g = &self.graph;
        let n = self.robot.dof();
        let mut wrench_child_block = vec![None; n];
        for i in 0..n {
            for (k, &c) in self.robot.bodies[i].children.iter().enumerate() {
                wrench_child_block[c] = Some(g.block_range(self.wrench_factor[i], 1 + k).start);
            }
        }
        // The floating base's children: their F_c blocks follow F_0's (if unknown).
        if let Some(b) = &self.base {
            let first = usize::from(b.wrench.is_some());
            for (k, &c) in self.robot.base_children.iter().enumerate() {
                wrench_child_block[c] = Some(g.block_range(b.factor, first + k).start);
            }
        }
        let base_accel_unknown = self.base.as_ref().is_some_and(|b| b.twist_accel.is_some());
        let fill = (0..n)
            .map(|i| {
                let joint = &self.robot.joints[i];
                let a = &joint.screw_axis;
                let has_parent_block = joint.parent.is_some() || base_accel_unknown;
                FillJoint {
                    parent: joint.parent,
                    adjoint: has_parent_block.then(|| {
                        (
                            g.block_range(self.accel_factor[i], 1).start,
                            wrench_child_block[i].expect("a child block in the parent"),
                        )
                    }),
                    base_tr: wrench_child_block[i].filter(|_| !has_parent_block),
                    accel_rhs: g.rhs_range(self.accel_factor[i]).start,
                    wrench_rhs: g.rhs_range(self.wrench_factor[i]).start,
                    torque_rhs: g.rhs_range(self.torque_factor[i]).start,
                    qdd_known: self.problem.joints[i].qdd_known(),
                    tau_known: self.problem.joints[i].tau_known(),
                    axis_ang: Vec3::new(a[0], a[1], a[2]),
                    axis_lin: Vec3::new(a[3], a[4], a[5]),
                    inertia: OriginInertia::from_inertia(&self.robot.bodies[i].inertia),
                }
            })
            .collect();
        let offset = |v: Option<VarId>| v.map(|v| g.var_offset(v));
        Layout {
            fill,
            solution: (0..n)
                .map(|i| {
                    let x = self.qdd[i].or(self.tau[i]);
                    [
                        g.var_offset(self.twist_accel[i]),
                        g.var_offset(self.wrench[i]),
                        x.map_or(0, |x| g.var_offset(x)),
                    ]
                })
                .collect(),
            joint_solution: (0..n)
                .map(|i| [offset(self.qdd[i]), offset(self.tau[i])])
                .collect(),
            base: self.base.as_ref().map(|b| BaseFill {
                wrench_rhs: g.rhs_range(b.factor).start,
                qdd_known: b.twist_accel.is_none(),
                tau_known: b.wrench.is_none(),
                inertia: OriginInertia::from_inertia(&self.base_inertia()),
                solution: [offset(b.twist_accel), offset(b.wrench)],
            }),
        }
    }

    /// The floating base's inertia `G_0` in the base frame (zero for a fixed base).
    fn base_inertia(&self) -> fgdyn_spatial::Inertia {
        (self.robot.floating_base.as_ref())
            .map_or_else(fgdyn_spatial::Inertia::zero, |f| f.body.inertia)
    }

    /// Writes the constant blocks (screw axes, inertias) into `values` (identities are
    /// implicit in the block kinds).
    fn write_constants(&self, values: &mut [f64]) {
        let robot = &self.robot;
        for i in 0..robot.dof() {
            let axis = robot.joints[i].screw_axis;
            if self.qdd[i].is_some() {
                // −A_i on q̈_i in (5); the block is the last one of the accel factor.
                let k = self.graph.factor_blocks(self.accel_factor[i]).count() - 1;
                let r = self.graph.block_range(self.accel_factor[i], k);
                for (d, a) in values[r].iter_mut().zip(axis.iter()) {
                    *d = -a;
                }
            }
            // G_i on V̇_i in (6): the last block of the wrench factor.
            let k = 1 + robot.bodies[i].children.len() + self.body_loops[i].len();
            let r = self.graph.block_range(self.wrench_factor[i], k);
            put6(&mut values[r], &robot.bodies[i].inertia.matrix(), 1.0);
            // A_iᵀ on F_i in (7): a 1×6 row, column-major = the 6 entries.
            let r = self.graph.block_range(self.torque_factor[i], 0);
            values[r].copy_from_slice(axis.as_slice());
        }
        // G_0 on V̇_0 in the base's (6): its last block.
        if let Some(BaseVars {
            twist_accel: Some(_),
            factor,
            ..
        }) = self.base
        {
            let k = self.graph.factor_blocks(factor).count() - 1;
            let r = self.graph.block_range(factor, k);
            put6(&mut values[r], &self.base_inertia().matrix(), 1.0);
        }
    }

    /// The problem's name: inverse, forward or hybrid dynamics (of a closed-loop mechanism if
    /// there are loops).
    pub fn problem_name(&self) -> &'static str {
        let root = self.base.as_ref().map(|_| &self.problem.root);
        let joints: Vec<_> = root.into_iter().chain(&self.problem.joints).collect();
        let loops = !self.loops.is_empty();
        if joints.iter().all(|j| j.qdd_known()) {
            if loops {
                "closed-loop inverse dynamics"
            } else {
                "inverse dynamics"
            }
        } else if joints.iter().all(|j| j.tau_known()) {
            if loops {
                "closed-loop forward dynamics"
            } else {
                "forward dynamics"
            }
        } else if loops {
            "closed-loop hybrid dynamics"
        } else {
            "hybrid dynamics"
        }
    }
}

impl DynamicsGraph {
    /// Checks the lengths and finiteness of one state's inputs; gives `world_T_base` (the
    /// identity for a fixed base).
    pub(crate) fn check_input(&self, input: &Input) -> Result<Pose, DynamicsError> {
        let g = self;
        let robot = &g.robot;
        let (n, nl) = (robot.dof(), g.loops.len());
        // Fast path for the valid case (no early exit, so the test vectorises).
        let finite = |v: &[f64]| v.iter().fold(true, |ok, x| ok & x.is_finite());
        // Entries of the root joint in q̇, q̈, τ (6 with a floating base).
        let ov = if g.base.is_some() { ROOT_NV } else { 0 };
        let world_T_base = if ov == 0 {
            for (what, v) in [("q", input.q), ("qd", input.qd)] {
                if v.len() != n || !finite(v) {
                    robot.check_vector(what, v)?;
                }
            }
            Pose::identity()
        } else {
            let (world_T_base, _) = robot.split_q(input.q)?;
            if input.qd.len() != n + ov {
                return Err(DynamicsError::Length {
                    what: "qd",
                    got: input.qd.len(),
                    expected: n + ov,
                });
            }
            if !finite(input.qd) {
                let j = input.qd.iter().position(|x| !x.is_finite()).unwrap_or(0);
                return Err(fgdyn_model::QueryError::NotFinite {
                    what: format!("qd[{j}] ({})", g.layout_name(j)),
                    value: input.qd[j],
                }
                .into());
            }
            if input.base_accel != Twist::zeros() {
                return Err(DynamicsError::Unsupported(format!(
                    "robot \"{}\": a base acceleration V̇_0 with a floating base (give the \
                     root joint's q̈ instead)",
                    robot.name
                )));
            }
            world_T_base
        };
        let joints = &g.problem.joints;
        for (what, v, given) in [
            (
                "qdd",
                input.qdd,
                crate::TreeJoint::qdd_known as fn(_) -> bool,
            ),
            ("tau", input.tau, crate::TreeJoint::tau_known),
        ] {
            // The root joint's entries, the tree joints, optionally followed by the loop joints.
            if v.len() != n + ov && (nl == 0 || v.len() != n + nl) {
                return Err(DynamicsError::Length {
                    what,
                    got: v.len(),
                    expected: n + ov + nl,
                });
            }
            let root = std::iter::repeat_n(&g.problem.root, ov);
            let modes = root.chain(joints).chain(&g.problem.loops);
            for (j, (x, mode)) in v.iter().zip(modes).enumerate() {
                if given(*mode) && !x.is_finite() {
                    return Err(fgdyn_model::QueryError::NotFinite {
                        what: format!("{what}[{j}] ({})", g.layout_name(j)),
                        value: *x,
                    }
                    .into());
                }
            }
        }
        if let Some(e) = input.ext {
            let expected = n + usize::from(ov > 0);
            if e.len() != expected {
                return Err(DynamicsError::Length {
                    what: "external wrenches",
                    got: e.len(),
                    expected,
                });
            }
        }
        Ok(world_T_base)
    }

    /// The joint of entry `j` of `q̇`, `q̈`, `τ` (the root joint's 6 with a floating base,
    /// then the tree joints, then the loop joints).
    pub(crate) fn layout_name(&self, j: usize) -> &str {
        let ov = if self.base.is_some() { ROOT_NV } else { 0 };
        let n = self.robot.dof();
        match (j.checked_sub(ov), &self.robot.floating_base) {
            (None, Some(f)) => &f.joint_name,
            (Some(k), _) if k < n => &self.robot.joints[k].name,
            (Some(k), _) => self.loops.get(k - n).map_or("?", |l| &l.spec.name),
            (None, None) => "?",
        }
    }

    /// Kinematics (eq. 4) and the numeric values of (5)–(7) for one state (inputs checked),
    /// then the loop factors if there are loops.
    #[inline(always)]
    fn fill(
        &self,
        lay: &Layout,
        (values, body_gravity, world_T_body): (&mut [f64], &mut [Vec3], &mut [Pose]),
        input: &Input,
        world_T_base: &Pose,
        out: &mut Output,
    ) {
        let g = self;
        let robot = &g.robot;
        let ext = input.ext;
        let loops = !g.loops.is_empty();
        // The root: a fixed base (V_0 = 0, V̇_0 = input.base_accel, gravity in the world frame),
        // or the floating base (V_0 = q̇_root, g_0 = R_0ᵀ g, V̇_0 = q̈_root where it is given).
        let (oq, ov) = if lay.base.is_some() {
            (ROOT_NQ, ROOT_NV)
        } else {
            (0, 0)
        };
        let (base_twist, base_gravity, base_accel) = match &lay.base {
            None => (Twist::zeros(), input.gravity, input.base_accel),
            Some(b) => (
                floating::twist_from_v(&input.qd[..ROOT_NV]),
                world_T_base.rot.tr_mul(&input.gravity),
                match b.qdd_known {
                    true => floating::twist_from_v(&input.qdd[..ROOT_NV]),
                    false => Twist::zeros(),
                },
            ),
        };
        let base_w = Vec3::new(base_twist[0], base_twist[1], base_twist[2]);
        let base_v = Vec3::new(base_twist[3], base_twist[4], base_twist[5]);
        let (q_in, qd_in) = (&input.q[oq..], &input.qd[ov..]);
        let (qdd_in, tau_in) = (&input.qdd[ov..], &input.tau[ov..]);
        for (i, f) in lay.fill.iter().enumerate() {
            // parent_T_body = (R, p); body_T_parent = (Rᵀ, −Rᵀ p) is never formed.
            let parent_T_body = robot.joint_transform(i, q_in[i]);
            let (r, p) = (&parent_T_body.rot, &parent_T_body.trans);
            // (4): V_i = Ad(T_{i,p}) V_p + A_i q̇_i, i.e. ω = Rᵀ ω_p + A_ω q̇,
            // v = Rᵀ (v_p − p × ω_p) + A_v q̇; gravity in the body frame g_i = Rᵀ g_p.
            let (qd, (aw, av)) = (qd_in[i], (&f.axis_ang, &f.axis_lin));
            let (jw, jv) = (aw * qd, av * qd);
            let (w, v, gravity_body) = match f.parent {
                None => (
                    r.tr_mul(&base_w) + jw,
                    r.tr_mul(&(base_v - p.cross(&base_w))) + jv,
                    r.tr_mul(&base_gravity),
                ),
                Some(pi) => {
                    let tp = &out.twist[pi];
                    let wp = Vec3::new(tp[0], tp[1], tp[2]);
                    let vp = Vec3::new(tp[3], tp[4], tp[5]);
                    (
                        r.tr_mul(&wp) + jw,
                        r.tr_mul(&(vp - p.cross(&wp))) + jv,
                        r.tr_mul(&body_gravity[pi]),
                    )
                }
            };
            out.twist[i] = Twist::new(w.x, w.y, w.z, v.x, v.y, v.z);
            body_gravity[i] = gravity_body;
            if loops {
                world_T_body[i] = match f.parent {
                    None => world_T_base.compose(&parent_T_body),
                    Some(pi) => world_T_body[pi].compose(&parent_T_body),
                };
            }
            // (5) rhs: ad(V_i) A_i q̇_i = [ω × jω; v × jω + ω × jv] (+ A_i q̈_i if known,
            // + Ad V̇_0 at the root).
            let mut rhs_w = w.cross(&jw);
            let mut rhs_v = v.cross(&jw) + w.cross(&jv);
            if f.qdd_known {
                let qdd = qdd_in[i];
                rhs_w += aw * qdd;
                rhs_v += av * qdd;
            }
            match f.adjoint {
                // −Ad(T_{i,p}) on V̇_p in (5), Ad(T_{i,p})ᵀ on F_i in the parent's (6).
                Some((off, child_off)) => put_adjoint_pair(values, off, child_off, &parent_T_body),
                None => {
                    if let Some(tr) = f.base_tr {
                        put_adjoint_tr(values, tr, r, &adjoint_u(&parent_T_body));
                    }
                    let a = parent_T_body.inv_act_twist(&base_accel);
                    rhs_w += Vec3::new(a[0], a[1], a[2]);
                    rhs_v += Vec3::new(a[3], a[4], a[5]);
                }
            }
            put_pair(values, f.accel_rhs, &rhs_w, &rhs_v);
            // (6) rhs: ad(V_i)ᵀ G_i V_i + G_i [0; g_i] + F^ext_i (see `wrench_bias`).
            let (mut rhs_w, mut rhs_v) = wrench_bias(&f.inertia, &w, &v, &gravity_body);
            if let Some(e) = ext {
                rhs_w += Vec3::new(e[i][0], e[i][1], e[i][2]);
                rhs_v += Vec3::new(e[i][3], e[i][4], e[i][5]);
            }
            put_pair(values, f.wrench_rhs, &rhs_w, &rhs_v);
            // (7) rhs: τ_j if known, else 0.
            values[f.torque_rhs] = if f.tau_known { tau_in[i] } else { 0.0 };
        }
        if let Some(b) = &lay.base {
            // (6) of the floating base: ad(V_0)ᵀ G_0 V_0 + G_0 [0; g_0] + F^ext_0, + F_0 where
            // τ_root is given, − G_0 V̇_0 where q̈_root is given.
            let gi = &b.inertia;
            let (mut rhs_w, mut rhs_v) = wrench_bias(gi, &base_w, &base_v, &base_gravity);
            if let Some(e) = ext {
                let e = &e[robot.dof()];
                rhs_w += Vec3::new(e[0], e[1], e[2]);
                rhs_v += Vec3::new(e[3], e[4], e[5]);
            }
            if b.tau_known {
                let f = floating::wrench_from_tau(&input.tau[..ROOT_NV]);
                rhs_w += Vec3::new(f[0], f[1], f[2]);
                rhs_v += Vec3::new(f[3], f[4], f[5]);
            }
            if b.qdd_known {
                let a = &base_accel;
                let (aw, av) = (Vec3::new(a[0], a[1], a[2]), Vec3::new(a[3], a[4], a[5]));
                rhs_w -= gi.io * aw + gi.h.cross(&av);
                rhs_v -= av * gi.mass - gi.h.cross(&aw);
            }
            put_pair(values, b.wrench_rhs, &rhs_w, &rhs_v);
        }
        if loops {
            g.fill_loops(input, values, (world_T_base, world_T_body), out);
        }
    }

    /// The numeric factor values of one state (layout of [`DynamicsGraph::graph`]), with the
    /// kinematic part of the output (twists; for loops `θ_k`, `θ̇_k`, loop frames) — the linear
    /// system [`DynamicsPlan::solve`] eliminates, for inspection or for solving it by other
    /// means (e.g. `Graph::dense`).
    pub fn values(&self, input: &Input) -> Result<(Vec<f64>, Output), DynamicsError> {
        let world_T_base = self.check_input(input)?;
        let n = self.robot.dof();
        let mut values = self.graph.new_values();
        self.write_constants(&mut values);
        let (mut gravity_body, mut world_T_body) =
            (vec![Vec3::zeros(); n], vec![Pose::identity(); n]);
        let mut out = self.new_output();
        let bufs = (
            &mut values[..],
            &mut gravity_body[..],
            &mut world_T_body[..],
        );
        self.fill(&self.layout(), bufs, input, &world_T_base, &mut out);
        Ok((values, out))
    }

    /// An output of the right shape: `q̈`, `τ` of [`Robot::nv`] entries (the root joint's
    /// first with a floating base), the body vectors one per tree body, the loop vectors one
    /// per loop joint.
    pub(crate) fn new_output(&self) -> Output {
        let mut out = Output::default();
        self.shape_output(&mut out);
        out
    }

    /// Shapes `out` as [`DynamicsGraph::new_output`] (allocating only if the shape changes).
    pub(crate) fn shape_output(&self, out: &mut Output) {
        out.reshape_loops(self.robot.dof(), self.loops.len());
        let nv = self.robot.nv();
        out.qdd.resize(nv, 0.0);
        out.tau.resize(nv, 0.0);
    }
}

impl DynamicsPlan {
    /// The graph this plan eliminates.
    pub fn dynamics_graph(&self) -> &DynamicsGraph {
        &self.graph
    }
    /// The generic elimination plan (Bayes net, Bayes tree, fill-in, flops, steps).
    pub fn plan(&self) -> &Plan {
        &self.plan
    }
    /// The name of the ordering.
    pub fn ordering_name(&self) -> &str {
        &self.ordering_name
    }

    /// Buffers for [`DynamicsPlan::solve_into`], with the constant blocks (screw axes,
    /// inertias, identities) written once.
    pub fn new_workspace(&self) -> Workspace {
        let g = &self.graph;
        let n = g.robot.dof();
        let mut values = g.graph.new_values();
        g.write_constants(&mut values);
        let poses = if g.loops.is_empty() { 0 } else { n };
        Workspace {
            plan_id: self.id,
            values,
            elim: self.plan.new_workspace(),
            solution: vec![0.0; g.graph.solution_len()],
            gravity_body: vec![Vec3::zeros(); n],
            world_T_body: vec![Pose::identity(); poses],
        }
    }

    /// An output of the right shape for [`DynamicsPlan::solve_into`] (joints and loops).
    pub fn new_output(&self) -> Output {
        self.graph.new_output()
    }

    /// Solves one state: fills the factor values from (q, q̇, known q̈/τ, gravity, V̇_0,
    /// external wrenches; for loops `θ_k`, `θ̇_k` from the tree state), eliminates by the plan
    /// and back-substitutes. `input.qdd` is read where q̈ is given, `input.tau` where τ is given;
    /// with loops both may also hold the loop joints' values after the tree joints' (else 0).
    /// Allocates nothing when `ws` and `out` come from [`DynamicsPlan::new_workspace`] and
    /// [`DynamicsPlan::new_output`] (a wrongly shaped `out` is resized).
    pub fn solve_into(
        &self,
        ws: &mut Workspace,
        input: &Input,
        out: &mut Output,
    ) -> Result<(), DynamicsError> {
        self.check_and_fill(ws, input, out)?;
        let g = &self.graph;
        let robot = &g.robot;
        self.plan
            .solve_into(&ws.values, &mut ws.elim, &mut ws.solution)
            .map_err(|e| {
                let what = format!("{} (ordering {})", g.problem_name(), self.ordering_name);
                elim_err(g, &what, e)
            })?;
        // Read the solution back.
        let sol = &ws.solution;
        let ov = if g.base.is_some() { ROOT_NV } else { 0 };
        let joints = self.layout.solution.iter().zip(&self.layout.joint_solution);
        for (i, (&[va, f, _], &[qdd, tau])) in joints.enumerate() {
            out.twist_accel[i] = get_vec6(&sol[va..]);
            out.wrench[i] = get_vec6(&sol[f..]);
            out.qdd[ov + i] = qdd.map_or(input.qdd[ov + i], |o| sol[o]);
            out.tau[ov + i] = tau.map_or(input.tau[ov + i], |o| sol[o]);
        }
        // The floating base: q̈_root = [v̇; ω̇] of V̇_0, τ_root = [f; m] of F_0 (Pinocchio's order).
        if let Some(b) = &self.layout.base {
            let [accel, wrench] = b.solution;
            let (qdd, tau) = (&mut out.qdd[..ROOT_NV], &mut out.tau[..ROOT_NV]);
            match accel {
                Some(o) => qdd.copy_from_slice(&floating::v_from_twist(&get_vec6(&sol[o..]))),
                None => qdd.copy_from_slice(&input.qdd[..ROOT_NV]),
            }
            match wrench {
                Some(o) => tau.copy_from_slice(&floating::tau_from_wrench(&get_vec6(&sol[o..]))),
                None => tau.copy_from_slice(&input.tau[..ROOT_NV]),
            }
        }
        let n = robot.dof();
        for (k, l) in g.loops.iter().enumerate() {
            let gg = &g.graph;
            let o = gg.var_offset(l.wrench);
            out.loop_wrench[k] = match gg.var_dim(l.wrench) {
                // A point closure's force (its moment about C is 0).
                3 => Wrench::new(0.0, 0.0, 0.0, sol[o], sol[o + 1], sol[o + 2]),
                _ => get_vec6(&sol[o..]),
            };
            let movable = l.spec.movable();
            let given = |v: &[f64]| {
                if movable {
                    loop_value(v, ov + n + k)
                } else {
                    0.0
                }
            };
            out.loop_qdd[k] = l.qdd.map_or(given(input.qdd), |v| sol[gg.var_offset(v)]);
            out.loop_tau[k] = l.tau.map_or(given(input.tau), |v| sol[gg.var_offset(v)]);
        }
        if !g.loops.is_empty() {
            g.check_dropped_closures(out)?;
        }
        for (what, v) in [("qdd", &out.qdd), ("tau", &out.tau)] {
            if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                return Err(DynamicsError::Overflow {
                    what,
                    joint: g.layout_name(j).to_string(),
                    value: v[j],
                });
            }
        }
        Ok(())
    }

    /// Checks the workspace and the input, shapes `out` and fills the factor values.
    pub(crate) fn check_and_fill(
        &self,
        ws: &mut Workspace,
        input: &Input,
        out: &mut Output,
    ) -> Result<(), DynamicsError> {
        if ws.plan_id != self.id {
            // Its constant blocks belong to another robot or problem.
            return Err(DynamicsError::ForeignWorkspace { what: "workspace" });
        }
        let g = &self.graph;
        let world_T_base = g.check_input(input)?;
        let (n, nl) = (g.robot.dof(), g.loops.len());
        for (what, got, expected) in [
            ("workspace values", ws.values.len(), g.graph.values_len()),
            (
                "workspace solution",
                ws.solution.len(),
                g.graph.solution_len(),
            ),
            (
                "workspace poses",
                ws.world_T_body.len(),
                if nl == 0 { 0 } else { n },
            ),
        ] {
            if got != expected {
                return Err(DynamicsError::Length {
                    what,
                    got,
                    expected,
                });
            }
        }
        g.shape_output(out);
        let bufs = (
            &mut ws.values[..],
            &mut ws.gravity_body[..],
            &mut ws.world_T_body[..],
        );
        g.fill(&self.layout, bufs, input, &world_T_base, out);
        Ok(())
    }
    /// Solves one state (allocating the buffers). See [`DynamicsPlan::solve_into`].
    pub fn solve(&self, input: &Input) -> Result<Output, DynamicsError> {
        let mut ws = self.new_workspace();
        let mut out = self.new_output();
        self.solve_into(&mut ws, input, &mut out)?;
        Ok(out)
    }
}

mod build;
mod output;
pub use output::Output;
mod derivatives;
pub use derivatives::{DerivativeWorkspace, Derivatives};
mod lanes;
pub(crate) use lanes::{Dest, LaneSolver};
mod simd;
mod sincos;
