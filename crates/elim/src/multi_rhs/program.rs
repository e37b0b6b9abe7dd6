//! The replay of [`crate::Plan::solve_rhs_into`] lowered to two flat lists of operations, made
//! whenever the workspace's runs or the rows read change (`pad_back_substitution`), so that
//! the per-call loops read one operation at a time — no lookup of steps, targets, dimensions,
//! runs or parents, no test of the rows read:
//!
//! 1. the elimination pass (`FwdOp`): per step its own operation where it computes `C` (a
//!    small LU solve, a stacked step: the interpreted code of `multi_rhs.rs`), then one update
//!    `R_dst −= A_src,x σ C` per target, its kernel chosen by shape;
//! 2. the back-substitution (`BackOp`): per conditional computed, parents before children,
//!    `X_x = σ C` on the columns the first parent's product does not start (a copy), then one
//!    block product per parent `X_x −= σ_K K_v X_v` (the first fused with the copy,
//!    `X_x = σ C − σ_K K_v X_v`, where the kernel has the shape).
//!
//! The same operations in the same order as the loops over the plan they replace (measured
//! 2026-12-25: the replay of UR5's inverse derivatives 1 255 → 1 058 ns).

use super::kernels::{axpy_runs, gemm_assign_runs, gemm_sub_runs, scale_copy_runs};
use super::{block, runs_of, two_blocks, RhsWorkspace};
use crate::fast::ReplayLocs;
use crate::plan::Plan;

/// What one back-substitution operation does (the shapes have fixed-size kernels).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum BackKind {
    /// `X_x = σ C` on the runs (`D` rows: 6, 1, or `d` for 0).
    Copy6,
    Copy1,
    CopyN,
    /// `X_x = σ C − σ_K K X_v` on the runs (the first parent, fused with the copy).
    Assign66,
    Assign61,
    Assign16,
    Assign11,
    /// `X_x −= σ_K K X_v` on the runs.
    Sub66,
    Sub61,
    Sub16,
    Sub11,
    /// Any other shape: one row axpy per entry of `K`.
    SubAny,
}

/// One operation of the lowered back-substitution; offsets in units of `f64`.
#[derive(Debug, Clone, Copy)]
pub(super) struct BackOp {
    kind: BackKind,
    /// Rows of `X_x` (the conditional's dimension) and of `X_v` (the parent's).
    d: u32,
    dv: u32,
    /// The conditional, for the sign of its gain blocks (`ReplayLocs::sign`).
    s: u32,
    /// The gain block `K_v`: `ReplayLocs::gain[ReplayLocs::gain_off[s] + gain]`.
    gain: u32,
    /// `X_x` in `x`, and `X_v` in `x` (products) — both `row · k`.
    dst: u32,
    src: u32,
    /// `C` in `r`, read with `csign` (copies and fused products).
    coff: u32,
    csign: f64,
    /// The columns: `back_runs[runs.0..runs.1]`.
    runs: (u32, u32),
}

