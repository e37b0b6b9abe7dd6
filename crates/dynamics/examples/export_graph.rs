//! Exports one numeric dynamics factor graph as JSON (for `tools/gtsam_compare.py`) and times
//! our solve of it.
//!
//! ```text
//! cargo run --release -p fgdyn-dynamics --example export_graph -- \
//!     MODEL.urdf --problem inverse|forward --ordering NAME [--reps N] [--seed S]
//! ```
//!
//! The state (q, q̇ and the known q̈ or τ) is drawn uniformly from [-1, 1] by a seeded LCG.
//! The graph is solved once with our plan, then `N` solves (default 100000) with
//! [`DynamicsPlan::solve_into`] on one reused workspace are timed in batches; the median batch
//! time per solve is reported. Output is ONE JSON object on stdout:
//!
//! * `variables`: `[{name, dim}]` in variable-index order (index = GTSAM key);
//! * `factors`: `[{rows, kind, blocks: [{var, values}], rhs}]`, block values column-major
//!   `rows × dim`; every row is `Σ_k A_k x_k = b`;
//! * `ordering`: variable names in elimination order;
//! * `solution`: `{name: [values]}`;
//! * `ours_ns_per_solve`, `flops` (of the numeric elimination plan), plus some metadata.

use fgdyn_dynamics::{DynamicsGraph, DynamicsPlan, Input, Known, Ordering, Output};
use fgdyn_elim::{FactorId, FactorKind, VarId};
use serde_json::{json, Map, Value};
use std::hint::black_box;
use std::process::ExitCode;
use std::time::Instant;

const USAGE: &str = "usage: export_graph MODEL.urdf --problem inverse|forward --ordering NAME \
                     [--reps N] [--seed S]";

struct Args {
    model: String,
    problem: Known,
    problem_name: &'static str,
    ordering: Ordering,
    reps: usize,
    seed: u64,
}

fn parse_args() -> Result<Args, String> {
    let mut model = None;
    let mut problem = None;
    let mut ordering = None;
    let mut reps = 100_000usize;
    let mut seed = 0x5eed_f00du64;
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut value = |flag: &str| {
            it.next()
                .ok_or_else(|| format!("{flag} needs a value\n{USAGE}"))
        };
        match a.as_str() {
            "-h" | "--help" => return Err(USAGE.to_string()),
            "--problem" => {
                let v = value("--problem")?;
                problem = Some(match v.as_str() {
                    "inverse" => (Known::Qdd, "inverse"),
                    "forward" => (Known::Tau, "forward"),
                    _ => {
                        return Err(format!(
                            "--problem: \"{v}\" is not inverse or forward\n{USAGE}"
                        ))
                    }
                });
            }
            "--ordering" => {
                let v = value("--ordering")?;
                ordering = Some(v.parse::<Ordering>().map_err(|e| e.to_string())?);
            }
            "--reps" => {
                let v = value("--reps")?;
                reps = v
                    .parse()
                    .map_err(|_| format!("--reps: \"{v}\" is not a non-negative integer"))?;
            }
            "--seed" => {
                let v = value("--seed")?;
                seed = v
                    .parse()
                    .map_err(|_| format!("--seed: \"{v}\" is not a non-negative integer"))?;
            }
            s if s.starts_with('-') => return Err(format!("unknown option \"{s}\"\n{USAGE}")),
            s => {
                if model.is_some() {
                    return Err(format!("more than one model given (\"{s}\")\n{USAGE}"));
                }
                model = Some(s.to_string());
            }
        }
    }
    let (problem, problem_name) =
        problem.ok_or_else(|| format!("--problem is required\n{USAGE}"))?;
    Ok(Args {
        model: model.ok_or_else(|| format!("no model given\n{USAGE}"))?,
        problem,
        problem_name,
        ordering: ordering.ok_or_else(|| format!("--ordering is required\n{USAGE}"))?,
        reps,
        seed,
    })
}

use fgdyn_testdata::states::Lcg;

