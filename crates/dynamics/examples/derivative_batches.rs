//! Times the derivatives of many states: one `derivatives_into` per state against
//! `derivatives_batch_into` on one thread (eight states' value solves at a time on the lanes),
//! each writing every state's own output and Jacobians (as a batch does), in alternating rounds.
//!
//! ```text
//! cargo run --release -p fgdyn-dynamics --example derivative_batches -- \
//!     tests/reference/models/panda.urdf forward aba 1024
//! ```
//!
//! Arguments: a URDF, `inverse` or `forward`, an ordering (default `rnea` / `aba`), the number
//! of states (default 1024). Prints the best of 5 rounds per state for each, and their ratio.

use fgdyn_dynamics::{derivatives_batch_into, DynamicsGraph, Input, Known, Ordering};
use fgdyn_testdata::states::Lcg;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [model, problem, rest @ ..] = &args[..] else {
        return Err("usage: derivative_batches MODEL inverse|forward [ORDERING] [STATES]".into());
    };
    let robot = fgdyn_model::Robot::from_urdf_file(model)?;
    let (known, default) = match problem.as_str() {
        "inverse" => (Known::Qdd, "rnea"),
        "forward" => (Known::Tau, "aba"),
        p => return Err(format!("problem: inverse or forward, got {p:?}").into()),
    };
    let ordering: Ordering = rest.first().map_or(default, |s| s.as_str()).parse()?;
    let count: usize = rest.get(1).map_or(Ok(1024), |s| s.parse())?;
    let n = robot.dof();
    let plan = DynamicsGraph::new(&robot, &vec![known; n])?.plan(&ordering)?;
    let mut rng = Lcg(0x9e37_79b9);
    let states: Vec<[Vec<f64>; 4]> = (0..count)
        .map(|_| [3.0, 2.0, 5.0, 20.0].map(|s| rng.values(n, s)))
        .collect();
    let inputs: Vec<Input> = states
        .iter()
        .map(|[q, qd, qdd, tau]| Input::new(q, qd, qdd, tau))
        .collect();
    let mut outs = vec![plan.new_output(); count];
    let mut ds = vec![plan.new_derivatives(); count];
    let mut dws = plan.new_derivative_workspace();
    let mut bws = plan.new_derivative_batch_workspace(1);
    // About 0.2 s per round for Panda.
    let reps = (40_000 / count).max(1);
    let (mut single, mut batch) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..5 {
        let t = Instant::now();
        for _ in 0..reps {
            for ((input, out), d) in inputs.iter().zip(&mut outs).zip(&mut ds) {
                plan.derivatives_into(&mut dws, input, out, d)?;
            }
        }
        single = single.min(t.elapsed().as_nanos() as f64 / (reps * count) as f64);
        let t = Instant::now();
        for _ in 0..reps {
            derivatives_batch_into(&plan, &mut bws, &inputs, &mut outs, &mut ds)
                .map_err(|(k, e)| format!("state {k}: {e}"))?;
        }
        batch = batch.min(t.elapsed().as_nanos() as f64 / (reps * count) as f64);
    }
    println!(
        "{model} {problem} {}, {count} states: derivatives_into {single:.0} ns per state, \
         derivatives_batch_into (1 thread) {batch:.0} ns per state, ratio {:.2}",
        plan.ordering_name(),
        batch / single
    );
    Ok(())
}
