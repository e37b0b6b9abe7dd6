//! Closed loops in the one dynamics graph: a spanning tree (eqs. 4–7 of the paper, as for every
//! [`crate::DynamicsGraph`]) plus, for every loop-closing joint `k`, the loop's own variables and
//! factors. A tree is the graph with no loops; nothing here runs for it.
//!
//! # Loop joints
//!
//! Loop joint `k` connects body `a` (its **parent** side) and body `b` (its **child** side);
//! either may be the world. Two frames are attached to the bodies: `P` on `a`
//! (`a_T_P` = [`LoopSpec::parent_T_joint`]) and `C` on `b` (`b_T_C` =
//! [`LoopSpec::child_T_joint`]); the loop is closed when `P_T_C = exp([A] θ_k)` with the loop
//! joint's screw axis `A` (in `C`) and its coordinate `θ_k`. `θ_k` and `θ̇_k` are not inputs:
//! they follow from the tree state (`C_T_P` from forward kinematics,
//! `θ̇_k = Aᵀ (V_C − Ad(C_T_a) V_a) / AᵀA`).
//!
//! Every loop joint adds the variables
//! * `Floop[k]` (6): the wrench the loop joint transmits **from body `a` onto body `b`**,
//!   about the origin of the loop joint frame `C`, in `C`'s axes (exactly like a tree joint's
//!   `F[i]` with `C` as the child frame);
//! * `qdd_loop[k]` (1, movable loop joints whose `θ̈_k` is not given): `θ̈_k`;
//! * `tau_loop[k]` (1, movable loop joints whose `τ_k` is not given);
//!
//! (which of `θ̈_k`, `τ_k` is given is the loop joint's [`TreeJoint`] in
//! [`LoopProblem::loops`], exactly as for a tree joint: the choice of spanning tree is ours, not
//! the user's, so a loop-closing joint takes a known torque — passive `τ = 0` or actuated — or
//! a known acceleration like any other joint);
//!
//! and the factors
//! * closure (5): `S [Ad(C_T_b) V̇_b − Ad(C_T_a) V̇_a − A θ̈_k] = S ad(V_C) A θ̇_k` — the
//!   tree joint's accel factor with the child's twist acceleration also a variable
//!   (a world side contributes its known `V̇_0` to the right-hand side, a given `θ̈_k` its
//!   `S A θ̈_k`);
//! * wrench balances (6): `−Ad(C_T_b)ᵀ Floop[k]` in body `b`'s, `+Ad(C_T_a)ᵀ Floop[k]` in body
//!   `a`'s (as if `C` were a child of `a`);
//! * torque (7): `Aᵀ Floop[k] − τ_loop[k] = 0` (right-hand side the given `τ_k` when it is
//!   known: 0 for a passive loop joint);
//! * for planar loops, the planar wrench factor of the paper's Fig. 12: `S⊥ Floop[k] = 0`.
//!
//! Each factor records its equation ([`FactorRole`], [`crate::DynamicsGraph::factor_role`]).
//!
//! # Planar loops
//!
//! A loop whose revolute joints all have parallel axes (normal `n`) and whose prismatic joints
//! all move perpendicular to `n` is planar: in 3-D its 6 closure rows contain 3 that hold
//! identically (angular about in-plane axes, linear along `n`), and the 3 matching wrench
//! components of `Floop` are not determined by the dynamics. Then `S` (3×6, in `C`) keeps the
//! rows "angular about `n`" and "linear along the two in-plane directions", and `S⊥` the other
//! three, which the planar wrench factor sets to zero (the tree joints carry those components).
//! [`PlaneMode`] chooses: detection ([`PlaneMode::Auto`], the default), an explicit normal in
//! the world ([`PlaneMode::Normal`]) or the full 6-row closure ([`PlaneMode::Spatial`]).
//!
//! # Problems
//!
//! [`LoopProblem`] says per joint, tree and loop, which of `q̈`, `τ` is given (both may be: a
//! passive joint of inverse dynamics has `τ = 0` given and its `q̈` given too; neither: an
//! actuator whose motion the closure decides, [`TreeJoint::Driving`]). The given values are
//! read from [`crate::Input::qdd`] and [`crate::Input::tau`], tree joints first, then the loop
//! joints (the vectors may stop after the tree joints: the loop joints' values are then 0). With
//! the Grübler mobility `m = n_tree + Σ dof_k − Σ rows(S_k)` (rows: 6 spatial, 3 planar), `g`
//! given accelerations and `u` unknown torques (tree and loop):
//! * `u = min(g, m)`: a determined system (given accelerations beyond `m` must be consistent
//!   with the closure, which the solve checks);
//! * `u > min(g, m)` (redundant actuation): the minimum-norm torques, from soft factors
//!   `τ_j = 0` (weight 1) on every unknown torque and hard dynamics rows (null-space method);
//! * `u < min(g, m)`: [`DynamicsError::UnderActuated`], naming the loop joints.
//!
//! ```
//! # use fgdyn_dynamics::{DynamicsGraph, Input, LoopProblem, Ordering, OrderingMethod};
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/reference/models/fourbar.sdf");
//! let robot = fgdyn_model::Robot::from_file(path).unwrap();
//! let graph = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
//! let plan = graph.plan(&Ordering::Generic(OrderingMethod::Colamd)).unwrap();
//! let (q, qd) = ([0.0; 3], [0.0; 3]);
//! let out = plan.solve(&Input::new(&q, &qd, &[0.0; 3], &[0.0; 3])).unwrap();
//! assert_eq!(out.loop_qdd.len(), 1);
//! ```

