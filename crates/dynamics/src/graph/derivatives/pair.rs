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
/// SAFETY (every `unsafe` block below): the intrinsics only require SSE2, which this module is
/// compiled for (`target_feature = "sse2"`, part of the x86-64 baseline); they take no pointers.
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
        #[inline(always)]
        pub(crate) fn neg(self) -> Pair {
            unsafe { Pair(_mm_sub_pd(_mm_setzero_pd(), self.0)) }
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
        #[inline(always)]
        pub(crate) fn neg(self) -> Pair {
            Pair([-self.0[0], -self.0[1]])
        }
    }
}

#[inline(always)]
fn add(a: Pair, b: Pair) -> Pair {
    a.add(b)
}
#[inline(always)]
fn sub(a: Pair, b: Pair) -> Pair {
    a.sub(b)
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
fn splat3(x: &Vec3) -> Splat3 {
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
fn cross(c: &Splat3, x: &Pair3) -> Pair3 {
    let [cx, cy, cz] = *c;
    [
        sub(scale(cy, x[2]), scale(cz, x[1])),
        sub(scale(cz, x[0]), scale(cx, x[2])),
        sub(scale(cx, x[1]), scale(cy, x[0])),
    ]
}

/// `Mᵀ x`.
#[inline(always)]
fn tr_mul(m: &[Pair; 9], x: &Pair3) -> Pair3 {
    // Column `a` of `M` (column-major: `m[3a..3a + 3]`) dotted with `x`, written out (not
    // `std::array::from_fn`).
    let [m00, m10, m20, m01, m11, m21, m02, m12, m22] = *m;
    let col =
        |a0: Pair, a1: Pair, a2: Pair| add(add(scale(a0, x[0]), scale(a1, x[1])), scale(a2, x[2]));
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
pub(super) fn inv_act(t: &SplatPose, x: &Pair6) -> Pair6 {
    let (w, l) = split(x);
    let pw = cross(&t.trans, &w);
    let u = [sub(l[0], pw[0]), sub(l[1], pw[1]), sub(l[2], pw[2])];
    join(&tr_mul(&t.rot, &w), &tr_mul(&t.rot, &u))
}

/// `ad(X) S = −ad(S) X = [−s_ω × ω; −s_ω × v − s_v × ω]` for a constant twist `S`
/// (the `ad(∂V_i) S_i` term of (5)).
#[inline(always)]
pub(super) fn ad_of_pair_mul(x: &Pair6, s: &Pair6) -> Pair6 {
    let (sw, sv) = ([s[0], s[1], s[2]], [s[3], s[4], s[5]]);
    let (w, l) = split(x);
    let a = cross(&sw, &w);
    let b = cross(&sw, &l);
    let c = cross(&sv, &w);
    [
        a[0].neg(),
        a[1].neg(),
        a[2].neg(),
        add(b[0], c[0]).neg(),
        add(b[1], c[1]).neg(),
        add(b[2], c[2]).neg(),
    ]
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
pub(super) fn map_mul(m: &SplatMap6, x: &Pair6) -> Pair6 {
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
            *a = add(*a, scale(*mc, *xc));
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
        let checks: [(Pair6, [Twist; 2]); 3] = [
            (
                inv_act(&SplatPose::new(&t), &x),
                [t.inv_act_twist(&x0), t.inv_act_twist(&x1)],
            ),
            (
                ad_of_pair_mul(&x, &splat6(&s)),
                [ad_mul(&x0, &s), ad_mul(&x1, &s)],
            ),
            (
                map_mul(&m, &x),
                [x0, x1]
                    .map(|d| ad_transpose_mul(&d, &gv) + ad_transpose_mul(&v, &gi.mul_twist(&d))),
            ),
        ];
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
