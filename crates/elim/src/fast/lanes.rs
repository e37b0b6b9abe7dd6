//! The compiled program of [`super::FastProgram`] run on [`LANES`] independent value sets at
//! once ("lanes", e.g. several states of one robot): every scalar of the value arena, the
//! program's arena and the solution becomes a `[f64; LANES]`, stored interleaved (scalar
//! location `l` of lane `j` is element `j` of entry `l`), so that every block operation works on
//! short vectors with the same control flow for all lanes.
//!
//! Lane arithmetic is the scalar executor's, operation for operation and in the same order, so
//! a lane that succeeds holds what [`Plan::solve_into`](crate::Plan::solve_into) would compute for its values, to
//! rounding (the AVX2 and AVX-512 copies fuse multiply-adds). Per-lane numerical trouble (an LU pivot
//! failing the relative test, a non-finite result) clears that lane's bit in the returned mask;
//! the caller then solves that value set with [`Plan::solve_into`](crate::Plan::solve_into), which falls back to QR and
//! names the variables.
//!
//! The kernels are written against [`crate::simd::Simd`] without per-lane branches: `[f64; 8]`
//! arrays in the portable copy; pairs of AVX2 registers, or one AVX-512 register, with fused
//! multiply-adds in the copies chosen at run time ([`crate::simd::level`]) on x86-64 CPUs that
//! have them (the default target is SSE2 only). The buffers are [`LaneBuf`]s, aligned to a
//! cache line.

use super::{FastProgram, MagTerm, Op, Shape, ARENA};
use crate::kernels::{lu_in_place, rank_ok, triangular_solve, Triangle, LU_PIVOT_TOL};
#[cfg(target_arch = "x86_64")]
use crate::simd::{Avx2, Avx512};
use crate::simd::{Lane, LaneBuf, Portable, Simd, LANES};

/// Buffers of [`Plan::solve_lanes`](crate::Plan::solve_lanes): the interleaved values (filled by the caller), the
/// program's arena, the interleaved solution and the scalar scratch of multi-dimensional LU
/// pivots. Made by [`Plan::new_lane_workspace`](crate::Plan::new_lane_workspace).
#[derive(Debug, Clone)]
pub struct LaneWorkspace {
    /// The id of the [`Plan`](crate::Plan) it was made for.
    pub(crate) plan_id: u64,
    pub(crate) values: LaneBuf,
    pub(crate) arena: LaneBuf,
    pub(crate) solution: LaneBuf,
    pub(crate) scratch: Vec<f64>,
}

impl LaneWorkspace {
    /// The interleaved values: entry `l` holds scalar value `l` (see
    /// [`crate::Graph::new_values`]) of every lane. Refill before each [`Plan::solve_lanes`](crate::Plan::solve_lanes).
    pub fn values_mut(&mut self) -> &mut [Lane] {
        &mut self.values
    }
    /// The interleaved values.
    pub fn values(&self) -> &[Lane] {
        &self.values
    }
    /// The interleaved solution of the last [`Plan::solve_lanes`](crate::Plan::solve_lanes) (entry `l`: scalar solution
    /// entry `l`, see [`crate::Graph::var_offset`], of every lane). Only lanes whose bit was set
    /// in the returned mask are meaningful.
    pub fn solution(&self) -> &[Lane] {
        &self.solution
    }
}

/// Scalar scratch of the multi-dimensional LU pivots of the lane program: `[A_x | blocks…]`
/// then the gains, for the largest such pivot.
pub(crate) fn lu_scratch_len(fast: &FastProgram) -> usize {
    fast.ops
        .iter()
        .map(|op| match *op {
            Op::Lu { d, ncols, .. } if d > 1 => {
                let (d, nb) = (d as usize, ncols as usize);
                d * (d + nb) + d * nb
            }
            _ => 0,
        })
        .max()
        .unwrap_or(0)
}

/// The lane program compiled for AVX-512F, its kernels on one AVX-512 register per lane value.
///
/// # Safety
/// The CPU must support AVX-512F, AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
pub(crate) unsafe fn run_avx512(fast: &FastProgram, ws: &mut LaneWorkspace) -> u32 {
    run::<Avx512>(fast, ws)
}

