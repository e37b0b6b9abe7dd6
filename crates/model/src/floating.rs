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
        if !x.is_finite() {
            return Err(QueryError::NotFinite {
                what: format!("{what}[{k}] (root {})", NAMES[k]),
                value: *x,
            });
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

#[cfg(test)]
mod tests {
    use super::*;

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
