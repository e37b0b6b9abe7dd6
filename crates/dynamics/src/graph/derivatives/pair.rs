//! Two right-hand-side columns side by side: the derivatives with respect to `q_j` (lane 0) and
//! `q̇_j` (lane 1) of one body's quantities, which the fill computes with the same linear maps
//! of the body ([`super::fill`]). Each operation works on both lanes at once (one 2-wide
//! instruction), and a 6-vector of pairs is exactly the two adjacent columns of a 6-row
//! right-hand-side block (`column(0, e)`, `column(1, e)`).

use fgdyn_spatial::{skew, OriginInertia, Pose, Twist, Vec3, Wrench};

/// One entry of the `q_j` and the `q̇_j` column ([`Pair::new`], [`Pair::lanes`]).
pub(super) use lane::Pair;
/// A 3-vector of pairs.
pub(super) type Pair3 = [Pair; 3];
/// A 6-vector (twist `[ω; v]` or wrench `[m; f]`) of pairs: rows of two adjacent columns.
pub(super) type Pair6 = [Pair; 6];

/// The pair on x86-64: one SSE2 register. Plain `[f64; 2]` arithmetic let the compiler split
/// the lanes into scalar operations and shuffles.
///
/// SAFETY (every `unsafe` block of `Pair` below): the intrinsics only require SSE2, which this
/// module is compiled for (`target_feature = "sse2"`, part of the x86-64 baseline); they take no
/// pointers. Those of [`Fused`] require FMA, stated at their blocks.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod lane {
    use std::arch::x86_64::*;

    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Pair(__m128d);

    impl Pair {
        /// Lane 0 `q`, lane 1 `qd`.
        #[inline(always)]
        pub(crate) fn new(q: f64, qd: f64) -> Pair {
            unsafe { Pair(_mm_set_pd(qd, q)) }
        }
        /// `[lane 0, lane 1]`.
        /// `c` in both lanes.
        #[inline(always)]
        pub(crate) fn splat(c: f64) -> Pair {
            unsafe { Pair(_mm_set1_pd(c)) }
        }
        #[inline(always)]
        pub(crate) fn lanes(self) -> [f64; 2] {
            unsafe {
                [
                    _mm_cvtsd_f64(self.0),
                    _mm_cvtsd_f64(_mm_unpackhi_pd(self.0, self.0)),
                ]
            }
        }
        /// `[lane 1, 0]`: lane 1 moved to lane 0, lane 1 zero (exactly, whatever lane 0 held).
        #[inline(always)]
        pub(crate) fn high_to_low(self) -> Pair {
            unsafe { Pair(_mm_unpackhi_pd(self.0, _mm_setzero_pd())) }
        }
        #[inline(always)]
        pub(crate) fn add(self, b: Pair) -> Pair {
            unsafe { Pair(_mm_add_pd(self.0, b.0)) }
        }
        #[inline(always)]
        pub(crate) fn sub(self, b: Pair) -> Pair {
            unsafe { Pair(_mm_sub_pd(self.0, b.0)) }
        }
        /// Lane by lane.
        #[inline(always)]
        pub(crate) fn mul(self, b: Pair) -> Pair {
            unsafe { Pair(_mm_mul_pd(self.0, b.0)) }
        }
    }

    /// The fused multiply-add of the pairs: a proof that the CPU has FMA (and AVX), made only
    /// by [`Fused::detect`] (the field is private), so that no safe code holds one otherwise.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Fused(());

    impl Fused {
        /// `Some` if the CPU has AVX and FMA.
        pub(crate) fn detect() -> Option<Fused> {
            (std::is_x86_feature_detected!("avx") && std::is_x86_feature_detected!("fma"))
                .then_some(Fused(()))
        }
    }

    // SAFETY (the three blocks): a `Fused` exists only if the CPU has FMA (`Fused::detect`);
    // the intrinsics take no pointers.
    impl super::Mac for Fused {
        #[inline(always)]
        fn mul_add(self, a: Pair, b: Pair, c: Pair) -> Pair {
            unsafe { Pair(_mm_fmadd_pd(a.0, b.0, c.0)) }
        }
        #[inline(always)]
        fn mul_sub(self, a: Pair, b: Pair, c: Pair) -> Pair {
            unsafe { Pair(_mm_fmsub_pd(a.0, b.0, c.0)) }
        }
        #[inline(always)]
        fn neg_mul_add(self, a: Pair, b: Pair, c: Pair) -> Pair {
            unsafe { Pair(_mm_fnmadd_pd(a.0, b.0, c.0)) }
        }
    }
}