use crate::blocks::put6;
use crate::{DynamicsError, DynamicsGraph, Input, Output};
use fgdyn_elim::{FactorId, VarId};
use fgdyn_model::{JointKind, LoopJoint, RawJointKind, Robot};
use fgdyn_spatial::{ad_mul, screw_axis, Mat6, Pose, Twist, Vec3, Vec6};

mod assemble;
mod contact;
mod rows;
pub use assemble::ASSEMBLY_TOL;
pub use contact::CONTACT_ACCEL_TOL;
pub use rows::PLANE_OVERRIDE_TOL;
pub(crate) use rows::{closure_rows, ClosureRows};

/// How a loop's closure rows are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum PlaneMode {
    /// Planar if the loop's joints say so (see the module docs), else spatial.
    #[default]
    Auto,
    /// Planar with this plane normal, in world axes (overrides detection, e.g. for axes parallel
    /// only to within [`PLANE_OVERRIDE_TOL`]; farther off is an error).
    Normal(Vec3),
    /// All 6 closure rows (a planar loop is then rank deficient).
    Spatial,
    /// The 3 translational rows at `C`'s origin, with its **classical** acceleration
    /// (`v̇ + ω × v`, i.e. `J q̈ + J̇ q̇ = 0` of the point): a ball joint, or a rigid point contact
    /// with the world ([`LoopSpec::contact`]); the moment of `Floop` about `C`'s origin is 0.
    Point,
}

/// One loop-closing joint.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopSpec {
    /// Name (for messages).
    pub name: String,
    /// Parent-side body, `None` for the world.
    pub parent: Option<usize>,
    /// `a_T_P`: the parent-side joint frame in the parent body frame (or the world).
    pub parent_T_joint: Pose,
    /// Child-side body, `None` for the world.
    pub child: Option<usize>,
    /// `b_T_C`: the joint frame in the child body frame (or the world) at `θ = 0`.
    pub child_T_joint: Pose,
    /// Screw axis `A` in the joint frame; zero for a fixed (welded) loop joint.
    pub screw_axis: Vec6,
    /// Which closure rows to use.
    pub plane: PlaneMode,
}

