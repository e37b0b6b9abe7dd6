//! Two or four right-hand-side columns side by side: the derivatives with respect to `q_j`
//! (lane 0) and `q̇_j` (lane 1) of one body's quantities, and in the four-lane form
//! ([`super::quad`]) those of a second joint in lanes 2 and 3, which the fill computes with
//! the same linear maps of the body ([`super::fill`]). Each operation works on all lanes at
//! once (one 2- or 4-wide instruction), and a 6-vector of lanes is exactly the adjacent columns
//! of a 6-row right-hand-side block (`column(0, e)`, `column(1, e)`, …).
//!
//! The maps below are generic over the lane type `L` ([`Lane`]) and take their per-body
//! constants from memory ([`Mem4`], each constant in all four lanes), loaded by the kernel `K`
//! ([`Mac`]), so that one stored copy serves the two- and the four-lane visits.

use fgdyn_spatial::{skew, OriginInertia, Pose, Twist, Vec3, Wrench};

/// One entry of the `q_j` and the `q̇_j` column ([`Pair::new`], [`Pair::lanes`]).
pub(super) use lane::Pair;

/// Four f64 lanes in memory, 32-byte aligned (so that a 2- or 4-wide aligned load of its first
/// lanes is valid): a per-body constant in all four lanes ([`Mem4::splat`]), or a stored
/// four-lane value.
#[repr(C, align(32))]
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Mem4(pub(super) [f64; 4]);

impl Mem4 {
    /// `c` in all four lanes.
    #[inline(always)]
    pub(super) fn splat(c: f64) -> Mem4 {
        Mem4([c; 4])
    }
}

/// The arithmetic of a register of lanes (each operation lane by lane). Values of a lane type
/// are made by a kernel ([`Mac::load`]), never out of nothing, so that a four-lane AVX value
/// exists only where the CPU has AVX ([`super::quad`]).
pub(super) trait Lane: Copy {
    /// The number of lanes (columns).
    const WIDTH: usize;
    fn add(self, b: Self) -> Self;
    fn sub(self, b: Self) -> Self;
    fn mul(self, b: Self) -> Self;
    /// Lanes `[1, 0, 3, 0]` of `[0, 1, 2, 3]` (each pair's `q̇` lane moved to its `q` lane, the
    /// `q̇` lane zero, exactly).
    fn high_to_low(self) -> Self;
}

