//! The column kernels of [`crate::Plan::solve_rhs_into`]: every operation on row-major blocks of
//! `k` columns, restricted to runs `[lo, hi)` of columns.

/// `dst[c] −= a · src[c]` for the columns `c` of the runs (one row of `k` columns; runs clipped
/// to it).
#[inline(always)]
pub(super) fn axpy_runs(dst: &mut [f64], src: &[f64], a: f64, runs: &[(u32, u32)]) {
    for &(lo, hi) in runs {
        let (lo, hi) = (lo as usize, (hi as usize).min(dst.len()));
        for (x, y) in dst[lo..hi].iter_mut().zip(&src[lo..hi]) {
            *x -= a * y;
        }
    }
}

/// `D = σ S` on the columns of the runs (clipped to `k`) of `d` rows, row-major `d × k`, four
/// columns of every row at a time (the runs are padded: `pad4`); `D` rows when `D > 0`, else
/// `d`.
#[inline(always)]
pub(super) fn scale_copy_runs<const D: usize>(
    db: &mut [f64],
    sb: &[f64],
    sign: f64,
    d: usize,
    k: usize,
    runs: &[(u32, u32)],
) {
    let d = if D > 0 { D } else { d };
    let (db, sb) = (&mut db[..d * k], &sb[..d * k]);
    for &(lo, hi) in runs {
        let (mut c, hi) = (lo as usize, (hi as usize).min(k));
        while c + 4 <= hi {
            for i in 0..d {
                // SAFETY: `i < d` and `c + 4 <= hi <= k`, so `i·k + c + 4 <= d·k`, the length
                // of both; `[f64; 4]` has the alignment of `f64`; `db` and `sb` are distinct
                // slices.
                unsafe {
                    let s = *sb.as_ptr().add(i * k + c).cast::<[f64; 4]>();
                    *db.as_mut_ptr().add(i * k + c).cast::<[f64; 4]>() = s.map(|v| sign * v);
                }
            }
            c += 4;
        }
        while c < hi {
            for i in 0..d {
                // SAFETY: as above, with `c < hi`.
                unsafe { *db.get_unchecked_mut(i * k + c) = sign * *sb.get_unchecked(i * k + c) };
            }
            c += 1;
        }
    }
}

/// `c + a·b`: one fused multiply-add when `FMA` (the caller is compiled for AVX2 + FMA, so
/// that it is one instruction; rounding once), else a product and a sum.
#[inline(always)]
pub(super) fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        a.mul_add(b, c)
    } else {
        c + a * b
    }
}

/// `c − a·b` (see [`madd`]).
#[inline(always)]
fn msub<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        (-a).mul_add(b, c)
    } else {
        c - a * b
    }
}

/// `D −= α A C` for a fixed-size block `A` (`R × L`, column-major) and the
/// columns of the runs of `D` (`R × k`) and `C` (`L × k`), both row-major. Runs are clipped to
/// `k`. `α` is a sign (±1) but for the readable fallback.
#[inline(always)]
pub(super) fn gemm_sub_runs<const FMA: bool, const R: usize, const L: usize>(
    db: &mut [f64],
    alpha: f64,
    a: &[f64],
    cb: &[f64],
    k: usize,
    runs: &[(u32, u32)],
) {
    let a: &[f64] = &a[..R * L];
    let db = &mut db[..R * k];
    let cb = &cb[..L * k];
    if alpha == 1.0 {
        gemm_signed::<FMA, R, L, true, false>(db, (&[], 1.0), a, cb, k, runs);
    } else if alpha == -1.0 {
        gemm_signed::<FMA, R, L, false, false>(db, (&[], 1.0), a, cb, k, runs);
    } else {
        for i in 0..R {
            for l in 0..L {
                let ail = alpha * a[l * R + i];
                let (dr, cr) = (&mut db[i * k..][..k], &cb[l * k..][..k]);
                axpy_runs(dr, cr, ail, runs);
            }
        }
    }
}

