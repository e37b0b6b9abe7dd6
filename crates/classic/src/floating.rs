//! Free-flyer dynamics: the robot's base is a moving body (`fgdyn_model::floating` holds the
//! representation and the conventions). The generalized vectors are laid out as
//! [`Robot::joint_layout`]: `q` has `7 + n` entries (`[x, y, z, qx, qy, qz, qw]` of the base,
//! then the joints), `q̇, q̈, τ` have `6 + n` (the base twist `[v; ω]` in the base frame, its
//! component-wise derivative, the wrench `[f; m]` on the base in the base frame; then the
//! joints). The permutation to our `[ω; v]` / `[m; f]` happens in `fgdyn_model::floating`.
//!
//! The passes are those of the fixed-base algorithms with the base as the root body `B`:
//! `V_B` given, the children's twists `V_i = Ad(T_{i,B}) V_B + A_i q̇_i`; gravity enters as the
//! base's fictitious acceleration `V̇'_B = V̇_B + [0; −R_Bᵀ g]` (`R_B` the base orientation).
//!
//! External wrenches (`ext`): `dof() + 1` entries, `ext[i]` on body `i` and `ext[dof()]` on the
//! base, each in its body frame (see `Robot::external_wrench_on_body`).

use crate::hybrid::{accel_pass, articulated_passes};
use crate::passes::{check_output, kinematics_pass};
use crate::rnea::rnea_passes;
use crate::{BaseData, ClassicError, Data, Gravity, Known};
use fgdyn_model::floating::{
    tau_from_wrench, twist_from_v, v_from_twist, wrench_from_tau, ROOT_NV,
};
use fgdyn_model::{QueryError, Robot};
use fgdyn_spatial::{ad_transpose_mul, Pose, Twist, Vec3, Wrench};
use nalgebra::DMatrix;

/// `[0; −R_Bᵀ g]`: gravity as the base's fictitious twist acceleration, in the base frame.
fn gravity_accel(world_T_base: &Pose, gravity: &Gravity) -> Twist {
    let g = world_T_base.rot.transpose() * gravity.0;
    Twist::new(0.0, 0.0, 0.0, -g.x, -g.y, -g.z)
}

/// Checks the robot has a floating base, `q` (nq), the `nv`-vectors and `ext`; returns
/// `world_T_base`.
fn check_ff(
    robot: &Robot,
    q: &[f64],
    vectors: &[(&str, &[f64])],
    ext: Option<&[Wrench]>,
) -> Result<Pose, ClassicError> {
    if robot.floating_base.is_none() {
        return Err(ClassicError::NoFloatingBase {
            robot: robot.name.clone(),
        });
    }
    let (world_T_base, _) = robot.split_q(q)?;
    for (what, v) in vectors {
        check_nv(robot, what, v)?;
    }
    if let Some(e) = ext {
        if e.len() != robot.dof() + 1 {
            return Err(ClassicError::WrenchCount {
                got: e.len(),
                expected: robot.dof() + 1,
            });
        }
    }
    Ok(world_T_base)
}

/// `got == expected` entries of `what`, else [`QueryError::Entries`].
pub(crate) fn check_len(what: &str, got: usize, expected: usize) -> Result<(), QueryError> {
    if got != expected {
        return Err(QueryError::Entries {
            what: what.to_string(),
            got,
            expected,
        });
    }
    Ok(())
}

/// An `nv`-vector: length and finiteness, naming the root's components.
pub(crate) fn check_nv(robot: &Robot, what: &str, v: &[f64]) -> Result<(), QueryError> {
    check_len(what, v.len(), robot.nv())?;
    if let Some(k) = v[..ROOT_NV].iter().position(|x| !fgdyn_model::in_range(*x)) {
        return Err(QueryError::bad_value(
            format!("{what}[{k}] (root_joint)"),
            v[k],
        ));
    }
    robot.check_vector(what, &v[ROOT_NV..])
}

