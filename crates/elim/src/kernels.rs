//! Small dense kernels on column-major matrices stored inside one flat arena.
//!
//! Every matrix is addressed by `(offset, leading dimension)` inside the same `&mut [f64]`, so
//! the numeric phase can work on one preallocated buffer without borrowing gymnastics. All
//! loops are column-oriented (the inner loop runs down a column).

/// Relative tolerance of the rank test of every pivot (an LU pivot's smallest diagonal, the
/// smallest diagonal of `R` in a stacked step): a pivot of at most `RANK_TOL` times the
/// *magnitude* of its frontal block is numerically zero, and the system rank deficient.
///
/// The magnitude of a block is an upper bound on the absolute values of the original
/// coefficients and products its entries were summed from (original blocks: their largest
/// entry; an update `C − A G`: `max(|C|, |A| |G|)`, a gain `G = A_x⁻¹ B`: `|B| / min pivot`),
/// tracked through the elimination. It is the scale of the rounding errors of the pivot, the
/// same whatever the ordering: a pivot that is zero in exact arithmetic (a joint moving a
/// subtree with no inertia) is rounding noise, ~1e-16 of it, under every ordering, while a
/// small but genuine pivot (a very light link) is a fixed fraction of it. Scales relative to
/// rows already reduced were not rank-revealing: they shrink with the cancellation.
pub const RANK_TOL: f64 = 1e-11;
/// Relative pivot tolerance of a dense LU pivot: a pivot below `LU_PIVOT_TOL` times the largest
/// coefficient of the pivot rows is too ill-conditioned, and the solve is redone by the plan's
/// QR fallback (stacked elimination, which pivots across all gathered rows).
pub const LU_PIVOT_TOL: f64 = 1e-6;

/// The rank test ([`RANK_TOL`]): the smallest pivot `min_diag` of a frontal block of
/// magnitude `mag` (false for NaN, and for a block of magnitude zero).
pub(crate) fn rank_ok(min_diag: f64, mag: f64) -> bool {
    mag > 0.0 && min_diag > RANK_TOL * mag
}

/// `a[off + i + j·ld]`.
#[inline(always)]
pub(crate) fn at(off: usize, ld: usize, i: usize, j: usize) -> usize {
    off + i + j * ld
}

/// `‖x‖₂` without overflow or underflow of the squares (entries up to `f64::MAX`): the sum of
/// squares of `x / max|x|`, scaled back (as LAPACK's `dnrm2`). 0 for a zero vector, NaN if
/// an entry is NaN.
pub(crate) fn norm2(x: impl Iterator<Item = f64> + Clone) -> f64 {
    let scale = x
        .clone()
        .fold(0.0f64, |m, v| if v.abs() > m { v.abs() } else { m });
    if scale == 0.0 || scale.is_infinite() {
        // Zero, or an infinite entry (the norm is infinite); a NaN entry makes it NaN.
        return x.fold(scale, |m, v| if v.is_nan() { v } else { m });
    }
    let inv = 1.0 / scale;
    let sum: f64 = x.map(|v| (v * inv) * (v * inv)).sum();
    scale * sum.sqrt()
}

/// The Householder reflector `H = I − τ u uᵀ` with `u = [1; x₁ / (x₀ − α); …]` that maps `x`
/// to `α e₀`, `α = −sign(x₀) ‖x‖` (LAPACK's `dlarfg`): `τ = (‖x‖ + |x₀|) / ‖x‖ ∈ [1, 2]`
/// and `|u_t| ≤ 1`, so that applying it overflows only where the result does (the textbook
/// `β = 2 / vᵀv` overflowed to ∞ and then to a reflector of 0 for entries past 1e154: a
/// column of 1e300 entries gave `R = ∞` and gains 0). Returns `(α, τ, 1 / (x₀ − α))`, `None`
/// for a zero column (a NaN column gives NaNs, which the caller's finiteness test reports).
fn reflector(x0: f64, norm: f64) -> Option<(f64, f64, f64)> {
    if norm == 0.0 {
        return None;
    }
    let alpha = if x0 >= 0.0 { -norm } else { norm };
    // |x₀ − α| = |x₀| + ‖x‖ ≥ ‖x‖ > 0.
    let inv_v0 = 1.0 / (x0 - alpha);
    let tau = (norm + x0.abs()) / norm;
    Some((alpha, tau, inv_v0))
}