/// `D = σ B − α A C` on the columns of the runs (clipped to `k`), `B` (`R × k`, row-major) the
/// initial values: the back-substitution's `X_x = σ C − K X_p` for its first parent in one pass.
/// `α` is a sign (±1) but for the readable fallback.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn gemm_assign_runs<const FMA: bool, const R: usize, const L: usize>(
    db: &mut [f64],
    bb: &[f64],
    sigma: f64,
    alpha: f64,
    a: &[f64],
    cb: &[f64],
    k: usize,
    runs: &[(u32, u32)],
) {
    let a: &[f64] = &a[..R * L];
    let (db, bb) = (&mut db[..R * k], &bb[..R * k]);
    let cb = &cb[..L * k];
    if alpha == 1.0 {
        gemm_signed::<FMA, R, L, true, true>(db, (bb, sigma), a, cb, k, runs);
    } else if alpha == -1.0 {
        gemm_signed::<FMA, R, L, false, true>(db, (bb, sigma), a, cb, k, runs);
    } else {
        scale_copy_runs::<R>(db, bb, sigma, R, k, runs);
        gemm_sub_runs::<FMA, R, L>(db, alpha, a, cb, k, runs);
    }
}

/// Columns `c..c + W` of [`gemm_signed`]: the `L` rows of `C` in registers, then every row of
/// `D` accumulating its `L` products in place.
///
/// # Safety
/// `c + W <= k`, `db.len() == R·k`, `cb.len() == L·k`, and with `INIT` `ib.len() >= R·k`.
#[inline(always)]
unsafe fn gemm_chunk<
    const FMA: bool,
    const R: usize,
    const L: usize,
    const SUB: bool,
    const INIT: bool,
    const W: usize,
    const Z: u8,
>(
    db: &mut [f64],
    (ib, isign): (&[f64], f64),
    a: &[f64],
    cb: &[f64],
    k: usize,
    c: usize,
) {
    debug_assert!(c + W <= k && db.len() == R * k && cb.len() == L * k);
    debug_assert!(!INIT || ib.len() >= R * k);
    let mut cr = [[0.0; W]; L];
    for (l, row) in cr.iter_mut().enumerate() {
        // SAFETY: `l < L` and `c + W <= k` (the contract), so `l·k + c + W <= L·k = cb.len()`;
        // `[f64; W]` has the alignment of `f64`.
        *row = unsafe { *cb.as_ptr().add(l * k + c).cast::<[f64; W]>() };
    }
    for i in 0..R {
        // SAFETY: `i < R` and `c + W <= k`, so `i·k + c + W <= R·k = db.len()`; the
        // reference is the only one into `db` while it lives.
        let d = unsafe { &mut *db.as_mut_ptr().add(i * k + c).cast::<[f64; W]>() };
        let mut s = if INIT {
            // SAFETY: `ib.len() >= R·k` (the contract), so as for `d`.
            let b = unsafe { *ib.as_ptr().add(i * k + c).cast::<[f64; W]>() };
            b.map(|v| isign * v)
        } else {
            *d
        };
        for (l, row) in cr.iter().enumerate() {
            if zero_in::<Z>(i, l) {
                continue;
            }
            let ail = a[l * R + i];
            for t in 0..W {
                s[t] = if SUB {
                    msub::<FMA>(ail, row[t], s[t])
                } else {
                    madd::<FMA>(ail, row[t], s[t])
                };
            }
        }
        *d = s;
    }
}