fn check_out(robot: &Robot, what: &'static str, v: &[f64]) -> Result<(), ClassicError> {
    if let Some(k) = v[..ROOT_NV].iter().position(|x| !x.is_finite()) {
        return Err(ClassicError::Overflow {
            what,
            joint: format!("root_joint[{k}]"),
            value: v[k],
        });
    }
    check_output(robot, what, &v[ROOT_NV..])
}

fn split_ext<'a>(robot: &Robot, ext: Option<&'a [Wrench]>) -> (Option<&'a [Wrench]>, Wrench) {
    match ext {
        Some(e) => (Some(&e[..robot.dof()]), e[robot.dof()]),
        None => (None, Wrench::zeros()),
    }
}

/// Free-flyer inverse dynamics by RNEA, into `tau` (nv): the wrench on the base and the joint
/// torques that give `q̈` (nv, the base's included).
///
/// * forward pass from `V_B`, `V̇'_B = V̇_B + [0; −R_Bᵀ g]` as in [`crate::rnea_into`];
/// * the base: `F_B = G_B V̇'_B − ad(V_B)ᵀ G_B V_B − F^ext_B + Σ_children Ad(T_{c,B})ᵀ F_c`,
///   `τ_root = [f; m]` of `F_B`.
#[allow(clippy::too_many_arguments)]
pub fn rnea_ff_into(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
    tau: &mut [f64],
) -> Result<(), ClassicError> {
    let world_T_base = check_ff(robot, q, &[("qd", qd), ("qdd", qdd)], ext)?;
    check_len("tau (output)", tau.len(), robot.nv())?;
    let (ext, ext_base) = split_ext(robot, ext);
    let base_twist = twist_from_v(&qd[..ROOT_NV]);
    let base_accel = twist_from_v(&qdd[..ROOT_NV]);
    let accel0 = base_accel + gravity_accel(&world_T_base, gravity);
    kinematics_pass(robot, data, &q[7..], &qd[ROOT_NV..], Some(&base_twist));
    let (tau_root, tau_joints) = tau.split_at_mut(ROOT_NV);
    rnea_passes(robot, data, &qdd[ROOT_NV..], &accel0, ext, tau_joints);
    let g = &data.base.inertia;
    let mut wrench =
        g.mul_twist(&accel0) - ad_transpose_mul(&base_twist, &g.mul_twist(&base_twist)) - ext_base;
    for &c in &robot.base_children {
        wrench += data.parent_T_body[c].act_wrench(&data.wrench[c]);
    }
    tau_root.copy_from_slice(&tau_from_wrench(&wrench));
    data.base = BaseData {
        world_T_base,
        twist: base_twist,
        twist_accel: base_accel,
        wrench,
        ..data.base
    };
    check_out(robot, "tau", tau)
}

