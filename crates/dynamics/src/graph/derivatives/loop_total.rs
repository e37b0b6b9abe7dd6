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
//! given accelerations as the mobility (checked) every given value is a free input.
//!
//! **Which coordinates are independent.** The floating base's 6 (if any) always; the loop
//! joint coordinates `θ` never; the tree joints from the **last to the first** become dependent
//! while their column of `G` raises the rank of the dependent set (Gram–Schmidt, relative
//! tolerance `1e-9`), so the independent ones are the earliest joints (for a four-bar, the
//! crank: joint 0). [`super::DerivativeWorkspace::set_independent`] chooses them instead (e.g.
//! the two cranks of a five-bar); the others (with `θ`) must then close the loops: their columns
//! of `G` independent and spanning it, else [`DynamicsError::Unsupported`].
//! [`Derivatives::independent`] lists them.

use super::Derivatives;
use crate::graph::DynamicsPlan;
use crate::DynamicsError;
use nalgebra::DMatrix;

/// Relative tolerance of the rank test of the closure Jacobian's columns.
const RANK_TOL: f64 = 1e-9;

impl DynamicsPlan {
    /// Turns the partial derivatives in `d` into total derivatives along the independent
    /// coordinates (module docs) and sets [`Derivatives::independent`]. `g` is the velocity
    /// closure's Jacobian (`q̇` columns, then `θ̇` columns), `h` its derivative along `q`.
    pub(super) fn total_loop_derivatives(
        &self,
        gm: &DMatrix<f64>,
        hm: &DMatrix<f64>,
        chosen: Option<&[usize]>,
        d: &mut Derivatives,
    ) -> Result<(), DynamicsError> {
        let g = &self.graph;
        let nv = g.robot.nv();
        let ov = nv - g.robot.dof();
        let rows = gm.nrows();
        let scale = gm.amax().max(f64::MIN_POSITIVE);
        // Greedy choice of the dependent columns: θ first, then tree joints from the last (or
        // the complement of the chosen independent ones, then the chosen ones to test that the
        // rest spans G).
        let mut basis: Vec<Vec<f64>> = Vec::new();
        let mut dep: Vec<usize> = Vec::new();
        let bad = |why: String| {
            DynamicsError::Unsupported(format!("derivatives of robot \"{}\": {why}", g.robot.name))
        };
        let candidates: Vec<usize> = match chosen {
            None => (nv..gm.ncols()).chain((ov..nv).rev()).collect(),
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
                (nv..gm.ncols())
                    .chain(rest)
                    .chain(ind.iter().copied())
                    .collect()
            }
        };
        for c in candidates {
            let mut v: Vec<f64> = gm.column(c).iter().copied().collect();
            for b in &basis {
                let p: f64 = v.iter().zip(b).map(|(x, y)| x * y).sum();
                v.iter_mut().zip(b).for_each(|(x, y)| *x -= p * y);
            }
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm > RANK_TOL * scale {
                v.iter_mut().for_each(|x| *x /= norm);
                basis.push(v);
                dep.push(c);
            }
            if basis.len() == rows {
                break;
            }
        }
        let dep_tree: Vec<usize> = dep.iter().copied().filter(|&c| c < nv).collect();
        let indep: Vec<usize> = (0..nv).filter(|c| !dep_tree.contains(c)).collect();
        if let Some(ind) = chosen {
            let mut want: Vec<usize> = ind.to_vec();
            want.sort_unstable();
            want.dedup();
            if want != indep {
                return Err(bad(format!(
                    "the coordinates {ind:?} are not a set of independent coordinates of the \
                     loops (the others must close them: their closure Jacobian columns \
                     independent and spanning it; {} closure rows of rank {})",
                    rows,
                    basis.len()
                )));
            }
        }
        let (r, m) = (dep.len(), indep.len());
        let md = DMatrix::from_fn(rows, r, |i, j| gm[(i, dep[j])]);
        let gi = DMatrix::from_fn(rows, m, |i, j| gm[(i, indep[j])]);
        let svd = md.svd(true, true);
        let solve = |b: &DMatrix<f64>| -> Result<DMatrix<f64>, DynamicsError> {
            svd.solve(b, RANK_TOL * scale).map_err(|e| {
                DynamicsError::Unsupported(format!("derivatives along the closures: {e}"))
            })
        };
        let kmat = -solve(&gi)?;
        // dq (nv × m): e_I + E_D K_D.
        let mut dq = DMatrix::zeros(nv, m);
        for (i, &c) in indep.iter().enumerate() {
            dq[(c, i)] = 1.0;
        }
        for (a, &c) in dep.iter().enumerate() {
            if c < nv {
                for i in 0..m {
                    dq[(c, i)] = kmat[(a, i)];
                }
            }
        }
        let dqd_dep = -solve(&(hm * &dq))?;
        let mut dqd = DMatrix::zeros(nv, m);
        for (a, &c) in dep.iter().enumerate() {
            if c < nv {
                for i in 0..m {
                    dqd[(c, i)] = dqd_dep[(a, i)];
                }
            }
        }
        let total = |pq: &DMatrix<f64>, pqd: &DMatrix<f64>| {
            let tq = pq * &dq + pqd * &dqd;
            let tqd = pqd * &dq;
            let (mut oq, mut oqd) = (
                DMatrix::zeros(pq.nrows(), nv),
                DMatrix::zeros(pq.nrows(), nv),
            );
            for (i, &c) in indep.iter().enumerate() {
                oq.set_column(c, &tq.column(i));
                oqd.set_column(c, &tqd.column(i));
            }
            (oq, oqd)
        };
        (d.d_solved_d_q, d.d_solved_d_qd) = total(&d.d_solved_d_q, &d.d_solved_d_qd);
        (d.d_loop_wrench_d_q, d.d_loop_wrench_d_qd) =
            total(&d.d_loop_wrench_d_q, &d.d_loop_wrench_d_qd);
        d.independent = indep;
        Ok(())
    }
}
