//! The floating base: one concept, documented here, used by every crate.
//!
//! **What it is.** [`Robot::with_floating_base`] (or a URDF `floating` joint from a `world` link)
//! makes the root link a moving body, the **base**: the root link plus every link fixed to it
//! ([`FloatingBase::body`], its inertia in the root link frame = the base frame). A free-flyer
//! joint, named [`ROOT_JOINT`] (`"root_joint"`), connects it to the world. It is placed first.
//!
//! **Representation.** The 1-DoF joints stay exactly as they are ([`Robot::joints`], `dof()` of
//! them, `q, q̇` one entry per joint); the root joint is described separately by
//! [`Robot::floating_base`]. A joint with `parent == None` hangs from the base body (which is the
//! world when there is no floating base), and a [`LinkFrame`](crate::LinkFrame) with `body ==
//! None` is fixed to the base: its `body_T_link` is its pose in the base frame. Every pose the
//! fixed-base model computes (forward kinematics, link poses) is therefore relative to the base;
//! the world pose is `world_T_base(q_root) ·` that pose.
//!
//! **Interface layout** ([`Robot::joint_layout`]): with a floating base the generalized vectors
//! have `nq = 7 + n` (q) and `nv = 6 + n` (q̇, q̈, τ) entries, the root's first:
//!
//! | joint | nq | nv | idx_q | idx_v |
//! |---|---|---|---|---|
//! | `root_joint` | 7 | 6 | 0 | 0 |
//! | joint `j` | 1 | 1 | 7 + j | 6 + j |
//!
//! **Conventions at the interface** (Pinocchio's, so users can compare and switch):
//! - `q_root = [x, y, z, qx, qy, qz, qw]`: the base position in the world and its orientation as a
//!   unit quaternion (x, y, z, w order). A quaternion whose norm differs from 1 by more than
//!   [`UNIT_QUATERNION_TOL`] is an error ([`QueryError::NotUnitQuaternion`]); within it, it is
//!   normalised.
//! - `q̇_root = [v; ω]`: the base twist in the **base frame, linear first**; `q̈_root` its
//!   component-wise time derivative in that frame.
//! - `τ_root = [f; m]`: the wrench applied to the base (about its origin) in the base frame
//!   (zero for a free body).
//!
//! Inside fgdyn twists are `[ω; v]` and wrenches `[m; f]`; the functions here are the **one
//! place** where the permutation happens ([`twist_from_v`], [`v_from_twist`],
//! [`wrench_from_tau`], [`tau_from_wrench`]). The base twist in the base frame is exactly our
//! body twist `V_base`, and its component-wise derivative is our body twist acceleration
//! `V̇_base`, so no other change of quantity is needed.

use crate::{Body, QueryError};
use fgdyn_spatial::{Pose, Twist, Vec3, Wrench};

/// The name of the free-flyer root joint added by [`Robot::with_floating_base`](crate::Robot::with_floating_base).
pub const ROOT_JOINT: &str = "root_joint";
/// Entries of the root joint in `q`.
pub const ROOT_NQ: usize = 7;
/// Entries of the root joint in `q̇`, `q̈`, `τ`.
pub const ROOT_NV: usize = 6;
/// How far the norm of the root quaternion may be from 1.
pub const UNIT_QUATERNION_TOL: f64 = 1e-9;

/// The floating base of a robot: the free-flyer root joint and the body it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct FloatingBase {
    /// The root joint's name ([`ROOT_JOINT`], or the URDF `floating` joint's name).
    pub joint_name: String,
    /// The base body: named after the root link, its inertia (root link plus every link fixed
    /// to it) in the root link frame, its children the joints with `parent == None`.
    pub body: Body,
}

/// Where one joint's entries sit in the generalized vectors (`fgdyn info --json`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JointSlot {
    /// Joint name.
    pub name: String,
    /// Entries in `q`.
    pub nq: usize,
    /// Entries in `q̇`, `q̈`, `τ`.
    pub nv: usize,
    /// Offset in `q`.
    pub idx_q: usize,
    /// Offset in `q̇`, `q̈`, `τ`.
    pub idx_v: usize,
}

