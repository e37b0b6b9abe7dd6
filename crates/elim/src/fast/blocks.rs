//! The fixed-size block kernels of the compiled executor ([`super::FastProgram::run`]): the
//! portable products `C = C_old + α A B` and `x −= K s` for every block shape in {6, 3, 1}³,
//! dense-LU steps of dimension 3 and 6 on fixed-size arrays, one conditional's
//! back-substitution, and the [`Kernels`] trait through which the AVX2 + FMA copies
//! (`super::avx2`) take the shapes they cover.

use super::{Loc, Shape};

/// The operands of `C = C_old + α A B` (column-major blocks; `c_old` null: zero), one value
/// for every copy of the product ([`gemm`], [`Kernels::gemm`], the AVX2 kernels).
#[derive(Clone, Copy)]
pub(super) struct GemmArgs {
    pub alpha: f64,
    pub a: *const f64,
    pub b: *const f64,
    pub c_old: *const f64,
    pub c: *mut f64,
}

/// Specialised block kernels the executor is instantiated with: each returns `false` for a
/// shape it does not cover, which then runs on the portable kernels ([`gemm`], [`gemv_sub`]).
pub(super) trait Kernels {
    /// `C = C_old + α A B`, column-major, `C_old` may be null (zero).
    ///
    /// # Safety
    /// Every pointer is valid for the block it names, column-major, of the sizes its shape or
    /// arguments give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out
    /// (lengths checked on entry to the executor); outputs overlap no input (C_old may be C: each
    /// entry is read before it is written).
    #[inline(always)]
    unsafe fn gemm(_shape: Shape, _g: GemmArgs) -> bool {
        false
    }
    /// `x −= K s` with K: d × n column-major.
    ///
    /// # Safety
    /// Every pointer is valid for the block it names, column-major, of the sizes its shape or
    /// arguments give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out
    /// (lengths checked on entry to the executor); outputs overlap no input (C_old may be C: each
    /// entry is read before it is written).
    #[inline(always)]
    unsafe fn gemv_sub(_d: usize, _n: usize, _k: *const f64, _s: *const f64, _x: *mut f64) -> bool {
        false
    }
}

/// Plain Rust kernels only (any CPU).
pub(super) struct Portable;

impl Kernels for Portable {}

/// AVX2 + FMA kernels for the shapes of dynamics graphs.
pub(super) struct Avx2;

#[cfg(target_arch = "x86_64")]
impl Kernels for Avx2 {
    /// # Safety
    /// Every pointer is valid for the block it names, column-major, of the sizes its shape or
    /// arguments give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out
    /// (lengths checked on entry to the executor); outputs overlap no input (C_old may be C: each
    /// entry is read before it is written).
    #[inline(always)]
    unsafe fn gemm(shape: Shape, g: GemmArgs) -> bool {
        super::avx2::gemm(shape, g)
    }
    /// # Safety
    /// Every pointer is valid for the block it names, column-major, of the sizes its shape or
    /// arguments give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out
    /// (lengths checked on entry to the executor); outputs overlap no input (C_old may be C: each
    /// entry is read before it is written).
    #[inline(always)]
    unsafe fn gemv_sub(d: usize, n: usize, k: *const f64, s: *const f64, x: *mut f64) -> bool {
        super::avx2::gemv_sub(d, n, k, s, x)
    }
}

#[cfg(not(target_arch = "x86_64"))]
impl Kernels for Avx2 {}

/// `x −= K s` by the specialised kernel of `Kn` or the portable one.
///
/// # Safety
/// Every pointer is valid for the block it names, column-major, of the sizes its shape or
/// arguments give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out
/// (lengths checked on entry to the executor); outputs overlap no input (C_old may be C: each
/// entry is read before it is written).
#[inline(always)]
pub(super) unsafe fn gemv_sub_with<Kn: Kernels>(
    d: usize,
    n: usize,
    k: *const f64,
    s: *const f64,
    x: *mut f64,
) {
    if !Kn::gemv_sub(d, n, k, s, x) {
        gemv_sub(d, n, k, s, x)
    }
}

