//! Many right-hand sides on one factorisation: `A X = R` for a matrix `R` of `k` columns, after
//! [`Plan::solve_into`] has eliminated `A x = b` (for derivatives: `A ∂x = ∂b − (∂A) x`).
//!
//! Elimination is linear in the right-hand side: every step transforms the rhs column of the
//! gathered factors with the blocks of `A` it has already computed. [`Plan::solve_rhs_into`]
//! replays exactly those column operations for `k` columns at once, reading the eliminated
//! factors and the Bayes net gains `K` that the last solve left in its [`Workspace`], and then
//! back-substitutes the `k` columns through the Bayes net in one pass (each row operation is an
//! axpy over the `k` columns):
//!
//! * substitution pivot `σ I x + A_s s = b`: `C = σ R_pivot` (not formed: `R_pivot` is read
//!   in place, with the sign `σ`);
//! * dense-LU pivot `A_x x + A_s s = b`: `C = A_x⁻¹ R_pivot` (LU of the small `A_x` again);
//! * every other gathered factor: `R_dst = R_src − A_src,x C`;
//! * back-substitution: `X_x = C − Σ K_p X_p`, parents first (reverse elimination order).
//!
//! * stacked (QR) step with hard rows only: the same Householder QR of `[A_x | R]` again (the
//!   generic orderings of a floating base take these), `C = R_x⁻¹ (Qᵀ R)[..d]`.
//!
//! The target updates and the back-substitution run from flat lists of operations made once
//! per pattern (`multi_rhs/program.rs`), the steps' own work (LU, QR) from the plan's steps.
//!
//! **Column sparsity** ([`Plan::set_rhs_sparsity`]): when the caller knows at plan time which
//! columns of each factor's right-hand side can be non-zero (a derivative column of `q_j` lives
//! on the subtree of joint `j`), the pattern is propagated once through the steps (a gathered
//! factor has the union of its source's and the pivot's columns, a conditional's solution rows
//! the union of its own and its parents') and every operation above runs over the runs of
//! non-zero columns of the block it writes. Without a pattern every block has the one run
//! `[0, k)`, the readable dense form the sparse one is tested against
//! (`tests/multi_rhs.rs`).
//!
//! **Entries read** ([`Plan::set_rhs_solution_rows`], [`Plan::set_rhs_solution_columns`]): when
//! the caller reads only some rows of the solution, or some columns of them (a symmetric block
//! it mirrors, say), back-substitution computes only the conditionals and columns these depend
//! on.
//!
//! Stacked steps with soft rows are not replayed ([`ElimError::Unsupported`]). The workspace
//! must have [`Workspace::set_keep_factors`] on. The blocks of `A` are read where the last
//! solve left them (`ReplayLocs`): in the general executor's arena, or in the compiled
//! executor's storage (its copy-on-write blocks, located by `plan/lower.rs`), so that compiled
//! plans keep the compiled executor.
//!
//! Layout: every right-hand-side block is **row-major** `rows × k` (entry `(i, c)` at `i·k + c`),
//! so that one row of all `k` columns is contiguous.

mod program;
use program::FwdKind;
mod kernels;

use crate::fast::{ReplayLocs, ARENA};
use crate::graph::FactorId;
use crate::plan::{NumStep, Plan};
use crate::solve::Workspace;
use crate::ElimError;
use kernels::{lu_small, lu_solve_runs};

/// Buffers of [`Plan::solve_rhs_into`] for `k` right-hand sides: make one with
/// [`Plan::new_rhs_workspace`], write the right-hand sides of the graph's factors with
/// [`RhsWorkspace::rhs_mut`], solve, read [`RhsWorkspace::solution`]. Allocates nothing per solve.
#[derive(Debug, Clone)]
pub struct RhsWorkspace {
    k: usize,
    /// Per plan factor: offset of its `rows × k` block in `r`.
    factor_off: Vec<usize>,
    /// Per plan factor: where the replay keeps its block — `factor_off`, except that a
    /// substitution's result lives in its source's block, updated in place (the source is
    /// consumed by the step), so that no block is copied: the graph's own blocks are
    /// overwritten by a solve (see [`RhsWorkspace::rhs_mut`]).
    block_off: Vec<usize>,
    /// Per conditional: offset of its `d × k` block `C` in `r` (a substitution has none: see
    /// `c_at`).
    gain_off: Vec<usize>,
    /// Offset of the LU scratch `d × (d + k)` (row-major) in `r`.
    scratch_off: usize,
    /// Where the graph's own factors end (their blocks come first).
    original_len: usize,
    r: Vec<f64>,
    /// `solution_len × k`, row-major.
    x: Vec<f64>,
    flops: u64,
    /// The arena size of the plan it was made for (a cheap identity check).
    plan_arena: usize,
    /// For the plan's QR fallback (used when the last solve fell back to it).
    fallback: Option<Box<RhsWorkspace>>,
    /// The columns that can be non-zero, as runs `[lo, hi)`, per slot: plan factor `f` (slot
    /// `f`), the block `C` of conditional `s` (slot `nf + s`) and its solution rows `X` (slot
    /// `nf + nc + s`); every slot `[(0, k)]` until [`Plan::set_rhs_sparsity`].
    runs: Vec<(u32, u32)>,
    /// Slot `i`'s runs are `runs[runs_off[i]..runs_off[i + 1]]`.
    runs_off: Vec<usize>,
    /// The conditional whose frontal holds each scalar of the solution.
    row_cond: Vec<u32>,
    /// Per conditional `s`: the columns of its solution rows `X` (slot `nf + nc + s`) padded
    /// (`pad4`), as its children's back-substitution reads them: `bs_runs[bs_off[s]..bs_off[s + 1]]`.
    bs_runs: Vec<(u32, u32)>,
    bs_off: Vec<usize>,
    /// Per conditional `s`: whether its first parent's product also writes `X_x = σ C` on that
    /// parent's (padded) columns (`gemm_assign_runs`), and the columns of `X_x` the copy of
    /// `σ C` still writes — its padded runs, less the first parent's when fused:
    /// `br_runs[br_off[s]..br_off[s + 1]]`.
    fuse: Vec<bool>,
    br_runs: Vec<(u32, u32)>,
    br_off: Vec<usize>,
    /// Per conditional: where its `C` is read, and the sign it is read with. A dense-LU or
    /// stacked step's `C` is its own block (`gain_off`, sign 1); a substitution's `C = σ R` is
    /// its pivot's block, read with `σ` (that block is not written after the step: a consumed
    /// factor's block is inherited only by a target's destination), so it is not copied.
    c_at: Vec<(usize, f64)>,
    /// The ranges of `r` that [`RhsWorkspace::clear_rhs`] zeroes: the graph factors' declared
    /// columns (everything without a pattern).
    clear_runs: Vec<(usize, usize)>,
    /// The ranges of `r` that [`RhsWorkspace::clear_rhs_gained`] zeroes: the columns a
    /// substitution's destination gains beyond its graph factor's declared ones (none without
    /// a pattern).
    gained_runs: Vec<(usize, usize)>,
    /// The graph factors' declared entries exactly, as ranges of `r` (everything without a
    /// pattern): what a caller of [`RhsWorkspace::clear_rhs_gained`] overwrites.
    declared_runs: Vec<(usize, usize)>,
    /// Per conditional: whether back-substitution computes its rows (the rows the caller
    /// reads, [`Plan::set_rhs_solution_rows`], and their parents'; all of them by default).
    needed: Vec<bool>,
    /// Per conditional: the columns of its rows that back-substitution must get right (those
    /// the caller reads, [`Plan::set_rhs_solution_columns`], and, transitively, those its
    /// dependents need); `None`: every column.
    need_cols: Option<Vec<Vec<bool>>>,
    /// Whether [`Plan::set_rhs_sparsity`] declared a pattern (checked in debug builds).
    sparse: bool,
    /// Where the blocks are after the general executor, and after the compiled one.
    locs_general: ReplayLocs,
    locs_compiled: Option<ReplayLocs>,
    /// The lowered back-substitution (`program.rs`) and its operations' runs.
    back: Vec<program::BackOp>,
    back_runs: Vec<(u32, u32)>,
    /// The lowered elimination pass (`program.rs`): per step its own operation where it computes
    /// `C`, then one per target; and the operations' runs.
    fwd: Vec<program::FwdOp>,
    fwd_runs: Vec<(u32, u32)>,
}

