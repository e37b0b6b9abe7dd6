//! Building the dynamics factor graph, planning it, and filling its values on every solve.

use crate::blocks::put6;
use crate::loops::{loop_value, LoopVars};
use crate::{DynamicsError, FactorRole, Known, LoopProblem, Ordering};
use fgdyn_elim::{self as elim, ElimError, FactorId, Graph, Plan, VarId};
use fgdyn_model::floating::{self, ROOT_NV};
use fgdyn_model::Robot;
use fgdyn_spatial::{OriginInertia, Pose, Twist, Vec3, Wrench};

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
    /// Every solve is checked ([`DynamicsPlan::checks_every_solve`]), not only extreme inputs:
    /// a generic or custom ordering, or a `wide` model.
    checked: bool,
    /// Every solve is refined: the model's scales span more than
    /// [`second_opinion::WIDE_RANGE`] ([`second_opinion::wide_range`]).
    wide: bool,
    /// A generic or custom ordering's check: the named ordering's elimination of the same
    /// graph (`aba` for forward and hybrid dynamics, `rnea` for inverse), which re-solves a
    /// state whose answer misses the equations ([`DynamicsPlan::judge_again`]).
    fallback: Option<Plan>,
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
    /// `T_{p,i}(q_i)` of every joint, written by each fill for the derivatives' right-hand
    /// sides (a [`DerivativeWorkspace`]'s solve workspace only, sized there; empty otherwise).
    parent_T_body: Vec<Pose>,
    /// Iterative refinement of extreme inputs ([`refines`]): the residual system and the
    /// correction; sized at creation for plans that check every solve, else empty until a
    /// solve needs them.
    refine: Vec<f64>,
    delta: Vec<f64>,
    /// The elimination buffers of the plan's `fallback` (if it has one).
    fallback: Option<elim::Workspace>,
}

/// Above this `|q̇_j|` (rad/s or m/s) a solve is refined ([`refines`]).
pub const REFINE_VELOCITY: f64 = 1e6;
/// Above this `|q̈_j|`, `|τ_j|` or `|g|` a solve is refined ([`refines`]).
pub const REFINE_MAGNITUDE: f64 = 1e12;
/// The most refinement steps of one solve.
pub const REFINE_STEPS: usize = 10;
/// Refinement stops at this factorwise backward error (a few rounding units).
pub const REFINE_TOL: f64 = 1e-14;

