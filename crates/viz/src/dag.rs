//! The Bayes net (DAG) of an elimination, edges parent → frontal coloured by pass (Fig. 5d).

use crate::factor_graph::add_variables;
use crate::scene::{LegendKind, Scene};
use crate::style::{self, Layout};
use fgdyn_dynamics::DynamicsPlan;

/// The legend of the two passes.
pub(crate) fn pass_legend(sc: &mut Scene) {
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
}

/// The scene of a whole Bayes net, still without nodes: the title `Bayes net of {subject},
/// ordering ..` and the counts (conditionals, edges, fill-in, flops).
pub(crate) fn net_header(p: &DynamicsPlan, subject: &str) -> Scene {
    let plan = p.plan();
    let n_edges: usize = plan.conditionals().iter().map(|c| c.parents.len()).sum();
    Scene {
        title: format!("Bayes net of {subject}, ordering {}", p.ordering_name()),
        subtitle: format!(
            "{} conditionals, {} edges parent → frontal, fill-in {}, {} flops",
            plan.conditionals().len(),
            n_edges,
            plan.fill_in(),
            plan.flops()
        ),
        ..Scene::default()
    }
}

/// The Bayes net of a tree plan.
pub(crate) fn scene(p: &DynamicsPlan) -> Scene {
    let g = p.dynamics_graph();
    let subject = format!("\"{}\": {}", g.robot().name, g.problem_name());
    let mut sc = net_header(p, &subject);
    add_conditionals(&mut sc, p, p.plan().conditionals().len(), false);
    sc
}

/// The title of the net after some steps: `Bayes net of "robot" so far: problem, ordering ..`.
fn so_far_title(p: &DynamicsPlan) -> String {
    let g = p.dynamics_graph();
    format!(
        "Bayes net of \"{}\" so far: {}, ordering {}",
        g.robot().name,
        g.problem_name(),
        p.ordering_name()
    )
}

/// The Bayes net of the first `k` conditionals (the elimination after `k` steps); variables not
/// eliminated yet are drawn hollow.
pub(crate) fn partial_scene(p: &DynamicsPlan, k: usize) -> Scene {
    let plan = p.plan();
    let total = plan.conditionals().len();
    let k = k.min(total);
    let n_edges: usize = plan.conditionals()[..k]
        .iter()
        .map(|c| c.parents.len())
        .sum();
    let mut sc = Scene {
        title: so_far_title(p),
        subtitle: format!("{k} of {total} conditionals, {n_edges} edges parent → frontal"),
        ..Scene::default()
    };
    add_conditionals(&mut sc, p, k, true);
    sc
}

/// The whole Bayes net for the explain report's step slider: every variable with
/// `data-elim="s"` (the step that makes its conditional, 1-based) and every edge with
/// `data-step="s"` (its conditional's step). The net after `k` steps ([`partial_scene`]) is
/// this one without the edges of `s > k`, the variables of `s > k` hollow.
pub(crate) fn net_scene(p: &DynamicsPlan) -> Scene {
    let g = p.dynamics_graph();
    let plan = p.plan();
    let mut sc = Scene {
        title: so_far_title(p),
        subtitle: format!(
            "{} conditionals in all, edges parent → frontal",
            plan.conditionals().len()
        ),
        ..Scene::default()
    };
    let lay = Layout::new(g);
    let vars = add_variables(&mut sc, g, &lay, &[]);
    for (k, c) in plan.conditionals().iter().enumerate() {
        sc.node_data
            .push((vars[c.frontal.0], format!(" data-elim=\"{}\"", k + 1)));
        for &par in &c.parents {
            sc.edge_data
                .push((sc.edges.len(), format!(" data-step=\"{}\"", k + 1)));
            sc.edges
                .push(crate::net_edges::edge(g, &vars, par, c.frontal));
        }
    }
    pass_legend(&mut sc);
    sc
}

/// Variables and the edges of the first `k` conditionals, and the pass legend. With
/// `hollow_pending`, the variables that are no frontal of those conditionals are hollow.
fn add_conditionals(sc: &mut Scene, p: &DynamicsPlan, k: usize, hollow_pending: bool) {
    let g = p.dynamics_graph();
    let plan = p.plan();
    let lay = Layout::new(g);
    let mut pending = Vec::new();
    if hollow_pending {
        pending = vec![true; g.graph().num_variables()];
        for c in &plan.conditionals()[..k] {
            pending[c.frontal.0] = false;
        }
    }
    let vars = add_variables(sc, g, &lay, &pending);
    for c in &plan.conditionals()[..k] {
        for &par in &c.parents {
            sc.edges
                .push(crate::net_edges::edge(g, &vars, par, c.frontal));
        }
    }
    pass_legend(sc);
}
