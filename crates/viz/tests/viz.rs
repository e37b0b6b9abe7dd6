//! The pictures and the listing, checked against the paper's figures on the 3R arm and for
//! well-formedness on the PUMA 560 under every ordering and problem.

mod common;

use common::{graphviz_accepts, model, parse_dot, pos, Dot};
use fgdyn_dynamics::{DynamicsGraph, DynamicsPlan, Known, Ordering};
use fgdyn_viz::{FactorGraphOptions, Pass};
use std::collections::BTreeSet;

fn plan(robot: &str, known: Known, ordering: Ordering) -> DynamicsPlan {
    let r = model(robot);
    DynamicsGraph::new(&r, &vec![known; r.dof()])
        .unwrap()
        .plan(&ordering)
        .unwrap()
}

/// Parses SVG, checks the root, and counts `<g class=CLASS>` groups.
fn count_groups(svg: &str, class: &str) -> usize {
    let doc = roxmltree::Document::parse(svg).expect("well-formed SVG");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    doc.descendants()
        .filter(|n| n.has_tag_name("g") && n.attribute("class") == Some(class))
        .count()
}

/// Elements `tag` inside the groups of class `class`.
fn count_in_groups(svg: &str, class: &str, tag: &str) -> usize {
    let doc = roxmltree::Document::parse(svg).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("g") && n.attribute("class") == Some(class))
        .flat_map(|g| g.children().filter(|c| c.has_tag_name(tag)))
        .count()
}

fn check_dot(text: &str) -> Dot {
    let d = parse_dot(text).unwrap_or_else(|e| panic!("bad DOT: {e}\n{text}"));
    match graphviz_accepts(text) {
        Some(r) => r.expect("Graphviz rejects the DOT"),
        None => eprintln!("(Graphviz not installed: structural DOT check only)"),
    }
    d
}

#[test]
fn factor_graph_of_the_3r_arm_has_the_paper_counts() {
    let r = model("rrr.urdf");
    let g = DynamicsGraph::new(&r, &[Known::Qdd; 3]).unwrap();
    let svg = fgdyn_viz::factor_graph_svg(&g, FactorGraphOptions::default());
    // τ, F, V̇ per link as circles, three factors per link as dots, nothing known drawn.
    assert_eq!(count_in_groups(&svg, "var", "circle"), 9);
    assert_eq!(count_in_groups(&svg, "factor", "circle"), 9);
    assert_eq!(count_groups(&svg, "known"), 0);
    for l in ["τ₁", "F₂", "V\u{307}₃"] {
        assert!(svg.contains(&format!(">{l}</text>")), "label {l}");
    }
    // 19 variable-factor edges: (5) 1+2+2, (6) 3+3+2, (7) 2+2+2.
    assert_eq!(
        roxmltree::Document::parse(&svg)
            .unwrap()
            .descendants()
            .filter(|n| n.attribute("class") == Some("factor-edge"))
            .count(),
        19
    );
    // With the known quantities: q̈₁..q̈₃ and V̇₀ as squares.
    let svg = fgdyn_viz::factor_graph_svg(&g, FactorGraphOptions { show_known: true });
    assert_eq!(count_in_groups(&svg, "known", "rect"), 4);
    assert_eq!(count_in_groups(&svg, "var", "circle"), 9);
    assert!(svg.contains(">q\u{308}₂</text>") && svg.contains(">V\u{307}₀</text>"));
    // Forward dynamics: q̈ circles, τ squares.
    let g = DynamicsGraph::new(&r, &[Known::Tau; 3]).unwrap();
    let svg = fgdyn_viz::factor_graph_svg(&g, FactorGraphOptions { show_known: true });
    assert_eq!(count_in_groups(&svg, "known", "rect"), 4);
    assert_eq!(count_in_groups(&svg, "factor", "circle"), 9);
}