/// `world_T_base` from `q_root = [x, y, z, qx, qy, qz, qw]`; `what` names the vector in errors.
pub fn pose_from_q(what: &str, q_root: &[f64]) -> Result<Pose, QueryError> {
    if q_root.len() != ROOT_NQ {
        return Err(QueryError::Entries {
            what: format!("{what} of the root joint (x, y, z, qx, qy, qz, qw)"),
            got: q_root.len(),
            expected: ROOT_NQ,
        });
    }
    const NAMES: [&str; 7] = ["x", "y", "z", "qx", "qy", "qz", "qw"];
    for (k, x) in q_root.iter().enumerate() {
        if !crate::in_range(*x) {
            return Err(QueryError::bad_value(
                format!("{what}[{k}] (root {})", NAMES[k]),
                *x,
            ));
        }
    }
    let [x, y, z, w] = [q_root[3], q_root[4], q_root[5], q_root[6]];
    let norm = (x * x + y * y + z * z + w * w).sqrt();
    if (norm - 1.0).abs() > UNIT_QUATERNION_TOL || norm.is_nan() {
        return Err(QueryError::NotUnitQuaternion {
            what: format!("{what}[3..7] (root quaternion qx, qy, qz, qw)"),
            norm,
        });
    }
    let rot = fgdyn_spatial::rot_from_unit_quat(x / norm, y / norm, z / norm, w / norm);
    Ok(Pose::new(rot, Vec3::new(q_root[0], q_root[1], q_root[2])))
}

/// Our base twist `[ω; v]` from `q̇_root = [v; ω]` (also `q̈_root` → `V̇_base`).
#[inline]
pub fn twist_from_v(v: &[f64]) -> Twist {
    Twist::new(v[3], v[4], v[5], v[0], v[1], v[2])
}

/// `q̇_root = [v; ω]` from our base twist `[ω; v]` (also `V̇_base` → `q̈_root`).
#[inline]
pub fn v_from_twist(t: &Twist) -> [f64; 6] {
    [t[3], t[4], t[5], t[0], t[1], t[2]]
}

/// Our base wrench `[m; f]` from `τ_root = [f; m]`.
#[inline]
pub fn wrench_from_tau(tau: &[f64]) -> Wrench {
    Wrench::new(tau[3], tau[4], tau[5], tau[0], tau[1], tau[2])
}

/// `τ_root = [f; m]` from our base wrench `[m; f]`.
#[inline]
pub fn tau_from_wrench(w: &Wrench) -> [f64; 6] {
    [w[3], w[4], w[5], w[0], w[1], w[2]]
}

