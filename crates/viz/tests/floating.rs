//! A floating base (Solo-12 of `tests/reference/models` with its free-flyer root) drawn as
//! link 0, alone and standing on its four feet (rigid point contacts): every picture of every
//! ordering is made without a panic, the factor graphs are well-formed SVG with one circle per
//! variable and one dot per factor, the base's `V̇₀` / `F₀` / `μ₀` labelled with index 0.

mod common;

use fgdyn_dynamics::{DynamicsGraph, Known, LoopProblem, Ordering, OrderingMethod, TreeJoint};
use fgdyn_model::Robot;

fn solo() -> Robot {
    Robot::from_urdf_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/reference/models/solo12.urdf"
    ))
    .unwrap()
    .with_floating_base()
}

/// The graph on four point contacts: `root` says what is given at the free-flyer joint
/// (`Passive`: inverse dynamics with the minimum-norm contact forces, `Free`: forward).
fn on_feet(robot: &Robot, known: Known, root: TreeJoint) -> DynamicsGraph {
    let feet = r#"[{"link": "FL_FOOT", "type": "point"}, {"link": "FR_FOOT", "type": "point"},
                   {"link": "HL_FOOT", "type": "point"}, {"link": "HR_FOOT", "type": "point"}]"#;
    let contacts = robot.contacts_from_str(feet, "feet.json").unwrap();
    let mut problem = LoopProblem::from_known(&vec![known; robot.dof()]);
    problem.root = root;
    DynamicsGraph::with_contacts(robot, &contacts, problem).unwrap()
}

fn count(doc: &roxmltree::Document, prefix: &str) -> usize {
    doc.descendants()
        .filter(|n| {
            n.has_tag_name("g")
                && n.attribute("class")
                    .is_some_and(|c| c == prefix || c.starts_with(&format!("{prefix} ")))
        })
        .flat_map(|g| g.children().filter(|c| c.has_tag_name("circle")))
        .count()
}

/// Every picture of `g` under every ordering that plans it (all of them must).
fn draw_everything(g: &DynamicsGraph, named: &[Ordering]) -> String {
    let svg = fgdyn_viz::factor_graph_svg(g, fgdyn_viz::FactorGraphOptions { show_known: true });
    let doc = roxmltree::Document::parse(&svg).expect("well-formed SVG");
    assert_eq!(count(&doc, "var"), g.graph().num_variables());
    assert_eq!(count(&doc, "factor"), g.graph().num_factors());
    let dot = fgdyn_viz::factor_graph_dot(g, Default::default());
    common::parse_dot(&dot).unwrap_or_else(|e| panic!("factor graph DOT: {e}"));
    let mut orderings = named.to_vec();
    orderings.extend(
        [
            OrderingMethod::Colamd,
            OrderingMethod::Amd,
            OrderingMethod::NestedDissection,
            OrderingMethod::MinDegree,
            OrderingMethod::Natural,
        ]
        .map(Ordering::Generic),
    );
    let mut plans = Vec::new();
    for o in &orderings {
        let p = g.plan(o).unwrap_or_else(|e| panic!("{}: {e}", o.name()));
        for text in [
            fgdyn_viz::matrix_svg(&p, false),
            fgdyn_viz::matrix_svg(&p, true),
            fgdyn_viz::dag_svg(&p),
            fgdyn_viz::bayes_tree_svg(&p),
        ] {
            roxmltree::Document::parse(&text).expect("well-formed SVG");
        }
        for dot in [fgdyn_viz::dag_dot(&p), fgdyn_viz::bayes_tree_dot(&p)] {
            common::parse_dot(&dot).unwrap_or_else(|e| panic!("{}: {e}", o.name()));
        }
        let listing = fgdyn_viz::algorithm_listing(&p);
        assert_eq!(
            listing
                .lines()
                .filter(|l| l.contains(" flops  (backsub"))
                .count(),
            g.graph().num_variables()
        );
        if g.num_loops() == 0 {
            assert_eq!(
                fgdyn_viz::elimination_steps_svg(&p).len(),
                g.graph().num_variables()
            );
        }
        plans.push(p);
    }
    let html = fgdyn_viz::explain_html(&plans, 0);
    assert!(html.contains("root_joint: "));
    svg
}

#[test]
fn a_floating_base_is_link_0() {
    let robot = solo();
    let n = robot.dof() + 1;
    // Forward dynamics: V̇₀ unknown, F₀ (the root's τ) given, drawn as a known square.
    let g = DynamicsGraph::new(&robot, &vec![Known::Tau; n]).unwrap();
    let svg = draw_everything(&g, &[Ordering::Crba, Ordering::Aba]);
    assert!(
        svg.contains(">V\u{307}₀</text>")
            && svg.contains("(6) wrench balance of the floating base")
    );
    assert!(svg.contains("<title>F[0]: wrench on the floating base"));
    // Inverse dynamics: F₀ unknown, V̇₀ given.
    let g = DynamicsGraph::new(&robot, &vec![Known::Qdd; n]).unwrap();
    let svg = draw_everything(&g, &[Ordering::Rnea]);
    assert!(svg.contains(">F₀</text>") && !svg.contains("<title>Vdot[0] ("));
    assert!(svg.contains("<title>Vdot[0]: base acceleration (known)"));
    let p = g.plan(&Ordering::Rnea).unwrap();
    let listing = fgdyn_viz::algorithm_listing(&p);
    // F₀ read off the base's wrench balance: its four root joints' wrenches.
    let f0 = listing
        .lines()
        .find(|l| l.contains("F₀ ←"))
        .expect("a line for F₀");
    assert_eq!(f0.matches("ᵀF").count(), 4, "{f0}");
}

#[test]
fn a_floating_base_on_four_feet() {
    let robot = solo();
    let g = on_feet(&robot, Known::Tau, TreeJoint::Free);
    let svg = draw_everything(&g, &[Ordering::Crba, Ordering::Aba]);
    assert!(svg.contains("4 rigid contacts") && svg.contains(">V\u{307}₀</text>"));
    assert_eq!(svg.matches("<g class=\"ground\">").count(), 4);
    assert_eq!(svg.matches("closure (acceleration) factor of").count(), 4);
    assert!(svg.contains(">F\u{2097}₁</text>") && svg.contains(">F\u{2097}₄</text>"));
    let g = on_feet(&robot, Known::Qdd, TreeJoint::Passive);
    let svg = draw_everything(&g, &[Ordering::Rnea]);
    assert!(svg.contains(">μ₀</text>"));
    assert_eq!(
        svg.matches("minimum-norm contact wrench factor of").count(),
        4
    );
    // Every q̈ given: the closures are left out, the world boxes hang from the forces.
    assert!(!svg.contains("closure (acceleration) factor of"));
    assert_eq!(svg.matches("<g class=\"ground\">").count(), 4);
}