#[test]
fn factor_graph_layout_is_one_column_per_link_and_one_row_per_kind() {
    let r = model("rrr.urdf");
    let g = DynamicsGraph::new(&r, &[Known::Qdd; 3]).unwrap();
    let d = check_dot(&fgdyn_viz::factor_graph_dot(
        &g,
        FactorGraphOptions { show_known: true },
    ));
    assert!(!d.directed);
    assert_eq!(d.nodes.len(), 9 + 9 + 4);
    assert_eq!(
        d.graph_attrs.get("layout").map(String::as_str),
        Some("neato")
    );
    // Rows (DOT y grows upwards): τ above F above V̇ above q̈; columns by link.
    let y = |id: &str| pos(&d.nodes[id]).1;
    let x = |id: &str| pos(&d.nodes[id]).0;
    for i in 1..=3 {
        assert!(y(&format!("tau{i}")) > y(&format!("F{i}")));
        assert!(y(&format!("F{i}")) > y(&format!("Vdot{i}")));
        assert!(y(&format!("Vdot{i}")) > y(&format!("known_qdd{i}")));
        assert_eq!(x(&format!("tau{i}")), x(&format!("Vdot{i}")));
    }
    assert!(x("known_Vdot0") < x("Vdot1") && x("Vdot1") < x("Vdot2") && x("Vdot2") < x("Vdot3"));
    // No two nodes on top of each other.
    let ps: Vec<(f64, f64)> = d.nodes.values().map(pos).collect();
    for (a, p) in ps.iter().enumerate() {
        for q in &ps[a + 1..] {
            assert!((p.0 - q.0).hypot(p.1 - q.1) > 30.0, "{p:?} {q:?}");
        }
    }
}

#[test]
fn tree_branches_get_the_next_free_columns() {
    // base → a → b, a → c: a depth-first walk puts b and then c to the right of a.
    let urdf = r#"<robot name="y">
      <link name="base"/>
      <link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
      <link name="b"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
      <link name="c"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
      <joint name="ja" type="continuous"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint>
      <joint name="jb" type="continuous"><parent link="a"/><child link="b"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/></joint>
      <joint name="jc" type="continuous"><parent link="a"/><child link="c"/><origin xyz="0 1 0"/><axis xyz="0 0 1"/></joint>
    </robot>"#;
    let r = fgdyn_model::Robot::from_urdf_str(urdf, "y.urdf").unwrap();
    let g = DynamicsGraph::new(&r, &[Known::Qdd; 3]).unwrap();
    let d = check_dot(&fgdyn_viz::factor_graph_dot(
        &g,
        FactorGraphOptions::default(),
    ));
    let x = |id: &str| pos(&d.nodes[id]).0;
    assert!(x("Vdot1") < x("Vdot2") && x("Vdot2") < x("Vdot3"));
    let svg = fgdyn_viz::factor_graph_svg(&g, FactorGraphOptions::default());
    assert_eq!(count_in_groups(&svg, "var", "circle"), 9);
    let p = g.plan(&Ordering::Rnea).unwrap();
    assert_eq!(count_groups(&fgdyn_viz::dag_svg(&p), "var"), 9);
    check_dot(&fgdyn_viz::bayes_tree_dot(&p));
}

#[test]
fn rnea_dag_of_the_3r_arm_is_fig_5d() {
    let p = plan("rrr.urdf", Known::Qdd, Ordering::Rnea);
    let d = check_dot(&fgdyn_viz::dag_dot(&p));
    assert!(d.directed);
    let edges: BTreeSet<(String, String, String)> = d
        .edges
        .iter()
        .map(|(a, b, at)| (a.clone(), b.clone(), at["class"].clone()))
        .collect();
    // parent → frontal: τᵢ | Fᵢ;  Fᵢ | V̇ᵢ, Fᵢ₊₁;  V̇ᵢ | V̇ᵢ₋₁.
    let e = |a: &str, b: &str, c: &str| (a.to_string(), b.to_string(), c.to_string());
    let expected: BTreeSet<_> = [
        e("F1", "tau1", "backward"),
        e("F2", "tau2", "backward"),
        e("F3", "tau3", "backward"),
        e("Vdot1", "F1", "backward"),
        e("F2", "F1", "backward"),
        e("Vdot2", "F2", "backward"),
        e("F3", "F2", "backward"),
        e("Vdot3", "F3", "backward"),
        e("Vdot1", "Vdot2", "forward"),
        e("Vdot2", "Vdot3", "forward"),
    ]
    .into_iter()
    .collect();
    assert_eq!(edges, expected);
    let svg = fgdyn_viz::dag_svg(&p);
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let count = |c: &str| {
        doc.descendants()
            .filter(|n| n.has_tag_name("path") && n.attribute("class") == Some(c))
            .count()
    };
    assert_eq!((count("forward"), count("backward")), (2, 8));
    assert!(svg.contains("marker-end"));
}