/// The [`ReplayLocs`] of the general executor's arena.
fn general_locs(plan: &Plan) -> ReplayLocs {
    let mut l = ReplayLocs::new();
    for (c, step) in plan.conditionals.iter().zip(&plan.steps) {
        match &step.num {
            NumStep::Subst {
                pivot, lu, targets, ..
            } => {
                let pf = &plan.factors[*pivot];
                l.piv.push((pf.offset + lu.unwrap_or(0) * pf.rows) as u32);
                for t in targets {
                    let sf = &plan.factors[t.src];
                    l.tx.push((sf.offset + t.xcol * sf.rows) as u32);
                }
            }
            NumStep::Dense(_) => l.piv.push(0),
        }
        for j in 0..c.parent_cols.len() {
            l.gain.push((c.offset + j * c.dim) as u32);
        }
        l.sign.push(1.0);
        l.tx_off.push(l.tx.len());
        l.gain_off.push(l.gain.len());
    }
    l
}

/// The block at `loc` of [`ReplayLocs`]: in `arena` (the general executor's arena, or after a
/// compiled run the caller's values) or, with the [`ARENA`] bit, in `fast`.
#[inline(always)]
fn block<'a>(arena: &'a [f64], fast: &'a [f64], loc: u32) -> &'a [f64] {
    if loc & ARENA != 0 {
        &fast[(loc & !ARENA) as usize..]
    } else {
        &arena[loc as usize..]
    }
}

/// Block `d` (`d_len` values at `d_off`) of `r` to write and block `s` to read: distinct
/// blocks, never overlapping (a destination lives in its source's block, never in a pivot's or
/// a conditional's).
#[inline(always)]
fn two_blocks(
    r: &mut [f64],
    d_off: usize,
    d_len: usize,
    s_off: usize,
    s_len: usize,
) -> (&mut [f64], &[f64]) {
    if d_off < s_off {
        let (lo, hi) = r.split_at_mut(s_off);
        (&mut lo[d_off..d_off + d_len], &hi[..s_len])
    } else {
        let (lo, hi) = r.split_at_mut(d_off);
        (&mut hi[..d_len], &lo[s_off..s_off + s_len])
    }
}

/// The runs of slot `i` (see [`RhsWorkspace::runs`]).
#[inline(always)]
fn runs_of<'a>(runs: &'a [(u32, u32)], runs_off: &[usize], i: usize) -> &'a [(u32, u32)] {
    &runs[runs_off[i]..runs_off[i + 1]]
}

/// Runs widened to multiples of four columns where the `k` columns allow it (adjacent runs
/// merged, never overlapping; the last one downwards if the `k` columns end it), for the kernels' four-column registers: only for operations
/// whose extra columns are harmless — subtracting products of a block that is zero outside its
/// own runs (the back-substitution's products of the solution rows `X`).
fn pad4(runs: &[(u32, u32)], k: usize) -> Vec<(u32, u32)> {
    let pad = |lo: u32, hi: u32| (lo + (hi - lo).div_ceil(4) * 4).min(k as u32);
    let mut out: Vec<(u32, u32)> = Vec::with_capacity(runs.len());
    for &(lo, hi) in runs {
        if let Some(last) = out.last_mut() {
            if lo < pad(last.0, last.1) {
                last.1 = last.1.max(hi);
                continue;
            }
        }
        out.push((lo, hi));
    }
    for r in &mut out {
        r.1 = pad(r.0, r.1);
    }
    // The last run, if the `k` columns cut it short, grows downwards instead (as far as the
    // run before it).
    if let Some(n) = out.len().checked_sub(1) {
        let (lo, hi) = out[n];
        let floor = if n > 0 { out[n - 1].1 } else { 0 };
        out[n].0 = hi.saturating_sub((hi - lo).div_ceil(4) * 4).max(floor);
    }
    out
}

/// The column masks of every slot as runs `[lo, hi)`, and their offsets.
fn to_runs(masks: &[Vec<bool>]) -> (Vec<(u32, u32)>, Vec<usize>) {
    let (mut runs, mut off) = (Vec::new(), Vec::with_capacity(masks.len() + 1));
    for m in masks {
        off.push(runs.len());
        let mut c = 0;
        while c < m.len() {
            if m[c] {
                let lo = c;
                while c < m.len() && m[c] {
                    c += 1;
                }
                runs.push((lo as u32, c as u32));
            } else {
                c += 1;
            }
        }
    }
    off.push(runs.len());
    (runs, off)
}