/// Zero patterns of the blocks of dynamics graphs, in `[ω; v]` halves: none known (`DENSE`);
/// a 6 × 6 block's upper-right quarter zero (`Ad(T) = [R 0; [p]R R]`, the transport of
/// twists), its lower-left one (`Ad(T)ᵀ`, of wrenches), or the off-diagonal entries of its
/// lower-right quarter (a spatial inertia's `m 1`); a 1 × 6 row's second half zero (a revolute
/// joint's `Sᵀ`) or its first (a prismatic joint's).
const DENSE: u8 = 0;
const UPPER_RIGHT_ZERO: u8 = 1;
const LOWER_LEFT_ZERO: u8 = 2;
const LOWER_RIGHT_DIAGONAL: u8 = 3;
const SECOND_HALF_ZERO: u8 = 4;
const FIRST_HALF_ZERO: u8 = 5;

/// Whether entry `(i, l)` of a block of pattern `Z` is zero (always `false` for `DENSE`).
#[inline(always)]
const fn zero_in<const Z: u8>(i: usize, l: usize) -> bool {
    match Z {
        UPPER_RIGHT_ZERO => i < 3 && l >= 3,
        LOWER_LEFT_ZERO => i >= 3 && l < 3,
        LOWER_RIGHT_DIAGONAL => i >= 3 && l >= 3 && i != l,
        SECOND_HALF_ZERO => l >= 3,
        FIRST_HALF_ZERO => l < 3,
        _ => false,
    }
}

/// The pattern of a column-major block (`a[l·R + i]` is entry `(i, l)`) of `R × L` = 6 × 6
/// or 1 × 6: the first of the patterns of [`zero_in`] whose entries are all `±0` (checked on
/// the values, each call), else `DENSE`. Skipping such entries adds exactly what their
/// products would (zero) for finite operands.
#[inline(always)]
fn pattern<const R: usize, const L: usize>(a: &[f64]) -> u8 {
    match (R, L) {
        (6, 6) if all_zero::<R>(a, 0..3, 3..6, false) => UPPER_RIGHT_ZERO,
        (6, 6) if all_zero::<R>(a, 3..6, 0..3, false) => LOWER_LEFT_ZERO,
        (6, 6) if all_zero::<R>(a, 3..6, 3..6, true) => LOWER_RIGHT_DIAGONAL,
        (1, 6) if all_zero::<R>(a, 0..1, 3..6, false) => SECOND_HALF_ZERO,
        (1, 6) if all_zero::<R>(a, 0..1, 0..3, false) => FIRST_HALF_ZERO,
        _ => DENSE,
    }
}

/// Whether the entries `(i, l)` of `rows × cols` (less the diagonal `i = l` with `diag`) of a
/// column-major block of `R` rows are all `±0`. (A function, not a closure: closures do not
/// inherit the replay's target features, and this one was not inlined.)
#[inline(always)]
fn all_zero<const R: usize>(
    a: &[f64],
    rows: std::ops::Range<usize>,
    cols: std::ops::Range<usize>,
    diag: bool,
) -> bool {
    let mut bits = 0u64;
    for l in cols {
        for i in rows.clone() {
            if !(diag && i == l) {
                bits |= a[l * R + i].to_bits() << 1;
            }
        }
    }
    bits == 0
}

/// [`gemm_pattern`] with the zero entries of the block's pattern skipped ([`pattern`]: the
/// twists' and wrenches' transports `Ad`, `Adᵀ`, an inertia, a joint's `Sᵀ`).
#[inline(always)]
fn gemm_signed<
    const FMA: bool,
    const R: usize,
    const L: usize,
    const SUB: bool,
    const INIT: bool,