#[test]
fn rnea_algorithm_of_the_3r_arm_is_algorithm_1() {
    let p = plan("rrr.urdf", Known::Qdd, Ordering::Rnea);
    let lines = fgdyn_viz::algorithm_lines(&p);
    let seq: Vec<(&str, Pass)> = lines.iter().map(|l| (l.name.as_str(), l.pass)).collect();
    use Pass::*;
    assert_eq!(
        seq,
        [
            ("Vdot[1]", Forward),
            ("Vdot[2]", Forward),
            ("Vdot[3]", Forward),
            ("F[3]", Backward),
            ("F[2]", Backward),
            ("F[1]", Backward),
            ("tau[1]", Backward),
            ("tau[2]", Backward),
            ("tau[3]", Backward),
        ]
    );
    // The paper's equations, read off the graph's factors.
    assert_eq!(lines[0].text, "V̇₁ ← Ad(T₁₀)V̇₀ + A₁q̈₁ + ad(V₁)A₁q̇₁");
    assert_eq!(lines[1].text, "V̇₂ ← Ad(T₂₁)V̇₁ + A₂q̈₂ + ad(V₂)A₂q̇₂");
    assert_eq!(lines[3].text, "F₃ ← G₃V̇₃ − ad(V₃)ᵀG₃V₃ − G₃[0; g₃]");
    assert_eq!(
        lines[4].text,
        "F₂ ← Ad(T₃₂)ᵀF₃ + G₂V̇₂ − ad(V₂)ᵀG₂V₂ − G₂[0; g₂]"
    );
    assert_eq!(lines[6].text, "τ₁ ← A₁ᵀF₁");
    assert!(lines.iter().all(|l| l.method == "substitution"));
    // Back-substitution flops: V̇ᵢ|V̇ᵢ₋₁ 36, F₃|V̇₃ 36, Fᵢ|V̇ᵢ,Fᵢ₊₁ 72, τᵢ|Fᵢ 6.
    let back: Vec<u64> = lines.iter().map(|l| l.back_substitution_flops).collect();
    assert_eq!(back, [0, 36, 36, 36, 72, 72, 6, 6, 6]);
    let text = fgdyn_viz::algorithm_listing(&p);
    let f = text.find("forward pass").unwrap();
    let b = text.find("backward pass").unwrap();
    assert!(f < b);
    let order: Vec<usize> = ["V̇₁ ←", "V̇₂ ←", "V̇₃ ←", "F₃ ←", "F₂ ←", "F₁ ←", "τ₁ ←"]
        .iter()
        .map(|s| text.find(s).unwrap_or_else(|| panic!("{s} in\n{text}")))
        .collect();
    assert!(order.windows(2).all(|w| w[0] < w[1]) && order[2] < b && b < order[3]);
    assert!(text.contains(&format!("{} flops", p.plan().flops())));
    let sum: u64 = lines.iter().map(|l| l.flops).sum();
    assert_eq!(sum, p.plan().flops());
}

#[test]
fn other_orderings_fall_back_to_f_of_the_parents() {
    let p = plan("rrr.urdf", Known::Tau, Ordering::Aba);
    let lines = fgdyn_viz::algorithm_lines(&p);
    assert_eq!(lines.len(), 9);
    // ABA: q̈₁ first (from V̇₀ only), the q̈ and V̇ lines are the forward pass.
    assert_eq!(lines[0].name, "qdd[1]");
    for l in &lines {
        let parents = &p
            .plan()
            .conditionals()
            .iter()
            .find(|c| c.frontal == l.variable)
            .unwrap()
            .parents;
        if l.text.contains("f(") {
            for v in parents {
                assert!(
                    l.text.contains(&fgdyn_viz_label(&p, *v)),
                    "{} lacks a parent",
                    l.text
                );
            }
        }
    }
    assert!(lines.iter().any(|l| l.pass == Pass::Forward));
    assert!(lines.iter().any(|l| l.pass == Pass::Backward));
}