/// The pair elsewhere: two lanes of an array.
#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
mod lane {
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Pair([f64; 2]);

    impl Pair {
        /// Lane 0 `q`, lane 1 `qd`.
        #[inline(always)]
        pub(crate) fn new(q: f64, qd: f64) -> Pair {
            Pair([q, qd])
        }
        /// `[lane 0, lane 1]`.
        /// `c` in both lanes.
        #[inline(always)]
        pub(crate) fn splat(c: f64) -> Pair {
            Pair([c, c])
        }
        #[inline(always)]
        pub(crate) fn lanes(self) -> [f64; 2] {
            self.0
        }
        /// `[lane 1, 0]`: lane 1 moved to lane 0, lane 1 zero (exactly, whatever lane 0 held).
        #[inline(always)]
        pub(crate) fn high_to_low(self) -> Pair {
            Pair([self.0[1], 0.0])
        }
        #[inline(always)]
        pub(crate) fn add(self, b: Pair) -> Pair {
            Pair([self.0[0] + b.0[0], self.0[1] + b.0[1]])
        }
        #[inline(always)]
        pub(crate) fn sub(self, b: Pair) -> Pair {
            Pair([self.0[0] - b.0[0], self.0[1] - b.0[1]])
        }
        /// Lane by lane.
        #[inline(always)]
        pub(crate) fn mul(self, b: Pair) -> Pair {
            Pair([self.0[0] * b.0[0], self.0[1] * b.0[1]])
        }
    }
}

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
pub(super) use lane::Fused;

/// How a product is added to a pair: rounded once ([`Fused`], the CPU's fused multiply-add) or
/// twice ([`Separate`], a product then a sum). The maps below take it as their first argument.
pub(super) trait Mac: Copy {
    /// `a b + c`.
    fn mul_add(self, a: Pair, b: Pair, c: Pair) -> Pair;
    /// `a b − c`.
    fn mul_sub(self, a: Pair, b: Pair, c: Pair) -> Pair;
    /// `c − a b`.
    fn neg_mul_add(self, a: Pair, b: Pair, c: Pair) -> Pair;
}

/// A product, then a sum (two roundings).
#[derive(Clone, Copy, Debug)]
pub(super) struct Separate;

impl Mac for Separate {
    #[inline(always)]
    fn mul_add(self, a: Pair, b: Pair, c: Pair) -> Pair {
        a.mul(b).add(c)
    }
    #[inline(always)]
    fn mul_sub(self, a: Pair, b: Pair, c: Pair) -> Pair {
        a.mul(b).sub(c)
    }
    #[inline(always)]
    fn neg_mul_add(self, a: Pair, b: Pair, c: Pair) -> Pair {
        c.sub(a.mul(b))
    }
}

/// `c a` for a constant `c` held in both lanes ([`Pair::splat`]).
#[inline(always)]
fn scale(c: Pair, a: Pair) -> Pair {
    c.mul(a)
}

/// A constant 3-vector, each entry in both lanes.
pub(super) type Splat3 = [Pair; 3];

/// `x` in both lanes of each entry.
#[inline(always)]
pub(super) fn splat3(x: &Vec3) -> Splat3 {
    [Pair::splat(x.x), Pair::splat(x.y), Pair::splat(x.z)]
}

/// A constant twist, each entry in both lanes (`S_i` of (5)).
#[inline(always)]
pub(super) fn splat6(x: &Twist) -> Pair6 {
    [
        Pair::splat(x[0]),
        Pair::splat(x[1]),
        Pair::splat(x[2]),
        Pair::splat(x[3]),
        Pair::splat(x[4]),
        Pair::splat(x[5]),
    ]
}