/// The lane program compiled for AVX2 + FMA, its kernels on pairs of AVX2 registers with fused
/// multiply-adds (results differ from the portable copy's in the last bits).
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn run_avx2(fast: &FastProgram, ws: &mut LaneWorkspace) -> u32 {
    run::<Avx2>(fast, ws)
}

pub(crate) fn run_portable(fast: &FastProgram, ws: &mut LaneWorkspace) -> u32 {
    // SAFETY: `Portable` runs on any CPU.
    unsafe { run::<Portable>(fast, ws) }
}

const ALL: u32 = (1 << LANES) - 1;

/// Lane-wise `mask` of `ok`.
#[inline(always)]
fn mask_of(ok: &[bool; LANES]) -> u32 {
    ok.iter()
        .enumerate()
        .fold(0, |m, (j, &b)| m | (u32::from(b) << j))
}

/// The lane program on lane values `M`.
///
/// # Safety
/// The CPU must support `M` (AVX2 and FMA for [`Avx2`], also AVX-512F for [`Avx512`]).
#[inline(always)]
unsafe fn run<M: Simd>(fast: &FastProgram, ws: &mut LaneWorkspace) -> u32 {
    let mut good = ALL;
    let val = ws.values.as_ptr();
    let ar = ws.arena.as_mut_ptr();
    // SAFETY: as in `FastProgram::run`: every location was computed at plan time inside the
    // values (`values_len` entries, checked by the caller) or inside the arena (`arena_len`
    // entries, checked by the caller); outputs are arena blocks that never overlap the inputs
    // of the same op (fresh slots, or the op's own accumulator read element by element before
    // it is written).
    // Branch-free: the top bit of a location picks the base.
    let bases = [val, ar as *const Lane];
    let p =
        // SAFETY: plan-time lane locations in bounds (checked by `solve_lanes`); CPU has `M`.
        |l: u32| -> *const Lane { unsafe { bases[(l >> 31) as usize].add((l & !ARENA) as usize) } };
    // SAFETY: plan-time lane locations in bounds (checked by `solve_lanes`); CPU has `M`.
    let pm = |l: u32| -> *mut Lane { unsafe { ar.add((l & !ARENA) as usize) } };
    for op in &fast.ops {
        match *op {
            Op::Gemm(op) => {
                let (a, b, c_old, c) = op.operands(p, pm);
                let dims = (op.m, op.k, op.n);
                // SAFETY: plan-time lane locations in bounds (checked by `solve_lanes`); CPU has `M`.
                unsafe { gemm::<M>(op.shape, dims, op.alpha, a, b, c_old, c) }
            }
            Op::Axpy(op) => unsafe {
                // SAFETY: plan-time lane locations in bounds (checked by `solve_lanes`); CPU has `M`.
                let (b, o, c) = op.operands(p, pm);
                let (len, al) = (op.len, M::splat(op.alpha));
                if o.is_null() {
                    for i in 0..len as usize {
                        M::load(&*b.add(i)).mul(al).store(&mut *c.add(i));
                    }
                } else {
                    for i in 0..len as usize {
                        M::load(&*b.add(i))
                            .madd(al, M::load(&*o.add(i)))
                            .store(&mut *c.add(i));
                    }
                }
            },
            Op::Lu {
                d,
                ncols,
                a,
                cols,
                g,
                mags,
            } => {
                let cols = &fast.lu_cols[cols.0 as usize..cols.1 as usize];
                let terms = &fast.mag_terms[mags.0 as usize..mags.0 as usize + mags.1 as usize];
                // SAFETY: plan-time lane locations in bounds (checked by `solve_lanes`).
                let mag = unsafe { lane_magnitude(terms, &p) };
                if d == 1 {
                    // Scalar pivots, the test of `FastProgram::run` per lane.
                    unsafe {
                        // SAFETY: plan-time lane locations in bounds (checked by `solve_lanes`); CPU has `M`.
                        let piv = *p(a);
                        let mut scale: Lane = std::array::from_fn(|j| piv[j].abs());
                        for &(loc, nc) in &cols[..cols.len() - 1] {
                            let s = p(loc);
                            for i in 0..nc as usize {
                                let si = *s.add(i);
                                for j in 0..LANES {
                                    let v = si[j].abs();
                                    if v > scale[j] {
                                        scale[j] = v;
                                    }
                                }
                            }
                        }
                        let ok: [bool; LANES] = std::array::from_fn(|j| {
                            rank_ok(piv[j].abs(), mag[j])
                                && !(scale[j] == 0.0 || piv[j].abs() <= LU_PIVOT_TOL * scale[j])
                        });
                        good &= mask_of(&ok);
                        let inv: Lane = std::array::from_fn(|j| 1.0 / piv[j]);
                        let gp = pm(g);
                        let mut o = 0;
                        for &(loc, nc) in cols {
                            let s = p(loc);
                            for i in 0..nc as usize {
                                let si = *s.add(i);
                                *gp.add(o + i) = std::array::from_fn(|j| si[j] * inv[j]);
                            }
                            o += nc as usize;
                        }
                    }
                    continue;
                }
                // d > 1: partial pivoting differs per lane; each lane through the scalar
                // kernels in the scalar scratch ([A_x | blocks…], then G behind it).
                let (d, nb) = (d as usize, ncols as usize);
                let gs = d * (d + nb);
                let s = &mut ws.scratch[..gs + d * nb];
                for (j, &mag_j) in mag.iter().enumerate() {
                    if good & (1 << j) == 0 {
                        continue;
                    }
                    unsafe {
                        // SAFETY: plan-time lane locations in bounds (checked by `solve_lanes`); CPU has `M`.
                        let ax = p(a);
                        for (i, si) in s[..d * d].iter_mut().enumerate() {
                            *si = (*ax.add(i))[j];
                        }
                        let mut o = d * d;
                        for &(loc, nc) in cols {
                            let src = p(loc);
                            for i in 0..d * nc as usize {
                                s[o + i] = (*src.add(i))[j];
                            }
                            o += d * nc as usize;
                        }
                    }
                    if !lu_in_place(s, 0, d, d, d + nb, LU_PIVOT_TOL) {
                        good &= !(1 << j);
                        continue;
                    }
                    let min_pivot = (0..d).fold(f64::INFINITY, |m, i| m.min(s[i + i * d].abs()));
                    if !rank_ok(min_pivot, mag_j) {
                        good &= !(1 << j);
                        continue;
                    }
                    triangular_solve(Triangle::Upper, s, 0, d, 0, 0, d, d, nb, gs, d, 0);
                    let gp = pm(g);
                    for (i, gi) in s[gs..].iter().enumerate() {
                        // SAFETY: plan-time lane locations in bounds (checked by `solve_lanes`); CPU has `M`.
                        unsafe { (*gp.add(i))[j] = *gi };
                    }
                }
            }
        }
    }
    // Back-substitution in reverse elimination order.
    let sol = ws.solution.as_mut_ptr();
    for b in fast.back.iter().rev() {
        let terms = &fast.terms[b.terms.clone()];
        // SAFETY: as for the forward ops.
        unsafe {
            let (c, x) = (p(b.c), sol.add(b.x as usize));
            match b.d {
                6 => back_fixed::<6, M>(c, terms, &p, sol, b.sign, x),
                1 => back_fixed::<1, M>(c, terms, &p, sol, b.sign, x),
                d => {
                    let d = d as usize;
                    let mut xbuf = [[0.0f64; LANES]; 6];
                    let xs = &mut xbuf[..d];
                    for (i, xi) in xs.iter_mut().enumerate() {
                        *xi = *c.add(i);
                    }
                    for &(kl, po, pd) in terms {
                        gemv_sub::<M>(d, pd as usize, p(kl), sol.add(po as usize), xs.as_mut_ptr());
                    }
                    let sign = M::splat(b.sign);
                    for (i, xi) in xs.iter().enumerate() {
                        M::load(xi).mul(sign).store(&mut *x.add(i));
                    }
                }
            }
        }
    }
    good & crate::simd::finite_mask::<M>(ws.solution.iter())
}

