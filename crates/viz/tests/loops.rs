//! The bundled five-bar linkage (models/fivebar.sdf): it loads as a spanning tree with one
//! planar loop joint, its closed-loop dynamics solve (inverse(forward(τ)) = τ with the loop
//! closed), and its factor graph (paper Fig. 12 style) is well-formed SVG with one circle per
//! variable and one dot per factor, the loop factors drawn distinctly.

use fgdyn_dynamics::{DynamicsGraph, Input, LoopProblem, OrderingMethod};
use fgdyn_model::Robot;

fn fivebar() -> Robot {
    Robot::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/fivebar.sdf"
    ))
    .unwrap()
}

#[test]
fn fivebar_loads_and_its_loop_dynamics_close() {
    let robot = fivebar();
    assert_eq!(robot.dof(), 4);
    assert_eq!(robot.loop_joints.len(), 1);
    assert_eq!(robot.loop_joints[0].name, "jP");
    let (ja, je) = (
        robot.joint_index("jA").unwrap(),
        robot.joint_index("jE").unwrap(),
    );
    let fwd = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
    assert_eq!(fwd.mobility(), 2);
    assert_eq!(fwd.closure_rows(0), 3);
    let n = fwd.loop_plane(0).expect("planar loop");
    assert!(n.x.abs() < 1e-12 && n.z.abs() < 1e-12, "plane normal {n}");
    let inv = DynamicsGraph::from_robot(
        &robot,
        LoopProblem::inverse_named(&robot, &["jA", "jE"]).unwrap(),
    )
    .unwrap();
    // A consistent state: cranks given, the distal joints from the closure.
    let mut q0 = vec![None; 4];
    let mut qd0 = vec![None; 4];
    (q0[ja], q0[je], qd0[ja], qd0[je]) = (Some(0.2), Some(-0.15), Some(0.7), Some(-0.4));
    let (q, qd) = fwd.assemble(&q0, &qd0).unwrap();
    assert!(fwd.closure_violation(&q).unwrap()[0] < 1e-9);
    let mut tau = vec![0.0; 4];
    (tau[ja], tau[je]) = (3.0, -2.0);
    for m in [OrderingMethod::Colamd, OrderingMethod::Natural] {
        let f = fwd
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&q, &qd, &[0.0; 4], &tau))
            .unwrap();
        assert!(f.qdd.iter().all(|x| x.is_finite()));
        assert_eq!(f.loop_tau[0], 0.0);
        // The loop closes at the acceleration level: the out-of-plane loop wrench is zero and
        // inverse dynamics at the forward accelerations gives back τ (cranks) and 0 (passive).
        let w = f.loop_wrench_world(0);
        assert!(
            w[0].abs() < 1e-9 && w[2].abs() < 1e-9 && w[4].abs() < 1e-9,
            "{w:?}"
        );
        let back = inv
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&q, &qd, &f.qdd, &[0.0; 4]))
            .unwrap();
        for (j, t) in tau.iter().enumerate() {
            assert!((back.tau[j] - t).abs() < 1e-8, "τ{j}: {:?}", back.tau);
        }
        let dw = (back.loop_wrench[0] - f.loop_wrench[0]).norm();
        assert!(dw < 1e-8, "loop wrench differs by {dw}");
    }
}

fn groups<'a>(doc: &'a roxmltree::Document, prefix: &str) -> Vec<roxmltree::Node<'a, 'a>> {
    doc.descendants()
        .filter(|n| {
            n.has_tag_name("g")
                && n.attribute("class")
                    .is_some_and(|c| c == prefix || c.starts_with(&format!("{prefix} ")))
        })
        .collect()
}

#[test]
fn fivebar_factor_graph_svg_has_one_node_per_variable_and_factor() {
    let robot = fivebar();
    let g = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
    let svg = fgdyn_viz::factor_graph_svg(&g, Default::default());
    let doc = roxmltree::Document::parse(&svg).expect("well-formed SVG");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let gr = g.graph();
    let circles = |gs: &[roxmltree::Node]| {
        gs.iter()
            .flat_map(|g| g.children().filter(|c| c.has_tag_name("circle")))
            .count()
    };
    let vars = groups(&doc, "var");
    let factors = groups(&doc, "factor");
    assert_eq!(circles(&vars), gr.num_variables());
    assert_eq!(circles(&factors), gr.num_factors());
    // 4 links × (V̇, F, q̈) + Floop + q̈_loop; 4 × 3 tree factors + closure, torque, planar.
    assert_eq!(gr.num_variables(), 14);
    assert_eq!(gr.num_factors(), 15);
    assert_eq!(groups(&doc, "var loop").len(), 2);
    assert_eq!(groups(&doc, "factor loop").len(), 2);
    let planar = groups(&doc, "factor planar");
    assert_eq!(planar.len(), 1);
    let dot = planar[0]
        .children()
        .find(|c| c.has_tag_name("circle"))
        .unwrap();
    assert_eq!(
        dot.attribute("fill"),
        Some("#ffffff"),
        "planar factor is hollow"
    );
    assert!(svg.contains(">planar</text>") && svg.contains(">closure</text>"));
    // Every factor edge has a factor at one end; the loop edges: closure → V̇ of both sides and
    // q̈_loop (3), loop torque → Floop, planar → Floop, both sides' wrench factors → Floop.
    let edges: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("path") && n.attribute("class").is_some())
        .collect();
    let edge_count: usize = (0..gr.num_factors())
        .map(|f| gr.factor_blocks(fgdyn_elim::FactorId(f)).count())
        .sum();
    assert_eq!(edges.len(), edge_count);
    let loop_edges = edges
        .iter()
        .filter(|e| e.attribute("class") == Some("factor-edge loop"))
        .count();
    assert_eq!(loop_edges, 3 + 1 + 1 + 2);
    // The DOT form too.
    let dot = fgdyn_viz::factor_graph_dot(&g, Default::default());
    assert!(dot.contains("Floop1") && dot.contains("qddloop1"));
}
