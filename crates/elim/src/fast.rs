//! The compiled executor of a [`crate::Plan`] whose every step is a substitution or a
//! dense-LU pivot (the common case for dynamics graphs): the plan's steps lowered once (by
//! `plan/lower.rs`) to a flat list of fixed-size block operations. This module knows the
//! program only, not plans: `plan` imports it, never the reverse.
//!
//! Differences from the general executor in `solve.rs`, all decided at plan time:
//! * **block storage, copy on write**: every block keeps its location (in the caller's value
//!   arena, or in our arena once it has been updated); a substituted factor shares the blocks it
//!   does not change with its source — nothing is copied, and a conditional read from a
//!   substitution pivot is just a reference to the pivot's blocks with a sign;
//! * **typed kernels** (`fast/blocks.rs`, AVX2 + FMA copies in `fast/avx2.rs`):
//!   `C = C_old + α A B` monomorphised for the block shapes of the graph (6, 3 and 1 in
//!   dynamics: bodies, point contacts, joints), dense-LU steps of dimension 3 and 6 on
//!   fixed-size arrays, identity blocks as scaled additions;
//! * the first value of a new block is written, not accumulated onto zeros.
//!
//! Numerical trouble (an ill-conditioned LU pivot, a non-finite result) hands the solve to
//! the general executor, which falls back to QR and names the variables.

use crate::kernels::{lu_in_place, triangular_solve, Triangle};
use crate::kernels::{rank_ok, LU_PIVOT_TOL};
use blocks::{back_fixed, gemm, lu_fixed, sub_terms, Avx2, GemmArgs, Kernels, Portable};

mod blocks;

/// A block location: in the caller's values (`off`) or in our arena (`off | ARENA`).
pub(crate) type Loc = u32;
pub(crate) const ARENA: u32 = 1 << 31;
pub(crate) const NONE: u32 = u32::MAX;

/// The block shape (m, k, n) of a product, decided at plan time so that the executor
/// dispatches on one byte (a jump table), not on three comparisons: every m, k, n in {6, 3, 1}
/// (bodies' 6-vectors, point contacts' 3-vectors, joints' scalars) has a fixed-size kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Shape {
    S666,
    S663,
    S661,
    S636,
    S633,
    S631,
    S616,
    S613,
    S611,
    S366,
    S363,
    S361,
    S336,
    S333,
    S331,
    S316,
    S313,
    S311,
    S166,
    S163,
    S161,
    S136,
    S133,
    S131,
    S116,
    S113,
    S111,
    /// Any other (m, k, n): the generic loop.
    Other,
}

impl Shape {
    pub(crate) fn of(m: usize, k: usize, n: usize) -> Shape {
        match (m, k, n) {
            (6, 6, 6) => Shape::S666,
            (6, 6, 3) => Shape::S663,
            (6, 6, 1) => Shape::S661,
            (6, 3, 6) => Shape::S636,
            (6, 3, 3) => Shape::S633,
            (6, 3, 1) => Shape::S631,
            (6, 1, 6) => Shape::S616,
            (6, 1, 3) => Shape::S613,
            (6, 1, 1) => Shape::S611,
            (3, 6, 6) => Shape::S366,
            (3, 6, 3) => Shape::S363,
            (3, 6, 1) => Shape::S361,
            (3, 3, 6) => Shape::S336,
            (3, 3, 3) => Shape::S333,
            (3, 3, 1) => Shape::S331,
            (3, 1, 6) => Shape::S316,
            (3, 1, 3) => Shape::S313,
            (3, 1, 1) => Shape::S311,
            (1, 6, 6) => Shape::S166,
            (1, 6, 3) => Shape::S163,
            (1, 6, 1) => Shape::S161,
            (1, 3, 6) => Shape::S136,
            (1, 3, 3) => Shape::S133,
            (1, 3, 1) => Shape::S131,
            (1, 1, 6) => Shape::S116,
            (1, 1, 3) => Shape::S113,
            (1, 1, 1) => Shape::S111,
            _ => Shape::Other,
        }
    }
}

