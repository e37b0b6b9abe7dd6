//! The elimination DAGs of the paper's named orderings on the 3R arm (Fig. 5d, Fig. 7).

use fgdyn_dynamics::{DynamicsGraph, Known, Ordering};
use fgdyn_model::Robot;
use std::collections::BTreeSet;

fn rrr() -> Robot {
    Robot::from_urdf_file(fgdyn_testdata::models_dir().join("rrr.urdf")).unwrap()
}

/// The Bayes net as a set of (frontal, parent) name pairs.
fn edges(robot: &Robot, known: Known, ordering: Ordering) -> BTreeSet<(String, String)> {
    let graph = DynamicsGraph::new(robot, &vec![known; robot.dof()]).unwrap();
    let plan = graph.plan(&ordering).unwrap();
    let g = graph.graph();
    let mut out = BTreeSet::new();
    for c in plan.plan().conditionals() {
        for p in &c.parents {
            out.insert((
                g.var_name(c.frontal).to_string(),
                g.var_name(*p).to_string(),
            ));
        }
    }
    // every variable has a conditional
    assert_eq!(plan.plan().conditionals().len(), g.num_variables());
    out
}

fn pairs(list: &[(&str, &str)]) -> BTreeSet<(String, String)> {
    list.iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}

#[test]
fn rnea_ordering_gives_the_dag_of_fig_5d() {
    // τ_i | F_i;  F_i | V̇_i, F_{i+1};  V̇_i | V̇_{i−1};  V̇_1 has no parents.
    let expected = pairs(&[
        ("tau[1]", "F[1]"),
        ("tau[2]", "F[2]"),
        ("tau[3]", "F[3]"),
        ("F[1]", "Vdot[1]"),
        ("F[1]", "F[2]"),
        ("F[2]", "Vdot[2]"),
        ("F[2]", "F[3]"),
        ("F[3]", "Vdot[3]"),
        ("Vdot[3]", "Vdot[2]"),
        ("Vdot[2]", "Vdot[1]"),
    ]);
    assert_eq!(edges(&rrr(), Known::Qdd, Ordering::Rnea), expected);
}

#[test]
fn rnea_back_substitution_is_rneas_forward_then_backward_pass() {
    let robot = rrr();
    let graph = DynamicsGraph::new(&robot, &[Known::Qdd; 3]).unwrap();
    let plan = graph.plan(&Ordering::Rnea).unwrap();
    let order: Vec<&str> = plan
        .plan()
        .ordering()
        .as_slice()
        .iter()
        .rev()
        .map(|v| graph.graph().var_name(*v))
        .collect();
    assert_eq!(
        order,
        ["Vdot[1]", "Vdot[2]", "Vdot[3]", "F[3]", "F[2]", "F[1]", "tau[1]", "tau[2]", "tau[3]"]
    );
    // No separator factor is left over: every step used up exactly its rows.
    assert_eq!(plan.plan().fill_in(), 0);
    // The paper's orderings run on the compiled executor.
    assert!(plan.plan().is_compiled());
    for (known, ordering) in [(Known::Tau, Ordering::Aba), (Known::Tau, Ordering::Crba)] {
        let p = DynamicsGraph::new(&robot, &[known; 3])
            .unwrap()
            .plan(&ordering)
            .unwrap();
        assert!(p.plan().is_compiled(), "{}", ordering.name());
    }
}

#[test]
fn crba_dag_has_more_edges_than_aba_dag() {
    let robot = rrr();
    let crba = edges(&robot, Known::Tau, Ordering::Crba);
    let aba = edges(&robot, Known::Tau, Ordering::Aba);
    assert!(
        crba.len() > aba.len(),
        "crba {} edges, aba {} edges",
        crba.len(),
        aba.len()
    );
    // CRBA couples every joint acceleration (M is dense): q̈_i | q̈_j for all i < j in its order.
    for (a, b) in [
        ("qdd[3]", "qdd[2]"),
        ("qdd[3]", "qdd[1]"),
        ("qdd[2]", "qdd[1]"),
    ] {
        assert!(
            crba.contains(&(a.to_string(), b.to_string())),
            "crba lacks {a} | {b}"
        );
    }
    // ABA: q̈_i depends only on its parent's acceleration, never on another q̈.
    assert!(aba
        .iter()
        .all(|(f, p)| !(f.starts_with("qdd") && p.starts_with("qdd"))));
}

#[test]
fn custom_orderings_accept_link_and_joint_names() {
    let robot = rrr();
    let graph = DynamicsGraph::new(&robot, &[Known::Qdd, Known::Tau, Known::Tau]).unwrap();
    // Table III style: a user order mixing canonical names, link names and joint names.
    let names: Vec<String> = [
        "tau[j1]",
        "F[link1]",
        "F[2]",
        "F[link3]",
        "Vdot[3]",
        "qdd[j3]",
        "Vdot[link2]",
        "qdd[2]",
        "Vdot[1]",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let plan = graph.plan(&Ordering::Custom(names)).unwrap();
    assert_eq!(plan.plan().conditionals().len(), 9);
    // A known variable, a missing variable and an unknown name are errors naming them.
    let err = graph
        .plan(&Ordering::Custom(vec!["qdd[1]".into()]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("qdd[1]") && err.contains("known"), "{err}");
    let err = graph
        .plan(&Ordering::Custom(vec!["F[1]".into()]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing"), "{err}");
    let err = graph
        .plan(&Ordering::Custom(vec!["G[1]".into()]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("G[1]"), "{err}");
}
