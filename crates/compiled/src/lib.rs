//! A robot-specific compiled solver made at build time: `build.rs` runs
//! [`fgdyn_codegen::generate_file`] on the UR5 and this crate `include!`s the generated modules.
//! A user's crate does the same with its own robot: `fgdyn-codegen` as a build dependency, one
//! call per problem in `build.rs`, one `include!` per module — and nothing of fgdyn at run time.
//!
//! ```
//! use fgdyn_compiled::{ur5_forward, ur5_inverse};
//! let (q, qd, qdd) = ([0.1; 6], [0.2; 6], [0.3; 6]);
//! let mut tau = [0.0; 6];
//! ur5_inverse::solve(&q, &qd, &qdd, &mut tau).unwrap();
//! let mut back = [0.0; 6];
//! ur5_forward::solve(&q, &qd, &tau, &mut back).unwrap();
//! assert!(back.iter().zip(&qdd).all(|(a, b)| (a - b).abs() < 1e-9));
//! ```

/// UR5 inverse dynamics (RNEA ordering): `known` = q̈, `solved` = τ.
pub mod ur5_inverse {
    include!(concat!(env!("OUT_DIR"), "/ur5_inverse.rs"));
}

/// UR5 forward dynamics (ABA ordering): `known` = τ, `solved` = q̈.
pub mod ur5_forward {
    include!(concat!(env!("OUT_DIR"), "/ur5_forward.rs"));
}
