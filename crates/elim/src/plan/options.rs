//! What [`Plan::with_options`](super::Plan::with_options) may use.

/// Options of [`Plan::with_options`](super::Plan::with_options) (mostly for tests and benchmarks).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlanOptions {
    /// Use identity blocks as substitution pivots (default true).
    pub substitution: bool,
    /// Use square hard factors as dense LU pivots (default true).
    pub dense_lu: bool,
    /// Run plans made only of substitution and dense-LU steps with the compiled executor
    /// (fixed-size block kernels, copy-on-write blocks; default true). Off, every solve uses
    /// the general executor — for tests that compare the two.
    pub compiled: bool,
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            substitution: true,
            dense_lu: true,
            compiled: true,
        }
    }
}
