//! Pictures of the dynamics factor graphs of Xie & Dellaert, *A Unified Method for Solving
//! Inverse, Forward, and Hybrid Manipulator Dynamics using Factor Graphs*, drawn from the real
//! [`DynamicsGraph`] and elimination [`fgdyn_elim::Plan`] (nothing is hand-drawn):
//!
//! * [`factor_graph_svg`] / [`factor_graph_dot`]: the factor graph (paper Fig. 3; with
//!   [`FactorGraphOptions::show_known`] the known q̈/τ and V̇₀ as squares, as in Fig. 1);
//! * [`matrix_svg`]: the block-sparse matrix A, or the eliminated system R with its fill-in
//!   (Fig. 4b / 6b / 9b);
//! * [`dag_svg`] / [`dag_dot`]: the Bayes net, edges parent → frontal coloured by pass
//!   (Fig. 5d), and [`elimination_steps_svg`]: the elimination game step by step (Fig. 5a–c);
//! * [`bayes_tree_svg`] / [`bayes_tree_dot`]: the Bayes tree;
//! * [`algorithm_listing`]: the back-substitution program the ordering implies (Algorithm 1
//!   for the RNEA ordering);
//! * [`explain_html`]: all of the above in one self-contained HTML page, with a slider through
//!   the elimination ([`elimination_graph_svgs`], [`partial_dag_svg`]) and a selector and
//!   table of orderings ([`explain_orderings`]);
//! * [`paper_figures`]: the paper's figure set for one robot, as named files.
//!
//! Everything returns `String`s; this crate neither prints nor touches files.
//!
//! **Layout** (as in the paper's figures): one column per link/joint in chain order — columns
//! come from a depth-first walk of the kinematic tree, a branch taking the next free columns,
//! column 0 being the base — and one row per kind of variable, top to bottom τ, F, V̇, q̈.
//! Factors are small black dots: (5) on the V̇ row half a column towards the parent, (6) on the
//! F row half a column towards the children, (7) between τ and F. Edges that would cross a
//! node are bent around it.
//!
//! **Passes** ([`Pass`]): an edge `parent → frontal` of the Bayes net belongs to the *forward
//! pass* when both are motion variables (V̇ or q̈) — accelerations propagated base to tip — and
//! to the *backward pass* otherwise (anything involving a wrench F or a torque τ). For the
//! RNEA ordering the edges among the V̇ are the forward pass and those into F and τ the
//! backward pass, as in Fig. 5d. A line of [`algorithm_listing`] (a conditional) is in the
//! forward pass when its frontal and all its parents are motion variables.
//!
//! ```
//! use fgdyn_dynamics::{DynamicsGraph, Known, Ordering};
//! let robot = fgdyn_model::Robot::from_urdf_file(
//!     concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/rrr.urdf")).unwrap();
//! let graph = DynamicsGraph::new(&robot, &[Known::Qdd; 3]).unwrap();
//! let svg = fgdyn_viz::factor_graph_svg(&graph, fgdyn_viz::FactorGraphOptions::default());
//! assert!(svg.starts_with("<?xml"));
//! let plan = graph.plan(&Ordering::Rnea).unwrap();
//! let text = fgdyn_viz::algorithm_listing(&plan);
//! assert!(text.contains("forward pass") && text.contains("backward pass"));
//! ```
#![allow(non_snake_case)]

mod algorithm;
mod dag;
mod factor_graph;
mod figures;
mod loops;
mod matrix;
mod net_edges;
mod report;
#[cfg(test)]
mod scale_tests;
mod scene;
mod style;
mod tree;

use fgdyn_dynamics::{DynamicsGraph, DynamicsPlan};
use fgdyn_elim::VarId;

pub use figures::{paper_figures, Figure};
pub use report::{explain_html, explain_orderings, PICTURE_BUDGET};

/// Options of the factor-graph picture.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FactorGraphOptions {
    /// Also draw the known quantities (the given q̈ or τ of every joint and the base
    /// acceleration V̇₀) as squares, connected by dashed edges to their factors.
    pub show_known: bool,
}