/// `c_new = c_old + α A B` (A: m×k, B: k×n, column-major; `c_old` [`NONE`]: zero).
#[derive(Debug, Clone, Copy)]
pub(crate) struct GemmOp {
    pub(crate) shape: Shape,
    pub(crate) m: u8,
    pub(crate) k: u8,
    pub(crate) n: u8,
    pub(crate) alpha: f64,
    pub(crate) a: Loc,
    pub(crate) b: Loc,
    pub(crate) c_old: Loc,
    pub(crate) c_new: Loc,
}

impl GemmOp {
    /// The operand pointers `(A, B, C_old, C_new)` of an executor that finds inputs by `p`
    /// and outputs by `pm` (`T`: `f64`, or a lane group); `C_old` null where it is [`NONE`].
    #[inline(always)]
    pub(crate) fn operands<T>(
        &self,
        p: impl Fn(Loc) -> *const T,
        pm: impl Fn(Loc) -> *mut T,
    ) -> (*const T, *const T, *const T, *mut T) {
        (
            p(self.a),
            p(self.b),
            or_null(self.c_old, &p),
            pm(self.c_new),
        )
    }
}

/// `c_new = c_old + α B` (A is ±identity; `len` entries; `c_old` [`NONE`]: zero).
#[derive(Debug, Clone, Copy)]
pub(crate) struct AxpyOp {
    pub(crate) len: u16,
    pub(crate) alpha: f64,
    pub(crate) b: Loc,
    pub(crate) c_old: Loc,
    pub(crate) c_new: Loc,
}

impl AxpyOp {
    /// The operand pointers `(B, C_old, C_new)`, as [`GemmOp::operands`].
    #[inline(always)]
    pub(crate) fn operands<T>(
        &self,
        p: impl Fn(Loc) -> *const T,
        pm: impl Fn(Loc) -> *mut T,
    ) -> (*const T, *const T, *mut T) {
        (p(self.b), or_null(self.c_old, &p), pm(self.c_new))
    }
}

/// The input at `loc` by `p`, or null where `loc` is [`NONE`] (no `C_old`: zero).
#[inline(always)]
fn or_null<T>(loc: Loc, p: impl Fn(Loc) -> *const T) -> *const T {
    if loc == NONE {
        std::ptr::null()
    } else {
        p(loc)
    }
}

#[derive(Debug, Clone)]
pub(crate) enum Op {
    /// `c_new = c_old + α A B` ([`GemmOp`]).
    Gemm(GemmOp),
    /// `c_new = c_old + α B` ([`AxpyOp`]).
    Axpy(AxpyOp),
    /// Gains `G = A_x⁻¹ [blocks…]` of a dense-LU pivot into the arena at `g`, after the rank
    /// test of `A_x` against its magnitude, the largest of the terms
    /// `mag_terms[mags.0 .. mags.0 + mags.1]` ([`MagTerm`]).
    Lu {
        d: u16,
        ncols: u16,
        a: Loc,
        /// `lu_cols[cols.0 .. cols.1]`.
        cols: (u32, u32),
        g: Loc,
        mags: (u32, u16),
    },
}

/// One term of the magnitude of a pivot block (see [`crate::RANK_TOL`]):
/// `scale · max|A| · max|B|` over the `a_len` entries at `a` and the `b_len` at `b` (a length
/// 0 counts as 1: a `±I` block, or no factor). The magnitude of a block is the largest term of
/// its history: its largest original entry (`B` absent), and one `|σ| max|A_Tx| max|G|` per
/// update `C − σ A_Tx G` it received. They are evaluated when the rank test reads them (the
/// dense-LU pivot of the block): every `A_Tx` and gain `G` is final once written (the factor
/// `A_Tx` belonged to and the pivot are consumed by their step; no later op writes their
/// locations), so the values are those of eager bookkeeping, bit for bit, and blocks no rank
/// test reads cost nothing.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MagTerm {
    pub(crate) scale: f64,
    pub(crate) a: Loc,
    pub(crate) b: Loc,
    pub(crate) a_len: u16,
    pub(crate) b_len: u16,
}

