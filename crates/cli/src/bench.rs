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

use crate::problem::{ProblemArgs, ProblemKind};
use crate::CliError;
use clap::Args;
use fgdyn_classic::{self as classic, Data, Gravity};
use fgdyn_dynamics::{
    solve_batch_into, solve_batch_joints_into, Derivatives, DynamicsGraph, DynamicsPlan, Input,
    Known, Ordering, Output,
};
use fgdyn_model::{Contact, JointKind, Limits, RawJoint, RawJointKind, RawLink, RawModel, Robot};
use fgdyn_spatial::{Inertia, Mat3, Pose, Vec3};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::hint::black_box;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::{Duration, Instant};

/// Number of random states cycled through.
const STATES: usize = 1024;
/// bench_pin clips the sampled joint range to ±3.14 (not π).
#[allow(clippy::approx_constant)]
const CLIP: f64 = 3.14;
/// The shortest timed batch.
const MIN_BATCH: Duration = Duration::from_millis(2);
/// The orderings timed by default.
const DEFAULT_ORDERINGS: &str = "rnea,crba,aba,colamd,nd,md";

/// `fgdyn bench` options.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// URDF model (may be left out with --plot).
    #[arg(required_unless_present = "plot")]
    pub model: Option<PathBuf>,
    /// Which problem [default: inverse, or hybrid when --known-qdd or --known-tau is given].
    #[arg(long, value_enum)]
    pub problem: Option<ProblemKind>,
    /// Hybrid: the joints with known q̈, comma-separated (the others have known τ).
    #[arg(long, value_name = "J1,J2,..", conflicts_with = "known_tau")]
    pub known_qdd: Option<String>,
    /// Hybrid: the joints with known τ, comma-separated (the others have known q̈).
    #[arg(long, value_name = "J1,J2,..")]
    pub known_tau: Option<String>,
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
    /// (rows "graph-batch": whole outputs, and "graph-batch-joints": q̈ and τ only; throughput
    /// in states/s).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Write an SVG of time per link against the number of links for generated chains
    /// (graph inverse/rnea and forward/aba, classic RNEA and ABA).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Time each solve together with its derivatives (`derivatives_into`: the Jacobians of the
    /// solved values w.r.t. q, q̇ and the known values); Pinocchio's rows that solve the problem
    /// are then rnea_derivs (inverse) and aba_derivs (forward). Classical rows are left out.
    #[arg(long, conflicts_with_all = ["threads", "plot"])]
    pub derivatives: bool,
    /// The longest chain of --plot.
    #[arg(long, value_name = "N", default_value_t = 200)]
    pub plot_links: usize,
    /// Rigid contacts for every state: a JSON file holding the array a case's `"contacts"`
    /// holds (`[{"link": "FL_FOOT", "type": "point"}, ..]`). The graph then solves with the
    /// contacts as closures to the world (forward: the KKT system, the root unactuated; inverse:
    /// the minimum-norm contact wrenches), checked against `fgdyn-classic`'s contact solves;
    /// Pinocchio's row is `constraintDynamics` (forward).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["threads", "plot", "derivatives"])]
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
    /// "graph", "classic", "pinocchio", "graph-batch" or "graph-batch-joints".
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

/// Seeded 64-bit LCG (Knuth's MMIX constants), as in the classic benchmark; `uniform` gives
/// [-1, 1).
struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// Random states, flattened: state `k` of a vector is `[k * n..(k + 1) * n]`.
pub struct States {
    pub n: usize,
    /// Entries of q and of q̇, q̈, τ per state (`n`, or `7 + n` and `6 + n` with a floating
    /// base, the root's first: a random position in [−1, 1]³ and unit quaternion, a random
    /// twist and acceleration, τ_root = 0: a free body).
    pub nq: usize,
    pub nv: usize,
    pub count: usize,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    pub tau: Vec<f64>,
}

impl States {
    /// `count` states drawn like the classic benchmark (and Pinocchio's harness).
    pub fn new(robot: &Robot, count: usize) -> States {
        let n = robot.dof();
        let (nq, nv) = (robot.nq(), robot.nv());
        let mut rng = Lcg(42);
        let mut s = States {
            n,
            nq,
            nv,
            count,
            q: Vec::with_capacity(nq * count),
            qd: Vec::with_capacity(nv * count),
            qdd: Vec::with_capacity(nv * count),
            tau: Vec::with_capacity(nv * count),
        };
        for _ in 0..count {
            if robot.floating_base.is_some() {
                let quat: Vec<f64> = (0..4).map(|_| rng.uniform() + 0.01).collect();
                let norm = quat.iter().map(|x| x * x).sum::<f64>().sqrt();
                s.q.extend((0..3).map(|_| rng.uniform()));
                s.q.extend(quat.iter().map(|x| x / norm));
                s.qd.extend((0..6).map(|_| rng.uniform()));
                s.qdd.extend((0..6).map(|_| 5.0 * rng.uniform()));
                s.tau.extend([0.0; 6]);
            }
            for joint in &robot.joints {
                let (mut lo, mut hi) = joint
                    .limits
                    .map_or((-CLIP, CLIP), |l| (l.lower.max(-CLIP), l.upper.min(CLIP)));
                if hi <= lo {
                    (lo, hi) = (-1.0, 1.0);
                }
                s.q.push(lo + (hi - lo) * 0.5 * (rng.uniform() + 1.0));
                s.qd.push(2.0 * rng.uniform());
                s.qdd.push(5.0 * rng.uniform());
                s.tau.push(20.0 * rng.uniform());
            }
        }
        s
    }