impl LoopSpec {
    /// From a loop joint of an SDFormat model (plane detected). What is given at it is the
    /// [`LoopProblem`]'s choice.
    pub fn from_loop_joint(j: &LoopJoint) -> LoopSpec {
        LoopSpec {
            name: j.name.clone(),
            parent: j.parent,
            parent_T_joint: j.parent_body_T_joint,
            child: j.child,
            child_T_joint: j.child_body_T_joint,
            screw_axis: match j.kind {
                RawJointKind::Fixed => Vec6::zeros(),
                RawJointKind::Movable(_) => j.screw_axis,
            },
            plane: PlaneMode::Auto,
        }
    }

    /// A point closure: `point1` on the link `body1` coincides with `point2` on `body2` (points
    /// in the link frames), with a joint of `kind` about/along `axis` (in `body1`'s link frame).
    /// The joint frame has `body1`'s orientation on the parent side; the child side's
    /// orientation is chosen so that `θ = 0` at `q_assembled` (where the points must coincide;
    /// checked to 1e-6). Fixed links (the world) are allowed on either side.
    pub fn point_closure(
        robot: &Robot,
        name: &str,
        (body1, point1): (&str, Vec3),
        (body2, point2): (&str, Vec3),
        kind: Option<JointKind>,
        axis: Vec3,
        q_assembled: &[f64],
    ) -> Result<LoopSpec, DynamicsError> {
        let bad = |why: String| DynamicsError::Loop {
            name: name.to_string(),
            why,
        };
        let l1 = robot.link(body1).map_err(|e| bad(e.to_string()))?;
        let l2 = robot.link(body2).map_err(|e| bad(e.to_string()))?;
        // A side on no body is the world; under a floating base the root link is no body but
        // moves with the base (the rule of `model_loops` for the loops of a model).
        if robot.floating_base.is_some() {
            for (link, l) in [(body1, &l1), (body2, &l2)] {
                if l.body.is_none() {
                    return Err(bad(format!(
                        "it closes to the link \"{link}\" of the floating base, which moves \
                         with the base: loops to a floating base are not supported yet (loops \
                         between two other links are; a loop to the world is a LoopSpec with \
                         no body on that side)"
                    )));
                }
            }
        }
        let world_T_body = robot
            .forward_kinematics(q_assembled)
            .map_err(|e| bad(e.to_string()))?;
        let pose_of = |b: Option<usize>| b.map_or(Pose::identity(), |b| world_T_body[b]);
        let a_T_P = l1.body_T_link.compose(&Pose::from_translation(point1));
        let b_p2 = l2.body_T_link.transform_point(&point2);
        let w_T_P = pose_of(l1.body).compose(&a_T_P);
        let w_T_b = pose_of(l2.body);
        let gap = (w_T_b.transform_point(&b_p2) - w_T_P.trans).norm();
        if gap > 1e-6 {
            return Err(bad(format!(
                "the points are {gap:.3e} apart at the assembled configuration"
            )));
        }
        // b_T_C with C's axes = P's axes at assembly.
        let rot = w_T_b.rot.transpose() * w_T_P.rot;
        let screw = match kind {
            None => Vec6::zeros(),
            Some(k) => {
                if axis.norm() < 1e-12 {
                    return Err(bad("zero axis".into()));
                }
                // axis in P (= body1's link axes rotated into the body): P's axes are the link's.
                screw_axis(k.is_revolute(), &(axis / axis.norm()))
            }
        };
        Ok(LoopSpec {
            name: name.to_string(),
            parent: l1.body,
            parent_T_joint: a_T_P,
            child: l2.body,
            child_T_joint: Pose::new(rot, b_p2),
            screw_axis: screw,
            plane: PlaneMode::Auto,
        })
    }

    /// The same joint with another [`PlaneMode`].
    pub fn with_plane(mut self, plane: PlaneMode) -> LoopSpec {
        self.plane = plane;
        self
    }

