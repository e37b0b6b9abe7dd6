//! The block kernels of the compiled executor written with AVX2 + FMA intrinsics, for the
//! shapes of dynamics graphs (blocks of 6 and 1 rows): a 6-row column is one 4-wide and one
//! 2-wide register, a product step one fused multiply-add on each. Only called from code
//! compiled with `#[target_feature(enable = "avx2,fma")]` after a run-time check.
//!
//! Results differ from the portable kernels in the last bits (fused multiply-adds round once).

use super::blocks::GemmArgs;
use super::Shape;
use std::arch::x86_64::*;

/// A 6-vector in registers: rows 0..4 and 4..6.
#[derive(Clone, Copy)]
struct V6(__m256d, __m128d);

/// # Safety
/// The CPU supports AVX2 and FMA (the caller is compiled for them after `simd::level`), and `p`
/// is valid for 6 values.
#[inline(always)]
unsafe fn load6(p: *const f64) -> V6 {
    V6(_mm256_loadu_pd(p), _mm_loadu_pd(p.add(4)))
}

/// # Safety
/// The CPU supports AVX2 and FMA (the caller is compiled for them after `simd::level`), and `p`
/// is valid for 6 values.
#[inline(always)]
unsafe fn store6(p: *mut f64, v: V6) {
    _mm256_storeu_pd(p, v.0);
    _mm_storeu_pd(p.add(4), v.1);
}

/// `a * s`.
///
/// # Safety
/// The CPU supports AVX2 and FMA (the caller is compiled for them after `simd::level`); values
/// only in registers.
#[inline(always)]
unsafe fn scale6(a: V6, s: f64) -> V6 {
    V6(
        _mm256_mul_pd(a.0, _mm256_set1_pd(s)),
        _mm_mul_pd(a.1, _mm_set1_pd(s)),
    )
}

/// `a * s + c`.
///
/// # Safety
/// The CPU supports AVX2 and FMA (the caller is compiled for them after `simd::level`); values
/// only in registers.
#[inline(always)]
unsafe fn fma6(a: V6, s: f64, c: V6) -> V6 {
    V6(
        _mm256_fmadd_pd(a.0, _mm256_set1_pd(s), c.0),
        _mm_fmadd_pd(a.1, _mm_set1_pd(s), c.1),
    )
}

/// `c − a`.
///
/// # Safety
/// The CPU supports AVX2 and FMA (the caller is compiled for them after `simd::level`); values
/// only in registers.
#[inline(always)]
unsafe fn sub6(c: V6, a: V6) -> V6 {
    V6(_mm256_sub_pd(c.0, a.0), _mm_sub_pd(c.1, a.1))
}

/// `A b` for A: 6×K column-major, b: K.
///
/// # Safety
/// The CPU supports AVX2 and FMA (the caller is compiled for them after `simd::level`), and every
/// pointer is valid for the block it names, column-major, of the sizes its shape or arguments
/// give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out (lengths
/// checked on entry to the executor); outputs overlap no input (C_old may be C: each entry is
/// read before it is written).
#[inline(always)]
unsafe fn mat6_vec<const K: usize>(a: *const f64, b: *const f64) -> V6 {
    let mut acc = scale6(load6(a), *b);
    for t in 1..K {
        acc = fma6(load6(a.add(6 * t)), *b.add(t), acc);
    }
    acc
}

/// `Σ a_t b_t` for two 6-vectors.
///
/// # Safety
/// The CPU supports AVX2 and FMA (the caller is compiled for them after `simd::level`), and every
/// pointer is valid for the block it names, column-major, of the sizes its shape or arguments
/// give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out (lengths
/// checked on entry to the executor); outputs overlap no input (C_old may be C: each entry is
/// read before it is written).
#[inline(always)]
unsafe fn dot6(a: *const f64, b: *const f64) -> f64 {
    let lo = _mm256_mul_pd(_mm256_loadu_pd(a), _mm256_loadu_pd(b));
    let hi = _mm_mul_pd(_mm_loadu_pd(a.add(4)), _mm_loadu_pd(b.add(4)));
    let s = _mm_add_pd(
        _mm_add_pd(_mm256_castpd256_pd128(lo), _mm256_extractf128_pd::<1>(lo)),
        hi,
    );
    _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)))
}

/// `C = C_old + α A B` (A: 6×K, B: K×N, column-major; `c_old` may be null).
///
/// # Safety
/// The CPU supports AVX2 and FMA (the caller is compiled for them after `simd::level`), and every
/// pointer is valid for the block it names, column-major, of the sizes its shape or arguments
/// give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out (lengths
/// checked on entry to the executor); outputs overlap no input (C_old may be C: each entry is
/// read before it is written).
#[inline(always)]
unsafe fn gemm6<const K: usize, const N: usize>(g: GemmArgs) {
    let GemmArgs {
        alpha,
        a,
        b,
        c_old,
        c,
    } = g;
    for j in 0..N {
        let acc = mat6_vec::<K>(a, b.add(j * K));
        let out = if c_old.is_null() {
            scale6(acc, alpha)
        } else {
            fma6(acc, alpha, load6(c_old.add(6 * j)))
        };
        store6(c.add(6 * j), out);
    }
}

