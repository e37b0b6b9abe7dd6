//! Graph dynamics per ordering, with a reused plan and workspace, block filling included.
//! `cargo bench -p fgdyn-dynamics --bench graph`
//!
//! Instruction counts (repeatable, unlike wall clock on a shared machine): with
//! `FGDYN_CALLGRIND=PROBLEM:ORDERING:ROBOT[:CALLS]` the binary skips criterion and runs CALLS
//! (default 1024) solves inside `cg_loop`, on the states of `crates/classic/benches/classic.rs`
//! (q within the joint limits clipped to ±3.14, q̇ ∈ ±2, q̈ ∈ ±5, τ ∈ ±20), for
//! `valgrind --tool=callgrind --toggle-collect='*cg_loop*' target/release/deps/graph-HASH`.
//! PROBLEM is inverse or forward; ORDERING one of rnea, crba, aba, colamd; ROBOT one of
//! puma560_std, ur5, panda, talos_reduced. E.g.
//! `FGDYN_CALLGRIND=forward:aba:talos_reduced valgrind --tool=callgrind --toggle-collect='*cg_loop*' ...`.

use criterion::{BenchmarkId, Criterion};
use fgdyn_dynamics::{
    DynamicsGraph, DynamicsPlan, Input, Known, Ordering, OrderingMethod, Output, Workspace,
};
use fgdyn_model::Robot;
use fgdyn_testdata::reference_urdf;
use fgdyn_testdata::states::JointStates;
use std::hint::black_box;

const ROBOTS: [&str; 4] = ["puma560_std", "ur5", "panda", "talos_reduced"];
const STATES: usize = 1024;

/// One robot's states, flattened: state `k` of a vector is `[k * n..(k + 1) * n]`.
struct States {
    n: usize,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    tau: Vec<f64>,
}

impl States {
    fn new(robot: &Robot) -> States {
        let limits: Vec<_> = (robot.joints.iter())
            .map(|j| j.limits.map(|l| (l.lower, l.upper)))
            .collect();
        let JointStates { q, qd, qdd, tau } = JointStates::new(&limits, STATES);
        States {
            n: robot.dof(),
            q,
            qd,
            qdd,
            tau,
        }
    }

    #[inline(always)]
    fn input(&self, k: usize) -> Input<'_> {
        let s = (k % STATES) * self.n..(k % STATES + 1) * self.n;
        Input::new(
            &self.q[s.clone()],
            &self.qd[s.clone()],
            &self.qdd[s.clone()],
            &self.tau[s],
        )
    }
}

#[inline(never)]
fn cg_loop(
    plan: &DynamicsPlan,
    ws: &mut Workspace,
    out: &mut Output,
    states: &States,
    calls: usize,
) -> f64 {
    let mut sink = 0.0;
    for k in 0..calls {
        plan.solve_into(ws, &states.input(k), out)
            .expect("benchmark state");
        sink += out.tau[0] + out.qdd[0];
    }
    sink
}

fn ordering(name: &str) -> Ordering {
    match name {
        "rnea" => Ordering::Rnea,
        "crba" => Ordering::Crba,
        "aba" => Ordering::Aba,
        "colamd" => Ordering::Generic(OrderingMethod::Colamd),
        _ => panic!("ordering {name}"),
    }
}

fn main() {
    if let Ok(spec) = std::env::var("FGDYN_CALLGRIND") {
        let parts: Vec<&str> = spec.split(':').collect();
        let known = match parts[0] {
            "inverse" => Known::Qdd,
            "forward" => Known::Tau,
            p => panic!("PROBLEM {p}"),
        };
        let calls = parts.get(3).map_or(STATES, |c| c.parse().expect("CALLS"));
        let robot = Robot::from_urdf_file(reference_urdf(parts[2])).expect("reference model");
        let n = robot.dof();
        let states = States::new(&robot);
        let graph = DynamicsGraph::new(&robot, &vec![known; n]).unwrap();
        let plan = graph.plan(&ordering(parts[1])).unwrap();
        let mut ws = plan.new_workspace();
        let mut out = Output::new(n);
        let sink = cg_loop(&plan, &mut ws, &mut out, &states, calls);
        println!("{spec}: {calls} calls, sink {sink:e}");
        return;
    }
    let mut c = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(300))
        .measurement_time(std::time::Duration::from_secs(1))
        .sample_size(20)
        .configure_from_args();
    for name in ROBOTS {
        let robot = Robot::from_urdf_file(reference_urdf(name)).unwrap();
        let n = robot.dof();
        let states = States::new(&robot);
        let mut group = c.benchmark_group(format!("graph/{name}"));
        for (problem, known, orderings) in [
            ("inverse", Known::Qdd, vec!["rnea", "colamd"]),
            ("forward", Known::Tau, vec!["aba", "crba", "colamd"]),
        ] {
            let graph = DynamicsGraph::new(&robot, &vec![known; n]).unwrap();
            for ord in orderings {
                let plan = graph.plan(&ordering(ord)).unwrap();
                let mut ws = plan.new_workspace();
                let mut out = Output::new(n);
                let mut k = 0usize;
                group.bench_function(BenchmarkId::new(problem, ord), |b| {
                    b.iter(|| {
                        k = k.wrapping_add(1);
                        plan.solve_into(&mut ws, black_box(&states.input(k)), &mut out)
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