    /// Whether it moves (revolute, prismatic, screw), i.e. has a `θ_k`, `θ̈_k` and `τ_k`.
    pub fn movable(&self) -> bool {
        self.screw_axis.norm_squared() > 0.0
    }
}

/// What is given at one joint, tree or loop-closing (the name is historical: loop joints take
/// the same choice, see [`LoopProblem::loops`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TreeJoint {
    /// `q̈` given, `τ` unknown (actuated joint of inverse dynamics).
    Actuated,
    /// `q̈` and `τ` given (a passive joint of inverse dynamics: `τ` usually 0).
    Passive,
    /// `τ` given, `q̈` unknown (forward dynamics; a passive loop joint has `τ = 0`).
    Free,
    /// Neither given: an actuator whose motion the closure and the other joints decide (e.g.
    /// redundant actuation of a loop, the torques then the minimum-norm ones).
    Driving,
}

impl TreeJoint {
    /// Whether `q̈` is given.
    pub fn qdd_known(self) -> bool {
        matches!(self, TreeJoint::Actuated | TreeJoint::Passive)
    }
    /// Whether `τ` is given.
    pub fn tau_known(self) -> bool {
        matches!(self, TreeJoint::Passive | TreeJoint::Free)
    }
}

/// Which quantities are given (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct LoopProblem {
    /// Per tree joint.
    pub joints: Vec<TreeJoint>,
    /// Per loop joint (in the order of the graph's loops); empty: every loop joint
    /// [`TreeJoint::Free`] (torque given, 0 unless [`Input::tau`] has the loop joints' entries).
    /// Fixed loop joints have neither `θ̈` nor `τ`: their entry is ignored.
    pub loops: Vec<TreeJoint>,
    /// The floating base's root joint (ignored for a fixed base): [`TreeJoint::Actuated`] = its
    /// `q̈` (the base acceleration) given and the wrench on the base solved, as Pinocchio's
    /// RNEA; [`TreeJoint::Free`] = its wrench `τ_root` given (0 for a free body) and the base
    /// acceleration solved, as its ABA. See `fgdyn_model::floating` for the conventions.
    pub root: TreeJoint,
}

