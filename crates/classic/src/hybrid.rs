//! Hybrid dynamics by one articulated-body pass (q̈ known on some joints, τ on the others), and
//! the articulated-body algorithm as its case of every τ known.

use crate::passes::{
    base_accel, check_inputs, check_output, check_vector, kinematics_pass, MotionOps,
};
use crate::{ClassicError, Data, Gravity, Known};
use fgdyn_model::{QueryError, Robot};
use fgdyn_spatial::{ad_transpose_mul, Twist, Wrench};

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
        if !fgdyn_model::in_range(v) {
            return Err(ClassicError::Input(QueryError::bad_value(
                format!("{what}[{j}] ({})", robot.joints[j].name),
                v,
            )));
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
pub(crate) fn articulated_passes(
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
pub(crate) fn accel_pass(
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
    Data::fresh_pair(robot, qdd, tau, |data, qdd, tau| {
        hybrid_into(robot, data, q, qd, known, gravity, ext, qdd, tau)
    })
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
    Data::fresh_output(robot, robot.dof(), |data, qdd| {
        aba_into(robot, data, q, qd, tau, gravity, ext, qdd)
    })
}