/// `C = C_old + α A B`, column-major, `C_old` may be null (zero).
///
/// # Safety
/// Every pointer is valid for the block it names, column-major, of the sizes its shape or
/// arguments give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out
/// (lengths checked on entry to the executor); outputs overlap no input (C_old may be C: each
/// entry is read before it is written).
#[inline(always)]
pub(super) unsafe fn gemm(shape: Shape, (m, k, n): (u8, u8, u8), g: GemmArgs) {
    match shape {
        Shape::S666 => gemm_fixed::<6, 6, 6>(g),
        Shape::S663 => gemm_fixed::<6, 6, 3>(g),
        Shape::S661 => gemm_fixed::<6, 6, 1>(g),
        Shape::S636 => gemm_fixed::<6, 3, 6>(g),
        Shape::S633 => gemm_fixed::<6, 3, 3>(g),
        Shape::S631 => gemm_fixed::<6, 3, 1>(g),
        Shape::S616 => gemm_fixed::<6, 1, 6>(g),
        Shape::S613 => gemm_fixed::<6, 1, 3>(g),
        Shape::S611 => gemm_fixed::<6, 1, 1>(g),
        Shape::S366 => gemm_fixed::<3, 6, 6>(g),
        Shape::S363 => gemm_fixed::<3, 6, 3>(g),
        Shape::S361 => gemm_fixed::<3, 6, 1>(g),
        Shape::S336 => gemm_fixed::<3, 3, 6>(g),
        Shape::S333 => gemm_fixed::<3, 3, 3>(g),
        Shape::S331 => gemm_fixed::<3, 3, 1>(g),
        Shape::S316 => gemm_fixed::<3, 1, 6>(g),
        Shape::S313 => gemm_fixed::<3, 1, 3>(g),
        Shape::S311 => gemm_fixed::<3, 1, 1>(g),
        Shape::S166 => gemm_fixed::<1, 6, 6>(g),
        Shape::S163 => gemm_fixed::<1, 6, 3>(g),
        Shape::S161 => gemm_fixed::<1, 6, 1>(g),
        Shape::S136 => gemm_fixed::<1, 3, 6>(g),
        Shape::S133 => gemm_fixed::<1, 3, 3>(g),
        Shape::S131 => gemm_fixed::<1, 3, 1>(g),
        Shape::S116 => gemm_fixed::<1, 1, 6>(g),
        Shape::S113 => gemm_fixed::<1, 1, 3>(g),
        Shape::S111 => gemm_fixed::<1, 1, 1>(g),
        Shape::Other => {
            let GemmArgs {
                alpha,
                a,
                b,
                c_old,
                c,
            } = g;
            let (m, k, n) = (m as usize, k as usize, n as usize);
            for j in 0..n {
                for i in 0..m {
                    let mut s = 0.0;
                    for t in 0..k {
                        s += *a.add(i + t * m) * *b.add(t + j * k);
                    }
                    let o = if c_old.is_null() {
                        0.0
                    } else {
                        *c_old.add(i + j * m)
                    };
                    *c.add(i + j * m) = o + alpha * s;
                }
            }
        }
    }
}

/// # Safety
/// Every pointer is valid for the block it names, column-major, of the sizes its shape or
/// arguments give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out
/// (lengths checked on entry to the executor); outputs overlap no input (C_old may be C: each
/// entry is read before it is written).
#[inline(always)]
#[allow(clippy::needless_range_loop)] // index loops read like the math and unroll fully
pub(super) unsafe fn gemm_fixed<const M: usize, const K: usize, const N: usize>(g: GemmArgs) {
    let GemmArgs {
        alpha,
        a,
        b,
        c_old,
        c,
    } = g;
    // Column by column of C: acc = Σ_t A[:, t] B[t, j], streaming A's columns.
    let a = &*(a as *const [[f64; M]; K]);
    let b = &*(b as *const [[f64; K]; N]);
    for j in 0..N {
        // Start from the first product (not 0.0 + …, which strict IEEE keeps).
        let mut acc = [0.0f64; M];
        let b0 = b[j][0];
        for i in 0..M {
            acc[i] = a[0][i] * b0;
        }
        for t in 1..K {
            let bv = b[j][t];
            for i in 0..M {
                acc[i] += a[t][i] * bv;
            }
        }
        let cj = c.add(j * M);
        if c_old.is_null() {
            for (i, v) in acc.iter().enumerate() {
                *cj.add(i) = alpha * v;
            }
        } else {
            let oj = c_old.add(j * M);
            for (i, v) in acc.iter().enumerate() {
                *cj.add(i) = *oj.add(i) + alpha * v;
            }
        }
    }
}

