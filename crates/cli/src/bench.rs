//! `fgdyn bench`: the paper's Tables I/II for any robot — the time of one numeric solve of the
//! dynamics factor graph under each elimination ordering (plan made once; block filling,
//! elimination and back-substitution timed), next to the classical algorithms on the same
//! states, optionally next to Pinocchio's timing harness (`--vs-pinocchio`), batch throughput
//! over threads (`--threads`), and a scaling plot over generated chains (`--plot`).
//!
//! Timing follows Pinocchio's harness (`tools/pinocchio/bench_pin.cpp`) and
//! `crates/classic/benches/classic.rs`: 1024 seeded random states cycled (q uniform within the
//! joint limits clipped to ±3.14, q̇ ∈ ±2, q̈ ∈ ±5, τ ∈ ±20; gravity (0, 0, −9.81)), one reused
//! workspace, a warm-up that also calibrates the batch length, then `--reps` timed batches of the
//! same number of calls (whole cycles over the states, at least ~2 ms); median, min and max of
//! the per-call time over the batches.

use crate::model::ModelOpts;
use crate::problem::{KnownArgs, ProblemKind};
use crate::CliError;
use clap::Args;
use fgdyn_classic::{self as classic, Data, Gravity, SolveInto};
use fgdyn_dynamics::{
    derivatives_batch_into, solve_batch_into, solve_batch_joints_into, Derivatives, DynamicsGraph,
    DynamicsPlan, Input, Known, Ordering, Output,
};
use fgdyn_model::{Contact, JointKind, Limits, RawJoint, RawJointKind, RawLink, RawModel, Robot};
use fgdyn_spatial::{Inertia, Mat3, Pose, Vec3};
use fgdyn_testdata::states::CLIP;
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::hint::black_box;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::{Duration, Instant};

/// Number of random states cycled through.
mod classical;
mod pinocchio;
mod plot;
mod report;
mod states;
pub use classical::ClassicAlgo;
use classical::{classic_algos, classic_reference, contact_reference, time_classic};
use pinocchio::{check_harness, run_pinocchio};
#[cfg(test)]
use pinocchio::{parse_bench_pin, PinLine};
use plot::scaling_svg;
#[cfg(test)]
use plot::{chain_robot, nice_step, trim_num};
use plot::{scaling_series, series_json, series_table};
pub use states::States;

const STATES: usize = 1024;
/// The shortest timed batch.
const MIN_BATCH: Duration = Duration::from_millis(2);
/// The orderings timed by default.
const DEFAULT_ORDERINGS: &str = "rnea,crba,aba,colamd,nd,md";

/// `fgdyn bench` options.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// URDF or SDFormat file (may be left out with --plot).
    #[arg(required_unless_present = "plot")]
    pub model: Option<PathBuf>,
    #[command(flatten)]
    pub select: KnownArgs,
    /// Elimination orderings to time, comma-separated (rnea, crba, aba, natural, colamd, amd,
    /// nd, md).
    #[arg(long, value_name = "LIST", default_value = DEFAULT_ORDERINGS)]
    pub orderings: String,
    /// Timed batches per method (each at least one cycle over the 1024 states and ~2 ms);
    /// also passed to the Pinocchio harness.
    #[arg(long, value_name = "N", default_value_t = 30)]
    pub reps: usize,
    /// Timing rounds, interleaved (ours, then Pinocchio's, then ours again, …); each row keeps
    /// its round with the lowest median, so a slow spell of a shared machine does not bias
    /// the ratios.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub rounds: u32,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also run Pinocchio's timing harness bench_pin (build it from a checkout of fgdyn with
    /// `bash tools/pinocchio/build.sh`: target/peers/bench_pin) on the same model and add its rows.
    #[arg(long, value_name = "PATH")]
    pub vs_pinocchio: Option<PathBuf>,
    /// Also time batches of the states through the fastest ordering's plan with 1 and N threads
    /// (rows "graph-batch": whole outputs, and "graph-batch-joints": q̈ and τ only; with
    /// --derivatives "graph-batch-derivatives": each state's solve and Jacobians,
    /// `derivatives_batch_into`; throughput in states/s).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Write an SVG of time per link against the number of links for generated chains
    /// (graph inverse/rnea and forward/aba, classic RNEA and ABA).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Time each solve together with its derivatives (`derivatives_into`: the Jacobians of the
    /// solved values w.r.t. q, q̇ and the known values); Pinocchio's rows that solve the problem
    /// are then rnea_derivs (inverse) and aba_derivs (forward). Classical rows are left out.
    #[arg(long, conflicts_with_all = ["plot"])]
    pub derivatives: bool,
    /// The longest chain of --plot.
    #[arg(long, value_name = "N", default_value_t = 200)]
    pub plot_links: usize,
    /// Rigid contacts for every state: a JSON file holding the array a case's `"contacts"`
    /// holds (`[{"link": "FL_FOOT", "type": "point"}, ..]`). The graph then solves with the
    /// contacts as closures to the world (forward: the KKT system, the root unactuated; inverse:
    /// the minimum-norm contact wrenches), checked against `fgdyn-classic`'s contact solves;
    /// Pinocchio's row is `constraintDynamics` (forward).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["threads", "plot"])]
    pub contacts: Option<PathBuf>,
}

