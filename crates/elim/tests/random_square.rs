//! Random sparse square hard systems: every ordering method agrees with a dense LU solve, and a
//! plan reused on new values still agrees. Random mixed hard/soft graphs agree with a KKT solve.

mod common;

use common::{build, build_mixed, dense, fill, other_links, rel_err, Rng, Spec};
use fgdyn_elim::ElimError;
use fgdyn_elim::{ordering, OrderingMethod, Plan, PlanOptions};
use nalgebra::{DMatrix, DVector};
use std::sync::atomic::{AtomicUsize, Ordering::SeqCst};

static MIXED_OK: AtomicUsize = AtomicUsize::new(0);
static MIXED_ALL: AtomicUsize = AtomicUsize::new(0);
use proptest::prelude::*;

fn spec_strategy() -> impl Strategy<Value = (Spec, Vec<usize>, u64)> {
    (2usize..9)
        .prop_flat_map(|n| {
            (
                prop::collection::vec(prop::sample::select(vec![1usize, 1, 2, 3, 6]), n),
                // topology: 0 chain, 1 tree, 2 random sparse
                0u8..3,
                prop::collection::vec(any::<u64>(), n),
                prop::collection::vec(0u8..3, n),
                prop::collection::vec(prop::bool::weighted(0.25), n),
                Just((0..n).collect::<Vec<usize>>()).prop_shuffle(),
                any::<u64>(),
            )
        })
        .prop_map(|(dims, topo, seeds, own_kind, merge, perm, seed)| {
            let n = dims.len();
            let links = (0..n)
                .map(|i| {
                    let s = seeds[i];
                    match topo {
                        0 => (i > 0).then(|| i - 1).into_iter().collect(),
                        1 => (i > 0).then(|| (s as usize) % i).into_iter().collect(),
                        _ => other_links(i, n, [s as usize, (s >> 8) as usize]),
                    }
                })
                .collect();
            (
                Spec {
                    dims,
                    links,
                    own_kind,
                    merge,
                },
                perm,
                seed,
            )
        })
}

fn check(plan: &Plan, g: &fgdyn_elim::Graph, values: &[f64]) -> Result<(), TestCaseError> {
    let (a, b, _, _) = dense(g, values);
    let sv = a.clone().singular_values();
    let cond = sv.max() / sv.min();
    prop_assume!(cond < 1e8);
    let expected = a.lu().solve(&b).expect("nonsingular");
    let sol = plan
        .solve(values)
        .map_err(|e| TestCaseError::fail(format!("{e}")))?;
    let err = rel_err(&sol, &expected);
    prop_assert!(err < 1e-9, "rel err {err}\n{}", plan.describe());
    Ok(())
}

/// Every ordering method, the custom one the permutation `perm` of the variables `v0, v1, …`.
fn every_method(perm: &[usize]) -> [OrderingMethod; 6] {
    [
        OrderingMethod::Natural,
        OrderingMethod::Colamd,
        OrderingMethod::Amd,
        OrderingMethod::NestedDissection,
        OrderingMethod::MinDegree,
        OrderingMethod::Custom(perm.iter().map(|&i| format!("v{i}")).collect()),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn every_ordering_matches_dense_lu((spec, perm, seed) in spec_strategy()) {
        let g = build(&spec);
        let mut rng = Rng(seed | 1);
        let values = fill(&g, &mut rng);
        let values2 = fill(&g, &mut rng);
        let methods = every_method(&perm);
        for m in &methods {
            let ord = ordering(&g, m).map_err(|e| TestCaseError::fail(format!("{m:?}: {e}")))?;
            let plan = Plan::new(&g, &ord).map_err(|e| TestCaseError::fail(format!("{m:?}: {e}")))?;
            check(&plan, &g, &values)?;
            // Same plan, new values.
            check(&plan, &g, &values2)?;
            // Pure QR (no substitution, no LU) agrees too.
            let qr = Plan::with_options(&g, &ord, PlanOptions { substitution: false, dense_lu: false, compiled: false })
                .map_err(|e| TestCaseError::fail(format!("{e}")))?;
            check(&qr, &g, &values)?;
            // The general executor on the same plan as the compiled one.
            let general = Plan::with_options(&g, &ord, PlanOptions { compiled: false, ..PlanOptions::default() })
                .map_err(|e| TestCaseError::fail(format!("{e}")))?;
            prop_assert!(!general.is_compiled());
            check(&general, &g, &values)?;
        }
    }
}

/// KKT solution of min ‖S x − d‖² s.t. H x = e, or `None` if the KKT matrix is ill conditioned.
fn kkt(
    h: &DMatrix<f64>,
    e: &DVector<f64>,
    s: &DMatrix<f64>,
    d: &DVector<f64>,
) -> Option<DVector<f64>> {
    let (k, r) = common::kkt_system(h, e, s, d);
    let sv = k.clone().singular_values();
    if sv.max() / sv.min() > 1e8 {
        return None;
    }
    Some(k.lu().solve(&r)?.rows(0, h.ncols()).into_owned())
}

#[test]
fn mixed_hard_soft_mostly_solves() {
    mixed_hard_soft_matches_kkt();
    let (ok, all) = (MIXED_OK.load(SeqCst), MIXED_ALL.load(SeqCst));
    println!("mixed: {ok} of {all} plans solved");
    assert!(ok * 2 > all, "only {ok} of {all} mixed plans solved");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    fn mixed_hard_soft_matches_kkt(
        (spec, perm, seed) in spec_strategy(),
        soft in prop::collection::vec(any::<bool>(), 8),
    ) {
        let g = build_mixed(&spec, &soft);
        let mut rng = Rng(seed | 1);
        let methods = every_method(&perm);
        let plans: Vec<Plan> = methods
            .iter()
            .map(|m| Plan::new(&g, &ordering(&g, m).unwrap()).unwrap())
            .collect();
        for _ in 0..2 {
            let values = fill(&g, &mut rng);
            let (h, e, s, d) = dense(&g, &values);
            let Some(expected) = kkt(&h, &e, &s, &d) else { continue };
            let mut ok = 0;
            for plan in &plans {
                match plan.solve(&values) {
                    Ok(sol) => {
                        let err = rel_err(&sol, &expected);
                        prop_assert!(err < 1e-8, "rel err {err}\n{}", plan.describe());
                        ok += 1;
                    }
                    // Documented limitation: structurally sufficient but numerically rank
                    // deficient hard rows on a variable are reported, not re-planned.
                    Err(ElimError::RankDeficient { .. }) => {}
                    Err(e) => return Err(TestCaseError::fail(format!("{e}\n{}", plan.describe()))),
                }
            }
            MIXED_OK.fetch_add(ok, SeqCst);
            MIXED_ALL.fetch_add(plans.len(), SeqCst);
        }
    }
}