/// The pair on x86-64: one SSE2 register. Plain `[f64; 2]` arithmetic let the compiler split
/// the lanes into scalar operations and shuffles.
///
/// SAFETY (every `unsafe` block of `Pair` below): the intrinsics only require SSE2, which this
/// module is compiled for (`target_feature = "sse2"`, part of the x86-64 baseline); those that
/// take a pointer state why it is valid. Those of [`Fused`] require FMA, stated at their blocks.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod lane {
    use super::Mem4;
    use std::arch::x86_64::*;

    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Pair(pub(crate) __m128d);

    impl Pair {
        /// Lane 0 `q`, lane 1 `qd`.
        #[inline(always)]
        pub(crate) fn new(q: f64, qd: f64) -> Pair {
            unsafe { Pair(_mm_set_pd(qd, q)) }
        }
        /// `c` in both lanes.
        #[inline(always)]
        pub(crate) fn splat(c: f64) -> Pair {
            unsafe { Pair(_mm_set1_pd(c)) }
        }
        /// `[lane 0, lane 1]`.
        #[inline(always)]
        pub(crate) fn lanes(self) -> [f64; 2] {
            unsafe {
                [
                    _mm_cvtsd_f64(self.0),
                    _mm_cvtsd_f64(_mm_unpackhi_pd(self.0, self.0)),
                ]
            }
        }
        /// Lanes 0 and 1 of `m`.
        #[inline(always)]
        pub(crate) fn load(m: &Mem4) -> Pair {
            // SAFETY: `m` is 32-byte aligned and 4 f64 long (`Mem4`): its first two lanes are
            // a valid aligned 16-byte read.
            unsafe { Pair(_mm_load_pd(m.0.as_ptr())) }
        }
        /// Lanes 2 and 3 of `m`.
        #[inline(always)]
        pub(crate) fn load_hi(m: &Mem4) -> Pair {
            // SAFETY: lanes 2 and 3 of `m` start 16 bytes into a 32-byte aligned, 4 f64 long
            // array: a valid aligned 16-byte read.
            unsafe { Pair(_mm_load_pd(m.0.as_ptr().add(2))) }
        }
        /// Adds the lanes to `p[0]`, `p[1]`.
        ///
        /// # Safety
        /// `p` and `p + 1` must be valid for reads and writes (no alignment needed).
        #[inline(always)]
        pub(crate) unsafe fn add_to(self, p: *mut f64) {
            let sum = _mm_add_pd(_mm_loadu_pd(p), self.0);
            _mm_storeu_pd(p, sum);
        }
        /// Writes the lanes to `p[0]`, `p[1]`.
        ///
        /// # Safety
        /// `p` and `p + 1` must be valid for writes (no alignment needed).
        #[inline(always)]
        pub(crate) unsafe fn store_to(self, p: *mut f64) {
            _mm_storeu_pd(p, self.0);
        }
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
        #[inline(always)]
        pub(crate) fn mul(self, b: Pair) -> Pair {
            unsafe { Pair(_mm_mul_pd(self.0, b.0)) }
        }
    }

    /// The fused multiply-add of the lanes: a proof that the CPU has FMA and AVX, made only by
    /// [`Fused::detect`] (the field is private), so that no safe code holds one otherwise.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Fused(());

    impl Fused {
        /// `Some` if the CPU has AVX2 and FMA and the level of `fgdyn_elim::simd::level` allows
        /// them (`FGDYN_SIMD=portable` runs the portable fill).
        pub(crate) fn detect() -> Option<Fused> {
            (fgdyn_elim::simd::has_avx2_fma()
                && std::is_x86_feature_detected!("avx")
                && std::is_x86_feature_detected!("fma"))
            .then_some(Fused(()))
        }
    }

    // SAFETY (the three blocks): a `Fused` exists only if the CPU has FMA (`Fused::detect`);
    // the intrinsics take no pointers.
    impl super::Mac<Pair> for Fused {
        #[inline(always)]
        fn load(self, m: &Mem4) -> Pair {
            Pair::load(m)
        }
        #[inline(always)]
        unsafe fn add_to(self, p: *mut f64, x: Pair) {
            // SAFETY: the caller's (p, p + 1 valid).
            unsafe { x.add_to(p) }
        }
        #[inline(always)]
        unsafe fn store_to(self, p: *mut f64, x: Pair) {
            // SAFETY: the caller's (p, p + 1 valid).
            unsafe { x.store_to(p) }
        }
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
    use super::Mem4;

    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Pair([f64; 2]);

    impl Pair {
        /// Lane 0 `q`, lane 1 `qd`.
        #[inline(always)]
        pub(crate) fn new(q: f64, qd: f64) -> Pair {
            Pair([q, qd])
        }
        /// `c` in both lanes.
        #[inline(always)]
        pub(crate) fn splat(c: f64) -> Pair {
            Pair([c, c])
        }
        /// `[lane 0, lane 1]`.
        #[inline(always)]
        pub(crate) fn lanes(self) -> [f64; 2] {
            self.0
        }
        /// Lanes 0 and 1 of `m`.
        #[inline(always)]
        pub(crate) fn load(m: &Mem4) -> Pair {
            Pair([m.0[0], m.0[1]])
        }
        /// Lanes 2 and 3 of `m`.
        #[inline(always)]
        pub(crate) fn load_hi(m: &Mem4) -> Pair {
            Pair([m.0[2], m.0[3]])
        }
        /// Adds the lanes to `p[0]`, `p[1]`.
        ///
        /// # Safety
        /// `p` and `p + 1` must be valid for reads and writes.
        #[inline(always)]
        pub(crate) unsafe fn add_to(self, p: *mut f64) {
            unsafe {
                *p += self.0[0];
                *p.add(1) += self.0[1];
            }
        }
        /// Writes the lanes to `p[0]`, `p[1]`.
        ///
        /// # Safety
        /// `p` and `p + 1` must be valid for writes.
        #[inline(always)]
        pub(crate) unsafe fn store_to(self, p: *mut f64) {
            unsafe {
                *p = self.0[0];
                *p.add(1) = self.0[1];
            }
        }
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
        #[inline(always)]
        pub(crate) fn mul(self, b: Pair) -> Pair {
            Pair([self.0[0] * b.0[0], self.0[1] * b.0[1]])
        }
    }
}

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
pub(super) use lane::Fused;