/// `dst |= src`, column by column (over the shorter of the two).
fn union(dst: &mut [bool], src: &[bool]) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d |= s;
    }
}

/// A column mask widened to whole groups of four columns (`4g .. 4g + 4`, the last one cut
/// at the mask's length): a group with any column set is set entirely.
fn widen4(mask: &[bool]) -> Vec<bool> {
    let mut out = mask.to_vec();
    for g in out.chunks_mut(4) {
        if g.contains(&true) {
            g.fill(true);
        }
    }
    out
}

impl RhsWorkspace {
    /// The padded runs of every conditional's solution rows (`bs_runs`), and the split of the copy `X_x = σ C` between the first parent's product
    /// and the copy (`fuse`, `br_runs`).
    fn pad_back_substitution(&mut self, plan: &Plan) {
        let (nf, nc) = (plan.factors.len(), plan.conditionals.len());
        self.bs_runs.clear();
        self.bs_off.clear();
        for s in 0..nc {
            self.bs_off.push(self.bs_runs.len());
            let padded = pad4(runs_of(&self.runs, &self.runs_off, nf + nc + s), self.k);
            self.bs_runs.extend(padded);
        }
        self.bs_off.push(self.bs_runs.len());
        self.fuse.clear();
        self.br_runs.clear();
        self.br_off.clear();
        for (s, c) in plan.conditionals.iter().enumerate() {
            self.br_off.push(self.br_runs.len());
            let x_runs = runs_of(&self.bs_runs, &self.bs_off, s);
            let fused = c.parents.first().is_some_and(|v| {
                matches!(
                    (c.dim, plan.var_dims[v.0]),
                    (6, 6) | (6, 1) | (1, 6) | (1, 1)
                )
            });
            self.fuse.push(fused);
            if !fused {
                self.br_runs.extend_from_slice(x_runs);
                continue;
            }
            let p = self.row_cond[c.parent_cols[0]] as usize;
            let mut cols = vec![false; self.k];
            for &(lo, hi) in x_runs {
                cols[lo as usize..hi as usize].fill(true);
            }
            for &(lo, hi) in runs_of(&self.bs_runs, &self.bs_off, p) {
                cols[lo as usize..hi as usize].fill(false);
            }
            self.br_runs.extend(to_runs(&[cols]).0);
        }
        self.br_off.push(self.br_runs.len());
        self.lower_back_substitution(plan);
        self.lower_elimination(plan);
    }

    /// The number of right-hand sides.
    pub fn cols(&self) -> usize {
        self.k
    }
    /// The right-hand sides of graph factor `f`, row-major `rows × k`, to be written by the
    /// caller before every [`Plan::solve_rhs_into`], after [`RhsWorkspace::clear_rhs`] (a solve
    /// works in place on them: afterwards they hold intermediate values).
    pub fn rhs_mut(&mut self, f: FactorId) -> &mut [f64] {
        let s = self.factor_off[f.0];
        let e = self.factor_off[f.0 + 1];
        &mut self.r[s..e]
    }
    /// Sets the right-hand sides of every graph factor to zero: the columns of the declared
    /// pattern ([`Plan::set_rhs_sparsity`]). The others are zero already and must stay so: the
    /// caller writes no entry outside the pattern (checked in debug builds), since the replay
    /// reads every block as zero outside its columns.
    pub fn clear_rhs(&mut self) {
        for &(lo, hi) in &self.clear_runs {
            self.r[lo..hi].fill(0.0);
        }
    }
    /// For a caller that writes *every* entry of the declared pattern before each solve
    /// (assigning, not adding): zeroes only what a solve leaves behind outside that pattern,
    /// the columns a substitution's destination gains beyond its source's (the destination
    /// lives in its source's block). Use it instead of [`RhsWorkspace::clear_rhs`]; the
    /// declared entries hold a solve's intermediate values until the caller overwrites them.
    /// Debug builds set the declared entries to NaN, so that one the caller misses shows in
    /// the solution.
    pub fn clear_rhs_gained(&mut self) {
        for &(lo, hi) in &self.gained_runs {
            self.r[lo..hi].fill(0.0);
        }
        #[cfg(debug_assertions)]
        for &(lo, hi) in &self.declared_runs {
            self.r[lo..hi].fill(f64::NAN);
        }
    }
    /// Sets every block and the solution to zero, as [`Plan::set_rhs_sparsity`] leaves them: for
    /// a caller whose solve gave non-finite values (from a non-finite `A`), so that none of them
    /// stays behind in a column the operations read as zero (outside the pattern, or widened).
    pub fn reset(&mut self) {
        self.r.fill(0.0);
        self.x.fill(0.0);
        if let Some(f) = self.fallback.as_deref_mut() {
            f.reset();
        }
    }
    /// The solution `X`, row-major `solution_len × k`: row `s` (a scalar of the flat solution,
    /// see [`crate::Graph::var_offset`]) holds its `k` columns at `s·k ..`.
    pub fn solution(&self) -> &[f64] {
        &self.x
    }
    /// Multiply-adds of one [`Plan::solve_rhs_into`] (replayed rhs operations, LU of the pivot
    /// blocks and back-substitution, all `k` columns).
    pub fn flops(&self) -> u64 {
        self.flops
    }
}

