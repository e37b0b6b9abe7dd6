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

use fgdyn_model::{QueryError, Robot};
use fgdyn_spatial::{ad_mul, ad_transpose_mul, Inertia, Mat6, Pose, Twist, Vec3, Vec6, Wrench};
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
    /// `parent_T_child(q_i)` of every joint.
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
    pub(crate) art_inertia: Vec<Mat6>,
    /// Articulated bias wrenches `p^A_i`.
    pub(crate) art_bias: Vec<Wrench>,
    /// `U_i = I^A_i A_i`.
    pub(crate) u_vec: Vec<Vec6>,
    /// `D_i = A_iᵀ U_i`.
    pub(crate) d_inv: Vec<f64>,
    /// `u_i = τ_i − A_iᵀ p^A_i`.
    pub(crate) u_scalar: Vec<f64>,
    /// Composite rigid-body inertias.
    pub(crate) composite: Vec<Inertia>,
    /// The joint-space inertia matrix from the last [`crba_into`].
    pub mass_matrix: DMatrix<f64>,
    /// Scratch vector of length n.
    pub(crate) scratch: Vec<f64>,
    /// n zeros (never written).
    pub(crate) zeros: Vec<f64>,
    /// `Known::Tau` n times (ABA as hybrid dynamics).
    pub(crate) all_tau: Vec<Known>,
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
            art_inertia: vec![Mat6::zeros(); n],
            art_bias: vec![Wrench::zeros(); n],
            u_vec: vec![Vec6::zeros(); n],
            d_inv: vec![0.0; n],
            u_scalar: vec![0.0; n],
            composite: vec![Inertia::zero(); n],
            mass_matrix: DMatrix::zeros(n, n),
            scratch: vec![0.0; n],
            zeros: vec![0.0; n],
            all_tau: vec![Known::Tau; n],
        }
    }
}