/// `q_root ⊕ dq_root`, Pinocchio's `integrate` for the free-flyer: the base moves by the body
/// twist `dq_root = [dv; dω]` (base frame, linear first) for unit time, `world_T_base ←
/// world_T_base · exp([dω; dv])` (the SE(3) exponential: `R = exp([dω]×)`,
/// `p = (I + (1 − cos θ)/θ² [dω]× + (θ − sin θ)/θ³ [dω]×²) dv`, `θ = |dω|`); the quaternion is
/// `quat(q_root) · quat(exp([dω]×))`, renormalised. `dq_root` needs 6 finite entries.
pub fn integrate_root(q_root: &[f64], dq_root: &[f64]) -> Result<[f64; ROOT_NQ], QueryError> {
    let pose = pose_from_q("q", q_root)?;
    if dq_root.len() != ROOT_NV {
        return Err(QueryError::Entries {
            what: "dq of the root joint (dv, dω)".into(),
            got: dq_root.len(),
            expected: ROOT_NV,
        });
    }
    if let Some(k) = dq_root.iter().position(|x| !crate::in_range(*x)) {
        return Err(QueryError::bad_value(
            format!("dq[{k}] (root joint)"),
            dq_root[k],
        ));
    }
    let dv = Vec3::new(dq_root[0], dq_root[1], dq_root[2]);
    let dw = Vec3::new(dq_root[3], dq_root[4], dq_root[5]);
    let theta = dw.norm();
    // (1 − cos θ)/θ², (θ − sin θ)/θ³, sin(θ/2)/θ by their series near 0.
    let (c1, c2, s_half) = if theta < 1e-4 {
        let t2 = theta * theta;
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0, 0.5 - t2 / 48.0)
    } else {
        (
            (1.0 - theta.cos()) / (theta * theta),
            (theta - theta.sin()) / (theta * theta * theta),
            (0.5 * theta).sin() / theta,
        )
    };
    let p = dv + dw.cross(&dv) * c1 + dw.cross(&dw.cross(&dv)) * c2;
    let trans = pose.trans + pose.rot * p;
    // Hamilton product quat(q_root) · (s_half dω, cos(θ/2)).
    let (x0, y0, z0, w0) = (q_root[3], q_root[4], q_root[5], q_root[6]);
    let n0 = (x0 * x0 + y0 * y0 + z0 * z0 + w0 * w0).sqrt();
    let (x0, y0, z0, w0) = (x0 / n0, y0 / n0, z0 / n0, w0 / n0);
    let (x1, y1, z1, w1) = (
        dw.x * s_half,
        dw.y * s_half,
        dw.z * s_half,
        (0.5 * theta).cos(),
    );
    let quat = [
        w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
        w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
        w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1,
        w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
    ];
    let n = quat.iter().map(|c| c * c).sum::<f64>().sqrt();
    Ok([
        trans.x,
        trans.y,
        trans.z,
        quat[0] / n,
        quat[1] / n,
        quat[2] / n,
        quat[3] / n,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use fgdyn_spatial::Mat3;

    #[test]
    fn quaternion_conventions() {
        // 90° about z: qz = qw = 1/√2; x maps to y.
        let s = 0.5f64.sqrt();
        let p = pose_from_q("q", &[1.0, 2.0, 3.0, 0.0, 0.0, s, s]).unwrap();
        assert!((p.rot * Vec3::x() - Vec3::y()).norm() < 1e-15);
        assert_eq!(p.trans, Vec3::new(1.0, 2.0, 3.0));
        // 180° about x: qx = 1.
        let p = pose_from_q("q", &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]).unwrap();
        assert!((p.rot * Vec3::y() + Vec3::y()).norm() < 1e-15);
        let e = pose_from_q("q", &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0 + 2e-9]).unwrap_err();
        assert!(e.to_string().contains("not a unit quaternion"), "{e}");
        assert!(pose_from_q("q", &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0 + 5e-10]).is_ok());
        let e = pose_from_q("q", &[0.0; 6]).unwrap_err();
        assert!(e.to_string().contains("6 entries"), "{e}");
        let e = pose_from_q("q", &[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0, 1.0]).unwrap_err();
        assert!(e.to_string().contains("q[1] (root y)"), "{e}");
    }

    #[test]
    fn integrate_moves_the_base_in_its_own_frame() {
        // Base turned 90° about z: a body-frame dv along x moves it along world y; dω about the
        // body x turns it about world y.
        let s = 0.5f64.sqrt();
        let q = [1.0, 2.0, 3.0, 0.0, 0.0, s, s];
        let q1 = integrate_root(&q, &[0.5, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
        assert!(
            (q1[0] - 1.0).abs() < 1e-15 && (q1[1] - 2.5).abs() < 1e-15,
            "{q1:?}"
        );
        assert_eq!(&q1[3..], &q[3..]);
        let a = 0.3;
        let q2 = integrate_root(&q, &[0.0, 0.0, 0.0, a, 0.0, 0.0]).unwrap();
        let r = pose_from_q("q", &q2).unwrap().rot;
        let expected = pose_from_q("q", &q).unwrap().rot
            * Mat3::new(1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, a.sin(), a.cos());
        assert!((r - expected).amax() < 1e-15, "{r} vs {expected}");
        // Translation and rotation together: exp of the twist, whose translation is V(ω) dv;
        // a full turn (θ = 2π) about the body z of a dv along x gives p = 0.
        let q3 = integrate_root(
            &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            &[1.0, 0.0, 0.0, 0.0, 0.0, std::f64::consts::TAU],
        )
        .unwrap();
        assert!(q3[..3].iter().all(|x| x.abs() < 1e-14), "{q3:?}");
        // Near θ = 0 the series agree with the closed form.
        let small = integrate_root(&q, &[0.1, 0.2, 0.3, 0.9e-4, 0.0, 0.0]).unwrap();
        let above = integrate_root(&q, &[0.1, 0.2, 0.3, 1.1e-4, 0.0, 0.0]).unwrap();
        assert!((small[0] - above[0]).abs() < 1e-4);
        assert!(integrate_root(&q, &[0.0; 5]).is_err());
        assert!(integrate_root(&q, &[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0]).is_err());
    }

    #[test]
    fn permutations_are_inverse_and_put_linear_first() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let t = twist_from_v(&v);
        assert_eq!(fgdyn_spatial::angular(&t), Vec3::new(4.0, 5.0, 6.0));
        assert_eq!(fgdyn_spatial::linear(&t), Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(v_from_twist(&t), v);
        let w = wrench_from_tau(&v);
        assert_eq!(fgdyn_spatial::linear(&w), Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(tau_from_wrench(&w), v);
    }
}