/// Median, min and max ns per call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timing {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

/// One line of the report.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// "graph", "classic", "pinocchio", "graph-batch", "graph-batch-joints" or
    /// "graph-batch-derivatives".
    pub method: &'static str,
    /// The ordering (graph) or the algorithm (classic, pinocchio).
    pub ordering: String,
    pub flops: Option<u64>,
    pub median: f64,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// graph-batch rows: the number of threads.
    pub threads: Option<usize>,
    /// Whether the row solves the benchmarked problem (Pinocchio's crba and nle do not).
    pub solves: bool,
}

impl Row {
    fn timed(method: &'static str, ordering: &str, flops: Option<u64>, t: Timing) -> Row {
        Row {
            method,
            ordering: ordering.to_string(),
            flops,
            median: t.median,
            min: Some(t.min),
            max: Some(t.max),
            threads: None,
            solves: true,
        }
    }

    /// A batch row of `plan` on `threads` threads: `t` timed whole batches of `states`, per
    /// state.
    fn batch(
        method: &'static str,
        plan: &DynamicsPlan,
        flops: u64,
        t: &Timing,
        threads: usize,
        states: usize,
    ) -> Row {
        let per_state = |x: f64| x / states as f64;
        Row {
            method,
            ordering: plan.ordering_name().to_string(),
            flops: Some(flops),
            median: per_state(t.median),
            min: Some(per_state(t.min)),
            max: Some(per_state(t.max)),
            threads: Some(threads),
            solves: true,
        }
    }

    fn json(&self) -> Value {
        let mut v = json!({
            "method": self.method,
            "ordering": self.ordering,
            "flops": self.flops,
            "median_ns": round1(self.median),
            "min_ns": self.min.map(round1),
            "max_ns": self.max.map(round1),
        });
        if let Some(t) = self.threads {
            v["threads"] = json!(t);
            v["states_per_s"] = json!(1e9 / self.median);
        }
        v
    }
}

/// `x` to 0.1 (ns are not more precise than that).
fn round1(x: f64) -> f64 {
    (x * 10.0).round() / 10.0
}

