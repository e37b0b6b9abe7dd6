//! Bayes net, Bayes tree, fill-in and ordering structure on small examples checked by hand.

use fgdyn_elim::{
    ordering, BlockKind, FactorKind, Graph, Ordering, OrderingMethod, PivotMethod, Plan,
    PlanOptions, VarId,
};

/// Stacked (QR) elimination only, as GTSAM does: every gathered factor is merged.
const QR_ONLY: PlanOptions = PlanOptions {
    substitution: false,
    dense_lu: false,
    compiled: false,
};

/// Chain x1 – x2 – x3 with dense blocks: f0(x1), f1(x1, x2), f2(x2, x3), all 2-dim.
fn chain() -> (Graph, Vec<VarId>) {
    let mut g = Graph::new();
    let x: Vec<VarId> = (1..=3)
        .map(|i| g.add_variable(format!("x{i}"), 2))
        .collect();
    g.add_factor(FactorKind::Hard, 2, &[(x[0], BlockKind::Dense)])
        .unwrap();
    g.add_factor(
        FactorKind::Hard,
        2,
        &[(x[0], BlockKind::Dense), (x[1], BlockKind::Dense)],
    )
    .unwrap();
    g.add_factor(
        FactorKind::Hard,
        2,
        &[(x[1], BlockKind::Dense), (x[2], BlockKind::Dense)],
    )
    .unwrap();
    (g, x)
}

#[test]
fn chain_bayes_net_and_tree() {
    let (g, x) = chain();
    let ord = ordering(&g, &OrderingMethod::Natural).unwrap();
    let plan = Plan::with_options(&g, &ord, QR_ONLY).unwrap();
    let c = plan.conditionals();
    assert_eq!(c.len(), 3);
    assert_eq!((c[0].frontal, c[0].parents.clone()), (x[0], vec![x[1]]));
    assert_eq!((c[1].frontal, c[1].parents.clone()), (x[1], vec![x[2]]));
    assert_eq!((c[2].frontal, c[2].parents.clone()), (x[2], vec![]));
    assert_eq!(plan.fill_in(), 0);
    // x1: gathers f0 (2 rows) and f1 (2 rows): 4 rows → one new 2-row factor on x2.
    let s0 = &plan.steps()[0];
    assert_eq!(s0.gathered, vec![0, 1]);
    assert_eq!(s0.hard_rows, 4);
    assert_eq!(s0.produced.len(), 1);
    let p = &plan.factors()[s0.produced[0]];
    assert_eq!((p.rows, p.vars.clone()), (2, vec![x[1]]));
    // Last step: exactly 2 rows on x3, no empty separator factor is created.
    assert!(plan.steps()[2].produced.is_empty());
    assert!(plan.leftovers().is_empty());
    assert_eq!(plan.factors().len(), 3 + 2);
    // Bayes tree: a path root {x2, x3} ← {x1 | x2}, width 2.
    let bt = plan.bayes_tree();
    assert_eq!(bt.cliques.len(), 2);
    assert_eq!(bt.roots, vec![0]);
    assert_eq!(bt.cliques[0].frontals, vec![x[1], x[2]]);
    assert!(bt.cliques[0].separator.is_empty());
    assert_eq!(bt.cliques[1].frontals, vec![x[0]]);
    assert_eq!(bt.cliques[1].separator, vec![x[1]]);
    assert_eq!(bt.cliques[1].parent, Some(0));
    assert_eq!(bt.cliques[0].children, vec![1]);
    assert_eq!(bt.width(), 2);
    assert_eq!(bt.scalar_width(), 4);
    assert!(plan.flops() > 0);
    assert_eq!(plan.describe().lines().count(), 3);
}

#[test]
fn chain_reverse_order_and_fill_in() {
    // Eliminating the middle of a chain first creates fill between its neighbours.
    let (g, x) = chain();
    let ord = Ordering(vec![x[1], x[0], x[2]]);
    let plan = Plan::with_options(&g, &ord, QR_ONLY).unwrap();
    let c = plan.conditionals();
    assert_eq!(c[0].parents, vec![x[0], x[2]]);
    assert_eq!(c[1].parents, vec![x[2]]);
    // (x1, x3) never shared a factor.
    assert_eq!(plan.fill_in(), 1);
    assert_eq!(plan.bayes_tree().width(), 3);
}

#[test]
fn dense_lu_conditionals_depend_on_the_pivot_factor_only() {
    // With dense LU pivots x1 is read from f0 alone (no parents) and substituted into f1,
    // which then determines x2 alone, and so on: no structurally zero parents.
    let (g, x) = chain();
    let ord = ordering(&g, &OrderingMethod::Natural).unwrap();
    let plan = Plan::new(&g, &ord).unwrap();
    for (k, c) in plan.conditionals().iter().enumerate() {
        assert_eq!((c.frontal, c.parents.clone()), (x[k], vec![]));
        assert!(matches!(
            plan.steps()[k].method,
            PivotMethod::DenseLu { .. }
        ));
    }
    assert_eq!(plan.fill_in(), 0);
    // Middle first: x2 | x1 from f1 (the lower-numbered square factor), f2 gains x1 (fill).
    let plan = Plan::new(&g, &Ordering(vec![x[1], x[0], x[2]])).unwrap();
    assert_eq!(plan.conditionals()[0].parents, vec![x[0]]);
    let f2 = &plan.factors()[plan.steps()[0].produced[0]];
    assert_eq!(f2.vars.len(), 2);
    // Both plans solve the same system.
    let mut v = g.new_values();
    for f in 0..g.num_factors() {
        let fid = fgdyn_elim::FactorId(f);
        for k in 0..g.factor_blocks(fid).count() {
            for (i, e) in v[g.block_range(fid, k)].iter_mut().enumerate() {
                *e = 1.0 + ((f * 7 + k * 3 + i) % 5) as f64 * if i % 3 == 0 { 1.0 } else { 0.3 };
            }
        }
        for (i, e) in v[g.rhs_range(fid)].iter_mut().enumerate() {
            *e = i as f64 - 0.5;
        }
    }
    let a = Plan::new(&g, &ord).unwrap().solve(&v).unwrap();
    let b = Plan::with_options(&g, &ord, QR_ONLY)
        .unwrap()
        .solve(&v)
        .unwrap();
    let c = plan.solve(&v).unwrap();
    for i in 0..a.len() {
        assert!(
            (a[i] - b[i]).abs() < 1e-9 && (c[i] - b[i]).abs() < 1e-9,
            "{a:?} {b:?} {c:?}"
        );
    }
}