/// `T_{p,i} = (R, p)` with each entry in both lanes (built once per body and call, read by
/// every column pair of its ancestors): `rot` column-major as `Mat3`.
#[derive(Clone, Copy, Debug)]
pub(super) struct SplatPose {
    rot: [Pair; 9],
    trans: Splat3,
}

impl SplatPose {
    pub(super) fn new(t: &Pose) -> SplatPose {
        let r = t.rot.as_slice();
        SplatPose {
            rot: std::array::from_fn(|e| Pair::splat(r.get(e).copied().unwrap_or(0.0))),
            trans: splat3(&t.trans),
        }
    }
}

/// The pair of two 6-vectors: lane 0 from `a`, lane 1 from `b`.
#[inline(always)]
pub(super) fn pair6(a: &Twist, b: &Twist) -> Pair6 {
    // Written out: `std::array::from_fn` is not always inlined.
    [
        Pair::new(a[0], b[0]),
        Pair::new(a[1], b[1]),
        Pair::new(a[2], b[2]),
        Pair::new(a[3], b[3]),
        Pair::new(a[4], b[4]),
        Pair::new(a[5], b[5]),
    ]
}

/// `c × x` for a constant `c`.
#[inline(always)]
pub(super) fn cross<K: Mac>(k: K, c: &Splat3, x: &Pair3) -> Pair3 {
    let [cx, cy, cz] = *c;
    [
        k.mul_sub(cy, x[2], scale(cz, x[1])),
        k.mul_sub(cz, x[0], scale(cx, x[2])),
        k.mul_sub(cx, x[1], scale(cy, x[0])),
    ]
}

/// `y + c × x` for a constant `c`.
#[inline(always)]
pub(super) fn add_cross<K: Mac>(k: K, y: &Pair3, c: &Splat3, x: &Pair3) -> Pair3 {
    let [cx, cy, cz] = *c;
    [
        k.neg_mul_add(cz, x[1], k.mul_add(cy, x[2], y[0])),
        k.neg_mul_add(cx, x[2], k.mul_add(cz, x[0], y[1])),
        k.neg_mul_add(cy, x[0], k.mul_add(cx, x[1], y[2])),
    ]
}

/// `y − c × x` for a constant `c`.
#[inline(always)]
fn sub_cross<K: Mac>(k: K, y: &Pair3, c: &Splat3, x: &Pair3) -> Pair3 {
    let [cx, cy, cz] = *c;
    [
        k.mul_add(cz, x[1], k.neg_mul_add(cy, x[2], y[0])),
        k.mul_add(cx, x[2], k.neg_mul_add(cz, x[0], y[1])),
        k.mul_add(cy, x[0], k.neg_mul_add(cx, x[1], y[2])),
    ]
}

/// `Mᵀ x`.
#[inline(always)]
fn tr_mul<K: Mac>(k: K, m: &[Pair; 9], x: &Pair3) -> Pair3 {
    // Column `a` of `M` (column-major: `m[3a..3a + 3]`) dotted with `x`, written out (not
    // `std::array::from_fn`).
    let [m00, m10, m20, m01, m11, m21, m02, m12, m22] = *m;
    let col =
        |a0: Pair, a1: Pair, a2: Pair| k.mul_add(a2, x[2], k.mul_add(a1, x[1], scale(a0, x[0])));
    [col(m00, m10, m20), col(m01, m11, m21), col(m02, m12, m22)]
}

#[inline(always)]
fn split(x: &Pair6) -> (Pair3, Pair3) {
    ([x[0], x[1], x[2]], [x[3], x[4], x[5]])
}

#[inline(always)]
fn join(a: &Pair3, l: &Pair3) -> Pair6 {
    [a[0], a[1], a[2], l[0], l[1], l[2]]
}

