//! Four lanes: the `q`, `q̇` column pairs of two joints in one register (lanes 0, 1 the first
//! joint's, lanes 2, 3 the second's, four adjacent right-hand-side columns), so that a body in
//! both joints' subtrees is visited once for both ([`super::fill`]). On x86-64 with AVX and FMA
//! one AVX register (`Fused`'s `Quad`); elsewhere two pairs ([`Separate`]'s [`PairPair`]).

use super::pair::{Lane, Mac, Mem4, Pair, Plain, Separate};

/// A kernel that also has four lanes: `Self::Quad`, made from two pairs or loaded.
pub(super) trait Wide: Mac<Pair> + Mac<Self::Quad> {
    /// Four lanes (`Lane::WIDTH == 4`).
    type Quad: Lane;
    /// Lanes 0, 1 from `lo`, lanes 2, 3 from `hi`.
    fn join(self, lo: Pair, hi: Pair) -> Self::Quad;
    /// Writes the four lanes to `m`.
    fn store(self, m: &mut Mem4, x: Self::Quad);
}

/// Four lanes as two pairs (lanes 0, 1 and 2, 3).
#[derive(Clone, Copy, Debug)]
pub(super) struct PairPair([Pair; 2]);

impl Lane for PairPair {
    const WIDTH: usize = 4;
    #[inline(always)]
    fn add(self, b: Self) -> Self {
        PairPair([self.0[0].add(b.0[0]), self.0[1].add(b.0[1])])
    }
    #[inline(always)]
    fn sub(self, b: Self) -> Self {
        PairPair([self.0[0].sub(b.0[0]), self.0[1].sub(b.0[1])])
    }
    #[inline(always)]
    fn mul(self, b: Self) -> Self {
        PairPair([self.0[0].mul(b.0[0]), self.0[1].mul(b.0[1])])
    }
    #[inline(always)]
    fn high_to_low(self) -> Self {
        PairPair([self.0[0].high_to_low(), self.0[1].high_to_low()])
    }
}

impl Plain for PairPair {
    #[inline(always)]
    fn load(m: &Mem4) -> Self {
        PairPair([Pair::load(m), Pair::load_hi(m)])
    }
    #[inline(always)]
    unsafe fn add_to(self, p: *mut f64) {
        // SAFETY: the caller's (p .. p + 4 valid), so p, p + 1 and p + 2, p + 3 are.
        unsafe {
            self.0[0].add_to(p);
            self.0[1].add_to(p.add(2));
        }
    }
    #[inline(always)]
    unsafe fn store_to(self, p: *mut f64) {
        // SAFETY: the caller's (p .. p + 4 valid), so p, p + 1 and p + 2, p + 3 are.
        unsafe {
            self.0[0].store_to(p);
            self.0[1].store_to(p.add(2));
        }
    }
}

impl Wide for Separate {
    type Quad = PairPair;
    #[inline(always)]
    fn join(self, lo: Pair, hi: Pair) -> PairPair {
        PairPair([lo, hi])
    }
    #[inline(always)]
    fn store(self, m: &mut Mem4, x: PairPair) {
        let ([a, b], [c, d]) = (x.0[0].lanes(), x.0[1].lanes());
        m.0 = [a, b, c, d];
    }
}

/// SAFETY (every `unsafe` block of this module): a `Quad` is made only by the methods of
/// `Fused` below (`load`, `join`; the field is private to this module), and a `Fused` exists
/// only if the CPU has AVX and FMA (`Fused::detect`): where a `Quad` exists, its AVX and FMA
/// intrinsics may run. Those that take a pointer state why it is valid.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod avx {
    use super::super::pair::{Fused, Lane, Mac, Mem4, Pair};
    use super::Wide;
    use std::arch::x86_64::*;

    /// Four lanes in one AVX register.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Quad(__m256d);

    impl Lane for Quad {
        const WIDTH: usize = 4;
        #[inline(always)]
        fn add(self, b: Quad) -> Quad {
            unsafe { Quad(_mm256_add_pd(self.0, b.0)) }
        }
        #[inline(always)]
        fn sub(self, b: Quad) -> Quad {
            unsafe { Quad(_mm256_sub_pd(self.0, b.0)) }
        }
        #[inline(always)]
        fn mul(self, b: Quad) -> Quad {
            unsafe { Quad(_mm256_mul_pd(self.0, b.0)) }
        }
        #[inline(always)]
        fn high_to_low(self) -> Quad {
            // Within each 128-bit half: [x1, 0] and [x3, 0].
            unsafe { Quad(_mm256_unpackhi_pd(self.0, _mm256_setzero_pd())) }
        }
    }

    impl Mac<Quad> for Fused {
        #[inline(always)]
        fn load(self, m: &Mem4) -> Quad {
            // SAFETY: `m` is 32-byte aligned and 4 f64 long (`Mem4`).
            unsafe { Quad(_mm256_load_pd(m.0.as_ptr())) }
        }
        #[inline(always)]
        unsafe fn add_to(self, p: *mut f64, x: Quad) {
            // SAFETY: the caller's (p .. p + 4 valid; unaligned loads and stores).
            unsafe { _mm256_storeu_pd(p, _mm256_add_pd(_mm256_loadu_pd(p), x.0)) }
        }
        #[inline(always)]
        unsafe fn store_to(self, p: *mut f64, x: Quad) {
            // SAFETY: the caller's (p .. p + 4 valid; an unaligned store).
            unsafe { _mm256_storeu_pd(p, x.0) }
        }
        #[inline(always)]
        fn mul_add(self, a: Quad, b: Quad, c: Quad) -> Quad {
            unsafe { Quad(_mm256_fmadd_pd(a.0, b.0, c.0)) }
        }
        #[inline(always)]
        fn mul_sub(self, a: Quad, b: Quad, c: Quad) -> Quad {
            unsafe { Quad(_mm256_fmsub_pd(a.0, b.0, c.0)) }
        }
        #[inline(always)]
        fn neg_mul_add(self, a: Quad, b: Quad, c: Quad) -> Quad {
            unsafe { Quad(_mm256_fnmadd_pd(a.0, b.0, c.0)) }
        }
    }

    impl Wide for Fused {
        type Quad = Quad;
        #[inline(always)]
        fn join(self, lo: Pair, hi: Pair) -> Quad {
            unsafe { Quad(_mm256_set_m128d(hi.0, lo.0)) }
        }
        #[inline(always)]
        fn store(self, m: &mut Mem4, x: Quad) {
            // SAFETY: `m` is 32-byte aligned and 4 f64 long (`Mem4`), borrowed mutably.
            unsafe { _mm256_store_pd(m.0.as_mut_ptr(), x.0) }
        }
    }
}