impl Plan {
    /// Buffers for `k` right-hand sides (see [`Plan::solve_rhs_into`]).
    pub fn new_rhs_workspace(&self, k: usize) -> RhsWorkspace {
        let nf = self.factors.len();
        let mut factor_off = Vec::with_capacity(nf + 1);
        let mut len = 0;
        for fi in &self.factors {
            factor_off.push(len);
            len += fi.rows * k;
        }
        let originals = self
            .factors
            .iter()
            .take_while(|f| matches!(f.origin, crate::plan::FactorOrigin::Original(_)))
            .count();
        factor_off.push(len);
        let original_len = factor_off[originals];
        let mut gain_off = Vec::with_capacity(self.conditionals.len());
        let mut dmax = 0;
        let mut dense_scratch = 0;
        for (c, step) in self.conditionals.iter().zip(&self.steps) {
            gain_off.push(len);
            // A substitution's `C` is its pivot's block (`c_at`): no block of its own.
            if !matches!(step.num, NumStep::Subst { lu: None, .. }) {
                len += c.dim * k;
            }
            dmax = dmax.max(c.dim);
            if let NumStep::Dense(ds) = &step.num {
                dense_scratch = dense_scratch.max(ds.r_h * (c.dim + k));
            }
        }
        let scratch_off = len;
        let mut block_off = factor_off[..nf].to_vec();
        for step in &self.steps {
            if let NumStep::Subst { targets, .. } = &step.num {
                for t in targets {
                    block_off[t.dst] = block_off[t.src];
                }
            }
        }
        len += (dmax * (dmax + k)).max(dense_scratch);
        let mut row_cond = vec![0u32; self.solution_len];
        for (s, c) in self.conditionals.iter().enumerate() {
            row_cond[c.frontal_offset..c.frontal_offset + c.dim].fill(s as u32);
        }
        let slots = nf + 2 * self.conditionals.len();
        let c_at = self
            .steps
            .iter()
            .zip(&gain_off)
            .map(|(step, &g)| match &step.num {
                NumStep::Subst {
                    lu: None,
                    sign,
                    pivot,
                    ..
                } => (block_off[*pivot], *sign),
                _ => (g, 1.0),
            })
            .collect();
        let mut rws = RhsWorkspace {
            k,
            factor_off,
            block_off,
            gain_off,
            scratch_off,
            original_len,
            r: vec![0.0; len],
            x: vec![0.0; self.solution_len * k],
            flops: 0,
            plan_arena: self.arena_len,
            fallback: self
                .fallback
                .as_ref()
                .map(|f| Box::new(f.new_rhs_workspace(k))),
            runs: vec![(0, k as u32); slots],
            runs_off: (0..=slots).collect(),
            row_cond,
            bs_runs: Vec::new(),
            bs_off: Vec::new(),
            fuse: Vec::new(),
            br_runs: Vec::new(),
            br_off: Vec::new(),
            c_at,
            clear_runs: vec![(0, original_len)],
            gained_runs: Vec::new(),
            declared_runs: vec![(0, original_len)],
            needed: vec![true; self.conditionals.len()],
            need_cols: None,
            sparse: false,
            locs_general: general_locs(self),
            locs_compiled: self.fast.as_ref().map(|f| f.replay.clone()),
            back: Vec::new(),
            back_runs: Vec::new(),
            fwd: Vec::new(),
            fwd_runs: Vec::new(),
        };
        rws.pad_back_substitution(self);
        rws.flops = self.rhs_flops(&rws);
        rws
    }

    /// Multiply-adds of one [`Plan::solve_rhs_into`] with the column runs of `rws`.
    fn rhs_flops(&self, rws: &RhsWorkspace) -> u64 {
        let nf = self.factors.len();
        let nc = self.conditionals.len() as u64;
        let width = |i: usize| -> u64 {
            runs_of(&rws.runs, &rws.runs_off, i)
                .iter()
                .map(|&(lo, hi)| (hi - lo) as u64)
                .sum()
        };
        let mut flops = 0u64;
        for (s, (c, step)) in self.conditionals.iter().zip(&self.steps).enumerate() {
            let d = c.dim as u64;
            let kc = width(nf + s);
            match &step.num {
                NumStep::Subst { lu, targets, .. } => {
                    if lu.is_some() {
                        flops += d * d * d / 3 + d * d * kc;
                    }
                    for t in targets {
                        let r = self.factors[t.src].rows as u64;
                        flops += if t.ax.is_some() { r * kc } else { r * d * kc };
                    }
                }
                NumStep::Dense(ds) => {
                    // QR of the frontal columns again, applied to the k columns, then R⁻¹.
                    let (r, ku) = (ds.r_h as u64, rws.k as u64);
                    flops += 2 * r * d * d + 2 * r * d * ku + d * d * ku / 2;
                }
            }
            if rws.needed[s] {
                for &pc in &c.parent_cols {
                    flops += d * width(nf + nc as usize + rws.row_cond[pc] as usize);
                }
            }
        }
        flops
    }

    /// Declares which right-hand-side columns of each graph factor can be non-zero
    /// (`nonzero[f][c]` for graph factor `f` and column `c`, one entry per graph factor, each of
    /// length `k`): structurally, for every later call — the caller then writes no other
    /// entries (checked in debug builds). The pattern is propagated once through the plan's
    /// steps (a gathered factor takes the union of its source's and the pivot's columns, a
    /// conditional's solution rows the union of its own and its parents'), and every operation
    /// of [`Plan::solve_rhs_into`] then runs over the non-zero columns only, widened to whole
    /// groups of four columns (`4g .. 4g + 4`, for the kernels' registers: pick `k` a multiple
    /// of four when it can be); the results are the same. Allocates (call it once, after
    /// [`Plan::new_rhs_workspace`]).
    ///
    /// Errors: [`ElimError::SizeMismatch`] for a workspace of another plan or a pattern of the
    /// wrong shape.
    pub fn set_rhs_sparsity(
        &self,
        rws: &mut RhsWorkspace,
        nonzero: &[Vec<bool>],
    ) -> Result<(), ElimError> {
        let k = rws.k;
        let originals = self
            .factors
            .iter()
            .take_while(|f| matches!(f.origin, crate::plan::FactorOrigin::Original(_)))
            .count();
        if rws.plan_arena != self.arena_len || rws.factor_off.len() != self.factors.len() + 1 {
            return Err(ElimError::SizeMismatch {
                what: "rhs workspace",
                expected: self.factors.len() + 1,
                got: rws.factor_off.len(),
            });
        }
        if nonzero.len() != originals || nonzero.iter().any(|m| m.len() != k) {
            return Err(ElimError::SizeMismatch {
                what: "rhs sparsity pattern (graph factors x columns)",
                expected: originals * k,
                got: nonzero.iter().map(Vec::len).sum(),
            });
        }
        let nf = self.factors.len();
        // The operations run on the pattern widened to whole groups of four columns (the
        // kernels' registers: no partly filled register at the end of a run); the widened
        // columns are zero in every block and stay so (every operation acts on each column
        // alone, and a column that is zero in all its inputs is zero in its output). The
        // clearing below follows the exact pattern.
        let exact = self.propagate_masks(nonzero, k);
        let widened: Vec<Vec<bool>> = nonzero.iter().map(|m| widen4(m)).collect();
        let mut masks = self.propagate_masks(&widened, k);
        self.solution_masks(rws, &mut masks);
        let (runs, runs_off) = to_runs(&masks);
        rws.runs = runs;
        rws.runs_off = runs_off;
        rws.sparse = true;
        rws.pad_back_substitution(self);
        // Every block is cleared on the columns of all the factors that live in it (a
        // substitution's destination in its source's block), so that the columns a destination
        // gains are zero when it gains them.
        let mut block_cols: Vec<Vec<bool>> = exact[..originals].to_vec();
        for (mg, off) in exact[originals..nf]
            .iter()
            .zip(&rws.block_off[originals..nf])
        {
            if let Ok(f) = rws.factor_off[..originals].binary_search(off) {
                union(&mut block_cols[f], mg);
            }
        }
        rws.clear_runs = self.flat_runs(rws, &block_cols, 4);
        // The columns gained beyond the declared ones, and the declared ones exactly.
        let gained: Vec<Vec<bool>> = block_cols
            .iter()
            .zip(nonzero)
            .map(|(b, d)| b.iter().zip(d).map(|(&b, &d)| b && !d).collect())
            .collect();
        rws.gained_runs = self.flat_runs(rws, &gained, 4);
        rws.declared_runs = self.flat_runs(rws, nonzero, 0);
        // Blocks are zero outside their columns from here on (see `solve_rhs_into`).
        rws.r.fill(0.0);
        rws.x.fill(0.0);
        rws.flops = self.rhs_flops(rws);
        if let (Some(fp), Some(fr)) = (self.fallback.as_deref(), rws.fallback.as_deref_mut()) {
            fp.set_rhs_sparsity(fr, nonzero)?;
        }
        Ok(())
    }

