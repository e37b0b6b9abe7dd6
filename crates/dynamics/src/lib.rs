//! The dynamics factor graphs of Xie & Dellaert, *A Unified Method for Solving Inverse, Forward,
//! and Hybrid Manipulator Dynamics using Factor Graphs*, solved by elimination with `fgdyn-elim`.
//!
//! With q and q̇ given, the twists follow from eq. (4), `V_i = Ad(T_{i,p}) V_p + A_i q̇_i`, and what
//! remains is a sparse **linear** system in the twist accelerations `V̇_i`, the wrenches `F_i`
//! (from the parent into body `i` through joint `i`, in body `i`'s frame), and for each joint
//! either `q̈_j` or `τ_j`, whichever is unknown:
//!
//! * (5) twist acceleration, per body: `V̇_i − Ad(T_{i,p}) V̇_p − A_i q̈_i = ad(V_i) A_i q̇_i`
//!   (for a root body `V̇_p` is the known base acceleration `V̇_0`);
//! * (6) wrench balance, per body, summing over all child joints (trees branch):
//!   `Σ_c Ad(T_{c,i})ᵀ F_c − F_i + G_i V̇_i = ad(V_i)ᵀ G_i V_i + G_i [0; g_i] + F^ext_i`,
//!   with gravity `g_i = R_{i,world} g` in the body frame;
//! * (7) torque, per joint: `A_jᵀ F_j − τ_j = 0`.
//!
//! Which of `q̈_j`, `τ_j` is known per joint makes the problem inverse, forward or hybrid
//! dynamics — one code path, one graph builder, different known variables ([`Known`]).
//!
//! [`DynamicsGraph`] holds the structure for one robot and one known/unknown choice;
//! [`DynamicsGraph::plan`] eliminates it symbolically under an [`Ordering`] (the paper's `rnea`,
//! `crba`, `aba`, any generic one, or a custom list) into a [`DynamicsPlan`], which then solves
//! any number of states with no allocation ([`DynamicsPlan::solve_into`]).
//!
//! ```
//! use fgdyn_dynamics::{DynamicsGraph, Input, Known, Ordering};
//! let robot = fgdyn_model::Robot::from_urdf_file(
//!     concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/rrr.urdf")).unwrap();
//! // Inverse dynamics with the RNEA ordering (Fig. 5 of the paper).
//! let graph = DynamicsGraph::new(&robot, &[Known::Qdd; 3]).unwrap();
//! let plan = graph.plan(&Ordering::Rnea).unwrap();
//! let (q, qd, qdd) = ([0.1, 0.2, 0.3], [0.5, -0.5, 1.0], [1.0, 2.0, 3.0]);
//! let out = plan.solve(&Input::new(&q, &qd, &qdd, &[0.0; 3])).unwrap();
//! // Forward dynamics with the ABA ordering gives the accelerations back.
//! let forward = DynamicsGraph::new(&robot, &[Known::Tau; 3]).unwrap().plan(&Ordering::Aba).unwrap();
//! let back = forward.solve(&Input::new(&q, &qd, &[0.0; 3], &out.tau)).unwrap();
//! assert!((back.qdd[2] - 3.0).abs() < 1e-10);
//! ```
#![allow(non_snake_case)]

mod batch;
mod blocks;
mod graph;
mod orderings;
mod pool;

pub use batch::{
    derivatives_batch_into, solve_batch, solve_batch_into, solve_batch_joints_into, BatchWorkspace,
    DerivativeBatchWorkspace,
};
pub use fgdyn_elim::OrderingMethod;
/// The loop factors: a part of the graph (`graph/loops.rs`), public as `fgdyn_dynamics::loops`.
pub use graph::loops;
pub use graph::loops::{FactorRole, LoopProblem, LoopSpec, PlaneMode, TreeJoint};
pub use graph::second_opinion;
pub use graph::{
    refines, DerivativeWorkspace, Derivatives, DynamicsGraph, DynamicsPlan, Input, Output, VarKind,
    Workspace, REFINE_MAGNITUDE, REFINE_STEPS, REFINE_TOL, REFINE_VELOCITY,
};
pub use orderings::{Ordering, ToOrdering};

/// The worked example of `docs/derivatives.md` (an LQR for the PUMA 560 from the derivatives),
/// run as a doc test.
#[cfg(doctest)]
#[doc = include_str!("../../../docs/derivatives.md")]
pub struct DerivativesGuide;

/// Which quantity is known at a joint: `fgdyn_model::Known`, the type `fgdyn-classic`
/// re-exports too.
pub use fgdyn_model::Known;

/// Errors of the dynamics graphs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// A bad input vector.
    #[error(transparent)]
    Input(#[from] fgdyn_model::QueryError),
    /// The known/unknown choice has the wrong length.
    #[error("{what}: {got} entries given, the robot has {expected}")]
    Length {
        /// Which input.
        what: &'static str,
        /// Given.
        got: usize,
        /// Expected.
        expected: usize,
    },
    /// An ordering name or list that does not fit.
    #[error("ordering: {0}")]
    Ordering(String),
    /// The elimination failed (structurally or numerically); variables are named.
    #[error("{context}: {source}")]
    Elim {
        /// What was being done, with joint names for the variables involved.
        context: String,
        /// The engine's error.
        #[source]
        source: fgdyn_elim::ElimError,
    },
    /// A workspace (or batch workspace) made by another plan.
    #[error("the {what} was made by another plan: make it with this plan's new_{what}")]
    ForeignWorkspace {
        /// `workspace` or `batch_workspace`.
        what: &'static str,
    },
    /// A loop joint that cannot be built or a state that cannot be assembled.
    #[error("loop joint \"{name}\": {why}")]
    Loop {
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
    /// A computation this graph does not support (e.g. the lane executor, derivatives or code
    /// generation on a graph with loops).
    #[error("{0}")]
    Unsupported(String),
    /// A result is not finite.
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