/// Whether a solve of `input` is checked and refined (see [`DynamicsPlan::solve_into`]):
/// inputs far outside any physical robot's (`|q̇| > REFINE_VELOCITY`, or `|q̈|`, `|τ|`,
/// `|g|` > [`REFINE_MAGNITUDE`]), whose velocity products and given values can be many orders
/// larger than the terms of a light body's equations. Others are not checked: their cost stays
/// that of the elimination alone.
pub fn refines(input: &Input) -> bool {
    let over = |v: &[f64], bound: f64| v.iter().fold(false, |o, x| o | (x.abs() > bound));
    over(input.qd, REFINE_VELOCITY)
        || over(input.qdd, REFINE_MAGNITUDE)
        || over(input.tau, REFINE_MAGNITUDE)
        || over(input.gravity.as_slice(), REFINE_MAGNITUDE)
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

/// Reads a 6-vector from `src[..6]`.
#[inline(always)]
fn get_vec6(src: &[f64]) -> Twist {
    let s: &[f64; 6] = (&src[..6]).try_into().expect("6 entries");
    Twist::new(s[0], s[1], s[2], s[3], s[4], s[5])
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
        orderings::order(self, ordering)
    }

    /// Symbolic elimination under `ordering`: the plan for any number of numeric solves.
    /// `ordering` is an [`Ordering`] or a generic [`fgdyn_elim::OrderingMethod`].
    pub fn plan<O: crate::orderings::ToOrdering + ?Sized>(
        &self,
        ordering: &O,
    ) -> Result<DynamicsPlan, DynamicsError> {
        let ordering = ordering.to_ordering();
        let order = self.ordering(&ordering)?;
        let named = matches!(*ordering, Ordering::Rnea | Ordering::Crba | Ordering::Aba);
        self.plan_checked(&order, ordering.name(), !named)
    }

    /// Symbolic elimination under an explicit variable order, named `name` in reports.
    /// Its every solve is checked ([`DynamicsPlan::checks_every_solve`]): an arbitrary order
    /// has no classical algorithm's stability behind it.
    pub fn plan_order(
        &self,
        order: &elim::Ordering,
        name: &str,
    ) -> Result<DynamicsPlan, DynamicsError> {
        self.plan_checked(order, name, true)
    }

    /// [`Self::plan_order`]; every solve is checked when `check` (a generic or custom order),
    /// against the named ordering's elimination ([`Self::fallback_plan`]).
    fn plan_checked(
        &self,
        order: &elim::Ordering,
        name: &str,
        check: bool,
    ) -> Result<DynamicsPlan, DynamicsError> {
        let plan = Plan::with_options(&self.graph, order, self.plan_options(name))
            .map_err(|e| elim_err(self, &format!("planning ordering {name}"), e))?;
        let wide = second_opinion::wide_range(&self.robot);
        Ok(DynamicsPlan {
            id: next_plan_id(),
            layout: self.layout(),
            graph: self.clone(),
            ordering_name: name.to_string(),
            plan,
            checked: check || wide,
            wide,
            fallback: if check { self.fallback_plan() } else { None },
        })
    }

    /// Dense-LU pivots everywhere, except for a floating base under a generic or custom
    /// ordering: there a gathered square factor is often the wrench balance of a light link
    /// (its `G_i` block ill-conditioned against the other rows), and the structural LU pivot
    /// lost up to 1e-8 relative against Pinocchio on Solo-12 (`nd`); Householder QR of the
    /// stacked rows keeps 2e-10. The named orderings pivot on identities and articulated
    /// inertias and keep LU (and the compiled executor).
    /// With rigid contacts (world-fixed loops) the named orderings keep LU (and the compiled
    /// executor) too: closure factors are marked constraints of their loop wrench
    /// ([`elim::Graph::mark_constraint`]), so a body's acceleration is pivoted on its wrench
    /// balance and each contact force on its own closure rows (a diagonal block of the
    /// Delassus matrix; pivoting a force on another contact's rows, an off-diagonal block, had
    /// lost up to 5e-9 relative on Solo-12's four feet). Generic orderings take QR there.
    fn plan_options(&self, ordering_name: &str) -> elim::PlanOptions {
        let named = ["rnea", "crba", "aba"].contains(&ordering_name);
        let contacts = self.loops.iter().any(|l| l.spec.is_world_fixed());
        elim::PlanOptions {
            dense_lu: named || (self.base.is_none() && !contacts),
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
        // Only rigid contacts (world-fixed loops): "... with contacts".
        if loops && self.loops.iter().all(|l| l.spec.is_world_fixed()) {
            return if joints.iter().all(|j| j.qdd_known()) {
                "inverse dynamics with contacts"
            } else if joints.iter().all(|j| j.tau_known()) {
                "forward dynamics with contacts"
            } else {
                "hybrid dynamics with contacts"
            };
        }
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
        let sized = |len: usize| vec![0.0; if self.checked { len } else { 0 }];
        Workspace {
            plan_id: self.id,
            refine: sized(values.len()),
            delta: sized(g.graph.solution_len()),
            values,
            elim: self.plan.new_workspace(),
            solution: vec![0.0; g.graph.solution_len()],
            gravity_body: vec![Vec3::zeros(); n],
            world_T_body: vec![Pose::identity(); poses],
            parent_T_body: Vec::new(),
            fallback: self.fallback.as_ref().map(Plan::new_workspace),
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
        let what = || format!("{} (ordering {})", g.problem_name(), self.ordering_name);
        match self
            .plan
            .solve_into(&ws.values, &mut ws.elim, &mut ws.solution)
        {
            Ok(()) => self.check_solve(ws, refines(input))?,
            // The elimination's rank test judges pivots against block magnitudes, which
            // depend on the ordering: a refusal is judged once more, by one rule.
            Err(e @ (ElimError::RankDeficient { .. } | ElimError::NonFinite { .. })) => {
                match second_opinion(&g.graph, &ws.values, &mut ws.solution) {
                    Opinion::Solved => {}
                    Opinion::Refused { .. } | Opinion::Abstains => {
                        return Err(elim_err(g, &what(), e))
                    }
                }
            }
            Err(e) => return Err(elim_err(g, &what(), e)),
        }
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
            &mut ws.parent_T_body[..],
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
mod fill;
mod refine;
pub mod second_opinion;
use second_opinion::{second_opinion, Opinion};
pub mod loops;
mod orderings;
mod output;
pub use output::Output;
mod derivatives;
pub use derivatives::{DerivativeWorkspace, Derivatives};
mod lane_fill;
mod lanes;
pub(crate) use derivatives::DerivativeLanes;
pub(crate) use lanes::{Dest, LaneSolver};
mod simd;
mod sincos;
