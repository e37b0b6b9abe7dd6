//! The one rule for the magnitude of state values, used by every solver's input check.

/// The largest magnitude of a state value (an entry of q, q̇, q̈, τ) the dynamics accept: beyond
/// it, velocity products (q̇², and q̇ times masses and lengths up to
/// `MAX_MAGNITUDE` (the readers' bound)) overflow double precision or swamp every other term, and the
/// classical algorithms and the factor graph would not agree on whether there is an answer.
pub const MAX_INPUT: f64 = 1e100;

/// Whether a state value is finite and within ±[`MAX_INPUT`]: the one rule every solver's input
/// check uses (no early exit in callers' loops, so they vectorise).
#[inline(always)]
pub fn in_range(x: f64) -> bool {
    x.abs() <= MAX_INPUT
}

/// Whether every entry of `v` is [`in_range`] (no early exit, so it vectorises).
#[inline]
pub fn all_in_range(v: &[f64]) -> bool {
    v.iter().fold(true, |ok, x| ok & in_range(*x))
}