impl Lane for Pair {
    const WIDTH: usize = 2;
    #[inline(always)]
    fn add(self, b: Pair) -> Pair {
        Pair::add(self, b)
    }
    #[inline(always)]
    fn sub(self, b: Pair) -> Pair {
        Pair::sub(self, b)
    }
    #[inline(always)]
    fn mul(self, b: Pair) -> Pair {
        Pair::mul(self, b)
    }
    #[inline(always)]
    fn high_to_low(self) -> Pair {
        Pair::high_to_low(self)
    }
}

/// A kernel on lanes `L`: how values are loaded from memory and added into a right-hand side,
/// and how a product is added to them: rounded once ([`Fused`], the CPU's fused multiply-add)
/// or twice ([`Separate`], a product then a sum). The maps below take it as their first
/// argument.
pub(super) trait Mac<L: Lane>: Copy {
    /// The first `L::WIDTH` lanes of `m`.
    fn load(self, m: &Mem4) -> L;
    /// Adds lane `e` of `x` to `p[e]`, `e < L::WIDTH`.
    ///
    /// # Safety
    /// `p .. p + L::WIDTH` must be valid for reads and writes (no alignment needed).
    unsafe fn add_to(self, p: *mut f64, x: L);
    /// Writes lane `e` of `x` to `p[e]`, `e < L::WIDTH`.
    ///
    /// # Safety
    /// `p .. p + L::WIDTH` must be valid for writes (no alignment needed).
    unsafe fn store_to(self, p: *mut f64, x: L);
    /// `a b + c`.
    fn mul_add(self, a: L, b: L, c: L) -> L;
    /// `a b − c`.
    fn mul_sub(self, a: L, b: L, c: L) -> L;
    /// `c − a b`.
    fn neg_mul_add(self, a: L, b: L, c: L) -> L;
}

/// Lanes that need no CPU feature beyond the compile target's: their own loads and writes
/// (the [`Separate`] kernel's).
pub(super) trait Plain: Lane {
    fn load(m: &Mem4) -> Self;
    /// # Safety
    /// As [`Mac::add_to`].
    unsafe fn add_to(self, p: *mut f64);
    /// # Safety
    /// As [`Mac::store_to`].
    unsafe fn store_to(self, p: *mut f64);
}

impl Plain for Pair {
    #[inline(always)]
    fn load(m: &Mem4) -> Pair {
        Pair::load(m)
    }
    #[inline(always)]
    unsafe fn add_to(self, p: *mut f64) {
        // SAFETY: the caller's (p, p + 1 valid).
        unsafe { Pair::add_to(self, p) }
    }
    #[inline(always)]
    unsafe fn store_to(self, p: *mut f64) {
        // SAFETY: the caller's (p, p + 1 valid).
        unsafe { Pair::store_to(self, p) }
    }
}

/// A product, then a sum (two roundings).
#[derive(Clone, Copy, Debug)]
pub(super) struct Separate;