/// Per lane, the largest absolute value of `len` entries from `x` (NaNs skipped: caught by
/// the final finiteness test).
///
/// # Safety
/// `x` valid for `len` reads.
#[inline(always)]
unsafe fn lane_amax(x: *const Lane, len: usize) -> Lane {
    let mut m = [0.0f64; LANES];
    for i in 0..len {
        let v = *x.add(i);
        for j in 0..LANES {
            let a = v[j].abs();
            if a > m[j] {
                m[j] = a;
            }
        }
    }
    m
}

/// [`super::magnitude`] per lane: the largest term of a pivot block's magnitude.
///
/// # Safety
/// The terms' locations are valid under `p` (plan time, checked by `solve_lanes`).
#[inline(always)]
unsafe fn lane_magnitude(terms: &[MagTerm], p: &impl Fn(u32) -> *const Lane) -> Lane {
    // A length 0 counts as 1 (its location is not addressed).
    let f = |l: u32, len: u16| {
        if len == 0 {
            [1.0; LANES]
        } else {
            lane_amax(p(l), len as usize)
        }
    };
    let mut mag = [0.0f64; LANES];
    for t in terms {
        let (am, bm) = (f(t.a, t.a_len), f(t.b, t.b_len));
        for ((mj, a), b) in mag.iter_mut().zip(am).zip(bm) {
            let m = t.scale * a * b;
            if m > *mj {
                *mj = m;
            }
        }
    }
    mag
}

