//! Closed-loop dynamics through the same factor graph: a spanning tree (eqs. 4–7 of the paper,
//! as in [`crate::DynamicsGraph`]) plus, for every loop-closing joint `k`, the loop's own
//! variables and factors.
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
//! read from [`Input::qdd`] and [`Input::tau`], tree joints first, then the loop joints (the
//! vectors may stop after the tree joints: the loop joints' values are then 0). With the
//! Grübler mobility `m = n_tree + Σ dof_k − Σ rows(S_k)` (rows: 6 spatial, 3 planar), `g`
//! given accelerations and `u` unknown torques (tree and loop):
//! * `u = min(g, m)`: a determined system (given accelerations beyond `m` must be consistent
//!   with the closure, which the solve checks);
//! * `u > min(g, m)` (redundant actuation): the minimum-norm torques, from soft factors
//!   `τ_j = 0` (weight 1) on every unknown torque and hard dynamics rows (null-space method);
//! * `u < min(g, m)`: [`LoopError::UnderActuated`], naming the loop joints.
//!
//! ```
//! # use fgdyn_dynamics::{Input, LoopDynamicsGraph, LoopProblem, OrderingMethod};
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/reference/models/fourbar.sdf");
//! # if !std::path::Path::new(path).exists() { return; }
//! let robot = fgdyn_model::Robot::from_file(path).unwrap();
//! let graph = LoopDynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
//! let plan = graph.plan(&OrderingMethod::Colamd).unwrap();
//! let (q, qd) = ([0.0; 3], [0.0; 3]);
//! let out = plan.solve(&Input::new(&q, &qd, &[0.0; 3], &[0.0; 3])).unwrap();
//! assert_eq!(out.loop_qdd.len(), 1);
//! ```

use crate::graph::put6;
use crate::{DynamicsError, Input, Output};
use fgdyn_elim::{self as elim, BlockKind, ElimError, FactorId, FactorKind, Graph, Plan, VarId};
use fgdyn_model::{JointKind, LoopJoint, RawJointKind, Robot};
use fgdyn_spatial::{ad_mul, ad_transpose_mul, screw_axis, Mat3, Mat6, Pose, Twist, Vec3, Vec6};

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
    ) -> Result<LoopSpec, LoopError> {
        let bad = |why: String| LoopError::Spec {
            name: name.to_string(),
            why,
        };
        let l1 = robot.link(body1).map_err(|e| bad(e.to_string()))?;
        let l2 = robot.link(body2).map_err(|e| bad(e.to_string()))?;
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
}

impl LoopProblem {
    /// Forward dynamics: `τ` given on every tree joint, `q̈` unknown; loop joints free.
    pub fn forward(robot: &Robot) -> LoopProblem {
        LoopProblem {
            joints: vec![TreeJoint::Free; robot.dof()],
            loops: Vec::new(),
        }
    }
    /// Inverse dynamics: `q̈` given on every tree joint; `actuated[j]` says whether `τ_j` is
    /// unknown, otherwise it is given (read from [`Input::tau`], normally 0). Loop joints
    /// passive (`τ = 0` given, [`TreeJoint::Free`]); see [`LoopProblem::with_loops`].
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
        }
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
    pub fn inverse_named(robot: &Robot, actuated: &[&str]) -> Result<LoopProblem, LoopError> {
        let mut a = vec![false; robot.dof()];
        let mut loops = vec![TreeJoint::Free; robot.loop_joints.len()];
        for name in actuated {
            if let Some(k) = robot.loop_joints.iter().position(|l| l.name == *name) {
                loops[k] = TreeJoint::Actuated;
                continue;
            }
            a[robot.joint_index(name).map_err(DynamicsError::from)?] = true;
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

/// Errors of the closed-loop graphs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoopError {
    /// An error of the tree dynamics (lengths, inputs, elimination).
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// A loop joint that cannot be built.
    #[error("loop joint \"{name}\": {why}")]
    Spec {
        /// Its name.
        name: String,
        /// What is wrong.
        why: String,
    },
    /// Fewer unknown torques than the given accelerations need.
    #[error(
        "under-actuated: the mechanism closed by loop joint(s) {loops} has {unknown} unknown \
         torque(s) but the {given} given joint accelerations fix {needed} independent motion(s) \
         (mobility {mobility}); actuate more joints or leave some accelerations unknown"
    )]
    UnderActuated {
        /// The loop-closing joints, quoted and comma-separated.
        loops: String,
        /// Unknown torques.
        unknown: usize,
        /// Given tree accelerations.
        given: usize,
        /// min(given, mobility).
        needed: usize,
        /// Grübler mobility of the closed mechanism.
        mobility: i64,
    },
}

/// Which equation a factor of a [`LoopDynamicsGraph`] is (each factor knows its equation:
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
}

/// Per-loop structure.
#[derive(Clone, Debug)]
struct LoopVars {
    spec: LoopSpec,
    /// What is given at it (meaningful for a movable loop joint).
    mode: TreeJoint,
    /// Closure row selection S (rows × 6) in C, and its complement (planar wrench factor).
    sel: Vec<Vec6>,
    perp: Vec<Vec6>,
    /// Plane normal in world axes, if planar.
    normal: Option<Vec3>,
    /// For a loop given the full 6-row closure although its axes make it planar: the normal
    /// (for the error message of the rank-deficient solve).
    planar_but_spatial: Option<Vec3>,
    wrench: VarId,
    qdd: Option<VarId>,
    tau: Option<VarId>,
    closure: FactorId,
    torque: Option<FactorId>,
    planar: Option<FactorId>,
}

/// The closed-loop dynamics graph for one robot, its loop joints and one [`LoopProblem`].
///
/// Variables (1-based like [`crate::DynamicsGraph`]): `Vdot[i]`, `F[i]`, `qdd[i]` (unknown
/// `q̈`), `tau[i]` (unknown `τ`) per tree joint; `Floop[k]`, `qdd_loop[k]`, `tau_loop[k]` per
/// loop joint.
#[derive(Clone, Debug)]
pub struct LoopDynamicsGraph {
    robot: Robot,
    problem: LoopProblem,
    graph: Graph,
    twist_accel: Vec<VarId>,
    wrench: Vec<VarId>,
    qdd: Vec<Option<VarId>>,
    tau: Vec<Option<VarId>>,
    accel_factor: Vec<FactorId>,
    wrench_factor: Vec<FactorId>,
    torque_factor: Vec<FactorId>,
    /// Soft `τ = 0` factors of redundant actuation.
    soft_tau: Vec<FactorId>,
    /// The equation of every factor, by factor id.
    roles: Vec<FactorRole>,
    /// Per body: the loops whose Floop enters its wrench balance, with the block index and sign
    /// (+1 parent side, −1 child side).
    body_loops: Vec<Vec<(usize, usize, f64)>>,
    loops: Vec<LoopVars>,
    mobility: i64,
}

