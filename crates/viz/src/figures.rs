//! The paper's figure set for one robot ([`paper_figures`]).

use crate::FactorGraphOptions;
use fgdyn_dynamics::{DynamicsError, DynamicsGraph, Known, Ordering, OrderingMethod};
use fgdyn_model::Robot;

/// One picture (or text) of [`paper_figures`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Figure {
    /// A file name (`fig05d_dag_rnea.svg`).
    pub file: String,
    /// What it shows, with the paper's figure number.
    pub caption: String,
    /// The SVG document or the text.
    pub content: String,
}

fn fig(file: &str, caption: &str, content: String) -> Figure {
    Figure {
        file: file.into(),
        caption: caption.into(),
        content,
    }
}

/// The figures of Xie & Dellaert drawn for `robot`: the factor graph with its known quantities
/// (Fig. 1/3) and without (Fig. 4a), the matrix A (Fig. 4b), the RNEA Bayes net (Fig. 5d), the
/// eliminated system R (Fig. 6b), the forward-dynamics Bayes nets of the CRBA and ABA orderings
/// (Fig. 7a/b), the hybrid factor graph (Fig. 8; q̈ known at the first joint, τ at the others)
/// and its elimination under min-degree (Fig. 9), the Bayes tree and Algorithm 1 of the RNEA
/// ordering. Elimination steps are left out (see [`crate::elimination_steps_svg`]).
pub fn paper_figures(robot: &Robot) -> Result<Vec<Figure>, DynamicsError> {
    let n = robot.dof();
    let inverse = DynamicsGraph::new(robot, &vec![Known::Qdd; n])?;
    let forward = DynamicsGraph::new(robot, &vec![Known::Tau; n])?;
    let hybrid_known: Vec<Known> = (0..n)
        .map(|j| if j == 0 { Known::Qdd } else { Known::Tau })
        .collect();
    let hybrid = DynamicsGraph::new(robot, &hybrid_known)?;
    let known = FactorGraphOptions { show_known: true };
    let plain = FactorGraphOptions::default();
    let rnea = inverse.plan(&Ordering::Rnea)?;
    let crba = forward.plan(&Ordering::Crba)?;
    let aba = forward.plan(&Ordering::Aba)?;
    let md = hybrid.plan(&Ordering::Generic(OrderingMethod::MinDegree))?;
    Ok(vec![
        fig(
            "fig01_factor_graph_known.svg",
            "Fig. 1/3: inverse-dynamics factor graph with the known q̈ and V̇₀ as squares",
            crate::factor_graph_svg(&inverse, known),
        ),
        fig(
            "fig04a_factor_graph.svg",
            "Fig. 4a: the simplified factor graph (variables only)",
            crate::factor_graph_svg(&inverse, plain),
        ),
        fig(
            "fig04b_matrix_rnea.svg",
            "Fig. 4b: block matrix A, columns in RNEA order",
            crate::matrix_svg(&rnea, false),
        ),
        fig(
            "fig05d_dag_rnea.svg",
            "Fig. 5d: Bayes net of the RNEA ordering",
            crate::dag_svg(&rnea),
        ),
        fig(
            "fig06b_matrix_filled_rnea.svg",
            "Fig. 6b: eliminated system R of the RNEA ordering (fill-in red)",
            crate::matrix_svg(&rnea, true),
        ),
        fig(
            "fig07_factor_graph_forward.svg",
            "Fig. 7: forward-dynamics factor graph with the known τ",
            crate::factor_graph_svg(&forward, known),
        ),
        fig(
            "fig07a_dag_crba.svg",
            "Fig. 7a: forward dynamics, Bayes net of the CRBA ordering",
            crate::dag_svg(&crba),
        ),
        fig(
            "fig07b_dag_aba.svg",
            "Fig. 7b: forward dynamics, Bayes net of the ABA ordering",
            crate::dag_svg(&aba),
        ),
        fig(
            "fig08_factor_graph_hybrid.svg",
            "Fig. 8: hybrid-dynamics factor graph (q̈ known at joint 1, τ at the others)",
            crate::factor_graph_svg(&hybrid, known),
        ),
        fig(
            "fig09a_dag_hybrid_md.svg",
            "Fig. 9a: hybrid dynamics, Bayes net of the min-degree (MD) ordering",
            crate::dag_svg(&md),
        ),
        fig(
            "fig09b_matrix_filled_hybrid_md.svg",
            "Fig. 9b: hybrid dynamics, R of the MD ordering (fill-in red)",
            crate::matrix_svg(&md, true),
        ),
        fig(
            "tree_rnea.svg",
            "Bayes tree of the RNEA ordering",
            crate::bayes_tree_svg(&rnea),
        ),
        fig(
            "algorithm1_rnea.txt",
            "Algorithm 1: the back-substitution program of the RNEA ordering",
            crate::algorithm_listing(&rnea),
        ),
    ])
}