/// Free-flyer inverse dynamics by RNEA. See [`rnea_ff_into`].
pub fn rnea_ff(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<Vec<f64>, ClassicError> {
    Data::fresh_output(robot, robot.nv(), |data, tau| {
        rnea_ff_into(robot, data, q, qd, qdd, gravity, ext, tau)
    })
}

/// Free-flyer bias forces `h(q, q̇)` (nv): RNEA with `q̈ = 0`.
pub fn bias_forces_ff(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    gravity: &Gravity,
) -> Result<Vec<f64>, ClassicError> {
    rnea_ff(robot, q, qd, &vec![0.0; robot.nv()], gravity, None)
}

/// Free-flyer gravity forces `g(q)` (nv): RNEA with `q̇ = q̈ = 0`.
pub fn gravity_torques_ff(
    robot: &Robot,
    q: &[f64],
    gravity: &Gravity,
) -> Result<Vec<f64>, ClassicError> {
    let zeros = vec![0.0; robot.nv()];
    rnea_ff(robot, q, &zeros, &zeros, gravity, None)
}

/// The free-flyer joint-space inertia matrix `M(q)` (nv × nv), column `k` = RNEA with
/// `q̇ = 0`, no gravity and `q̈ = e_k` (Featherstone's method 1, O(nv · n)).
pub fn mass_matrix_ff(robot: &Robot, q: &[f64]) -> Result<DMatrix<f64>, ClassicError> {
    let nv = robot.nv();
    let mut data = Data::new(robot);
    let (zeros, mut unit, mut col) = (vec![0.0; nv], vec![0.0; nv], vec![0.0; nv]);
    let no_gravity = Gravity(Vec3::zeros());
    let mut m = DMatrix::zeros(nv, nv);
    for k in 0..nv {
        unit[k] = 1.0;
        rnea_ff_into(
            robot,
            &mut data,
            q,
            &zeros,
            &unit,
            &no_gravity,
            None,
            &mut col,
        )?;
        m.column_mut(k).copy_from_slice(&col);
        unit[k] = 0.0;
    }
    Ok(m)
}

/// Free-flyer hybrid dynamics by one articulated-body pass ([`crate::hybrid_into`] with the base
/// as the root body). `known` has one entry per joint of [`Robot::joint_layout`] (the root's
/// first, for all 6 of its components). On input `qdd` and `tau` (nv) hold the known values; on
/// output both are complete.
///
/// * passes 1 and 2 as for a fixed base, the base children's articulated inertias and bias
///   wrenches added to the base's `I^A_B = G_B + Σ …`, `p^A_B = −ad(V_B)ᵀ G_B V_B − F^ext_B + Σ …`;
/// * the base: τ known: `V̇'_B = (I^A_B)⁻¹ (F_B − p^A_B)`; q̈ known: `F_B = I^A_B V̇'_B + p^A_B`
///   (with `V̇'_B = V̇_B + [0; −R_Bᵀ g]`);
/// * pass 3 from `V̇'_B`.
#[allow(clippy::too_many_arguments)]
pub fn hybrid_ff_into(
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
    let world_T_base = check_ff(robot, q, &[("qd", qd)], ext)?;
    let n = robot.dof();
    if known.len() != n + 1 || qdd.len() != robot.nv() || tau.len() != robot.nv() {
        return Err(QueryError::Entries {
            what: "known (one per joint) / qdd / tau".into(),
            got: known.len().min(qdd.len()).min(tau.len()),
            expected: n + 1,
        }
        .into());
    }
    let layout_known = |k: usize| if k < ROOT_NV { known[0] } else { known[k - 5] };
    for k in 0..robot.nv() {
        let (what, v) = match layout_known(k) {
            Known::Qdd => ("qdd", qdd[k]),
            Known::Tau => ("tau", tau[k]),
        };
        if !fgdyn_model::in_range(v) {
            let joint = match k.checked_sub(ROOT_NV) {
                None => "root_joint".to_string(),
                Some(j) => robot.joints[j].name.clone(),
            };
            return Err(QueryError::bad_value(format!("{what}[{k}] ({joint})"), v).into());
        }
    }
    let (qdd_root, qdd_joints) = qdd.split_at_mut(ROOT_NV);
    let (tau_root, tau_joints) = tau.split_at_mut(ROOT_NV);
    hybrid_ff_passes(
        robot,
        data,
        world_T_base,
        &q[7..],
        qd,
        (known[0], &known[1..]),
        gravity,
        ext,
        (qdd_root, qdd_joints),
        (tau_root, tau_joints),
    )?;
    check_out(robot, "qdd", qdd)?;
    check_out(robot, "tau", tau)
}

/// The passes of [`hybrid_ff_into`] (inputs checked), the root's and the joints' parts apart.
#[allow(clippy::too_many_arguments)]
fn hybrid_ff_passes(
    robot: &Robot,
    data: &mut Data,
    world_T_base: Pose,
    q: &[f64],
    qd: &[f64],
    (root_known, known): (Known, &[Known]),
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
    (qdd_root, qdd): (&mut [f64], &mut [f64]),
    (tau_root, tau): (&mut [f64], &mut [f64]),
) -> Result<(), ClassicError> {
    let (ext, ext_base) = split_ext(robot, ext);
    let base_twist = twist_from_v(&qd[..ROOT_NV]);
    kinematics_pass(robot, data, q, &qd[ROOT_NV..], Some(&base_twist));
    let g = &data.base.inertia;
    data.base.art_inertia = data.base.rigid;
    data.base.art_bias = -ad_transpose_mul(&base_twist, &g.mul_twist(&base_twist)) - ext_base;
    articulated_passes(robot, data, known, ext, qdd, tau, true)?;
    let grav = gravity_accel(&world_T_base, gravity);
    let (accel0, wrench) = match root_known {
        Known::Tau => {
            let wrench = wrench_from_tau(tau_root);
            let rhs = wrench - data.base.art_bias;
            let chol = data.base.art_inertia.matrix().cholesky().ok_or_else(|| {
                ClassicError::MasslessSubtree {
                    joint: "root_joint".into(),
                    inertia: data.base.art_inertia.max_abs(),
                }
            })?;
            let accel0 = chol.solve(&rhs);
            qdd_root.copy_from_slice(&v_from_twist(&(accel0 - grav)));
            (accel0, wrench)
        }
        Known::Qdd => {
            let accel0 = twist_from_v(qdd_root) + grav;
            let wrench = data.base.art_inertia.mul_twist(&accel0) + data.base.art_bias;
            tau_root.copy_from_slice(&tau_from_wrench(&wrench));
            (accel0, wrench)
        }
    };
    accel_pass(robot, data, known, &accel0, qdd, tau);
    data.base = BaseData {
        world_T_base,
        twist: base_twist,
        twist_accel: accel0 - grav,
        wrench,
        ..data.base
    };
    Ok(())
}

/// Free-flyer hybrid dynamics. See [`hybrid_ff_into`].
#[allow(clippy::too_many_arguments)]
pub fn hybrid_ff(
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
        hybrid_ff_into(robot, data, q, qd, known, gravity, ext, qdd, tau)
    })
}

