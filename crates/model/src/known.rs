//! [`Known`]: what is given at a joint, the one vocabulary of the classical algorithms
//! (`fgdyn-classic`), the dynamics graph (`fgdyn-dynamics`), the CLI and the Python package.
//! It lives here, below both solvers, because `classic` and `dynamics` never import each
//! other.

/// Which quantity is known at a joint (one entry per degree of freedom of the tree; hybrid
/// dynamics mixes them): the other is solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Known {
    /// q̈_j is given (τ_j is solved).
    Qdd,
    /// τ_j is given (q̈_j is solved).
    Tau,
}
