//! Closed-loop solves (`DynamicsPlan::solve_into`, reused plan and workspace, the fill of
//! every factor included) per ordering: `cargo bench -p fgdyn-dynamics --bench loops`.
//!
//! Models: fourbar.sdf (tests/reference; forward, inverse with jA actuated), GTDynamics'
//! jumping_robot.sdf (forward, inverse with j0 j1 j3 actuated) and the bundled fivebar.sdf
//! (forward, inverse with jA jE actuated) — problems with the loop joints passive, so the same
//! bench runs on older trees of the code for before/after comparisons; and, for the loop joint
//! actuated, models/fivebar_gtdynamics.sdf with j1 and j5 actuated (drop that row to run the
//! bench on code from before loop joints were actuable).
use criterion::{BenchmarkId, Criterion};
use fgdyn_dynamics::{DynamicsGraph, Input, LoopProblem, OrderingMethod};
use fgdyn_model::Robot;
use std::hint::black_box;

fn path(rel: &str) -> String {
    format!("{}/../../{rel}", env!("CARGO_MANIFEST_DIR"))
}

fn main() {
    let mut c = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(300))
        .measurement_time(std::time::Duration::from_secs(1))
        .sample_size(20)
        .configure_from_args();
    let models: [(&str, &str, &[&str]); 4] = [
        ("fourbar", "tests/reference/models/fourbar.sdf", &["jA"]),
        (
            "jumping_robot",
            "tests/reference/models/gtdynamics/jumping_robot.sdf",
            &["j0", "j1", "j3"],
        ),
        ("fivebar", "models/fivebar.sdf", &["jA", "jE"]),
        (
            "fivebar_gtdynamics",
            "models/fivebar_gtdynamics.sdf",
            &["j1", "j5"],
        ),
    ];
    for (name, file, actuated) in models {
        let robot = Robot::from_file(path(file)).unwrap();
        let n = robot.dof();
        let mut group = c.benchmark_group(format!("loops/{name}"));
        for (problem, lp) in [
            ("forward", LoopProblem::forward(&robot)),
            (
                "inverse",
                LoopProblem::inverse_named(&robot, actuated).unwrap(),
            ),
        ] {
            let graph = DynamicsGraph::from_robot(&robot, lp).unwrap();
            for method in [OrderingMethod::Colamd, OrderingMethod::Natural] {
                let plan = graph.plan(&method).unwrap();
                let mut ws = plan.new_workspace();
                let mut out = plan.new_output();
                // At rest (q = 0 is assembled, q̇ = 0, q̈ = 0 consistent); vectors of the tree
                // joints only (loop joints: τ = 0 or θ̈ = 0 given).
                let (q, qd) = (vec![0.0; n], vec![0.0; n]);
                let (qdd, mut tau) = (vec![0.0; n], vec![0.5; n]);
                let mut k = 0usize;
                group.bench_function(BenchmarkId::new(problem, method.name()), |b| {
                    b.iter(|| {
                        k = k.wrapping_add(1);
                        tau[0] = 0.5 + 1e-6 * (k % 64) as f64;
                        let input = Input::new(&q, &qd, &qdd, &tau);
                        plan.solve_into(&mut ws, black_box(&input), &mut out)
                            .unwrap();
                        black_box(out.tau[0] + out.qdd[0])
                    })
                });
            }
        }
        group.finish();
    }
    c.final_summary();
}