impl RhsWorkspace {
    /// Lowers the back-substitution for the current runs and rows read (after
    /// `pad_back_substitution`, whose `bs_runs`, `fuse` and `br_runs` it reads).
    pub(super) fn lower_back_substitution(&mut self, plan: &Plan) {
        let k = self.k;
        self.back.clear();
        self.back_runs.clear();
        for (s, cond) in plan.conditionals.iter().enumerate().rev() {
            if !self.needed[s] {
                continue;
            }
            let d = cond.dim;
            let (coff, csign) = self.c_at[s];
            let base = BackOp {
                kind: BackKind::CopyN,
                d: d as u32,
                dv: 0,
                s: s as u32,
                gain: 0,
                dst: (cond.frontal_offset * k) as u32,
                src: 0,
                coff: coff as u32,
                csign,
                runs: (0, 0),
            };
            let copy_runs = runs_of(&self.br_runs, &self.br_off, s);
            if !copy_runs.is_empty() {
                let lo = self.back_runs.len() as u32;
                self.back_runs.extend_from_slice(copy_runs);
                let kind = match d {
                    6 => BackKind::Copy6,
                    1 => BackKind::Copy1,
                    _ => BackKind::CopyN,
                };
                let runs = (lo, self.back_runs.len() as u32);
                self.back.push(BackOp { kind, runs, ..base });
            }
            let mut j = 0;
            for (pi, &v) in cond.parents.iter().enumerate() {
                let dv = plan.var_dims[v.0];
                let pc = cond.parent_cols[j];
                // The parent's rows padded: `X_v` is zero outside its runs.
                let p_runs = runs_of(&self.bs_runs, &self.bs_off, self.row_cond[pc] as usize);
                let lo = self.back_runs.len() as u32;
                self.back_runs.extend_from_slice(p_runs);
                let fused = pi == 0 && self.fuse[s];
                let kind = match (fused, d, dv) {
                    (true, 6, 6) => BackKind::Assign66,
                    (true, 6, 1) => BackKind::Assign61,
                    (true, 1, 6) => BackKind::Assign16,
                    (true, 1, 1) => BackKind::Assign11,
                    (_, 6, 6) => BackKind::Sub66,
                    (_, 6, 1) => BackKind::Sub61,
                    (_, 1, 6) => BackKind::Sub16,
                    (_, 1, 1) => BackKind::Sub11,
                    _ => BackKind::SubAny,
                };
                debug_assert!(!fused || kind != BackKind::SubAny);
                self.back.push(BackOp {
                    kind,
                    dv: dv as u32,
                    gain: j as u32,
                    src: (pc * k) as u32,
                    runs: (lo, self.back_runs.len() as u32),
                    ..base
                });
                j += dv;
            }
        }
    }
}