    /// Makes every state consistent with the loops of `graph`: the first `mobility` tree
    /// joints keep their q and q̇ (scaled towards 0 until the mechanism assembles), the others
    /// follow from the closures ([`DynamicsGraph::assemble`]); q̈ is then the forward dynamics
    /// of the state's τ (loop joints passive), so that it satisfies the closures too.
    pub fn assemble(&mut self, graph: &DynamicsGraph) -> Result<(), CliError> {
        let n = self.n;
        let robot = graph.robot();
        let forward = DynamicsGraph::from_robot(robot, fgdyn_dynamics::LoopProblem::forward(robot))
            .and_then(|g| g.plan(&Ordering::Generic(fgdyn_dynamics::OrderingMethod::Colamd)))
            .map_err(|e| CliError::Other(e.to_string()))?;
        let m = (graph.mobility().max(0) as usize).min(n);
        for k in 0..self.count {
            let r = self.range(k);
            let mut last = None;
            for scale in [1.0, 0.5, 0.25, 0.1, 0.0] {
                let partial = |v: &[f64]| -> Vec<Option<f64>> {
                    (0..n).map(|j| (j < m).then_some(scale * v[j])).collect()
                };
                match graph.assemble(&partial(&self.q[r.clone()]), &partial(&self.qd[r.clone()])) {
                    Ok((q, qd)) => {
                        self.q[r.clone()].copy_from_slice(&q);
                        self.qd[r.clone()].copy_from_slice(&qd);
                        last = None;
                        break;
                    }
                    Err(e) => last = Some(e),
                }
            }
            if let Some(e) = last {
                return Err(CliError::Other(format!("state {k}: {e}")));
            }
            let input = Input::new(
                &self.q[r.clone()],
                &self.qd[r.clone()],
                &[],
                &self.tau[r.clone()],
            );
            let zeros = vec![0.0; n];
            let input = Input {
                qdd: &zeros,
                ..input
            };
            let out = forward
                .solve(&input)
                .map_err(|e| CliError::Other(format!("state {k}: {e}")))?;
            self.qdd[r].copy_from_slice(&out.qdd);
        }
        Ok(())
    }

    /// Makes every state's q̈ hold `contacts` (the forward dynamics with contacts of its τ,
    /// the floating root's τ 0), so that inverse dynamics with contacts gets consistent q̈.
    pub fn hold_contacts(&mut self, robot: &Robot, contacts: &[Contact]) -> Result<(), CliError> {
        let root = usize::from(robot.floating_base.is_some());
        let known = vec![Known::Tau; robot.dof() + root];
        let plan = crate::contacts_cmd::contact_graph(robot, &known, contacts)
            .and_then(|g| g.plan(&Ordering::Aba))
            .map_err(|e| CliError::Other(e.to_string()))?;
        let (mut ws, mut out) = (plan.new_workspace(), plan.new_output());
        for k in 0..self.count {
            let (r, rq) = (self.range(k), self.range_q(k));
            let input = Input::new(
                &self.q[rq],
                &self.qd[r.clone()],
                &self.qdd[r.clone()],
                &self.tau[r.clone()],
            );
            plan.solve_into(&mut ws, &input, &mut out)
                .map_err(|e| CliError::Other(format!("state {k} with contacts: {e}")))?;
            self.qdd[r].copy_from_slice(&out.qdd);
        }
        Ok(())
    }

    /// State `k`'s entries of q̇, q̈, τ.
    fn range(&self, k: usize) -> std::ops::Range<usize> {
        let k = k % self.count;
        k * self.nv..(k + 1) * self.nv
    }

    /// State `k`'s entries of q.
    fn range_q(&self, k: usize) -> std::ops::Range<usize> {
        let k = k % self.count;
        k * self.nq..(k + 1) * self.nq
    }

    /// The graph inputs of every state.
    pub fn inputs(&self) -> Vec<Input<'_>> {
        (0..self.count)
            .map(|k| {
                let r = self.range(k);
                Input::new(
                    &self.q[self.range_q(k)],
                    &self.qd[r.clone()],
                    &self.qdd[r.clone()],
                    &self.tau[r],
                )
            })
            .collect()
    }
}

/// Times one plan's `derivatives_into` (one solve and its Jacobians) over the states, cycled.
fn time_derivatives(plan: &DynamicsPlan, inputs: &[Input], reps: usize) -> Timing {
    let n = plan.dynamics_graph().robot().dof();
    let mut dws = plan.new_derivative_workspace();
    let (mut out, mut d) = (Output::new(n), Derivatives::new(n));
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

/// A classical algorithm on the states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClassicAlgo {
    Rnea,
    Aba,
    FdCrba,
    /// The joint-space inertia matrix only (a row that does not solve the problem, for the
    /// comparison with Pinocchio's crba).
    Crba,
    Hybrid,
}

impl ClassicAlgo {
    pub fn name(self) -> &'static str {
        match self {
            ClassicAlgo::Rnea => "rnea",
            ClassicAlgo::Aba => "aba",
            ClassicAlgo::FdCrba => "fd_crba",
            ClassicAlgo::Crba => "crba",
            ClassicAlgo::Hybrid => "hybrid",
        }
    }
}

/// The classical algorithms of a problem: inverse → RNEA; forward → ABA, CRBA + Cholesky and
/// CRBA alone (M(q), not a solve); hybrid → the articulated-body hybrid algorithm.
fn classic_algos(robot: &Robot, known: &[Known]) -> Vec<ClassicAlgo> {
    let floating = robot.floating_base.is_some();
    if known.iter().all(|k| *k == Known::Qdd) {
        vec![ClassicAlgo::Rnea]
    } else if known.iter().all(|k| *k == Known::Tau) && floating {
        vec![ClassicAlgo::Aba]
    } else if known.iter().all(|k| *k == Known::Tau) {
        vec![ClassicAlgo::Aba, ClassicAlgo::FdCrba, ClassicAlgo::Crba]
    } else {
        vec![ClassicAlgo::Hybrid]
    }
}