/// Joint axes (world, at q = 0) of the loop through loop joint `spec`: the tree joints on the
/// two paths to the common ancestor, plus the loop joint itself. (revolute?, axis)
fn loop_axes(robot: &Robot, spec: &LoopSpec, world_T_body: &[Pose]) -> Vec<(bool, Vec3)> {
    let path = |mut b: Option<usize>| {
        let mut v = Vec::new();
        while let Some(i) = b {
            v.push(i);
            b = robot.joints[i].parent;
        }
        v
    };
    let (pa, pb) = (path(spec.parent), path(spec.child));
    let mut out = Vec::new();
    for &i in pa
        .iter()
        .filter(|i| !pb.contains(i))
        .chain(pb.iter().filter(|i| !pa.contains(i)))
    {
        let j = &robot.joints[i];
        out.push((j.kind.is_revolute(), world_T_body[i].rot * j.axis));
    }
    if spec.movable() {
        let w_R_a = spec
            .parent
            .map_or(Mat3::identity(), |a| world_T_body[a].rot);
        let s = spec.screw_axis;
        let (w, v) = (Vec3::new(s[0], s[1], s[2]), Vec3::new(s[3], s[4], s[5]));
        let rot = w_R_a * spec.parent_T_joint.rot;
        if w.norm() > 1e-12 {
            out.push((true, rot * w));
        } else {
            out.push((false, rot * v));
        }
    }
    out
}

/// The plane normal (world) of a planar loop, if all revolute axes are parallel and all
/// prismatic axes perpendicular to them.
/// How far (sine of the angle) a loop's joint axes may be from a user-given plane normal
/// ([`PlaneMode::Normal`]); detection ([`PlaneMode::Auto`]) asks for 1e-9.
pub const PLANE_OVERRIDE_TOL: f64 = 1e-6;

fn detect_plane(axes: &[(bool, Vec3)]) -> Option<Vec3> {
    let n = axes.iter().find(|(r, _)| *r)?.1.normalize();
    let ok = axes.iter().all(|(r, a)| {
        let a = a.normalize();
        if *r {
            a.cross(&n).norm() < 1e-9
        } else {
            a.dot(&n).abs() < 1e-9
        }
    });
    ok.then_some(n)
}

fn unit_perp(n: &Vec3) -> (Vec3, Vec3) {
    let t = if n.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let e1 = n.cross(&t).normalize();
    let e2 = n.cross(&e1);
    (e1, e2)
}

fn row(ang: Vec3, lin: Vec3) -> Vec6 {
    Vec6::new(ang.x, ang.y, ang.z, lin.x, lin.y, lin.z)
}

impl LoopDynamicsGraph {
    /// The graph for `robot` with its own [`Robot::loop_joints`] (passive, planes detected).
    pub fn from_robot(robot: &Robot, problem: LoopProblem) -> Result<Self, LoopError> {
        let loops: Vec<LoopSpec> = robot
            .loop_joints
            .iter()
            .map(LoopSpec::from_loop_joint)
            .collect();
        Self::new(robot, &loops, problem)
    }

