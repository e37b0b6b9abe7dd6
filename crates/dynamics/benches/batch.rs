//! Batch throughput, ns per state: one state at a time (`solve_into` in a loop, "scalar"), and
//! [`solve_batch_into`] / [`solve_batch_joints_into`] on 1 and 2 threads (lanes when the plan is
//! compiled), over 1024 seeded states per reference robot. `cargo bench -p fgdyn-dynamics --bench batch`; pin it
//! (`taskset -c 1`) for the 1-thread numbers. Prints one line per robot, problem and mode.
//!
//! Instruction counts: with `FGDYN_CALLGRIND=PROBLEM:ORDERING:ROBOT:MODE[:PASSES]` (MODE
//! `scalar`, `lanes`, or `joints`: lanes keeping q̈ and τ only) the binary runs one pass (or
//! PASSES, e.g. for `perf record`) over the 1024 states inside `cg_loop` only, for
//! `valgrind --tool=callgrind --toggle-collect='*cg_loop*' target/release/deps/batch-HASH`.

use fgdyn_dynamics::{
    solve_batch_into, solve_batch_joints_into, BatchWorkspace, DynamicsGraph, DynamicsPlan, Input,
    Known, Ordering, Output,
};
use fgdyn_model::Robot;
use fgdyn_testdata::reference_urdf;
use fgdyn_testdata::states::JointStates;
use std::hint::black_box;
use std::time::Instant;

/// The reference robots; `solo12_ff` is solo12 with a free-flyer (floating base).
const ROBOTS: [&str; 5] = ["puma560_std", "ur5", "panda", "talos_reduced", "solo12_ff"];
const STATES: usize = 1024;

/// The seeded states of the other benches ([`JointStates`]: q inside the joint limits clipped
/// to ±3.14, q̇ ∈ ±2, q̈ ∈ ±5, τ ∈ ±20), one `[q, q̇, q̈, τ]` per state; with a floating base
/// the root's entries lead (q: a position and a unit quaternion from the next six joint
/// values; q̇, q̈, τ: six more values).
fn states(robot: &Robot) -> Vec<[Vec<f64>; 4]> {
    let root = usize::from(robot.floating_base.is_some());
    let mut limits: Vec<_> = (robot.joints.iter())
        .map(|j| j.limits.map(|l| (l.lower, l.upper)))
        .collect();
    limits.extend(std::iter::repeat_n(None, 7 * root));
    let s = JointStates::new(&limits, STATES);
    let m = limits.len();
    (0..STATES)
        .map(|k| {
            let [q, qd, qdd, tau] = [&s.q, &s.qd, &s.qdd, &s.tau].map(|v| &v[k * m..(k + 1) * m]);
            if root == 0 {
                return [q, qd, qdd, tau].map(|v| v.to_vec());
            }
            let n = robot.dof();
            let mut qr = q[n..n + 7].to_vec();
            let norm = qr[3..7].iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-3);
            qr[3..7].iter_mut().for_each(|x| *x /= norm);
            if qr[3..7].iter().all(|x| x.abs() < 1e-6) {
                qr[6] = 1.0;
            }
            let v = |x: &[f64]| [&x[n..n + 6], &x[..n]].concat();
            [[&qr[..], &q[..n]].concat(), v(qd), v(qdd), v(tau)]
        })
        .collect()
}

fn ordering(name: &str) -> Ordering {
    match name {
        "rnea" => Ordering::Rnea,
        "crba" => Ordering::Crba,
        "aba" => Ordering::Aba,
        _ => panic!("ordering {name}"),
    }
}

/// One pass over the states: without a batch workspace, one state at a time through
/// `solve_into`.
#[inline(never)]
fn cg_loop(
    plan: &DynamicsPlan,
    inputs: &[Input],
    outputs: &mut [Output],
    batch: Option<&mut BatchWorkspace>,
) -> f64 {
    match batch {
        None => {
            let mut ws = plan.new_workspace();
            for (i, o) in inputs.iter().zip(outputs.iter_mut()) {
                plan.solve_into(&mut ws, i, o).expect("benchmark state");
            }
        }
        Some(ws) => solve_batch_into(plan, ws, inputs, outputs).expect("benchmark states"),
    }
    outputs.iter().map(|o| o.tau[0] + o.qdd[0]).sum()
}