fn check_inputs(
    robot: &Robot,
    vectors: &[(&str, &[f64])],
    ext: Option<&[Wrench]>,
) -> Result<(), ClassicError> {
    for (what, v) in vectors {
        robot.check_vector(what, v)?;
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

fn check_output(robot: &Robot, what: &'static str, v: &[f64]) -> Result<(), ClassicError> {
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
/// `V_i = Ad(T_{i,p}) V_p + A_i q̇_i`, and `c_i = ad(V_i) A_i q̇_i`.
fn kinematics_pass(robot: &Robot, data: &mut Data, q: &[f64], qd: &[f64]) {
    for (i, joint) in robot.joints.iter().enumerate() {
        let parent_T_body = robot.joint_transform(i, q[i]);
        let joint_twist = joint.screw_axis * qd[i];
        let twist = match joint.parent {
            None => joint_twist,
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
    kinematics_pass(robot, data, q, qd);
    let accel0 = base_accel(gravity);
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
        tau[i] = joint.screw_axis.dot(&data.wrench[i]);
        if let Some(p) = joint.parent {
            let to_parent = data.parent_T_body[i].act_wrench(&data.wrench[i]);
            data.wrench[p] += to_parent;
        }
    }
    check_output(robot, "tau", tau)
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
/// * backward pass: composite inertias `G^c_p += Ad(T_{i,p})ᵀ G^c_i Ad(T_{i,p})`;
/// * for each joint i: `F = G^c_i A_i`, `M_ii = A_iᵀ F`, and walking to the root
///   `F ← Ad(T_{j,p})ᵀ F`, `M_ip = M_pi = A_pᵀ F`.
pub fn crba_into(robot: &Robot, data: &mut Data, q: &[f64]) -> Result<(), ClassicError> {
    robot.check_vector("q", q)?;
    let n = robot.dof();
    for i in 0..n {
        data.parent_T_body[i] = robot.joint_transform(i, q[i]);
        data.composite[i] = robot.bodies[i].inertia;
    }
    // Backward pass: composite inertias, each in its own body frame.
    for i in (0..n).rev() {
        if let Some(p) = robot.joints[i].parent {
            let in_parent = data.composite[i].transformed(&data.parent_T_body[i]);
            data.composite[p] = data.composite[p].add(&in_parent);
        }
    }
    let m = &mut data.mass_matrix;
    for i in 0..n {
        let mut force = data.composite[i].mul_twist(&robot.joints[i].screw_axis);
        m[(i, i)] = robot.joints[i].screw_axis.dot(&force);
        let mut j = i;
        while let Some(p) = robot.joints[j].parent {
            force = data.parent_T_body[j].act_wrench(&force);
            j = p;
            let mij = robot.joints[j].screw_axis.dot(&force);
            m[(i, j)] = mij;
            m[(j, i)] = mij;
        }
    }
    Ok(())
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

/// In-place dense Cholesky `M = L Lᵀ` (lower triangle overwritten) and solve of `M x = b`.
fn cholesky_solve_in_place(
    robot: &Robot,
    m: &mut DMatrix<f64>,
    b: &mut [f64],
) -> Result<(), ClassicError> {
    let n = b.len();
    let scale = (0..n).fold(0.0f64, |s, i| s.max(m[(i, i)].abs()));
    for j in 0..n {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= m[(j, k)] * m[(j, k)];
        }
        if d <= 1e-14 * scale.max(f64::MIN_POSITIVE) || !d.is_finite() {
            return Err(ClassicError::SingularInertia {
                joint: robot.joints[j].name.clone(),
                pivot: d,
            });
        }
        let l = d.sqrt();
        m[(j, j)] = l;
        for i in j + 1..n {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= m[(i, k)] * m[(j, k)];
            }
            m[(i, j)] = s / l;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= m[(i, k)] * b[k];
        }
        b[i] = s / m[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= m[(k, i)] * b[k];
        }
        b[i] = s / m[(i, i)];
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
    // Pass 1: kinematics, rigid-body inertias and velocity-product bias wrenches.
    kinematics_pass(robot, data, q, qd);
    for i in 0..n {
        let inertia = &robot.bodies[i].inertia;
        let twist = &data.twist[i];
        data.art_inertia[i] = inertia.matrix();
        let mut bias = -ad_transpose_mul(twist, &inertia.mul_twist(twist));
        if let Some(e) = ext {
            bias -= e[i];
        }
        data.art_bias[i] = bias;
    }
    // Pass 2: articulated inertias and bias wrenches, tip to base.
    for i in (0..n).rev() {
        let axis = &robot.joints[i].screw_axis;
        let art = data.art_inertia[i];
        let (reduced, reduced_bias) = match known[i] {
            Known::Tau => {
                let u_vec = art * axis;
                let d = axis.dot(&u_vec);
                let scale = art.abs().max();
                if d <= 1e-12 * scale.max(1e-300) || !d.is_finite() {
                    return Err(ClassicError::MasslessSubtree {
                        joint: robot.joints[i].name.clone(),
                        inertia: d,
                    });
                }
                let d_inv = 1.0 / d;
                let u = tau[i] - axis.dot(&data.art_bias[i]);
                data.u_vec[i] = u_vec;
                data.d_inv[i] = d_inv;
                data.u_scalar[i] = u;
                let reduced = art - u_vec * (u_vec.transpose() * d_inv);
                let reduced_bias =
                    data.art_bias[i] + reduced * data.bias_accel[i] + u_vec * (u * d_inv);
                (reduced, reduced_bias)
            }
            Known::Qdd => {
                let prescribed = data.bias_accel[i] + axis * qdd[i];
                (art, data.art_bias[i] + art * prescribed)
            }
        };
        if let Some(p) = robot.joints[i].parent {
            // Ad(T_{i,p}) with T_{i,p} = parent_T_body⁻¹.
            let x = data.parent_T_body[i].inverse().adjoint();
            data.art_inertia[p] += x.transpose() * reduced * x;
            data.art_bias[p] += data.parent_T_body[i].act_wrench(&reduced_bias);
        }
    }
    // Pass 3: accelerations base to tip, and the torques of prescribed joints.
    let accel0 = base_accel(gravity);
    for i in 0..n {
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
                    .dot(&(data.art_inertia[i] * accel + data.art_bias[i]));
            }
        }
    }
    check_output(robot, "qdd", qdd)?;
    check_output(robot, "tau", tau)
}

/// Hybrid dynamics. `qdd` holds the known accelerations, `tau` the known torques (other entries
/// ignored); returns the complete `(qdd, tau)`. See [`hybrid_into`].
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
    robot.check_vector("tau", tau)?;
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