/// `C = C_old + α A B` on lanes, column-major, `C_old` may be null (zero).
///
/// # Safety
/// The CPU supports `M` (a value of it exists only then), and every pointer is valid for the
/// block it names, column-major, of the sizes its shape or arguments give (A m×k, B k×n, C and
/// C_old m×n, K d×n, s n, x d), as the plan laid them out (lengths checked on entry to the
/// executor); outputs overlap no input (C_old may be C: each entry is read before it is written).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn gemm<M: Simd>(
    shape: Shape,
    (m, k, n): (u8, u8, u8),
    alpha: f64,
    a: *const Lane,
    b: *const Lane,
    c_old: *const Lane,
    c: *mut Lane,
) {
    match shape {
        Shape::S666 => gemm_fixed::<6, 6, 6, M>(alpha, a, b, c_old, c),
        Shape::S661 => gemm_fixed::<6, 6, 1, M>(alpha, a, b, c_old, c),
        Shape::S166 => gemm_fixed::<1, 6, 6, M>(alpha, a, b, c_old, c),
        Shape::S161 => gemm_fixed::<1, 6, 1, M>(alpha, a, b, c_old, c),
        Shape::S616 => gemm_fixed::<6, 1, 6, M>(alpha, a, b, c_old, c),
        Shape::S611 => gemm_fixed::<6, 1, 1, M>(alpha, a, b, c_old, c),
        Shape::S116 => gemm_fixed::<1, 1, 6, M>(alpha, a, b, c_old, c),
        Shape::S111 => gemm_fixed::<1, 1, 1, M>(alpha, a, b, c_old, c),
        // The lanes run tree problems (blocks of 6 and 1): other shapes take the generic loop.
        _ => {
            let (m, k, n) = (m as usize, k as usize, n as usize);
            for jc in 0..n {
                for i in 0..m {
                    let mut s = [0.0f64; LANES];
                    for t in 0..k {
                        let (ai, bi) = (*a.add(i + t * m), *b.add(t + jc * k));
                        let mut acc = M::load(&s);
                        acc = M::load(&ai).madd(M::load(&bi), acc);
                        acc.store(&mut s);
                    }
                    let o = if c_old.is_null() {
                        [0.0; LANES]
                    } else {
                        *c_old.add(i + jc * m)
                    };
                    M::load(&s)
                        .madd(M::splat(alpha), M::load(&o))
                        .store(&mut *c.add(i + jc * m));
                }
            }
        }
    }
}