impl<L: Plain> Mac<L> for Separate {
    #[inline(always)]
    fn load(self, m: &Mem4) -> L {
        L::load(m)
    }
    #[inline(always)]
    unsafe fn add_to(self, p: *mut f64, x: L) {
        // SAFETY: the caller's (p .. p + WIDTH valid).
        unsafe { x.add_to(p) }
    }
    #[inline(always)]
    unsafe fn store_to(self, p: *mut f64, x: L) {
        // SAFETY: the caller's (p .. p + WIDTH valid).
        unsafe { x.store_to(p) }
    }
    #[inline(always)]
    fn mul_add(self, a: L, b: L, c: L) -> L {
        a.mul(b).add(c)
    }
    #[inline(always)]
    fn mul_sub(self, a: L, b: L, c: L) -> L {
        a.mul(b).sub(c)
    }
    #[inline(always)]
    fn neg_mul_add(self, a: L, b: L, c: L) -> L {
        c.sub(a.mul(b))
    }
}

/// A 3-vector of lanes.
pub(super) type Lanes3<L> = [L; 3];
/// A 6-vector (twist `[ω; v]` or wrench `[m; f]`) of lanes: rows of adjacent columns.
pub(super) type Lanes6<L> = [L; 6];
/// A 6-vector of pairs.
pub(super) type Pair6 = Lanes6<Pair>;

/// A constant 3-vector, each entry in all lanes.
pub(super) type Splat3 = [Mem4; 3];
/// A constant 6-vector, each entry in all lanes (`S_i` of (5)).
pub(super) type Splat6 = [Mem4; 6];

/// `x` in all lanes of each entry.
#[inline(always)]
pub(super) fn splat3(x: &Vec3) -> Splat3 {
    [Mem4::splat(x.x), Mem4::splat(x.y), Mem4::splat(x.z)]
}

/// `x` in all lanes of each entry.
#[inline(always)]
pub(super) fn splat6(x: &Twist) -> Splat6 {
    [
        Mem4::splat(x[0]),
        Mem4::splat(x[1]),
        Mem4::splat(x[2]),
        Mem4::splat(x[3]),
        Mem4::splat(x[4]),
        Mem4::splat(x[5]),
    ]
}

/// The constant 3-vector `c` in lanes `L`.
#[inline(always)]
pub(super) fn load3<L: Lane, K: Mac<L>>(k: K, c: &Splat3) -> Lanes3<L> {
    [k.load(&c[0]), k.load(&c[1]), k.load(&c[2])]
}

/// `T_{p,i} = (R, p)` with each entry in all lanes (built once per body and call, read by
/// every column pair of its ancestors): `rot` column-major as `Mat3`.
#[derive(Clone, Copy, Debug)]
pub(super) struct SplatPose {
    rot: [Mem4; 9],
    trans: Splat3,
}

