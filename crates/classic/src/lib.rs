//! The classical recursive algorithms of rigid-body dynamics, written like the book, in named
//! passes (Featherstone, *Rigid Body Dynamics Algorithms*; Lynch & Park, *Modern Robotics* ch. 8),
//! in the paper's notation: twists `V_i`, twist accelerations `V̇_i`, wrenches `F_i` (transmitted
//! from the parent into body `i` through joint `i`, in body `i`'s frame), screw axes `A_i`,
//! spatial inertias `G_i`.
//!
//! These are the reference the factor-graph solvers are tested against, and they are fast:
//! all buffers live in a [`Data`] made once per robot (Pinocchio's Model/Data split), so the
//! `*_into` functions allocate nothing.
//!
//! | function | computes |
//! |---|---|
//! | [`rnea`] | inverse dynamics τ(q, q̇, q̈) with gravity and external wrenches |
//! | [`crba`] | the joint-space inertia matrix M(q) |
//! | [`bias_forces`], [`gravity_torques`] | h = C(q, q̇) q̇ + g(q), and g(q) |
//! | [`forward_dynamics_crba`] | q̈ = M⁻¹(τ − h) by CRBA and Cholesky |
//! | [`aba`] | q̈ by the articulated-body algorithm |
//! | [`hybrid`] | Featherstone's hybrid dynamics: q̈ known on some joints, τ on the others, one articulated-body pass |
//! | [`rnea_ff`], [`aba_ff`], [`hybrid_ff`], [`mass_matrix_ff`], [`bias_forces_ff`], [`gravity_torques_ff`] | the same for a floating base (free-flyer root joint; vectors of `nq`/`nv` entries in Pinocchio's conventions, see `fgdyn_model::floating`) |
//! | [`forward_contacts`], [`inverse_contacts`], [`hybrid_contacts`], [`contact_jacobian`] | rigid contacts (point, 6d), fixed base or free-flyer: the KKT solution (q̈ and contact wrenches from τ), minimum-norm contact wrenches and τ from q̈, the mix; `J` and `J̇ q̇` (see `contact.rs`) |
//!
//! ```
//! use fgdyn_classic::{aba, rnea, Gravity};
//! let robot = fgdyn_model::Robot::from_urdf_file(
//!     concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/planar_rr.urdf")).unwrap();
//! let (q, qd, qdd) = (vec![0.3, -0.5], vec![0.1, 0.2], vec![1.0, -2.0]);
//! let g = Gravity::default();
//! let tau = rnea(&robot, &q, &qd, &qdd, &g, None).unwrap();
//! let qdd_back = aba(&robot, &q, &qd, &tau, &g, None).unwrap();
//! assert!((qdd_back[1] - qdd[1]).abs() < 1e-12);
//! ```
#![allow(non_snake_case)]

mod contact;
mod floating;
mod frames;

use fgdyn_model::{JointMotion, QueryError, Robot};
use fgdyn_spatial::{
    ad_mul, ad_transpose_mul, ArticulatedInertia, OriginInertia, Pose, Twist, Vec3, Vec6, Wrench,
};
use frames::{JointFrame, Xform};
use nalgebra::DMatrix;

/// Gravity acceleration in the world frame (default (0, 0, −9.81) m/s²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gravity(pub Vec3);

impl Default for Gravity {
    fn default() -> Self {
        Gravity(Vec3::new(0.0, 0.0, -9.81))
    }
}