/// Runs `algo` on every state once (checking it) and returns a closure-free timing of it.
fn time_classic(
    robot: &Robot,
    states: &States,
    known: &[Known],
    algo: ClassicAlgo,
    reps: usize,
) -> Result<Timing, CliError> {
    let n = robot.nv();
    let mut data = Data::new(robot);
    let gravity = Gravity::default();
    let ck: Vec<classic::Known> = known
        .iter()
        .map(|k| match k {
            Known::Qdd => classic::Known::Qdd,
            Known::Tau => classic::Known::Tau,
        })
        .collect();
    let (mut out, mut qdd_buf, mut tau_buf) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let floating = robot.floating_base.is_some();
    let mut call = |k: usize| -> Result<f64, classic::ClassicError> {
        let r = states.range(k);
        let (q, qd) = (&states.q[states.range_q(k)], &states.qd[r.clone()]);
        match algo {
            ClassicAlgo::Rnea if floating => classic::rnea_ff_into(
                robot,
                &mut data,
                q,
                qd,
                &states.qdd[r],
                &gravity,
                None,
                &mut out,
            )?,
            ClassicAlgo::Aba if floating => classic::aba_ff_into(
                robot,
                &mut data,
                q,
                qd,
                &states.tau[r],
                &gravity,
                None,
                &mut out,
            )?,
            ClassicAlgo::Hybrid if floating => {
                qdd_buf.copy_from_slice(&states.qdd[r.clone()]);
                tau_buf.copy_from_slice(&states.tau[r]);
                classic::hybrid_ff_into(
                    robot,
                    &mut data,
                    q,
                    qd,
                    &ck,
                    &gravity,
                    None,
                    &mut qdd_buf,
                    &mut tau_buf,
                )?;
                out[0] = qdd_buf[n - 1] + tau_buf[0];
            }
            ClassicAlgo::Rnea => classic::rnea_into(
                robot,
                &mut data,
                q,
                qd,
                &states.qdd[r],
                &gravity,
                None,
                &mut out,
            )?,
            ClassicAlgo::Aba => classic::aba_into(
                robot,
                &mut data,
                q,
                qd,
                &states.tau[r],
                &gravity,
                None,
                &mut out,
            )?,
            ClassicAlgo::FdCrba => classic::forward_dynamics_crba_into(
                robot,
                &mut data,
                q,
                qd,
                &states.tau[r],
                &gravity,
                None,
                &mut out,
            )?,
            ClassicAlgo::Crba => {
                classic::crba_into(robot, &mut data, q)?;
                out[0] = data.mass_matrix[(0, n - 1)];
            }
            ClassicAlgo::Hybrid => {
                qdd_buf.copy_from_slice(&states.qdd[r.clone()]);
                tau_buf.copy_from_slice(&states.tau[r]);
                classic::hybrid_into(
                    robot,
                    &mut data,
                    q,
                    qd,
                    &ck,
                    &gravity,
                    None,
                    &mut qdd_buf,
                    &mut tau_buf,
                )?;
                out[0] = qdd_buf[n - 1] + tau_buf[0];
            }
        }
        Ok(out[0])
    };
    for k in 0..states.count {
        call(k)
            .map_err(|e| CliError::Other(format!("classic {} on state {k}: {e}", algo.name())))?;
    }
    Ok(time_calls(reps, states.count, MIN_BATCH, |k| {
        call(k).unwrap_or(0.0)
    }))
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
pub fn run(args: BenchArgs, stdout: &mut impl Write) -> Result<ExitCode, CliError> {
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
        let report = bench_model(model, &args, &orderings)?;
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

fn bench_model(model: &Path, args: &BenchArgs, orderings: &[Ordering]) -> Result<Report, CliError> {
    let robot = crate::loops_cmd::load(model)?;
    let n = robot.dof();
    let loops = !robot.loop_joints.is_empty();
    if robot.floating_base.is_some() && args.derivatives {
        return Err(CliError::Other(format!(
            "{}: --derivatives: not yet for a floating base",
            model.display()
        )));
    }
    if loops && args.derivatives {
        return Err(CliError::Other(format!(
            "{}: --derivatives: models with loops are not supported yet (tree models only)",
            model.display()
        )));
    }
    let problem = ProblemArgs {
        problem: match (args.problem, &args.known_qdd, &args.known_tau) {
            (None, None, None) => Some(ProblemKind::Inverse),
            (p, ..) => p,
        },
        known_qdd: args.known_qdd.clone(),
        known_tau: args.known_tau.clone(),
        ordering: Default::default(),
    };
    let known = problem.known(&robot)?;
    let contacts = match &args.contacts {
        None => Vec::new(),
        Some(file) => {
            let name = file.display().to_string();
            let text = std::fs::read_to_string(file).map_err(|e| {
                CliError::Other(format!("{name}: cannot read the contacts file: {e}"))
            })?;
            robot
                .contacts_from_str(&text, &name)
                .map_err(|e| CliError::Other(e.to_string()))?
        }
    };
    let graph = match contacts.is_empty() {
        true => crate::problem::graph_of(&robot, &known),
        false => crate::contacts_cmd::contact_graph(&robot, &known, &contacts),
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
        let entry_known = crate::floating_cmd::known_per_entry(&robot, &known);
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
            let mut d = Derivatives::new(n);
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
            // Flops of the derivative plan: the solve's elimination plus the 3n right-hand sides.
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
        for t in [1, threads] {
            progress.step(&format!("graph-batch {} x{t}", plan.ordering_name()));
            let mut bws = plan.new_batch_workspace(t);
            let per_state = |x: f64| x / inputs.len() as f64;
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
                rows.push(Row {
                    method,
                    ordering: plan.ordering_name().to_string(),
                    flops: Some(plan.plan().flops()),
                    median: per_state(timing.median),
                    min: Some(per_state(timing.min)),
                    max: Some(per_state(timing.max)),
                    threads: Some(t),
                    solves: true,
                });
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

/// (q̈, τ) of every state by the classical algorithm of the problem (for the check).
fn classic_reference(
    robot: &Robot,
    states: &States,
    known: &[Known],
) -> Result<(Vec<f64>, Vec<f64>), CliError> {
    let mut data = Data::new(robot);
    let ck: Vec<classic::Known> = known
        .iter()
        .map(|k| match k {
            Known::Qdd => classic::Known::Qdd,
            Known::Tau => classic::Known::Tau,
        })
        .collect();
    let (mut qdd, mut tau) = (states.qdd.clone(), states.tau.clone());
    let hybrid = match robot.floating_base {
        None => classic::hybrid_into,
        Some(_) => classic::hybrid_ff_into,
    };
    for k in 0..states.count {
        let r = states.range(k);
        hybrid(
            robot,
            &mut data,
            &states.q[states.range_q(k)],
            &states.qd[r.clone()],
            &ck,
            &Gravity::default(),
            None,
            &mut qdd[r.clone()],
            &mut tau[r],
        )
        .map_err(|e| CliError::Other(format!("classic reference, state {k}: {e}")))?;
    }
    debug_assert_eq!(qdd.len(), robot.nv() * states.count);
    Ok((qdd, tau))
}

/// (q̈, τ) of every state by `fgdyn-classic`'s contact solves (the check with `--contacts`).
fn contact_reference(
    robot: &Robot,
    states: &States,
    known: &[Known],
    contacts: &[Contact],
) -> Result<(Vec<f64>, Vec<f64>), CliError> {
    let mut data = Data::new(robot);
    let ck: Vec<classic::Known> = (known.iter())
        .map(|k| match k {
            Known::Qdd => classic::Known::Qdd,
            Known::Tau => classic::Known::Tau,
        })
        .collect();
    let (mut qdd, mut tau) = (states.qdd.clone(), states.tau.clone());
    for k in 0..states.count {
        let r = states.range(k);
        let s = classic::hybrid_contacts(
            robot,
            &mut data,
            &states.q[states.range_q(k)],
            &states.qd[r.clone()],
            &ck,
            &states.qdd[r.clone()],
            &states.tau[r.clone()],
            contacts,
            &Gravity::default(),
            None,
        )
        .map_err(|e| CliError::Other(format!("classic reference with contacts, state {k}: {e}")))?;
        qdd[r.clone()].copy_from_slice(&s.qdd);
        tau[r].copy_from_slice(&s.tau);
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

impl Report {
    /// `{"model":..,"problem":..,"dof":..,"simd":..,"rows":[..],"check":[..]}` (`simd`: the
    /// instruction set of the dispatched lane and block kernels, `fgdyn_elim::simd::level`;
    /// `check`: per ordering the largest relative difference from the reference solve;
    /// `"floating_base": true` for a free-flyer model).
    pub fn json(&self) -> Value {
        let mut v = json!({
            "model": self.model,
            "problem": self.problem,
            "dof": self.dof,
            "simd": fgdyn_elim::simd::level().name(),
            "rows": self.rows.iter().map(Row::json).collect::<Vec<_>>(),
            "check": self.check.iter()
                .map(|(o, d)| json!({"ordering": o, "max_rel_diff": d}))
                .collect::<Vec<_>>(),
        });
        if self.floating_base {
            v["floating_base"] = json!(true);
        }
        if self.contacts {
            v["contacts"] = json!(true);
        }
        if self.derivatives {
            v["derivatives"] = json!(true);
        }
        if !self.loops.is_empty() {
            v["loop_joints"] = json!(self.loops);
            v["pinocchio_rows"] = json!("spanning tree");
        }
        v
    }

    /// The Pinocchio algorithm that solves this problem, to compare against.
    fn pinocchio_anchor(&self) -> Option<&'static str> {
        if !self.loops.is_empty() {
            // Pinocchio times the spanning tree: not the same problem.
            return None;
        }
        match (self.problem, self.derivatives) {
            ("forward", false) if self.contacts => Some("constraintDynamics"),
            (_, false) if self.contacts => None,
            ("inverse", false) => Some("rnea"),
            ("forward", false) => Some("aba"),
            ("inverse", true) => Some("rnea_derivs"),
            ("forward", true) => Some("aba_derivs"),
            _ => None,
        }
    }

    /// Ratios ours / Pinocchio: (label, ratio).
    pub fn ratios(&self) -> Vec<(String, f64)> {
        let mut out = Vec::new();
        let Some(anchor) = self.pinocchio_anchor() else {
            return out;
        };
        let find = |m: &str, o: &str| {
            self.rows
                .iter()
                .find(|r| r.method == m && r.ordering == o && r.threads.is_none())
        };
        let Some(pin) = find("pinocchio", anchor) else {
            return out;
        };
        if let Some(best) = best_index(&self.rows, "graph").map(|i| &self.rows[i]) {
            out.push((
                format!(
                    "graph {} (fastest ordering) / pinocchio {anchor}",
                    best.ordering
                ),
                best.median / pin.median,
            ));
        }
        for r in self.rows.iter().filter(|r| r.threads.is_some()) {
            out.push((
                format!(
                    "{} {} x{} per state / pinocchio {anchor} per call",
                    r.method,
                    r.ordering,
                    r.threads.unwrap_or(1)
                ),
                r.median / pin.median,
            ));
        }
        for r in self.rows.iter().filter(|r| r.method == "classic") {
            let other = match r.ordering.as_str() {
                "fd_crba" => "fd_crba_llt",
                o => o,
            };
            if let Some(p) = find("pinocchio", other) {
                out.push((
                    format!("classic {} / pinocchio {other}", r.ordering),
                    r.median / p.median,
                ));
            }
        }
        out
    }

    /// The human table.
    pub fn table(&self) -> String {
        let fastest = self
            .rows
            .iter()
            .filter(|r| r.solves && r.threads.is_none())
            .map(|r| r.median)
            .fold(f64::INFINITY, f64::min);
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}{} dynamics{} of \"{}\" ({} joints, {}): {STATES} random states cycled, ns per solve \
             (kernels: {})",
            if self.loops.is_empty() { "" } else { "closed-loop " },
            self.problem,
            if self.derivatives {
                " with derivatives"
            } else {
                ""
            },
            self.robot,
            self.dof,
            self.model,
            fgdyn_elim::simd::level().name()
        );
        let _ = writeln!(
            s,
            "{:<12} {:<11} {:>8} {:>11} {:>10} {:>10} {:>7}",
            "method", "ordering", "flops", "median µs", "min µs", "max µs", "ratio"
        );
        let us = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{:.3}", x / 1e3));
        let mut batch = Vec::new();
        for r in &self.rows {
            if r.threads.is_some() {
                batch.push(r);
                continue;
            }
            let ratio = format!("{:.2}", r.median / fastest);
            let _ = writeln!(
                s,
                "{:<12} {:<11} {:>8} {:>11} {:>10} {:>10} {:>7}",
                r.method,
                r.ordering,
                r.flops.map_or("-".into(), |f| f.to_string()),
                us(Some(r.median)),
                us(r.min),
                us(r.max),
                if r.solves {
                    ratio
                } else {
                    format!("({ratio})")
                }
            );
        }
        let _ = writeln!(
            s,
            "ratio: median / the fastest row that solves the problem{}",
            if self.rows.iter().any(|r| !r.solves) {
                "; (in parentheses) rows that do not solve it (other algorithms, e.g. crba: M(q) only)"
            } else {
                ""
            }
        );
        for r in batch {
            let _ = writeln!(
                s,
                "{} {} with {} thread{}: {:.0} states/s ({} µs per state, min {}, max {})",
                r.method,
                r.ordering,
                r.threads.unwrap_or(1),
                if r.threads == Some(1) { "" } else { "s" },
                1e9 / r.median,
                us(Some(r.median)),
                us(r.min),
                us(r.max)
            );
        }
        for (label, ratio) in self.ratios() {
            let _ = writeln!(s, "ours/pinocchio: {label} = {ratio:.2}");
        }
        let worst = self.check.iter().map(|c| c.1).fold(0.0, f64::max);
        let against = match (self.loops.is_empty(), self.check.first()) {
            (false, Some((first, _))) => format!("ordering {first} (classic solves trees only)"),
            _ => "classic".to_string(),
        };
        let _ = writeln!(
            s,
            "check: graph vs {against}, largest relative difference over all states {worst:.1e}"
        );
        if !self.loops.is_empty() {
            let _ = writeln!(
                s,
                "closed loops ({}): graph rows solve the closed mechanism; pinocchio rows, if \
                 any, time its spanning tree (no ratio)",
                self.loops.join(", ")
            );
        }
        if let Some(cmd) = &self.pinocchio {
            let _ = writeln!(s, "pinocchio: {cmd}");
        }
        s
    }
}

// ---------------------------------------------------------------- Pinocchio's harness

/// bench_pin's first six columns, the names assumed when its output has no header line.
pub const PIN_ALGOS: [&str; 6] = ["rnea", "aba", "crba", "nle", "fd_crba_sp", "fd_crba_llt"];

fn check_harness(path: &Path) -> Result<(), CliError> {
    if !path.is_file() {
        return Err(CliError::Other(format!(
            "--vs-pinocchio {}: no such file (build the harness with `bash tools/pinocchio/build.sh`)",
            path.display()
        )));
    }
    Ok(())
}

/// One timed algorithm of a bench_pin line: its column name, median and (if given) fastest batch.
#[derive(Clone, Debug, PartialEq)]
pub struct PinColumn {
    pub algo: String,
    pub median: f64,
    pub min: Option<f64>,
}

/// One model's result line of bench_pin: the name and one entry per column.
#[derive(Clone, Debug, PartialEq)]
pub struct PinLine {
    pub name: String,
    pub columns: Vec<PinColumn>,
}

/// Parses bench_pin's table: a header `model nq nv | name name ..` naming the columns, then per
/// model `name nq nv | median.. [min..] check ..` (tools/pinocchio/bench_pin.cpp). Without a
/// header the columns are [`PIN_ALGOS`]. Lines that do not fit (`constraintDynamics ..`, text) are
/// skipped.
pub fn parse_bench_pin(text: &str) -> Vec<PinLine> {
    let mut names: Vec<String> = PIN_ALGOS.iter().map(|s| s.to_string()).collect();
    let mut out = Vec::new();
    for line in text.lines() {
        let Some((left, right)) = line.split_once('|') else {
            continue;
        };
        let tokens: Vec<&str> = right.split_whitespace().collect();
        let nums: Vec<f64> = tokens.iter().map_while(|t| t.parse::<f64>().ok()).collect();
        if nums.is_empty() {
            // A header: the column names up to the first parenthesised remark.
            let header: Vec<String> = tokens
                .iter()
                .take_while(|t| !t.starts_with('('))
                .map(|t| t.to_string())
                .collect();
            if !header.is_empty() {
                names = header;
            }
            continue;
        }
        if nums.len() < names.len() || nums.iter().any(|x| !x.is_finite()) {
            continue;
        }
        let mins: Option<Vec<f64>> = right
            .split_once('[')
            .and_then(|(_, r)| r.split_once(']'))
            .map(|(inside, _)| {
                inside
                    .split_whitespace()
                    .filter_map(|t| t.parse().ok())
                    .collect::<Vec<f64>>()
            })
            .filter(|v| v.len() == names.len());
        let columns = names
            .iter()
            .enumerate()
            .map(|(k, algo)| PinColumn {
                algo: algo.clone(),
                median: nums[k],
                min: mins.as_ref().map(|m| m[k]),
            })
            .collect();
        // The name is the first token(s) before nq, nv: drop trailing integers.
        let mut words: Vec<&str> = left.split_whitespace().collect();
        while words.len() > 1 && words.last().is_some_and(|w| w.parse::<u64>().is_ok()) {
            words.pop();
        }
        out.push(PinLine {
            name: words.join(" "),
            columns,
        });
    }
    out
}

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|dir| dir.join(program).is_file()))
}

/// Runs bench_pin on `model` (as `taskset -c 1 PATH --reps R MODEL` when taskset exists) and
/// returns the command line and its rows.
fn run_pinocchio(
    path: &Path,
    reps: usize,
    model: &Path,
    known: &[Known],
    derivatives: bool,
    (floating, contacts): (bool, &str),
) -> Result<(String, Vec<Row>), CliError> {
    check_harness(path)?;
    let reps_s = reps.to_string();
    let mut harness_args: Vec<&std::ffi::OsStr> = vec![path.as_os_str()];
    if floating {
        harness_args.push("--ff".as_ref());
    }
    if !contacts.is_empty() {
        harness_args.extend([
            std::ffi::OsStr::new("--contacts"),
            std::ffi::OsStr::new(contacts),
        ]);
    }
    harness_args.extend(["--reps".as_ref(), reps_s.as_ref(), model.as_os_str()]);
    let mut attempts: Vec<Vec<&std::ffi::OsStr>> = Vec::new();
    if on_path("taskset") {
        let mut v: Vec<&std::ffi::OsStr> = vec!["-c".as_ref(), "1".as_ref()];
        v.extend(&harness_args);
        attempts.push(v);
    }
    attempts.push(harness_args.clone());
    let shown = |a: &[&std::ffi::OsStr], pinned: bool| {
        let mut s = if pinned {
            "taskset ".to_string()
        } else {
            String::new()
        };
        s.push_str(
            &a.iter()
                .map(|x| x.to_string_lossy())
                .collect::<Vec<_>>()
                .join(" "),
        );
        s
    };
    let mut last_err = String::new();
    for (i, a) in attempts.iter().enumerate() {
        let pinned = i == 0 && attempts.len() == 2;
        let (program, rest) = if pinned {
            ("taskset".as_ref(), &a[..])
        } else {
            (a[0], &a[1..])
        };
        let cmd = shown(a, pinned);
        let output = match Command::new(program).args(rest).output() {
            Ok(o) => o,
            Err(e) => {
                last_err = format!("{cmd}: cannot run it: {e}");
                continue;
            }
        };
        let stdout = String::from_utf8_lossy(&output.stdout);
        let stderr = String::from_utf8_lossy(&output.stderr);
        if !output.status.success() {
            last_err = format!(
                "{cmd}: failed ({}){}",
                output.status,
                tail(&stderr).map_or(String::new(), |t| format!(": {t}"))
            );
            // taskset itself refusing (no CPU 1): try unpinned.
            if pinned && stderr.contains("taskset") {
                continue;
            }
            return Err(CliError::Other(format!("--vs-pinocchio: {last_err}")));
        }
        let lines = parse_bench_pin(&stdout);
        let Some(line) = lines.first() else {
            return Err(CliError::Other(format!(
                "--vs-pinocchio: {cmd}: no result line in its output{}",
                tail(&stdout).map_or(String::new(), |t| format!(" (it printed: {t})"))
            )));
        };
        let with_contacts = !contacts.is_empty();
        let solves = |name: &str| match (problem_name(known), derivatives) {
            _ if with_contacts => name == "constraintDynamics" && problem_name(known) == "forward",
            ("inverse", false) => name == "rnea",
            ("forward", false) => matches!(name, "aba" | "fd_crba_sp" | "fd_crba_llt"),
            ("inverse", true) => name == "rnea_derivs",
            ("forward", true) => name == "aba_derivs",
            _ => false,
        };
        let wanted = ["rnea_derivs", "aba_derivs"];
        if derivatives
            && !line
                .columns
                .iter()
                .any(|c| wanted.contains(&c.algo.as_str()))
        {
            return Err(CliError::Other(format!(
                "--vs-pinocchio: {cmd}: this harness prints no rnea_derivs/aba_derivs columns \
                 (rebuild it with `bash tools/pinocchio/build.sh`)"
            )));
        }
        let mut columns = line.columns.clone();
        columns.extend(parse_constraint_dynamics(&stdout));
        let rows = columns
            .iter()
            .map(|c| Row {
                method: "pinocchio",
                ordering: c.algo.clone(),
                flops: None,
                median: c.median,
                min: c.min,
                max: None,
                threads: None,
                solves: solves(&c.algo),
            })
            .collect();
        return Ok((cmd, rows));
    }
    Err(CliError::Other(format!("--vs-pinocchio: {last_err}")))
}

/// The `NAME constraintDynamics (SPEC): M ns median, m min` line of bench_pin `--contacts`.
fn parse_constraint_dynamics(text: &str) -> Option<PinColumn> {
    let line = text.lines().find(|l| l.contains(" constraintDynamics ("))?;
    let (_, rest) = line.split_once("): ")?;
    let nums: Vec<f64> = (rest.split(|c: char| c == ',' || c.is_whitespace()))
        .filter_map(|t| t.parse().ok())
        .collect();
    match nums[..] {
        [median, min, ..] => Some(PinColumn {
            algo: "constraintDynamics".into(),
            median,
            min: Some(min),
        }),
        _ => None,
    }
}

/// The last few lines of a program's output, on one line.
fn tail(text: &str) -> Option<String> {
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    if lines.is_empty() {
        return None;
    }
    Some(lines[lines.len().saturating_sub(3)..].join(" / "))
}

// ---------------------------------------------------------------- scaling plot

/// A generated serial chain of `n` links: revolute joints about alternating x and y axes, each
/// link a unit rod (1 kg, 1 m along z, radius 5 cm) whose joint sits at the tip of the previous.
pub fn chain_robot(n: usize) -> Robot {
    let mut model = RawModel {
        name: format!("chain{n}"),
        file: format!("generated chain of {n} links"),
        ..Default::default()
    };
    model.links.push(RawLink {
        name: "base".into(),
        line: 0,
        inertia: None,
    });
    let (m, len, r) = (1.0, 1.0, 0.05);
    let side = m * (3.0 * r * r + len * len) / 12.0;
    let rod = Inertia::new(
        m,
        Vec3::new(0.0, 0.0, len / 2.0),
        Mat3::from_diagonal(&Vec3::new(side, side, m * r * r / 2.0)),
    );
    for k in 0..n {
        let name = format!("link{}", k + 1);
        model.links.push(RawLink {
            name: name.clone(),
            line: 0,
            inertia: Some(rod),
        });
        model.joints.push(RawJoint {
            name: format!("joint{}", k + 1),
            line: 0,
            kind: RawJointKind::Movable(JointKind::Revolute),
            parent: if k == 0 {
                "base".into()
            } else {
                format!("link{k}")
            },
            child: name,
            parent_T_joint: Pose::from_translation(Vec3::new(
                0.0,
                0.0,
                if k == 0 { 0.0 } else { len },
            )),
            axis: if k % 2 == 0 {
                Vec3::new(1.0, 0.0, 0.0)
            } else {
                Vec3::new(0.0, 1.0, 0.0)
            },
            limits: Some(Limits {
                lower: -CLIP,
                upper: CLIP,
                effort: 100.0,
                velocity: 10.0,
            }),
        });
    }
    model.build().expect("a generated chain is a valid robot")
}

/// One curve of the plot: (links, ns per link) points.
pub struct Series {
    pub label: &'static str,
    pub points: Vec<(usize, f64)>,
}

/// The chain lengths of the plot, up to `max`.
fn plot_sizes(max: usize) -> Vec<usize> {
    let mut v: Vec<usize> = [1, 2, 3, 5, 7, 10, 15, 20, 30, 50, 70, 100, 150, 200]
        .into_iter()
        .filter(|&n| n <= max)
        .collect();
    if v.last() != Some(&max) && max >= 1 {
        v.push(max);
    }
    v
}

/// Times graph inverse (rnea) and forward (aba), classic RNEA and ABA on chains of 1..=max
/// links (64 states cycled per size).
fn scaling_series(max: usize, reps: usize) -> Result<Vec<Series>, CliError> {
    if max == 0 {
        return Err(CliError::Other("--plot-links: give at least 1".into()));
    }
    let labels = [
        "graph inverse (rnea ordering)",
        "graph forward (aba ordering)",
        "classic RNEA",
        "classic ABA",
    ];
    let mut series: Vec<Series> = labels
        .iter()
        .map(|&label| Series {
            label,
            points: Vec::new(),
        })
        .collect();
    let sizes = plot_sizes(max);
    let mut progress = Progress::new(sizes.len());
    for &n in &sizes {
        progress.step(&format!("scaling plot, chain of {n} links"));
        let robot = chain_robot(n);
        let states = States::new(&robot, 64);
        let inputs = states.inputs();
        let err =
            |e: fgdyn_dynamics::DynamicsError| CliError::Other(format!("chain of {n} links: {e}"));
        for (s, (known, ordering)) in [(Known::Qdd, Ordering::Rnea), (Known::Tau, Ordering::Aba)]
            .into_iter()
            .enumerate()
        {
            let plan = DynamicsGraph::new(&robot, &vec![known; n])
                .and_then(|g| g.plan(&ordering))
                .map_err(err)?;
            let mut ws = plan.new_workspace();
            let mut out = Output::new(n);
            for input in &inputs {
                plan.solve_into(&mut ws, input, &mut out).map_err(err)?;
            }
            let t = time_plan(&plan, &inputs, reps);
            series[s].points.push((n, t.median / n as f64));
        }
        let known = vec![Known::Qdd; n];
        let t = time_classic(&robot, &states, &known, ClassicAlgo::Rnea, reps)?;
        series[2].points.push((n, t.median / n as f64));
        let known = vec![Known::Tau; n];
        let t = time_classic(&robot, &states, &known, ClassicAlgo::Aba, reps)?;
        series[3].points.push((n, t.median / n as f64));
    }
    progress.finish();
    Ok(series)
}

fn series_json(series: &[Series]) -> Value {
    json!({
        "plot": series.iter().map(|s| json!({
            "label": s.label,
            "points": s.points.iter().map(|(n, ns)| json!({"links": n, "ns_per_link": ns})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

fn series_table(series: &[Series]) -> String {
    let mut s =
        String::from("ns per link (median solve time / number of links), generated chains\n");
    let _ = write!(s, "{:>6}", "links");
    for c in series {
        let _ = write!(s, "  {:>30}", c.label);
    }
    s.push('\n');
    for (k, (n, _)) in series[0].points.iter().enumerate() {
        let _ = write!(s, "{n:>6}");
        for c in series {
            let _ = write!(s, "  {:>30.1}", c.points[k].1);
        }
        s.push('\n');
    }
    s
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A "nice" tick step (1, 2 or 5 × 10^k) for about `count` ticks over `0..max`.
fn nice_step(max: f64, count: f64) -> f64 {
    let raw = (max / count).max(1e-12);
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    mag * if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    }
}

/// The scaling plot: log-scaled x (links), linear y (ns per link), one polyline with markers
/// per series, axes with ticks, a legend.
pub fn scaling_svg(series: &[Series]) -> String {
    const W: f64 = 760.0;
    const H: f64 = 480.0;
    let (left, right, top, bottom) = (80.0, 20.0, 40.0, 60.0);
    let (pw, ph) = (W - left - right, H - top - bottom);
    let colors = [
        "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b",
    ];
    let xmax = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .max()
        .unwrap_or(1)
        .max(2) as f64;
    let ymax_data = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .filter(|y| y.is_finite())
        .fold(0.0, f64::max)
        .max(1e-9);
    let step = nice_step(ymax_data, 6.0);
    let ymax = (ymax_data / step).ceil() * step;
    let x = |n: f64| left + pw * (n.max(1.0).ln() / xmax.ln());
    let y = |v: f64| top + ph * (1.0 - v / ymax);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="{W}" height="{H}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="22" text-anchor="middle" font-size="15">Time per link vs number of links (generated chains)</text>"#,
        W / 2.0
    );
    // Grid and ticks.
    let mut v = 0.0;
    while v <= ymax + step * 1e-6 {
        let yy = y(v);
        let _ = writeln!(
            s,
            r##"<line x1="{left}" y1="{yy:.1}" x2="{:.1}" y2="{yy:.1}" stroke="#e0e0e0"/>"##,
            left + pw
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#,
            left - 6.0,
            yy + 4.0,
            trim_num(v)
        );
        v += step;
    }
    let mut ticks: Vec<f64> = Vec::new();
    let mut decade = 1.0;
    while decade <= xmax {
        for m in [1.0, 2.0, 5.0] {
            if m * decade <= xmax {
                ticks.push(m * decade);
            }
        }
        decade *= 10.0;
    }
    for t in ticks {
        let xx = x(t);
        let _ = writeln!(
            s,
            r##"<line x1="{xx:.1}" y1="{top}" x2="{xx:.1}" y2="{:.1}" stroke="#e0e0e0"/>"##,
            top + ph
        );
        let _ = writeln!(
            s,
            r#"<text x="{xx:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            top + ph + 18.0,
            trim_num(t)
        );
    }
    // Axes.
    let _ = writeln!(
        s,
        r#"<path d="M{left},{top} V{:.1} H{:.1}" fill="none" stroke="black"/>"#,
        top + ph,
        left + pw
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">number of links (log scale)</text>"#,
        left + pw / 2.0,
        H - 15.0
    );
    let _ = writeln!(
        s,
        r#"<text x="18" y="{:.1}" text-anchor="middle" transform="rotate(-90 18 {:.1})">ns per link (median solve / links)</text>"#,
        top + ph / 2.0,
        top + ph / 2.0
    );
    // Curves.
    for (k, c) in series.iter().enumerate() {
        let color = colors[k % colors.len()];
        let pts: Vec<String> = c
            .points
            .iter()
            .filter(|p| p.1.is_finite())
            .map(|&(n, v)| format!("{:.1},{:.1}", x(n as f64), y(v)))
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{color}" stroke-width="2"/>"#,
            pts.join(" ")
        );
        for p in &pts {
            let (px, py) = p.split_once(',').unwrap();
            let _ = writeln!(s, r#"<circle cx="{px}" cy="{py}" r="3" fill="{color}"/>"#);
        }
    }
    // Legend.
    let (lx, ly) = (left + pw - 250.0, top + 10.0);
    let _ = writeln!(
        s,
        r##"<rect x="{lx}" y="{ly}" width="240" height="{}" fill="white" stroke="#999"/>"##,
        10.0 + 18.0 * series.len() as f64
    );
    for (k, c) in series.iter().enumerate() {
        let color = colors[k % colors.len()];
        let yy = ly + 16.0 + 18.0 * k as f64;
        let _ = writeln!(
            s,
            r#"<line x1="{}" y1="{yy}" x2="{}" y2="{yy}" stroke="{color}" stroke-width="2"/>"#,
            lx + 8.0,
            lx + 32.0
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}">{}</text>"#,
            lx + 40.0,
            yy + 4.0,
            xml_escape(c.label)
        );
    }
    s.push_str("</svg>\n");
    s
}

/// A tick label: no trailing zeros.
fn trim_num(v: f64) -> String {
    let t = format!("{v:.3}");
    let t = t.trim_end_matches('0').trim_end_matches('.');
    if t.is_empty() || t == "-0" {
        "0".into()
    } else {
        t.into()
    }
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
