//! Generic sparse elimination of linear factor graphs with hard (equality) and soft
//! (least-squares) factors, in GTSAM's vocabulary: factors, conditionals, Bayes nets and Bayes
//! trees. This crate knows nothing about robots; `fgdyn` builds its dynamics graphs on it
//! (Xie & Dellaert, *A Unified Method for Solving Inverse, Forward, and Hybrid Manipulator
//! Dynamics using Factor Graphs*).
//!
//! Workflow:
//! 1. Build a [`Graph`] of block variables and factors `Σ_k A_k x_k = b` (structure only).
//! 2. Choose an [`Ordering`] with [`ordering`] and an [`OrderingMethod`].
//! 3. [`Plan::new`] runs symbolic elimination once: the Bayes net, the Bayes tree, fill-in,
//!    flops, and the exact block operations of the numeric phase.
//! 4. Refill the value arena ([`Graph::new_values`]) and call [`Plan::solve_into`] as often as
//!    needed: no allocation, no look-ups, no dynamic dispatch.
//!
//! Hard rows are exact constraints (never large-weight penalties); soft rows are minimised in
//! the least-squares sense subject to them (the null-space method). Numeric failures are
//! errors naming the variables involved ([`ElimError::RankDeficient`],
//! [`ElimError::Inconsistent`]), never NaNs.
//!
//! ```
//! use fgdyn_elim::{ordering, BlockKind, FactorKind, Graph, OrderingMethod, Plan};
//! // x + y = 3, x - y = 1  →  x = 2, y = 1
//! let mut g = Graph::new();
//! let x = g.add_variable("x", 1);
//! let y = g.add_variable("y", 1);
//! let f = g.add_factor(FactorKind::Hard, 2, &[(x, BlockKind::Dense), (y, BlockKind::Dense)]).unwrap();
//! let mut v = g.new_values();
//! v[g.block_range(f, 0)].copy_from_slice(&[1.0, 1.0]);
//! v[g.block_range(f, 1)].copy_from_slice(&[1.0, -1.0]);
//! v[g.rhs_range(f)].copy_from_slice(&[3.0, 1.0]);
//! let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Colamd).unwrap()).unwrap();
//! let s = plan.solve(&v).unwrap();
//! assert!((s[0] - 2.0).abs() < 1e-12 && (s[1] - 1.0).abs() < 1e-12);
//! ```

mod error;
mod faer_orderings;
mod fast;
mod graph;
mod kernels;
mod multi_rhs;
mod ordering;
mod plan;
pub mod simd;
mod solve;
mod solve_lanes;

pub use error::ElimError;
pub use fast::lanes::LaneWorkspace;
pub use graph::{BlockKind, DenseSystem, FactorId, FactorKind, Graph, VarId};
pub use kernels::{LU_PIVOT_TOL, RANK_TOL};
pub use multi_rhs::RhsWorkspace;
pub use ordering::{ordering, Ordering, OrderingMethod};
pub use plan::{
    BayesTree, Clique, Conditional, FactorInfo, FactorOrigin, PivotMethod, Plan, PlanOptions, Step,
};
pub use simd::{Lane, LANES};
pub use solve::Workspace;
pub use solve_lanes::LaneTarget;
