//! Blocks written into the value arena, shared by the tree fill (`graph.rs`) and the loop
//! factors (`graph/loops.rs`).

use fgdyn_spatial::Mat6;

/// Writes `m` column-major into `dst` (a 6×6 block), scaled by `s`.
#[inline]
pub(crate) fn put6(dst: &mut [f64], m: &Mat6, s: f64) {
    for (d, x) in dst[..36].iter_mut().zip(m.as_slice()) {
        *d = s * x;
    }
}