    /// The columns of every plan factor (slots `0..nf`) and conditional's `C` (slots
    /// `nf + s`) that can be non-zero, from those of the graph factors (`nonzero`): a gathered
    /// factor takes the union of its source's and the pivot's columns; a stacked step's are all
    /// `k`. The solution rows' slots (`nf + nc + s`) are left empty ([`Plan::solution_masks`]).
    fn propagate_masks(&self, nonzero: &[Vec<bool>], k: usize) -> Vec<Vec<bool>> {
        let (nf, nc) = (self.factors.len(), self.conditionals.len());
        let mut masks = vec![vec![false; k]; nf + 2 * nc];
        masks[..nonzero.len()].clone_from_slice(nonzero);
        for (s, step) in self.steps.iter().enumerate() {
            match &step.num {
                NumStep::Subst { pivot, targets, .. } => {
                    masks[nf + s] = masks[*pivot].clone();
                    for t in targets {
                        let mut m = masks[t.src].clone();
                        union(&mut m, &masks[nf + s]);
                        masks[t.dst] = m;
                    }
                }
                NumStep::Dense(ds) => {
                    masks[nf + s] = vec![true; k];
                    if let Some(f) = ds.out_hard {
                        masks[f] = vec![true; k];
                    }
                }
            }
        }
        masks
    }

    /// The ranges of `r` of the columns `cols[f]` of every row of each graph factor `f`, ranges
    /// less than `gap` apart merged (for clearing: zeroing columns outside a pattern is
    /// harmless, and fewer, longer ranges are cheaper).
    fn flat_runs(&self, rws: &RhsWorkspace, cols: &[Vec<bool>], gap: usize) -> Vec<(usize, usize)> {
        let (runs, runs_off) = to_runs(cols);
        let mut flat: Vec<(usize, usize)> = Vec::new();
        for (f, fi) in self.factors.iter().enumerate().take(cols.len()) {
            for i in 0..fi.rows {
                for &(lo, hi) in runs_of(&runs, &runs_off, f) {
                    let at = rws.factor_off[f] + i * rws.k;
                    let (lo, hi) = (at + lo as usize, at + hi as usize);
                    match flat.last_mut() {
                        Some(last) if last.1 + gap >= lo => last.1 = hi,
                        _ => flat.push((lo, hi)),
                    }
                }
            }
        }
        flat
    }

    /// The columns of every conditional's solution rows `X` (slots `nf + nc + s` of `masks`,
    /// whose slots `nf + s` hold the columns of each `C`): the union of its `C`'s and its
    /// parents' (parents first: reverse elimination order), restricted to the columns it must
    /// get right (`need_cols`). A parent needs every column its dependents need, so the
    /// restriction of a parent keeps every column its child reads.
    fn solution_masks(&self, rws: &RhsWorkspace, masks: &mut [Vec<bool>]) {
        let (nf, nc) = (self.factors.len(), self.conditionals.len());
        for (s, cond) in self.conditionals.iter().enumerate().rev() {
            let mut m = masks[nf + s].clone();
            for &pc in &cond.parent_cols {
                let p = nf + nc + rws.row_cond[pc] as usize;
                union(&mut m, &masks[p]);
            }
            if let Some(need) = &rws.need_cols {
                for (d, &v) in m.iter_mut().zip(&need[s]) {
                    *d &= v;
                }
            }
            masks[nf + nc + s] = m;
        }
    }

    /// Declares which rows of the solution the caller reads (`read[s]` for scalar `s` of the
    /// flat solution, see [`crate::Graph::var_offset`]), all their columns:
    /// [`Plan::set_rhs_solution_columns`] with every column of the rows read. (What it saves
    /// depends on the ordering: under RNEA the torques are eliminated first, so every `F` and
    /// `V̇` is, transitively, a parent of theirs and every row is computed.)
    ///
    /// Errors: as [`Plan::set_rhs_solution_columns`].
    pub fn set_rhs_solution_rows(
        &self,
        rws: &mut RhsWorkspace,
        read: &[bool],
    ) -> Result<(), ElimError> {
        let k = rws.k;
        let cols: Vec<Vec<bool>> = read
            .iter()
            .map(|&r| if r { vec![true; k] } else { Vec::new() })
            .collect();
        self.set_rhs_solution_columns(rws, &cols)
    }