/// # Safety
/// The CPU supports `V` (a value of it exists only then), and every pointer is valid for the
/// block it names, column-major, of the sizes its shape or arguments give (A m×k, B k×n, C and
/// C_old m×n, K d×n, s n, x d), as the plan laid them out (lengths checked on entry to the
/// executor); outputs overlap no input (C_old may be C: each entry is read before it is written).
#[inline(always)]
#[allow(clippy::needless_range_loop)] // index loops read like the math and unroll fully
unsafe fn gemm_fixed<const M: usize, const K: usize, const N: usize, V: Simd>(
    alpha: f64,
    a: *const Lane,
    b: *const Lane,
    c_old: *const Lane,
    c: *mut Lane,
) {
    let a = &*(a as *const [[Lane; M]; K]);
    let b = &*(b as *const [[Lane; K]; N]);
    let al = V::splat(alpha);
    for jc in 0..N {
        // Start from the first product (not 0.0 + …), accumulate in registers.
        let b0 = V::load(&b[jc][0]);
        let mut acc = [b0; M];
        for i in 0..M {
            acc[i] = V::load(&a[0][i]).mul(b0);
        }
        for t in 1..K {
            let bv = V::load(&b[jc][t]);
            for i in 0..M {
                acc[i] = V::load(&a[t][i]).madd(bv, acc[i]);
            }
        }
        let cj = c.add(jc * M);
        if c_old.is_null() {
            for (i, v) in acc.iter().enumerate() {
                v.mul(al).store(&mut *cj.add(i));
            }
        } else {
            let oj = c_old.add(jc * M);
            for (i, v) in acc.iter().enumerate() {
                v.madd(al, V::load(&*oj.add(i))).store(&mut *cj.add(i));
            }
        }
    }
}

/// One conditional of dimension `D` on lanes: `x = σ (c − Σ K_v s_v)`, accumulated in
/// registers (a variable-length copy became a `memcpy` call per conditional).
///
/// # Safety
/// The CPU supports `V` (a value of it exists only then), and every pointer is valid for the
/// block it names, column-major, of the sizes its shape or arguments give (A m×k, B k×n, C and
/// C_old m×n, K d×n, s n, x d), as the plan laid them out (lengths checked on entry to the
/// executor); outputs overlap no input (C_old may be C: each entry is read before it is written).
#[inline(always)]
unsafe fn back_fixed<const D: usize, V: Simd>(
    c: *const Lane,
    terms: &[(u32, u32, u16)],
    p: &impl Fn(u32) -> *const Lane,
    sol: *mut Lane,
    sign: f64,
    x: *mut Lane,
) {
    let c = &*(c as *const [Lane; D]);
    let mut acc = [V::load(&c[0]); D];
    for i in 1..D {
        acc[i] = V::load(&c[i]);
    }
    for &(kl, po, pd) in terms {
        let k = p(kl);
        let s = sol.add(po as usize);
        for t in 0..pd as usize {
            let st = V::load(&*s.add(t));
            for (i, a) in acc.iter_mut().enumerate() {
                *a = V::load(&*k.add(i + t * D)).nmadd(st, *a);
            }
        }
    }
    let sg = V::splat(sign);
    for (i, a) in acc.iter().enumerate() {
        a.mul(sg).store(&mut *x.add(i));
    }
}

/// `x −= K s` on lanes with K: d × n column-major.
///
/// # Safety
/// The CPU supports `M` (a value of it exists only then), and every pointer is valid for the
/// block it names, column-major, of the sizes its shape or arguments give (A m×k, B k×n, C and
/// C_old m×n, K d×n, s n, x d), as the plan laid them out (lengths checked on entry to the
/// executor); outputs overlap no input (C_old may be C: each entry is read before it is written).
#[inline(always)]
unsafe fn gemv_sub<M: Simd>(d: usize, n: usize, kmat: *const Lane, s: *const Lane, x: *mut Lane) {
    match (d, n) {
        (6, 6) => gemv_fixed::<6, 6, M>(kmat, s, x),
        (6, 1) => gemv_fixed::<6, 1, M>(kmat, s, x),
        (1, 6) => gemv_fixed::<1, 6, M>(kmat, s, x),
        (1, 1) => gemv_fixed::<1, 1, M>(kmat, s, x),
        _ => {
            for jc in 0..n {
                let sj = *s.add(jc);
                for i in 0..d {
                    let (xi, ki) = (&mut *x.add(i), *kmat.add(i + jc * d));
                    M::load(&ki).nmadd(M::load(&sj), M::load(xi)).store(xi);
                }
            }
        }
    }
}