/// Errors of the classical algorithms.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ClassicError {
    /// Bad input vector.
    #[error(transparent)]
    Input(#[from] QueryError),
    /// External wrenches must be given for every body (or not at all).
    #[error("external wrenches: {got} given but the robot has {expected} bodies")]
    WrenchCount {
        /// Number given.
        got: usize,
        /// Number of bodies.
        expected: usize,
    },
    /// Forward dynamics cannot determine q̈ of a joint whose subtree has no inertia about its axis.
    #[error("joint \"{joint}\" moves a subtree with no inertia along its axis (articulated inertia {inertia:.3e}): its acceleration is undetermined")]
    MasslessSubtree {
        /// The joint.
        joint: String,
        /// The articulated inertia seen by the joint.
        inertia: f64,
    },
    /// The joint-space inertia matrix is not positive definite.
    #[error("the joint-space inertia matrix is singular at joint \"{joint}\" (pivot {pivot:.3e}): the joint moves a subtree with no inertia along its axis")]
    SingularInertia {
        /// The joint whose pivot failed.
        joint: String,
        /// The pivot.
        pivot: f64,
    },
    /// A free-flyer algorithm (`*_ff`) was called for a fixed-base robot.
    #[error("robot \"{robot}\" has no floating base (use Robot::with_floating_base) for the free-flyer algorithms")]
    NoFloatingBase {
        /// The robot.
        robot: String,
    },
    /// A fixed-base algorithm was called for a floating-base robot.
    #[error("robot \"{robot}\" has a floating base: use the free-flyer algorithms (rnea_ff, aba_ff, hybrid_ff, ...)")]
    FloatingBase {
        /// The robot.
        robot: String,
    },
    /// Contacts whose rows of the contact Jacobian are linearly dependent (they constrain the
    /// same motion), so the contact wrenches are not determined.
    #[error("rank-deficient contacts: {contacts} constrain dependent motions (contact Jacobian of rank {rank} for {rows} rows, over the joints whose qdd is solved): the contact wrenches are undetermined; remove a redundant contact, use point contacts, or solve more joints' qdd")]
    RankDeficientContacts {
        /// The contacts, up to the first dependent one, with their kinds.
        contacts: String,
        /// The rank of the stacked contact Jacobian.
        rank: usize,
        /// Its rows.
        rows: usize,
    },
    /// The given q̈ of inverse dynamics with contacts moves a contact (`J q̈ + γ ≠ 0`).
    #[error("qdd is not consistent with contact \"{link}\": its acceleration J qdd + J̇ qd is {violation:.3e}, not 0 (the contacts hold the links: give a qdd with zero contact acceleration)")]
    ContactAccel {
        /// The contact link with the largest violation.
        link: String,
        /// Its largest component of `J q̈ + γ`.
        violation: f64,
    },
    /// Inverse dynamics with contacts: the contact wrenches cannot supply the wrench the
    /// unactuated base needs for the given q̈.
    #[error("the unactuated base needs a wrench the contacts ({contacts}) cannot apply for this qdd (residual {residual:.3e} of the 6 base rows): too few or degenerate contacts for this motion")]
    UnsupportedBase {
        /// The contacts.
        contacts: String,
        /// The largest residual of the base rows.
        residual: f64,
    },
    /// Hybrid dynamics with contacts and a q̈-known floating base: the accelerations of the
    /// joints with known τ are not determined.
    #[error("hybrid dynamics with contacts ({contacts}) and a base whose qdd is given: the qdd of the joints with known tau are not determined; give tau of the root (0) instead, or more qdd")]
    UndeterminedHybrid {
        /// The contacts.
        contacts: String,
    },
    /// A contact resolved on another robot (its body index does not exist here).
    #[error("contact on link \"{link}\" was not resolved on robot \"{robot}\" (Robot::contact)")]
    ForeignContact {
        /// The link.
        link: String,
        /// The robot.
        robot: String,
    },
    /// The joint-space inertia matrix is not positive definite (a joint moves a subtree with no
    /// inertia), in the dense solves with contacts.
    #[error("the joint-space inertia matrix is not positive definite: a joint moves a subtree with no inertia along its axis, so the accelerations are undetermined")]
    NotPositiveDefinite,
    /// A contact wrench is not finite (overflow).
    #[error("the wrench of contact \"{link}\" is not finite ({value}): the input overflows")]
    ContactOverflow {
        /// The contact link.
        link: String,
        /// The value.
        value: f64,
    },
    /// A result is not finite (overflow).
    #[error("{what} of joint \"{joint}\" is not finite ({value}): the input overflows")]
    Overflow {
        /// Which quantity.
        what: &'static str,
        /// The joint.
        joint: String,
        /// The value.
        value: f64,
    },
}

/// Per-robot buffers for every algorithm here. Make one per robot and thread, reuse it.
#[derive(Clone, Debug)]
pub struct Data {
    /// `parent_T_child(q_i)` of every joint, as of the last RNEA/ABA-type pass (`crba_into`
    /// moves its quantities by factored joint transforms and leaves this as it was).
    pub parent_T_body: Vec<Pose>,
    /// Body twists `V_i`.
    pub twist: Vec<Twist>,
    /// Body twist accelerations `V̇_i` (including the fictitious gravity acceleration in RNEA and ABA).
    pub twist_accel: Vec<Twist>,
    /// Wrenches `F_i` transmitted from the parent through joint `i`.
    pub wrench: Vec<Wrench>,
    /// Velocity-product accelerations `c_i = ad(V_i) A_i q̇_i`.
    pub(crate) bias_accel: Vec<Twist>,
    /// Articulated inertias `I^A_i`.
    pub(crate) art_inertia: Vec<ArticulatedInertia>,
    /// The rigid-body inertias `G_i` as 6×6 blocks (fixed per robot).
    pub(crate) rigid_inertia: Vec<ArticulatedInertia>,
    /// Articulated bias wrenches `p^A_i`.
    pub(crate) art_bias: Vec<Wrench>,
    /// `U_i = I^A_i A_i`.
    pub(crate) u_vec: Vec<Vec6>,
    /// `D_i = A_iᵀ U_i`.
    pub(crate) d_inv: Vec<f64>,
    /// `u_i = τ_i − A_iᵀ p^A_i`.
    pub(crate) u_scalar: Vec<f64>,
    /// Composite rigid-body inertias.
    pub(crate) composite: Vec<OriginInertia>,
    /// Scratch of the articulated pass's second pivot test ([`subtree_axis_inertia`]).
    pub(crate) subtree_inertia: Vec<ArticulatedInertia>,
    /// The rigid-body inertias in composable form (fixed per robot).
    pub(crate) origin_inertia: Vec<OriginInertia>,
    /// The joint-space inertia matrix from the last [`crba_into`].
    pub mass_matrix: DMatrix<f64>,
    /// Scratch vector of length n.
    pub(crate) scratch: Vec<f64>,
    /// n zeros (never written).
    pub(crate) zeros: Vec<f64>,
    /// `Known::Tau` n times (ABA as hybrid dynamics).
    pub(crate) all_tau: Vec<Known>,
    /// End (exclusive) of each joint's subtree `i..subtree_end[i]` (depth-first numbering).
    pub(crate) subtree_end: Vec<usize>,
    /// CRBA: column `j` of `M` as a wrench, in the frame of the joint it has been carried to.
    pub(crate) col_force: Vec<Wrench>,
    /// The constant factors of every joint's transform (fixed per robot).
    pub(crate) joint_frame: Vec<JointFrame>,
    /// CRBA: `parent_T_body(q_i)` in factored form.
    pub(crate) xform: Vec<Xform>,
    /// The floating base's quantities (unused for a fixed base).
    pub base: BaseData,
}