    /// Declares which entries of the solution the caller reads: `read[s][c]` for scalar `s` of
    /// the flat solution (see [`crate::Graph::var_offset`]) and column `c` (an empty `read[s]`:
    /// row `s` is not read). Back-substitution then computes only the conditionals holding
    /// rows read and, transitively, their parents, and in each only the columns it or its
    /// dependents need (with the columns of a four-column register around them): the entries
    /// read are the same as without the declaration; rows not read stay zero, and the other
    /// columns of the rows computed hold no meaning. Replaces an earlier declaration (the
    /// default is every entry). Allocates; call it once, like [`Plan::set_rhs_sparsity`]
    /// (before or after it).
    ///
    /// Errors: [`ElimError::SizeMismatch`] for a workspace of another plan, `read` of another
    /// length than the solution, or a row of another length than `k` (or 0).
    pub fn set_rhs_solution_columns(
        &self,
        rws: &mut RhsWorkspace,
        read: &[Vec<bool>],
    ) -> Result<(), ElimError> {
        let (nf, nc, k) = (self.factors.len(), self.conditionals.len(), rws.k);
        if rws.plan_arena != self.arena_len || rws.needed.len() != nc {
            return Err(ElimError::SizeMismatch {
                what: "rhs workspace",
                expected: nc,
                got: rws.needed.len(),
            });
        }
        if read.len() != self.solution_len {
            return Err(ElimError::SizeMismatch {
                what: "solution rows read",
                expected: self.solution_len,
                got: read.len(),
            });
        }
        if let Some(r) = read.iter().find(|r| !r.is_empty() && r.len() != k) {
            return Err(ElimError::SizeMismatch {
                what: "solution columns read (per row)",
                expected: k,
                got: r.len(),
            });
        }
        let mut need = vec![vec![false; k]; nc];
        for (s, r) in read.iter().enumerate() {
            union(&mut need[rws.row_cond[s] as usize], r);
        }
        // Parents are eliminated later than their children: one pass in elimination order.
        for (s, c) in self.conditionals.iter().enumerate() {
            for &pc in &c.parent_cols {
                let p = rws.row_cond[pc] as usize;
                debug_assert!(p > s);
                let (lo, hi) = need.split_at_mut(p);
                union(&mut hi[0], &lo[s]);
            }
        }
        for (n, m) in rws.needed.iter_mut().zip(&need) {
            *n = m.iter().any(|&v| v);
        }
        rws.need_cols = Some(need);
        // The solution rows' columns again, from the `C`s' (kept in `runs`).
        let mut masks: Vec<Vec<bool>> = (0..nf + 2 * nc)
            .map(|slot| {
                let mut m = vec![false; k];
                for &(lo, hi) in runs_of(&rws.runs, &rws.runs_off, slot) {
                    m[lo as usize..hi as usize].fill(true);
                }
                m
            })
            .collect();
        self.solution_masks(rws, &mut masks);
        let (runs, runs_off) = to_runs(&masks);
        rws.runs = runs;
        rws.runs_off = runs_off;
        rws.pad_back_substitution(self);
        rws.x.fill(0.0);
        rws.flops = self.rhs_flops(rws);
        if let (Some(fp), Some(fr)) = (self.fallback.as_deref(), rws.fallback.as_deref_mut()) {
            fp.set_rhs_solution_columns(fr, read)?;
        }
        Ok(())
    }

    /// Solves `A X = R` for the `k` right-hand sides written into `rws`, with the `A` that the
    /// last [`Plan::solve_into`] with `ws` eliminated (it must have succeeded, with
    /// [`Workspace::set_keep_factors`] on); `values` are the values of that solve (the blocks of
    /// `A` the elimination left unchanged are read there: no copy of them is kept). Allocates
    /// nothing.
    ///
    /// Errors: [`ElimError::SizeMismatch`] for a workspace of another plan or values of
    /// another length,
    /// [`ElimError::Unsupported`] when the last solve left no factors (not kept, failed, or
    /// redone by the QR fallback) or the plan has stacked steps with soft rows.
    ///
    /// ```
    /// use fgdyn_elim::{ordering, BlockKind, FactorId, FactorKind, Graph, OrderingMethod, Plan};
    /// // x = b0 and 2 y − x = b1: solve for b = [1, 3] (x = 1, y = 2), then for the two
    /// // columns of the identity at once (X = A⁻¹ = [1 0; 1/2 1/2]).
    /// let mut g = Graph::new();
    /// let x = g.add_variable("x", 1);
    /// let y = g.add_variable("y", 1);
    /// let f0 = g.add_factor(FactorKind::Hard, 1, &[(x, BlockKind::Identity)]).unwrap();
    /// let f1 = g.add_factor(FactorKind::Hard, 1, &[(y, BlockKind::Dense), (x, BlockKind::Dense)]).unwrap();
    /// let mut v = g.new_values();
    /// v[g.rhs_range(f0)][0] = 1.0;
    /// v[g.block_range(f1, 0)][0] = 2.0;
    /// v[g.block_range(f1, 1)][0] = -1.0;
    /// v[g.rhs_range(f1)][0] = 3.0;
    /// let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
    /// let mut ws = plan.new_workspace();
    /// ws.set_keep_factors(true);
    /// let mut sol = vec![0.0; 2];
    /// plan.solve_into(&v, &mut ws, &mut sol).unwrap();
    /// assert_eq!(sol, vec![1.0, 2.0]);
    /// let mut rws = plan.new_rhs_workspace(2);
    /// rws.rhs_mut(f0).copy_from_slice(&[1.0, 0.0]); // row-major: 1 row × 2 columns
    /// rws.rhs_mut(f1).copy_from_slice(&[0.0, 1.0]);
    /// plan.solve_rhs_into(&v, &ws, &mut rws).unwrap();
    /// assert_eq!(rws.solution(), &[1.0, 0.0, 0.5, 0.5]); // rows x, y
    /// ```
    pub fn solve_rhs_into(
        &self,
        values: &[f64],
        ws: &Workspace,
        rws: &mut RhsWorkspace,
    ) -> Result<(), ElimError> {
        #[cfg(target_arch = "x86_64")]
        if crate::simd::has_avx2_fma() {
            // SAFETY: the CPU supports the features `solve_rhs_avx2` is compiled for.
            return unsafe { self.solve_rhs_avx2(values, ws, rws) };
        }
        self.solve_rhs_impl::<false>(values, ws, rws)
    }