>(
    db: &mut [f64],
    init: (&[f64], f64),
    a: &[f64],
    cb: &[f64],
    k: usize,
    runs: &[(u32, u32)],
) {
    match pattern::<R, L>(a) {
        UPPER_RIGHT_ZERO => {
            gemm_pattern::<FMA, R, L, SUB, INIT, UPPER_RIGHT_ZERO>(db, init, a, cb, k, runs)
        }
        LOWER_LEFT_ZERO => {
            gemm_pattern::<FMA, R, L, SUB, INIT, LOWER_LEFT_ZERO>(db, init, a, cb, k, runs)
        }
        LOWER_RIGHT_DIAGONAL => {
            gemm_pattern::<FMA, R, L, SUB, INIT, LOWER_RIGHT_DIAGONAL>(db, init, a, cb, k, runs)
        }
        SECOND_HALF_ZERO => {
            gemm_pattern::<FMA, R, L, SUB, INIT, SECOND_HALF_ZERO>(db, init, a, cb, k, runs)
        }
        FIRST_HALF_ZERO => {
            gemm_pattern::<FMA, R, L, SUB, INIT, FIRST_HALF_ZERO>(db, init, a, cb, k, runs)
        }
        _ => gemm_pattern::<FMA, R, L, SUB, INIT, DENSE>(db, init, a, cb, k, runs),
    }
}

/// `D −= A C` (`SUB`) or `D += A C` on the runs: eight columns at a time in registers (the
/// `L` rows of `C` loaded once for all `R` rows of `D`, every coefficient broadcast once per
/// eight columns), then four, then the last 1–3 in a partly filled register. Each `D` entry
/// accumulates its `L` products in place (the same sums as `axpy_runs` over `l`).
#[inline(always)]
fn gemm_pattern<
    const FMA: bool,
    const R: usize,
    const L: usize,
    const SUB: bool,
    const INIT: bool,
    const Z: u8,
>(
    db: &mut [f64],
    init: (&[f64], f64),
    a: &[f64],
    cb: &[f64],
    k: usize,
    runs: &[(u32, u32)],
) {
    // With `INIT`, `D` starts from `σ B` (`init = (B, σ)`, `R × k`) instead of its own values.
    let (ib, isign) = init;
    assert!(!INIT || ib.len() >= R * k);
    assert!(a.len() == R * L && db.len() == R * k && cb.len() == L * k);
    for &(lo, hi) in runs {
        let (mut c, hi) = (lo as usize, (hi as usize).min(k));
        while c + 8 <= hi {
            // SAFETY: `c + 8 <= hi <= k`; the lengths are checked above.
            unsafe { gemm_chunk::<FMA, R, L, SUB, INIT, 8, Z>(db, init, a, cb, k, c) };
            c += 8;
        }
        if c + 4 <= hi {
            // SAFETY: `c + 4 <= hi <= k`; the lengths are checked above.
            unsafe { gemm_chunk::<FMA, R, L, SUB, INIT, 4, Z>(db, init, a, cb, k, c) };
            c += 4;
        }
        if c < hi {
            // The last 1–3 columns: the products on a partly filled register.
            let w = hi - c;
            let mut cr = [[0.0; 4]; L];
            for (l, row) in cr.iter_mut().enumerate() {
                for (t, v) in row.iter_mut().enumerate().take(w) {
                    *v = cb[l * k + c + t];
                }
            }
            for i in 0..R {
                let mut p = [0.0; 4];
                for (l, row) in cr.iter().enumerate() {
                    if zero_in::<Z>(i, l) {
                        continue;
                    }
                    let ail = a[l * R + i];
                    for t in 0..4 {
                        p[t] = madd::<FMA>(ail, row[t], p[t]);
                    }
                }
                for (t, &v) in p.iter().enumerate().take(w) {
                    let e = &mut db[i * k + c + t];
                    let start = if INIT { isign * ib[i * k + c + t] } else { *e };
                    *e = if SUB { start - v } else { start + v };
                }
            }
        }
    }
}

