//! Numeric elimination: executes a [`Plan`] on a value arena.

use crate::fast::RunIo;
use crate::graph::FactorKind;
use crate::kernels::{
    apply_q, at, gemm_sub, householder_qr, lq_right, lu_in_place, rank_ok, triangular_solve,
    Triangle, LU_PIVOT_TOL,
};
use crate::plan::{DenseStep, NumStep, Plan};
use crate::ElimError;

fn amax(x: &[f64]) -> f64 {
    x.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// The largest value of the magnitude slots `slots`.
fn max_mag(a: &[f64], slots: &[usize]) -> f64 {
    slots.iter().fold(0.0f64, |m, &s| m.max(a[s]))
}

/// Preallocated numeric storage of one [`Plan`]: a copy of the values, every intermediate
/// factor, every conditional and the dense scratch, in one flat arena.
#[derive(Debug, Clone)]
pub struct Workspace {
    /// The id of the [`Plan`] it was made for.
    plan_id: u64,
    pub(crate) arena: Vec<f64>,
    pub(crate) fast_arena: Vec<f64>,
    pub(crate) fallback: Option<Box<Workspace>>,
    pub(crate) lu_fallbacks: usize,
    pub(crate) soft_residual_sq: f64,
    /// Keep the eliminated factors of every solve for [`Plan::solve_rhs_into`] (see
    /// `multi_rhs.rs`, which reads the blocks the compiled executor left unchanged from the
    /// caller's values).
    pub(crate) keep_factors: bool,
    /// Whether the last solve left its factors (no fallback): in the arena (general executor)
    /// or, with `compiled`, in the compiled executor's storage.
    pub(crate) factored: bool,
    /// The last solve ran the compiled executor (its factors in its own storage, the unchanged
    /// blocks in the caller's values).
    pub(crate) compiled: bool,
}

impl Workspace {
    /// How many dense LU pivots of the last solve were singular and fell back to QR.
    pub fn lu_fallbacks(&self) -> usize {
        self.lu_fallbacks
    }
    /// Squared norm of the soft leftover rows of the last solve (the least-squares residual
    /// that no variable can reduce).
    pub fn soft_residual_sq(&self) -> f64 {
        self.soft_residual_sq
    }
}

impl Plan {
    /// A workspace for this plan; everything [`Plan::solve_into`] needs.
    pub fn new_workspace(&self) -> Workspace {
        Workspace {
            plan_id: self.id,
            arena: vec![0.0; self.arena_len],
            fast_arena: vec![0.0; self.fast.as_ref().map_or(0, |f| f.arena_len)],
            fallback: self.fallback.as_ref().map(|f| Box::new(f.new_workspace())),
            lu_fallbacks: 0,
            soft_residual_sq: 0.0,
            keep_factors: false,
            factored: false,
            compiled: false,
        }
    }

    /// Whether `ws` was made by this plan ([`Plan::new_workspace`] of this plan or of a clone)
    /// and its buffers, the fallback's included, have this plan's sizes: the precondition of
    /// every read and write of [`Plan::solve_into`] (the compiled executor addresses its arena
    /// with unchecked offsets computed at plan time).
    pub(crate) fn check_workspace(&self, ws: &Workspace) -> Result<(), ElimError> {
        let fast_len = self.fast.as_ref().map_or(0, |f| f.arena_len);
        let fits = ws.plan_id == self.id
            && ws.arena.len() == self.arena_len
            && ws.fast_arena.len() == fast_len;
        if !fits {
            return Err(ElimError::ForeignWorkspace { what: "workspace" });
        }
        match (&self.fallback, &ws.fallback) {
            (None, None) => Ok(()),
            (Some(p), Some(w)) => p.check_workspace(w),
            _ => Err(ElimError::ForeignWorkspace { what: "workspace" }),
        }
    }

    /// The numeric conditional `k` of the last solve with `ws`: the column-major
    /// `d × (m + 1)` matrix `[K | c]` of `frontal = c − K · parents` (parents stacked in the
    /// order of [`crate::Conditional::parents`]), as the general executor computes it (`None`
    /// if `k` is not a step of the plan or `ws` is not this plan's workspace).
    pub fn conditional_gain<'w>(&self, ws: &'w Workspace, k: usize) -> Option<&'w [f64]> {
        let c = self.conditionals.get(k)?;
        self.check_workspace(ws).ok()?;
        ws.arena
            .get(c.offset..c.offset + c.dim * (c.parent_cols.len() + 1))
    }

    fn names_of(&self, step: usize) -> Vec<String> {
        let c = &self.conditionals[step];
        std::iter::once(c.frontal)
            .chain(c.parents.iter().copied())
            .map(|v| self.var_names[v.0].clone())
            .collect()
    }

    /// Solves the graph for the values in `values` (from [`crate::Graph::new_values`], refilled
    /// by the caller), writing the flat solution (see [`crate::Graph::var_offset`]).
    ///
    /// Hard rows hold exactly; soft rows are minimised in the least-squares sense subject to
    /// them. Allocates nothing.
    ///
    /// `ws` must come from this plan's [`Plan::new_workspace`] (or a clone's): a workspace of
    /// another plan is an [`ElimError::ForeignWorkspace`] error, checked in every build,
    /// before anything is read or written; `values` and `solution` of other lengths are
    /// [`ElimError::SizeMismatch`] errors.
    pub fn solve_into(
        &self,
        values: &[f64],
        ws: &mut Workspace,
        solution: &mut [f64],
    ) -> Result<(), ElimError> {
        let check = |what, expected, got| {
            if expected == got {
                Ok(())
            } else {
                Err(ElimError::SizeMismatch {
                    what,
                    expected,
                    got,
                })
            }
        };
        check("values", self.values_len, values.len())?;
        check("solution", self.solution_len, solution.len())?;
        self.check_workspace(ws)?;
        ws.lu_fallbacks = 0;
        ws.soft_residual_sq = 0.0;
        ws.factored = false;
        ws.compiled = false;
        if let Some(fast) = &self.fast {
            if fast.run(RunIo {
                values,
                arena: &mut ws.fast_arena,
                solution,
                consistency_tol: self.consistency_tol,
                soft_residual_sq: &mut ws.soft_residual_sq,
            }) {
                if ws.keep_factors {
                    // The replay reads the values' own blocks from the caller's values
                    // (`Plan::solve_rhs_into`).
                    ws.factored = true;
                    ws.compiled = true;
                }
                return Ok(());
            }
            ws.soft_residual_sq = 0.0;
        }
        let a = &mut ws.arena[..];
        a[..values.len()].copy_from_slice(values);
        // Magnitudes of the original blocks: their largest entry (±I: 1).
        for fi in self.factors.iter() {
            if !matches!(fi.origin, crate::plan::FactorOrigin::Original(_)) {
                break;
            }
            for (i, (&c, kind)) in fi.col_of.iter().zip(&fi.block_kinds).enumerate() {
                a[fi.mag_off + i] = if kind.sign().is_some() {
                    1.0
                } else {
                    let dim = self.var_dims[fi.vars[i].0];
                    let s = at(fi.offset, fi.rows, 0, c);
                    amax(&a[s..s + fi.rows * dim])
                };
            }
        }
        for (k, step) in self.steps.iter().enumerate() {
            let cond = &self.conditionals[k];
            let d = cond.dim;
            let goff = cond.offset;
            match &step.num {
                NumStep::Subst {
                    sign,
                    pivot,
                    lu,
                    gcopy,
                    targets,
                    x_mag,
                    gain_blocks,
                } => {
                    let pf = &self.factors[*pivot];
                    for &(sc, gc) in gcopy {
                        let s = at(pf.offset, pf.rows, 0, sc);
                        let g = goff + gc * d;
                        for i in 0..d {
                            a[g + i] = sign * a[s + i];
                        }
                    }
                    if let Some(xcol) = lu {
                        // Gains G = A_x⁻¹ [A_sep | b] by LU with partial pivoting of the
                        // pivot's x-block, assembled as [A_x | G] in the scratch.
                        let so = self.scratch_off;
                        let nb = gcopy.len();
                        for j in 0..d {
                            let s = at(pf.offset, pf.rows, 0, xcol + j);
                            a.copy_within(s..s + d, so + j * d);
                        }
                        a.copy_within(goff..goff + d * nb, so + d * d);
                        if !lu_in_place(a, so, d, d, d + nb, LU_PIVOT_TOL) {
                            // Present in both (LU plans have one; `check_workspace`).
                            let (Some(fallback), Some(fws)) =
                                (self.fallback.as_deref(), ws.fallback.as_deref_mut())
                            else {
                                return Err(ElimError::ForeignWorkspace { what: "workspace" });
                            };
                            fallback.solve_into(values, fws, solution)?;
                            ws.lu_fallbacks = 1 + fws.lu_fallbacks;
                            ws.soft_residual_sq = fws.soft_residual_sq;
                            return Ok(());
                        }
                        let min_pivot =
                            (0..d).fold(f64::INFINITY, |m, i| m.min(a[so + i + i * d].abs()));
                        if !rank_ok(min_pivot, a[*x_mag]) {
                            return Err(ElimError::RankDeficient {
                                variables: self.names_of(k),
                            });
                        }
                        triangular_solve(Triangle::Upper, a, so, d, 0, 0, d, d, nb, goff, d, 0);
                    }
                    for t in targets {
                        let sf = &self.factors[t.src];
                        let df = &self.factors[t.dst];
                        let r = sf.rows;
                        // Magnitudes: max(kept block, |A_x| |gain|) per updated block.
                        let xm = match t.ax {
                            Some(_) => 1.0,
                            None => {
                                let s = at(sf.offset, r, 0, t.xcol);
                                amax(&a[s..s + r * d])
                            }
                        };
                        for &(dm, sm, pi) in &t.mags {
                            let kept = sm.map_or(0.0, |s| a[s]);
                            let added = pi.map_or(0.0, |i| {
                                let (c, n) = gain_blocks[i];
                                xm * amax(&a[goff + c * d..goff + (c + n) * d])
                            });
                            a[dm] = kept.max(added);
                        }
                        a[df.offset..df.offset + r * (df.cols + 1)].fill(0.0);
                        for &(sc, dc) in &t.copies {
                            let s = at(sf.offset, r, 0, sc);
                            let dd = at(df.offset, r, 0, dc);
                            a.copy_within(s..s + r, dd);
                        }
                        match t.ax {
                            Some(s) => {
                                for &(gc, dc) in &t.updates {
                                    let g = goff + gc * d;
                                    let dd = at(df.offset, r, 0, dc);
                                    for i in 0..r {
                                        a[dd + i] -= s * a[g + i];
                                    }
                                }
                            }
                            None => {
                                for &(gc, dc) in &t.updates {
                                    gemm_sub(
                                        a,
                                        r,
                                        d,
                                        1,
                                        (df.offset, r, 0, dc),
                                        (sf.offset, r, 0, t.xcol),
                                        (goff + gc * d, d),
                                    );
                                }
                            }
                        }
                    }
                }
                NumStep::Dense(ds) => {
                    self.dense_step(a, ds, d, goff)
                        .map_err(|()| ElimError::RankDeficient {
                            variables: self.names_of(k),
                        })?;
                }
            }
        }
        // Back-substitution in reverse elimination order: parents are eliminated later, hence
        // already solved.
        for c in self.conditionals.iter().rev() {
            let d = c.dim;
            let fo = c.frontal_offset;
            let gc = c.offset + c.parent_cols.len() * d;
            solution[fo..fo + d].copy_from_slice(&a[gc..gc + d]);
            for (j, &pc) in c.parent_cols.iter().enumerate() {
                let s = solution[pc];
                if s != 0.0 {
                    let g = c.offset + j * d;
                    for i in 0..d {
                        solution[fo + i] -= a[g + i] * s;
                    }
                }
            }
        }
        // Leftover rows: soft ones are the residual, hard ones must vanish.
        let mut tol = None;
        for &f in &self.leftovers {
            let fi = &self.factors[f];
            let rhs = &a[fi.offset..fi.offset + fi.rows];
            let norm_sq: f64 = rhs.iter().map(|v| v * v).sum();
            match fi.kind {
                FactorKind::Soft => ws.soft_residual_sq += norm_sq,
                FactorKind::Hard => {
                    let tol = *tol.get_or_insert_with(|| {
                        let mv = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                        let ms = solution.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                        self.consistency_tol * (1.0 + mv) * (1.0 + ms)
                    });
                    let residual = norm_sq.sqrt();
                    if residual.is_nan() || residual > tol {
                        return Err(ElimError::Inconsistent {
                            variables: self
                                .factor_sources(f)
                                .iter()
                                .map(|v| self.var_names[v.0].clone())
                                .collect(),
                            residual,
                        });
                    }
                }
            }
        }
        if solution.iter().any(|v| !v.is_finite()) {
            let mut bad = Vec::new();
            for c in &self.conditionals {
                let x = &solution[c.frontal_offset..c.frontal_offset + c.dim];
                if x.iter().any(|v| !v.is_finite()) {
                    bad.push(self.var_names[c.frontal.0].clone());
                }
            }
            return Err(ElimError::NonFinite { variables: bad });
        }
        ws.factored = true;
        Ok(())
    }

    /// Convenience: allocates a workspace and a solution and calls [`Plan::solve_into`].
    ///
    /// ```
    /// use fgdyn_elim::{ordering, BlockKind, FactorKind, Graph, OrderingMethod, Plan};
    /// // min ‖x‖² subject to x0 + x1 = 2: x = [1, 1].
    /// let mut g = Graph::new();
    /// let x = g.add_variable("x", 2);
    /// let c = g.add_factor(FactorKind::Hard, 1, &[(x, BlockKind::Dense)]).unwrap();
    /// let o = g.add_factor(FactorKind::Soft, 2, &[(x, BlockKind::Identity)]).unwrap();
    /// let mut v = g.new_values();
    /// v[g.block_range(c, 0)].copy_from_slice(&[1.0, 1.0]);
    /// v[g.rhs_range(c)][0] = 2.0;
    /// let _ = o; // objective rhs stays 0
    /// let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
    /// let sol = plan.solve(&v).unwrap();
    /// assert!((sol[0] - 1.0).abs() < 1e-12 && (sol[1] - 1.0).abs() < 1e-12);
    /// ```
    pub fn solve(&self, values: &[f64]) -> Result<Vec<f64>, ElimError> {
        let mut ws = self.new_workspace();
        let mut sol = vec![0.0; self.solution_len];
        self.solve_into(values, &mut ws, &mut sol)?;
        Ok(sol)
    }

    fn assemble(&self, a: &mut [f64], ds: &DenseStep) {
        let r = ds.r_h + ds.r_s;
        let so = self.scratch_off;
        a[so..so + r * ds.ncols].fill(0.0);
        for e in &ds.asm {
            let (row, pairs) = (&e.row, &e.pairs);
            let fi = &self.factors[e.factor];
            for &(sc, dc) in pairs {
                let s = at(fi.offset, fi.rows, 0, sc);
                a.copy_within(s..s + fi.rows, at(so, r, *row, dc));
            }
        }
    }

    /// Copies rows `row0 ..` of the stacked columns `d .. d + ncols_sep` and the rhs column
    /// into the output factor `out` (whose columns are those separator columns then `b`).
    fn copy_out(
        &self,
        a: &mut [f64],
        ds: &DenseStep,
        d: usize,
        out: Option<usize>,
        row0: usize,
        ncols_sep: usize,
    ) {
        if let Some(f) = out {
            let fi = &self.factors[f];
            let r = ds.r_h + ds.r_s;
            for j in 0..=ncols_sep {
                let src_col = if j == ncols_sep { ds.ncols - 1 } else { d + j };
                let s = at(self.scratch_off, r, row0, src_col);
                a.copy_within(s..s + fi.rows, at(fi.offset, fi.rows, 0, j));
            }
        }
    }

    /// One stacked step. `Err(())` means rank deficient.
    fn dense_step(&self, a: &mut [f64], ds: &DenseStep, d: usize, goff: usize) -> Result<(), ()> {
        let r = ds.r_h + ds.r_s;
        let so = self.scratch_off;
        let nb = ds.ncols - d;
        let (mag_hard, mag_soft) = (max_mag(a, &ds.x_mags_hard), max_mag(a, &ds.x_mags_soft));
        for (slot, srcs) in &ds.out_mags {
            a[*slot] = max_mag(a, srcs);
        }
        self.assemble(a, ds);
        if ds.r_h >= d {
            // x depends on the hard separator only: G = [K_h | c] (d × (m_h + 1)).
            let mh = ds.m_h;
            let rhs = ds.ncols - 1;
            let gc = goff + mh * d;
            let solve_g = |a: &mut [f64]| {
                triangular_solve(Triangle::Upper, a, so, r, 0, 0, d, d, mh, goff, d, 0);
                triangular_solve(Triangle::Upper, a, so, r, 0, 0, d, rhs, 1, gc, d, 0);
            };
            let substitute = |a: &mut [f64], row0: usize, nr: usize| {
                gemm_sub(a, nr, d, mh, (so, r, row0, d), (so, r, row0, 0), (goff, d));
                gemm_sub(a, nr, d, 1, (so, r, row0, rhs), (so, r, row0, 0), (gc, d));
            };
            let min_diag = householder_qr(a, so, r, 0, ds.r_h, 0, d, ds.ncols);
            if !rank_ok(min_diag, mag_hard) {
                return Err(());
            }
            solve_g(a);
            if ds.r_s > 0 {
                substitute(a, ds.r_h, ds.r_s);
            }
            self.copy_out(a, ds, d, ds.out_hard, d, mh);
            self.copy_out(a, ds, d, ds.out_soft, ds.r_h, nb - 1);
        } else {
            // Null-space method.
            let rh = ds.r_h;
            if rh > 0 {
                let min_diag = lq_right(a, so, r, rh, r, d, self.v_off, self.beta_off);
                if !rank_ok(min_diag, mag_hard) {
                    return Err(());
                }
                triangular_solve(Triangle::Lower, a, so, r, 0, 0, rh, d, nb, goff, d, 0);
                gemm_sub(a, ds.r_s, rh, nb, (so, r, rh, d), (so, r, rh, 0), (goff, d));
            }
            let ny = d - rh;
            let min_diag = householder_qr(a, so, r, rh, ds.r_s, rh, ny, ds.ncols);
            if !rank_ok(min_diag, mag_soft.max(mag_hard)) {
                return Err(());
            }
            triangular_solve(Triangle::Upper, a, so, r, rh, rh, ny, d, nb, goff, d, rh);
            if rh > 0 {
                apply_q(a, goff, d, nb, rh, self.v_off, self.beta_off);
            }
            self.copy_out(a, ds, d, ds.out_soft, d, nb - 1);
        }
        Ok(())
    }
}