impl LoopProblem {
    /// The tree problems' vocabulary: q̈ given ([`Known::Qdd`]: τ unknown) or τ given
    /// ([`Known::Tau`]: q̈ unknown) per tree joint; loop joints passive; a floating base's root
    /// τ-given ([`TreeJoint::Free`], see [`LoopProblem::with_root`]).
    ///
    /// [`Known::Qdd`]: crate::Known::Qdd
    /// [`Known::Tau`]: crate::Known::Tau
    pub fn from_known(known: &[crate::Known]) -> LoopProblem {
        LoopProblem {
            joints: (known.iter())
                .map(|k| match k {
                    crate::Known::Qdd => TreeJoint::Actuated,
                    crate::Known::Tau => TreeJoint::Free,
                })
                .collect(),
            loops: Vec::new(),
            root: TreeJoint::Free,
        }
    }
    /// Forward dynamics: `τ` given on every tree joint (and a floating base's root), `q̈`
    /// unknown; loop joints free.
    pub fn forward(robot: &Robot) -> LoopProblem {
        LoopProblem {
            joints: vec![TreeJoint::Free; robot.dof()],
            loops: Vec::new(),
            root: TreeJoint::Free,
        }
    }
    /// Inverse dynamics: `q̈` given on every tree joint; `actuated[j]` says whether `τ_j` is
    /// unknown, otherwise it is given (read from [`Input::tau`], normally 0). Loop joints
    /// passive (`τ = 0` given, [`TreeJoint::Free`]); see [`LoopProblem::with_loops`]. A
    /// floating base's root has its `q̈` given and its wrench solved.
    pub fn inverse(actuated: &[bool]) -> LoopProblem {
        LoopProblem {
            joints: actuated
                .iter()
                .map(|&a| {
                    if a {
                        TreeJoint::Actuated
                    } else {
                        TreeJoint::Passive
                    }
                })
                .collect(),
            loops: Vec::new(),
            root: TreeJoint::Actuated,
        }
    }
    /// The same problem with this choice at the floating base's root joint.
    pub fn with_root(mut self, root: TreeJoint) -> LoopProblem {
        self.root = root;
        self
    }
    /// The same problem with these loop joint choices (one per loop joint).
    pub fn with_loops(mut self, loops: Vec<TreeJoint>) -> LoopProblem {
        self.loops = loops;
        self
    }
    /// Inverse dynamics with the joints named in `actuated` actuated, the others passive. Names
    /// may be tree joints or the robot's own loop-closing joints ([`Robot::loop_joints`]): an
    /// actuated loop joint has its `θ̈` given and its `τ` unknown ([`TreeJoint::Actuated`]), a
    /// passive one `τ = 0` given.
    pub fn inverse_named(robot: &Robot, actuated: &[&str]) -> Result<LoopProblem, DynamicsError> {
        let mut a = vec![false; robot.dof()];
        let mut loops = vec![TreeJoint::Free; robot.loop_joints.len()];
        for name in actuated {
            if let Some(k) = robot.loop_joints.iter().position(|l| l.name == *name) {
                loops[k] = TreeJoint::Actuated;
                continue;
            }
            a[robot.joint_index(name)?] = true;
        }
        Ok(Self::inverse(&a).with_loops(loops))
    }
    /// Inverse dynamics with the tree joints whose effort limit is positive (or absent) actuated
    /// and those with effort limit 0 passive. A loop-closing joint of the robot with a positive
    /// effort limit is an actuator too, [`TreeJoint::Driving`] (its `θ̈` follows from the tree's
    /// given `q̈`, its `τ` is solved); without a limit or with effort 0 it is passive (`τ = 0`).
    pub fn inverse_from_limits(robot: &Robot) -> LoopProblem {
        let a: Vec<bool> = robot
            .joints
            .iter()
            .map(|j| j.limits.is_none_or(|l| l.effort > 0.0))
            .collect();
        let loops = (robot.loop_joints.iter())
            .map(|l| match l.limits {
                Some(lim) if lim.effort > 0.0 => TreeJoint::Driving,
                _ => TreeJoint::Free,
            })
            .collect();
        Self::inverse(&a).with_loops(loops)
    }
}

/// Which equation a factor of a [`DynamicsGraph`] is (each factor knows its equation:
/// pictures and messages read it from here, never from the graph's structure).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FactorRole {
    /// Eq. (5), twist acceleration of tree body `i`.
    Accel(usize),
    /// Eq. (6), wrench balance of tree body `i` (the loop wrenches on it included).
    Wrench(usize),
    /// Eq. (7), torque of tree joint `i`.
    Torque(usize),
    /// Eq. (5) around loop `k`: the closure (twist-acceleration constraint).
    Closure(usize),
    /// Eq. (7) of loop joint `k`.
    LoopTorque(usize),
    /// The planar wrench factor of loop `k` (paper Fig. 12): `S⊥ Floop[k] = 0`.
    Planar(usize),
    /// Soft `τ = 0` on this unknown torque (redundant actuation: minimum-norm torques).
    MinNorm(VarId),
    /// The minimum-norm contact wrench of world-fixed loop `k` (inverse dynamics with
    /// contacts): `Floop[k] − S_k Ad(T_{C_k,0}) μ = 0`, the stationarity of `½ Σ |λ|²` under
    /// the floating base's 6 equations (`Floop[k] = 0` on a fixed base).
    ContactMinNorm(usize),
}