/// The pass of a Bayes-net edge or of a line of the algorithm (see the crate docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Pass {
    /// Motion quantities (V̇, q̈) from motion quantities: base to tip.
    Forward,
    /// Everything involving wrenches or torques: tip to base.
    Backward,
}

impl Pass {
    /// `forward pass` or `backward pass`.
    pub fn name(self) -> &'static str {
        match self {
            Pass::Forward => "forward pass",
            Pass::Backward => "backward pass",
        }
    }
}

/// One line of [`algorithm_listing`]: the computation of one variable from its conditional.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AlgorithmLine {
    /// The variable computed.
    pub variable: VarId,
    /// Its graph name (`Vdot[1]`).
    pub name: String,
    /// Forward or backward pass.
    pub pass: Pass,
    /// The line in the paper's notation (`V̇₂ ← Ad(T₂₁)V̇₁ + A₂q̈₂ + ad(V₂)A₂q̇₂`, or
    /// `q̈₃ ← f(V̇₂)` when the conditional is not one of the graph's equations).
    pub text: String,
    /// The pivot method of its elimination step.
    pub method: &'static str,
    /// Multiply-adds of its elimination step, back-substitution included.
    pub flops: u64,
    /// Multiply-adds of the line itself (dim(frontal) × Σ dim(parents)).
    pub back_substitution_flops: u64,
}

/// The factor graph as SVG (paper Fig. 3, or Fig. 1 with known quantities).
///
/// A graph with loops (paper Fig. 12) is drawn as the spanning tree plus, for every
/// loop-closing joint, a column with its loop wrench `Floop` (and its `q̈`/`τ` when unknown),
/// the closure factor linking the V̇ of both sides, the loop torque factor and, for a planar
/// loop, the planar wrench factor (hollow, labelled "planar"); loop factors and their edges are
/// coloured, and every factor is drawn as the equation it records
/// ([`DynamicsGraph::factor_role`]). With one loop the tree is drawn as a ring with the loop
/// joint between the two bodies it joins.
///
/// ```
/// use fgdyn_dynamics::{DynamicsGraph, LoopProblem};
/// let robot = fgdyn_model::Robot::from_file(
///     concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/fivebar.sdf")).unwrap();
/// let g = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
/// let svg = fgdyn_viz::factor_graph_svg(&g, Default::default());
/// assert!(svg.contains(">planar</text>"));
/// ```
pub fn factor_graph_svg(graph: &DynamicsGraph, opts: FactorGraphOptions) -> String {
    if graph.num_loops() > 0 {
        return loops::scene(graph).to_svg();
    }
    factor_graph::scene(graph, opts).to_svg()
}

/// The factor graph as DOT (undirected; nodes pinned at the SVG's positions for `neato`).
pub fn factor_graph_dot(graph: &DynamicsGraph, opts: FactorGraphOptions) -> String {
    if graph.num_loops() > 0 {
        return loops::scene(graph).to_dot("loop_factor_graph", false);
    }
    factor_graph::scene(graph, opts).to_dot("factor_graph", false)
}

fn has_loops(plan: &DynamicsPlan) -> bool {
    plan.dynamics_graph().num_loops() > 0
}

/// The block-sparse matrix as SVG: rows = factors, columns = variables in elimination order,
/// blocks to scale (6×6, 6×1, 1×6, 1×1; identity blocks with their diagonal). With `filled`,
/// the eliminated system R instead: one block row per conditional, block (frontal, parent) for
/// every parent, fill-in blocks (variables that share no factor of the graph) in red.
pub fn matrix_svg(plan: &DynamicsPlan, filled: bool) -> String {
    if has_loops(plan) {
        return matrix::svg(&loops::matrix_view(plan), filled);
    }
    matrix::svg(&matrix::view(plan), filled)
}