    /// The graph for `robot` (its spanning tree) closed by `loops`.
    pub fn new(robot: &Robot, loops: &[LoopSpec], problem: LoopProblem) -> Result<Self, LoopError> {
        let n = robot.dof();
        if problem.joints.len() != n {
            return Err(DynamicsError::Length {
                what: "problem joints",
                got: problem.joints.len(),
                expected: n,
            }
            .into());
        }
        if !problem.loops.is_empty() && problem.loops.len() != loops.len() {
            return Err(DynamicsError::Length {
                what: "problem loop joints",
                got: problem.loops.len(),
                expected: loops.len(),
            }
            .into());
        }
        // Each loop joint's choice; a fixed loop joint has neither θ̈ nor τ.
        let modes: Vec<TreeJoint> = (0..loops.len())
            .map(|k| problem.loops.get(k).copied().unwrap_or(TreeJoint::Free))
            .collect();
        let loop_qdd_var = |k: usize| loops[k].movable() && !modes[k].qdd_known();
        let loop_tau_var = |k: usize| loops[k].movable() && !modes[k].tau_known();
        for l in loops {
            for b in [l.parent, l.child].into_iter().flatten() {
                if b >= n {
                    return Err(LoopError::Spec {
                        name: l.name.clone(),
                        why: format!("body index {b} out of range"),
                    });
                }
            }
            if l.parent == l.child {
                return Err(LoopError::Spec {
                    name: l.name.clone(),
                    why: "both sides on the same body".into(),
                });
            }
        }
        let zeros = vec![0.0; n];
        let world_T_body0 = robot
            .forward_kinematics(&zeros)
            .map_err(DynamicsError::from)?;
        // Closure rows.
        let mut rows_info = Vec::new();
        for l in loops {
            let detected = detect_plane(&loop_axes(robot, l, &world_T_body0));
            let normal = match l.plane {
                PlaneMode::Spatial => None,
                PlaneMode::Normal(nw) => {
                    if nw.norm() < 1e-12 {
                        return Err(LoopError::Spec {
                            name: l.name.clone(),
                            why: "zero plane normal".into(),
                        });
                    }
                    let nw = nw.normalize();
                    // The normal must be the loop's plane: revolute axes along it, prismatic
                    // ones across it, to PLANE_OVERRIDE_TOL (looser than detection's 1e-9, for
                    // files rounded to a few digits) — otherwise the planar rows are wrong.
                    let off = (loop_axes(robot, l, &world_T_body0).iter())
                        .map(|(rev, a)| {
                            let a = a.normalize();
                            if *rev {
                                a.cross(&nw).norm()
                            } else {
                                a.dot(&nw).abs()
                            }
                        })
                        .fold(0.0f64, f64::max);
                    if off > PLANE_OVERRIDE_TOL {
                        return Err(LoopError::Spec {
                            name: l.name.clone(),
                            why: format!(
                                "the given plane normal [{:.6}, {:.6}, {:.6}] is not the plane of \
                                 the loop: a joint axis is {off:.3e} (sine of the angle) off \
                                 (> {PLANE_OVERRIDE_TOL:.0e}); revolute axes must be along the \
                                 normal, prismatic ones across it",
                                nw.x, nw.y, nw.z
                            ),
                        });
                    }
                    Some(nw)
                }
                PlaneMode::Auto => detected,
            };
            let (sel, perp) = match normal {
                None => {
                    let sel: Vec<Vec6> = (0..6).map(|k| Vec6::ith(k, 1.0)).collect();
                    (sel, Vec::new())
                }
                Some(nw) => {
                    // Normal in C (constant for a planar mechanism; taken at q = 0).
                    let w_R_b = l.child.map_or(Mat3::identity(), |b| world_T_body0[b].rot);
                    let nc = (w_R_b * l.child_T_joint.rot).transpose() * nw;
                    let (e1, e2) = unit_perp(&nc);
                    let z = Vec3::zeros();
                    (
                        vec![row(nc, z), row(z, e1), row(z, e2)],
                        vec![row(e1, z), row(e2, z), row(z, nc)],
                    )
                }
            };
            let hint = if l.plane == PlaneMode::Spatial {
                detected
            } else {
                None
            };
            rows_info.push((normal, sel, perp, hint));
        }
        let loop_dof: usize = loops.iter().filter(|l| l.movable()).count();
        let closure_rows: usize = rows_info.iter().map(|r| r.1.len()).sum();
        let mobility = (n + loop_dof) as i64 - closure_rows as i64;
        let given = problem.joints.iter().filter(|j| j.qdd_known()).count()
            + (0..loops.len())
                .filter(|&k| loops[k].movable() && modes[k].qdd_known())
                .count();
        let unknown_tau = problem.joints.iter().filter(|j| !j.tau_known()).count()
            + (0..loops.len()).filter(|&k| loop_tau_var(k)).count();
        let needed = (given as i64).min(mobility.max(0)) as usize;
        if unknown_tau < needed {
            let names: Vec<String> = loops.iter().map(|l| format!("\"{}\"", l.name)).collect();
            return Err(LoopError::UnderActuated {
                loops: names.join(", "),
                unknown: unknown_tau,
                given,
                needed,
                mobility,
            });
        }
        let redundant = unknown_tau > needed;

        // Variables.
        let mut graph = Graph::new();
        let mut twist_accel = Vec::with_capacity(n);
        let mut wrench = Vec::with_capacity(n);
        let mut qdd = Vec::with_capacity(n);
        let mut tau = Vec::with_capacity(n);
        for (i, j) in problem.joints.iter().enumerate() {
            twist_accel.push(graph.add_variable(format!("Vdot[{}]", i + 1), 6));
            wrench.push(graph.add_variable(format!("F[{}]", i + 1), 6));
            qdd.push((!j.qdd_known()).then(|| graph.add_variable(format!("qdd[{}]", i + 1), 1)));
            tau.push((!j.tau_known()).then(|| graph.add_variable(format!("tau[{}]", i + 1), 1)));
        }
        let mut loop_vars_pre = Vec::new();
        for k in 0..loops.len() {
            let w = graph.add_variable(format!("Floop[{}]", k + 1), 6);
            let q = loop_qdd_var(k).then(|| graph.add_variable(format!("qdd_loop[{}]", k + 1), 1));
            let t = loop_tau_var(k).then(|| graph.add_variable(format!("tau_loop[{}]", k + 1), 1));
            loop_vars_pre.push((w, q, t));
        }
        let err = |e: ElimError| {
            LoopError::from(DynamicsError::Elim {
                context: format!("building the loop graph of robot \"{}\"", robot.name),
                source: e,
            })
        };
        // Tree factors.
        let mut body_loops: Vec<Vec<(usize, usize, f64)>> = vec![Vec::new(); n];
        let mut accel_factor = Vec::with_capacity(n);
        let mut wrench_factor = Vec::with_capacity(n);
        let mut torque_factor = Vec::with_capacity(n);
        let mut soft_tau = Vec::new();
        for i in 0..n {
            let mut blocks = vec![(twist_accel[i], BlockKind::Identity)];
            if let Some(p) = robot.joints[i].parent {
                blocks.push((twist_accel[p], BlockKind::Dense));
            }
            if let Some(v) = qdd[i] {
                blocks.push((v, BlockKind::Dense));
            }
            accel_factor.push(
                graph
                    .add_factor(FactorKind::Hard, 6, &blocks)
                    .map_err(err)?,
            );
            let mut blocks = vec![(wrench[i], BlockKind::NegIdentity)];
            for &c in &robot.bodies[i].children {
                blocks.push((wrench[c], BlockKind::Dense));
            }
            for (k, l) in loops.iter().enumerate() {
                for (side, sign) in [(l.parent, 1.0), (l.child, -1.0)] {
                    if side == Some(i) {
                        body_loops[i].push((k, blocks.len(), sign));
                        blocks.push((loop_vars_pre[k].0, BlockKind::Dense));
                    }
                }
            }
            blocks.push((twist_accel[i], BlockKind::Dense));
            wrench_factor.push(
                graph
                    .add_factor(FactorKind::Hard, 6, &blocks)
                    .map_err(err)?,
            );
            let mut blocks = vec![(wrench[i], BlockKind::Dense)];
            if let Some(t) = tau[i] {
                blocks.push((t, BlockKind::NegIdentity));
            }
            torque_factor.push(
                graph
                    .add_factor(FactorKind::Hard, 1, &blocks)
                    .map_err(err)?,
            );
            if redundant {
                if let Some(t) = tau[i] {
                    soft_tau.push(
                        graph
                            .add_factor(FactorKind::Soft, 1, &[(t, BlockKind::Identity)])
                            .map_err(err)?,
                    );
                }
            }
        }
        // Loop factors.
        let mut loop_vars = Vec::new();
        for (k, (l, (normal, sel, perp, planar_but_spatial))) in
            loops.iter().zip(rows_info).enumerate()
        {
            let (w, q, t) = loop_vars_pre[k];
            let mut blocks = Vec::new();
            if let Some(b) = l.child {
                blocks.push((twist_accel[b], BlockKind::Dense));
            }
            if let Some(a) = l.parent {
                blocks.push((twist_accel[a], BlockKind::Dense));
            }
            if let Some(q) = q {
                blocks.push((q, BlockKind::Dense));
            }
            if blocks.is_empty() {
                return Err(LoopError::Spec {
                    name: l.name.clone(),
                    why: "a fixed joint between two world-fixed links".into(),
                });
            }
            let closure = graph
                .add_factor(FactorKind::Hard, sel.len(), &blocks)
                .map_err(err)?;
            let torque = if l.movable() {
                let mut blocks = vec![(w, BlockKind::Dense)];
                if let Some(t) = t {
                    blocks.push((t, BlockKind::NegIdentity));
                }
                Some(
                    graph
                        .add_factor(FactorKind::Hard, 1, &blocks)
                        .map_err(err)?,
                )
            } else {
                None
            };
            if redundant {
                if let Some(t) = t {
                    soft_tau.push(
                        graph
                            .add_factor(FactorKind::Soft, 1, &[(t, BlockKind::Identity)])
                            .map_err(err)?,
                    );
                }
            }
            let planar = if perp.is_empty() {
                None
            } else {
                Some(
                    graph
                        .add_factor(FactorKind::Hard, perp.len(), &[(w, BlockKind::Dense)])
                        .map_err(err)?,
                )
            };
            loop_vars.push(LoopVars {
                spec: l.clone(),
                mode: modes[k],
                sel,
                perp,
                normal,
                planar_but_spatial,
                wrench: w,
                qdd: q,
                tau: t,
                closure,
                torque,
                planar,
            });
        }
        let mut roles = vec![FactorRole::MinNorm(VarId(0)); graph.num_factors()];
        for i in 0..n {
            roles[accel_factor[i].0] = FactorRole::Accel(i);
            roles[wrench_factor[i].0] = FactorRole::Wrench(i);
            roles[torque_factor[i].0] = FactorRole::Torque(i);
        }
        for (k, l) in loop_vars.iter().enumerate() {
            roles[l.closure.0] = FactorRole::Closure(k);
            if let Some(f) = l.torque {
                roles[f.0] = FactorRole::LoopTorque(k);
            }
            if let Some(f) = l.planar {
                roles[f.0] = FactorRole::Planar(k);
            }
        }
        for &f in &soft_tau {
            let (v, _) = graph
                .factor_blocks(f)
                .next()
                .expect("a soft τ factor has a block");
            roles[f.0] = FactorRole::MinNorm(v);
        }
        Ok(LoopDynamicsGraph {
            roles,
            robot: robot.clone(),
            problem: LoopProblem {
                loops: modes,
                ..problem
            },
            graph,
            twist_accel,
            wrench,
            qdd,
            tau,
            accel_factor,
            wrench_factor,
            torque_factor,
            soft_tau,
            body_loops,
            loops: loop_vars,
            mobility,
        })
    }