/// The two partial sums `[Σ_{t even} a_t b_t, Σ_{t odd} a_t b_t]` of a 6-vector dot product,
/// `a` in registers (rows 0..4 and 4..6), `b` at `bp`: the halves of one [`dot6`], before its
/// last addition.
///
/// # Safety
/// The CPU supports AVX2 and FMA (the caller is compiled for them after `simd::level`), and `bp`
/// is valid for 6 values.
#[inline(always)]
unsafe fn dot6_halves(alo: __m256d, ahi: __m128d, bp: *const f64) -> __m128d {
    let p = _mm256_mul_pd(alo, _mm256_loadu_pd(bp));
    let s = _mm_add_pd(_mm256_castpd256_pd128(p), _mm256_extractf128_pd::<1>(p));
    _mm_fmadd_pd(ahi, _mm_loadu_pd(bp.add(4)), s)
}

/// `C = C_old + α a B` (a: 1×6, B: 6×N; `c_old` may be null): two columns at a time, their
/// dot products' last additions in one horizontal add, `a` loaded once.
///
/// # Safety
/// The CPU supports AVX2 and FMA (the caller is compiled for them after `simd::level`), and every
/// pointer is valid for the block it names, column-major, of the sizes its shape or arguments
/// give (A m×k, B k×n, C and C_old m×n, K d×n, s n, x d), as the plan laid them out (lengths
/// checked on entry to the executor); outputs overlap no input (C_old may be C: each entry is
/// read before it is written).
#[inline(always)]
unsafe fn gemm1x6<const N: usize>(g: GemmArgs) {
    let GemmArgs {
        alpha,
        a,
        b,
        c_old,
        c,
    } = g;
    let (alo, ahi) = (_mm256_loadu_pd(a), _mm_loadu_pd(a.add(4)));
    let al = _mm_set1_pd(alpha);
    let mut j = 0;
    while j + 2 <= N {
        let s = _mm_hadd_pd(
            dot6_halves(alo, ahi, b.add(6 * j)),
            dot6_halves(alo, ahi, b.add(6 * j + 6)),
        );
        let s = if c_old.is_null() {
            _mm_mul_pd(al, s)
        } else {
            _mm_fmadd_pd(al, s, _mm_loadu_pd(c_old.add(j)))
        };
        _mm_storeu_pd(c.add(j), s);
        j += 2;
    }
    if j < N {
        let s = alpha * dot6(a, b.add(6 * j));
        *c.add(j) = if c_old.is_null() {
            s
        } else {
            *c_old.add(j) + s
        };
    }
}

/// `C = C_old + α A B` for the shapes of dynamics graphs; `false` for any other shape (the
/// caller then runs the portable kernel).
///
/// # Safety
/// AVX2 and FMA available; pointers valid for the shapes, `c` not overlapping the inputs
/// (it may equal `c_old`).
#[inline(always)]
pub(super) unsafe fn gemm(shape: Shape, g: GemmArgs) -> bool {
    match shape {
        Shape::S666 => gemm6::<6, 6>(g),
        Shape::S663 => gemm6::<6, 3>(g),
        Shape::S661 => gemm6::<6, 1>(g),
        Shape::S636 => gemm6::<3, 6>(g),
        Shape::S633 => gemm6::<3, 3>(g),
        Shape::S631 => gemm6::<3, 1>(g),
        Shape::S616 => gemm6::<1, 6>(g),
        Shape::S613 => gemm6::<1, 3>(g),
        Shape::S611 => gemm6::<1, 1>(g),
        Shape::S166 => gemm1x6::<6>(g),
        Shape::S163 => gemm1x6::<3>(g),
        Shape::S161 => gemm1x6::<1>(g),
        _ => return false,
    }
    true
}

/// `x −= K s` (K: d × n column-major) for d = 6, n ∈ {6, 3, 1} and d = 1, n = 6; `false` for
/// other shapes.
///
/// # Safety
/// As [`gemm`]; `x` does not overlap `K` or `s`.
#[inline(always)]
pub(super) unsafe fn gemv_sub(
    d: usize,
    n: usize,
    kmat: *const f64,
    s: *const f64,
    x: *mut f64,
) -> bool {
    match (d, n) {
        (6, 6) => {
            let acc = mat6_vec::<6>(kmat, s);
            store6(x, sub6(load6(x), acc));
        }
        (6, 3) => {
            let acc = mat6_vec::<3>(kmat, s);
            store6(x, sub6(load6(x), acc));
        }
        (6, 1) => {
            let acc = mat6_vec::<1>(kmat, s);
            store6(x, sub6(load6(x), acc));
        }
        (1, 6) => *x -= dot6(kmat, s),
        _ => return false,
    }
    true
}