impl Data {
    /// Buffers sized for `robot`.
    pub fn new(robot: &Robot) -> Data {
        let n = robot.dof();
        Data {
            parent_T_body: vec![Pose::identity(); n],
            twist: vec![Twist::zeros(); n],
            twist_accel: vec![Twist::zeros(); n],
            wrench: vec![Wrench::zeros(); n],
            bias_accel: vec![Twist::zeros(); n],
            art_inertia: vec![ArticulatedInertia::zero(); n],
            rigid_inertia: robot
                .bodies
                .iter()
                .map(|b| ArticulatedInertia::from_inertia(&b.inertia))
                .collect(),
            art_bias: vec![Wrench::zeros(); n],
            u_vec: vec![Vec6::zeros(); n],
            d_inv: vec![0.0; n],
            u_scalar: vec![0.0; n],
            composite: vec![OriginInertia::zero(); n],
            subtree_inertia: vec![ArticulatedInertia::zero(); n],
            origin_inertia: robot
                .bodies
                .iter()
                .map(|b| OriginInertia::from_inertia(&b.inertia))
                .collect(),
            mass_matrix: DMatrix::zeros(n, n),
            scratch: vec![0.0; n],
            zeros: vec![0.0; n],
            all_tau: vec![Known::Tau; n],
            subtree_end: subtree_ends(robot),
            col_force: vec![Wrench::zeros(); n],
            joint_frame: (0..n).map(|j| JointFrame::of(robot, j)).collect(),
            xform: vec![Xform::default(); n],
            base: BaseData::new(robot),
        }
    }
}

pub use contact::{
    contact_jacobian, contact_wrenches, forward_contacts, hybrid_contacts, inverse_contacts,
    ContactJacobian, ContactSolution, CONTACT_ACCEL_TOL, CONTACT_RANK_TOL,
};
pub use floating::{
    aba_ff, aba_ff_into, bias_forces_ff, gravity_torques_ff, hybrid_ff, hybrid_ff_into,
    mass_matrix_ff, rnea_ff, rnea_ff_into, BaseData,
};

/// `subtree_end[i]`: joints are numbered depth-first, so body `i`'s subtree is `i..subtree_end[i]`.
fn subtree_ends(robot: &Robot) -> Vec<usize> {
    let n = robot.dof();
    let mut size = vec![1usize; n];
    for i in (0..n).rev() {
        if let Some(p) = robot.joints[i].parent {
            size[p] += size[i];
        }
    }
    let end: Vec<usize> = (0..n).map(|i| i + size[i]).collect();
    for (j, joint) in robot.joints.iter().enumerate() {
        if let Some(p) = joint.parent {
            assert!(
                p < j && j < end[p],
                "joints are not numbered depth-first ({} under {})",
                joint.name,
                robot.joints[p].name
            );
        }
    }
    end
}

type Motion = JointMotion;

/// Joint-kind shortcuts of the algorithms (`Sᵀ f`, `I S` for axis-aligned joints).
trait MotionOps {
    fn dot(self, s: &Vec6, f: &Vec6) -> f64;
    fn inertia_column(self, i: &ArticulatedInertia, s: &Vec6) -> Vec6;
}

impl MotionOps for Motion {
    /// `Sᵀ f` for the joint's screw axis `S`.
    #[inline(always)]
    fn dot(self, s: &Vec6, f: &Vec6) -> f64 {
        match self {
            JointMotion::RevoluteAxis { k, sign } => sign * f[k],
            _ => s.dot(f),
        }
    }
    /// `I S` for the joint's screw axis `S`: a signed column of `I` for an axis-aligned joint.
    #[inline(always)]
    fn inertia_column(self, i: &ArticulatedInertia, s: &Vec6) -> Vec6 {
        match self {
            JointMotion::RevoluteAxis { k, sign } => Vec6::new(
                sign * i.aa[(0, k)],
                sign * i.aa[(1, k)],
                sign * i.aa[(2, k)],
                sign * i.al[(k, 0)],
                sign * i.al[(k, 1)],
                sign * i.al[(k, 2)],
            ),
            _ => i.mul_twist(s),
        }
    }
}

/// Every entry finite; no early exit, so the loop vectorises.
#[inline]
fn all_finite(v: &[f64]) -> bool {
    v.iter().fold(true, |ok, x| ok & x.is_finite())
}

/// [`Robot::check_vector`] with a fast path for the valid case.
#[inline]
fn check_vector(robot: &Robot, what: &str, v: &[f64]) -> Result<(), QueryError> {
    if v.len() == robot.dof() && all_finite(v) {
        return Ok(());
    }
    robot.check_vector(what, v)
}

fn check_inputs(
    robot: &Robot,
    vectors: &[(&str, &[f64])],
    ext: Option<&[Wrench]>,
) -> Result<(), ClassicError> {
    check_fixed(robot)?;
    for (what, v) in vectors {
        check_vector(robot, what, v)?;
    }
    if let Some(e) = ext {
        if e.len() != robot.dof() {
            return Err(ClassicError::WrenchCount {
                got: e.len(),
                expected: robot.dof(),
            });
        }
    }
    Ok(())
}

/// The fixed-base algorithms refuse a floating-base robot.
#[inline]
fn check_fixed(robot: &Robot) -> Result<(), ClassicError> {
    match robot.floating_base {
        None => Ok(()),
        Some(_) => Err(ClassicError::FloatingBase {
            robot: robot.name.clone(),
        }),
    }
}

