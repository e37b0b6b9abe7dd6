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
mod crba;
mod data;
mod error;
mod floating;
mod frames;
mod hybrid;
mod passes;
mod rnea;

use fgdyn_spatial::Vec3;

/// Gravity acceleration in the world frame (default (0, 0, −9.81) m/s²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gravity(pub Vec3);

impl Default for Gravity {
    fn default() -> Self {
        Gravity(Vec3::new(0.0, 0.0, -9.81))
    }
}

/// Which quantity is known at a joint in hybrid dynamics: `fgdyn_model::Known`, the type
/// `fgdyn-dynamics` re-exports too.
pub use fgdyn_model::Known;

pub use contact::{
    contact_jacobian, contact_wrenches, forward_contacts, hybrid_contacts, inverse_contacts,
    ContactJacobian, ContactSolution, CONTACT_ACCEL_TOL, CONTACT_RANK_TOL,
};
pub use crba::{crba, crba_into, forward_dynamics_crba, forward_dynamics_crba_into};
pub use data::{BaseData, Data, SolveInto};
pub use error::ClassicError;
pub use floating::{
    aba_ff, aba_ff_into, bias_forces_ff, gravity_torques_ff, hybrid_ff, hybrid_ff_into,
    mass_matrix_ff, rnea_ff, rnea_ff_into,
};
pub use hybrid::{aba, aba_into, hybrid, hybrid_into};
pub use rnea::{bias_forces, gravity_torques, rnea, rnea_into, rnea_magnitudes, rnea_residual};

#[cfg(test)]
mod tests {
    use super::*;
    use fgdyn_model::{JointMotion, Robot};
    use fgdyn_spatial::Vec6;

    pub(crate) fn robot(name: &str) -> Robot {
        Robot::from_urdf_file(format!(
            "{}/../../tests/reference/models/{name}.urdf",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap()
    }

    /// `n` pseudo-random values in `[-scale, scale]` (an LCG from `seed`).
    pub(crate) fn state(n: usize, seed: u64, scale: f64) -> Vec<f64> {
        fgdyn_testdata::states::Lcg(seed).values(n, scale)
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
            JointMotion::RevoluteAxis { k: 2, sign: -1.0 }
        );
        assert!(matches!(
            kinds([0.6, 0.8, 0.0, 0.0, 0.0, 0.0]),
            JointMotion::Revolute(_)
        ));
        assert!(matches!(
            kinds([0.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
            JointMotion::Prismatic(_)
        ));
        assert_eq!(kinds([0.0, 0.0, 1.0, 0.1, 0.0, 0.0]), JointMotion::Screw);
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