    /// The robot (spanning tree).
    pub fn robot(&self) -> &Robot {
        &self.robot
    }
    /// The problem.
    pub fn problem(&self) -> &LoopProblem {
        &self.problem
    }
    /// The generic factor graph.
    pub fn graph(&self) -> &Graph {
        &self.graph
    }
    /// Grübler mobility `n_tree + Σ dof_k − Σ closure rows`.
    pub fn mobility(&self) -> i64 {
        self.mobility
    }
    /// Whether the torques are the minimum-norm ones (redundant actuation, soft factors).
    pub fn is_min_norm(&self) -> bool {
        !self.soft_tau.is_empty()
    }
    /// The plane normal (world axes) of loop `k` if it is treated as planar.
    pub fn loop_plane(&self, k: usize) -> Option<Vec3> {
        self.loops[k].normal
    }
    /// The equation factor `f` stands for.
    pub fn factor_role(&self, f: FactorId) -> FactorRole {
        self.roles[f.0]
    }
    /// What is given at loop joint `k` (see [`LoopProblem::loops`]).
    pub fn loop_mode(&self, k: usize) -> TreeJoint {
        self.loops[k].mode
    }
    /// Number of closure rows of loop `k` (3 planar, 6 spatial).
    pub fn closure_rows(&self, k: usize) -> usize {
        self.loops[k].sel.len()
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
    /// `V̇_i`, `F_i` of every tree body.
    pub fn tree_vars(&self) -> (&[VarId], &[VarId]) {
        (&self.twist_accel, &self.wrench)
    }

    /// Symbolic elimination under a generic ordering method (natural, colamd, amd, nd, md or a
    /// custom list of this graph's variables).
    pub fn plan(&self, method: &elim::OrderingMethod) -> Result<LoopDynamicsPlan, LoopError> {
        let order = elim::ordering(&self.graph, method).map_err(|e| DynamicsError::Elim {
            context: format!("ordering {}", method.name()),
            source: e,
        })?;
        self.plan_with(&order, method.name())
    }

    /// Symbolic elimination under an explicit variable order.
    pub fn plan_with(
        &self,
        order: &elim::Ordering,
        name: &str,
    ) -> Result<LoopDynamicsPlan, LoopError> {
        let plan = Plan::new(&self.graph, order).map_err(|e| DynamicsError::Elim {
            context: format!(
                "planning the loop graph of \"{}\" with ordering {name}",
                self.robot.name
            ),
            source: e,
        })?;
        Ok(LoopDynamicsPlan {
            id: crate::graph::next_plan_id(),
            graph: self.clone(),
            plan,
            ordering_name: name.to_string(),
        })
    }
}

/// One symbolic elimination of a [`LoopDynamicsGraph`].
#[derive(Clone, Debug)]
pub struct LoopDynamicsPlan {
    /// Unique per plan (clones share it): workspaces carry it.
    id: u64,
    graph: LoopDynamicsGraph,
    plan: Plan,
    ordering_name: String,
}

/// Every quantity of a closed-loop solve.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoopOutput {
    /// The tree's joints, twists, twist accelerations and wrenches (as [`Output`]).
    pub tree: Output,
    /// Loop joint coordinates `θ_k` (from the tree state; 0 for fixed loop joints).
    pub loop_q: Vec<f64>,
    /// `θ̇_k`.
    pub loop_qd: Vec<f64>,
    /// `θ̈_k`.
    pub loop_qdd: Vec<f64>,
    /// Loop joint torques (0 when passive).
    pub loop_tau: Vec<f64>,
    /// `Floop[k]`: the wrench from the parent side onto the child side, about the loop joint
    /// frame `C`'s origin in `C`'s axes.
    pub loop_wrench: Vec<Twist>,
    /// `world_T_C` of every loop joint frame.
    pub world_T_loop: Vec<Pose>,
}

impl LoopOutput {
    /// Buffers for `n` tree joints and `loops` loop joints.
    pub fn new(n: usize, loops: usize) -> LoopOutput {
        let mut out = LoopOutput::default();
        out.reshape(n, loops);
        out
    }

    /// Resizes every vector (allocating only if the shape changes).
    fn reshape(&mut self, n: usize, loops: usize) {
        self.tree.reshape(n);
        self.loop_q.resize(loops, 0.0);
        self.loop_qd.resize(loops, 0.0);
        self.loop_qdd.resize(loops, 0.0);
        self.loop_tau.resize(loops, 0.0);
        self.loop_wrench.resize(loops, Twist::zeros());
        self.world_T_loop.resize(loops, Pose::identity());
    }

    /// `Floop[k]` about `C`'s origin in **world** axes: [moment; force] on the child side
    /// (the parent side receives the opposite).
    pub fn loop_wrench_world(&self, k: usize) -> Twist {
        let r = self.world_T_loop[k].rot;
        let f = &self.loop_wrench[k];
        let m = r * Vec3::new(f[0], f[1], f[2]);
        let fl = r * Vec3::new(f[3], f[4], f[5]);
        row(m, fl)
    }
}

