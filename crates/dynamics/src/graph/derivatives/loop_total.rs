//! Derivatives of closed loops along the independent coordinates.
//!
//! A loop problem takes all tree coordinates `q`, `q̇` as given and consistent (closed at
//! position and velocity level); perturbing one of them alone opens the loops. The plan's
//! right-hand-side pass gives the partial derivatives `P_q`, `P_q̇` with respect to every tree
//! coordinate (the factors as functions of all of them); this module turns them into total
//! derivatives along the **independent coordinates** `I`, the dependent ones `D` (and the loop
//! joint coordinates `θ`) following the closures:
//!
//! ```text
//! velocity closure  G_I q̇_I + G_D q̇_D + G_θ θ̇ = 0          (G = the q̇ columns of S ∂r)
//! position closure  G_I dq_I + G_D dq_D + G_θ dθ = 0        (the same tangent Jacobian)
//! [dq_D; dθ]  = K dq_I,         K = −[G_D G_θ]⁺ G_I
//! [dq̇_D; dθ̇] = −[G_D G_θ]⁺ H dq,   dq = e_I + E_D K_D       (q̇_I held, q̇_D re-closed)
//! d x/d q_I = P_q dq + P_q̇ E_D dq̇_D,      d x/d q̇_I = P_q̇ (e_I + E_D K_D)
//! ```
//!
//! (`H = ∂(S r)/∂q` at fixed `q̇`, see [`super::closures`]). The columns of the dependent
//! coordinates are zero. The known columns stay partial derivatives: with at most as many
//! given accelerations as the mobility every given value is a free input; with more, the
//! surplus ones follow the closure and their columns are zero ([`super::min_norm`]).
//!
//! **Which coordinates are independent.** The floating base's 6 (if any) always; the loop
//! joint coordinates `θ` never; the tree joints from the **last to the first** become dependent
//! while their column of `G` raises the rank of the dependent set (Gram–Schmidt, relative
//! tolerance `1e-9`), so the independent ones are the earliest joints (for a four-bar, the
//! crank: joint 0). [`super::DerivativeWorkspace::set_independent`] chooses them instead (e.g.
//! the two cranks of a five-bar); the others (with `θ`) must then close the loops: their columns
//! of `G` independent and spanning it, else [`DynamicsError::Unsupported`].
//! [`Derivatives::independent`] lists them.
//!
//! **No allocation.** The greedy choice is a modified Gram–Schmidt that keeps its coefficients:
//! the dependent columns are `G_dep = Q R` (`Q` orthonormal, `R` upper triangular with diagonal
//! above the rank tolerance, so `G_dep` has full column rank), and `[G_D G_θ]⁺ b = R⁻¹ Qᵀ b` is
//! its least-squares solution (the same as the pseudo-inverse's for a full column rank). Every
//! buffer ([`TotalWorkspace`]) is sized with the closure workspace, once per plan.

use super::closures::ClosureWorkspace;
use super::Derivatives;
use crate::graph::DynamicsPlan;
use crate::DynamicsError;
use nalgebra::DMatrix;

/// Relative tolerance of the rank test of the closure Jacobian's columns.
const RANK_TOL: f64 = 1e-9;

/// Buffers of [`DynamicsPlan::total_loop_derivatives`] (inside the closure workspace), sized
/// once by [`TotalWorkspace::shape`]: nothing is allocated per call.
#[derive(Clone, Debug, Default)]
pub(super) struct TotalWorkspace {
    /// The candidate columns of `G` in the order they are tried, and the dependent ones chosen.
    cand: Vec<usize>,
    dep: Vec<usize>,
    /// `Q` and `R` of `G_dep = Q R` (`rows × rows` each, column-major; `R[(a, c)]` at
    /// `c · rows + a`).
    qb: Vec<f64>,
    rr: Vec<f64>,
    /// One column of `rows` entries (a right-hand side being projected).
    v: Vec<f64>,
    /// `K` (`r × m`, column `i` at `i · rows`) and `[dq̇_D; dθ̇]` (same layout).
    kmat: Vec<f64>,
    dqd_dep: Vec<f64>,
    /// `dq = e_I + E_D K_D` and `E_D dq̇_D` (`nv × m`, in `nv × nv`).
    dq: DMatrix<f64>,
    dqd: DMatrix<f64>,
    /// The total derivatives before they replace the partial ones (`rows of x × m`).
    tq: DMatrix<f64>,
    tqd: DMatrix<f64>,
}

