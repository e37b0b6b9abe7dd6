//! The Bayes net (DAG) of an elimination, edges parent → frontal coloured by pass (Fig. 5d).

use crate::factor_graph::add_variables;
use crate::scene::{Edge, LegendKind, Scene};
use crate::style::{self, Layout};
use crate::Pass;
use fgdyn_dynamics::{DynamicsGraph, DynamicsPlan};
use fgdyn_elim::VarId;

/// The pass of one Bayes-net edge `parent → frontal` (see [`crate::Pass`]).
pub(crate) fn edge_pass(g: &DynamicsGraph, parent: VarId, frontal: VarId) -> Pass {
    if style::is_motion(g.var_info(parent).0) && style::is_motion(g.var_info(frontal).0) {
        Pass::Forward
    } else {
        Pass::Backward
    }
}

pub(crate) fn edge(g: &DynamicsGraph, vars: &[usize], parent: VarId, frontal: VarId) -> Edge {
    let pass = edge_pass(g, parent, frontal);
    Edge {
        from: vars[parent.0],
        to: vars[frontal.0],
        directed: true,
        color: match pass {
            Pass::Forward => style::FORWARD,
            Pass::Backward => style::BACKWARD,
        },
        class: match pass {
            Pass::Forward => "forward",
            Pass::Backward => "backward",
        },
        dashed: false,
    }
}

pub(crate) fn scene(p: &DynamicsPlan) -> Scene {
    let g = p.dynamics_graph();
    let plan = p.plan();
    let lay = Layout::new(g);
    let n_edges: usize = plan.conditionals().iter().map(|c| c.parents.len()).sum();
    let mut sc = Scene {
        title: format!(
            "Bayes net of \"{}\": {}, ordering {}",
            g.robot().name,
            g.problem_name(),
            p.ordering_name()
        ),
        subtitle: format!(
            "{} conditionals, {} edges parent → frontal, fill-in {}, {} flops",
            plan.conditionals().len(),
            n_edges,
            plan.fill_in(),
            plan.flops()
        ),
        ..Scene::default()
    };
    let vars = add_variables(&mut sc, g, &lay, &[]);
    for c in plan.conditionals() {
        for &par in &c.parents {
            sc.edges.push(edge(g, &vars, par, c.frontal));
        }
    }
    sc.legend.push((
        "forward pass (V̇/q̈ → V̇/q̈)".into(),
        style::FORWARD,
        LegendKind::Arrow,
    ));
    sc.legend.push((
        "backward pass (all others)".into(),
        style::BACKWARD,
        LegendKind::Arrow,
    ));
    sc
}