/// [`solve_batch_joints_into`]: q̈ and τ only.
#[inline(never)]
fn cg_loop_joints(
    plan: &DynamicsPlan,
    inputs: &[Input],
    qdd: &mut [f64],
    tau: &mut [f64],
    ws: &mut BatchWorkspace,
) -> f64 {
    solve_batch_joints_into(plan, ws, inputs, qdd, tau).expect("benchmark states");
    qdd.iter().chain(tau.iter()).sum()
}

fn main() {
    let spec = std::env::var("FGDYN_CALLGRIND").ok();
    let parts: Vec<String> = spec
        .iter()
        .flat_map(|s| s.split(':').map(String::from))
        .collect();
    let problems: [(&str, Known, &[&str]); 2] = [
        ("inverse", Known::Qdd, &["rnea"]),
        ("forward", Known::Tau, &["aba", "crba"]),
    ];
    for name in ROBOTS {
        if spec.is_some() && parts[2] != name {
            continue;
        }
        let robot = match name.strip_suffix("_ff") {
            Some(base) => Robot::from_urdf_file(reference_urdf(base))
                .expect("reference model")
                .with_floating_base(),
            None => Robot::from_urdf_file(reference_urdf(name)).expect("reference model"),
        };
        // Joints of a problem (the root first with a floating base) and entries of q̇, q̈, τ.
        let (joints, n) = (
            robot.dof() + usize::from(robot.floating_base.is_some()),
            robot.nv(),
        );
        let data = states(&robot);
        let inputs: Vec<Input> = data
            .iter()
            .map(|[q, qd, qdd, tau]| Input::new(q, qd, qdd, tau))
            .collect();
        let mut outputs = vec![Output::new(n); STATES];
        for (problem, known, orderings) in problems {
            if spec.is_some() && parts[0] != problem {
                continue;
            }
            let graph = DynamicsGraph::new(&robot, &vec![known; joints]).unwrap();
            for &ord in orderings {
                if spec.is_some() && parts[1] != ord {
                    continue;
                }
                let plan = graph.plan(&ordering(ord)).unwrap();
                let (mut qdd, mut tau) = (vec![0.0; STATES * n], vec![0.0; STATES * n]);
                if spec.is_some() {
                    let passes = parts.get(4).map_or(1, |p| p.parse().expect("PASSES"));
                    let mut sink = 0.0;
                    let mut ws = plan.new_batch_workspace(1);
                    for _ in 0..passes {
                        sink += match parts[3].as_str() {
                            "joints" => cg_loop_joints(&plan, &inputs, &mut qdd, &mut tau, &mut ws),
                            "lanes" => cg_loop(&plan, &inputs, &mut outputs, Some(&mut ws)),
                            _ => cg_loop(&plan, &inputs, &mut outputs, None),
                        };
                    }
                    println!(
                        "{}: {STATES} states, sink {sink:e}",
                        spec.as_deref().unwrap()
                    );
                    return;
                }
                let mut line = format!("{name:12} {problem:8} {ord:5}");
                for (mode, threads, joints) in [
                    ("scalar", 0, false),
                    ("lanes x1", 1, false),
                    ("lanes x2", 2, false),
                    ("joints x1", 1, true),
                    ("joints x2", 2, true),
                ] {
                    // Warm-up, then the best of 15 passes of 4 × 1024 states, the batch
                    // workspace (and its worker threads) reused as an application would.
                    let mut ws = plan.new_batch_workspace(threads.max(1));
                    let mut best = f64::INFINITY;
                    for rep in 0..16 {
                        let t = Instant::now();
                        for _ in 0..4 {
                            black_box(if joints {
                                cg_loop_joints(
                                    &plan,
                                    black_box(&inputs),
                                    &mut qdd,
                                    &mut tau,
                                    &mut ws,
                                )
                            } else {
                                let batch = (threads > 0).then_some(&mut ws);
                                cg_loop(&plan, black_box(&inputs), &mut outputs, batch)
                            });
                        }
                        let ns = t.elapsed().as_nanos() as f64 / (4 * STATES) as f64;
                        if rep > 0 {
                            best = best.min(ns);
                        }
                    }
                    line.push_str(&format!("  {mode} {best:7.1} ns"));
                }
                println!("{line}");
            }
        }
    }
}