impl TotalWorkspace {
    /// Sizes the buffers for `rows` closure rows, `cols` columns of `G` (`nv` + movable loop
    /// joints) and `out_rows` rows of the largest matrix made total (allocates only when a
    /// size changes).
    pub(super) fn shape(&mut self, rows: usize, nv: usize, cols: usize, out_rows: usize) {
        if self.qb.len() != rows * rows || self.kmat.len() != rows * nv {
            self.qb = vec![0.0; rows * rows];
            self.rr = vec![0.0; rows * rows];
            self.v = vec![0.0; rows];
            self.kmat = vec![0.0; rows * nv];
            self.dqd_dep = vec![0.0; rows * nv];
        }
        // Candidates: every column, and with chosen coordinates the chosen ones once more.
        // (`reserve` counts from the current length.)
        self.cand
            .reserve((cols + nv).saturating_sub(self.cand.len()));
        self.dep.reserve(rows.saturating_sub(self.dep.len()));
        if self.dq.shape() != (nv, nv) {
            self.dq = DMatrix::zeros(nv, nv);
            self.dqd = DMatrix::zeros(nv, nv);
        }
        if self.tq.shape() != (out_rows, nv) {
            self.tq = DMatrix::zeros(out_rows, nv);
            self.tqd = DMatrix::zeros(out_rows, nv);
        }
    }
}

/// `x = R⁻¹ Qᵀ b` (the first `r` entries of `x`), the least-squares solution of `G_dep x = b`
/// for `G_dep = Q R` (module docs); `b` (`rows`) is projected in place (modified Gram–Schmidt).
fn ls_solve(qb: &[f64], rr: &[f64], rows: usize, r: usize, b: &mut [f64], x: &mut [f64]) {
    for a in 0..r {
        let qa = &qb[a * rows..(a + 1) * rows];
        let y: f64 = b.iter().zip(qa).map(|(u, w)| u * w).sum();
        b.iter_mut().zip(qa).for_each(|(u, w)| *u -= y * w);
        x[a] = y;
    }
    for a in (0..r).rev() {
        let mut s = x[a];
        for c in a + 1..r {
            s -= rr[c * rows + a] * x[c];
        }
        x[a] = s / rr[a * rows + a];
    }
}

/// Replaces the partial derivatives `pq`, `pqd` (`rows × nv`) by the total ones along the
/// independent coordinates `indep` (`d x/d q_I = P_q dq + P_q̇ dq̇`, `d x/d q̇_I = P_q̇ dq`; the
/// other columns zero), through the buffers `tq`, `tqd`.
fn make_total(
    pq: &mut DMatrix<f64>,
    pqd: &mut DMatrix<f64>,
    indep: &[usize],
    dq: &DMatrix<f64>,
    dqd: &DMatrix<f64>,
    tq: &mut DMatrix<f64>,
    tqd: &mut DMatrix<f64>,
) {
    let (rows, nv) = pq.shape();
    for (i, _) in indep.iter().enumerate() {
        for row in 0..rows {
            let (mut sq, mut sqd) = (0.0, 0.0);
            for c in 0..nv {
                sq += pq[(row, c)] * dq[(c, i)] + pqd[(row, c)] * dqd[(c, i)];
                sqd += pqd[(row, c)] * dq[(c, i)];
            }
            tq[(row, i)] = sq;
            tqd[(row, i)] = sqd;
        }
    }
    pq.fill(0.0);
    pqd.fill(0.0);
    for (i, &c) in indep.iter().enumerate() {
        for row in 0..rows {
            pq[(row, c)] = tq[(row, i)];
            pqd[(row, c)] = tqd[(row, i)];
        }
    }
}

impl DynamicsPlan {
    /// Turns the partial derivatives in `d` into total derivatives along the independent
    /// coordinates (module docs) and sets [`Derivatives::independent`], from the velocity
    /// closure's Jacobian `cw.g` (`q̇` columns, then `θ̇` columns), its derivative along `q`
    /// `cw.h` and the chosen coordinates `cw.chosen`. Allocates nothing (but an error's text).
    pub(super) fn total_loop_derivatives(
        &self,
        cw: &mut ClosureWorkspace,
        d: &mut Derivatives,
    ) -> Result<(), DynamicsError> {
        self.choose_independent(cw, d)?;
        let nv = self.graph.robot.nv();
        let (gm, hm, tw) = (&cw.g, &cw.h, &mut cw.total);
        let rows = gm.nrows();
        let dep = &tw.dep;
        let indep = &d.independent;
        let (r, m) = (dep.len(), indep.len());
        // K = −G_dep⁺ G_I, and dq = e_I + E_D K_D.
        tw.dq.fill(0.0);
        for (i, &ci) in indep.iter().enumerate() {
            tw.v.iter_mut()
                .zip(gm.column(ci).iter())
                .for_each(|(x, y)| *x = *y);
            let x = &mut tw.kmat[i * rows..i * rows + r];
            ls_solve(&tw.qb, &tw.rr, rows, r, &mut tw.v, x);
            x.iter_mut().for_each(|k| *k = -*k);
            tw.dq[(ci, i)] = 1.0;
            for (a, &c) in dep.iter().enumerate() {
                if c < nv {
                    tw.dq[(c, i)] = x[a];
                }
            }
        }
        // [dq̇_D; dθ̇] = −G_dep⁺ H dq.
        tw.dqd.fill(0.0);
        for i in 0..m {
            for row in 0..rows {
                tw.v[row] = (0..nv).map(|c| hm[(row, c)] * tw.dq[(c, i)]).sum();
            }
            let x = &mut tw.dqd_dep[i * rows..i * rows + r];
            ls_solve(&tw.qb, &tw.rr, rows, r, &mut tw.v, x);
            for (a, &c) in dep.iter().enumerate() {
                if c < nv {
                    tw.dqd[(c, i)] = -x[a];
                }
            }
        }
        let indep = &d.independent;
        make_total(
            &mut d.d_solved_d_q,
            &mut d.d_solved_d_qd,
            indep,
            &tw.dq,
            &tw.dqd,
            &mut tw.tq,
            &mut tw.tqd,
        );
        make_total(
            &mut d.d_loop_wrench_d_q,
            &mut d.d_loop_wrench_d_qd,
            indep,
            &tw.dq,
            &tw.dqd,
            &mut tw.tq,
            &mut tw.tqd,
        );
        Ok(())
    }

