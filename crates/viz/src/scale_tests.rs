//! The explain report's work and size on generated chains of `n` links: routing tests a
//! bounded number of node outlines per edge (a uniform grid, not every node), and the one
//! picture of all elimination steps grows with the live factor edges, not with every factor
//! and step (CRBA's dense mass-matrix rows were cubic in `n`). Counts, not times.

use crate::factor_graph::elimination_scene;
use fgdyn_dynamics::{DynamicsGraph, DynamicsPlan, Known, Ordering};
use fgdyn_model::Robot;

/// A chain of `n` revolute links (joint k's parent is k − 1), as `tools/scale.py` writes it.
fn chain(n: usize) -> Robot {
    let mut s = String::from("<robot name=\"chain\"><link name=\"l0\"/>");
    for k in 1..=n {
        let axis = ["1 0 0", "0 1 0", "0 0 1"][k % 3];
        s.push_str(&format!(
            "<joint name=\"j{k}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{k}\"/>\
             <origin xyz=\"0 0.01 0.1\"/><axis xyz=\"{axis}\"/>\
             <limit lower=\"-3\" upper=\"3\" effort=\"10\" velocity=\"10\"/></joint>\
             <link name=\"l{k}\"><inertial><origin xyz=\"0.05 0.01 0.02\"/><mass value=\"1\"/>\
             <inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.02\" iyz=\"0\" izz=\"0.015\"/>\
             </inertial></link>",
            k - 1
        ));
    }
    s.push_str("</robot>");
    Robot::from_urdf_str(&s, "chain.urdf").unwrap()
}

fn forward(n: usize, ordering: Ordering) -> DynamicsPlan {
    let r = chain(n);
    DynamicsGraph::new(&r, &vec![Known::Tau; r.dof()])
        .unwrap()
        .plan(&ordering)
        .unwrap()
}

/// (factor edges, nodes, outline tests of routing the edges) of the explain report's
/// elimination picture.
fn work(n: usize, ordering: Ordering) -> (usize, usize, u64) {
    let sc = elimination_scene(&forward(n, ordering));
    (sc.edges.len(), sc.nodes.len(), sc.routes().1)
}

#[test]
fn routing_work_per_edge_is_bounded() {
    // ABA: nodes as dense at 32 links as at 8, so as many tests per edge. Every node tested
    // (behind a bounding-box reject, as before the grid) grew with the nodes.
    let (e8, _, w8) = work(8, Ordering::Aba);
    let (e32, _, w32) = work(32, Ordering::Aba);
    let (per8, per32) = (w8 as f64 / e8 as f64, w32 as f64 / e32 as f64);
    assert!(per32 < 1.25 * per8, "aba: {per8} -> {per32} tests per edge");
    // CRBA: the produced factors crowd the q̈ row (589 tests per edge at 32 links, 1310
    // nodes), but each sample still meets only the nodes of its cell: fewer outline tests per
    // edge, over all its candidate routes, than the picture has nodes (before the grid, every
    // candidate visited every node).
    let (e, nodes, w) = work(32, Ordering::Crba);
    assert!(
        w < (e * nodes) as u64,
        "crba: {w} tests for {e} edges, {nodes} nodes"
    );
}

#[test]
fn elimination_picture_grows_with_the_live_edges() {
    // ABA: a tree-shaped elimination, linear in the links.
    let (a16, a32) = (work(16, Ordering::Aba).0, work(32, Ordering::Aba).0);
    assert!(a32 as f64 <= 2.2 * a16 as f64, "aba: {a16} -> {a32} edges");
    // CRBA: the dense mass matrix has n² / 2 entries live at once, so quadratic at most
    // (one edge per factor and step: cubic, 7.5x from 16 to 32 links).
    let (c16, c32) = (work(16, Ordering::Crba).0, work(32, Ordering::Crba).0);
    assert!(c32 as f64 <= 4.5 * c16 as f64, "crba: {c16} -> {c32} edges");
}

#[test]
fn explain_report_grows_no_faster_than_the_dense_mass_matrix() {
    let size = |n: usize| {
        let plans: Vec<DynamicsPlan> = [Ordering::Aba, Ordering::Crba]
            .into_iter()
            .map(|o| forward(n, o))
            .collect();
        crate::explain_html(&plans, 0).len()
    };
    // Linear parts and CRBA's quadratic ones (mass matrix, its Bayes net): 2.97x from 16 to
    // 32 links; one edge and title of every variable per factor and step was cubic.
    let (s16, s32) = (size(16), size(32));
    assert!((s32 as f64) < 3.5 * s16 as f64, "{s16} -> {s32} bytes");
}

#[test]
fn an_ordering_over_the_picture_budget_is_left_out_unless_selected() {
    // At 64 links CRBA's pictures (dense mass matrix, quadratic) pass the budget, ABA's do not.
    let plans: Vec<DynamicsPlan> = [Ordering::Aba, Ordering::Crba]
        .into_iter()
        .map(|o| forward(64, o))
        .collect();
    let (aba, crba) = (
        crate::explain_html(&plans, 0),
        crate::explain_html(&plans, 1),
    );
    let note = "The pictures of ordering crba (";
    assert!(aba.contains(note) && !aba.contains("The pictures of ordering aba"));
    assert!(
        !crba.contains("are left out"),
        "the selected ordering is always drawn"
    );
    assert!(
        crba.len() > aba.len() + crate::PICTURE_BUDGET,
        "{} vs {} bytes",
        crba.len(),
        aba.len()
    );
}
