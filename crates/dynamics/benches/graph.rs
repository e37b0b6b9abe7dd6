//! Graph dynamics per ordering, with a reused plan and workspace, block filling included.
//! `cargo bench -p fgdyn-dynamics --bench graph`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use fgdyn_dynamics::{DynamicsGraph, Input, Known, Ordering, OrderingMethod, Output};
use fgdyn_model::Robot;
use std::hint::black_box;

const ROBOTS: [&str; 4] = ["puma560_std", "ur5", "panda", "talos_reduced"];

/// 1024 seeded states in [-1, 1] (a plain LCG, as Pinocchio's harness cycles random states).
fn states(n: usize) -> Vec<Vec<f64>> {
    let mut x: u64 = 0x2545_F491_4F6C_DD1D;
    (0..1024)
        .map(|_| {
            (0..n)
                .map(|_| {
                    x = x
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
                })
                .collect()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let dir = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/reference/models"
    );
    for name in ROBOTS {
        let robot = Robot::from_urdf_file(format!("{dir}/{name}.urdf")).unwrap();
        let n = robot.dof();
        let s = states(n);
        let mut group = c.benchmark_group(format!("graph/{name}"));
        for (problem, known, orderings) in [
            (
                "inverse",
                Known::Qdd,
                vec![Ordering::Rnea, Ordering::Generic(OrderingMethod::Colamd)],
            ),
            (
                "forward",
                Known::Tau,
                vec![
                    Ordering::Aba,
                    Ordering::Crba,
                    Ordering::Generic(OrderingMethod::Colamd),
                ],
            ),
        ] {
            let graph = DynamicsGraph::new(&robot, &vec![known; n]).unwrap();
            for ordering in orderings {
                let plan = graph.plan(&ordering).unwrap();
                let mut ws = plan.new_workspace();
                let mut out = Output::new(n);
                let mut k = 0usize;
                group.bench_function(BenchmarkId::new(problem, ordering.name()), |b| {
                    b.iter(|| {
                        k = (k + 1) & 1023;
                        let x = &s[k];
                        let input = Input::new(x, &s[(k + 1) & 1023], x, x);
                        plan.solve_into(&mut ws, black_box(&input), &mut out)
                            .unwrap();
                        black_box(out.tau[0] + out.qdd[0])
                    })
                });
            }
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1)).sample_size(20);
    targets = bench
}
criterion_main!(benches);
