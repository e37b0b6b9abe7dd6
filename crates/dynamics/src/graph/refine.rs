//! Checking a solve: its backward error, iterative refinement, the named ordering's
//! elimination for a generic or custom one, and the second opinion when the error stays high
//! ([`super::second_opinion`]).

use super::second_opinion::{second_opinion, Opinion, ACCEPT_BACKWARD_ERROR};
use super::{elim_err, DynamicsGraph, DynamicsPlan, Workspace, REFINE_STEPS, REFINE_TOL};
use crate::{DynamicsError, Ordering};
use fgdyn_elim::{self as elim, ElimError, Graph, Plan};

impl DynamicsGraph {
    /// The check of a generic or custom ordering ([`DynamicsPlan::judge_again`]): the
    /// elimination under the named ordering of the problem's classical algorithm — `rnea` for
    /// inverse dynamics, `aba` for forward and hybrid (then the other named ones, for a graph
    /// the first does not fit). An arbitrary order can eliminate a 1e21 velocity product into
    /// the rows of a joint whose torque is 1 (q̇ = 1e12), where the named orders keep RNEA's and
    /// ABA's exact zeros; `None` when no named ordering plans.
    pub(super) fn fallback_plan(&self) -> Option<Plan> {
        let inverse = self.qdd.iter().all(Option::is_none);
        let named = if inverse {
            [Ordering::Rnea, Ordering::Aba, Ordering::Crba]
        } else {
            [Ordering::Aba, Ordering::Rnea, Ordering::Crba]
        };
        named.iter().find_map(|o| {
            let order = self.ordering(o).ok()?;
            Plan::with_options(&self.graph, &order, self.plan_options(o.name())).ok()
        })
    }
}

impl DynamicsPlan {
    /// The componentwise backward error of the last solve in `ws`: the largest relative change
    /// of the graph's coefficients (eqs. 5–7 filled for that state) that its answer solves
    /// exactly, `max_i |b − A x|_i / (|A| |x| + |b|)_i` (`fgdyn_elim::Graph::backward_error`).
    /// A few rounding units for a stable solve.
    pub fn backward_error(&self, ws: &mut Workspace) -> Result<f64, DynamicsError> {
        if ws.plan_id != self.id {
            return Err(DynamicsError::ForeignWorkspace { what: "workspace" });
        }
        let g = &self.graph;
        ws.refine.resize(ws.values.len(), 0.0);
        (g.graph
            .backward_error(&ws.values, &ws.solution, &mut ws.refine))
        .map_err(|e| elim_err(g, "the backward error", e))
    }

    /// Whether every solve is checked ([`DynamicsPlan::solve_into`]), not only extreme inputs
    /// ([`super::refines`]): the plan's ordering is generic or custom, or the model's scales are
    /// wide ([`super::second_opinion::wide_range`]; those solves are also refined).
    pub fn checks_every_solve(&self) -> bool {
        self.checked
    }

    /// The check after an elimination that did not refuse. Extreme inputs (`extreme`,
    /// [`super::refines`]) and wide-range models are refined ([`Self::refine`]); a generic or
    /// custom ordering's solve has its backward error measured, and refined only when it is
    /// above [`ACCEPT_BACKWARD_ERROR`]. An error that stays above it is judged again
    /// ([`Self::judge_again`]). Ordinary solves under the named orderings are not checked.
    pub(super) fn check_solve(
        &self,
        ws: &mut Workspace,
        extreme: bool,
    ) -> Result<(), DynamicsError> {
        let refined = extreme || self.wide;
        if !(refined || self.checked) {
            return Ok(());
        }
        let mut omega = if refined {
            self.refine(ws)?
        } else {
            self.backward_error(ws)?
        };
        if !refined && (omega.is_nan() || omega > ACCEPT_BACKWARD_ERROR) {
            omega = self.refine(ws)?;
        }
        if omega.is_nan() || omega > ACCEPT_BACKWARD_ERROR {
            self.judge_again(ws, omega)?;
        }
        Ok(())
    }

    /// Iterative refinement of the solution in `ws` (see [`refine_with`]). Returns the final
    /// backward error.
    pub(super) fn refine(&self, ws: &mut Workspace) -> Result<f64, DynamicsError> {
        let g = &self.graph;
        let (values, solution) = (&ws.values, &mut ws.solution);
        let (r, d) = (&mut ws.refine, &mut ws.delta);
        refine_with(&g.graph, &self.plan, values, &mut ws.elim, solution, r, d)
            .map_err(|e| elim_err(g, &self.what(), e))
    }