#[test]
fn substitution_keeps_factors_separate() {
    // Star: x0 = b; xi = A_i x0 + b_i. Eliminating x0 first by substitution gives each leaf
    // its own factor; the leaves' conditionals have no parents.
    let mut g = Graph::new();
    let x0 = g.add_variable("x0", 6);
    let leaves: Vec<VarId> = (1..4).map(|i| g.add_variable(format!("x{i}"), 6)).collect();
    g.add_factor(FactorKind::Hard, 6, &[(x0, BlockKind::Identity)])
        .unwrap();
    for &l in &leaves {
        g.add_factor(
            FactorKind::Hard,
            6,
            &[(l, BlockKind::Identity), (x0, BlockKind::Dense)],
        )
        .unwrap();
    }
    let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
    let s0 = &plan.steps()[0];
    assert_eq!(
        s0.method,
        PivotMethod::Substitution {
            factor: 0,
            sign: 1.0
        }
    );
    assert_eq!(s0.produced.len(), 3);
    for (&f, &l) in s0.produced.iter().zip(&leaves) {
        let fi = &plan.factors()[f];
        assert_eq!(fi.vars, vec![l]);
        // The leaf's identity block survives substitution.
        assert_eq!(fi.block_kinds, vec![BlockKind::Identity]);
    }
    for k in 1..4 {
        assert!(plan.conditionals()[k].parents.is_empty());
        assert!(matches!(
            plan.steps()[k].method,
            PivotMethod::Substitution { .. }
        ));
    }
    assert_eq!(plan.bayes_tree().roots.len(), 4);
}

#[test]
fn ordering_names_parse() {
    for (s, m) in [
        ("natural", OrderingMethod::Natural),
        ("colamd", OrderingMethod::Colamd),
        ("amd", OrderingMethod::Amd),
        ("nd", OrderingMethod::NestedDissection),
        ("md", OrderingMethod::MinDegree),
        ("custom", OrderingMethod::Custom(vec![])),
    ] {
        assert_eq!(s.parse::<OrderingMethod>().unwrap(), m);
        assert_eq!(m.name(), s);
    }
    assert_eq!(
        "custom:b,a".parse::<OrderingMethod>().unwrap(),
        OrderingMethod::Custom(vec!["b".into(), "a".into()])
    );
    assert!("bogus".parse::<OrderingMethod>().is_err());
}

#[test]
fn min_degree_on_a_star_eliminates_leaves_first() {
    let mut g = Graph::new();
    let c = g.add_variable("c", 1);
    let l: Vec<VarId> = (0..4).map(|i| g.add_variable(format!("l{i}"), 1)).collect();
    g.add_factor(FactorKind::Hard, 1, &[(c, BlockKind::Dense)])
        .unwrap();
    for &v in &l {
        g.add_factor(
            FactorKind::Hard,
            1,
            &[(v, BlockKind::Dense), (c, BlockKind::Dense)],
        )
        .unwrap();
    }
    let ord = ordering(&g, &OrderingMethod::MinDegree).unwrap();
    // After three leaves, c and l3 both have degree 1: the tie goes to the lower index.
    assert_eq!(ord.0, vec![l[0], l[1], l[2], c, l[3]]);
    let plan = Plan::new(&g, &ord).unwrap();
    assert_eq!(plan.fill_in(), 0);
    // A larger grid for nd / amd / colamd: valid permutations with modest fill.
    let mut g = Graph::new();
    let n = 6;
    let v: Vec<VarId> = (0..n * n)
        .map(|i| g.add_variable(format!("g{i}"), 1))
        .collect();
    for i in 0..n {
        for j in 0..n {
            let a = v[i * n + j];
            g.add_factor(FactorKind::Hard, 1, &[(a, BlockKind::Dense)])
                .unwrap();
            if j + 1 < n {
                g.add_factor(
                    FactorKind::Soft,
                    1,
                    &[(a, BlockKind::Dense), (v[i * n + j + 1], BlockKind::Dense)],
                )
                .unwrap();
            }
            if i + 1 < n {
                g.add_factor(
                    FactorKind::Soft,
                    1,
                    &[
                        (a, BlockKind::Dense),
                        (v[(i + 1) * n + j], BlockKind::Dense),
                    ],
                )
                .unwrap();
            }
        }
    }
    for m in ["natural", "colamd", "amd", "nd", "md"] {
        let ord = ordering(&g, &m.parse().unwrap()).unwrap();
        ord.check(&g).unwrap();
        let plan = Plan::new(&g, &ord).unwrap();
        assert!(
            plan.bayes_tree().width() <= 2 * n + 2,
            "{m}: {}",
            plan.bayes_tree().width()
        );
    }
}