    /// [`Plan::solve_rhs_into`] compiled for AVX2 + FMA (the same code: its column loops
    /// vectorise four wide).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn solve_rhs_avx2(
        &self,
        values: &[f64],
        ws: &Workspace,
        rws: &mut RhsWorkspace,
    ) -> Result<(), ElimError> {
        self.solve_rhs_impl::<true>(values, ws, rws)
    }

    /// The replay; `FMA`: fused multiply-adds (only inlined into code compiled for them).
    #[inline(always)]
    fn solve_rhs_impl<const FMA: bool>(
        &self,
        values: &[f64],
        ws: &Workspace,
        rws: &mut RhsWorkspace,
    ) -> Result<(), ElimError> {
        if values.len() != self.values_len {
            return Err(ElimError::SizeMismatch {
                what: "values",
                expected: self.values_len,
                got: values.len(),
            });
        }
        if rws.plan_arena != self.arena_len
            || rws.factor_off.len() != self.factors.len() + 1
            || rws.x.len() != self.solution_len * rws.k
        {
            return Err(ElimError::SizeMismatch {
                what: "rhs workspace",
                expected: self.solution_len * rws.k,
                got: rws.x.len(),
            });
        }
        if ws.lu_fallbacks > 0 {
            // The solve was redone by the QR fallback plan: replay that one (same graph, so the
            // same layout of the graph's own factors).
            let (Some(plan), Some(fws), Some(frws)) = (
                self.fallback.as_deref(),
                ws.fallback.as_deref(),
                rws.fallback.as_deref_mut(),
            ) else {
                return Err(ElimError::Unsupported("no fallback workspace".into()));
            };
            frws.r[..rws.original_len].copy_from_slice(&rws.r[..rws.original_len]);
            plan.solve_rhs_into(values, fws, frws)?;
            rws.x.copy_from_slice(&frws.x);
            return Ok(());
        }
        let locs = match (ws.factored, ws.compiled, rws.locs_compiled.as_ref()) {
            (true, false, _) => &rws.locs_general,
            (true, true, Some(l)) => l,
            _ => {
                return Err(ElimError::Unsupported(
                    "many right-hand sides need the factors of a successful solve with \
                     keep_factors on (and no QR fallback)"
                        .into(),
                ))
            }
        };
        #[cfg(debug_assertions)]
        if rws.sparse {
            // The caller wrote no entry outside the declared pattern (they are read as zeros,
            // the widened columns included): `declared_runs` are ascending ranges of `r`.
            let mut ranges = rws.declared_runs.iter().peekable();
            for (e, v) in rws.r[..rws.original_len].iter().enumerate() {
                while ranges.next_if(|&&(_, hi)| hi <= e).is_some() {}
                let declared = ranges.peek().is_some_and(|&&(lo, _)| lo <= e);
                let f = rws.factor_off.partition_point(|&o| o <= e) - 1;
                debug_assert!(
                    *v == 0.0 || declared,
                    "right-hand side of factor {f}, column {}: {v} outside the pattern",
                    (e - rws.factor_off[f]) % rws.k
                );
            }
        }
        // The blocks the compiled executor did not write are the values' own (its
        // copy-on-write storage); the general executor's are in its arena.
        let a = if ws.compiled { values } else { &ws.arena[..] };
        let fa = &ws.fast_arena[..];
        let k = rws.k;
        let nf = self.factors.len();
        // Invariant: every block of `r` and of `x` is zero outside its runs, and on the columns
        // its runs hold only by the widening to groups of four (`set_rhs_sparsity`). They are
        // zero when made (and after `set_rhs_sparsity`), the caller writes the graph's blocks on
        // their pattern only, every operation acts on each column alone (a column zero in all
        // its inputs stays zero while the blocks of `A` are finite; a caller that gets
        // non-finite results calls `RhsWorkspace::reset`), and every operation below writes
        // the runs of the block it writes only:
        // a substitution's destination — in its source's block — on the source's runs and the
        // columns it gains (zeroed by `clear_rhs`, the union of the chain's patterns), a
        // conditional's `C` on its runs (a substitution's is its pivot's block, a stacked step's
        // columns outside them are zero: QR of zero columns). Whatever the operations read
        // outside the runs of a block — the back-substitution's copy of `C` and its products
        // of `X`, on padded runs — is therefore zero. With columns declared not needed
        // (`set_rhs_solution_columns`) the statement holds for `X` on the needed columns of
        // each conditional: its products also write the columns their parent has beyond them,
        // and those hold no meaning; but every operation acts on each column alone, and a
        // parent needs every column its dependents need, so what a needed column reads is
        // right.
        let (runs, runs_off) = (&rws.runs[..], &rws.runs_off[..]);
        let r = &mut rws.r[..];
        // The plan factors' blocks come first, the conditionals' `C` (and the scratch) after.
        let fac_end = rws.factor_off[nf];
        for op in &rws.fwd {
            let s = op.s as usize;
            if op.kind != FwdKind::Step {
                program::run_target::<FMA>(op, &rws.fwd_runs, r, a, fa, locs, k);
                continue;
            }
            let step = &self.steps[s];
            let cond = &self.conditionals[s];
            let d = cond.dim;
            let goff = rws.gain_off[s];
            let (pivot, lu) = match &step.num {
                NumStep::Subst { pivot, lu, .. } => (pivot, lu),
                NumStep::Dense(ds) => {
                    if ds.r_s > 0 || ds.r_h < d {
                        return Err(ElimError::Unsupported(format!(
                            "many right-hand sides through a step with soft rows (eliminating {})",
                            self.var_names[cond.frontal.0]
                        )));
                    }
                    let at = DenseAt {
                        goff,
                        so: rws.scratch_off,
                        block_off: &rws.block_off,
                        runs,
                        runs_off,
                    };
                    self.dense_rhs(a, ds, d, &at, k, r);
                    continue;
                }
            };
            let pf = &self.factors[*pivot];
            let poff = rws.block_off[*pivot];
            let c_runs = runs_of(runs, runs_off, nf + s);
            match lu {
                // A substitution's C = σ R_pivot is read in place (`c_at`): no step operation is
                // lowered for it.
                None => {}
                Some(_) if d <= 6 => {
                    // P A_x = L U in registers, then C = U⁻¹ L⁻¹ P R_pivot on the pivot's runs.
                    let pa = block(a, fa, locs.piv[s]);
                    let Some((lu, perm)) = lu_small(pa, pf.rows, d) else {
                        return Err(ElimError::RankDeficient {
                            variables: vec![self.var_names[cond.frontal.0].clone()],
                        });
                    };
                    let (fac, gains) = r.split_at_mut(fac_end);
                    let (cb, pb) = (&mut gains[goff - fac_end..][..d * k], &fac[poff..][..d * k]);
                    match d {
                        6 => lu_solve_runs::<6>(&lu, &perm, pb, cb, k, c_runs),
                        3 => lu_solve_runs::<3>(&lu, &perm, pb, cb, k, c_runs),
                        1 => lu_solve_runs::<1>(&lu, &perm, pb, cb, k, c_runs),
                        2 => lu_solve_runs::<2>(&lu, &perm, pb, cb, k, c_runs),
                        4 => lu_solve_runs::<4>(&lu, &perm, pb, cb, k, c_runs),
                        _ => lu_solve_runs::<5>(&lu, &perm, pb, cb, k, c_runs),
                    }
                }
                Some(_) => {
                    // Larger pivots: [A_x | R_pivot] row-major in the scratch, LU with partial pivoting,
                    // then C = U⁻¹ (L⁻¹ P R); the R part on the pivot's runs only.
                    let so = rws.scratch_off;
                    let w = d + k;
                    let pa = block(a, fa, locs.piv[s]);
                    for i in 0..d {
                        for j in 0..d {
                            r[so + i * w + j] = pa[j * pf.rows + i];
                        }
                        for &(lo, hi) in c_runs {
                            let (lo, hi) = (lo as usize, hi as usize);
                            r.copy_within(
                                poff + i * k + lo..poff + i * k + hi,
                                so + i * w + d + lo,
                            );
                        }
                    }
                    for c in 0..d {
                        let p = (c..d)
                            .max_by(|&i, &j| {
                                r[so + i * w + c].abs().total_cmp(&r[so + j * w + c].abs())
                            })
                            .expect("non-empty");
                        if r[so + p * w + c] == 0.0 {
                            return Err(ElimError::RankDeficient {
                                variables: vec![self.var_names[cond.frontal.0].clone()],
                            });
                        }
                        if p != c {
                            for j in 0..w {
                                r.swap(so + c * w + j, so + p * w + j);
                            }
                        }
                        let piv = r[so + c * w + c];
                        for i in c + 1..d {
                            let l = r[so + i * w + c] / piv;
                            if l != 0.0 {
                                for j in c + 1..d {
                                    r[so + i * w + j] -= l * r[so + c * w + j];
                                }
                                for &(lo, hi) in c_runs {
                                    for j in d + lo as usize..d + hi as usize {
                                        r[so + i * w + j] -= l * r[so + c * w + j];
                                    }
                                }
                            }
                        }
                    }
                    for i in (0..d).rev() {
                        let inv = 1.0 / r[so + i * w + i];
                        for &(lo, hi) in c_runs {
                            for c in lo as usize..hi as usize {
                                let mut v = r[so + i * w + d + c];
                                for j in i + 1..d {
                                    v -= r[so + i * w + j] * r[goff + j * k + c];
                                }
                                r[goff + i * k + c] = v * inv;
                            }
                        }
                    }
                }
            }
        }
        // Back-substitution, parents before children: X_x = σ C − Σ σ_K K_v X_v, lowered
        // (`program.rs`). Invariant: `X_x = σ C` on the (padded) columns of X reads zeros outside
        // C's own columns, as every block of `r` is zero outside its runs (a substitution's C is
        // its pivot's block); the parents' rows are read padded (`X_v` is zero outside its runs).
        program::run_back::<FMA>(&rws.back, &rws.back_runs, &mut rws.x, r, a, fa, locs, k);
        Ok(())
    }
}

