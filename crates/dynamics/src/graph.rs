//! Building the dynamics factor graph, planning it, and filling its values on every solve.

use crate::{DynamicsError, Known, Ordering};
use fgdyn_elim::{self as elim, BlockKind, ElimError, FactorId, FactorKind, Graph, Plan, VarId};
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
}

impl VarKind {
    /// The prefix of the variable names: `Vdot`, `F`, `qdd`, `tau`.
    pub fn prefix(self) -> &'static str {
        match self {
            VarKind::TwistAccel => "Vdot",
            VarKind::Wrench => "F",
            VarKind::Qdd => "qdd",
            VarKind::Tau => "tau",
        }
    }
}

/// The factor graph of eqs. (5)–(7) for one robot and one choice of known variables.
///
/// Variables are named after the paper with 1-based indices: `Vdot[i]`, `F[i]`, and for each
/// joint the unknown one of `qdd[j]`, `tau[j]` (body `i` is moved by joint `j = i`).
#[derive(Clone, Debug)]
pub struct DynamicsGraph {
    pub(crate) robot: Robot,
    pub(crate) known: Vec<Known>,
    pub(crate) graph: Graph,
    pub(crate) twist_accel: Vec<VarId>,
    pub(crate) wrench: Vec<VarId>,
    /// The unknown joint variable of each joint (`qdd[j]` or `tau[j]`).
    pub(crate) joint_var: Vec<VarId>,
    pub(crate) accel_factor: Vec<FactorId>,
    pub(crate) wrench_factor: Vec<FactorId>,
    pub(crate) torque_factor: Vec<FactorId>,
}

/// Offsets into the value arena, computed once per graph.
#[derive(Clone, Debug)]
struct Layout {
    /// Everything the fill of one joint reads, in one place.
    fill: Vec<FillJoint>,
    /// Solution offsets of V̇_i, F_i and the unknown joint variable of joint i.
    solution: Vec<[usize; 3]>,
}

/// What the fill of joint/body `i` needs besides the state: offsets and constants.
#[derive(Clone, Debug)]
struct FillJoint {
    parent: Option<usize>,
    /// (−Ad block on V̇_p in (5), Adᵀ block on F_i in the parent's (6)), if there is a parent.
    adjoint: Option<(usize, usize)>,
    accel_rhs: usize,
    wrench_rhs: usize,
    torque_rhs: usize,
    qdd_known: bool,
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

/// Every variable of a solve.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Output {
    /// Joint accelerations (known and solved).
    pub qdd: Vec<f64>,
    /// Joint torques (known and solved).
    pub tau: Vec<f64>,
    /// Body twists `V_i` (from eq. 4).
    pub twist: Vec<Twist>,
    /// Body twist accelerations `V̇_i`.
    pub twist_accel: Vec<Twist>,
    /// Joint wrenches `F_i`.
    pub wrench: Vec<Wrench>,
}

impl Output {
    /// Makes every vector `n` long (allocating only if one is not).
    pub(crate) fn reshape(&mut self, n: usize) {
        let lens = [
            self.qdd.len(),
            self.tau.len(),
            self.twist.len(),
            self.twist_accel.len(),
            self.wrench.len(),
        ];
        if lens.iter().any(|&l| l != n) {
            *self = Output::new(n);
        }
    }