/// The same matrix in DOT: one HTML-like table (rows = factors or conditionals, columns =
/// variables in elimination order; `I`, `−I`, `■` blocks, fill-in in red).
pub fn matrix_dot(plan: &DynamicsPlan, filled: bool) -> String {
    if has_loops(plan) {
        return matrix::dot(&loops::matrix_view(plan), filled);
    }
    matrix::dot(&matrix::view(plan), filled)
}

/// The Bayes net as SVG, edges parent → frontal coloured by [`Pass`] (paper Fig. 5d).
pub fn dag_svg(plan: &DynamicsPlan) -> String {
    if has_loops(plan) {
        return loops::dag_scene(plan).to_svg();
    }
    dag::scene(plan).to_svg()
}

/// The Bayes net as DOT (`digraph`, edges parent → frontal with `class=forward|backward`).
pub fn dag_dot(plan: &DynamicsPlan) -> String {
    if has_loops(plan) {
        return loops::dag_scene(plan).to_dot("bayes_net", true);
    }
    dag::scene(plan).to_dot("bayes_net", true)
}

/// The elimination game (paper Fig. 5a–c): after every step, the factors still to eliminate,
/// the variables (eliminated ones hollow) and the conditionals so far. One `(name, svg)` per
/// step; names like `step01_tau3` are usable as file names.
pub fn elimination_steps_svg(plan: &DynamicsPlan) -> Vec<(String, String)> {
    factor_graph::step_scenes(plan)
        .into_iter()
        .map(|(n, s)| (n, s.to_svg()))
        .collect()
}

/// The factor graph still to eliminate after `k` = 0, 1, …, n elimination steps (n + 1
/// pictures; 0 is the whole graph): live factors (original ones black, produced ones grey) and
/// the variables, eliminated ones hollow — no conditionals (see [`partial_dag_svg`]).
pub fn elimination_graph_svgs(plan: &DynamicsPlan) -> Vec<String> {
    (0..=plan.plan().ordering().as_slice().len())
        .map(|k| factor_graph::step_scene(plan, k, false).to_svg())
        .collect()
}

/// The Bayes net after `k` elimination steps: the first `k` conditionals, edges coloured by
/// [`Pass`], variables not yet eliminated hollow.
pub fn partial_dag_svg(plan: &DynamicsPlan, k: usize) -> String {
    dag::partial_scene(plan, k).to_svg()
}

/// The same steps as DOT (`digraph`: conditionals as arrows, factor edges without arrows).
pub fn elimination_steps_dot(plan: &DynamicsPlan) -> Vec<(String, String)> {
    factor_graph::step_scenes(plan)
        .into_iter()
        .map(|(n, s)| {
            let dot = s.to_dot(&n, true);
            (n, dot)
        })
        .collect()
}

/// The Bayes tree as SVG: cliques as boxes `frontals : separator`, roots on top, the width in
/// the title.
pub fn bayes_tree_svg(plan: &DynamicsPlan) -> String {
    if has_loops(plan) {
        return loops::tree_scene(plan).to_svg();
    }
    tree::scene(plan).to_svg()
}

/// The Bayes tree as DOT.
pub fn bayes_tree_dot(plan: &DynamicsPlan) -> String {
    if has_loops(plan) {
        return loops::tree_scene(plan).to_dot("bayes_tree", true);
    }
    tree::scene(plan).to_dot("bayes_tree", true)
}

/// The lines of [`algorithm_listing`], for programs.
pub fn algorithm_lines(plan: &DynamicsPlan) -> Vec<AlgorithmLine> {
    algorithm::lines(plan)
}

/// The back-substitution program the ordering implies, in the paper's notation: one line per
/// conditional in reverse elimination order, grouped into passes, with the flops of every line
/// and the total. A conditional that is one of the graph's equations read off by substitution
/// is written out (`F₂ ← Ad(T₃₂)ᵀF₃ + G₂V̇₂ − ad(V₂)ᵀG₂V₂ − G₂[0; g₂]`), any other as
/// `x ← f(parents)`.
pub fn algorithm_listing(plan: &DynamicsPlan) -> String {
    if has_loops(plan) {
        return loops::algorithm_listing(plan);
    }
    algorithm::listing(plan)
}
