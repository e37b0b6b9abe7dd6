//! Criterion benchmarks of the classical algorithms, set up like Pinocchio's timing harness
//! (`tools/pinocchio/bench_pin.cpp`) so the numbers compare side by side:
//! 1024 seeded random states cycled, one reused [`Data`] (no allocation per call), gravity
//! (0, 0, −9.81), q uniform within the joint limits clipped to ±3.14, q̇ ∈ ±2, q̈ ∈ ±5, τ ∈ ±20.
//!
//! ```text
//! taskset -c 1 cargo bench -p fgdyn-classic --bench classic            # all
//! taskset -c 1 cargo bench -p fgdyn-classic --bench classic -- 'aba/'  # a filter
//! ```
//!
//! `FGDYN_BENCH_PIN_STYLE=1` instead times with bench_pin's own loop (batches of ~40 ms, 15
//! reps, median and min ns per call) and prints its table layout.
//!
//! Instruction counts (repeatable, unlike wall clock on a shared machine): with
//! `FGDYN_CALLGRIND=ALGO:ROBOT[:CALLS]` the binary skips criterion and runs CALLS (default 1024)
//! calls inside `cg_loop`, for
//! `valgrind --tool=callgrind --toggle-collect='*cg_loop*' target/release/deps/classic-HASH`.
//! ALGO is one of rnea, nle, aba, crba, fd_crba; ROBOT one of puma560_std, ur5, panda,
//! talos_reduced.

use criterion::{black_box, Criterion};
use fgdyn_classic::{aba_into, crba_into, forward_dynamics_crba_into, rnea_into, Data, Gravity};
use fgdyn_model::Robot;
use fgdyn_testdata::reference_urdf;
use fgdyn_testdata::states::JointStates;

const ROBOTS: [&str; 4] = ["puma560_std", "ur5", "panda", "talos_reduced"];
const ALGOS: [(&str, Algo); 5] = [
    ("rnea", Algo::Rnea),
    ("nle", Algo::Nle),
    ("aba", Algo::Aba),
    ("crba", Algo::Crba),
    ("fd_crba", Algo::FdCrba),
];

#[derive(Clone, Copy)]
enum Algo {
    Rnea,
    Nle,
    Aba,
    Crba,
    FdCrba,
}
const STATES: usize = 1024;

/// One robot's states, flattened: state `k` of a vector is `[k * n..(k + 1) * n]`.
struct Bench {
    robot: Robot,
    data: Data,
    n: usize,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    tau: Vec<f64>,
    zeros: Vec<f64>,
    out: Vec<f64>,
    gravity: Gravity,
}

impl Bench {
    fn new(name: &str) -> Bench {
        let robot = Robot::from_urdf_file(reference_urdf(name)).expect("reference model");
        let n = robot.dof();
        let limits: Vec<_> = (robot.joints.iter())
            .map(|j| j.limits.map(|l| (l.lower, l.upper)))
            .collect();
        let JointStates { q, qd, qdd, tau } = JointStates::new(&limits, STATES);
        Bench {
            data: Data::new(&robot),
            robot,
            n,
            q,
            qd,
            qdd,
            tau,
            zeros: vec![0.0; n],
            out: vec![0.0; n],
            gravity: Gravity::default(),
        }
    }

    /// One call of `algo` on state `k` (mod 1024); returns a value to keep the work alive.
    #[inline(always)]
    fn call(&mut self, algo: Algo, k: usize) -> f64 {
        let n = self.n;
        let s = (k % STATES) * n..(k % STATES + 1) * n;
        let (r, d, g) = (&self.robot, &mut self.data, &self.gravity);
        let (q, qd) = (&self.q[s.clone()], &self.qd[s.clone()]);
        let res = match algo {
            Algo::Rnea => rnea_into(r, d, q, qd, &self.qdd[s], g, None, &mut self.out),
            Algo::Nle => rnea_into(r, d, q, qd, &self.zeros, g, None, &mut self.out),
            Algo::Aba => aba_into(r, d, q, qd, &self.tau[s], g, None, &mut self.out),
            Algo::Crba => {
                let res = crba_into(r, d, q);
                self.out[0] = d.mass_matrix[(0, 0)];
                res
            }
            Algo::FdCrba => {
                forward_dynamics_crba_into(r, d, q, qd, &self.tau[s], g, None, &mut self.out)
            }
        };
        res.expect("benchmark state");
        self.out[0]
    }
}

#[inline(never)]
fn cg_loop(bench: &mut Bench, algo: Algo, calls: usize) -> f64 {
    let mut sink = 0.0;
    for k in 0..calls {
        sink += bench.call(algo, k);
    }
    sink
}

/// bench_pin's own timing loop: calibrate a batch to ~`target_ms`, time `reps` batches, and
/// return the (median, min) ns per call.
fn time_like_bench_pin(bench: &mut Bench, algo: Algo, reps: usize, target_ms: f64) -> (f64, f64) {
    use std::time::Instant;
    let mut n = 64usize;
    loop {
        let t0 = Instant::now();
        black_box(cg_loop(bench, algo, n));
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        if ms > target_ms / 4.0 || n > 1 << 26 {
            n = 64.max((n as f64 * target_ms / ms.max(1e-3)) as usize);
            break;
        }
        n *= 4;
    }
    let mut per: Vec<f64> = (0..reps)
        .map(|_| {
            let t0 = Instant::now();
            black_box(cg_loop(bench, algo, n));
            t0.elapsed().as_secs_f64() * 1e9 / n as f64
        })
        .collect();
    per.sort_by(f64::total_cmp);
    (per[per.len() / 2], per[0])
}

fn main() {
    if std::env::var("FGDYN_BENCH_PIN_STYLE").is_ok() {
        // Same table layout as bench_pin (median ns/call over 15 reps of ~40 ms; min in []).
        println!(
            "model                 |      rnea       aba      crba       nle   fd_crba   [mins]"
        );
        for name in ROBOTS {
            let mut bench = Bench::new(name);
            let order = [Algo::Rnea, Algo::Aba, Algo::Crba, Algo::Nle, Algo::FdCrba];
            let t: Vec<(f64, f64)> = order
                .iter()
                .map(|&a| time_like_bench_pin(&mut bench, a, 15, 40.0))
                .collect();
            let med: Vec<String> = t.iter().map(|x| format!("{:9.1}", x.0)).collect();
            let min: Vec<String> = t.iter().map(|x| format!("{:.0}", x.1)).collect();
            println!("{:<21} | {}   [{}]", name, med.join(" "), min.join(" "));
        }
        return;
    }
    if let Ok(spec) = std::env::var("FGDYN_CALLGRIND") {
        let parts: Vec<&str> = spec.split(':').collect();
        let calls = parts.get(2).map_or(STATES, |c| c.parse().expect("CALLS"));
        let mut bench = Bench::new(parts[1]);
        let algo = ALGOS
            .iter()
            .find(|(name, _)| *name == parts[0])
            .expect("ALGO")
            .1;
        let sink = cg_loop(&mut bench, algo, calls);
        println!("{spec}: {calls} calls, sink {sink:e}");
        return;
    }
    let mut c = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2))
        .configure_from_args();
    for (algo_name, algo) in ALGOS {
        let mut group = c.benchmark_group(algo_name);
        for name in ROBOTS {
            let mut bench = Bench::new(name);
            let mut k = 0usize;
            group.bench_function(name, |b| {
                b.iter(|| {
                    k = k.wrapping_add(1);
                    black_box(bench.call(algo, black_box(k)))
                })
            });
        }
        group.finish();
    }
    c.final_summary();
}
