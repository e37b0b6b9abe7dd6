//! The variable order of each [`Ordering`] on a dynamics graph: the paper's named orderings
//! generalised to trees (a floating base's unknowns where the root joint's would be, loop
//! variables and the contacts' multiplier last), a generic one of `fgdyn-elim`, or a custom
//! list of variable names.

use super::DynamicsGraph;
use crate::{DynamicsError, Ordering};
use fgdyn_elim::{self as elim, VarId};

/// The elimination order of `ordering` on `g`.
pub(super) fn order(
    g: &DynamicsGraph,
    ordering: &Ordering,
) -> Result<elim::Ordering, DynamicsError> {
    let n = g.robot.dof();
    let tau = |i: usize| g.tau[i];
    let qdd = |i: usize| g.qdd[i];
    let rev = (0..n).rev();
    // Loop variables (none for a tree) come last in the named orderings.
    let loop_vars = (0..g.loops.len()).flat_map(|k| {
        let (w, q, t) = g.loop_vars(k);
        [t, Some(w), q].into_iter().flatten()
    });
    // A floating base's unknowns play the root joint's: F_0 (its wrench) comes where τ_0
    // would, right after τ_1; V̇_0 (its acceleration) where q̈_0 would, after q̈_1.
    let base_wrench = g.base.as_ref().and_then(|b| b.wrench);
    let base_accel = g.base.as_ref().and_then(|b| b.twist_accel);
    let mut vars: Vec<VarId> = match ordering {
        Ordering::Rnea => rev
            .clone()
            .filter_map(tau)
            .chain(base_wrench)
            .chain((0..n).map(|i| g.wrench[i]))
            .chain(rev.clone().map(|i| g.twist_accel[i]))
            .chain(rev.filter_map(qdd))
            .chain(base_accel)
            .collect(),
        Ordering::Crba => rev
            .clone()
            .filter_map(tau)
            .chain(base_wrench)
            .chain(rev.clone().map(|i| g.wrench[i]))
            .chain((0..n).map(|i| g.twist_accel[i]))
            .chain(rev.filter_map(qdd))
            .chain(base_accel)
            .collect(),
        Ordering::Aba => rev
            .flat_map(|i| {
                [tau(i), Some(g.wrench[i]), Some(g.twist_accel[i]), qdd(i)]
                    .into_iter()
                    .flatten()
            })
            .chain(base_wrench)
            .chain(base_accel)
            .collect(),
        Ordering::Generic(m) => {
            return elim::ordering(&g.graph, m).map_err(|e| DynamicsError::Elim {
                context: format!("ordering {}", m.name()),
                source: e,
            })
        }
        Ordering::Custom(names) => {
            let mut vars = Vec::with_capacity(names.len());
            for name in names {
                vars.push(g.resolve_var(name)?);
            }
            let order = elim::Ordering(vars);
            order.check(&g.graph).map_err(|e| DynamicsError::Elim {
                context: "custom ordering".into(),
                source: e,
            })?;
            return Ok(order);
        }
    };
    vars.extend(loop_vars);
    // The contacts' multiplier μ (minimum-norm contact wrenches) last.
    vars.extend(g.contact_min_norm.as_ref().and_then(|m| m.0));
    Ok(elim::Ordering(vars))
}