    /// Buffers for a robot with `n` joints.
    pub fn new(n: usize) -> Output {
        Output {
            qdd: vec![0.0; n],
            tau: vec![0.0; n],
            twist: vec![Twist::zeros(); n],
            twist_accel: vec![Twist::zeros(); n],
            wrench: vec![Wrench::zeros(); n],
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
    let r = &parent_T_body.rot;
    let p = &parent_T_body.trans;
    let col = |c: usize| Vec3::new(r[(0, c)], r[(1, c)], r[(2, c)]);
    let u = [p.cross(&col(0)), p.cross(&col(1)), p.cross(&col(2))];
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
    /// Builds the graph of eqs. (5)–(7) for `robot` with `known[j]` saying which of q̈_j, τ_j
    /// is given at each joint.
    pub fn new(robot: &Robot, known: &[Known]) -> Result<DynamicsGraph, DynamicsError> {
        let n = robot.dof();
        if known.len() != n {
            return Err(DynamicsError::Length {
                what: "known",
                got: known.len(),
                expected: n,
            });
        }
        let mut graph = Graph::new();
        let mut twist_accel = Vec::with_capacity(n);
        let mut wrench = Vec::with_capacity(n);
        let mut joint_var = Vec::with_capacity(n);
        for (i, known_i) in known.iter().enumerate() {
            twist_accel.push(graph.add_variable(format!("Vdot[{}]", i + 1), 6));
            wrench.push(graph.add_variable(format!("F[{}]", i + 1), 6));
            let kind = match known_i {
                Known::Qdd => VarKind::Tau,
                Known::Tau => VarKind::Qdd,
            };
            joint_var.push(graph.add_variable(format!("{}[{}]", kind.prefix(), i + 1), 1));
        }
        let err = |e| DynamicsError::Elim {
            context: format!("building the graph of robot \"{}\"", robot.name),
            source: e,
        };
        let mut accel_factor = Vec::with_capacity(n);
        let mut wrench_factor = Vec::with_capacity(n);
        let mut torque_factor = Vec::with_capacity(n);
        for i in 0..n {
            // (5): V̇_i − Ad(T_{i,p}) V̇_p − A_i q̈_i = ad(V_i) A_i q̇_i
            let mut blocks = vec![(twist_accel[i], BlockKind::Identity)];
            if let Some(p) = robot.joints[i].parent {
                blocks.push((twist_accel[p], BlockKind::Dense));
            }
            if known[i] == Known::Tau {
                blocks.push((joint_var[i], BlockKind::Dense));
            }
            accel_factor.push(
                graph
                    .add_factor(FactorKind::Hard, 6, &blocks)
                    .map_err(err)?,
            );
            // (6): Σ_c Ad(T_{c,i})ᵀ F_c − F_i + G_i V̇_i = rhs
            let mut blocks = vec![(wrench[i], BlockKind::NegIdentity)];
            for &c in &robot.bodies[i].children {
                blocks.push((wrench[c], BlockKind::Dense));
            }
            blocks.push((twist_accel[i], BlockKind::Dense));
            wrench_factor.push(
                graph
                    .add_factor(FactorKind::Hard, 6, &blocks)
                    .map_err(err)?,
            );
            // (7): A_iᵀ F_i − τ_i = 0
            let mut blocks = vec![(wrench[i], BlockKind::Dense)];
            if known[i] == Known::Qdd {
                blocks.push((joint_var[i], BlockKind::NegIdentity));
            }
            torque_factor.push(
                graph
                    .add_factor(FactorKind::Hard, 1, &blocks)
                    .map_err(err)?,
            );
        }
        Ok(DynamicsGraph {
            robot: robot.clone(),
            known: known.to_vec(),
            graph,
            twist_accel,
            wrench,
            joint_var,
            accel_factor,
            wrench_factor,
            torque_factor,
        })
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }
    /// Which quantity is known at each joint.
    pub fn known(&self) -> &[Known] {
        &self.known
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
    /// The unknown joint variable (`qdd[j]` or `tau[j]`) of every joint.
    pub fn joint_vars(&self) -> &[VarId] {
        &self.joint_var
    }
    /// Factors (5), (6), (7) of body/joint `i`.
    pub fn factors_of(&self, i: usize) -> [FactorId; 3] {
        [
            self.accel_factor[i],
            self.wrench_factor[i],
            self.torque_factor[i],
        ]
    }

    /// The kind and body/joint index (0-based) of a variable.
    pub fn var_info(&self, v: VarId) -> (VarKind, usize) {
        // Variables are added as (Vdot, F, joint var) per body.
        let i = v.0 / 3;
        let kind = match v.0 % 3 {
            0 => VarKind::TwistAccel,
            1 => VarKind::Wrench,
            _ => match self.known[i] {
                Known::Qdd => VarKind::Tau,
                Known::Tau => VarKind::Qdd,
            },
        };
        (kind, i)
    }

    /// A variable's name with the link or joint it belongs to, for messages.
    pub fn describe_var(&self, name: &str) -> String {
        match self.graph.var(name) {
            None => name.to_string(),
            Some(v) => {
                let (kind, i) = self.var_info(v);
                match kind {
                    VarKind::TwistAccel => {
                        format!("{name} (link \"{}\")", self.robot.bodies[i].name)
                    }
                    _ => format!("{name} (joint \"{}\")", self.robot.joints[i].name),
                }
            }
        }
    }

    /// Resolves a user's variable name: the canonical `Vdot[3]`, `F[3]`, `qdd[3]`, `tau[3]`, or
    /// the same with a link name (`Vdot[link3]`, `F[link3]`) or joint name (`F[joint3]`,
    /// `qdd[joint3]`) in the brackets.
    pub fn resolve_var(&self, name: &str) -> Result<VarId, DynamicsError> {
        let name = name.trim();
        if let Some(v) = self.graph.var(name) {
            return Ok(v);
        }
        let bad = |why: &str| DynamicsError::Ordering(format!("variable \"{name}\": {why}"));
        let (prefix, rest) = name
            .split_once('[')
            .ok_or_else(|| bad("expected Vdot[..], F[..], qdd[..] or tau[..]"))?;
        let inner = rest
            .strip_suffix(']')
            .ok_or_else(|| bad("missing closing bracket"))?;
        let i = if let Ok(k) = inner.parse::<usize>() {
            if k == 0 || k > self.robot.dof() {
                return Err(bad(&format!("index out of 1..={}", self.robot.dof())));
            }
            k - 1
        } else if let Some(b) = self.robot.body_index(inner) {
            b
        } else if let Ok(j) = self.robot.joint_index(inner) {
            j
        } else {
            return Err(bad(&format!(
                "\"{inner}\" is neither a link moved by a joint nor a movable joint"
            )));
        };
        let kind = match prefix {
            "Vdot" => VarKind::TwistAccel,
            "F" => VarKind::Wrench,
            "qdd" => VarKind::Qdd,
            "tau" => VarKind::Tau,
            _ => return Err(bad("expected Vdot[..], F[..], qdd[..] or tau[..]")),
        };
        match kind {
            VarKind::TwistAccel => Ok(self.twist_accel[i]),
            VarKind::Wrench => Ok(self.wrench[i]),
            _ => {
                let v = self.joint_var[i];
                if self.var_info(v).0 == kind {
                    Ok(v)
                } else {
                    Err(bad(&format!(
                        "{prefix} of joint \"{}\" is known in this problem, not a variable",
                        self.robot.joints[i].name
                    )))
                }
            }
        }
    }

    /// The elimination order `ordering` gives on this graph.
    pub fn ordering(&self, ordering: &Ordering) -> Result<elim::Ordering, DynamicsError> {
        crate::orderings::order(self, ordering)
    }

    /// Symbolic elimination under `ordering`: the plan for any number of numeric solves.
    pub fn plan(&self, ordering: &Ordering) -> Result<DynamicsPlan, DynamicsError> {
        let order = self.ordering(ordering)?;
        let plan = Plan::new(&self.graph, &order)
            .map_err(|e| elim_err(self, &format!("planning ordering {}", ordering.name()), e))?;
        Ok(DynamicsPlan {
            id: next_plan_id(),
            layout: self.layout(),
            graph: self.clone(),
            ordering_name: ordering.name().to_string(),
            plan,
        })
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
        let fill = (0..n)
            .map(|i| {
                let joint = &self.robot.joints[i];
                let a = &joint.screw_axis;
                FillJoint {
                    parent: joint.parent,
                    adjoint: joint.parent.map(|_| {
                        (
                            g.block_range(self.accel_factor[i], 1).start,
                            wrench_child_block[i].expect("a child block in the parent"),
                        )
                    }),
                    accel_rhs: g.rhs_range(self.accel_factor[i]).start,
                    wrench_rhs: g.rhs_range(self.wrench_factor[i]).start,
                    torque_rhs: g.rhs_range(self.torque_factor[i]).start,
                    qdd_known: self.known[i] == Known::Qdd,
                    axis_ang: Vec3::new(a[0], a[1], a[2]),
                    axis_lin: Vec3::new(a[3], a[4], a[5]),
                    inertia: OriginInertia::from_inertia(&self.robot.bodies[i].inertia),
                }
            })
            .collect();
        Layout {
            fill,
            solution: (0..n)
                .map(|i| {
                    [
                        g.var_offset(self.twist_accel[i]),
                        g.var_offset(self.wrench[i]),
                        g.var_offset(self.joint_var[i]),
                    ]
                })
                .collect(),
        }
    }

    /// The problem's name: inverse, forward or hybrid dynamics.
    pub fn problem_name(&self) -> &'static str {
        if self.known.iter().all(|k| *k == Known::Qdd) {
            "inverse dynamics"
        } else if self.known.iter().all(|k| *k == Known::Tau) {
            "forward dynamics"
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
        let robot = &g.robot;
        let n = robot.dof();
        let mut values = g.graph.new_values();
        for i in 0..n {
            let axis = robot.joints[i].screw_axis;
            if g.known[i] == Known::Tau {
                // −A_i on q̈_i in (5); the block is the last one of the accel factor.
                let k = if robot.joints[i].parent.is_some() {
                    2
                } else {
                    1
                };
                let r = g.graph.block_range(g.accel_factor[i], k);
                for (d, a) in values[r].iter_mut().zip(axis.iter()) {
                    *d = -a;
                }
            }
            // G_i on V̇_i in (6): the last block of the wrench factor.
            let k = 1 + robot.bodies[i].children.len();
            let r = g.graph.block_range(g.wrench_factor[i], k);
            put6(&mut values[r], &robot.bodies[i].inertia.matrix(), 1.0);
            // A_iᵀ on F_i in (7): a 1×6 row, column-major = the 6 entries.
            let r = g.graph.block_range(g.torque_factor[i], 0);
            values[r].copy_from_slice(axis.as_slice());
        }
        Workspace {
            plan_id: self.id,
            values,
            elim: self.plan.new_workspace(),
            solution: vec![0.0; g.graph.solution_len()],
            gravity_body: vec![Vec3::zeros(); n],
        }
    }

    /// Solves one state: fills the factor values from (q, q̇, known q̈/τ, gravity, V̇_0,
    /// external wrenches), eliminates by the plan and back-substitutes. Allocates nothing.
    pub fn solve_into(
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
        let robot = &g.robot;
        let n = robot.dof();
        // Fast path for the valid case (no early exit, so the test vectorises).
        let finite = |v: &[f64]| v.iter().fold(true, |ok, x| ok & x.is_finite());
        for (what, v) in [("q", input.q), ("qd", input.qd)] {
            if v.len() != n || !finite(v) {
                robot.check_vector(what, v)?;
            }
        }
        for (what, v, k) in [
            ("qdd", input.qdd, Known::Qdd),
            ("tau", input.tau, Known::Tau),
        ] {
            if v.len() != n {
                return Err(DynamicsError::Length {
                    what,
                    got: v.len(),
                    expected: n,
                });
            }
            for (j, (x, known)) in v.iter().zip(&g.known).enumerate() {
                if *known == k && !x.is_finite() {
                    return Err(fgdyn_model::QueryError::NotFinite {
                        what: format!("{what}[{j}] ({})", robot.joints[j].name),
                        value: *x,
                    }
                    .into());
                }
            }
        }
        if let Some(e) = input.ext {
            if e.len() != n {
                return Err(DynamicsError::Length {
                    what: "external wrenches",
                    got: e.len(),
                    expected: n,
                });
            }
        }
        out.reshape(n);
        self.fill(ws, input, out);
        let values = &mut ws.values;
        self.plan
            .solve_into(values, &mut ws.elim, &mut ws.solution)
            .map_err(|e| elim_err(g, g.problem_name(), e))?;
        // Read the solution back.
        for (i, &[va, f, x]) in self.layout.solution.iter().enumerate() {
            out.twist_accel[i] = get_vec6(&ws.solution[va..]);
            out.wrench[i] = get_vec6(&ws.solution[f..]);
            let x = ws.solution[x];
            match g.known[i] {
                Known::Qdd => {
                    out.qdd[i] = input.qdd[i];
                    out.tau[i] = x;
                }
                Known::Tau => {
                    out.qdd[i] = x;
                    out.tau[i] = input.tau[i];
                }
            }
        }
        for (what, v) in [("qdd", &out.qdd), ("tau", &out.tau)] {
            if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                return Err(DynamicsError::Overflow {
                    what,
                    joint: robot.joints[j].name.clone(),
                    value: v[j],
                });
            }
        }
        Ok(())
    }

    /// Kinematics (eq. 4) and the numeric values of (5)–(7) for one state (inputs checked).
    #[inline(always)]
    fn fill(&self, ws: &mut Workspace, input: &Input, out: &mut Output) {
        let g = &self.graph;
        let robot = &g.robot;
        let lay = &self.layout;
        let values = &mut ws.values;
        let ext = input.ext;
        for (i, f) in lay.fill.iter().enumerate() {
            // parent_T_body = (R, p); body_T_parent = (Rᵀ, −Rᵀ p) is never formed.
            let parent_T_body = robot.joint_transform(i, input.q[i]);
            let (r, p) = (&parent_T_body.rot, &parent_T_body.trans);
            // (4): V_i = Ad(T_{i,p}) V_p + A_i q̇_i, i.e. ω = Rᵀ ω_p + A_ω q̇,
            // v = Rᵀ (v_p − p × ω_p) + A_v q̇; gravity in the body frame g_i = Rᵀ g_p.
            let (qd, (aw, av)) = (input.qd[i], (&f.axis_ang, &f.axis_lin));
            let (jw, jv) = (aw * qd, av * qd);
            let (w, v, gravity_body) = match f.parent {
                None => (jw, jv, r.tr_mul(&input.gravity)),
                Some(pi) => {
                    let tp = &out.twist[pi];
                    let wp = Vec3::new(tp[0], tp[1], tp[2]);
                    let vp = Vec3::new(tp[3], tp[4], tp[5]);
                    (
                        r.tr_mul(&wp) + jw,
                        r.tr_mul(&(vp - p.cross(&wp))) + jv,
                        r.tr_mul(&ws.gravity_body[pi]),
                    )
                }
            };
            out.twist[i] = Twist::new(w.x, w.y, w.z, v.x, v.y, v.z);
            ws.gravity_body[i] = gravity_body;
            // (5) rhs: ad(V_i) A_i q̇_i = [ω × jω; v × jω + ω × jv] (+ A_i q̈_i if known,
            // + Ad V̇_0 at the root).
            let mut rhs_w = w.cross(&jw);
            let mut rhs_v = v.cross(&jw) + w.cross(&jv);
            if f.qdd_known {
                let qdd = input.qdd[i];
                rhs_w += aw * qdd;
                rhs_v += av * qdd;
            }
            match f.adjoint {
                // −Ad(T_{i,p}) on V̇_p in (5), Ad(T_{i,p})ᵀ on F_i in the parent's (6).
                Some((off, child_off)) => put_adjoint_pair(values, off, child_off, &parent_T_body),
                None => {
                    let a = parent_T_body.inv_act_twist(&input.base_accel);
                    rhs_w += Vec3::new(a[0], a[1], a[2]);
                    rhs_v += Vec3::new(a[3], a[4], a[5]);
                }
            }
            put_pair(values, f.accel_rhs, &rhs_w, &rhs_v);
            // (6) rhs: ad(V_i)ᵀ G_i V_i + G_i [0; g_i] + F^ext_i, with G V = (m_o, f) =
            // [I_o ω + h × v; m v − h × ω], ad(V)ᵀ (m_o, f) = [−ω × m_o − v × f; −ω × f] and
            // G [0; g] = [h × g; m g].
            let gi = &f.inertia;
            let mo = gi.io * w + gi.h.cross(&v);
            let fl = v * gi.mass - gi.h.cross(&w);
            let mut rhs_w = gi.h.cross(&gravity_body) - w.cross(&mo) - v.cross(&fl);
            let mut rhs_v = gravity_body * gi.mass - w.cross(&fl);
            if let Some(e) = ext {
                rhs_w += Vec3::new(e[i][0], e[i][1], e[i][2]);
                rhs_v += Vec3::new(e[i][3], e[i][4], e[i][5]);
            }
            put_pair(values, f.wrench_rhs, &rhs_w, &rhs_v);
            // (7) rhs: τ_j if known, else 0.
            values[f.torque_rhs] = if f.qdd_known { 0.0 } else { input.tau[i] };
        }
    }

    /// Solves one state (allocating the buffers). See [`DynamicsPlan::solve_into`].
    pub fn solve(&self, input: &Input) -> Result<Output, DynamicsError> {
        let mut ws = self.new_workspace();
        let mut out = Output::new(self.graph.robot.dof());
        self.solve_into(&mut ws, input, &mut out)?;
        Ok(out)
    }
}

mod derivatives;
pub use derivatives::{DerivativeWorkspace, Derivatives};
mod lanes;
pub(crate) use lanes::{Dest, LaneSolver};
mod simd;
mod sincos;