/// Times `f(k)` for call indices `k = 0, 1, ..`: warm-up and calibration to batches of a whole
/// number of `cycle`-call cycles lasting at least `min_batch`, then `reps` timed batches; ns per
/// call.
pub fn time_calls<F: FnMut(usize) -> f64>(
    reps: usize,
    cycle: usize,
    min_batch: Duration,
    mut f: F,
) -> Timing {
    fn batch<F: FnMut(usize) -> f64>(f: &mut F, calls: usize) -> f64 {
        let t0 = Instant::now();
        let mut sink = 0.0;
        for k in 0..calls {
            sink += f(black_box(k));
        }
        black_box(sink);
        t0.elapsed().as_nanos() as f64
    }
    let cycle = cycle.max(1);
    let target = min_batch.as_nanos() as f64;
    let mut calls = cycle;
    let mut ns = batch(&mut f, calls); // warm-up
    while ns < target && calls < 1 << 30 {
        let scaled = (calls as f64 * 1.2 * target / ns.max(1.0)).ceil() as usize;
        calls = scaled.div_ceil(cycle).max(1) * cycle;
        ns = batch(&mut f, calls);
    }
    let mut per: Vec<f64> = (0..reps.max(1))
        .map(|_| batch(&mut f, calls) / calls as f64)
        .collect();
    per.sort_by(f64::total_cmp);
    Timing {
        median: per[per.len() / 2],
        min: per[0],
        max: per[per.len() - 1],
    }
}

/// Times one plan's `derivatives_into` (one solve and its Jacobians) over the states, cycled.
fn time_derivatives(plan: &DynamicsPlan, inputs: &[Input], reps: usize) -> Timing {
    let n = plan.dynamics_graph().robot().nv();
    let mut dws = plan.new_derivative_workspace();
    let (mut out, mut d) = (plan.new_output(), Derivatives::new(n));
    time_calls(reps, inputs.len(), MIN_BATCH, |k| {
        let _ = plan.derivatives_into(&mut dws, &inputs[k % inputs.len()], &mut out, &mut d);
        d.d_solved_d_q[(0, 0)] + d.d_solved_d_qd[(n - 1, 0)]
    })
}

/// Times one plan's `solve_into` over the states, cycled.
fn time_plan(plan: &DynamicsPlan, inputs: &[Input], reps: usize) -> Timing {
    let n = plan.dynamics_graph().robot().nv();
    let mut ws = plan.new_workspace();
    let mut out = plan.new_output();
    time_calls(reps, inputs.len(), MIN_BATCH, |k| {
        // Every state was solved once before timing, so this cannot fail.
        let _ = plan.solve_into(&mut ws, &inputs[k % inputs.len()], &mut out);
        out.tau[0] + out.qdd[n - 1]
    })
}

/// A progress line on stderr, only when stderr is a terminal (stdout stays clean either way).
struct Progress {
    tty: bool,
    total: usize,
    done: usize,
}

impl Progress {
    fn new(total: usize) -> Progress {
        Progress {
            tty: std::io::stderr().is_terminal(),
            total,
            done: 0,
        }
    }
    fn step(&mut self, what: &str) {
        self.done += 1;
        if self.tty {
            eprint!(
                "\r\x1b[Kfgdyn bench: [{}/{}] {what} ...",
                self.done,
                self.total.max(self.done)
            );
            let _ = std::io::stderr().flush();
        }
    }
    fn finish(&self) {
        if self.tty {
            eprint!("\r\x1b[K");
            let _ = std::io::stderr().flush();
        }
    }
}

/// Parses `--orderings`: named or generic orderings, no duplicates.
pub fn parse_orderings(text: &str) -> Result<Vec<Ordering>, CliError> {
    let mut list: Vec<Ordering> = Vec::new();
    for name in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let o = name
            .parse::<Ordering>()
            .map_err(|e| CliError::Other(format!("--orderings: {e}")))?;
        if !list.contains(&o) {
            list.push(o);
        }
    }
    if list.is_empty() {
        return Err(CliError::Other(
            "--orderings: no ordering given (e.g. rnea,crba,aba,colamd,nd,md)".into(),
        ));
    }
    Ok(list)
}

/// The problem's name as in the JSON output.
fn problem_name(known: &[Known]) -> &'static str {
    if known.iter().all(|k| *k == Known::Qdd) {
        "inverse"
    } else if known.iter().all(|k| *k == Known::Tau) {
        "forward"
    } else {
        "hybrid"
    }
}