/// `Ad(T_{i,p}) X = [Rᵀ ω; Rᵀ (v − p × ω)]` for `t = T_{p,i} = (R, p)` (twists, eq. 4).
#[inline(always)]
pub(super) fn inv_act<K: Mac>(k: K, t: &SplatPose, x: &Pair6) -> Pair6 {
    let (w, l) = split(x);
    let u = sub_cross(k, &l, &t.trans, &w);
    join(&tr_mul(k, &t.rot, &w), &tr_mul(k, &t.rot, &u))
}

/// `ad(X) S = −ad(S) X = [−s_ω × ω; −s_ω × v − s_v × ω]` for a constant twist `S`
/// (the `ad(∂V_i) S_i` term of (5)).
#[inline(always)]
pub(super) fn ad_of_pair_mul<K: Mac>(k: K, x: &Pair6, s: &Pair6) -> Pair6 {
    let (sw, sv) = ([s[0], s[1], s[2]], [s[3], s[4], s[5]]);
    let (w, l) = split(x);
    // −s_ω × ω = ω × s_ω, and −s_ω × v − s_v × ω = (v × s_ω) − s_v × ω.
    let a = cross(k, &w, &sw);
    let b = sub_cross(k, &cross(k, &l, &sw), &sv, &w);
    join(&a, &b)
}

/// A dense 6×6 map, row-major.
pub(super) type Map6 = [[f64; 6]; 6];
/// A dense 6×6 map, each entry in both lanes, column-major (`m[c][r]` = entry `(r, c)`), so
/// that `M X` accumulates column by column in six registers.
pub(super) type SplatMap6 = [[Pair; 6]; 6];

/// `m` (row-major) with each entry in both lanes, column-major.
#[inline(always)]
pub(super) fn splat_map(m: &Map6) -> SplatMap6 {
    std::array::from_fn(|c| std::array::from_fn(|r| Pair::splat(m[r][c])))
}

/// `M X = Σ_c M_{:,c} X_c`.
#[inline(always)]
pub(super) fn map_mul<K: Mac>(k: K, m: &SplatMap6, x: &Pair6) -> Pair6 {
    // Written out (no `std::array::from_fn`): six accumulators, one column at a time.
    let mut acc = [
        scale(m[0][0], x[0]),
        scale(m[0][1], x[0]),
        scale(m[0][2], x[0]),
        scale(m[0][3], x[0]),
        scale(m[0][4], x[0]),
        scale(m[0][5], x[0]),
    ];
    for (col, xc) in m.iter().zip(x).skip(1) {
        for (a, mc) in acc.iter_mut().zip(col) {
            *a = k.mul_add(*mc, *xc, *a);
        }
    }
    acc
}

