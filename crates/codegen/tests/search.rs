//! The ordering search: its incremental cost model is `Plan::flops`, and it finds the paper's
//! Table III result (3R arm, hybrid with q̈ known at joint 1: a custom order at 561 flops).
use fgdyn_codegen::search::{
    candidate, named_orderings, ordering_flops, search, Objective, SearchOptions, Structure,
};
use fgdyn_dynamics::{DynamicsGraph, Known};
use fgdyn_model::Robot;
use std::time::Duration;

fn robot(name: &str) -> Robot {
    Robot::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/").to_string() + name)
        .unwrap()
}

fn problems(n: usize) -> Vec<Vec<Known>> {
    vec![
        vec![Known::Qdd; n],
        vec![Known::Tau; n],
        (0..n)
            .map(|j| if j == 0 { Known::Qdd } else { Known::Tau })
            .collect(),
    ]
}

#[test]
fn the_cost_model_is_plan_flops() {
    let mut checked = 0;
    for name in ["rrr.urdf", "planar_rr.urdf", "puma560.urdf"] {
        let r = robot(name);
        for known in problems(r.dof()) {
            let g = DynamicsGraph::new(&r, &known).unwrap();
            let s = Structure::new(&g);
            for o in named_orderings() {
                let Ok(ord) = g.ordering(&o) else { continue };
                let order: Vec<usize> = ord.0.iter().map(|v| v.0).collect();
                let Ok(plan) = g.plan(&o) else { continue };
                let model = ordering_flops(&s, &order);
                let lu_subst_only = plan
                    .plan()
                    .steps()
                    .iter()
                    .all(|st| matches!(st.method.name(), "substitution" | "dense-lu"));
                match model {
                    Some(f) => {
                        assert_eq!(f, plan.plan().flops(), "{name} {:?} {}", known, o.name());
                        checked += 1;
                    }
                    None => assert!(
                        !lu_subst_only,
                        "{name} {}: the model rejects a valid plan",
                        o.name()
                    ),
                }
            }
        }
    }
    assert!(checked > 40, "{checked} plans checked");
}

#[test]
fn table_iii_hybrid_3r_at_most_561_flops() {
    let r = robot("rrr.urdf");
    let g = DynamicsGraph::new(&r, &[Known::Qdd, Known::Tau, Known::Tau]).unwrap();
    let opts = SearchOptions {
        budget: Duration::from_secs(120),
        ..SearchOptions::default()
    };
    let res = search(&g, &opts, &mut |_| {}).unwrap();
    assert!(res.proved_optimal, "9 variables: exhaustive");
    assert!(res.best.flops <= 561, "{} flops", res.best.flops);
    // The plan of the found ordering says the same.
    let order: Vec<usize> = res
        .best
        .ordering
        .iter()
        .map(|n| g.graph().var(n).unwrap().0)
        .collect();
    assert_eq!(candidate(&g, &order).unwrap().flops, res.best.flops);
    // No named ordering beats it.
    for (name, c) in &res.named {
        if let Ok(c) = c {
            assert!(c.flops >= res.best.flops, "{name}: {}", c.flops);
        }
    }
}

#[test]
fn puma_forward_no_worse_than_aba_and_time_objective_runs() {
    let r = robot("puma560.urdf");
    let g = DynamicsGraph::new(&r, &[Known::Tau; 6]).unwrap();
    let opts = SearchOptions {
        budget: Duration::from_millis(500),
        ..SearchOptions::default()
    };
    let res = search(&g, &opts, &mut |_| {}).unwrap();
    let aba = res
        .named
        .iter()
        .find(|(n, _)| n == "aba")
        .unwrap()
        .1
        .clone()
        .unwrap();
    assert!(
        res.best.flops <= aba.flops,
        "{} > aba {}",
        res.best.flops,
        aba.flops
    );
    let timed = search(
        &g,
        &SearchOptions {
            objective: Objective::Time,
            budget: Duration::from_millis(200),
            ..SearchOptions::default()
        },
        &mut |_| {},
    )
    .unwrap();
    assert!(timed.best.nanos.is_some_and(|ns| ns > 0.0));
}