/// The LU factors of a pivot block `A_x` (`d × d`, `d ≤ 6`) with partial pivoting, as the
/// replay's dense-LU steps use them: `P A_x = L U`, row-major in `lu` (`L` unit lower below the
/// diagonal, `U` on and above it, the diagonal replaced by its reciprocal), `perm[i]` the row of
/// `A_x` in row `i`. `None` for an exactly zero pivot.
#[inline(always)]
pub(super) fn lu_small(a: &[f64], rows: usize, d: usize) -> Option<([f64; 36], [usize; 6])> {
    debug_assert!(d <= 6);
    let mut lu = [0.0; 36];
    let mut perm = [0, 1, 2, 3, 4, 5];
    for i in 0..d {
        for j in 0..d {
            // `a` is column-major with `rows` rows.
            lu[i * 6 + j] = a[j * rows + i];
        }
    }
    for c in 0..d {
        let mut p = c;
        for i in c + 1..d {
            if lu[i * 6 + c].abs() > lu[p * 6 + c].abs() {
                p = i;
            }
        }
        if lu[p * 6 + c] == 0.0 {
            return None;
        }
        if p != c {
            for j in 0..d {
                lu.swap(c * 6 + j, p * 6 + j);
            }
            perm.swap(c, p);
        }
        let piv = lu[c * 6 + c];
        for i in c + 1..d {
            let l = lu[i * 6 + c] / piv;
            lu[i * 6 + c] = l;
            if l != 0.0 {
                for j in c + 1..d {
                    lu[i * 6 + j] -= l * lu[c * 6 + j];
                }
            }
        }
    }
    for c in 0..d {
        lu[c * 6 + c] = 1.0 / lu[c * 6 + c];
    }
    Some((lu, perm))
}

/// `C = A_x⁻¹ R` on the columns of the runs, from the factors of [`lu_small`] (`D × D`): `R`
/// (the pivot's block) and `C` row-major `D × k`; four columns at a time in registers, the last
/// 1–3 of a run as a narrower block of fixed width (no copy of variable length).
#[inline(always)]
pub(super) fn lu_solve_runs<const D: usize>(
    lu: &[f64; 36],
    perm: &[usize; 6],
    rb: &[f64],
    cb: &mut [f64],
    k: usize,
    runs: &[(u32, u32)],
) {
    for &(lo, hi) in runs {
        let (mut c, hi) = (lo as usize, hi as usize);
        while c + 4 <= hi {
            lu_solve_cols::<D, 4>(lu, perm, rb, cb, k, c);
            c += 4;
        }
        match hi - c {
            3 => lu_solve_cols::<D, 3>(lu, perm, rb, cb, k, c),
            2 => lu_solve_cols::<D, 2>(lu, perm, rb, cb, k, c),
            1 => lu_solve_cols::<D, 1>(lu, perm, rb, cb, k, c),
            _ => {}
        }
    }
}

/// Columns `c .. c + W` of [`lu_solve_runs`]: `P R` into registers, `L⁻¹`, then `U⁻¹` (the
/// diagonal of `lu` holds the inverses of `U`'s), stored to `C`.
// Rows `i` and `j` of the registers are read together.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn lu_solve_cols<const D: usize, const W: usize>(
    lu: &[f64; 36],
    perm: &[usize; 6],
    rb: &[f64],
    cb: &mut [f64],
    k: usize,
    c: usize,
) {
    let mut y = [[0.0; W]; D];
    for (i, row) in y.iter_mut().enumerate() {
        row.copy_from_slice(&rb[perm[i] * k + c..][..W]);
    }
    for i in 1..D {
        for j in 0..i {
            let l = lu[i * 6 + j];
            for t in 0..W {
                y[i][t] -= l * y[j][t];
            }
        }
    }
    for i in (0..D).rev() {
        for j in i + 1..D {
            let u = lu[i * 6 + j];
            for t in 0..W {
                y[i][t] -= u * y[j][t];
            }
        }
        let inv = lu[i * 6 + i];
        for t in 0..W {
            y[i][t] *= inv;
        }
    }
    for (i, row) in y.iter().enumerate() {
        cb[i * k + c..][..W].copy_from_slice(row);
    }
}

#[cfg(test)]
mod tests {
    use super::{gemm_assign_runs, gemm_sub_runs, pattern};