/// The label of a variable as the pictures write it.
fn fgdyn_viz_label(p: &DynamicsPlan, v: fgdyn_elim::VarId) -> String {
    let name = p.dynamics_graph().graph().var_name(v).to_string();
    let (pre, rest) = name.split_once('[').unwrap();
    let i: usize = rest.trim_end_matches(']').parse().unwrap();
    let sym = match pre {
        "Vdot" => "V\u{307}",
        "F" => "F",
        "qdd" => "q\u{308}",
        _ => "τ",
    };
    let sub: String = i
        .to_string()
        .chars()
        .map(|c| char::from_u32(0x2080 + c.to_digit(10).unwrap()).unwrap())
        .collect();
    format!("{sym}{sub}")
}

#[test]
fn matrix_blocks_are_drawn_to_scale_and_fill_in_is_marked() {
    let p = plan("rrr.urdf", Known::Qdd, Ordering::Rnea);
    let svg = fgdyn_viz::matrix_svg(&p, false);
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let blocks: Vec<_> = doc
        .descendants()
        .filter(|n| {
            n.has_tag_name("rect") && n.attribute("class").is_some_and(|c| c.starts_with("block"))
        })
        .collect();
    assert_eq!(blocks.len(), 19);
    let size = |n: &roxmltree::Node| -> (f64, f64) {
        (
            n.attribute("width").unwrap().parse::<f64>().unwrap() + 1.2,
            n.attribute("height").unwrap().parse::<f64>().unwrap() + 1.2,
        )
    };
    let mut sizes: Vec<(i64, i64)> = blocks
        .iter()
        .map(|b| {
            let (w, h) = size(b);
            ((w / 12.0).round() as i64, (h / 12.0).round() as i64)
        })
        .collect();
    sizes.sort();
    sizes.dedup();
    // 6×6 (Ad, G, ±I), 1×6 (A_iᵀ on F_i), 1×1 (−1 on τ_i).
    assert_eq!(sizes, [(1, 1), (6, 1), (6, 6)]);
    // R of the RNEA ordering has no fill-in; CRBA's has.
    let r = fgdyn_viz::matrix_svg(&p, true);
    assert_eq!(count_fill(&r), 0);
    assert!(r.contains("0 fill-in blocks"));
    let crba = plan("rrr.urdf", Known::Tau, Ordering::Crba);
    let r = fgdyn_viz::matrix_svg(&crba, true);
    assert_eq!(count_fill(&r), crba.plan().fill_in());
    assert!(crba.plan().fill_in() > 0);
}

fn count_fill(svg: &str) -> usize {
    roxmltree::Document::parse(svg)
        .unwrap()
        .descendants()
        .filter(|n| n.attribute("class") == Some("block fill-in"))
        .count()
}

#[test]
fn bayes_tree_has_one_box_per_clique_and_the_width_in_the_title() {
    let p = plan("rrr.urdf", Known::Qdd, Ordering::Rnea);
    let bt = p.plan().bayes_tree();
    let svg = fgdyn_viz::bayes_tree_svg(&p);
    assert_eq!(count_in_groups(&svg, "clique", "rect"), bt.cliques.len());
    assert!(svg.contains(&format!("width {} variables", bt.width())));
    let d = check_dot(&fgdyn_viz::bayes_tree_dot(&p));
    assert_eq!(d.nodes.len(), bt.cliques.len());
    assert_eq!(
        d.edges.len(),
        bt.cliques.iter().filter(|c| c.parent.is_some()).count()
    );
    // Roots above their children.
    for (k, c) in bt.cliques.iter().enumerate() {
        if let Some(par) = c.parent {
            assert!(pos(&d.nodes[&format!("c{par}")]).1 > pos(&d.nodes[&format!("c{k}")]).1);
        }
    }
}