/// Entry `j` of a q̈/τ vector that may stop after the tree joints (the loop joints then 0).
#[inline]
fn loop_value(v: &[f64], j: usize) -> f64 {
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

impl LoopDynamicsPlan {
    /// The graph.
    pub fn loop_graph(&self) -> &LoopDynamicsGraph {
        &self.graph
    }
    /// The elimination plan.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }
    /// The ordering's name.
    pub fn ordering_name(&self) -> &str {
        &self.ordering_name
    }

    /// Buffers for [`LoopDynamicsPlan::solve_into`].
    pub fn new_workspace(&self) -> LoopWorkspace {
        let gg = &self.graph.graph;
        LoopWorkspace {
            plan_id: self.id,
            values: gg.new_values(),
            elim: self.plan.new_workspace(),
            solution: vec![0.0; gg.solution_len()],
            world_T_body: vec![Pose::identity(); self.graph.robot.dof()],
        }
    }

    /// An output of the right shape for [`LoopDynamicsPlan::solve_into`].
    pub fn new_output(&self) -> LoopOutput {
        LoopOutput::new(self.graph.robot.dof(), self.graph.loops.len())
    }

    /// Solves one state (see [`LoopDynamicsPlan::solve_into`]).
    pub fn solve(&self, input: &Input) -> Result<LoopOutput, LoopError> {
        let mut ws = self.new_workspace();
        let mut out = self.new_output();
        self.solve_into(&mut ws, input, &mut out)?;
        Ok(out)
    }

    /// Solves one state: fills the factor values from (q, q̇, given q̈/τ, gravity, V̇_0), with
    /// the loop joints' `θ_k`, `θ̇_k` from the tree state, eliminates by the plan and
    /// back-substitutes. `input.qdd` is read where `q̈` is given, `input.tau` where `τ` is
    /// given (passive and forward joints). Allocates nothing when `ws` and `out` come from
    /// [`LoopDynamicsPlan::new_workspace`] and [`LoopDynamicsPlan::new_output`] (a wrongly
    /// shaped `out` is resized).
    pub fn solve_into(
        &self,
        ws: &mut LoopWorkspace,
        input: &Input,
        out: &mut LoopOutput,
    ) -> Result<(), LoopError> {
        let g = &self.graph;
        let gg = &g.graph;
        // A workspace of another plan is an error, not an out-of-bounds write (its elimination
        // arena is laid out for that plan's ordering even when the sizes below agree).
        if ws.plan_id != self.id {
            return Err(DynamicsError::ForeignWorkspace { what: "workspace" }.into());
        }
        for (what, got, expected) in [
            ("workspace values", ws.values.len(), gg.values_len()),
            ("workspace solution", ws.solution.len(), gg.solution_len()),
            ("workspace poses", ws.world_T_body.len(), g.robot.dof()),
        ] {
            if got != expected {
                return Err(DynamicsError::Length {
                    what,
                    got,
                    expected,
                }
                .into());
            }
        }
        out.reshape(g.robot.dof(), g.loops.len());
        g.fill(input, &mut ws.values, &mut ws.world_T_body, out)?;
        self.plan
            .solve_into(&ws.values, &mut ws.elim, &mut ws.solution)
            .map_err(|e| {
                let mut context = format!(
                    "closed-loop dynamics of robot \"{}\" (ordering {})",
                    g.robot.name, self.ordering_name
                );
                if matches!(e, ElimError::RankDeficient { .. }) {
                    for l in &g.loops {
                        if let Some(n) = l.planar_but_spatial {
                            context.push_str(&format!(
                                "; loop joint \"{}\" has the full 6-row (spatial) closure but its \
                                 loop is planar (normal [{:.3}, {:.3}, {:.3}]): 3 closure rows are \
                                 redundant and 3 components of its wrench undetermined; use the \
                                 planar closure (plane auto or a normal)",
                                l.spec.name, n.x, n.y, n.z
                            ));
                        }
                    }
                }
                DynamicsError::Elim { context, source: e }
            })?;
        let solution = &ws.solution;
        for i in 0..g.robot.dof() {
            let o = gg.var_offset(g.twist_accel[i]);
            out.tree.twist_accel[i] = Twist::from_column_slice(&solution[o..o + 6]);
            let o = gg.var_offset(g.wrench[i]);
            out.tree.wrench[i] = Twist::from_column_slice(&solution[o..o + 6]);
            out.tree.qdd[i] = g.qdd[i].map_or(input.qdd[i], |v| solution[gg.var_offset(v)]);
            out.tree.tau[i] = g.tau[i].map_or(input.tau[i], |v| solution[gg.var_offset(v)]);
        }
        for (k, l) in g.loops.iter().enumerate() {
            let o = gg.var_offset(l.wrench);
            out.loop_wrench[k] = Twist::from_column_slice(&solution[o..o + 6]);
            let n = g.robot.dof();
            let movable = l.spec.movable();
            out.loop_qdd[k] = match l.qdd {
                Some(v) => solution[gg.var_offset(v)],
                None if movable => loop_value(input.qdd, n + k),
                None => 0.0,
            };
            out.loop_tau[k] = match l.tau {
                Some(v) => solution[gg.var_offset(v)],
                None if movable => loop_value(input.tau, n + k),
                None => 0.0,
            };
        }
        Ok(())
    }
}

/// Buffers of [`LoopDynamicsPlan::solve_into`]: the factor values, the elimination arena, the
/// flat solution and the bodies' world poses.
#[derive(Clone, Debug)]
pub struct LoopWorkspace {
    /// The plan it was made for.
    plan_id: u64,
    values: Vec<f64>,
    elim: elim::Workspace,
    solution: Vec<f64>,
    world_T_body: Vec<Pose>,
}

impl LoopWorkspace {
    /// The factor values of the last solve (layout of [`LoopDynamicsGraph::graph`]).
    pub fn values(&self) -> &[f64] {
        &self.values
    }
    /// The flat solution of the last solve (see [`elim::Graph::var_offset`]).
    pub fn solution(&self) -> &[f64] {
        &self.solution
    }
}

impl LoopDynamicsGraph {
    /// The numeric factor values of one state (layout of [`LoopDynamicsGraph::graph`]), with
    /// the kinematic part of the output (twists, `θ_k`, `θ̇_k`, loop frames) — the linear
    /// system [`LoopDynamicsPlan::solve`] eliminates, for inspection or for solving it by
    /// other means (e.g. `Graph::dense`).
    pub fn values(&self, input: &Input) -> Result<(Vec<f64>, LoopOutput), LoopError> {
        let mut values = self.graph.new_values();
        let mut world_T_body = vec![Pose::identity(); self.robot.dof()];
        let mut out = LoopOutput::new(self.robot.dof(), self.loops.len());
        self.fill(input, &mut values, &mut world_T_body, &mut out)?;
        Ok((values, out))
    }

    /// Writes every non-constant factor value (eqs. 4–7 on the tree, the loop factors) for
    /// one state, and the twists and loop joint coordinates into `out`.
    fn fill(
        &self,
        input: &Input,
        values: &mut [f64],
        world_T_body: &mut [Pose],
        out: &mut LoopOutput,
    ) -> Result<(), LoopError> {
        let g = self;
        let robot = &g.robot;
        let gg = &g.graph;
        let n = robot.dof();
        robot
            .check_vector("q", input.q)
            .map_err(DynamicsError::from)?;
        robot
            .check_vector("qd", input.qd)
            .map_err(DynamicsError::from)?;
        let nl = g.loops.len();
        for (what, v) in [("qdd", input.qdd), ("tau", input.tau)] {
            // The tree joints, optionally followed by the loop joints.
            if v.len() != n && v.len() != n + nl {
                return Err(DynamicsError::Length {
                    what,
                    got: v.len(),
                    expected: n + nl,
                }
                .into());
            }
        }
        if let Some(e) = input.ext {
            if e.len() != n {
                return Err(DynamicsError::Length {
                    what: "external wrenches",
                    got: e.len(),
                    expected: n,
                }
                .into());
            }
        }
        // Tree: kinematics (4) and the values of (5)–(7), as in `DynamicsGraph`.
        for i in 0..n {
            let joint = &robot.joints[i];
            let mode = g.problem.joints[i];
            let parent_T_body = robot.joint_transform(i, input.q[i]);
            let body_T_parent = parent_T_body.inverse();
            let joint_twist = joint.screw_axis * input.qd[i];
            let twist = match joint.parent {
                None => joint_twist,
                Some(p) => body_T_parent.act_twist(&out.tree.twist[p]) + joint_twist,
            };
            world_T_body[i] = match joint.parent {
                None => parent_T_body,
                Some(p) => world_T_body[p].compose(&parent_T_body),
            };
            out.tree.twist[i] = twist;
            let f = g.accel_factor[i];
            let mut rhs = ad_mul(&twist, &joint_twist);
            let mut k = 1;
            match joint.parent {
                Some(_) => {
                    put6(
                        &mut values[gg.block_range(f, 1)],
                        &body_T_parent.adjoint(),
                        -1.0,
                    );
                    k += 1;
                }
                None => rhs += body_T_parent.act_twist(&input.base_accel),
            }
            if mode.qdd_known() {
                rhs += joint.screw_axis * input.qdd[i];
            } else {
                for (d, a) in values[gg.block_range(f, k)]
                    .iter_mut()
                    .zip(joint.screw_axis.iter())
                {
                    *d = -a;
                }
            }
            values[gg.rhs_range(f)].copy_from_slice(rhs.as_slice());
            // Ad(T_{i,p})ᵀ on F_i in the parent's wrench factor.
            if let Some(p) = joint.parent {
                let pos = robot.bodies[p]
                    .children
                    .iter()
                    .position(|&c| c == i)
                    .unwrap();
                let ad = body_T_parent.adjoint();
                put6(
                    &mut values[gg.block_range(g.wrench_factor[p], 1 + pos)],
                    &ad.transpose(),
                    1.0,
                );
            }
            let inertia = &robot.bodies[i].inertia;
            let f = g.wrench_factor[i];
            let last = gg.factor_blocks(f).count() - 1;
            put6(&mut values[gg.block_range(f, last)], &inertia.matrix(), 1.0);
            let gb = world_T_body[i].rot.transpose() * input.gravity;
            let gravity_twist = row(Vec3::zeros(), gb);
            let mut rhs = ad_transpose_mul(&twist, &inertia.mul_twist(&twist))
                + inertia.mul_twist(&gravity_twist);
            if let Some(e) = input.ext {
                rhs += e[i];
            }
            values[gg.rhs_range(f)].copy_from_slice(rhs.as_slice());
            let f = g.torque_factor[i];
            values[gg.block_range(f, 0)].copy_from_slice(joint.screw_axis.as_slice());
            values[gg.rhs_range(f).start] = if mode.tau_known() { input.tau[i] } else { 0.0 };
        }
        // Loops.
        let pose_of = |b: Option<usize>| b.map_or(Pose::identity(), |b| world_T_body[b]);
        let twist_of = |b: Option<usize>| b.map_or(Twist::zeros(), |b| out.tree.twist[b]);
        for (k, l) in g.loops.iter().enumerate() {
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
                let P_T_C = C_T_P.inverse();
                let w = Vec3::new(aa[0], aa[1], aa[2]);
                let theta = if w.norm() > 1e-12 {
                    let r = &P_T_C.rot;
                    let vee = Vec3::new(
                        r[(2, 1)] - r[(1, 2)],
                        r[(0, 2)] - r[(2, 0)],
                        r[(1, 0)] - r[(0, 1)],
                    ) * 0.5;
                    (vee.dot(&w) / w.norm()).atan2((r.trace() - 1.0) * 0.5)
                } else {
                    P_T_C.trans.dot(&Vec3::new(aa[3], aa[4], aa[5])) / aa.norm_squared()
                };
                (theta, qd)
            } else {
                (0.0, 0.0)
            };
            out.loop_q[k] = theta;
            out.loop_qd[k] = theta_d;
            out.world_T_loop[k] = w_T_C;
            // Closure: S[Ad(C_T_b) V̇_b − Ad(C_T_a) V̇_a − A θ̈] = S ad(V_C) A θ̇.
            let f = l.closure;
            let mut rhs6 = ad_mul(&v_c, &(aa * theta_d));
            let base_c = C_T_w.act_twist(&input.base_accel);
            let mut blk = 0;
            match s.child {
                Some(_) => {
                    put_rows(
                        &mut values[gg.block_range(f, blk)],
                        &l.sel,
                        &C_T_b.adjoint(),
                        1.0,
                    );
                    blk += 1;
                }
                None => rhs6 -= base_c,
            }
            match s.parent {
                Some(_) => {
                    put_rows(
                        &mut values[gg.block_range(f, blk)],
                        &l.sel,
                        &C_T_a.adjoint(),
                        -1.0,
                    );
                    blk += 1;
                }
                None => rhs6 += base_c,
            }
            if l.qdd.is_some() {
                let r = gg.block_range(f, blk);
                for (i, srow) in l.sel.iter().enumerate() {
                    values[r.start + i] = -srow.dot(&aa);
                }
            } else if s.movable() {
                // θ̈_k given: −A θ̈_k moves to the right-hand side.
                rhs6 += aa * loop_value(input.qdd, n + k);
            }
            let r = gg.rhs_range(f);
            for (i, srow) in l.sel.iter().enumerate() {
                values[r.start + i] = srow.dot(&rhs6);
            }
            // Floop in the wrench balances: +Ad(C_T_a)ᵀ (parent), −Ad(C_T_b)ᵀ (child).
            for (side, m, want) in [
                (s.parent, C_T_a.adjoint(), 1.0),
                (s.child, C_T_b.adjoint(), -1.0),
            ] {
                if let Some(b) = side {
                    let &(_, bi, sign) = g.body_loops[b]
                        .iter()
                        .find(|(kk, _, sg)| *kk == k && *sg == want)
                        .expect("loop block");
                    put6(
                        &mut values[gg.block_range(g.wrench_factor[b], bi)],
                        &m.transpose(),
                        sign,
                    );
                }
            }
            if let Some(f) = l.torque {
                values[gg.block_range(f, 0)].copy_from_slice(aa.as_slice());
                // (7): τ_k when given (0 for a passive loop joint), else τ_k is a variable.
                values[gg.rhs_range(f).start] = if l.tau.is_some() {
                    0.0
                } else {
                    loop_value(input.tau, n + k)
                };
            }
            if let Some(f) = l.planar {
                let r = gg.block_range(f, 0);
                let rows = l.perp.len();
                for (i, p) in l.perp.iter().enumerate() {
                    for c in 0..6 {
                        values[r.start + i + rows * c] = p[c];
                    }
                }
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Consistent states (assembly)
// ---------------------------------------------------------------------------------------------

/// Largest closure violation (position or velocity) that counts as closed.
pub const ASSEMBLY_TOL: f64 = 1e-9;

/// Solves the square or overdetermined system `a x = b` (`a` row-major, `rows × cols`) by
/// Gaussian elimination with partial pivoting (on the normal equations if `rows > cols`).
/// `None` if `rows < cols` or the matrix is (numerically) rank deficient.
fn dense_solve(a: &[f64], b: &[f64], rows: usize, cols: usize) -> Option<Vec<f64>> {
    if rows < cols {
        return None;
    }
    let n = cols;
    let (mut m, mut r) = if rows == cols {
        (a.to_vec(), b.to_vec())
    } else {
        let mut m = vec![0.0; n * n];
        let mut r = vec![0.0; n];
        for i in 0..n {
            for j in 0..n {
                m[i * n + j] = (0..rows).map(|k| a[k * n + i] * a[k * n + j]).sum();
            }
            r[i] = (0..rows).map(|k| a[k * n + i] * b[k]).sum();
        }
        (m, r)
    };
    let scale = m.iter().fold(0.0f64, |s, x| s.max(x.abs())).max(1e-300);
    for c in 0..n {
        let p = (c..n).max_by(|&x, &y| m[x * n + c].abs().total_cmp(&m[y * n + c].abs()))?;
        if m[p * n + c].abs() <= 1e-12 * scale {
            return None;
        }
        for j in 0..n {
            m.swap(c * n + j, p * n + j);
        }
        r.swap(c, p);
        for i in c + 1..n {
            let f = m[i * n + c] / m[c * n + c];
            if f != 0.0 {
                for j in c..n {
                    m[i * n + j] -= f * m[c * n + j];
                }
                r[i] -= f * r[c];
            }
        }
    }
    let mut x = vec![0.0; n];
    for c in (0..n).rev() {
        let s: f64 = (c + 1..n).map(|j| m[c * n + j] * x[j]).sum();
        x[c] = (r[c] - s) / m[c * n + c];
    }
    Some(x)
}

impl LoopDynamicsGraph {
    fn loop_frames(&self, k: usize, world_T_body: &[Pose]) -> (Pose, Pose) {
        let s = &self.loops[k].spec;
        let pose_of = |b: Option<usize>| b.map_or(Pose::identity(), |b| world_T_body[b]);
        let w_T_P = pose_of(s.parent).compose(&s.parent_T_joint);
        let w_T_C = pose_of(s.child).compose(&s.child_T_joint);
        (w_T_P, w_T_C)
    }

    /// The loop joint coordinate `θ_k` at tree positions `q` (as in [`LoopOutput::loop_q`]).
    fn loop_theta(&self, k: usize, world_T_body: &[Pose]) -> f64 {
        let s = &self.loops[k].spec;
        if !s.movable() {
            return 0.0;
        }
        let (w_T_P, w_T_C) = self.loop_frames(k, world_T_body);
        let p_T_c = w_T_P.inv_compose(&w_T_C);
        let aa = s.screw_axis;
        let w = Vec3::new(aa[0], aa[1], aa[2]);
        if w.norm() > 1e-12 {
            let r = &p_T_c.rot;
            let vee = Vec3::new(
                r[(2, 1)] - r[(1, 2)],
                r[(0, 2)] - r[(2, 0)],
                r[(1, 0)] - r[(0, 1)],
            ) * 0.5;
            (vee.dot(&w) / w.norm()).atan2((r.trace() - 1.0) * 0.5)
        } else {
            p_T_c.trans.dot(&Vec3::new(aa[3], aa[4], aa[5])) / aa.norm_squared()
        }
    }

    /// Position closure residual of loop `k` (its closure rows `S`) at `world_T_body` and loop
    /// joint coordinate `theta`: the rotation vector (small-angle `vee`) and translation of
    /// `exp([A] θ)⁻¹ P_T_C`, which is the identity when the loop is closed.
    fn position_residual(&self, k: usize, world_T_body: &[Pose], theta: f64) -> Vec<f64> {
        let l = &self.loops[k];
        let (w_T_P, w_T_C) = self.loop_frames(k, world_T_body);
        let p_T_c = w_T_P.inv_compose(&w_T_C);
        let err = if l.spec.movable() {
            fgdyn_spatial::screw_exp(&l.spec.screw_axis, theta)
                .inverse()
                .compose(&p_T_c)
        } else {
            p_T_c
        };
        let r = &err.rot;
        let e = row(
            Vec3::new(
                r[(2, 1)] - r[(1, 2)],
                r[(0, 2)] - r[(2, 0)],
                r[(1, 0)] - r[(0, 1)],
            ) * 0.5,
            err.trans,
        );
        l.sel.iter().map(|s| s.dot(&e)).collect()
    }

    /// Velocity closure residual of loop `k`: `S (V_C − Ad(C_T_a) V_a − A θ̇)` in `C`.
    fn velocity_residual(
        &self,
        k: usize,
        world_T_body: &[Pose],
        twist: &[Twist],
        theta_d: f64,
    ) -> Vec<f64> {
        let l = &self.loops[k];
        let s = &l.spec;
        let (w_T_P, w_T_C) = self.loop_frames(k, world_T_body);
        let c_T_p = w_T_C.inv_compose(&w_T_P);
        let c_T_a = c_T_p.compose(&s.parent_T_joint.inverse());
        let c_T_b = s.child_T_joint.inverse();
        let twist_of = |b: Option<usize>| b.map_or(Twist::zeros(), |b| twist[b]);
        let rel = c_T_b.act_twist(&twist_of(s.child))
            - c_T_a.act_twist(&twist_of(s.parent))
            - s.screw_axis * theta_d;
        l.sel.iter().map(|r| r.dot(&rel)).collect()
    }

    fn body_twists(&self, q: &[f64], qd: &[f64]) -> Vec<Twist> {
        let robot = &self.robot;
        let mut twist = vec![Twist::zeros(); robot.dof()];
        for i in 0..robot.dof() {
            let joint = &robot.joints[i];
            let jt = joint.screw_axis * qd[i];
            twist[i] = match joint.parent {
                None => jt,
                Some(p) => {
                    robot
                        .joint_transform(i, q[i])
                        .inverse()
                        .act_twist(&twist[p])
                        + jt
                }
            };
        }
        twist
    }

    /// The largest position closure violation of every loop at tree positions `q` (with each
    /// loop joint's `θ_k` read from the tree state).
    pub fn closure_violation(&self, q: &[f64]) -> Result<Vec<f64>, LoopError> {
        let w = self
            .robot
            .forward_kinematics(q)
            .map_err(DynamicsError::from)?;
        Ok((0..self.loops.len())
            .map(|k| {
                let th = self.loop_theta(k, &w);
                self.position_residual(k, &w, th)
                    .iter()
                    .fold(0.0f64, |m, x| m.max(x.abs()))
            })
            .collect())
    }

    /// A consistent state from a partial one: `q[j]`/`qd[j]` = `None` are unknown (dependent)
    /// tree coordinates, solved from the closures with the given ones fixed: Gauss-Newton (step
    /// limited to 0.5) on the position closure, with the unknown `q` and the loop joint
    /// coordinates as unknowns, then a linear solve of the velocity closure. The position solve
    /// follows the branch of the model's configuration at `q = 0` (assembled, as in SDFormat):
    /// the given `q` are moved from 0 to their values in steps of at most 0.1 with a Newton
    /// solve at each (continuation); if that fails, Newton starts from 0 for the unknown `q`.
    /// The closure rows are those of the dynamics (3 of a planar loop, 6 of a spatial one).
    ///
    /// Errors ([`LoopError::Spec`] naming the loop joint with the largest violation): the given
    /// values violate a closure by more than [`ASSEMBLY_TOL`], Newton does not converge (no
    /// assembly near the start), or the unknowns are not determined by the closures (more
    /// unknowns than independent closure rows).
    pub fn assemble(
        &self,
        q: &[Option<f64>],
        qd: &[Option<f64>],
    ) -> Result<(Vec<f64>, Vec<f64>), LoopError> {
        let n = self.robot.dof();
        for (what, v) in [("q", q), ("qd", qd)] {
            if v.len() != n {
                return Err(DynamicsError::Length {
                    what,
                    got: v.len(),
                    expected: n,
                }
                .into());
            }
        }
        let nl = self.loops.len();
        let rows: usize = self.loops.iter().map(|l| l.sel.len()).sum();
        let unknown_q: Vec<usize> = (0..n).filter(|&j| q[j].is_none()).collect();
        let movable: Vec<usize> = (0..nl).filter(|&k| self.loops[k].spec.movable()).collect();
        let cols = unknown_q.len() + movable.len();
        let names = |idx: &[usize]| -> String {
            idx.iter()
                .map(|&j| self.robot.joints[j].name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let loop_err = |k: usize, why: String| LoopError::Spec {
            name: self.loops[k].spec.name.clone(),
            why,
        };
        // Unknowns x = [q_unknown; θ_movable].
        let mut qv: Vec<f64> = q.iter().map(|x| x.unwrap_or(0.0)).collect();
        let w0 = self
            .robot
            .forward_kinematics(&qv)
            .map_err(DynamicsError::from)?;
        let mut theta: Vec<f64> = (0..nl).map(|k| self.loop_theta(k, &w0)).collect();
        let residual = |qv: &[f64], theta: &[f64]| -> Result<Vec<f64>, LoopError> {
            let w = self
                .robot
                .forward_kinematics(qv)
                .map_err(DynamicsError::from)?;
            let mut r = Vec::with_capacity(rows);
            for (k, &th) in theta.iter().enumerate() {
                r.extend(self.position_residual(k, &w, th));
            }
            Ok(r)
        };
        let per_loop = |r: &[f64]| -> Vec<f64> {
            let mut out = Vec::with_capacity(nl);
            let mut o = 0;
            for l in &self.loops {
                let m = r[o..o + l.sel.len()]
                    .iter()
                    .fold(0.0f64, |m, x| m.max(x.abs()));
                out.push(m);
                o += l.sel.len();
            }
            out
        };
        let worst = |v: &[f64]| -> (usize, f64) {
            v.iter().enumerate().fold(
                (0, 0.0f64),
                |(bk, bm), (k, &m)| if m > bm { (k, m) } else { (bk, bm) },
            )
        };
        #[derive(PartialEq)]
        enum Newton {
            Converged,
            Failed,
            Singular,
        }
        // Gauss-Newton on the unknown q and θ, from (qv, theta); step limited to 0.5.
        let newton = |qv: &mut [f64], theta: &mut [f64]| -> Result<(Newton, Vec<f64>), LoopError> {
            let h = 1e-7;
            let mut r = residual(qv, theta)?;
            let mut converged = false;
            for _ in 0..100 {
                let norm = r.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                if norm < 1e-14 {
                    converged = true;
                    break;
                }
                // Central-difference Jacobian, row-major rows × cols.
                let mut jac = vec![0.0; rows * cols];
                for c in 0..cols {
                    let (mut qp, mut tp) = (qv.to_vec(), theta.to_vec());
                    let (mut qm, mut tm) = (qv.to_vec(), theta.to_vec());
                    if c < unknown_q.len() {
                        qp[unknown_q[c]] += h;
                        qm[unknown_q[c]] -= h;
                    } else {
                        tp[movable[c - unknown_q.len()]] += h;
                        tm[movable[c - unknown_q.len()]] -= h;
                    }
                    let (rp, rm) = (residual(&qp, &tp)?, residual(&qm, &tm)?);
                    for i in 0..rows {
                        jac[i * cols + c] = (rp[i] - rm[i]) / (2.0 * h);
                    }
                }
                let neg: Vec<f64> = r.iter().map(|x| -x).collect();
                let Some(mut dx) = dense_solve(&jac, &neg, rows, cols) else {
                    return Ok((Newton::Singular, r));
                };
                let step = dx.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                if step > 0.5 {
                    dx.iter_mut().for_each(|x| *x *= 0.5 / step);
                }
                for (c, d) in dx.iter().enumerate() {
                    if c < unknown_q.len() {
                        qv[unknown_q[c]] += d;
                    } else {
                        theta[movable[c - unknown_q.len()]] += d;
                    }
                }
                let r_new = residual(qv, theta)?;
                if step < 1e-15 {
                    converged = r_new.iter().all(|x| x.abs() <= ASSEMBLY_TOL);
                    r = r_new;
                    break;
                }
                r = r_new;
            }
            converged = converged || r.iter().all(|x| x.abs() <= 1e-12);
            Ok((
                if converged {
                    Newton::Converged
                } else {
                    Newton::Failed
                },
                r,
            ))
        };
        let r;
        if cols > 0 && nl > 0 {
            // Continuation: move the given q from 0 (the model's assembled configuration) to
            // their values in steps of at most 0.1, Newton at each step, so that the assembly
            // stays on the branch of q = 0; if that fails, Newton straight from the start.
            let target = qv.clone();
            let theta0 = theta.clone();
            let reach = target.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let steps = ((reach / 0.1).ceil() as usize).clamp(1, 1000);
            let mut status = Newton::Failed;
            let mut rr = Vec::new();
            if steps > 1 && !unknown_q.is_empty() {
                qv.iter_mut().for_each(|x| *x = 0.0);
                let w = self
                    .robot
                    .forward_kinematics(&qv)
                    .map_err(DynamicsError::from)?;
                theta = (0..nl).map(|k| self.loop_theta(k, &w)).collect();
                for step in 1..=steps {
                    let s = step as f64 / steps as f64;
                    for j in 0..n {
                        if q[j].is_some() {
                            qv[j] = target[j] * s;
                        }
                    }
                    (status, rr) = newton(&mut qv, &mut theta)?;
                    if status != Newton::Converged {
                        break;
                    }
                }
            }
            if status != Newton::Converged {
                qv.copy_from_slice(&target);
                theta.copy_from_slice(&theta0);
                (status, rr) = newton(&mut qv, &mut theta)?;
            }
            r = rr;
            if status == Newton::Singular && !unknown_q.is_empty() {
                let (k, _) = worst(&per_loop(&r));
                return Err(loop_err(
                    k,
                    format!(
                        "cannot assemble the state: the omitted q ({}) are not determined by \
                         the loop closures ({rows} closure rows, {cols} unknowns with the loop \
                         joint coordinates; singular closure Jacobian)",
                        names(&unknown_q)
                    ),
                ));
            }
            let converged = status == Newton::Converged;
            let (k, m) = worst(&per_loop(&r));
            if (!converged || m > ASSEMBLY_TOL) && unknown_q.is_empty() {
                return Err(loop_err(
                    k,
                    format!("the given q violate the loop closure by {m:.3e} (> {ASSEMBLY_TOL:e})"),
                ));
            }
            if !converged || m > ASSEMBLY_TOL {
                return Err(loop_err(
                    k,
                    format!(
                        "cannot assemble the state: Newton on the omitted q ({}) ends with a \
                         closure violation of {m:.3e} (> {ASSEMBLY_TOL:e}); the given q admit no \
                         assembly near the start",
                        names(&unknown_q)
                    ),
                ));
            }
        } else {
            let w = self
                .robot
                .forward_kinematics(&qv)
                .map_err(DynamicsError::from)?;
            let (k, m) = worst(
                &(0..nl)
                    .map(|k| {
                        self.position_residual(k, &w, theta[k])
                            .iter()
                            .fold(0.0f64, |m, x| m.max(x.abs()))
                    })
                    .collect::<Vec<_>>(),
            );
            if m > ASSEMBLY_TOL {
                return Err(loop_err(
                    k,
                    format!("the given q violate the loop closure by {m:.3e} (> {ASSEMBLY_TOL:e})"),
                ));
            }
        }
        // Velocity: linear in [qd_unknown; θ̇_movable].
        let w = self
            .robot
            .forward_kinematics(&qv)
            .map_err(DynamicsError::from)?;
        let unknown_qd: Vec<usize> = (0..n).filter(|&j| qd[j].is_none()).collect();
        let vcols = unknown_qd.len() + movable.len();
        let vres = |qdv: &[f64], thd: &[f64]| -> Vec<f64> {
            let tw = self.body_twists(&qv, qdv);
            let mut r = Vec::with_capacity(rows);
            for (k, &th) in thd.iter().enumerate() {
                r.extend(self.velocity_residual(k, &w, &tw, th));
            }
            r
        };
        let mut qdv: Vec<f64> = qd.iter().map(|x| x.unwrap_or(0.0)).collect();
        let mut thd = vec![0.0; nl];
        let b = vres(&qdv, &thd);
        if vcols > 0 && nl > 0 {
            let mut jac = vec![0.0; rows * vcols];
            for c in 0..vcols {
                let (mut qe, mut te) = (vec![0.0; n], vec![0.0; nl]);
                if c < unknown_qd.len() {
                    qe[unknown_qd[c]] = 1.0;
                } else {
                    te[movable[c - unknown_qd.len()]] = 1.0;
                }
                let col = vres(&qe, &te);
                for i in 0..rows {
                    jac[i * vcols + c] = col[i];
                }
            }
            let neg: Vec<f64> = b.iter().map(|x| -x).collect();
            let Some(x) = dense_solve(&jac, &neg, rows, vcols) else {
                let (k, _) = worst(&per_loop(&b));
                return Err(loop_err(
                    k,
                    format!(
                        "cannot assemble the state: the omitted qd ({}) are not determined by \
                         the loop closures (singular closure Jacobian)",
                        names(&unknown_qd)
                    ),
                ));
            };
            for (c, d) in x.iter().enumerate() {
                if c < unknown_qd.len() {
                    qdv[unknown_qd[c]] = *d;
                } else {
                    thd[movable[c - unknown_qd.len()]] = *d;
                }
            }
        }
        let (k, m) = worst(&per_loop(&vres(&qdv, &thd)));
        if m > ASSEMBLY_TOL {
            return Err(loop_err(
                k,
                format!("the given qd violate the loop closure by {m:.3e} (> {ASSEMBLY_TOL:e})"),
            ));
        }
        Ok((qv, qdv))
    }
}