/// A dense-LU step of a `D`-dimensional frontal on fixed-size arrays: LU with partial pivoting
/// of the pivot block `A_x` (`ax`, column-major `D × D`), then `G = A_x⁻¹ [B_1 | … | b]` for
/// the blocks `cols` (`D` rows, `nc` columns each, the rhs last) written to `g` (`D × nb`).
/// The arithmetic and the pivot test of `lu_in_place` + `triangular_solve` (upper) (the row swaps of the
/// pivot block kept as a permutation and applied to each column of `B`): `None` if a pivot is
/// at most `tol` times the largest coefficient but the rhs, else the smallest |pivot|.
///
/// # Safety
/// `ax` is valid for `D × D` values, `p(loc)` for `D · nc` values of every block of `cols`,
/// and `g` for `D · Σ nc` values overlapping none of them.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // index loops read like the math and unroll fully
pub(super) unsafe fn lu_fixed<const D: usize>(
    ax: *const f64,
    cols: &[(Loc, u16)],
    p: &impl Fn(Loc) -> *const f64,
    tol: f64,
    g: *mut f64,
) -> Option<f64> {
    // lu[j][i]: row i of column j; below the diagonal, the multipliers of L.
    let mut lu = *(ax as *const [[f64; D]; D]);
    let mut scale = 0.0f64;
    for col in &lu {
        for v in col {
            scale = scale.max(v.abs());
        }
    }
    for &(loc, nc) in &cols[..cols.len().saturating_sub(1)] {
        let s = p(loc);
        for i in 0..D * nc as usize {
            scale = scale.max((*s.add(i)).abs());
        }
    }
    if scale == 0.0 {
        return None;
    }
    let thresh = tol * scale;
    let mut perm = [0usize; D];
    for (i, v) in perm.iter_mut().enumerate() {
        *v = i;
    }
    for k in 0..D {
        let (mut r, mut best) = (k, lu[k][k].abs());
        for i in k + 1..D {
            if lu[k][i].abs() > best {
                (r, best) = (i, lu[k][i].abs());
            }
        }
        if best <= thresh {
            return None;
        }
        if r != k {
            for col in lu.iter_mut() {
                col.swap(k, r);
            }
            perm.swap(k, r);
        }
        let piv = lu[k][k];
        for i in k + 1..D {
            let l = lu[k][i] / piv;
            lu[k][i] = l;
            for j in k + 1..D {
                lu[j][i] -= l * lu[j][k];
            }
        }
    }
    let mut min_pivot = f64::INFINITY;
    for i in 0..D {
        min_pivot = min_pivot.min(lu[i][i].abs());
    }
    let mut out = g;
    for &(loc, nc) in cols {
        let s = p(loc);
        for c in 0..nc as usize {
            let mut x = [0.0f64; D];
            for i in 0..D {
                x[i] = *s.add(perm[i] + c * D);
            }
            for k in 0..D {
                for i in k + 1..D {
                    x[i] -= lu[k][i] * x[k];
                }
            }
            for i in (0..D).rev() {
                x[i] /= lu[i][i];
                for t in 0..i {
                    x[t] -= lu[i][t] * x[i];
                }
            }
            *(out as *mut [f64; D]) = x;
            out = out.add(D);
        }
    }
    Some(min_pivot)
}

