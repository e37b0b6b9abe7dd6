//! Checking a solve: its backward error, iterative refinement, and the second opinion when the
//! error stays high ([`super::second_opinion`]).

use super::second_opinion::{second_opinion, Opinion};
use super::{elim_err, DynamicsPlan, Workspace, REFINE_STEPS, REFINE_TOL};
use crate::DynamicsError;

impl DynamicsPlan {
    /// The componentwise backward error of the last solve in `ws`: the largest relative change
    /// of the graph's coefficients (eqs. 5–7 filled for that state) that its answer solves
    /// exactly, `max_i |b − A x|_i / (|A| |x| + |b|)_i` (`fgdyn_elim::Graph::residual_into`).
    /// A few rounding units for a stable solve.
    pub fn backward_error(&self, ws: &mut Workspace) -> Result<f64, DynamicsError> {
        if ws.plan_id != self.id {
            return Err(DynamicsError::ForeignWorkspace { what: "workspace" });
        }
        let g = &self.graph;
        ws.refine.resize(ws.values.len(), 0.0);
        (g.graph
            .residual_into(&ws.values, &ws.solution, &mut ws.refine))
        .map_err(|e| elim_err(g, "the backward error", e))
    }

    /// Iterative refinement of the solution in `ws` (inputs where [`refines`]): while the
    /// factorwise backward error (`fgdyn_elim::Graph::residual_into`) is above [`REFINE_TOL`]
    /// and falls, up to [`REFINE_STEPS`] times, the residual `r = b − A x` of the graph's
    /// equations is solved by the same plan and the correction added (a step that does not
    /// lower it is undone). The elimination is backward stable relative to the largest terms
    /// of the system, so a velocity product of 1e300 in one body's (5) (q̇ = 1e150) can swamp
    /// the equations of a light body next to it; a step shrinks that error by about the
    /// rounding unit times the system's condition.
    /// Whether every solve is checked and refined, not only extreme inputs ([`refines`]): the
    /// model's scales are wide ([`second_opinion::wide_range`]).
    pub fn checks_every_solve(&self) -> bool {
        self.checked
    }

    /// Returns the final backward error.
    pub(super) fn refine(&self, ws: &mut Workspace) -> Result<f64, DynamicsError> {
        let g = &self.graph;
        let what = || format!("{} (ordering {})", g.problem_name(), self.ordering_name);
        ws.refine.resize(ws.values.len(), 0.0);
        ws.delta.resize(ws.solution.len(), 0.0);
        let mut omega = (g
            .graph
            .residual_into(&ws.values, &ws.solution, &mut ws.refine))
        .map_err(|e| elim_err(g, &what(), e))?;
        for _ in 0..REFINE_STEPS {
            if omega <= REFINE_TOL {
                break;
            }
            (self
                .plan
                .solve_into(&ws.refine, &mut ws.elim, &mut ws.delta))
            .map_err(|e| elim_err(g, &what(), e))?;
            for (x, d) in ws.solution.iter_mut().zip(&ws.delta) {
                *x += d;
            }
            let next = (g
                .graph
                .residual_into(&ws.values, &ws.solution, &mut ws.refine))
            .map_err(|e| elim_err(g, &what(), e))?;
            if next.is_nan() || next >= omega {
                for (x, d) in ws.solution.iter_mut().zip(&ws.delta) {
                    *x -= d;
                }
                break;
            }
            omega = next;
        }
        Ok(omega)
    }

    /// A checked solve whose backward error `omega` stayed above [`super::second_opinion::ACCEPT_BACKWARD_ERROR`]
    /// after refinement: [`second_opinion`]'s answer replaces it when its backward error is
    /// lower. The refined answer is kept otherwise: a factorwise backward error far above
    /// rounding can come from intermediate unknowns (V̇, F of a light body at q̇ = 1e150)
    /// while q̈ and τ are right, so it is no reason to refuse.
    pub(super) fn judge_again(&self, ws: &mut Workspace, omega: f64) -> Result<(), DynamicsError> {
        let g = &self.graph;
        let kept = ws.solution.clone();
        if second_opinion(&g.graph, &ws.values, &mut ws.solution) == Opinion::Solved {
            let after = self.backward_error(ws)?;
            if after < omega || omega.is_nan() {
                return Ok(());
            }
            ws.solution.copy_from_slice(&kept);
        }
        Ok(())
    }
}