/// Free-flyer forward dynamics by ABA: `q̈` (nv, the base's included) from `τ` (nv, the wrench
/// on the base first; zero for a free body). Hybrid dynamics with every force known.
#[allow(clippy::too_many_arguments)]
pub fn aba_ff_into(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
    qdd: &mut [f64],
) -> Result<(), ClassicError> {
    let world_T_base = check_ff(robot, q, &[("qd", qd), ("tau", tau)], ext)?;
    check_len("qdd (output)", qdd.len(), robot.nv())?;
    let mut tau_root = [0.0; ROOT_NV];
    tau_root.copy_from_slice(&tau[..ROOT_NV]);
    let mut tau_joints = std::mem::take(&mut data.scratch);
    tau_joints.copy_from_slice(&tau[ROOT_NV..]);
    let known = std::mem::take(&mut data.all_tau);
    let (qdd_root, qdd_joints) = qdd.split_at_mut(ROOT_NV);
    let res = hybrid_ff_passes(
        robot,
        data,
        world_T_base,
        &q[7..],
        qd,
        (Known::Tau, &known),
        gravity,
        ext,
        (qdd_root, qdd_joints),
        (&mut tau_root, &mut tau_joints),
    );
    data.scratch = tau_joints;
    data.all_tau = known;
    res?;
    check_out(robot, "qdd", qdd)
}

/// Free-flyer forward dynamics by ABA. See [`aba_ff_into`].
pub fn aba_ff(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<Vec<f64>, ClassicError> {
    Data::fresh_output(robot, robot.nv(), |data, qdd| {
        aba_ff_into(robot, data, q, qd, tau, gravity, ext, qdd)
    })
}
