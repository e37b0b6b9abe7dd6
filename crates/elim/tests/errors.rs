//! Rank deficiency, inconsistency, structural underdetermination and bad input.

use fgdyn_elim::{ordering, BlockKind, ElimError, FactorKind, Graph, OrderingMethod, Plan, VarId};

fn natural(g: &Graph) -> Plan {
    Plan::new(g, &ordering(g, &OrderingMethod::Natural).unwrap()).unwrap()
}

#[test]
fn rank_deficient_names_variable_and_separator() {
    // a + b = 1 twice (2 rows on a, b) plus b = 1: the rows on `a` are [1; 1] (fine, rank 1 for
    // dim 1) — make `a` 2-dim instead with a singular block.
    let mut g = Graph::new();
    let a = g.add_variable("a", 2);
    let b = g.add_variable("b", 1);
    let f = g
        .add_factor(
            FactorKind::Hard,
            2,
            &[(a, BlockKind::Dense), (b, BlockKind::Dense)],
        )
        .unwrap();
    let h = g
        .add_factor(FactorKind::Hard, 1, &[(b, BlockKind::Dense)])
        .unwrap();
    let mut v = g.new_values();
    // a-block [[1, 2], [2, 4]] (column-major), singular.
    v[g.block_range(f, 0)].copy_from_slice(&[1.0, 2.0, 2.0, 4.0]);
    v[g.block_range(f, 1)].copy_from_slice(&[1.0, 0.0]);
    v[g.block_range(h, 0)][0] = 1.0;
    let plan = natural(&g);
    match plan.solve(&v) {
        Err(ElimError::RankDeficient { variables }) => assert_eq!(variables, vec!["a", "b"]),
        other => panic!("{other:?}"),
    }
    // Same with a pure QR plan.
    let qr = Plan::with_options(
        &g,
        &ordering(&g, &OrderingMethod::Natural).unwrap(),
        fgdyn_elim::PlanOptions {
            substitution: false,
            dense_lu: false,
            compiled: false,
        },
    )
    .unwrap();
    assert!(matches!(qr.solve(&v), Err(ElimError::RankDeficient { .. })));
    // Zero block: also rank deficient, not NaN.
    v[g.block_range(f, 0)].fill(0.0);
    assert!(matches!(
        plan.solve(&v),
        Err(ElimError::RankDeficient { .. })
    ));
}

#[test]
fn inconsistent_hard_constraints_are_reported() {
    // x = 1 and x - y = 0 and y = 2: overdetermined by one row, inconsistent.
    let mut g = Graph::new();
    let x = g.add_variable("x", 1);
    let y = g.add_variable("y", 1);
    let z = g.add_variable("z", 1);
    let f0 = g
        .add_factor(FactorKind::Hard, 1, &[(x, BlockKind::Identity)])
        .unwrap();
    g.add_factor(
        FactorKind::Hard,
        1,
        &[(x, BlockKind::Identity), (y, BlockKind::NegIdentity)],
    )
    .unwrap();
    let f2 = g
        .add_factor(FactorKind::Hard, 1, &[(y, BlockKind::Identity)])
        .unwrap();
    let f3 = g
        .add_factor(FactorKind::Hard, 1, &[(z, BlockKind::Identity)])
        .unwrap();
    let mut v = g.new_values();
    v[g.rhs_range(f0)][0] = 1.0;
    v[g.rhs_range(f2)][0] = 2.0;
    v[g.rhs_range(f3)][0] = 5.0;
    let plan = natural(&g);
    assert_eq!(plan.leftovers().len(), 1);
    match plan.solve(&v) {
        Err(ElimError::Inconsistent {
            variables,
            residual,
        }) => {
            assert_eq!(variables, vec!["x", "y"]);
            assert!((residual - 1.0).abs() < 1e-12);
        }
        other => panic!("{other:?}"),
    }
    // Consistent values: fine.
    v[g.rhs_range(f2)][0] = 1.0;
    assert_eq!(plan.solve(&v).unwrap(), vec![1.0, 1.0, 5.0]);
}