    /// `D − α A C` by plain sums, column by column, on the runs (`D` unchanged outside).
    fn plain<const R: usize, const L: usize>(
        before: &[f64],
        alpha: f64,
        a: &[f64],
        cb: &[f64],
        k: usize,
        runs: &[(u32, u32)],
    ) -> Vec<f64> {
        let mut want = before.to_vec();
        for i in 0..R {
            for c in 0..k {
                if runs
                    .iter()
                    .any(|&(lo, hi)| lo as usize <= c && c < hi as usize)
                {
                    for l in 0..L {
                        want[i * k + c] -= alpha * a[l * R + i] * cb[l * k + c];
                    }
                }
            }
        }
        want
    }

    /// `gemm_sub_runs` and `gemm_assign_runs` against the plain sums, for a block of every zero
    /// pattern its shape has (and a dense one): runs of every width class (eight, four, a tail
    /// of 1–3, one clipped by `k`) and a sign of either kind or none.
    fn check<const R: usize, const L: usize>(patterns: &[u8]) {
        let k = 30;
        let runs = [(0u32, 3u32), (4, 17), (18, 22), (23, 40)];
        let val = |i: usize, j: usize, s: f64| ((i * 7 + j * 13) % 11) as f64 * s - 2.5;
        let cb: Vec<f64> = (0..L * k).map(|e| val(e, 3, 0.7)).collect();
        for &z in patterns {
            // The patterns written out again (not from `zero_in`, which the kernels use).
            let zero = |i: usize, l: usize| match z {
                1 => i < 3 && l >= 3,
                2 => i >= 3 && l < 3,
                3 => i >= 3 && l >= 3 && i != l,
                4 => l >= 3,
                5 => l < 3,
                _ => false,
            };
            // Every entry non-zero but the pattern's (`val` is never 0 here: 2.5 is not a
            // multiple of 0.3).
            let a: Vec<f64> = (0..R * L)
                .map(|e| {
                    if zero(e % R, e / R) {
                        0.0
                    } else {
                        val(e, 1, 0.3)
                    }
                })
                .collect();
            assert_eq!(pattern::<R, L>(&a), z, "pattern {z} detected");
            for alpha in [1.0, -1.0, 0.5] {
                for fma in [false, true] {
                    let before: Vec<f64> = (0..R * k).map(|e| val(e, 5, 0.2)).collect();
                    let mut db = before.clone();
                    if fma {
                        gemm_sub_runs::<true, R, L>(&mut db, alpha, &a, &cb, k, &runs);
                    } else {
                        gemm_sub_runs::<false, R, L>(&mut db, alpha, &a, &cb, k, &runs);
                    }
                    let want = plain::<R, L>(&before, alpha, &a, &cb, k, &runs);
                    // `D = −B + …` from another block `B`: the same sums from `−B`.
                    let mut da = vec![7.0; R * k];
                    gemm_assign_runs::<true, R, L>(
                        &mut da, &before, -1.0, alpha, &a, &cb, k, &runs,
                    );
                    let neg: Vec<f64> = before.iter().map(|v| -v).collect();
                    let want_a = plain::<R, L>(&neg, alpha, &a, &cb, k, &runs);
                    for e in 0..R * k {
                        let (i, c) = (e / k, e % k);
                        let inside = runs
                            .iter()
                            .any(|&(lo, hi)| lo as usize <= c && c < hi as usize);
                        assert!(
                            (db[e] - want[e]).abs() < 1e-12,
                            "pattern {z}, α {alpha}, fma {fma}, ({i}, {c}): {} vs {}",
                            db[e],
                            want[e]
                        );
                        if inside {
                            assert!(
                                (da[e] - want_a[e]).abs() < 1e-12,
                                "assign, pattern {z}, α {alpha}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn block_products_match_plain_sums() {
        check::<6, 6>(&[0, 1, 2, 3]);
        check::<1, 6>(&[0, 4, 5]);
        check::<6, 1>(&[0]);
    }
}