    fn what(&self) -> String {
        format!(
            "{} (ordering {})",
            self.graph.problem_name(),
            self.ordering_name
        )
    }

    /// A checked solve whose backward error `omega` stayed above [`ACCEPT_BACKWARD_ERROR`]
    /// after refinement.
    ///
    /// 1. A generic or custom ordering: the state is solved again under the named ordering
    ///    (the plan's `fallback`, [`DynamicsGraph::fallback_plan`]), refined, and its answer
    ///    stands: the classical algorithm's stability is behind it. If it refuses, the second
    ///    opinion decides, and refuses too unless it solves with a lower error: two methods
    ///    found the answer wrong.
    /// 2. A named ordering (a wide-range model or an extreme input): [`second_opinion`]'s
    ///    answer replaces it when its backward error is lower. The refined answer is kept
    ///    otherwise: a factorwise backward error far above rounding can come from
    ///    intermediate unknowns (V̇, F of a light body at q̇ = 1e150) while q̈ and τ are right,
    ///    so it is no reason to refuse.
    pub(super) fn judge_again(&self, ws: &mut Workspace, omega: f64) -> Result<(), DynamicsError> {
        let g = &self.graph;
        let mut refusal = None;
        if let (Some(fb), Some(fb_ws)) = (&self.fallback, ws.fallback.as_mut()) {
            match fb.solve_into(&ws.values, fb_ws, &mut ws.delta) {
                Ok(()) => {
                    std::mem::swap(&mut ws.solution, &mut ws.delta);
                    let (values, solution) = (&ws.values, &mut ws.solution);
                    let (r, d) = (&mut ws.refine, &mut ws.delta);
                    refine_with(&g.graph, fb, values, fb_ws, solution, r, d)
                        .map_err(|e| elim_err(g, &self.what(), e))?;
                    return Ok(());
                }
                Err(e) => refusal = Some(e),
            }
        }
        let kept = ws.solution.clone();
        if second_opinion(&g.graph, &ws.values, &mut ws.solution) == Opinion::Solved {
            let after = self.backward_error(ws)?;
            if after < omega || omega.is_nan() {
                return Ok(());
            }
            ws.solution.copy_from_slice(&kept);
        }
        match refusal {
            Some(e) => {
                let what = format!("{}, checked under the named ordering", self.what());
                Err(elim_err(g, &what, e))
            }
            None => Ok(()),
        }
    }
}

/// Iterative refinement of `solution` eliminated by `plan`: while the factorwise backward
/// error (`fgdyn_elim::Graph::residual_into`) is above [`REFINE_TOL`] and falls, up to
/// [`REFINE_STEPS`] times, the residual `r = b − A x` of the graph's equations is solved by
/// the same plan and the correction added (a step that does not lower it is undone). The
/// elimination is backward stable relative to the largest terms of the system, so a velocity
/// product of 1e300 in one body's (5) (q̇ = 1e150) can swamp the equations of a light body
/// next to it; a step shrinks that error by about the rounding unit times the system's
/// condition. Returns the final backward error.
fn refine_with(
    graph: &Graph,
    plan: &Plan,
    values: &[f64],
    elim_ws: &mut elim::Workspace,
    solution: &mut [f64],
    refine: &mut Vec<f64>,
    delta: &mut Vec<f64>,
) -> Result<f64, ElimError> {
    refine.resize(values.len(), 0.0);
    delta.resize(solution.len(), 0.0);
    let mut omega = graph.residual_into(values, solution, refine)?;
    for _ in 0..REFINE_STEPS {
        if omega <= REFINE_TOL {
            break;
        }
        plan.solve_into(refine, elim_ws, delta)?;
        for (x, d) in solution.iter_mut().zip(delta.iter()) {
            *x += d;
        }
        let next = graph.residual_into(values, solution, refine)?;
        if next.is_nan() || next >= omega {
            for (x, d) in solution.iter_mut().zip(delta.iter()) {
                *x -= d;
            }
            break;
        }
        omega = next;
    }
    Ok(omega)
}