/// Householder QR of the `nr × nfact` block at `(row0, col0)`, the reflections applied to
/// columns `col0 .. col_end` of rows `row0 .. row0 + nr`. Leaves `R` in the top `nfact` rows
/// and exact zeros below it. Requires `nr ≥ nfact`. Returns the smallest `|R_jj|`. Reflectors
/// of [`reflector`]: no overflow for entries up to `f64::MAX / nr`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn householder_qr(
    a: &mut [f64],
    off: usize,
    ld: usize,
    row0: usize,
    nr: usize,
    col0: usize,
    nfact: usize,
    col_end: usize,
) -> f64 {
    let mut min_diag = f64::INFINITY;
    for j in 0..nfact {
        let c = col0 + j;
        let p = row0 + j;
        let len = nr - j;
        let cs = at(off, ld, p, c);
        let norm = norm2(a[cs..cs + len].iter().copied());
        let Some((alpha, tau, inv_v0)) = reflector(a[cs], norm) else {
            min_diag = 0.0;
            continue;
        };
        // u = [1; x_t / (x₀ − α)] in the column below the diagonal.
        for v in &mut a[cs + 1..cs + len] {
            *v *= inv_v0;
        }
        for k in c + 1..col_end {
            let ks = at(off, ld, p, k);
            let mut s = a[ks];
            for t in 1..len {
                s += a[cs + t] * a[ks + t];
            }
            let f = tau * s;
            if f != 0.0 {
                a[ks] -= f;
                for t in 1..len {
                    a[ks + t] -= f * a[cs + t];
                }
            }
        }
        a[cs] = alpha;
        for v in &mut a[cs + 1..cs + len] {
            *v = 0.0;
        }
        min_diag = min_diag.min(alpha.abs());
    }
    min_diag
}

/// Which triangle of a block [`triangular_solve`] reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Triangle {
    /// Upper-triangular `R`: back substitution, the last row first.
    Upper,
    /// Lower-triangular `L`: forward substitution, the first row first.
    Lower,
}

/// Solves `T G = B` for `G` where `T` is the `tri` triangle of the `n × n` block of the source
/// matrix at `(row0, col0)` and `B` its `n × nb` block at `(row0, bcol0)`. `G` is written to the
/// column-major `n × nb` matrix at `(goff, gld)` starting at row `grow0`.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn triangular_solve(
    tri: Triangle,
    a: &mut [f64],
    off: usize,
    ld: usize,
    row0: usize,
    col0: usize,
    n: usize,
    bcol0: usize,
    nb: usize,
    goff: usize,
    gld: usize,
    grow0: usize,
) {
    for k in 0..nb {
        let gs = at(goff, gld, grow0, k);
        let bs = at(off, ld, row0, bcol0 + k);
        for i in 0..n {
            a[gs + i] = a[bs + i];
        }
        for step in 0..n {
            let i = match tri {
                Triangle::Upper => n - 1 - step,
                Triangle::Lower => step,
            };
            let gi = a[gs + i] / a[at(off, ld, row0 + i, col0 + i)];
            a[gs + i] = gi;
            if gi != 0.0 {
                // Column i of T, the rows not yet solved.
                let col = at(off, ld, row0, col0 + i);
                let rows = match tri {
                    Triangle::Upper => 0..i,
                    Triangle::Lower => i + 1..n,
                };
                for t in rows {
                    a[gs + t] -= a[col + t] * gi;
                }
            }
        }
    }
}

/// `C[:, ccol0 + k] −= A[:, acol0 .. acol0 + kdim] · G[:, k]` for `k < nb`, on `nr` rows:
/// `C` at `(coff, cld, crow0)`, `A` at `(aoff, ald, arow0)`, `G` the `kdim × nb` matrix at
/// `(goff, gld)`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn gemm_sub(
    a: &mut [f64],
    nr: usize,
    kdim: usize,
    nb: usize,
    (coff, cld, crow0, ccol0): (usize, usize, usize, usize),
    (aoff, ald, arow0, acol0): (usize, usize, usize, usize),
    (goff, gld): (usize, usize),
) {
    for k in 0..nb {
        let cs = at(coff, cld, crow0, ccol0 + k);
        for t in 0..kdim {
            let g = a[at(goff, gld, t, k)];
            if g != 0.0 {
                let as_ = at(aoff, ald, arow0, acol0 + t);
                for i in 0..nr {
                    a[cs + i] -= a[as_ + i] * g;
                }
            }
        }
    }
}