/// A block's magnitude history at plan time: a persistent list of terms (shared tails).
#[derive(Clone, Default)]
pub(crate) struct History(pub(crate) Option<std::rc::Rc<(MagTerm, History)>>);

impl History {
    pub(crate) fn with(&self, term: MagTerm) -> History {
        History(Some(std::rc::Rc::new((term, self.clone()))))
    }
}

/// Where the replay reads the blocks of `A` that the last solve computed, per step: in the
/// general executor's arena (plain offsets) or, after the compiled executor, in its storage
/// (the caller's values, copied to the front of the general arena, or its own arena: offsets
/// with the [`ARENA`] bit), as `plan/lower.rs` knows them. Every block read is final once its
/// step has run (its factor and the pivot are consumed), so the storage at the end of a solve
/// holds all of them.
#[derive(Debug, Clone, Default)]
pub(crate) struct ReplayLocs {
    /// Per step: the dense-LU pivot's block on the frontal (column-major, leading dimension
    /// the pivot's rows); unused for a substitution pivot.
    pub(crate) piv: Vec<u32>,
    /// Per target of every step (in order): the source's block on the frontal (column-major,
    /// leading dimension its rows).
    pub(crate) tx: Vec<u32>,
    /// Step `s`'s targets are `tx[tx_off[s]..tx_off[s + 1]]`.
    pub(crate) tx_off: Vec<usize>,
    /// Per scalar parent column `j` of every conditional: its `d` gain entries `K[.., j]`
    /// (times `sign[s]`).
    pub(crate) gain: Vec<u32>,
    /// Step `s`'s columns are `gain[gain_off[s]..gain_off[s + 1]]`.
    pub(crate) gain_off: Vec<usize>,
    /// Per step: the factor `σ` of the stored gains (`K = σ · stored`).
    pub(crate) sign: Vec<f64>,
}

impl ReplayLocs {
    /// Empty tables (their offsets start at 0).
    pub(crate) fn new() -> ReplayLocs {
        ReplayLocs {
            tx_off: vec![0],
            gain_off: vec![0],
            ..ReplayLocs::default()
        }
    }
}

/// `x = σ (c − Σ K_v s_v)` for one conditional.
#[derive(Debug, Clone)]
pub(crate) struct Back {
    pub(crate) d: u16,
    pub(crate) x: u32,
    pub(crate) sign: f64,
    pub(crate) c: Loc,
    pub(crate) terms: std::ops::Range<usize>,
}

/// The lowered plan.
#[derive(Debug, Clone)]
pub(crate) struct FastProgram {
    pub(crate) ops: Vec<Op>,
    /// (block location, number of columns) of every column group gathered by LU ops.
    pub(crate) lu_cols: Vec<(Loc, u16)>,
    pub(crate) back: Vec<Back>,
    /// (K location, parent solution offset, parent dim).
    pub(crate) terms: Vec<(Loc, u32, u16)>,
    /// Right-hand sides of leftover factors (hard, rows).
    pub(crate) leftovers: Vec<(Loc, u16, bool)>,
    /// The magnitude terms of every LU pivot block (`Op::Lu::mags`).
    pub(crate) mag_terms: Vec<MagTerm>,
    pub(crate) scratch: u32,
    /// Where [`crate::Plan::solve_rhs_into`] finds the blocks it reads after a run.
    pub(crate) replay: ReplayLocs,
    pub(crate) arena_len: usize,
    /// Lengths of the value arena and the solution the locations were computed for.
    pub(crate) values_len: usize,
    pub(crate) solution_len: usize,
}