    /// The greedy choice of the independent coordinates (module docs): sets
    /// [`Derivatives::independent`] and the factorisation `G_dep = Q R` of the dependent
    /// columns in `cw.total`, from `cw.g` and the chosen coordinates `cw.chosen`. Allocates
    /// nothing (but an error's text).
    pub(super) fn choose_independent(
        &self,
        cw: &mut ClosureWorkspace,
        d: &mut Derivatives,
    ) -> Result<(), DynamicsError> {
        let g = &self.graph;
        let nv = g.robot.nv();
        let ov = nv - g.robot.dof();
        let (gm, chosen, tw) = (&cw.g, cw.chosen.as_deref(), &mut cw.total);
        let rows = gm.nrows();
        let scale = gm.amax().max(f64::MIN_POSITIVE);
        let bad = |why: String| {
            DynamicsError::Unsupported(format!("derivatives of robot \"{}\": {why}", g.robot.name))
        };
        // Greedy choice of the dependent columns: θ first, then tree joints from the last (or
        // the complement of the chosen independent ones, then the chosen ones to test that the
        // rest spans G).
        tw.cand.clear();
        match chosen {
            None => tw.cand.extend((nv..gm.ncols()).chain((ov..nv).rev())),
            Some(ind) => {
                if let Some(&c) = ind.iter().find(|&&c| c >= nv) {
                    return Err(bad(format!(
                        "independent coordinate {c} out of range (nv = {nv})"
                    )));
                }
                if (0..ov).any(|c| !ind.contains(&c)) {
                    return Err(bad(
                        "a floating base's 6 coordinates are always independent".into(),
                    ));
                }
                let rest = (ov..nv).rev().filter(|c| !ind.contains(c));
                tw.cand
                    .extend((nv..gm.ncols()).chain(rest).chain(ind.iter().copied()));
            }
        }
        tw.dep.clear();
        for &c in &tw.cand {
            let r = tw.dep.len();
            let v = &mut tw.v;
            v.iter_mut()
                .zip(gm.column(c).iter())
                .for_each(|(x, y)| *x = *y);
            for a in 0..r {
                let qa = &tw.qb[a * rows..(a + 1) * rows];
                let p: f64 = v.iter().zip(qa).map(|(x, y)| x * y).sum();
                v.iter_mut().zip(qa).for_each(|(x, y)| *x -= p * y);
                tw.rr[r * rows + a] = p;
            }
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm > RANK_TOL * scale {
                tw.qb[r * rows..(r + 1) * rows]
                    .iter_mut()
                    .zip(v.iter())
                    .for_each(|(q, x)| *q = x / norm);
                tw.rr[r * rows + r] = norm;
                tw.dep.push(c);
            }
            if tw.dep.len() == rows {
                break;
            }
        }
        let dep = &tw.dep;
        let indep = &mut d.independent;
        indep.clear();
        indep.extend((0..nv).filter(|c| !dep.contains(c)));
        if let Some(ind) = chosen {
            // The chosen set (duplicates aside) must be the independent set found.
            let same =
                ind.iter().all(|c| indep.contains(c)) && indep.iter().all(|c| ind.contains(c));
            if !same {
                return Err(bad(format!(
                    "the coordinates {ind:?} are not a set of independent coordinates of the \
                     loops (the others must close them: their closure Jacobian columns \
                     independent and spanning it; {} closure rows of rank {})",
                    rows,
                    dep.len()
                )));
            }
        }
        Ok(())
    }
}