/// LU with partial pivoting of the `d × d` block at `(0, 0)` of the matrix `(off, ld)`, the
/// row operations applied to all `ncols` columns of the top `d` rows (so the columns after `d`
/// become `L⁻¹ P B`). Returns `false` if a pivot is `≤ tol × scale`, where `scale` is the
/// largest coefficient of those rows (all columns but the last, the right-hand side): a pivot
/// block that is tiny compared with the rest of its rows is numerically zero.
pub(crate) fn lu_in_place(
    a: &mut [f64],
    off: usize,
    ld: usize,
    d: usize,
    ncols: usize,
    tol: f64,
) -> bool {
    let mut scale: f64 = 0.0;
    for j in 0..ncols - 1 {
        for i in 0..d {
            scale = scale.max(a[at(off, ld, i, j)].abs());
        }
    }
    let thresh = tol * scale;
    if scale == 0.0 {
        return false;
    }
    for k in 0..d {
        let mut p = k;
        let mut best = a[at(off, ld, k, k)].abs();
        for i in k + 1..d {
            let v = a[at(off, ld, i, k)].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        if best <= thresh {
            return false;
        }
        if p != k {
            for j in 0..ncols {
                a.swap(at(off, ld, k, j), at(off, ld, p, j));
            }
        }
        let piv = a[at(off, ld, k, k)];
        for i in k + 1..d {
            let l = a[at(off, ld, i, k)] / piv;
            a[at(off, ld, i, k)] = 0.0;
            if l != 0.0 {
                for j in k + 1..ncols {
                    a[at(off, ld, i, j)] -= l * a[at(off, ld, k, j)];
                }
            }
        }
    }
    true
}

/// LQ step of the null-space method: Householder reflections from the right that make the
/// first `nh` rows of the `x`-columns `0 .. d` lower triangular, applied to rows
/// `0 .. nrows`. Reflector `k` is stored at `voff + k·d` (entries `k .. d`) and its `β` at
/// `boff + k`. Returns the smallest `|L_kk|`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn lq_right(
    a: &mut [f64],
    off: usize,
    ld: usize,
    nh: usize,
    nrows: usize,
    d: usize,
    voff: usize,
    boff: usize,
) -> f64 {
    let mut min_diag = f64::INFINITY;
    for k in 0..nh {
        let len = d - k;
        let vs = voff + k * d + k;
        for t in 0..len {
            a[vs + t] = a[at(off, ld, k, k + t)];
        }
        let norm = norm2(a[vs..vs + len].iter().copied());
        let Some((alpha, tau, inv_v0)) = reflector(a[vs], norm) else {
            a[boff + k] = 0.0;
            min_diag = 0.0;
            continue;
        };
        // u = [1; h_t / (h₀ − α)] and β = τ (see [`reflector`]).
        a[vs] = 1.0;
        for t in 1..len {
            a[vs + t] *= inv_v0;
        }
        a[boff + k] = tau;
        for i in k + 1..nrows {
            let mut s = 0.0;
            for t in 0..len {
                s += a[at(off, ld, i, k + t)] * a[vs + t];
            }
            let f = tau * s;
            if f != 0.0 {
                for t in 0..len {
                    let v = a[vs + t];
                    a[at(off, ld, i, k + t)] -= f * v;
                }
            }
        }
        a[at(off, ld, k, k)] = alpha;
        for t in 1..len {
            a[at(off, ld, k, k + t)] = 0.0;
        }
        min_diag = min_diag.min(alpha.abs());
    }
    min_diag
}

/// Applies `Q = H_0 ⋯ H_{nh−1}` (reflectors from [`lq_right`]) to the `d × nb` matrix at
/// `(goff, d)`: `G ← Q G`.
pub(crate) fn apply_q(
    a: &mut [f64],
    goff: usize,
    d: usize,
    nb: usize,
    nh: usize,
    voff: usize,
    boff: usize,
) {
    for j in 0..nb {
        let gs = goff + j * d;
        for k in (0..nh).rev() {
            let beta = a[boff + k];
            if beta == 0.0 {
                continue;
            }
            let vs = voff + k * d + k;
            let mut s = 0.0;
            for t in 0..d - k {
                s += a[vs + t] * a[gs + k + t];
            }
            let f = beta * s;
            for t in 0..d - k {
                let v = a[vs + t];
                a[gs + k + t] -= f * v;
            }
        }
    }
}