/// The buffers of one [`FastProgram::run`]: the caller's values, the program's arena, the
/// solution, the consistency tolerance of leftover hard rows and the soft residual's sum of
/// squares (accumulated).
pub(crate) struct RunIo<'a> {
    pub(crate) values: &'a [f64],
    pub(crate) arena: &'a mut [f64],
    pub(crate) solution: &'a mut [f64],
    pub(crate) consistency_tol: f64,
    pub(crate) soft_residual_sq: &'a mut f64,
}

impl FastProgram {
    /// Runs the program. `Ok(false)` asks the caller to redo the solve with the general
    /// executor (ill-conditioned pivot, inconsistency or non-finite values to report).
    ///
    /// On x86-64 CPUs with AVX2 and FMA (checked at run time) a copy compiled for them runs:
    /// the 6-row columns of the kernels then take one 4-wide and one 2-wide operation.
    pub(crate) fn run(&self, io: RunIo) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::simd::has_avx2_fma() {
                // SAFETY: the CPU supports the features `run_avx2` is compiled for.
                return unsafe { self.run_avx2(io) };
            }
        }
        self.run_impl::<Portable>(io)
    }

    /// [`Self::run`] compiled for AVX2 + FMA.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_avx2(&self, io: RunIo) -> bool {
        self.run_impl::<Avx2>(io)
    }

    #[inline(always)]
    fn run_impl<Kn: Kernels>(&self, io: RunIo) -> bool {
        let RunIo {
            values,
            arena,
            solution,
            consistency_tol,
            soft_residual_sq,
        } = io;
        // The bounds every location below was computed against (plan time): checked in every
        // build, so that no buffer of other sizes is ever addressed (the caller checks the
        // workspace's plan id and sizes too; this keeps `run` sound on its own).
        if arena.len() < self.arena_len
            || values.len() < self.values_len
            || solution.len() < self.solution_len
        {
            return false;
        }
        let val = values.as_ptr();
        let ar = arena.as_mut_ptr();
        // SAFETY: every location was computed at plan time inside `values` (len checked by the
        // caller) or inside the arena (len `arena_len`); outputs are arena blocks that never
        // overlap the inputs of the same op (fresh slots, or the op's own accumulator).
        // Branch-free: the top bit of a location picks the base.
        let bases = [val, ar as *const f64];
        let p = |l: Loc| -> *const f64 {
            unsafe { bases[(l >> 31) as usize].add((l & !ARENA) as usize) }
        };
        // SAFETY: plan-time locations in bounds (lengths checked on entry, see above).
        let pm = |l: Loc| -> *mut f64 { unsafe { ar.add((l & !ARENA) as usize) } };
        for op in &self.ops {
            match *op {
                Op::Gemm(op) => {
                    let GemmOp {
                        shape,
                        m,
                        k,
                        n,
                        alpha,
                        ..
                    } = op;
                    // SAFETY: plan-time locations in bounds (lengths checked on entry, see above).
                    let (a, b, c_old, c) = op.operands(p, pm);
                    unsafe {
                        let g = GemmArgs {
                            alpha,
                            a,
                            b,
                            c_old,
                            c,
                        };
                        if !Kn::gemm(shape, g) {
                            gemm(shape, (m, k, n), g)
                        }
                    }
                }
                Op::Axpy(op) => unsafe {
                    // SAFETY: plan-time locations in bounds (lengths checked on entry, see above).
                    let (b, o, c) = op.operands(p, pm);
                    let (len, alpha) = (op.len, op.alpha);
                    if o.is_null() {
                        for i in 0..len as usize {
                            *c.add(i) = alpha * *b.add(i);
                        }
                    } else {
                        for i in 0..len as usize {
                            *c.add(i) = *o.add(i) + alpha * *b.add(i);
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
                    let (d, nb) = (d as usize, ncols as usize);
                    let cols = cols.0 as usize..cols.1 as usize;
                    let terms = &self.mag_terms[mags.0 as usize..mags.0 as usize + mags.1 as usize];
                    // The pivot block's magnitude, read before the scratch is borrowed below.
                    // SAFETY: plan-time locations in bounds (lengths checked on entry, see above).
                    let mag = unsafe { magnitude(terms, &p) };
                    if d == 1 {
                        // Scalar pivot: G = [blocks…] / a, with the same relative pivot test
                        // as `lu_in_place` (against every coefficient but the rhs).
                        unsafe {
                            // SAFETY: plan-time locations in bounds (lengths checked on entry, see above).
                            let piv = *p(a);
                            let cols = &self.lu_cols[cols];
                            let mut scale = piv.abs();
                            for &(loc, nc) in &cols[..cols.len() - 1] {
                                let s = p(loc);
                                for i in 0..nc as usize {
                                    // A plain select (maxsd): `f64::max`'s NaN handling made
                                    // this loop a long dependency chain. NaNs are skipped
                                    // either way (and caught by the final finiteness test).
                                    let v = (*s.add(i)).abs();
                                    if v > scale {
                                        scale = v;
                                    }
                                }
                            }
                            // The rank test against the pivot's magnitude, then the pivot's
                            // quality against its row (else the general executor's QR).
                            if !rank_ok(piv.abs(), mag)
                                || scale == 0.0
                                || piv.abs() <= LU_PIVOT_TOL * scale
                            {
                                return false;
                            }
                            let inv = 1.0 / piv;
                            let gp = pm(g);
                            let mut o = 0;
                            for &(loc, nc) in cols {
                                let s = p(loc);
                                for i in 0..nc as usize {
                                    *gp.add(o + i) = *s.add(i) * inv;
                                }
                                o += nc as usize;
                            }
                        }
                        continue;
                    }
                    if d == 6 || d == 3 {
                        let cols = &self.lu_cols[cols.clone()];
                        // SAFETY: plan-time locations in bounds (lengths checked on entry, see
                        // above); `g` is an arena block of d × nb that no input overlaps.
                        let min_pivot = unsafe {
                            let g = pm(g);
                            match d {
                                6 => lu_fixed::<6>(p(a), cols, &p, LU_PIVOT_TOL, g),
                                _ => lu_fixed::<3>(p(a), cols, &p, LU_PIVOT_TOL, g),
                            }
                        };
                        match min_pivot {
                            Some(m) if rank_ok(m, mag) => continue,
                            _ => return false,
                        }
                    }
                    let so = (self.scratch & !ARENA) as usize;
                    // Assemble [A_x | blocks…] (d rows) in the scratch.
                    unsafe {
                        // SAFETY: plan-time locations in bounds (lengths checked on entry, see above).
                        let ax = p(a);
                        for i in 0..d * d {
                            *ar.add(so + i) = *ax.add(i);
                        }
                        let mut o = so + d * d;
                        for &(loc, nc) in &self.lu_cols[cols.clone()] {
                            let s = p(loc);
                            for i in 0..d * nc as usize {
                                *ar.add(o + i) = *s.add(i);
                            }
                            o += d * nc as usize;
                        }
                    }
                    // SAFETY: the slice is derived from `ar`, which stays valid.
                    let a = unsafe { std::slice::from_raw_parts_mut(ar, self.arena_len) };
                    if !lu_in_place(a, so, d, d, d + nb, LU_PIVOT_TOL) {
                        return false;
                    }
                    let min_pivot =
                        (0..d).fold(f64::INFINITY, |m, i| m.min(a[so + i + i * d].abs()));
                    if !rank_ok(min_pivot, mag) {
                        return false;
                    }
                    triangular_solve(
                        Triangle::Upper,
                        a,
                        so,
                        d,
                        0,
                        0,
                        d,
                        d,
                        nb,
                        (g & !ARENA) as usize,
                        d,
                        0,
                    );
                }
            }
        }
        // Back-substitution in reverse elimination order.
        let sol = solution.as_mut_ptr();
        for b in self.back.iter().rev() {
            let terms = &self.terms[b.terms.clone()];
            // SAFETY: `c`, the gains and the parents' solution entries are in bounds by
            // construction of the program (as for the forward ops).
            unsafe {
                let (c, x) = (p(b.c), sol.add(b.x as usize));
                match b.d {
                    6 => back_fixed::<6, Kn>(c, terms, &p, sol, b.sign, x),
                    3 => back_fixed::<3, Kn>(c, terms, &p, sol, b.sign, x),
                    1 => back_fixed::<1, Kn>(c, terms, &p, sol, b.sign, x),
                    d => {
                        let d = d as usize;
                        let mut xs = [0.0f64; 6];
                        for (i, xi) in xs[..d].iter_mut().enumerate() {
                            *xi = *c.add(i);
                        }
                        sub_terms::<Kn>(&mut xs[..d], terms, &p, sol);
                        for (i, xi) in xs[..d].iter().enumerate() {
                            *x.add(i) = b.sign * xi;
                        }
                    }
                }
            }
        }
        // Leftover rows.
        if !self.leftovers.is_empty() {
            let mv = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let ms = solution.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let tol = consistency_tol * (1.0 + mv) * (1.0 + ms);
            for &(loc, rows, hard) in &self.leftovers {
                let r = p(loc);
                let norm_sq: f64 = (0..rows as usize)
                    // SAFETY: plan-time locations in bounds (lengths checked on entry, see above).
                    .map(|i| unsafe { *r.add(i) }.powi(2))
                    .sum();
                if hard {
                    if norm_sq.is_nan() || norm_sq.sqrt() > tol {
                        return false;
                    }
                } else {
                    *soft_residual_sq += norm_sq;
                }
            }
        }
        solution.iter().all(|v| v.is_finite())
    }
}

/// The largest absolute value of `len` entries from `x` (a plain select: NaNs are skipped and
/// caught by the final finiteness test).
///
/// # Safety
/// `x` valid for `len` reads.
#[inline(always)]
unsafe fn amax(x: *const f64, len: usize) -> f64 {
    // The block sizes of dynamics graphs unrolled (a 6-vector, a 6×6 block).
    match len {
        1 => amax_n::<1>(x),
        6 => amax_n::<6>(x),
        36 => amax_n::<36>(x),
        _ => {
            let mut m = 0.0f64;
            for i in 0..len {
                let v = (*x.add(i)).abs();
                if v > m {
                    m = v;
                }
            }
            m
        }
    }
}

/// [`amax`] of `N` entries.
///
/// # Safety
/// `x` valid for `N` reads.
#[inline(always)]
unsafe fn amax_n<const N: usize>(x: *const f64) -> f64 {
    let x = &*(x as *const [f64; N]);
    let mut m = 0.0f64;
    for v in x {
        let v = v.abs();
        if v > m {
            m = v;
        }
    }
    m
}

/// The magnitude of a pivot block: its largest term (0 for none).
///
/// # Safety
/// The terms' locations are valid under `p` (plan time, lengths checked on entry).
#[inline(always)]
unsafe fn magnitude(terms: &[MagTerm], p: &impl Fn(Loc) -> *const f64) -> f64 {
    // A length 0 counts as 1 (its location is not addressed).
    let f = |l: Loc, len: u16| {
        if len == 0 {
            1.0
        } else {
            amax(p(l), len as usize)
        }
    };
    let mut mag = 0.0f64;
    for t in terms {
        let m = t.scale * f(t.a, t.a_len) * f(t.b, t.b_len);
        if m > mag {
            mag = m;
        }
    }
    mag
}

#[cfg(target_arch = "x86_64")]
mod avx2;
pub(crate) mod lanes;