fn check_output(robot: &Robot, what: &'static str, v: &[f64]) -> Result<(), ClassicError> {
    if all_finite(v) {
        return Ok(());
    }
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(j) => Err(ClassicError::Overflow {
            what,
            joint: robot.joints[j].name.clone(),
            value: v[j],
        }),
    }
}

/// The base's twist acceleration that stands in for gravity: `V̇_0 = [0; −g]`.
#[inline]
fn base_accel(gravity: &Gravity) -> Twist {
    Twist::new(0.0, 0.0, 0.0, -gravity.0.x, -gravity.0.y, -gravity.0.z)
}

/// Pass shared by every algorithm: `parent_T_body(q)` and the twists by eq. (4),
/// `V_i = Ad(T_{i,p}) V_p + A_i q̇_i`, and `c_i = ad(V_i) A_i q̇_i`. `base_twist`: the twist of a
/// floating base (`None`: the base is fixed, its twist zero).
fn kinematics_pass(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    base_twist: Option<&Twist>,
) {
    for (i, joint) in robot.joints.iter().enumerate() {
        let parent_T_body = robot.joint_transform(i, q[i]);
        let joint_twist = joint.screw_axis * qd[i];
        let twist = match joint.parent {
            None => match base_twist {
                None => joint_twist,
                Some(b) => parent_T_body.inv_act_twist(b) + joint_twist,
            },
            Some(p) => parent_T_body.inv_act_twist(&data.twist[p]) + joint_twist,
        };
        data.bias_accel[i] = ad_mul(&twist, &joint_twist);
        data.twist[i] = twist;
        data.parent_T_body[i] = parent_T_body;
    }
}

/// Inverse dynamics by the recursive Newton–Euler algorithm (Lynch & Park §8.3), into `tau`.
///
/// * forward pass: `V_i = Ad(T_{i,p}) V_p + A_i q̇_i`,
///   `V̇_i = Ad(T_{i,p}) V̇_p + A_i q̈_i + ad(V_i) A_i q̇_i`, with `V̇_0 = [0; −g]` for gravity;
/// * backward pass: `F_i = Σ_children Ad(T_{c,i})ᵀ F_c + G_i V̇_i − ad(V_i)ᵀ G_i V_i − F^ext_i`;
/// * `τ_i = A_iᵀ F_i`.
///
/// `ext[i]` is the wrench the environment applies to body `i`, in its frame (see
/// [`Robot::external_wrench_on_body`]).
#[allow(clippy::too_many_arguments)]
pub fn rnea_into(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
    tau: &mut [f64],
) -> Result<(), ClassicError> {
    check_inputs(robot, &[("q", q), ("qd", qd), ("qdd", qdd)], ext)?;
    check_output_len(robot, "tau", tau.len())?;
    kinematics_pass(robot, data, q, qd, None);
    rnea_passes(robot, data, qdd, &base_accel(gravity), ext, tau);
    check_output(robot, "tau", tau)
}

/// The two passes of [`rnea_into`] after the kinematics, with `accel0` the base's twist
/// acceleration (gravity included). Leaves `data.wrench[i]` = `F_i`.
#[inline(always)]
fn rnea_passes(
    robot: &Robot,
    data: &mut Data,
    qdd: &[f64],
    accel0: &Twist,
    ext: Option<&[Wrench]>,
    tau: &mut [f64],
) {
    let accel0 = *accel0;
    // Forward pass: twist accelerations and the body wrenches they need.
    for (i, joint) in robot.joints.iter().enumerate() {
        let parent_accel = match joint.parent {
            None => accel0,
            Some(p) => data.twist_accel[p],
        };
        let accel = data.parent_T_body[i].inv_act_twist(&parent_accel)
            + joint.screw_axis * qdd[i]
            + data.bias_accel[i];
        data.twist_accel[i] = accel;
        let inertia = &robot.bodies[i].inertia;
        let twist = &data.twist[i];
        let mut wrench =
            inertia.mul_twist(&accel) - ad_transpose_mul(twist, &inertia.mul_twist(twist));
        if let Some(e) = ext {
            wrench -= e[i];
        }
        data.wrench[i] = wrench;
    }
    // Backward pass: accumulate child wrenches into parents, project on the axes.
    for i in (0..robot.dof()).rev() {
        let joint = &robot.joints[i];
        tau[i] = joint.motion().dot(&joint.screw_axis, &data.wrench[i]);
        if let Some(p) = joint.parent {
            let to_parent = data.parent_T_body[i].act_wrench(&data.wrench[i]);
            data.wrench[p] += to_parent;
        }
    }
}

fn check_output_len(robot: &Robot, what: &str, len: usize) -> Result<(), ClassicError> {
    if len != robot.dof() {
        return Err(ClassicError::Input(QueryError::Length {
            what: format!("{what} (output)"),
            got: len,
            expected: robot.dof(),
        }));
    }
    Ok(())
}