/// Per-loop structure of a [`DynamicsGraph`].
#[derive(Clone, Debug)]
pub(crate) struct LoopVars {
    pub(crate) spec: LoopSpec,
    /// What is given at it (meaningful for a movable loop joint).
    pub(crate) mode: TreeJoint,
    pub(crate) rows: ClosureRows,
    pub(crate) wrench: VarId,
    pub(crate) qdd: Option<VarId>,
    pub(crate) tau: Option<VarId>,
    /// `None` for a world-fixed loop (contact) when every acceleration is given: its rows
    /// would only restate the given motion.
    pub(crate) closure: Option<FactorId>,
    pub(crate) torque: Option<FactorId>,
    pub(crate) planar: Option<FactorId>,
}

impl DynamicsGraph {
    /// Grübler mobility `n_tree + Σ dof_k − Σ closure rows` (`n` for a tree).
    pub fn mobility(&self) -> i64 {
        self.mobility
    }
    /// Whether the torques are the minimum-norm ones (redundant actuation, soft factors).
    pub fn is_min_norm(&self) -> bool {
        !self.soft_tau.is_empty() || self.contact_min_norm.is_some()
    }
    /// The number of loop-closing joints (0 for a tree).
    pub fn num_loops(&self) -> usize {
        self.loops.len()
    }
    /// The plane normal (world axes) of loop `k` if it is treated as planar.
    pub fn loop_plane(&self, k: usize) -> Option<Vec3> {
        self.loops[k].rows.normal
    }
    /// What is given at loop joint `k` (see [`LoopProblem::loops`]).
    pub fn loop_mode(&self, k: usize) -> TreeJoint {
        self.loops[k].mode
    }
    /// Number of closure rows of loop `k` (3 planar, 6 spatial).
    pub fn closure_rows(&self, k: usize) -> usize {
        self.loops[k].rows.sel.len()
    }
    /// The closure rows `S` of loop `k` (rows of 6 in the loop joint frame `C`, eq. 5 around
    /// the loop) and the rows `S⊥` of its planar wrench factor (`S⊥ Floop[k] = 0`; empty
    /// unless the loop is planar), as the fill writes them.
    pub fn loop_selection(&self, k: usize) -> (&[Vec6], &[Vec6]) {
        let r = &self.loops[k].rows;
        (&r.sel, &r.perp)
    }
    /// The loop specs.
    pub fn loop_specs(&self) -> impl Iterator<Item = &LoopSpec> {
        self.loops.iter().map(|l| &l.spec)
    }
    /// `Floop[k]`, `qdd_loop[k]` and `tau_loop[k]` of loop `k`.
    pub fn loop_vars(&self, k: usize) -> (VarId, Option<VarId>, Option<VarId>) {
        let l = &self.loops[k];
        (l.wrench, l.qdd, l.tau)
    }
    /// The loop-related context of a failed solve: loops given the full 6-row closure
    /// although they are planar (3 rows redundant).
    pub(crate) fn loop_hint(&self) -> String {
        let mut context = String::new();
        for l in &self.loops {
            if let Some(n) = l.rows.planar_but_spatial {
                context.push_str(&format!(
                    "; loop joint \"{}\" has the full 6-row (spatial) closure but its loop is \
                     planar (normal [{:.3}, {:.3}, {:.3}]): 3 closure rows are redundant and 3 \
                     components of its wrench undetermined; use the planar closure (plane auto \
                     or a normal)",
                    l.spec.name, n.x, n.y, n.z
                ));
            }
        }
        context
    }