impl SplatPose {
    pub(super) fn new(t: &Pose) -> SplatPose {
        let r = t.rot.as_slice();
        SplatPose {
            rot: std::array::from_fn(|e| Mem4::splat(r.get(e).copied().unwrap_or(0.0))),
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

/// `c × x`.
#[inline(always)]
pub(super) fn cross<L: Lane, K: Mac<L>>(k: K, c: &Lanes3<L>, x: &Lanes3<L>) -> Lanes3<L> {
    let [cx, cy, cz] = *c;
    [
        k.mul_sub(cy, x[2], cz.mul(x[1])),
        k.mul_sub(cz, x[0], cx.mul(x[2])),
        k.mul_sub(cx, x[1], cy.mul(x[0])),
    ]
}

/// `y + c × x`.
#[inline(always)]
pub(super) fn add_cross<L: Lane, K: Mac<L>>(
    k: K,
    y: &Lanes3<L>,
    c: &Lanes3<L>,
    x: &Lanes3<L>,
) -> Lanes3<L> {
    let [cx, cy, cz] = *c;
    [
        k.neg_mul_add(cz, x[1], k.mul_add(cy, x[2], y[0])),
        k.neg_mul_add(cx, x[2], k.mul_add(cz, x[0], y[1])),
        k.neg_mul_add(cy, x[0], k.mul_add(cx, x[1], y[2])),
    ]
}

/// `y − c × x`.
#[inline(always)]
fn sub_cross<L: Lane, K: Mac<L>>(k: K, y: &Lanes3<L>, c: &Lanes3<L>, x: &Lanes3<L>) -> Lanes3<L> {
    let [cx, cy, cz] = *c;
    [
        k.mul_add(cz, x[1], k.neg_mul_add(cy, x[2], y[0])),
        k.mul_add(cx, x[2], k.neg_mul_add(cz, x[0], y[1])),
        k.mul_add(cy, x[0], k.neg_mul_add(cx, x[1], y[2])),
    ]
}

/// `Mᵀ x` for a constant `M`.
#[inline(always)]
fn tr_mul<L: Lane, K: Mac<L>>(k: K, m: &[Mem4; 9], x: &Lanes3<L>) -> Lanes3<L> {
    // Column `a` of `M` (column-major: `m[3a..3a + 3]`) dotted with `x`, written out (not
    // `std::array::from_fn`).
    let [m00, m10, m20, m01, m11, m21, m02, m12, m22] = m;
    let col = |a0: &Mem4, a1: &Mem4, a2: &Mem4| {
        let first = k.load(a0).mul(x[0]);
        k.mul_add(k.load(a2), x[2], k.mul_add(k.load(a1), x[1], first))
    };
    [col(m00, m10, m20), col(m01, m11, m21), col(m02, m12, m22)]
}

#[inline(always)]
fn split<L: Lane>(x: &Lanes6<L>) -> (Lanes3<L>, Lanes3<L>) {
    ([x[0], x[1], x[2]], [x[3], x[4], x[5]])
}

#[inline(always)]
fn join<L: Lane>(a: &Lanes3<L>, l: &Lanes3<L>) -> Lanes6<L> {
    [a[0], a[1], a[2], l[0], l[1], l[2]]
}

/// `Ad(T_{i,p}) X = [Rᵀ ω; Rᵀ (v − p × ω)]` for `t = T_{p,i} = (R, p)` (twists, eq. 4).
#[inline(always)]
pub(super) fn inv_act<L: Lane, K: Mac<L>>(k: K, t: &SplatPose, x: &Lanes6<L>) -> Lanes6<L> {
    let (w, l) = split(x);
    let u = sub_cross(k, &l, &load3(k, &t.trans), &w);
    join(&tr_mul(k, &t.rot, &w), &tr_mul(k, &t.rot, &u))
}

/// `ad(X) S = −ad(S) X = [−s_ω × ω; −s_ω × v − s_v × ω]` for a constant twist `S`
/// (the `ad(∂V_i) S_i` term of (5)).
#[inline(always)]
pub(super) fn ad_of_lanes_mul<L: Lane, K: Mac<L>>(k: K, x: &Lanes6<L>, s: &Splat6) -> Lanes6<L> {
    let sw = [k.load(&s[0]), k.load(&s[1]), k.load(&s[2])];
    let sv = [k.load(&s[3]), k.load(&s[4]), k.load(&s[5])];
    let (w, l) = split(x);
    // −s_ω × ω = ω × s_ω, and −s_ω × v − s_v × ω = (v × s_ω) − s_v × ω.
    let a = cross(k, &w, &sw);
    let b = sub_cross(k, &cross(k, &l, &sw), &sv, &w);
    join(&a, &b)
}

/// A dense 6×6 map, row-major.
pub(super) type Map6 = [[f64; 6]; 6];
/// A dense 6×6 map, each entry in all lanes, column-major (`m[c][r]` = entry `(r, c)`), so
/// that `M X` accumulates column by column in six registers.
pub(super) type SplatMap6 = [[Mem4; 6]; 6];

/// `m` (row-major) with each entry in all lanes, column-major.
#[inline(always)]
pub(super) fn splat_map(m: &Map6) -> SplatMap6 {
    std::array::from_fn(|c| std::array::from_fn(|r| Mem4::splat(m[r][c])))
}

/// `M X = Σ_c M_{:,c} X_c`.
#[inline(always)]
pub(super) fn map_mul<L: Lane, K: Mac<L>>(k: K, m: &SplatMap6, x: &Lanes6<L>) -> Lanes6<L> {
    // Written out (no `std::array::from_fn`): six accumulators, one column at a time.
    let c0 = &m[0];
    let mut acc = [
        k.load(&c0[0]).mul(x[0]),
        k.load(&c0[1]).mul(x[0]),
        k.load(&c0[2]).mul(x[0]),
        k.load(&c0[3]).mul(x[0]),
        k.load(&c0[4]).mul(x[0]),
        k.load(&c0[5]).mul(x[0]),
    ];
    for (col, xc) in m.iter().zip(x).skip(1) {
        for (a, mc) in acc.iter_mut().zip(col) {
            *a = k.mul_add(k.load(mc), *xc, *a);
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
    use super::super::quad::Wide;
    use super::*;
    use fgdyn_spatial::{ad_mul, ad_transpose_mul, Inertia, Mat3};

    fn twist(s: f64) -> Twist {
        Twist::from_fn(|r, _| (s * (r as f64 + 1.0)).sin())
    }

    /// The maps of one kernel on two and on four lanes (lanes 2, 3 from `x2`, `x3`), lane by
    /// lane against the structured forms.
    fn check_kernel<K: Wide>(k: K, name: &str)
    where
        K::Quad: std::fmt::Debug,
    {
        let gi = OriginInertia::from_inertia(&Inertia::new(
            2.5,
            Vec3::new(0.1, -0.2, 0.3),
            Mat3::new(0.3, 0.01, 0.02, 0.01, 0.4, 0.03, 0.02, 0.03, 0.5),
        ));
        let (v, s) = (twist(0.7), twist(2.1));
        let xs = [twist(1.3), twist(-0.4), twist(0.9), twist(-1.7)];
        let gv = gi.mul_twist(&v);
        let t = Pose::from_xyz_rpy(Vec3::new(0.3, -0.1, 0.2), Vec3::new(0.4, -0.7, 1.1));
        let (pose, s6, m) = (
            SplatPose::new(&t),
            splat6(&s),
            splat_map(&velocity_map(&gi, &v, &gv)),
        );
        // Per lane: Ad(T_{i,p}) x, ad(x) S, the velocity terms, c × x_ω + x_v, x_ω[1] in the
        // q lanes (lanes 0 and 2), zero in the q̇ lanes.
        let c = Vec3::new(0.3, -1.2, 0.7);
        let want = |e: usize| {
            let x = &xs[e];
            let (w, l) = (Vec3::new(x[0], x[1], x[2]), Vec3::new(x[3], x[4], x[5]));
            let h2l = if e.is_multiple_of(2) {
                xs[e + 1][1]
            } else {
                0.0
            };
            (
                [
                    t.inv_act_twist(x),
                    ad_mul(x, &s),
                    ad_transpose_mul(x, &gv) + ad_transpose_mul(&v, &gi.mul_twist(x)),
                ],
                l + c.cross(&w),
                h2l,
            )
        };
        let pair_x = [pair6(&xs[0], &xs[1]), pair6(&xs[2], &xs[3])];
        let quad_x: Lanes6<K::Quad> = std::array::from_fn(|r| k.join(pair_x[0][r], pair_x[1][r]));
        fn apply<L: Lane, K: Mac<L>>(
            k: K,
            pose: &SplatPose,
            s6: &Splat6,
            m: &SplatMap6,
            c: &Vec3,
            x: &Lanes6<L>,
        ) -> ([Lanes6<L>; 3], Lanes3<L>, L) {
            let (w, l) = ([x[0], x[1], x[2]], [x[3], x[4], x[5]]);
            (
                [
                    inv_act(k, pose, x),
                    ad_of_lanes_mul(k, x, s6),
                    map_mul(k, m, x),
                ],
                add_cross(k, &l, &load3(k, &splat3(c)), &w),
                x[1].high_to_low(),
            )
        }
        // Every result as lanes, through the kernel's own stores: the quad's, the pairs' via
        // `join` of two.
        let mut lanes: Vec<[[f64; 4]; 22]> = Vec::new();
        let flat = |six: &[Lanes6<K::Quad>; 3], three: &Lanes3<K::Quad>, h: K::Quad| {
            let mut out = [[0.0; 4]; 22];
            let all = six.iter().flatten().chain(three.iter()).chain([&h]);
            for (o, x) in out.iter_mut().zip(all) {
                let mut m = Mem4::splat(0.0);
                k.store(&mut m, *x);
                *o = m.0;
            }
            out
        };
        let (q6, q3, qh) = apply::<K::Quad, K>(k, &pose, &s6, &m, &c, &quad_x);
        lanes.push(flat(&q6, &q3, qh));
        let (lo, hi) = (
            apply::<Pair, K>(k, &pose, &s6, &m, &c, &pair_x[0]),
            apply::<Pair, K>(k, &pose, &s6, &m, &c, &pair_x[1]),
        );
        let j6: [Lanes6<K::Quad>; 3] =
            std::array::from_fn(|a| std::array::from_fn(|r| k.join(lo.0[a][r], hi.0[a][r])));
        let j3: Lanes3<K::Quad> = std::array::from_fn(|r| k.join(lo.1[r], hi.1[r]));
        lanes.push(flat(&j6, &j3, k.join(lo.2, hi.2)));
        for (form, got) in ["four lanes", "two pairs"].iter().zip(&lanes) {
            for (e, &h) in got[21].iter().enumerate() {
                let (maps, cr, h2l) = want(e);
                let wants = maps
                    .iter()
                    .flat_map(|t| t.iter().copied())
                    .chain(cr.iter().copied());
                for (row, w) in wants.enumerate() {
                    let g = got[row][e];
                    assert!((g - w).abs() < 1e-12, "{name}, {form}: row {row} lane {e}");
                }
                assert_eq!(h, h2l, "{name}, {form}: high_to_low lane {e}");
            }
        }
    }

    #[test]
    fn lane_maps_match_the_structured_forms() {
        check_kernel(Separate, "separate");
        #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
        if let Some(k) = Fused::detect() {
            check_kernel(k, "fused");
        }
    }

    #[test]
    fn adds_land_on_their_columns() {
        fn add<L: Lane, K: Mac<L>>(k: K, row: &mut [f64; 6], c: usize, x: &Mem4) {
            // SAFETY: c + L::WIDTH ≤ 6 for every call below.
            assert!(c + L::WIDTH <= row.len());
            unsafe { k.add_to(row.as_mut_ptr().add(c), k.load(x)) };
        }
        let x = Mem4([1.0, 2.0, 3.0, 4.0]);
        let mut row = [10.0; 6];
        add::<Pair, _>(Separate, &mut row, 1, &x);
        add::<super::super::quad::PairPair, _>(Separate, &mut row, 2, &x);
        assert_eq!(row, [10.0, 11.0, 13.0, 12.0, 13.0, 14.0]);
        #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
        if let Some(k) = Fused::detect() {
            let mut row = [10.0; 6];
            add::<Pair, _>(k, &mut row, 1, &x);
            add::<<Fused as Wide>::Quad, _>(k, &mut row, 2, &x);
            assert_eq!(row, [10.0, 11.0, 13.0, 12.0, 13.0, 14.0]);
        }
    }
}