/// `fgdyn bench`.
pub fn run(
    args: BenchArgs,
    opts: &ModelOpts,
    stdout: &mut impl Write,
) -> Result<ExitCode, CliError> {
    if args.reps == 0 {
        return Err(CliError::Other("--reps: give at least 1".into()));
    }
    if args.threads == Some(0) {
        return Err(CliError::Other("--threads: give at least 1".into()));
    }
    // Check the cheap things before any timing.
    let orderings = parse_orderings(&args.orderings)?;
    if let Some(path) = &args.vs_pinocchio {
        check_harness(path)?;
    }
    let mut text = String::new();
    if let Some(model) = &args.model {
        let report = bench_model((model, opts), &args, &orderings)?;
        text = if args.json {
            format!("{}\n", report.json())
        } else {
            report.table()
        };
    }
    if let Some(path) = &args.plot {
        let series = scaling_series(args.plot_links, args.reps.min(15))?;
        let svg = scaling_svg(&series);
        std::fs::write(path, svg).map_err(|source| CliError::Io {
            what: format!("{}: cannot write the plot", path.display()),
            source,
        })?;
        if args.model.is_none() {
            text = if args.json {
                format!("{}\n", series_json(&series))
            } else {
                series_table(&series)
            };
        }
        eprintln!("fgdyn bench: wrote {}", path.display());
    }
    crate::write_out(stdout, &text)?;
    Ok(ExitCode::SUCCESS)
}

/// Everything timed for one model.
pub struct Report {
    pub model: String,
    pub robot: String,
    pub dof: usize,
    pub problem: &'static str,
    /// The loop-closing joints (empty for a tree): the graph rows solve the closed mechanism,
    /// Pinocchio's rows (URDF models with `--loops`) its spanning tree, so no ratio is given.
    pub loops: Vec<String>,
    /// Whether every graph row times a solve with its derivatives.
    pub derivatives: bool,
    /// Whether the model has a floating base (Pinocchio's rows then time its free-flyer model).
    pub floating_base: bool,
    /// Whether the states are held by rigid contacts (`--contacts`).
    pub contacts: bool,
    pub rows: Vec<Row>,
    /// Largest |graph − classic| over the states and unknowns, per ordering.
    pub check: Vec<(String, f64)>,
    pub pinocchio: Option<String>,
}