/// Inverse dynamics τ = M(q) q̈ + h(q, q̇) − Jᵀ F_ext by RNEA. See [`rnea_into`].
pub fn rnea(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<Vec<f64>, ClassicError> {
    let mut data = Data::new(robot);
    let mut tau = vec![0.0; robot.dof()];
    rnea_into(robot, &mut data, q, qd, qdd, gravity, ext, &mut tau)?;
    Ok(tau)
}

/// Bias forces `h = C(q, q̇) q̇ + g(q)` (RNEA with q̈ = 0, no external wrenches).
pub fn bias_forces(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    gravity: &Gravity,
) -> Result<Vec<f64>, ClassicError> {
    let zeros = vec![0.0; robot.dof()];
    rnea(robot, q, qd, &zeros, gravity, None)
}

/// Gravity torques `g(q)` (RNEA with q̇ = q̈ = 0).
pub fn gravity_torques(
    robot: &Robot,
    q: &[f64],
    gravity: &Gravity,
) -> Result<Vec<f64>, ClassicError> {
    let zeros = vec![0.0; robot.dof()];
    rnea(robot, q, &zeros, &zeros, gravity, None)
}

/// The joint-space inertia matrix by the composite rigid-body algorithm (Featherstone §6.2),
/// into `data.mass_matrix` (full symmetric).
///
/// One backward pass, tip to base; at joint i (its composite inertia `G^c_i` complete):
/// * `F_i = G^c_i A_i`, and `M_ij = M_ji = A_iᵀ F_j` for every `j` in i's subtree (each `F_j`
///   already carried to frame i);
/// * the subtree's `F_j ← Ad(T_{i,p})ᵀ F_j` and `G^c_p += Ad(T_{i,p})ᵀ G^c_i Ad(T_{i,p})`.
pub fn crba_into(robot: &Robot, data: &mut Data, q: &[f64]) -> Result<(), ClassicError> {
    check_fixed(robot)?;
    check_vector(robot, "q", q)?;
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports the features `crba_avx2` is compiled for.
            unsafe { crba_avx2(robot, data, q) };
            return Ok(());
        }
    }
    crba_pass(robot, data, q);
    Ok(())
}

/// [`crba_pass`] compiled for AVX2 + FMA.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn crba_avx2(robot: &Robot, data: &mut Data, q: &[f64]) {
    crba_pass(robot, data, q)
}

/// The passes of [`crba_into`] (inputs checked).
#[inline(always)]
fn crba_pass(robot: &Robot, data: &mut Data, q: &[f64]) {
    let n = robot.dof();
    for (i, &qi) in q.iter().enumerate() {
        data.xform[i] = Xform::new(robot, &data.joint_frame[i], i, qi);
    }
    data.composite.copy_from_slice(&data.origin_inertia);
    // Entries of joints on different branches are zero; clear what an earlier call (or the
    // in-place factorisation of forward_dynamics_crba_into) left there.
    let m = data.mass_matrix.as_mut_slice(); // column-major: (i, j) at i + j n
    m.fill(0.0);
    // One backward pass (Pinocchio's local-convention CRBA). At joint i the composite inertia
    // is complete and the columns F_j = Ad(T_{j,i})ᵀ G^c_j A_j of its whole subtree are in
    // frame i: M_ij = A_iᵀ F_j. Then the subtree's columns and the composite move to the
    // parent together (independent work, unlike one column walked to the root at a time).
    for i in (0..n).rev() {
        let axis = &robot.joints[i].screw_axis;
        let motion = robot.joints[i].motion();
        let force = data.composite[i].mul_twist(axis);
        m[i + i * n] = motion.dot(axis, &force);
        data.col_force[i] = force;
        let end = data.subtree_end[i];
        for j in i + 1..end {
            let mij = motion.dot(axis, &data.col_force[j]);
            m[i + j * n] = mij;
            m[j + i * n] = mij;
        }
        if let Some(p) = robot.joints[i].parent {
            // By the factored transform (frames.rs): plane rotations and a translation.
            let x = &data.xform[i];
            x.act_wrenches(&mut data.col_force[i..end]);
            let in_parent = x.transform_inertia(&data.composite[i]);
            data.composite[p] += &in_parent;
        }
    }
}

/// The joint-space inertia matrix M(q). See [`crba_into`].
pub fn crba(robot: &Robot, q: &[f64]) -> Result<DMatrix<f64>, ClassicError> {
    let mut data = Data::new(robot);
    crba_into(robot, &mut data, q)?;
    Ok(data.mass_matrix)
}

/// Forward dynamics by CRBA and a dense Cholesky factorisation: `q̈ = M⁻¹ (τ − h)`.
/// A singular M (a joint moving a subtree with no inertia) is an error naming the joint.
#[allow(clippy::too_many_arguments)]
pub fn forward_dynamics_crba_into(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
    qdd: &mut [f64],
) -> Result<(), ClassicError> {
    check_inputs(robot, &[("q", q), ("qd", qd), ("tau", tau)], ext)?;
    let n = robot.dof();
    check_output_len(robot, "qdd", qdd.len())?;
    // h − Jᵀ F_ext into qdd (RNEA with zero acceleration).
    let zeros = std::mem::take(&mut data.zeros);
    let res = rnea_into(robot, data, q, qd, &zeros, gravity, ext, qdd);
    data.zeros = zeros;
    res?;
    for j in 0..n {
        qdd[j] = tau[j] - qdd[j];
    }
    crba_into(robot, data, q)?;
    cholesky_solve_in_place(robot, &mut data.mass_matrix, qdd)?;
    check_output(robot, "qdd", qdd)
}