/// Where [`Plan::dense_rhs`] finds its blocks: the conditional's `C`, the scratch, the factors'
/// blocks and their column runs.
struct DenseAt<'a> {
    goff: usize,
    so: usize,
    block_off: &'a [usize],
    runs: &'a [(u32, u32)],
    runs_off: &'a [usize],
}

impl Plan {
    /// The rhs part of a stacked step with hard rows only: `[A_x | R]` of the gathered factors
    /// (the frontal columns from the arena, the `k` right-hand sides from `r`) in the scratch
    /// (column-major `r_h × (d + k)`), the same Householder QR as the solve (so the same `Q`),
    /// then `C = R_x⁻¹ (Qᵀ R)[..d]` and the produced hard factor's rhs `(Qᵀ R)[d..]`.
    fn dense_rhs(
        &self,
        a: &[f64],
        ds: &crate::plan::DenseStep,
        d: usize,
        at: &DenseAt,
        k: usize,
        r: &mut [f64],
    ) {
        let (goff, so, block_off) = (at.goff, at.so, at.block_off);
        let rh = ds.r_h;
        let rhs_col = ds.ncols - 1;
        r[so..so + rh * (d + k)].fill(0.0);
        for e in &ds.asm {
            let fi = &self.factors[e.factor];
            for &(sc, dc) in &e.pairs {
                if dc < d {
                    let s = fi.offset + sc * fi.rows;
                    for i in 0..fi.rows {
                        r[so + e.row + i + dc * rh] = a[s + i];
                    }
                } else if dc == rhs_col {
                    // The factor's columns only (outside them its block holds no value).
                    let fo = block_off[e.factor];
                    for &(lo, hi) in runs_of(at.runs, at.runs_off, e.factor) {
                        for i in 0..fi.rows {
                            for c in lo as usize..hi as usize {
                                r[so + e.row + i + (d + c) * rh] = r[fo + i * k + c];
                            }
                        }
                    }
                }
            }
        }
        crate::kernels::householder_qr(r, so, rh, 0, rh, 0, d, d + k);
        for c in 0..k {
            for i in (0..d).rev() {
                let mut v = r[so + i + (d + c) * rh];
                for j in i + 1..d {
                    v -= r[so + i + j * rh] * r[goff + j * k + c];
                }
                r[goff + i * k + c] = v / r[so + i + i * rh];
            }
        }
        if let Some(f) = ds.out_hard {
            let fo = block_off[f];
            for i in 0..rh - d {
                for c in 0..k {
                    r[fo + i * k + c] = r[so + d + i + (d + c) * rh];
                }
            }
        }
    }
}

impl Workspace {
    /// Keep the eliminated factors of every solve in this workspace, as
    /// [`Plan::solve_rhs_into`] needs (the compiled executor keeps them in its own storage, the
    /// general executor in its arena; the blocks the compiled executor leaves unchanged are read
    /// from the values passed to `solve_rhs_into`). Off by default.
    pub fn set_keep_factors(&mut self, on: bool) {
        self.keep_factors = on;
    }
}

#[cfg(test)]
mod tests {
    use super::widen4;

    /// A group of four columns with one set is set whole; empty groups stay empty; the last
    /// group is cut at the mask's length.
    #[test]
    fn widen4_sets_whole_groups() {
        let (t, f) = (true, false);
        let mask = [f, f, t, f, f, f, f, f, t];
        assert_eq!(widen4(&mask), vec![t, t, t, t, f, f, f, f, t]);
        assert_eq!(widen4(&[f, f, f]), vec![f, f, f]);
        assert_eq!(widen4(&[f, f, f, f, t, f]), vec![f, f, f, f, t, t]);
    }
}