/// # Safety
/// The CPU supports `V` (a value of it exists only then), and every pointer is valid for the
/// block it names, column-major, of the sizes its shape or arguments give (A m×k, B k×n, C and
/// C_old m×n, K d×n, s n, x d), as the plan laid them out (lengths checked on entry to the
/// executor); outputs overlap no input (C_old may be C: each entry is read before it is written).
#[inline(always)]
#[allow(clippy::needless_range_loop)]
unsafe fn gemv_fixed<const D: usize, const N: usize, V: Simd>(
    kmat: *const Lane,
    s: *const Lane,
    x: *mut Lane,
) {
    let k = &*(kmat as *const [[Lane; D]; N]);
    let s = &*(s as *const [Lane; N]);
    let x = &mut *(x as *mut [Lane; D]);
    let s0 = V::load(&s[0]);
    let mut acc = [s0; D];
    for i in 0..D {
        acc[i] = V::load(&k[0][i]).mul(s0);
    }
    for (col, sj) in k.iter().zip(s).skip(1) {
        let sv = V::load(sj);
        for (a, kij) in acc.iter_mut().zip(col) {
            *a = V::load(kij).madd(sv, *a);
        }
    }
    for (xi, a) in x.iter_mut().zip(&acc) {
        V::load(xi).sub(*a).store(xi);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ordering, BlockKind, FactorKind, Graph, OrderingMethod};

    /// A chain x_0 – x_1 – … of dims 6 and 1: factor k has dim(x_k) rows, a block on x_k (dense:
    /// an LU pivot, scalar or 6×6) and one on x_{k−1}; factors 2 and 3 have identity blocks on
    /// x_2 (a substitution and, in the other, an Axpy).
    fn chain() -> (Graph, Vec<crate::FactorId>) {
        let mut g = Graph::new();
        let dims = [6, 1, 6, 6, 1, 1, 6, 1];
        let vars: Vec<_> = dims
            .iter()
            .enumerate()
            .map(|(k, &d)| g.add_variable(format!("x{k}"), d))
            .collect();
        let mut factors = Vec::new();
        for (k, &d) in dims.iter().enumerate() {
            let own = if k == 2 {
                BlockKind::Identity
            } else {
                BlockKind::Dense
            };
            let mut blocks = vec![(vars[k], own)];
            if k > 0 {
                let prev = if k == 3 {
                    BlockKind::Identity
                } else {
                    BlockKind::Dense
                };
                blocks.push((vars[k - 1], prev));
            }
            factors.push(g.add_factor(FactorKind::Hard, d, &blocks).unwrap());
        }
        (g, factors)
    }

    fn fill(g: &Graph, factors: &[crate::FactorId], seed: u64) -> Vec<f64> {
        let mut x = seed;
        let mut v = g.new_values();
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for (k, &f) in factors.iter().enumerate() {
            let rows = g.rhs_range(f).len();
            if k != 2 {
                for (i, e) in v[g.block_range(f, 0)].iter_mut().enumerate() {
                    // Diagonally dominant pivots.
                    *e = next() + if i % (rows + 1) == 0 { 4.0 } else { 0.0 };
                }
            }
            if k > 0 && k != 3 {
                for e in &mut v[g.block_range(f, 1)] {
                    *e = next();
                }
            }
            for e in &mut v[g.rhs_range(f)] {
                *e = next();
            }
        }
        v
    }

    #[test]
    fn lanes_equal_scalar_solves_and_flag_singular_lanes() {
        let (g, factors) = chain();
        let plan = crate::Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
        assert!(plan.is_compiled());
        let fast = plan.fast.as_ref().unwrap();
        assert!(fast.ops.iter().any(|op| matches!(op, Op::Lu { d: 6, .. })));
        assert!(fast.ops.iter().any(|op| matches!(op, Op::Lu { d: 1, .. })));
        assert!(fast.ops.iter().any(|op| matches!(op, Op::Axpy(_))));
        let mut sets: Vec<Vec<f64>> = (0..LANES as u64).map(|s| fill(&g, &factors, s)).collect();
        let singular = |v: &mut Vec<f64>, f: crate::FactorId| {
            for e in &mut v[g.block_range(f, 0)] {
                *e = 0.0;
            }
        };
        // Lane 1: singular 6×6 pivot; lane 2: zero scalar pivot.
        singular(&mut sets[1], factors[3]);
        singular(&mut sets[2], factors[1]);
        let mut ws = plan.new_lane_workspace().unwrap();
        for (l, v) in ws.values_mut().iter_mut().enumerate() {
            *v = std::array::from_fn(|j| sets[j][l]);
        }
        // Every copy the CPU can run: the dispatched one, the portable one, and on x86-64
        // the AVX2 and AVX-512 ones (the dispatcher picks only one of them).
        let mut copies: Vec<(&str, LaneWorkspace, u32)> = Vec::new();
        let mut dispatched = ws.clone();
        let mask = plan.solve_lanes(&mut dispatched).unwrap();
        copies.push(("dispatched", dispatched, mask));
        let mut portable = ws.clone();
        let mask = run_portable(fast, &mut portable);
        copies.push(("portable", portable, mask));
        #[cfg(target_arch = "x86_64")]
        {
            use crate::simd::{cpu_level, Level};
            if cpu_level() >= Level::Avx2 {
                let mut w = ws.clone();
                // SAFETY: the CPU has AVX2 and FMA.
                let mask = unsafe { run_avx2(fast, &mut w) };
                copies.push(("avx2", w, mask));
            }
            if cpu_level() >= Level::Avx512 {
                let mut w = ws.clone();
                // SAFETY: the CPU has AVX-512F, AVX2 and FMA.
                let mask = unsafe { run_avx512(fast, &mut w) };
                copies.push(("avx512", w, mask));
            }
        }
        let good = ALL & !0b110;
        for (what, _, mask) in &copies {
            assert_eq!(*mask, good, "{what}");
        }
        for j in (0..LANES).filter(|j| good & (1 << j) != 0) {
            let expected = plan.solve(&sets[j]).unwrap();
            for (l, e) in expected.iter().enumerate() {
                // Fused multiply-adds or not: equal to rounding.
                for (what, w, _) in &copies {
                    let got = w.solution()[l][j];
                    assert!(
                        (got - e).abs() <= 1e-13 * e.abs().max(1.0),
                        "{what} lane {j}, entry {l}: {got} vs {e}"
                    );
                }
            }
        }
    }

    /// The scalar executor's portable and AVX2 + FMA copies agree to rounding (the AVX2 one
    /// runs in every other test on machines that have it).
    #[test]
    fn portable_scalar_executor_equals_the_dispatched_one() {
        let (g, factors) = chain();
        let plan = crate::Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
        let fast = plan.fast.as_ref().unwrap();
        for seed in 0..4 {
            let values = fill(&g, &factors, seed);
            let expected = plan.solve(&values).unwrap();
            let mut arena = vec![0.0; fast.arena_len];
            let mut solution = vec![0.0; expected.len()];
            let mut soft = 0.0;
            assert!(
                fast.run_impl::<super::super::Portable>(super::super::RunIo {
                    values: &values,
                    arena: &mut arena,
                    solution: &mut solution,
                    consistency_tol: 1e-9,
                    soft_residual_sq: &mut soft,
                })
            );
            for (l, (got, e)) in solution.iter().zip(&expected).enumerate() {
                assert!(
                    (got - e).abs() <= 1e-13 * e.abs().max(1.0),
                    "seed {seed}, entry {l}: portable {got}, dispatched {e}"
                );
            }
        }
    }
}