/// In-place tree-sparse factorisation `M = Lᵀ D L` (Featherstone, RBDA §6.5: `L` unit lower
/// triangular with the sparsity of the kinematic tree, no fill-in) and solve of `M x = b`.
/// Only the lower triangle of `m` is overwritten (by `L` below and `D` on the diagonal).
fn cholesky_solve_in_place(
    robot: &Robot,
    m: &mut DMatrix<f64>,
    b: &mut [f64],
) -> Result<(), ClassicError> {
    let n = b.len();
    let parent = |j: usize| robot.joints[j].parent;
    let scale = (0..n).fold(0.0f64, |s, i| s.max(m[(i, i)].abs()));
    let h = m.as_mut_slice(); // column-major: (i, j) at i + j n
    for k in (0..n).rev() {
        let d = h[k + k * n];
        if d <= 1e-14 * scale.max(f64::MIN_POSITIVE) || !d.is_finite() {
            return Err(ClassicError::SingularInertia {
                joint: robot.joints[k].name.clone(),
                pivot: d,
            });
        }
        let mut i = parent(k);
        while let Some(ii) = i {
            let a = h[k + ii * n] / d;
            let mut j = Some(ii);
            while let Some(jj) = j {
                h[ii + jj * n] -= a * h[k + jj * n];
                j = parent(jj);
            }
            h[k + ii * n] = a;
            i = parent(ii);
        }
    }
    // Lᵀ y = b, then D z = y, then L x = z.
    for i in (0..n).rev() {
        let bi = b[i];
        let mut j = parent(i);
        while let Some(jj) = j {
            b[jj] -= h[i + jj * n] * bi;
            j = parent(jj);
        }
    }
    for i in 0..n {
        b[i] /= h[i + i * n];
        let mut j = parent(i);
        while let Some(jj) = j {
            b[i] -= h[i + jj * n] * b[jj];
            j = parent(jj);
        }
    }
    Ok(())
}

/// Forward dynamics by CRBA + Cholesky. See [`forward_dynamics_crba_into`].
pub fn forward_dynamics_crba(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<Vec<f64>, ClassicError> {
    let mut data = Data::new(robot);
    let mut qdd = vec![0.0; robot.dof()];
    forward_dynamics_crba_into(robot, &mut data, q, qd, tau, gravity, ext, &mut qdd)?;
    Ok(qdd)
}

/// Which quantity is known at a joint in hybrid dynamics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Known {
    /// q̈ is given, τ is solved.
    Qdd,
    /// τ is given, q̈ is solved.
    Tau,
}

/// Hybrid dynamics by one articulated-body pass (Featherstone, RBDA §9.2): for joints with known
/// q̈ the articulated inertia passes to the parent unreduced and the joint's motion is prescribed;
/// for joints with known τ it is the articulated-body algorithm.
///
/// * pass 1 (forward): twists `V_i`, `c_i = ad(V_i) A_i q̇_i`, `I^A_i = G_i`,
///   `p^A_i = −ad(V_i)ᵀ G_i V_i − F^ext_i`;
/// * pass 2 (backward): known τ: `U_i = I^A_i A_i`, `D_i = A_iᵀ U_i`, `u_i = τ_i − A_iᵀ p^A_i`,
///   `I^a = I^A_i − U_i U_iᵀ / D_i`, `p^a = p^A_i + I^a c_i + U_i u_i / D_i`;
///   known q̈: `I^a = I^A_i`, `p^a = p^A_i + I^A_i (c_i + A_i q̈_i)`;
///   then `I^A_p += Ad(T_{i,p})ᵀ I^a Ad(T_{i,p})`, `p^A_p += Ad(T_{i,p})ᵀ p^a`;
/// * pass 3 (forward), with `V̇_0 = [0; −g]`: `V̇'_i = Ad(T_{i,p}) V̇_p + c_i`; known τ:
///   `q̈_i = (u_i − U_iᵀ V̇'_i) / D_i`; `V̇_i = V̇'_i + A_i q̈_i`; known q̈: `τ_i = A_iᵀ (I^A_i V̇_i + p^A_i)`.
///
/// On input `qdd[j]` holds the known accelerations and `tau[j]` the known torques (the other
/// entries are ignored); on output both are complete.
#[allow(clippy::too_many_arguments)]
pub fn hybrid_into(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    known: &[Known],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
    qdd: &mut [f64],
    tau: &mut [f64],
) -> Result<(), ClassicError> {
    check_inputs(robot, &[("q", q), ("qd", qd)], ext)?;
    let n = robot.dof();
    if known.len() != n || qdd.len() != n || tau.len() != n {
        return Err(ClassicError::Input(QueryError::Length {
            what: "known/qdd/tau".into(),
            got: known.len().min(qdd.len()).min(tau.len()),
            expected: n,
        }));
    }
    for j in 0..n {
        let (what, v) = match known[j] {
            Known::Qdd => ("qdd", qdd[j]),
            Known::Tau => ("tau", tau[j]),
        };
        if !v.is_finite() {
            return Err(ClassicError::Input(QueryError::NotFinite {
                what: format!("{what}[{j}] ({})", robot.joints[j].name),
                value: v,
            }));
        }
    }
    kinematics_pass(robot, data, q, qd, None);
    articulated_passes(robot, data, known, ext, qdd, tau, false)?;
    accel_pass(robot, data, known, &base_accel(gravity), qdd, tau);
    check_output(robot, "qdd", qdd)?;
    check_output(robot, "tau", tau)
}