/// Median time per solve (ns) over batches of `solve_into` on one reused workspace.
fn time_solves(plan: &DynamicsPlan, input: &Input, reps: usize) -> Result<f64, String> {
    if reps == 0 {
        return Ok(f64::NAN);
    }
    let mut ws = plan.new_workspace();
    let mut out = Output::new(plan.dynamics_graph().robot().dof());
    // Warm-up.
    for _ in 0..reps.min(1000) {
        plan.solve_into(&mut ws, black_box(input), &mut out)
            .map_err(|e| e.to_string())?;
    }
    let batches = reps.clamp(1, 50);
    let per_batch = reps.div_ceil(batches);
    let mut times = Vec::with_capacity(batches);
    for _ in 0..batches {
        let t = Instant::now();
        for _ in 0..per_batch {
            plan.solve_into(&mut ws, black_box(input), &mut out)
                .map_err(|e| e.to_string())?;
            black_box(&out);
        }
        times.push(t.elapsed().as_nanos() as f64 / per_batch as f64);
    }
    times.sort_by(f64::total_cmp);
    let m = times.len();
    Ok(if m % 2 == 1 {
        times[m / 2]
    } else {
        0.5 * (times[m / 2 - 1] + times[m / 2])
    })
}

fn run() -> Result<Value, String> {
    let args = parse_args()?;
    let robot = fgdyn_model::Robot::from_urdf_file(&args.model).map_err(|e| e.to_string())?;
    let n = robot.dof();
    let known = vec![args.problem; n];
    let dg = DynamicsGraph::new(&robot, &known).map_err(|e| e.to_string())?;
    let plan = dg.plan(&args.ordering).map_err(|e| e.to_string())?;

    let mut rng = Lcg(args.seed);
    let q = rng.values(n, 1.0);
    let qd = rng.values(n, 1.0);
    let given = rng.values(n, 1.0);
    let zeros = vec![0.0; n];
    let input = match args.problem {
        Known::Qdd => Input::new(&q, &qd, &given, &zeros),
        Known::Tau => Input::new(&q, &qd, &zeros, &given),
    };

    let mut ws = plan.new_workspace();
    let mut out = Output::new(n);
    plan.solve_into(&mut ws, &input, &mut out)
        .map_err(|e| e.to_string())?;

    let g = plan.dynamics_graph().graph();
    let values = ws.values();
    let sol = ws.solution();
    let variables: Vec<Value> = (0..g.num_variables())
        .map(|v| json!({"name": g.var_name(VarId(v)), "dim": g.var_dim(VarId(v))}))
        .collect();
    let factors: Vec<Value> = (0..g.num_factors())
        .map(|f| {
            let f = FactorId(f);
            let blocks: Vec<Value> = g
                .factor_blocks(f)
                .enumerate()
                .map(|(k, (v, _))| {
                    json!({"var": g.var_name(v), "values": &values[g.block_range(f, k)]})
                })
                .collect();
            json!({
                "rows": g.factor_rows(f),
                "kind": match g.factor_kind(f) {
                    FactorKind::Hard => "hard",
                    FactorKind::Soft => "soft",
                },
                "blocks": blocks,
                "rhs": &values[g.rhs_range(f)],
            })
        })
        .collect();
    let ordering: Vec<&str> = plan
        .plan()
        .ordering()
        .as_slice()
        .iter()
        .map(|&v| g.var_name(v))
        .collect();
    let mut solution = Map::new();
    for v in (0..g.num_variables()).map(VarId) {
        let o = g.var_offset(v);
        solution.insert(g.var_name(v).to_string(), json!(&sol[o..o + g.var_dim(v)]));
    }

    let ns = time_solves(&plan, &input, args.reps)?;
    Ok(json!({
        "model": args.model,
        "robot": robot.name,
        "dof": n,
        "problem": args.problem_name,
        "ordering_name": plan.ordering_name(),
        "seed": args.seed,
        "reps": args.reps,
        "variables": variables,
        "factors": factors,
        "ordering": ordering,
        "solution": solution,
        "ours_ns_per_solve": ns,
        "flops": plan.plan().flops(),
    }))
}

fn main() -> ExitCode {
    match run() {
        Ok(v) => {
            println!("{v}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("export_graph: {e}");
            ExitCode::FAILURE
        }
    }
}