/// One conditional of dimension `D`: `x = σ (c − Σ K_v s_v)`, on a fixed-size accumulator (no
/// variable-length copies).
///
/// # Safety
/// Every pointer of the solution and terms (`p(loc)`, `sol`, `c`, `x`) is valid for its block:
/// every pointer is valid for the block it names, column-major, of the sizes its shape or
/// arguments give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out
/// (lengths checked on entry to the executor); outputs overlap no input (C_old may be C: each
/// entry is read before it is written).
#[inline(always)]
pub(super) unsafe fn back_fixed<const D: usize, Kn: Kernels>(
    c: *const f64,
    terms: &[(Loc, u32, u16)],
    p: &impl Fn(Loc) -> *const f64,
    sol: *mut f64,
    sign: f64,
    x: *mut f64,
) {
    let mut acc: [f64; D] = *(c as *const [f64; D]);
    sub_terms::<Kn>(&mut acc, terms, p, sol);
    let x = &mut *(x as *mut [f64; D]);
    for (xi, a) in x.iter_mut().zip(&acc) {
        *xi = sign * a;
    }
}

/// `acc −= Σ K_v s_v` over the `terms` of one conditional (`acc`: its d entries; the gain
/// `K_v` at `p(loc)`, d × n, and `s_v` the solution entries at its offset).
///
/// # Safety
/// As [`back_fixed`].
#[inline(always)]
pub(super) unsafe fn sub_terms<Kn: Kernels>(
    acc: &mut [f64],
    terms: &[(Loc, u32, u16)],
    p: &impl Fn(Loc) -> *const f64,
    sol: *mut f64,
) {
    for &(kl, po, pd) in terms {
        gemv_sub_with::<Kn>(
            acc.len(),
            pd as usize,
            p(kl),
            sol.add(po as usize),
            acc.as_mut_ptr(),
        );
    }
}

/// `x −= K s` with K: d × n column-major.
///
/// # Safety
/// Every pointer is valid for the block it names, column-major, of the sizes its shape or
/// arguments give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out
/// (lengths checked on entry to the executor); outputs overlap no input (C_old may be C: each
/// entry is read before it is written).
#[inline(always)]
pub(super) unsafe fn gemv_sub(d: usize, n: usize, kmat: *const f64, s: *const f64, x: *mut f64) {
    match (d, n) {
        (6, 6) => gemv_fixed::<6, 6>(kmat, s, x),
        (6, 3) => gemv_fixed::<6, 3>(kmat, s, x),
        (6, 1) => gemv_fixed::<6, 1>(kmat, s, x),
        (3, 6) => gemv_fixed::<3, 6>(kmat, s, x),
        (3, 3) => gemv_fixed::<3, 3>(kmat, s, x),
        (3, 1) => gemv_fixed::<3, 1>(kmat, s, x),
        (1, 6) => gemv_fixed::<1, 6>(kmat, s, x),
        (1, 3) => gemv_fixed::<1, 3>(kmat, s, x),
        (1, 1) => gemv_fixed::<1, 1>(kmat, s, x),
        _ => {
            for j in 0..n {
                let sj = *s.add(j);
                for i in 0..d {
                    *x.add(i) -= *kmat.add(i + j * d) * sj;
                }
            }
        }
    }
}

/// # Safety
/// Every pointer is valid for the block it names, column-major, of the sizes its shape or
/// arguments give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out
/// (lengths checked on entry to the executor); outputs overlap no input (C_old may be C: each
/// entry is read before it is written).
#[inline(always)]
pub(super) unsafe fn gemv_fixed<const D: usize, const N: usize>(
    kmat: *const f64,
    s: *const f64,
    x: *mut f64,
) {
    let k = &*(kmat as *const [[f64; D]; N]);
    let s = &*(s as *const [f64; N]);
    let x = &mut *(x as *mut [f64; D]);
    // Start from the first column (not 0.0 + …, which strict IEEE keeps).
    let mut acc = [0.0f64; D];
    for (a, kij) in acc.iter_mut().zip(&k[0]) {
        *a = kij * s[0];
    }
    for (col, sj) in k.iter().zip(s).skip(1) {
        for (a, kij) in acc.iter_mut().zip(col) {
            *a += kij * sj;
        }
    }
    for (xi, a) in x.iter_mut().zip(&acc) {
        *xi -= a;
    }
}