/// The map `∂V ↦ ad(∂V)ᵀ G V + ad(V)ᵀ G ∂V` of the velocity terms of the derivative of (6),
/// for `G` and `V = [ω; v]` of one body and its momentum `G V = [μ; p]`: with
/// `ad(V)ᵀ = [−[ω] −[v]; 0 −[ω]]`, `G = [I_o [h]; −[h] m]` and `[a][b] = b aᵀ − (a·b) 1`,
///
/// `ad(∂V)ᵀ G V = [[μ] [p]; [p] 0] ∂V` and
/// `ad(V)ᵀ G = [−[ω] I_o + h vᵀ − (v·h) 1, −h ωᵀ + (ω·h) 1 − m [v]; h ωᵀ − (ω·h) 1, −m [ω]]`.
#[inline(always)]
pub(super) fn velocity_map(gi: &OriginInertia, v: &Twist, gv: &Wrench) -> Map6 {
    let (w, l) = (Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]));
    let (mu, p) = (
        Vec3::new(gv[0], gv[1], gv[2]),
        Vec3::new(gv[3], gv[4], gv[5]),
    );
    let (smu, sp, sw, sl) = (skew(&mu), skew(&p), skew(&w), skew(&l));
    let h = &gi.h;
    // [ω] I_o, column by column.
    let wio: [Vec3; 3] = std::array::from_fn(|c| w.cross(&gi.io.column(c).into_owned()));
    let (lh, wh) = (l.dot(h), w.dot(h));
    let mut m = [[0.0; 6]; 6];
    for r in 0..3 {
        for c in 0..3 {
            let hw = h[r] * w[c];
            m[r][c] = smu[(r, c)] - wio[c][r] + h[r] * l[c];
            m[r][c + 3] = sp[(r, c)] - hw - gi.mass * sl[(r, c)];
            m[r + 3][c] = sp[(r, c)] + hw;
            m[r + 3][c + 3] = -gi.mass * sw[(r, c)];
        }
        m[r][r] -= lh;
        m[r][r + 3] += wh;
        m[r + 3][r] -= wh;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use fgdyn_spatial::{ad_mul, ad_transpose_mul, Inertia, Mat3};

    fn twist(s: f64) -> Twist {
        Twist::from_fn(|r, _| (s * (r as f64 + 1.0)).sin())
    }

    #[test]
    fn pair_maps_match_the_structured_forms() {
        let gi = OriginInertia::from_inertia(&Inertia::new(
            2.5,
            Vec3::new(0.1, -0.2, 0.3),
            Mat3::new(0.3, 0.01, 0.02, 0.01, 0.4, 0.03, 0.02, 0.03, 0.5),
        ));
        let (v, x0, x1, s) = (twist(0.7), twist(1.3), twist(-0.4), twist(2.1));
        let gv = gi.mul_twist(&v);
        let t = Pose::from_xyz_rpy(Vec3::new(0.3, -0.1, 0.2), Vec3::new(0.4, -0.7, 1.1));
        let x = pair6(&x0, &x1);
        let m = splat_map(&velocity_map(&gi, &v, &gv));
        let want: [[Twist; 2]; 3] = [
            [t.inv_act_twist(&x0), t.inv_act_twist(&x1)],
            [ad_mul(&x0, &s), ad_mul(&x1, &s)],
            [x0, x1].map(|d| ad_transpose_mul(&d, &gv) + ad_transpose_mul(&v, &gi.mul_twist(&d))),
        ];
        fn apply<K: Mac>(k: K, t: &Pose, s: &Twist, m: &SplatMap6, x: &Pair6) -> [Pair6; 3] {
            [
                inv_act(k, &SplatPose::new(t), x),
                ad_of_pair_mul(k, x, &splat6(s)),
                map_mul(k, m, x),
            ]
        }
        let mut results = vec![apply(Separate, &t, &s, &m, &x)];
        #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
        if let Some(k) = Fused::detect() {
            results.push(apply(k, &t, &s, &m, &x));
        }
        // y + c × x and [lane 1, 0], lane by lane.
        let (c, y) = (Vec3::new(0.3, -1.2, 0.7), [x[3], x[4], x[5]]);
        let w = [x[0], x[1], x[2]];
        let lanes3 =
            |p: &Pair3, l: usize| Vec3::new(p[0].lanes()[l], p[1].lanes()[l], p[2].lanes()[l]);
        let mut crosses = vec![add_cross(Separate, &y, &splat3(&c), &w)];
        #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
        if let Some(k) = Fused::detect() {
            crosses.push(add_cross(k, &y, &splat3(&c), &w));
        }
        for got in &crosses {
            for lane in 0..2 {
                let want = lanes3(&y, lane) + c.cross(&lanes3(&w, lane));
                assert!(
                    (lanes3(got, lane) - want).amax() < 1e-12,
                    "add_cross lane {lane}"
                );
            }
        }
        for p in x {
            let [a, b] = p.lanes();
            assert_eq!(
                p.high_to_low().lanes(),
                [b, 0.0],
                "high_to_low of [{a}, {b}]"
            );
        }
        let checks = results
            .iter()
            .flat_map(|got| got.iter().copied().zip(want.iter().copied()));
        for (got, want) in checks {
            for (lane, want) in want.iter().enumerate() {
                for r in 0..6 {
                    let g = got[r].lanes()[lane];
                    let e = (g - want[r]).abs();
                    assert!(e < 1e-12, "lane {lane} row {r}: {g} vs {}", want[r]);
                }
            }
        }
    }
}