/// Passes 1 and 2 of [`hybrid_into`] (after the kinematics). With `floating`, the base children's
/// articulated inertias and bias wrenches are added to `data.base` (in the base frame).
#[inline(always)]
fn articulated_passes(
    robot: &Robot,
    data: &mut Data,
    known: &[Known],
    ext: Option<&[Wrench]>,
    qdd: &[f64],
    tau: &[f64],
    floating: bool,
) -> Result<(), ClassicError> {
    let n = robot.dof();
    // Pass 1: rigid-body inertias and velocity-product bias wrenches.
    for i in 0..n {
        let inertia = &robot.bodies[i].inertia;
        let twist = &data.twist[i];
        data.art_inertia[i] = data.rigid_inertia[i];
        let mut bias = -ad_transpose_mul(twist, &inertia.mul_twist(twist));
        if let Some(e) = ext {
            bias -= e[i];
        }
        data.art_bias[i] = bias;
    }
    // Pass 2: articulated inertias and bias wrenches, tip to base.
    for i in (0..n).rev() {
        let axis = &robot.joints[i].screw_axis;
        let motion = robot.joints[i].motion();
        let art = data.art_inertia[i];
        let (reduced, reduced_bias) = match known[i] {
            Known::Tau => {
                let u_vec = motion.inertia_column(&art, axis);
                let d = motion.dot(axis, &u_vec);
                let scale = art.max_abs();
                // D_i against the largest entry of I^A_i, then (when that fails) against the
                // subtree's rigid inertia about the axis, M_ii: the largest entry may lie off
                // the axis (a link of 1e300 kg m² about an axis no joint turns), and
                // D_i ≤ M_ii, D_i / M_ii ≥ 1 / κ(M) of the subtree: refused only when the
                // subtree's mass matrix is singular to 1e-12.
                if (d <= 1e-12 * scale.max(1e-300) || !d.is_finite())
                    && (!d.is_finite()
                        || d <= 1e-12 * subtree_axis_inertia(robot, data, i).max(1e-300))
                {
                    return Err(ClassicError::MasslessSubtree {
                        joint: robot.joints[i].name.clone(),
                        inertia: d,
                    });
                }
                let d_inv = 1.0 / d;
                let u = tau[i] - motion.dot(axis, &data.art_bias[i]);
                data.u_vec[i] = u_vec;
                data.d_inv[i] = d_inv;
                data.u_scalar[i] = u;
                let mut reduced = art;
                reduced.sub_outer(&u_vec, d_inv);
                let reduced_bias =
                    data.art_bias[i] + reduced.mul_twist(&data.bias_accel[i]) + u_vec * (u * d_inv);
                (reduced, reduced_bias)
            }
            Known::Qdd => {
                let prescribed = data.bias_accel[i] + axis * qdd[i];
                (art, data.art_bias[i] + art.mul_twist(&prescribed))
            }
        };
        match robot.joints[i].parent {
            Some(p) => {
                // Ad(T_{i,p})ᵀ I^a Ad(T_{i,p}) with T_{i,p} = parent_T_body⁻¹, by 3×3 blocks.
                let in_parent = reduced.transformed(&data.parent_T_body[i]);
                data.art_inertia[p] += &in_parent;
                data.art_bias[p] += data.parent_T_body[i].act_wrench(&reduced_bias);
            }
            None if floating => {
                let in_base = reduced.transformed(&data.parent_T_body[i]);
                data.base.art_inertia += &in_base;
                data.base.art_bias += data.parent_T_body[i].act_wrench(&reduced_bias);
            }
            None => {}
        }
    }
    Ok(())
}

/// `M_ii` of the subtree of joint `i`: the subtree's rigid composite inertia in body `i`'s
/// frame about joint `i`'s axis, `A_iᵀ (Σ_b Ad(i_T_b)ᵀ G_b Ad(i_T_b)) A_i` (the diagonal entry of
/// CRBA's `M`), from the poses of the last kinematics pass. Only on the refusal path of the
/// articulated pass (O(subtree); `data.subtree_inertia` as scratch, no allocation).
fn subtree_axis_inertia(robot: &Robot, data: &mut Data, i: usize) -> f64 {
    let end = data.subtree_end[i];
    for b in i..end {
        data.subtree_inertia[b] = data.rigid_inertia[b];
    }
    for b in (i + 1..end).rev() {
        if let Some(p) = robot.joints[b].parent {
            let in_parent = data.subtree_inertia[b].transformed(&data.parent_T_body[b]);
            data.subtree_inertia[p] += &in_parent;
        }
    }
    let axis = &robot.joints[i].screw_axis;
    let motion = robot.joints[i].motion();
    let column = motion.inertia_column(&data.subtree_inertia[i], axis);
    motion.dot(axis, &column)
}

/// Pass 3 of [`hybrid_into`]: accelerations base to tip (from the base's twist acceleration
/// `accel0`, gravity included), and the torques of prescribed joints.
#[inline(always)]
fn accel_pass(
    robot: &Robot,
    data: &mut Data,
    known: &[Known],
    accel0: &Twist,
    qdd: &mut [f64],
    tau: &mut [f64],
) {
    let accel0 = *accel0;
    for i in 0..robot.dof() {
        let joint = &robot.joints[i];
        let parent_accel = match joint.parent {
            None => accel0,
            Some(p) => data.twist_accel[p],
        };
        let accel = data.parent_T_body[i].inv_act_twist(&parent_accel) + data.bias_accel[i];
        match known[i] {
            Known::Tau => {
                qdd[i] = (data.u_scalar[i] - data.u_vec[i].dot(&accel)) * data.d_inv[i];
                data.twist_accel[i] = accel + joint.screw_axis * qdd[i];
            }
            Known::Qdd => {
                let accel = accel + joint.screw_axis * qdd[i];
                data.twist_accel[i] = accel;
                tau[i] = joint
                    .screw_axis
                    .dot(&(data.art_inertia[i].mul_twist(&accel) + data.art_bias[i]));
            }
        }
    }
}

