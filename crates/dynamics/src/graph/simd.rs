//! The lane values of the fill: [`fgdyn_elim::simd`]'s [`Simd`] types, plus `sin`/`cos` on
//! them ([`SinCos`]): the portable one lane by lane with [`fgdyn_spatial::sincos`], the AVX2
//! one on the register (the same reduction and polynomials, with fused multiply-adds and the
//! quadrant logic as blends and sign flips).

#[cfg(target_arch = "x86_64")]
pub(crate) use fgdyn_elim::simd::Avx2;
pub(crate) use fgdyn_elim::simd::{Portable, Simd};
#[cfg(test)]
use fgdyn_elim::{Lane, LANES};

/// [`Simd`] with `(sin, cos)` per lane.
pub(crate) trait SinCos: Simd {
    fn sin_cos(self) -> (Self, Self);
}

impl SinCos for Portable {
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = super::sincos::sin_cos(self.0);
        (Portable(s), Portable(c))
    }
}

#[cfg(target_arch = "x86_64")]
impl SinCos for Avx2 {
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        use fgdyn_spatial::sincos::*;
        use std::arch::x86_64::*;
        unsafe {
            let x = self.raw();
            let set = _mm256_set1_pd;
            let shifted = _mm256_add_pd(_mm256_mul_pd(x, set(TWO_OVER_PI)), set(ROUNDER));
            let bits = _mm256_castpd_si256(shifted);
            let j = _mm256_sub_pd(shifted, set(ROUNDER));
            let r = _mm256_fnmadd_pd(j, set(PIO2_1), x);
            let r = _mm256_fnmadd_pd(j, set(PIO2_2), r);
            let r = _mm256_fnmadd_pd(j, set(PIO2_2T), r);
            let z = _mm256_mul_pd(r, r);
            let horner = |cs: [f64; 6]| {
                let mut acc = set(cs[5]);
                for &c in cs[..5].iter().rev() {
                    acc = _mm256_fmadd_pd(z, acc, set(c));
                }
                acc
            };
            let sp = horner([S1, S2, S3, S4, S5, S6]);
            let s = _mm256_fmadd_pd(_mm256_mul_pd(z, r), sp, r);
            let cr = _mm256_mul_pd(z, horner([C1, C2, C3, C4, C5, C6]));
            let c = _mm256_sub_pd(set(1.0), _mm256_fmsub_pd(set(0.5), z, _mm256_mul_pd(z, cr)));
            // Quadrant q = bits & 3: odd q swaps sin and cos; bit 1 of q (of q + 1)
            // flips the sign of sin (of cos).
            let one = _mm256_set1_epi64x(1);
            let two = _mm256_set1_epi64x(2);
            let odd = _mm256_castsi256_pd(_mm256_cmpeq_epi64(_mm256_and_si256(bits, one), one));
            let sv = _mm256_blendv_pd(s, c, odd);
            let cv = _mm256_blendv_pd(c, s, odd);
            let sin_sign = _mm256_slli_epi64::<62>(_mm256_and_si256(bits, two));
            let cos_sign =
                _mm256_slli_epi64::<62>(_mm256_and_si256(_mm256_add_epi64(bits, one), two));
            let mut sin = _mm256_xor_pd(sv, _mm256_castsi256_pd(sin_sign));
            let mut cos = _mm256_xor_pd(cv, _mm256_castsi256_pd(cos_sign));
            // Not finite or too large to reduce: libm, lane by lane.
            let abs = _mm256_andnot_pd(set(-0.0), x);
            let ok = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(abs, set(REDUCE_MAX)));
            if ok != 0b1111 {
                let mut xs = [0.0; 4];
                let (mut ss, mut cc) = ([0.0; 4], [0.0; 4]);
                _mm256_storeu_pd(xs.as_mut_ptr(), x);
                _mm256_storeu_pd(ss.as_mut_ptr(), sin);
                _mm256_storeu_pd(cc.as_mut_ptr(), cos);
                for l in 0..4 {
                    if ok & (1 << l) == 0 {
                        (ss[l], cc[l]) = xs[l].sin_cos();
                    }
                }
                sin = _mm256_loadu_pd(ss.as_ptr());
                cos = _mm256_loadu_pd(cc.as_ptr());
            }
            (Avx2::from_raw(sin), Avx2::from_raw(cos))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 form of sin/cos against libm (on CPUs that have AVX2 and FMA).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_sin_cos_matches_libm() {
        if !fgdyn_elim::simd::has_avx2_fma() {
            return;
        }
        #[target_feature(enable = "avx2,fma")]
        unsafe fn run(x: Lane) -> (Lane, Lane) {
            let (s, c) = Avx2::load(&x).sin_cos();
            let (mut so, mut co) = ([0.0; LANES], [0.0; LANES]);
            s.store(&mut so);
            c.store(&mut co);
            (so, co)
        }
        let mut xs: Vec<f64> = (-100_000..=100_000)
            .map(|k| k as f64 * 2.0e-4 * std::f64::consts::PI)
            .collect();
        for k in -64..=64 {
            let b = k as f64 * std::f64::consts::FRAC_PI_4;
            xs.extend([b - 1e-12, b - 1e-15, b, b + 1e-15, b + 1e-12]);
        }
        xs.extend([0.0, -0.0, 1e-300, 3.0e5, -7.7e5, 1.0e6, 1.0e7, -3.3e12]);
        while !xs.len().is_multiple_of(LANES) {
            xs.push(0.25);
        }
        for x in xs.chunks(LANES) {
            let x: Lane = x.try_into().unwrap();
            let (s, c) = unsafe { run(x) };
            for l in 0..LANES {
                let (es, ec) = x[l].sin_cos();
                assert!(
                    (s[l] - es).abs() <= 2.3e-16 && (c[l] - ec).abs() <= 2.3e-16,
                    "x = {:e}: sin {} vs {es}, cos {} vs {ec}",
                    x[l],
                    s[l],
                    c[l]
                );
            }
        }
        let (s, c) = unsafe { run([0.5, f64::NAN, 2.0e7, f64::NEG_INFINITY]) };
        assert!(s[1].is_nan() && c[1].is_nan() && s[3].is_nan() && c[3].is_nan());
        assert_eq!((s[2], c[2]), 2.0e7f64.sin_cos());
    }
}
