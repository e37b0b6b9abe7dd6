//! Views of a closed-loop plan on the loop graph's vocabulary: the Bayes net (also tagged for
//! the explain report), the Bayes tree, the block matrices and the algorithm listing.

use super::graph::add_loop_variables;
use super::layout::layout;
use super::{classify_vars, loops_title, var_kind, var_label, V};
use crate::scene::Scene;
use crate::style;
use fgdyn_dynamics::{DynamicsPlan, FactorRole as F};
use fgdyn_elim::{FactorId, VarId};

/// [`dag_scene`] with every frontal tagged `data-elim` and every edge `data-step` (its
/// conditional's step), for the explain report.
pub(crate) fn net_scene(p: &DynamicsPlan) -> Scene {
    let mut sc = dag_scene(p);
    let g = p.dynamics_graph();
    let vars = classify_vars(g);
    // dag_scene adds the variable nodes first, in variable order, then one edge per parent.
    let mut node = vec![usize::MAX; vars.len()];
    let mut next = 0;
    for (v, kind) in vars.iter().enumerate() {
        if !matches!(kind, V::Tree(_, i) if *i == usize::MAX) {
            node[v] = next;
            next += 1;
        }
    }
    let mut e = 0;
    for (k, c) in p.plan().conditionals().iter().enumerate() {
        if node[c.frontal.0] != usize::MAX {
            sc.node_data
                .push((node[c.frontal.0], format!(" data-elim=\"{}\"", k + 1)));
        }
        for _ in &c.parents {
            sc.edge_data.push((e, format!(" data-step=\"{}\"", k + 1)));
            e += 1;
        }
    }
    sc
}

/// The Bayes net of a closed-loop elimination on the loop graph's layout, edges parent →
/// frontal: forward pass (between V̇/q̈ variables, loop q̈ included) and backward pass.
pub(crate) fn dag_scene(p: &DynamicsPlan) -> Scene {
    let g = p.dynamics_graph();
    let plan = p.plan();
    let mut sc = crate::dag::net_header(p, &loops_title(g));
    let lay = layout(g);
    let vars = classify_vars(g);
    let node_of = add_loop_variables(&mut sc, g, &lay, &vars, &[]);
    for c in plan.conditionals() {
        for &par in &c.parents {
            let pass = crate::net_edges::pass_of(var_kind(&vars, par), var_kind(&vars, c.frontal));
            sc.edges.push(crate::net_edges::pass_edge(
                node_of[par.0],
                node_of[c.frontal.0],
                pass,
            ));
        }
    }
    crate::dag::pass_legend(&mut sc);
    sc
}

/// The Bayes tree of a closed-loop elimination.
pub(crate) fn tree_scene(p: &DynamicsPlan) -> Scene {
    let g = p.dynamics_graph();
    let vars = classify_vars(g);
    let title = format!(
        "Bayes tree of {}, ordering {}",
        loops_title(g),
        p.ordering_name()
    );
    crate::tree::scene_of(title, p.plan().bayes_tree(), &|v| var_label(&vars, v))
}

/// The matrix view of a closed-loop plan: tree factors by equation, loop factors by name.
pub(crate) fn matrix_view(p: &DynamicsPlan) -> crate::matrix::View<'_> {
    let g = p.dynamics_graph();
    let vars = classify_vars(g);
    let factors: Vec<String> = (0..g.graph().num_factors())
        .map(|f| {
            let s = |i: usize| style::sub(i + 1);
            match g.factor_role(FactorId(f)) {
                F::Wrench(i) if i >= g.robot().dof() => format!("(6) wrench{}", style::sub(0)),
                F::Accel(i) => format!("(5) accel{}", s(i)),
                F::Wrench(i) => format!("(6) wrench{}", s(i)),
                F::Torque(i) => format!("(7) torque{}", s(i)),
                F::Closure(k) => format!("closure\u{2097}{}", s(k)),
                F::LoopTorque(k) => format!("torque\u{2097}{}", s(k)),
                F::Planar(k) => format!("planar\u{2097}{}", s(k)),
                F::MinNorm(v) => format!("soft {} = 0", var_label(&vars, v)),
                F::ContactMinNorm(k) => format!("min-norm\u{2097}{}", s(k)),
            }
        })
        .collect();
    let title = loops_title(g);
    let (robot, problem) = match title.split_once(": ") {
        Some((r, rest)) => (r.trim_matches('"').to_string(), rest.to_string()),
        None => (g.robot().name.clone(), title.clone()),
    };
    let labels = vars.clone();
    crate::matrix::View {
        graph: g.graph(),
        plan: p.plan(),
        robot,
        problem,
        ordering: p.ordering_name().to_string(),
        var_label: Box::new(move |v| var_label(&labels, v)),
        var_kind: Box::new(move |v| var_kind(&vars, v)),
        factor_label: Box::new(move |f| factors[f.0].clone()),
    }
}

/// The back-substitution listing of a closed-loop plan: `x ← f(parents)` per conditional, in
/// reverse elimination order, forward pass (V̇/q̈ from V̇/q̈) and backward pass.
pub(crate) fn algorithm_listing(p: &DynamicsPlan) -> String {
    let g = p.dynamics_graph();
    let gr = g.graph();
    let plan = p.plan();
    let vars = classify_vars(g);
    let label = |v: VarId| var_label(&vars, v);
    let lines: Vec<crate::AlgorithmLine> = (0..plan.conditionals().len())
        .rev()
        .map(|k| {
            let c = &plan.conditionals()[k];
            let forward = style::is_motion(var_kind(&vars, c.frontal))
                && c.parents
                    .iter()
                    .all(|&v| style::is_motion(var_kind(&vars, v)));
            let pass = if forward {
                crate::Pass::Forward
            } else {
                crate::Pass::Backward
            };
            let text = crate::algorithm::generic_text(&label(c.frontal), &c.parents, &label);
            crate::algorithm::line(gr, c, &plan.steps()[k], pass, text)
        })
        .collect();
    crate::algorithm::listing_of(&loops_title(g), p.ordering_name(), plan, &lines)
}