fn bench_model(
    (model, opts): (&Path, &ModelOpts),
    args: &BenchArgs,
    orderings: &[Ordering],
) -> Result<Report, CliError> {
    let robot = crate::model::load(model, opts)?;
    let n = robot.dof();
    let loops = !robot.loop_joints.is_empty();
    let known = args.select.or_problem(ProblemKind::Inverse).known(&robot)?;
    let contacts = match &args.contacts {
        None => Vec::new(),
        Some(file) => {
            let name = file.display().to_string();
            let text = std::fs::read_to_string(file).map_err(|e| {
                CliError::Other(format!("{name}: cannot read the contacts file: {e}"))
            })?;
            robot.contacts_from_str(&text, &name)?
        }
    };
    let graph = match contacts.is_empty() {
        true => crate::problem::graph_of(&robot, &known),
        false => crate::problem::contact_graph(&robot, &known, &contacts),
    }
    .map_err(|e| CliError::Other(format!("{}: {e}", model.display())))?;
    let mut plans = Vec::new();
    for o in orderings {
        let plan = graph
            .plan(o)
            .map_err(|e| CliError::Other(format!("ordering {}: {e}", o.name())))?;
        plans.push(plan);
    }
    let mut states = States::new(&robot, STATES);
    if loops {
        states.assemble(&graph)?;
    }
    if !contacts.is_empty() {
        states.hold_contacts(&robot, &contacts)?;
    }
    let inputs = states.inputs();
    let algos = if args.derivatives || loops || !contacts.is_empty() {
        Vec::new()
    } else {
        classic_algos(&robot, &known)
    };
    let mut progress = Progress::new(
        args.rounds as usize
            * (plans.len()
                + algos.len()
                + usize::from(args.vs_pinocchio.is_some())
                + 2 * usize::from(args.threads.is_some())),
    );

    // Reference values for the consistency check of every ordering: classic for a tree, the
    // first ordering for a mechanism with loops (classic solves trees only).
    let reference = match (loops, contacts.is_empty()) {
        (false, true) => classic_reference(&robot, &states, &known)?,
        (false, false) => contact_reference(&robot, &states, &known, &contacts)?,
        (true, _) => plan_reference(&plans[0], &inputs)?,
    };
    let mut check = Vec::new();
    for plan in &plans {
        let name = plan.ordering_name().to_string();
        let mut ws = plan.new_workspace();
        let mut out = plan.new_output();
        let mut worst = 0.0f64;
        let entry_known = robot.per_velocity_entry(&known);
        for (k, input) in inputs.iter().enumerate() {
            plan.solve_into(&mut ws, input, &mut out)
                .map_err(|e| CliError::Other(format!("ordering {name}, state {k}: {e}")))?;
            let r = states.range(k);
            for (j, kn) in entry_known.iter().enumerate() {
                let (ours, theirs) = match kn {
                    Known::Qdd => (out.tau[j], reference.1[r.start + j]),
                    Known::Tau => (out.qdd[j], reference.0[r.start + j]),
                };
                worst = worst.max((ours - theirs).abs() / theirs.abs().max(1.0));
            }
        }
        check.push((name, worst));
        if args.derivatives {
            // Every state's derivatives must exist before timing.
            let mut dws = plan.new_derivative_workspace();
            let mut d = Derivatives::new(robot.nv());
            for (k, input) in inputs.iter().enumerate() {
                plan.derivatives_into(&mut dws, input, &mut out, &mut d)
                    .map_err(|e| {
                        CliError::Other(format!(
                            "ordering {}, state {k}: {e}",
                            plan.ordering_name()
                        ))
                    })?;
            }
        }
    }
    let mut rows: Vec<Row> = Vec::new();
    let mut pinocchio = None;
    for _ in 0..args.rounds {
        let (round, command) = time_round(
            args,
            model,
            &known,
            &plans,
            &algos,
            (&robot, &contacts),
            &states,
            &mut progress,
        )?;
        pinocchio = pinocchio.or(command);
        let mut round = round;
        if loops {
            // Pinocchio times the spanning tree: its rows do not solve the closed mechanism.
            for r in round.iter_mut().filter(|r| r.method == "pinocchio") {
                r.solves = false;
            }
        }
        if rows.is_empty() {
            rows = round;
        } else {
            // Keep each row's round with the lowest median (rows come in the same order).
            for (kept, new) in rows.iter_mut().zip(round) {
                if new.median < kept.median {
                    *kept = new;
                }
            }
        }
    }
    progress.finish();
    Ok(Report {
        model: model.display().to_string(),
        robot: robot.name.clone(),
        dof: n,
        problem: problem_name(&known),
        loops: robot.loop_joints.iter().map(|l| l.name.clone()).collect(),
        derivatives: args.derivatives,
        floating_base: robot.floating_base.is_some(),
        contacts: !contacts.is_empty(),
        rows,
        check,
        pinocchio,
    })
}