/// Runs the lowered back-substitution: `x` the solution rows, `r` the replay's blocks (the
/// `C`s), `a` / `fa` the blocks of `A` as `locs` locates them.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn run_back<const FMA: bool>(
    ops: &[BackOp],
    back_runs: &[(u32, u32)],
    x: &mut [f64],
    r: &[f64],
    a: &[f64],
    fa: &[f64],
    locs: &ReplayLocs,
    k: usize,
) {
    for op in ops {
        let runs = &back_runs[op.runs.0 as usize..op.runs.1 as usize];
        let (d, dst) = (op.d as usize, op.dst as usize);
        let cb = &r[op.coff as usize..];
        match op.kind {
            BackKind::Copy6 => scale_copy_runs::<6>(&mut x[dst..], cb, op.csign, 6, k, runs),
            BackKind::Copy1 => scale_copy_runs::<1>(&mut x[dst..], cb, op.csign, 1, k, runs),
            BackKind::CopyN => scale_copy_runs::<0>(&mut x[dst..], cb, op.csign, d, k, runs),
            kind => {
                let s = op.s as usize;
                let dv = op.dv as usize;
                let ka = &block(a, fa, locs.gain[locs.gain_off[s] + op.gain as usize])[..d * dv];
                let sign = locs.sign[s];
                let src = op.src as usize;
                // `X_x` and `X_v` are rows of different conditionals: disjoint.
                let (xd, xs) = if dst < src {
                    let (lo, hi) = x.split_at_mut(src);
                    (&mut lo[dst..dst + d * k], &hi[..dv * k])
                } else {
                    let (lo, hi) = x.split_at_mut(dst);
                    (&mut hi[..d * k], &lo[src..src + dv * k])
                };
                let cs = op.csign;
                match kind {
                    BackKind::Assign66 => {
                        gemm_assign_runs::<FMA, 6, 6>(xd, cb, cs, sign, ka, xs, k, runs)
                    }
                    BackKind::Assign61 => {
                        gemm_assign_runs::<FMA, 6, 1>(xd, cb, cs, sign, ka, xs, k, runs)
                    }
                    BackKind::Assign16 => {
                        gemm_assign_runs::<FMA, 1, 6>(xd, cb, cs, sign, ka, xs, k, runs)
                    }
                    BackKind::Assign11 => {
                        gemm_assign_runs::<FMA, 1, 1>(xd, cb, cs, sign, ka, xs, k, runs)
                    }
                    BackKind::Sub66 => gemm_sub_runs::<FMA, 6, 6>(xd, sign, ka, xs, k, runs),
                    BackKind::Sub61 => gemm_sub_runs::<FMA, 6, 1>(xd, sign, ka, xs, k, runs),
                    BackKind::Sub16 => gemm_sub_runs::<FMA, 1, 6>(xd, sign, ka, xs, k, runs),
                    BackKind::Sub11 => gemm_sub_runs::<FMA, 1, 1>(xd, sign, ka, xs, k, runs),
                    _ => {
                        for l in 0..dv {
                            for i in 0..d {
                                let kil = sign * ka[l * d + i];
                                if kil != 0.0 {
                                    let xr = &mut xd[i * k..][..k];
                                    axpy_runs(xr, &xs[l * k..][..k], kil, runs);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

/// What one operation of the lowered elimination pass does: a step's own work (its `C` by a
/// small LU solve, or a stacked step), or one target's update `R_dst −= A_src,x σ C`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum FwdKind {
    /// A dense-LU or stacked step (`C` computed by the step): the interpreted code.
    Step,
    /// `R_dst −= (ax σ) C`, the target's block on the frontal `ax · I`.
    Axpy,
    /// `R_dst −= σ A C` with a fixed-size kernel (`rows × d`), or any shape.
    T66,
    T16,
    T61,
    T36,
    T63,
    TAny,
}

/// One operation of the lowered elimination pass; offsets in units of `f64`.
#[derive(Debug, Clone, Copy)]
pub(super) struct FwdOp {
    pub(super) kind: FwdKind,
    /// The step.
    pub(super) s: u32,
    /// The target's index among the step's (`ReplayLocs::tx[tx_off[s] + t]`), its rows and
    /// the frontal's dimension.
    pub(super) t: u32,
    pub(super) rows: u32,
    pub(super) d: u32,
    /// The destination's block in `r` (it lives in its source's), and `C`'s with its sign.
    pub(super) dst: u32,
    pub(super) coff: u32,
    pub(super) csign: f64,
    /// `ax` of the target (`Axpy`), else 0.
    pub(super) ax: f64,
    /// The columns: `fwd_runs[runs.0..runs.1]` (the step's `C`).
    pub(super) runs: (u32, u32),
}

impl RhsWorkspace {
    /// Lowers the elimination pass for the current runs: per step, its own operation when it
    /// computes `C` (dense LU, stacked), then one operation per target.
    pub(super) fn lower_elimination(&mut self, plan: &Plan) {
        use crate::plan::NumStep;
        let nf = plan.factors.len();
        self.fwd.clear();
        self.fwd_runs.clear();
        for (s, (step, cond)) in plan.steps.iter().zip(&plan.conditionals).enumerate() {
            let targets = match &step.num {
                NumStep::Subst {
                    lu,
                    targets,
                    pivot,
                    sign,
                    ..
                } => {
                    if lu.is_some() {
                        self.fwd.push(FwdOp::step(s));
                    } else {
                        // C = σ R_pivot, read in place.
                        debug_assert_eq!(self.c_at[s], (self.block_off[*pivot], *sign));
                    }
                    targets
                }
                NumStep::Dense(_) => {
                    self.fwd.push(FwdOp::step(s));
                    continue;
                }
            };
            let lo = self.fwd_runs.len() as u32;
            let c_runs = runs_of(&self.runs, &self.runs_off, nf + s);
            self.fwd_runs.extend_from_slice(c_runs);
            let runs = (lo, self.fwd_runs.len() as u32);
            let (coff, csign) = self.c_at[s];
            let d = cond.dim;
            for (t, tg) in targets.iter().enumerate() {
                // The destination lives in its source's block (`new_rhs_workspace`).
                debug_assert_eq!(self.block_off[tg.src], self.block_off[tg.dst]);
                let rows = plan.factors[tg.src].rows;
                let kind = match (tg.ax, rows, d) {
                    (Some(_), ..) => FwdKind::Axpy,
                    (None, 6, 6) => FwdKind::T66,
                    (None, 1, 6) => FwdKind::T16,
                    (None, 6, 1) => FwdKind::T61,
                    (None, 3, 6) => FwdKind::T36,
                    (None, 6, 3) => FwdKind::T63,
                    _ => FwdKind::TAny,
                };
                self.fwd.push(FwdOp {
                    kind,
                    s: s as u32,
                    t: t as u32,
                    rows: rows as u32,
                    d: d as u32,
                    dst: self.block_off[tg.src] as u32,
                    coff: coff as u32,
                    csign,
                    ax: tg.ax.unwrap_or(0.0),
                    runs,
                });
            }
        }
    }
}

impl FwdOp {
    fn step(s: usize) -> FwdOp {
        FwdOp {
            kind: FwdKind::Step,
            s: s as u32,
            t: 0,
            rows: 0,
            d: 0,
            dst: 0,
            coff: 0,
            csign: 0.0,
            ax: 0.0,
            runs: (0, 0),
        }
    }
}

/// Runs one target update of the lowered elimination pass (`op.kind` not `Step`):
/// `R_dst −= A_src,x σ C` on the step's columns, `A_src,x` the source's block on the frontal
/// (column-major `rows × d`, located by `locs`), or `R_dst −= ax σ C` when that block is
/// `ax · I`. The destination lives in its source's block (`new_rhs_workspace`); the columns it
/// gains (C's that its source lacks) were zeroed by `clear_rhs` and not written since: updated
/// like the others.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn run_target<const FMA: bool>(
    op: &FwdOp,
    fwd_runs: &[(u32, u32)],
    r: &mut [f64],
    a: &[f64],
    fa: &[f64],
    locs: &ReplayLocs,
    k: usize,
) {
    let (s, d, rows) = (op.s as usize, op.d as usize, op.rows as usize);
    let runs = &fwd_runs[op.runs.0 as usize..op.runs.1 as usize];
    let xa = block(a, fa, locs.tx[locs.tx_off[s] + op.t as usize]);
    let (db, cb) = two_blocks(r, op.dst as usize, rows * k, op.coff as usize, d * k);
    let sigma = op.csign;
    match op.kind {
        FwdKind::Axpy => {
            for i in 0..rows {
                let (dr, cr) = (&mut db[i * k..][..k], &cb[i * k..][..k]);
                axpy_runs(dr, cr, op.ax * sigma, runs);
            }
        }
        FwdKind::T66 => gemm_sub_runs::<FMA, 6, 6>(db, sigma, &xa[..36], cb, k, runs),
        FwdKind::T16 => gemm_sub_runs::<FMA, 1, 6>(db, sigma, &xa[..6], cb, k, runs),
        FwdKind::T61 => gemm_sub_runs::<FMA, 6, 1>(db, sigma, &xa[..6], cb, k, runs),
        FwdKind::T36 => gemm_sub_runs::<FMA, 3, 6>(db, sigma, &xa[..18], cb, k, runs),
        FwdKind::T63 => gemm_sub_runs::<FMA, 6, 3>(db, sigma, &xa[..18], cb, k, runs),
        _ => {
            for l in 0..d {
                let cl = &cb[l * k..][..k];
                for i in 0..rows {
                    let aij = sigma * xa[l * rows + i];
                    if aij != 0.0 {
                        axpy_runs(&mut db[i * k..][..k], cl, aij, runs);
                    }
                }
            }
        }
    }
}
