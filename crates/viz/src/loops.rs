//! The factor graph of a closed-loop mechanism (paper Fig. 12): the spanning tree drawn as for
//! trees (one column per link, rows τ, F, V̇, q̈, factors (5)–(7) as black dots) plus, per
//! loop-closing joint, a column with its loop wrench `Floop`, its `q̈`/`τ` if unknown, the
//! closure (acceleration) factor on the V̇ row linking the V̇ of both sides, the loop torque
//! factor between τ and F, and for a planar loop the planar wrench factor (hollow, labelled
//! "planar") under `Floop`.
//!
//! **Layout.** With one loop, the tree is laid out as a ring: the common ancestors, then the
//! path down to the parent-side body, the loop column, and the path from the child-side body
//! back up to the base (right to left, its factors mirrored), so that the loop joint sits
//! between the two bodies it joins. Bodies off the loop follow. With several loops, the tree
//! keeps its depth-first layout and the loop columns come after it.
//!
//! Every factor's equation is the graph's own record ([`DynamicsGraph::factor_role`]),
//! not a guess from its structure.
//!
//! | module | holds |
//! |---|---|
//! | here | what every variable of the loop graph is (`V`; a factor's equation is the graph's `FactorRole`), their labels and the titles |
//! | `layout` | the columns: ring layout of one loop, several loops, contacts |
//! | `graph` | the loop factor graph scene, and it tagged by elimination step (explain report) |
//! | `views` | the Bayes net, Bayes tree, matrix view and listing of a loop plan |

mod graph;
mod layout;
mod views;

pub(crate) use graph::{elimination_scene, scene};
pub(crate) use views::{algorithm_listing, dag_scene, matrix_view, net_scene, tree_scene};

use crate::style;
use fgdyn_dynamics::{DynamicsGraph, TreeJoint, VarKind};
use fgdyn_elim::VarId;

/// Colour of the loop factors and their edges.
pub(crate) const LOOP: &str = "#c2185b";

/// What a graph variable is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum V {
    /// Tree variable (kind, 0-based joint/body index).
    Tree(VarKind, usize),
    /// Loop variable (kind: Wrench = Floop, Qdd, Tau) of loop k.
    Loop(VarKind, usize),
    /// The floating base, link 0: `V̇₀` (TwistAccel) or `F₀` (Wrench).
    Base(VarKind),
    /// `μ₀`, the multiplier of the floating base's equations (minimum-norm contact wrenches).
    Mu,
}

pub(crate) fn classify_vars(g: &DynamicsGraph) -> Vec<V> {
    let gr = g.graph();
    let n = g.robot().dof();
    let mut out = vec![V::Tree(VarKind::Qdd, usize::MAX); gr.num_variables()];
    let (vd, w) = (g.twist_accel_vars(), g.wrench_vars());
    for i in 0..n {
        out[vd[i].0] = V::Tree(VarKind::TwistAccel, i);
        out[w[i].0] = V::Tree(VarKind::Wrench, i);
        if let Some(v) = gr.var(&format!("qdd[{}]", i + 1)) {
            out[v.0] = V::Tree(VarKind::Qdd, i);
        }
        if let Some(v) = gr.var(&format!("tau[{}]", i + 1)) {
            out[v.0] = V::Tree(VarKind::Tau, i);
        }
    }
    for (v, slot) in out.iter_mut().enumerate() {
        match g.var_info(VarId(v)) {
            (kind @ (VarKind::TwistAccel | VarKind::Wrench), i) if i >= n => *slot = V::Base(kind),
            (VarKind::ContactMultiplier, _) => *slot = V::Mu,
            _ => {}
        }
    }
    for k in 0..g.loop_specs().count() {
        let (fl, q, t) = g.loop_vars(k);
        out[fl.0] = V::Loop(VarKind::Wrench, k);
        if let Some(q) = q {
            out[q.0] = V::Loop(VarKind::Qdd, k);
        }
        if let Some(t) = t {
            out[t.0] = V::Loop(VarKind::Tau, k);
        }
    }
    out
}

pub(crate) fn problem_name(g: &DynamicsGraph) -> &'static str {
    let j = &g.problem().joints;
    if j.iter().all(|&t| t == TreeJoint::Free) {
        "forward dynamics"
    } else if j.iter().all(|&t| t != TreeJoint::Free) {
        "inverse dynamics"
    } else {
        "hybrid dynamics"
    }
}

pub(crate) fn loop_label(kind: VarKind, k: usize) -> String {
    format!("{}\u{2097}{}", style::symbol(kind), style::sub(k + 1))
}

/// The short label of a loop-graph variable (`V̇₂`, `Fₗ₁`, ...).
pub(crate) fn var_label(vars: &[V], v: VarId) -> String {
    match vars[v.0] {
        V::Tree(kind, i) => style::label(kind, i),
        V::Loop(kind, k) => loop_label(kind, k),
        V::Base(kind) => format!("{}{}", style::symbol(kind), style::sub(0)),
        V::Mu => format!(
            "{}{}",
            style::symbol(VarKind::ContactMultiplier),
            style::sub(0)
        ),
    }
}

pub(crate) fn var_kind(vars: &[V], v: VarId) -> VarKind {
    match vars[v.0] {
        V::Tree(kind, _) | V::Loop(kind, _) | V::Base(kind) => kind,
        V::Mu => VarKind::ContactMultiplier,
    }
}

pub(crate) fn loops_title(g: &DynamicsGraph) -> String {
    format!(
        "\"{}\": {} {}",
        g.robot().name,
        problem_name(g),
        loops_phrase(g)
    )
}

/// `with 2 closed loops (a, b)`, `with 4 rigid contacts (..)`, a floating base named first.
pub(crate) fn loops_phrase(g: &DynamicsGraph) -> String {
    let specs: Vec<_> = g.loop_specs().collect();
    let contacts = specs.iter().filter(|s| s.is_world_fixed()).count();
    let what = match contacts == specs.len() {
        true => "rigid contact",
        false => "closed loop",
    };
    let names: Vec<&str> = specs.iter().map(|s| s.name.as_str()).collect();
    format!(
        "{}with {} {what}{} ({})",
        if g.robot().floating_base.is_some() {
            "of a floating base "
        } else {
            ""
        },
        names.len(),
        if names.len() == 1 { "" } else { "s" },
        names.join(", ")
    )
}