/// One timing round of [`bench_model`]: every plan, the classical algorithms, the batches and
/// Pinocchio's harness, in that order.
#[allow(clippy::too_many_arguments)]
fn time_round(
    args: &BenchArgs,
    model: &Path,
    known: &[Known],
    plans: &[DynamicsPlan],
    algos: &[ClassicAlgo],
    (robot, contacts): (&Robot, &[Contact]),
    states: &States,
    progress: &mut Progress,
) -> Result<(Vec<Row>, Option<String>), CliError> {
    let inputs = states.inputs();
    let mut rows = Vec::new();
    for plan in plans {
        let name = plan.ordering_name().to_string();
        progress.step(&format!("graph {name}"));
        if args.derivatives {
            let t = time_derivatives(plan, &inputs, args.reps);
            // Flops of the derivative plan: the solve's elimination plus the 3 nv right-hand sides.
            let flops = plan.plan().flops() + plan.new_derivative_workspace().rhs_flops();
            rows.push(Row::timed("graph", &name, Some(flops), t));
        } else {
            let t = time_plan(plan, &inputs, args.reps);
            rows.push(Row::timed("graph", &name, Some(plan.plan().flops()), t));
        }
    }
    for &algo in algos {
        progress.step(&format!("classic {}", algo.name()));
        let t = time_classic(robot, states, known, algo, args.reps)?;
        let mut row = Row::timed("classic", algo.name(), None, t);
        row.solves = algo != ClassicAlgo::Crba;
        rows.push(row);
    }
    if let Some(threads) = args.threads {
        let best = best_index(&rows, "graph").expect("at least one ordering");
        let plan = &plans[best];
        let mut outputs = vec![plan.new_output(); inputs.len()];
        let nv = robot.nv();
        let (mut qdd, mut tau) = (vec![0.0; inputs.len() * nv], vec![0.0; inputs.len() * nv]);
        let mut derivs = vec![plan.new_derivatives(); inputs.len()];
        let count = inputs.len();
        for t in [1, threads] {
            progress.step(&format!("graph-batch {} x{t}", plan.ordering_name()));
            if args.derivatives {
                // Each state's solve and its Jacobians (`derivatives_batch_into`).
                let mut dws = plan.new_derivative_batch_workspace(t);
                let timing = time_calls(args.reps, 1, MIN_BATCH, |_| {
                    let _ =
                        derivatives_batch_into(plan, &mut dws, &inputs, &mut outputs, &mut derivs);
                    derivs[0].d_solved_d_q[0]
                });
                let flops = plan.plan().flops() + plan.new_derivative_workspace().rhs_flops();
                let row = Row::batch("graph-batch-derivatives", plan, flops, &timing, t, count);
                rows.push(row);
                if threads == 1 {
                    break;
                }
                continue;
            }
            let mut bws = plan.new_batch_workspace(t);
            // Whole outputs (every V̇, F, V), then q̈ and τ only.
            for method in ["graph-batch", "graph-batch-joints"] {
                let timing = time_calls(args.reps, 1, MIN_BATCH, |_| {
                    if method == "graph-batch" {
                        let _ = solve_batch_into(plan, &mut bws, &inputs, &mut outputs);
                        outputs[0].tau[0]
                    } else {
                        let _ =
                            solve_batch_joints_into(plan, &mut bws, &inputs, &mut qdd, &mut tau);
                        tau[0] + qdd[0]
                    }
                });
                let row = Row::batch(method, plan, plan.plan().flops(), &timing, t, count);
                rows.push(row);
            }
            if threads == 1 {
                break;
            }
        }
    }
    let mut pinocchio = None;
    if let Some(path) = &args.vs_pinocchio {
        progress.step("pinocchio (bench_pin)");
        let floating = robot.floating_base.is_some();
        let spec: Vec<String> = (contacts.iter())
            .map(|c| format!("{}:{}", c.link, c.kind.name()))
            .collect();
        let (command, pin_rows) = run_pinocchio(
            path,
            args.reps,
            model,
            known,
            args.derivatives,
            (floating, &spec.join(",")),
        )?;
        rows.extend(pin_rows);
        pinocchio = Some(command);
    }
    Ok((rows, pinocchio))
}

/// (q̈, τ) of every state by one plan (the check of a mechanism with loops).
fn plan_reference(plan: &DynamicsPlan, inputs: &[Input]) -> Result<(Vec<f64>, Vec<f64>), CliError> {
    let (mut qdd, mut tau) = (Vec::new(), Vec::new());
    let mut ws = plan.new_workspace();
    let mut out = plan.new_output();
    for (k, input) in inputs.iter().enumerate() {
        plan.solve_into(&mut ws, input, &mut out).map_err(|e| {
            CliError::Other(format!("ordering {}, state {k}: {e}", plan.ordering_name()))
        })?;
        qdd.extend(&out.qdd);
        tau.extend(&out.tau);
    }
    Ok((qdd, tau))
}

