//! The Bayes tree: cliques "frontals : separator" as boxes, roots on top.

use crate::scene::{text_width, Edge, Node, Scene, Shape};
use crate::style;
use fgdyn_dynamics::DynamicsPlan;
use fgdyn_elim::{BayesTree, VarId};

const GAP: f64 = 18.0;
const LEVEL: f64 = 64.0;

/// The text of clique `c`: `frontals : separator` (just the frontals for a root).
fn clique_label(bt: &BayesTree, c: usize, label: &dyn Fn(VarId) -> String) -> String {
    let cl = &bt.cliques[c];
    let f: Vec<String> = cl.frontals.iter().map(|&v| label(v)).collect();
    let s: Vec<String> = cl.separator.iter().map(|&v| label(v)).collect();
    if s.is_empty() {
        f.join(", ")
    } else {
        format!("{} : {}", f.join(", "), s.join(", "))
    }
}

pub(crate) fn scene(p: &DynamicsPlan) -> Scene {
    let g = p.dynamics_graph();
    let title = format!(
        "Bayes tree of \"{}\": {}, ordering {}",
        g.robot().name,
        g.problem_name(),
        p.ordering_name()
    );
    scene_of(title, p.plan().bayes_tree(), &|v| style::var_label(g, v))
}

/// The Bayes tree `bt` with variables labelled by `label`.
pub(crate) fn scene_of(title: String, bt: &BayesTree, label: &dyn Fn(VarId) -> String) -> Scene {
    let nc = bt.cliques.len();
    let labels: Vec<String> = (0..nc).map(|c| clique_label(bt, c, label)).collect();
    let widths: Vec<f64> = labels.iter().map(|l| text_width(l, 13.0) + 22.0).collect();
    // Subtree widths (children are created after their parents, so a reverse sweep is a
    // post-order).
    let mut span = widths.clone();
    for c in (0..nc).rev() {
        let kids = &bt.cliques[c].children;
        if !kids.is_empty() {
            let sum: f64 =
                kids.iter().map(|&k| span[k]).sum::<f64>() + GAP * (kids.len() - 1) as f64;
            span[c] = span[c].max(sum);
        }
    }
    let mut x = vec![0.0; nc];
    let mut depth = vec![0usize; nc];
    // Place: every clique gets an interval [left, left + span]; children share it left to
    // right; a clique sits at the centre of its children (or of its interval).
    let mut left = vec![0.0; nc];
    let mut cursor = 0.0;
    for &r in &bt.roots {
        left[r] = cursor;
        cursor += span[r] + 2.0 * GAP;
    }
    for c in 0..nc {
        if let Some(par) = bt.cliques[c].parent {
            depth[c] = depth[par] + 1;
        }
        let kids = &bt.cliques[c].children;
        let sum: f64 =
            kids.iter().map(|&k| span[k]).sum::<f64>() + GAP * kids.len().saturating_sub(1) as f64;
        let mut l = left[c] + (span[c] - sum) / 2.0;
        for &k in kids {
            left[k] = l;
            l += span[k] + GAP;
        }
    }
    for c in (0..nc).rev() {
        let kids = &bt.cliques[c].children;
        x[c] = if kids.is_empty() {
            left[c] + span[c] / 2.0
        } else {
            let a = x[kids[0]];
            let b = x[*kids.last().unwrap()];
            (a + b) / 2.0
        };
    }
    let mut sc = Scene {
        title,
        subtitle: format!(
            "{} cliques (frontals : separator), width {} variables ({} scalars)",
            nc,
            bt.width(),
            bt.scalar_width()
        ),
        ..Scene::default()
    };
    for c in 0..nc {
        sc.add_node(Node {
            id: format!("c{c}"),
            x: x[c],
            y: depth[c] as f64 * LEVEL,
            shape: Shape::Box(widths[c]),
            label: labels[c].clone(),
            fill: "#f7f3e3",
            stroke: "#7a6a3a",
            class: "clique",
            title: format!("clique {c}"),
        });
    }
    for c in 0..nc {
        if let Some(par) = bt.cliques[c].parent {
            sc.edges.push(Edge {
                from: par,
                to: c,
                directed: true,
                color: "#555555",
                class: "tree-edge",
                dashed: false,
            });
        }
    }
    sc
}