#[test]
fn structurally_underdetermined_is_a_plan_error() {
    // 6-dim variable with only 3 hard rows.
    let mut g = Graph::new();
    let x = g.add_variable("x", 6);
    let y = g.add_variable("y", 1);
    g.add_factor(
        FactorKind::Hard,
        3,
        &[(x, BlockKind::Dense), (y, BlockKind::Dense)],
    )
    .unwrap();
    g.add_factor(FactorKind::Hard, 1, &[(y, BlockKind::Identity)])
        .unwrap();
    let ord = ordering(&g, &OrderingMethod::Natural).unwrap();
    match Plan::new(&g, &ord) {
        Err(ElimError::Underdetermined { variables, .. }) => assert_eq!(variables, vec!["x"]),
        other => panic!("{other:?}"),
    }
    // A variable without any factor.
    let mut g = Graph::new();
    let a = g.add_variable("a", 1);
    g.add_variable("lonely", 2);
    g.add_factor(FactorKind::Hard, 1, &[(a, BlockKind::Identity)])
        .unwrap();
    let ord = ordering(&g, &OrderingMethod::Natural).unwrap();
    match Plan::new(&g, &ord) {
        Err(ElimError::Underdetermined { variables, .. }) => assert_eq!(variables, vec!["lonely"]),
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_graph_input() {
    let mut g = Graph::new();
    let x = g.add_variable("x", 2);
    let y = g.add_variable("y", 3);
    assert!(g
        .add_factor(FactorKind::Hard, 0, &[(x, BlockKind::Dense)])
        .is_err());
    assert!(g.add_factor(FactorKind::Hard, 2, &[]).is_err());
    assert!(g
        .add_factor(
            FactorKind::Hard,
            2,
            &[(x, BlockKind::Dense), (x, BlockKind::Dense)]
        )
        .is_err());
    assert!(g
        .add_factor(FactorKind::Hard, 2, &[(y, BlockKind::Identity)])
        .is_err());
    assert!(matches!(
        g.add_factor(FactorKind::Hard, 2, &[(VarId(7), BlockKind::Dense)]),
        Err(ElimError::UnknownVariable(7))
    ));
    g.add_variable("x", 1);
    assert!(matches!(
        g.validate(),
        Err(ElimError::InvalidVariable { .. })
    ));
}

#[test]
fn custom_ordering_errors_name_variables() {
    let mut g = Graph::new();
    for n in ["a", "b", "c"] {
        let v = g.add_variable(n, 1);
        g.add_factor(FactorKind::Hard, 1, &[(v, BlockKind::Identity)])
            .unwrap();
    }
    let custom = |l: &[&str]| OrderingMethod::Custom(l.iter().map(|s| s.to_string()).collect());
    match ordering(&g, &custom(&["a", "zz", "b", "c"])) {
        Err(ElimError::InvalidOrdering { variables, .. }) => assert_eq!(variables, vec!["zz"]),
        other => panic!("{other:?}"),
    }
    match ordering(&g, &custom(&["a", "b", "a", "c"])) {
        Err(ElimError::InvalidOrdering { variables, .. }) => assert_eq!(variables, vec!["a"]),
        other => panic!("{other:?}"),
    }
    match ordering(&g, &custom(&["c", "a"])) {
        Err(ElimError::InvalidOrdering { variables, .. }) => assert_eq!(variables, vec!["b"]),
        other => panic!("{other:?}"),
    }
    assert!(ordering(&g, &custom(&["c", "a", "b"])).is_ok());
}

#[test]
fn size_mismatch_is_an_error() {
    let mut g = Graph::new();
    let x = g.add_variable("x", 1);
    g.add_factor(FactorKind::Hard, 1, &[(x, BlockKind::Identity)])
        .unwrap();
    let plan = natural(&g);
    assert!(matches!(
        plan.solve(&[0.0]),
        Err(ElimError::SizeMismatch { .. })
    ));
}
