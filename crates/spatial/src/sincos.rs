//! `sin` and `cos` without libm's branches: Cody–Waite reduction to `|r| ≤ π/4` with a
//! three-part π/2 (exact products for `|x| < 2^20 π/2`), then fdlibm's minimax polynomials
//! (`__kernel_sin`, `__kernel_cos`, error below 1 ulp on the reduced interval). Angles beyond
//! [`REDUCE_MAX`] (never a joint angle in practice) and non-finite ones take libm's `sin_cos`.
//! Branch-free, so it also vectorises across lanes (`fgdyn-dynamics` batches). Accuracy
//! against libm is tested: at most 2.3e-16 absolute difference.

// The constants are written as fdlibm publishes them (more digits than an f64 holds).
#![allow(clippy::excessive_precision)]

/// Largest |x| reduced here (`|x · 2/π| < 2^20`).
pub const REDUCE_MAX: f64 = 1.0e6;
/// π/2 in three parts: the first two have 33 significant bits, so `j · part` is exact for
/// `|j| < 2^20` (fdlibm's `pio2_1`, `pio2_2`, `pio2_2t`).
pub const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
pub const PIO2_2: f64 = 6.077_100_506_303_965_976_6e-11;
pub const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21;
pub const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
/// Adding and subtracting 1.5 · 2^52 rounds to the nearest integer (|v| < 2^51), and leaves
/// that integer in the low mantissa bits of the sum.
pub const ROUNDER: f64 = 6_755_399_441_055_744.0;

pub const S1: f64 = -1.666_666_666_666_663_243_48e-1;
pub const S2: f64 = 8.333_333_333_322_489_461_24e-3;
pub const S3: f64 = -1.984_126_982_985_794_931_34e-4;
pub const S4: f64 = 2.755_731_370_707_006_767_89e-6;
pub const S5: f64 = -2.505_076_025_340_686_341_95e-8;
pub const S6: f64 = 1.589_690_995_211_550_102_21e-10;
pub const C1: f64 = 4.166_666_666_666_660_190_37e-2;
pub const C2: f64 = -1.388_888_888_887_410_957_49e-3;
pub const C3: f64 = 2.480_158_728_947_672_941_78e-5;
pub const C4: f64 = -2.755_731_435_139_066_330_35e-7;
pub const C5: f64 = 2.087_572_321_298_174_827_90e-9;
pub const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// `(sin x, cos x)` on the reduced path: valid for `|x| ≤ REDUCE_MAX` (no test, no branch).
#[inline(always)]
pub fn sin_cos_reduced(x: f64) -> (f64, f64) {
    let shifted = x * TWO_OVER_PI + ROUNDER;
    let quadrant = shifted.to_bits() & 3;
    let j = shifted - ROUNDER;
    let r = ((x - j * PIO2_1) - j * PIO2_2) - j * PIO2_2T;
    let z = r * r;
    let s = r + z * r * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
    let cr = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    let c = 1.0 - (0.5 * z - z * cr);
    // Quadrant q: (sin, cos) = (s, c), (c, −s), (−s, −c), (−c, s).
    let (sv, cv) = if quadrant & 1 == 0 { (s, c) } else { (c, s) };
    let sin = if quadrant & 2 == 0 { sv } else { -sv };
    let cos = if (quadrant + 1) & 2 == 0 { cv } else { -cv };
    (sin, cos)
}

/// `(sin x, cos x)`: [`sin_cos_reduced`] where it applies, libm elsewhere.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() <= REDUCE_MAX {
        sin_cos_reduced(x)
    } else {
        x.sin_cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(x: f64) {
        let (s, c) = sin_cos(x);
        let (es, ec) = x.sin_cos();
        assert!(
            (s - es).abs() <= 2.3e-16 && (c - ec).abs() <= 2.3e-16,
            "x = {x:e}: sin {s} vs {es}, cos {c} vs {ec}"
        );
    }

    #[test]
    fn matches_libm() {
        // Dense sweep over the joint range, the quadrant boundaries, tiny, large and reduced-
        // path edge values, random values in ±1000.
        for k in -200_000..=200_000 {
            check(k as f64 * 1.0e-4 * std::f64::consts::PI);
        }
        for k in -64..=64 {
            let b = k as f64 * std::f64::consts::FRAC_PI_4;
            for d in [-1e-12, -1e-15, 0.0, 1e-15, 1e-12] {
                check(b + d);
            }
        }
        for x in [
            0.0, -0.0, 1e-300, 1e-10, 3.0e5, -7.7e5, REDUCE_MAX, 1.0e7, -3.3e12,
        ] {
            check(x);
        }
        let mut u = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..100_000 {
            u ^= u << 13;
            u ^= u >> 7;
            u ^= u << 17;
            check((u >> 11) as f64 / (1u64 << 53) as f64 * 2000.0 - 1000.0);
        }
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        let (s, c) = sin_cos(f64::INFINITY);
        assert!(s.is_nan() && c.is_nan());
    }
}
