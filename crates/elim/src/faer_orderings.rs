//! The only module that talks to faer: its AMD and COLAMD fill-reducing orderings.
//!
//! faer's sparse API changes between releases; keeping every call here means an upgrade touches
//! one file. Both functions take plain compressed-column patterns (sorted row indices, no
//! duplicates) and return the elimination order `perm` (`perm[k]` is eliminated k-th).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::{amd, colamd};
use faer::sparse::SymbolicSparseColMatRef;

/// AMD on a symmetric `n × n` pattern given as its **upper** triangle (row ≤ col) in
/// compressed-column form. Returns `None` if faer reports an error.
pub(crate) fn amd_order(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Option<Vec<usize>> {
    if n == 0 {
        return Some(Vec::new());
    }
    let a = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
    let mut perm = vec![0usize; n];
    let mut perm_inv = vec![0usize; n];
    let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(n, row_idx.len())).ok()?;
    amd::order(
        &mut perm,
        &mut perm_inv,
        a,
        amd::Control::default(),
        MemStack::new(&mut mem),
    )
    .ok()?;
    Some(perm)
}

/// COLAMD column ordering of an `nrows × ncols` pattern in compressed-column form.
/// Returns `None` if faer reports an error.
pub(crate) fn colamd_order(
    nrows: usize,
    ncols: usize,
    col_ptr: &[usize],
    row_idx: &[usize],
) -> Option<Vec<usize>> {
    if ncols == 0 {
        return Some(Vec::new());
    }
    let a = SymbolicSparseColMatRef::new_checked(nrows, ncols, col_ptr, None, row_idx);
    let mut perm = vec![0usize; ncols];
    let mut perm_inv = vec![0usize; ncols];
    let mut mem =
        MemBuffer::try_new(colamd::order_scratch::<usize>(nrows, ncols, row_idx.len())).ok()?;
    colamd::order(
        &mut perm,
        &mut perm_inv,
        a,
        colamd::Control::default(),
        MemStack::new(&mut mem),
    )
    .ok()?;
    Some(perm)
}
