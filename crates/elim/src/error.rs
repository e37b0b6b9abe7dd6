//! The error type of the crate.

/// Everything that can go wrong while building a graph, ordering it, planning or solving.
///
/// Variables are always named (by the names given to [`crate::Graph::add_variable`]) so that a
/// caller can report which part of its model is at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ElimError {
    /// A variable id that does not belong to the graph.
    #[error("unknown variable id {0}")]
    UnknownVariable(usize),
    /// A variable name that does not belong to the graph (custom orderings).
    #[error("unknown variable name {0:?}")]
    UnknownVariableName(String),
    /// A variable that cannot be used (zero dimension, duplicate name).
    #[error("invalid variable {name:?}: {reason}")]
    InvalidVariable {
        /// The variable's name.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A factor that is malformed (no rows, no variables, duplicate variable, a structural
    /// identity block that is not square).
    #[error("invalid factor: {0}")]
    InvalidFactor(String),
    /// A custom ordering that is not a permutation of the graph's variables.
    #[error("invalid ordering: {reason} (variables: {variables:?})")]
    InvalidOrdering {
        /// What is wrong.
        reason: String,
        /// The variables at fault.
        variables: Vec<String>,
    },
    /// An ordering back-end (faer, METIS) failed.
    #[error("ordering method {method} failed: {reason}")]
    OrderingFailed {
        /// The method's name.
        method: String,
        /// What the back-end reported.
        reason: String,
    },
    /// Structurally too few equations determine a variable (or it has none at all): found
    /// at plan time, independent of numeric values.
    #[error("structurally underdetermined variables {variables:?}: {reason}")]
    Underdetermined {
        /// The variables that cannot be determined.
        variables: Vec<String>,
        /// Row counts that show it.
        reason: String,
    },
    /// A numeric value arena, solution or workspace of the wrong size.
    #[error("size mismatch for {what}: expected {expected}, got {got}")]
    SizeMismatch {
        /// Which buffer.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A workspace made by another plan (or by a plan of other buffer sizes): its buffers do not
    /// fit, so nothing is solved. Make the workspace with this plan's `new_*workspace`.
    #[error("the {what} was made by another plan: make it with this plan's new_{what}")]
    ForeignWorkspace {
        /// `workspace` or `lane_workspace`.
        what: &'static str,
    },
    /// The numeric system is rank deficient when eliminating the first variable named; the
    /// rest are its separator.
    #[error("rank deficient when eliminating {variables:?}")]
    RankDeficient {
        /// The eliminated variable followed by its separator.
        variables: Vec<String>,
    },
    /// Hard constraints that cannot all hold: a leftover hard row has a residual above tolerance.
    #[error("inconsistent hard constraints (residual {residual:e}) among {variables:?}")]
    Inconsistent {
        /// The variables of the original factors the leftover rows came from.
        variables: Vec<String>,
        /// Euclidean norm of the leftover residual.
        residual: f64,
    },
    /// A non-finite value (NaN or infinity) appeared in the solution.
    #[error("non-finite values while eliminating {variables:?}")]
    NonFinite {
        /// Variables whose values are not finite.
        variables: Vec<String>,
    },
    /// An operation this plan or workspace does not support (named in the message).
    #[error("unsupported: {0}")]
    Unsupported(String),
}
