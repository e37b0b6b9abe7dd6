//! One f64 per lane ([`LANES`] independent problems side by side): a plain `[f64; LANES]`
//! ([`Portable`], any CPU) or one AVX2 register ([`Avx2`], x86-64, for code compiled with
//! `#[target_feature(enable = "avx2,fma")]` after a run-time check). Kernels written against
//! [`Simd`] keep every intermediate in a register; written on arrays, the compiler split them
//! into 2-wide and scalar pieces.
//!
//! Used by the lane executor ([`crate::Plan::solve_lanes`]) and by `fgdyn-dynamics`' lane fill.
//!
//! Soundness: values are made only by the `unsafe` constructors [`Simd::splat`] and
//! [`Simd::load`], whose contract is that the CPU supports the type (always for [`Portable`];
//! AVX2 and FMA for [`Avx2`]). Once a value exists, the CPU is known to support it, so every
//! other operation is safe.

use crate::{Lane, LANES};

/// Whether the CPU has AVX2 and FMA, i.e. whether [`Avx2`] may be used (and code compiled
/// with `#[target_feature(enable = "avx2,fma")]` may run). Cached by the standard library.
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn has_avx2_fma() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

/// One f64 per lane.
pub trait Simd: Copy {
    /// Every lane `x`.
    ///
    /// # Safety
    /// The CPU must support the type (AVX2 and FMA for [`Avx2`]).
    unsafe fn splat(x: f64) -> Self;
    /// From memory.
    ///
    /// # Safety
    /// As for [`Simd::splat`].
    unsafe fn load(l: &Lane) -> Self;
    /// To memory.
    fn store(self, l: &mut Lane);
    /// `self + o`.
    fn add(self, o: Self) -> Self;
    /// `self − o`.
    fn sub(self, o: Self) -> Self;
    /// `self · o`.
    fn mul(self, o: Self) -> Self;
    /// `−self`.
    fn neg(self) -> Self;
    /// `self · b + c` (one rounding where the CPU has FMA: [`Avx2`]).
    fn madd(self, b: Self, c: Self) -> Self;
    /// `self · c + acc` for a constant `c`.
    #[inline(always)]
    fn madd_c(self, c: f64, acc: Self) -> Self {
        // SAFETY: `self` exists, so the CPU supports the type.
        self.madd(unsafe { Self::splat(c) }, acc)
    }
    /// `self · s` for a constant `s`.
    #[inline(always)]
    fn scale(self, s: f64) -> Self {
        // SAFETY: `self` exists, so the CPU supports the type.
        self.mul(unsafe { Self::splat(s) })
    }
}

/// `[f64; LANES]`, element-wise (two roundings in [`Simd::madd`]).
#[derive(Clone, Copy, Debug)]
pub struct Portable(pub Lane);

impl Portable {
    /// The lanes.
    #[inline(always)]
    pub fn lanes(self) -> Lane {
        self.0
    }
}

impl Simd for Portable {
    #[inline(always)]
    unsafe fn splat(x: f64) -> Self {
        Portable([x; LANES])
    }
    #[inline(always)]
    unsafe fn load(l: &Lane) -> Self {
        Portable(*l)
    }
    #[inline(always)]
    fn store(self, l: &mut Lane) {
        *l = self.0;
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Portable(std::array::from_fn(|j| self.0[j] + o.0[j]))
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Portable(std::array::from_fn(|j| self.0[j] - o.0[j]))
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Portable(std::array::from_fn(|j| self.0[j] * o.0[j]))
    }
    #[inline(always)]
    fn neg(self) -> Self {
        Portable(std::array::from_fn(|j| -self.0[j]))
    }
    #[inline(always)]
    fn madd(self, b: Self, c: Self) -> Self {
        Portable(std::array::from_fn(|j| self.0[j] * b.0[j] + c.0[j]))
    }
}

#[cfg(target_arch = "x86_64")]
pub use avx2::Avx2;

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Lane, Simd};
    use std::arch::x86_64::*;

    /// One AVX2 register. For speed its methods must inline into functions compiled with
    /// `#[target_feature(enable = "avx2,fma")]` (called after checking the CPU).
    #[derive(Clone, Copy, Debug)]
    pub struct Avx2(__m256d);

    impl Avx2 {
        /// From a register.
        ///
        /// # Safety
        /// The CPU must support AVX2 and FMA.
        #[inline(always)]
        pub unsafe fn from_raw(v: __m256d) -> Self {
            Avx2(v)
        }
        /// The register.
        #[inline(always)]
        pub fn raw(self) -> __m256d {
            self.0
        }
    }

    impl Simd for Avx2 {
        #[inline(always)]
        unsafe fn splat(x: f64) -> Self {
            Avx2(_mm256_set1_pd(x))
        }
        #[inline(always)]
        unsafe fn load(l: &Lane) -> Self {
            Avx2(_mm256_loadu_pd(l.as_ptr()))
        }
        #[inline(always)]
        fn store(self, l: &mut Lane) {
            unsafe { _mm256_storeu_pd(l.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            unsafe { Avx2(_mm256_add_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            unsafe { Avx2(_mm256_sub_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            unsafe { Avx2(_mm256_mul_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn neg(self) -> Self {
            unsafe { Avx2(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0))) }
        }
        #[inline(always)]
        fn madd(self, b: Self, c: Self) -> Self {
            unsafe { Avx2(_mm256_fmadd_pd(self.0, b.0, c.0)) }
        }
    }
}