/// Hybrid dynamics. `qdd` holds the known accelerations, `tau` the known torques (other entries
/// ignored); returns the complete `(qdd, tau)`. See [`hybrid_into`].
#[allow(clippy::too_many_arguments)]
pub fn hybrid(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    known: &[Known],
    qdd: &[f64],
    tau: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<(Vec<f64>, Vec<f64>), ClassicError> {
    let mut data = Data::new(robot);
    let (mut a, mut t) = (qdd.to_vec(), tau.to_vec());
    hybrid_into(robot, &mut data, q, qd, known, gravity, ext, &mut a, &mut t)?;
    Ok((a, t))
}

/// Forward dynamics by the articulated-body algorithm (hybrid dynamics with every τ known).
#[allow(clippy::too_many_arguments)]
pub fn aba_into(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
    qdd: &mut [f64],
) -> Result<(), ClassicError> {
    check_vector(robot, "tau", tau)?;
    // ABA never reads q̈ on input and leaves τ unchanged: use the scratch for τ.
    let mut tau_buf = std::mem::take(&mut data.scratch);
    tau_buf.copy_from_slice(tau);
    let known = std::mem::take(&mut data.all_tau);
    let res = hybrid_into(robot, data, q, qd, &known, gravity, ext, qdd, &mut tau_buf);
    data.scratch = tau_buf;
    data.all_tau = known;
    res
}

/// Forward dynamics by ABA. See [`aba_into`].
pub fn aba(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<Vec<f64>, ClassicError> {
    let mut data = Data::new(robot);
    let mut qdd = vec![0.0; robot.dof()];
    aba_into(robot, &mut data, q, qd, tau, gravity, ext, &mut qdd)?;
    Ok(qdd)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot(name: &str) -> Robot {
        Robot::from_urdf_file(format!(
            "{}/../../tests/reference/models/{name}.urdf",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap()
    }

    fn state(n: usize, seed: u64, scale: f64) -> Vec<f64> {
        let mut x = seed;
        (0..n)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((x >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * scale
            })
            .collect()
    }

    /// CRBA's portable pass equals the dispatched one (AVX2 + FMA on machines that have it,
    /// which every other test runs) to rounding.
    #[test]
    fn portable_crba_equals_the_dispatched_one() {
        for name in ["puma560_std", "panda", "talos_reduced"] {
            let r = robot(name);
            let n = r.dof();
            let mut a = Data::new(&r);
            let mut b = Data::new(&r);
            for seed in 0..5 {
                let q = state(n, seed, 3.0);
                crba_into(&r, &mut a, &q).unwrap();
                crba_pass(&r, &mut b, &q);
                let scale = a.mass_matrix.amax().max(1.0);
                let diff = (&a.mass_matrix - &b.mass_matrix).amax();
                assert!(diff <= 1e-13 * scale, "{name} seed {seed}: {diff:e}");
            }
        }
    }

    #[test]
    fn specialised_joint_transforms_match_the_screw_exponential() {
        for name in ["puma560_std", "ur5", "panda", "talos_reduced"] {
            let r = robot(name);

            for (j, joint) in r.joints.iter().enumerate() {
                for q in [-2.7, -0.3, 0.0, 0.9, 3.1] {
                    let fast = r.joint_transform(j, q);
                    let slow = r.joint_transform_general(j, q);
                    assert!(
                        (fast.rot - slow.rot).amax() < 1e-15
                            && (fast.trans - slow.trans).amax() < 1e-15,
                        "{name} {} {:?}",
                        joint.name,
                        joint.motion()
                    );
                }
            }
        }
        let kinds = |v: [f64; 6]| JointMotion::of(&Vec6::from(v));
        assert_eq!(
            kinds([0.0, 0.0, -1.0, 0.0, 0.0, 0.0]),
            Motion::RevoluteAxis { k: 2, sign: -1.0 }
        );
        assert!(matches!(
            kinds([0.6, 0.8, 0.0, 0.0, 0.0, 0.0]),
            Motion::Revolute(_)
        ));
        assert!(matches!(
            kinds([0.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
            Motion::Prismatic(_)
        ));
        assert_eq!(kinds([0.0, 0.0, 1.0, 0.1, 0.0, 0.0]), Motion::Screw);
    }

    /// A reused `Data` gives the same answers as a fresh one, in any order of calls
    /// (the in-place Cholesky of the CRBA forward dynamics must not leak into later calls).
    #[test]
    fn reused_data_matches_fresh_data() {
        let g = Gravity::default();
        for name in ["panda", "talos_reduced"] {
            let r = robot(name);
            let n = r.dof();
            let mut data = Data::new(&r);
            for seed in 0..4 {
                let (q, qd, tau) = (
                    state(n, 3 * seed + 1, 1.0),
                    state(n, 3 * seed + 2, 2.0),
                    state(n, 3 * seed + 3, 20.0),
                );
                let mut out = vec![0.0; n];
                forward_dynamics_crba_into(&r, &mut data, &q, &qd, &tau, &g, None, &mut out)
                    .unwrap();
                let fresh = forward_dynamics_crba(&r, &q, &qd, &tau, &g, None).unwrap();
                assert_eq!(out, fresh);
                aba_into(&r, &mut data, &q, &qd, &tau, &g, None, &mut out).unwrap();
                assert_eq!(out, aba(&r, &q, &qd, &tau, &g, None).unwrap());
                crba_into(&r, &mut data, &q).unwrap();
                assert_eq!(data.mass_matrix, crba(&r, &q).unwrap());
            }
        }
    }
}
