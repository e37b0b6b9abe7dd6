//! Inverse dynamics by the recursive Newton–Euler algorithm, and what it computes with q̈ = 0
//! (bias forces) or q̇ = q̈ = 0 (gravity torques).

use crate::passes::{
    base_accel, check_inputs, check_output, check_output_len, kinematics_pass, MotionOps,
};
use crate::{ClassicError, Data, Gravity};
use fgdyn_model::Robot;
use fgdyn_spatial::{ad, ad_transpose_mul, Twist, Wrench};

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
pub(crate) fn rnea_passes(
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

/// Inverse dynamics τ = M(q) q̈ + h(q, q̇) − Jᵀ F_ext by RNEA. See [`rnea_into`].
pub fn rnea(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<Vec<f64>, ClassicError> {
    Data::fresh_output(robot, robot.dof(), |data, tau| {
        rnea_into(robot, data, q, qd, qdd, gravity, ext, tau)
    })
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

/// How well `(q̈, τ)` satisfy the equations of motion: `max |rnea(q, q̇, q̈) − τ|` relative to
/// the sizes of the terms, no external wrenches. A check of any solver's answer that needs no
/// answer of our own to compare with (the fuzz harness and the singular-problem tests use it).
///
/// The sizes are those a backward-stable solver's rounding is relative to: `|τ|` and the
/// magnitudes [`rnea_magnitudes`] of every product RNEA sums (`G V̇`, `ad(V)ᵀ G V`,
/// `ad(V) A q̇`, gravity), not their net value: a bias `h` of 1e21 summed from velocity
/// products of 1e24 (q̇ = 1e12) is only known to 1e8.
pub fn rnea_residual(
    robot: &Robot,
    (q, qd): (&[f64], &[f64]),
    (qdd, tau): (&[f64], &[f64]),
    gravity: &Gravity,
) -> Result<f64, ClassicError> {
    let full = rnea(robot, q, qd, qdd, gravity, None)?;
    let terms = rnea_magnitudes(robot, q, qd, qdd, gravity)?;
    let amax = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let scale = 1e-300 + amax(tau) + amax(&terms);
    let r = (full.iter().zip(tau)).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    Ok(r / scale)
}

/// RNEA on magnitudes: per joint, an upper bound of the absolute values of the terms its `τ_i`
/// is summed from. The passes of [`rnea_into`] with every matrix replaced by its entrywise
/// absolute value and every vector by its magnitude (`|X|` of `Ad(T_{i,p})`, `|G_i|`,
/// `|ad(V)|`), so the bound holds whatever cancels:
///
/// * `|V_i| = |X_i| |V_p| + |A_i| |q̇_i|`,
/// * `|V̇_i| = |X_i| |V̇_p| + |A_i| |q̈_i| + |ad(V_i)| |A_i| |q̇_i|` (`|V̇_0| = |g|`),
/// * `|F_i| = |G_i| |V̇_i| + |ad(V_i)|ᵀ |G_i| |V_i| + Σ_c |X_c|ᵀ |F_c|`,
/// * `|τ_i| = |A_i|ᵀ |F_i|`.
pub fn rnea_magnitudes(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    gravity: &Gravity,
) -> Result<Vec<f64>, ClassicError> {
    check_inputs(robot, &[("q", q), ("qd", qd), ("qdd", qdd)], None)?;
    let n = robot.dof();
    let abs_ad = |v: &Twist| ad(v).abs();
    let (mut twist, mut accel) = (vec![Twist::zeros(); n], vec![Twist::zeros(); n]);
    let mut wrench = vec![Wrench::zeros(); n];
    let mut x = Vec::with_capacity(n);
    let accel0 = base_accel(gravity).abs();
    for (i, joint) in robot.joints.iter().enumerate() {
        // |Ad(T_{i,p})|: the absolute adjoint of body i seen from its parent.
        let xi = robot.joint_transform(i, q[i]).inverse().adjoint().abs();
        let axis = joint.screw_axis.abs();
        let (v_p, a_p) = match joint.parent {
            None => (Twist::zeros(), accel0),
            Some(p) => (twist[p], accel[p]),
        };
        twist[i] = xi * v_p + axis * qd[i].abs();
        accel[i] = xi * a_p + axis * qdd[i].abs() + abs_ad(&twist[i]) * axis * qd[i].abs();
        let g = robot.bodies[i].inertia.matrix().abs();
        wrench[i] = g * accel[i] + abs_ad(&twist[i]).transpose() * (g * twist[i]);
        x.push(xi);
    }
    let mut tau = vec![0.0; n];
    for i in (0..n).rev() {
        let joint = &robot.joints[i];
        tau[i] = joint.screw_axis.abs().dot(&wrench[i]);
        if let Some(p) = joint.parent {
            let to_parent = x[i].transpose() * wrench[i];
            wrench[p] += to_parent;
        }
    }
    if tau.iter().all(|t| t.is_finite()) {
        Ok(tau)
    } else {
        check_output(robot, "tau (magnitudes)", &tau).map(|_| tau)
    }
}