    /// Writes the loop factors' values (closure, loop wrenches in the wrench balances, loop
    /// torques, planar wrench rows) for one state, and `θ_k`, `θ̇_k`, `world_T_C` into `out`;
    /// the tree's twists (`out.twist`) and world poses are already filled.
    pub(crate) fn fill_loops(
        &self,
        input: &Input,
        values: &mut [f64],
        (world_T_base, world_T_body): (&Pose, &[Pose]),
        out: &mut Output,
    ) {
        let gg = &self.graph;
        let n = self.robot.dof();
        // Entries of a floating base's root joint before the joints' in q̈, τ.
        let ov = if self.base.is_some() {
            fgdyn_model::floating::ROOT_NV
        } else {
            0
        };
        let pose_of = |b: Option<usize>| b.map_or(Pose::identity(), |b| world_T_body[b]);
        let twist_of = |b: Option<usize>| b.map_or(Twist::zeros(), |b| out.twist[b]);
        for (k, l) in self.loops.iter().enumerate() {
            let s = &l.spec;
            let a_T_P = s.parent_T_joint;
            let b_T_C = s.child_T_joint;
            let w_T_P = pose_of(s.parent).compose(&a_T_P);
            let w_T_C = pose_of(s.child).compose(&b_T_C);
            let C_T_P = w_T_C.inv_compose(&w_T_P);
            let C_T_a = C_T_P.compose(&a_T_P.inverse());
            let C_T_b = b_T_C.inverse();
            let C_T_w = w_T_C.inverse();
            let v_c = C_T_b.act_twist(&twist_of(s.child));
            let v_pc = C_T_a.act_twist(&twist_of(s.parent));
            let aa = s.screw_axis;
            let (theta, theta_d) = if s.movable() {
                let rel = v_c - v_pc;
                let qd = aa.dot(&rel) / aa.norm_squared();
                (joint_coordinate(&aa, &C_T_P.inverse()), qd)
            } else {
                (0.0, 0.0)
            };
            out.loop_q[k] = theta;
            out.loop_qd[k] = theta_d;
            out.world_T_loop[k] = w_T_C;
            // Closure: S[Ad(C_T_b) V̇_b − Ad(C_T_a) V̇_a − A θ̈] = S ad(V_C) A θ̇ (a point: the
            // classical acceleration, − ω_C × v_C of the relative twist on the right).
            let mut rhs6 = ad_mul(&v_c, &(aa * theta_d));
            if s.plane == PlaneMode::Point {
                let rel = v_c - v_pc;
                let (w, v) = (
                    Vec3::new(rel[0], rel[1], rel[2]),
                    Vec3::new(rel[3], rel[4], rel[5]),
                );
                let c = w.cross(&v);
                rhs6 -= Vec6::new(0.0, 0.0, 0.0, c.x, c.y, c.z);
            }
            let base_c = C_T_w.act_twist(&input.base_accel);
            let mut blk = 0;
            let closure = l.closure;
            match (s.child, closure) {
                (_, None) => {}
                (Some(_), Some(f)) => {
                    put_rows(
                        &mut values[gg.block_range(f, blk)],
                        &l.rows.sel,
                        &C_T_b.adjoint(),
                        1.0,
                    );
                    blk += 1;
                }
                (None, _) => rhs6 -= base_c,
            }
            match (s.parent, closure) {
                (_, None) => {}
                (Some(_), Some(f)) => {
                    put_rows(
                        &mut values[gg.block_range(f, blk)],
                        &l.rows.sel,
                        &C_T_a.adjoint(),
                        -1.0,
                    );
                    blk += 1;
                }
                (None, _) => rhs6 += base_c,
            }
            if let Some(f) = closure {
                if l.qdd.is_some() {
                    let r = gg.block_range(f, blk);
                    for (i, srow) in l.rows.sel.iter().enumerate() {
                        values[r.start + i] = -srow.dot(&aa);
                    }
                } else if s.movable() {
                    // θ̈_k given: −A θ̈_k moves to the right-hand side.
                    rhs6 += aa * loop_value(input.qdd, ov + n + k);
                }
                let r = gg.rhs_range(f);
                for (i, srow) in l.rows.sel.iter().enumerate() {
                    values[r.start + i] = srow.dot(&rhs6);
                }
            }
            // Floop in the wrench balances: +Ad(C_T_a)ᵀ (parent), −Ad(C_T_b)ᵀ (child).
            for (side, m, want) in [
                (s.parent, C_T_a.adjoint(), 1.0),
                (s.child, C_T_b.adjoint(), -1.0),
            ] {
                if let Some(b) = side {
                    let &(_, bi, sign) = self.body_loops[b]
                        .iter()
                        .find(|(kk, _, sg)| *kk == k && *sg == want)
                        .expect("loop block");
                    let dst = &mut values[gg.block_range(self.wrench_factor[b], bi)];
                    match s.plane {
                        // A point's force f: Floop = [0; f], the block Adᵀ's last 3 columns.
                        PlaneMode::Point => {
                            let mt = m.transpose();
                            for (d, x) in dst[..18].iter_mut().zip(&mt.as_slice()[18..]) {
                                *d = sign * x;
                            }
                        }
                        _ => put6(dst, &m.transpose(), sign),
                    }
                }
            }
            if let Some(f) = l.torque {
                values[gg.block_range(f, 0)].copy_from_slice(aa.as_slice());
                // (7): τ_k when given (0 for a passive loop joint), else τ_k is a variable.
                values[gg.rhs_range(f).start] = if l.tau.is_some() {
                    0.0
                } else {
                    loop_value(input.tau, ov + n + k)
                };
            }
            if let Some((_, fs)) = &self.contact_min_norm {
                // λ_k − S_k Ad(T_{C_k,0}) μ = 0: the block on μ (none on a fixed base).
                if let (Some(&(_, f)), true) =
                    (fs.iter().find(|(kk, _)| *kk == k), self.base.is_some())
                {
                    let C_T_0 = w_T_C.inv_compose(world_T_base);
                    put_rows(
                        &mut values[gg.block_range(f, 1)],
                        &l.rows.sel,
                        &C_T_0.adjoint(),
                        -1.0,
                    );
                }
            }
            if let Some(f) = l.planar {
                let r = gg.block_range(f, 0);
                let rows = l.rows.perp.len();
                for (i, p) in l.rows.perp.iter().enumerate() {
                    for c in 0..6 {
                        values[r.start + i + rows * c] = p[c];
                    }
                }
            }
        }
    }
}