#[test]
fn elimination_steps_show_the_game_of_fig_5() {
    let p = plan("rrr.urdf", Known::Qdd, Ordering::Rnea);
    let steps = fgdyn_viz::elimination_steps_svg(&p);
    assert_eq!(steps.len(), 9);
    assert_eq!(steps[0].0, "step01_tau3");
    assert_eq!(steps[8].0, "step09_Vdot1");
    for (k, (_, svg)) in steps.iter().enumerate() {
        // Every variable stays drawn; k + 1 of them hollow (eliminated).
        assert_eq!(
            count_groups(svg, "var") + count_groups(svg, "var eliminated"),
            9
        );
        assert_eq!(count_groups(svg, "var eliminated"), k + 1);
    }
    // After the last step nothing but the Bayes net is left.
    assert_eq!(count_groups(&steps[8].1, "factor"), 0);
    for (_, dot) in fgdyn_viz::elimination_steps_dot(&p) {
        check_dot(&dot);
    }
}

#[test]
fn every_picture_of_the_puma_is_well_formed() {
    let r = model("puma560.urdf");
    let n = r.dof();
    let knowns = [
        vec![Known::Qdd; n],
        vec![Known::Tau; n],
        (0..n)
            .map(|j| if j % 2 == 0 { Known::Qdd } else { Known::Tau })
            .collect(),
    ];
    for known in &knowns {
        let g = DynamicsGraph::new(&r, known).unwrap();
        for show_known in [false, true] {
            let o = FactorGraphOptions { show_known };
            count_groups(&fgdyn_viz::factor_graph_svg(&g, o), "var");
            check_dot(&fgdyn_viz::factor_graph_dot(&g, o));
        }
        for ordering in Ordering::all() {
            let Ok(p) = g.plan(&ordering) else { continue };
            assert_eq!(count_groups(&fgdyn_viz::dag_svg(&p), "var"), 3 * n);
            check_dot(&fgdyn_viz::dag_dot(&p));
            count_groups(&fgdyn_viz::bayes_tree_svg(&p), "clique");
            check_dot(&fgdyn_viz::bayes_tree_dot(&p));
            for filled in [false, true] {
                roxmltree::Document::parse(&fgdyn_viz::matrix_svg(&p, filled)).unwrap();
            }
            let text = fgdyn_viz::algorithm_listing(&p);
            assert_eq!(text.matches(" ← ").count(), 3 * n);
            assert_eq!(fgdyn_viz::elimination_steps_svg(&p).len(), 3 * n);
        }
    }
}

#[test]
fn matrix_dot_is_one_table_with_a_cell_per_block() {
    let r = model("rrr.urdf");
    let plan = DynamicsGraph::new(&r, &[Known::Tau; 3])
        .unwrap()
        .plan(&Ordering::Crba)
        .unwrap();
    for filled in [false, true] {
        let text = fgdyn_viz::matrix_dot(&plan, filled);
        check_dot(&text);
        // one header row plus one row per factor (A) or conditional (R)
        let rows = text.matches("<tr>").count();
        let expected = if filled {
            plan.plan().conditionals().len()
        } else {
            plan.dynamics_graph().graph().num_factors()
        };
        assert_eq!(rows, expected + 1, "filled {filled}");
        // blocks: one marked cell per factor block (A) or per frontal + parent (R)
        let cells = text.matches("title=\"").count();
        let expected: usize = if filled {
            plan.plan()
                .conditionals()
                .iter()
                .map(|c| 1 + c.parents.len())
                .sum()
        } else {
            let g = plan.dynamics_graph().graph();
            (0..g.num_factors())
                .map(|f| g.factor_blocks(fgdyn_elim::FactorId(f)).count())
                .sum()
        };
        assert_eq!(cells, expected, "filled {filled}");
        // CRBA's fill-in shows in R
        assert_eq!(
            text.matches("bgcolor").count(),
            if filled { plan.plan().fill_in() } else { 0 }
        );
    }
}