/// The row of `method` with the smallest median.
fn best_index(rows: &[Row], method: &str) -> Option<usize> {
    rows.iter()
        .enumerate()
        .filter(|(_, r)| r.method == method)
        .min_by(|a, b| a.1.median.total_cmp(&b.1.median))
        .map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_bench_pin_output() {
        let medians = |l: &PinLine| l.columns.iter().map(|c| c.median).collect::<Vec<_>>();
        let mins = |l: &PinLine| l.columns.iter().map(|c| c.min).collect::<Vec<_>>();
        // Without a header: the six default columns.
        let text = "ur5.urdf                        6    6 |    1162.6    2424.9     502.3     988.8      1599.5      1813.2   [1140 2139 485 944 1595 1791]  check 5.7e-14\n\
my robot (ff)                  13   12 |    1.0 2.0 3.0 4.0 5.0 6.0\n";
        let lines = parse_bench_pin(text);
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[0].name, "ur5.urdf");
        assert_eq!(
            medians(&lines[0]),
            [1162.6, 2424.9, 502.3, 988.8, 1599.5, 1813.2]
        );
        assert_eq!(
            mins(&lines[0]),
            [1140.0, 2139.0, 485.0, 944.0, 1595.0, 1791.0].map(Some)
        );
        assert_eq!(lines[0].columns[4].algo, "fd_crba_sp");
        assert_eq!(lines[1].name, "my robot (ff)");
        assert_eq!(mins(&lines[1]), [None; 6]);
        assert!(parse_bench_pin("dumped x.txt\nnothing | here\n").is_empty());
        // tools/pinocchio/bench_pin.cpp's header names the columns (eight of them).
        let text = "model                          nq   nv |        rnea         aba        crba         nle  fd_crba_sp fd_crba_llt rnea_derivs  aba_derivs   (median ns per call over 3 batches; fastest batch in [])\n\
solo12.urdf (ff)               19   18 |  1.0 2.0 3.0 4.0 5.0 6.0 7.0 8.0   [1 2 3 4 5 6 7 8]  check 1.0e-14\n\
solo12.urdf (ff)             constraintDynamics (FL_FOOT:point): 900.0 ns median, 890.0 min\n";
        let lines = parse_bench_pin(text);
        assert_eq!(lines.len(), 1);
        assert_eq!(lines[0].name, "solo12.urdf (ff)");
        assert_eq!(lines[0].columns.len(), 8);
        assert_eq!(lines[0].columns[7].algo, "aba_derivs");
        assert_eq!(lines[0].columns[6].median, 7.0);
        assert_eq!(lines[0].columns[6].min, Some(7.0));
    }

    #[test]
    fn chain_has_n_joints_and_classic_agrees_with_graph() {
        let robot = chain_robot(7);
        assert_eq!(robot.dof(), 7);
        let states = States::new(&robot, 4);
        let plan = DynamicsGraph::new(&robot, &[Known::Qdd; 7])
            .unwrap()
            .plan(&Ordering::Rnea)
            .unwrap();
        let (_, tau) = classic_reference(&robot, &states, &[Known::Qdd; 7]).unwrap();
        for (k, input) in states.inputs().iter().enumerate() {
            let out = plan.solve(input).unwrap();
            for j in 0..7 {
                assert!((out.tau[j] - tau[k * 7 + j]).abs() < 1e-8 * tau[k * 7 + j].abs().max(1.0));
            }
        }
    }

    #[test]
    fn timing_is_ordered() {
        let t = time_calls(5, 8, Duration::from_micros(50), |k| k as f64);
        assert!(t.min <= t.median && t.median <= t.max);
    }

    #[test]
    fn nice_steps() {
        assert_eq!(nice_step(100.0, 5.0), 20.0);
        assert_eq!(nice_step(7.0, 6.0), 2.0);
        assert_eq!(trim_num(2.50), "2.5");
        assert_eq!(trim_num(0.0), "0");
    }
}