/// The coordinate `θ` of a movable joint with screw axis `A` whose frames are at `P_T_C`
/// (`P_T_C = exp([A] θ)` when the loop is closed): the rotation angle about `A_ω` (from the
/// skew part and the trace of the rotation) or, for a prismatic joint, the translation along
/// `A_v`.
pub(crate) fn joint_coordinate(aa: &Vec6, P_T_C: &Pose) -> f64 {
    let w = Vec3::new(aa[0], aa[1], aa[2]);
    if w.norm() > 1e-12 {
        let r = &P_T_C.rot;
        let vee = Vec3::new(
            r[(2, 1)] - r[(1, 2)],
            r[(0, 2)] - r[(2, 0)],
            r[(1, 0)] - r[(0, 1)],
        ) * 0.5;
        (vee.dot(&w) / w.norm()).atan2((r.trace() - 1.0) * 0.5)
    } else {
        P_T_C.trans.dot(&Vec3::new(aa[3], aa[4], aa[5])) / aa.norm_squared()
    }
}

/// Entry `j` of a q̈/τ vector that may stop after the tree joints (the loop joints then 0).
#[inline]
pub(crate) fn loop_value(v: &[f64], j: usize) -> f64 {
    v.get(j).copied().unwrap_or(0.0)
}

fn put_rows(dst: &mut [f64], sel: &[Vec6], m: &Mat6, s: f64) {
    // dst: column-major r×6 block of s·S·M.
    let r = sel.len();
    for (i, srow) in sel.iter().enumerate() {
        let v = m.transpose() * srow; // (S M)ᵢ = Mᵀ sᵢ
        for c in 0..6 {
            dst[i + r * c] = s * v[c];
        }
    }
}
