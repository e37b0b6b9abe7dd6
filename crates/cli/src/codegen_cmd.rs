//! `fgdyn codegen` (a straight-line C or Rust solver for one robot, problem and ordering) and
//! `fgdyn search` (the best elimination ordering by flops or measured time).

use crate::model::ModelOpts;
use crate::problem::{ContactsArg, ProblemArgs};
use crate::{shown, CliError};
use clap::{Args, ValueEnum};
use fgdyn_codegen::search::{self, Objective, Progress, SearchOptions};
use fgdyn_codegen::{generate, hash_hex, Lang, Options};
use serde_json::json;
use std::fmt::Write as _;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::time::Duration;

/// `--lang`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LangArg {
    /// C99 (`int fgdyn_solve(...)`, `#define FGDYN_NV`).
    C,
    /// Rust (`pub fn solve(...)`, `pub const NV`), to `include!` in a module.
    Rust,
}

/// `fgdyn codegen`.
#[derive(Args, Debug)]
pub struct CodegenArgs {
    /// URDF or SDFormat file.
    model: PathBuf,
    #[command(flatten)]
    problem: ProblemArgs,
    /// Rigid contacts held as closures to the world (forward dynamics with contacts; inverse
    /// dynamics with the minimum-norm contact wrenches): the solver gains the output
    /// `contacts`, the contact wrenches in link axes (`"frame": "link"`, the default). A model
    /// with loop-closing joints (or `--loops FILE`) gains the output `loops` instead.
    #[command(flatten)]
    contacts: ContactsArg,
    /// Gravity in the world frame, folded into the code [default: 0,0,-9.81].
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    gravity: Option<String>,
    /// Output language.
    #[arg(long, value_enum)]
    lang: LangArg,
    /// Output file (`-` for standard output).
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    output: PathBuf,
}

/// `fgdyn search`.
#[derive(Args, Debug)]
pub struct SearchArgs {
    /// URDF or SDFormat file.
    model: PathBuf,
    #[command(flatten)]
    problem: ProblemArgs,
    /// What to minimise: multiply-adds, or the measured time of a solve (compiled executor).
    #[arg(long, value_enum, default_value_t = ObjectiveArg::Flops)]
    objective: ObjectiveArg,
    /// Wall-clock budget of the search in seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = 5.0)]
    budget: f64,
    /// Print one JSON object: {"ordering", "flops", "width", "fill_in", "named", ...}.
    #[arg(long)]
    json: bool,
    /// Write the best ordering as an --ordering-file.
    #[arg(short = 'o', long = "output", value_name = "ORDER_FILE")]
    output: Option<PathBuf>,
}

/// `--objective`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjectiveArg {
    /// Multiply-adds of the plan.
    Flops,
    /// Measured time per solve.
    Time,
}

fn write_file(path: &PathBuf, text: &str, out: &mut impl Write) -> Result<(), CliError> {
    if path.as_os_str() == "-" {
        return crate::write_out(out, text);
    }
    std::fs::write(path, text).map_err(|source| CliError::Io {
        what: format!("cannot write {}", shown(path)),
        source,
    })
}

/// `fgdyn codegen MODEL ...`.
pub fn run_codegen(
    args: CodegenArgs,
    opts: &ModelOpts,
    out: &mut impl Write,
) -> Result<(), CliError> {
    let problem = args.problem.load_with(&args.model, opts, &args.contacts)?;
    let contacts = args.contacts.load(&problem.robot)?;
    if let Some(c) = (contacts.iter()).find(|c| c.frame != fgdyn_model::ContactFrame::Link) {
        return Err(CliError::Other(format!(
            "--contacts: contact at link \"{}\" is reported in the {} frame: generated code \
             writes the contact wrenches in link axes only (\"frame\": \"link\")",
            c.link,
            c.frame.name()
        )));
    }
    let gravity = crate::default_gravity(args.gravity.as_deref())?.0;
    let bytes = std::fs::read(&args.model).map_err(|source| CliError::Io {
        what: format!("cannot read {}", shown(&args.model)),
        source,
    })?;
    let name = args
        .model
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| shown(&args.model));
    let opts = Options {
        lang: match args.lang {
            LangArg::C => Lang::C,
            LangArg::Rust => Lang::Rust,
        },
        gravity,
        source: Some((name, hash_hex(&bytes))),
    };
    let code = generate(&problem.plan, &opts)
        .map_err(|e| CliError::Other(format!("{}: {e}", shown(&args.model))))?;
    write_file(&args.output, &code.source, out)?;
    if args.output.as_os_str() != "-" {
        eprintln!(
            "{}: {} of \"{}\" ({} joints{}{}{}), ordering {}: {} plan flops, {} operations generated",
            shown(&args.output),
            problem.plan.dynamics_graph().problem_name(),
            problem.robot.name,
            problem.robot.dof(),
            match problem.robot.floating_base {
                Some(_) => format!(" and a floating base, nq = {}, nv = {}", code.nq, code.nv),
                None => String::new(),
            },
            match contacts.len() {
                0 => String::new(),
                k => format!(", {k} contacts, nc = {}", code.nc),
            },
            match problem.robot.loop_joints.len() {
                0 => String::new(),
                k => format!(", {k} loop-closing joints, nl = {}", code.nl),
            },
            problem.plan.ordering_name(),
            code.plan_flops,
            code.ops
        );
    }
    Ok(())
}

/// A progress bar on standard error when it is a terminal.
fn progress_bar() -> impl FnMut(Progress) {
    let tty = std::io::stderr().is_terminal();
    let mut last = -1i64;
    move |p: Progress| {
        if !tty {
            return;
        }
        let pct = (p.fraction * 100.0).round() as i64;
        if pct == last {
            return;
        }
        last = pct;
        let filled = (p.fraction * 30.0).round() as usize;
        eprint!(
            "\r[{}{}] {pct:3}%  best {} flops",
            "#".repeat(filled.min(30)),
            " ".repeat(30 - filled.min(30)),
            p.best_flops
        );
        if pct >= 100 {
            eprintln!();
        }
    }
}

/// `fgdyn search MODEL ...`.
pub fn run_search(
    args: SearchArgs,
    opts: &ModelOpts,
    out: &mut impl Write,
) -> Result<(), CliError> {
    if !(args.budget.is_finite() && args.budget > 0.0) {
        return Err(CliError::Other(format!(
            "--budget {}: expected a positive number of seconds",
            args.budget
        )));
    }
    if args.problem.ordering.is_given() {
        return Err(CliError::Other(
            "--ordering / --ordering-file: search finds the ordering; give neither".into(),
        ));
    }
    let robot = crate::model::load_tree(&args.model, opts)?;
    let known = args.problem.known(&robot)?;
    let graph = fgdyn_dynamics::DynamicsGraph::new(&robot, &known)
        .map_err(|e| CliError::Other(format!("{}: {e}", shown(&args.model))))?;
    let opts = SearchOptions {
        objective: match args.objective {
            ObjectiveArg::Flops => Objective::Flops,
            ObjectiveArg::Time => Objective::Time,
        },
        budget: Duration::from_secs_f64(args.budget),
        ..SearchOptions::default()
    };
    let mut bar = progress_bar();
    let r = search::search(&graph, &opts, &mut bar)
        .map_err(|e| CliError::Other(format!("{}: search: {e}", shown(&args.model))))?;
    let b = &r.best;
    if let Some(path) = &args.output {
        let mut text = format!(
            "# fgdyn search: {} of \"{}\" ({}), {} flops, width {}, fill-in {}\n",
            graph.problem_name(),
            robot.name,
            shown(&args.model),
            b.flops,
            b.width,
            b.fill_in
        );
        for v in &b.ordering {
            text.push_str(v);
            text.push('\n');
        }
        write_file(path, &text, out)?;
    }
    let text = if args.json {
        let named: serde_json::Map<String, serde_json::Value> = r
            .named
            .iter()
            .map(|(n, c)| {
                (
                    n.clone(),
                    match c {
                        Ok(c) => json!(c.flops),
                        Err(_) => serde_json::Value::Null,
                    },
                )
            })
            .collect();
        let mut v = json!({
            "ordering": b.ordering,
            "flops": b.flops,
            "width": b.width,
            "fill_in": b.fill_in,
            "named": named,
            "optimal": r.proved_optimal,
            "evaluated": r.evaluated,
            "seconds": r.seconds,
        });
        if let Some(ns) = b.nanos {
            v["nanos"] = json!(ns);
        }
        format!("{v}\n")
    } else {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} of \"{}\": best ordering {} ({} evaluated in {:.2} s{})",
            graph.problem_name(),
            robot.name,
            if r.proved_optimal {
                "(optimal: exhaustive branch and bound)"
            } else {
                "found"
            },
            r.evaluated,
            r.seconds,
            b.nanos
                .map(|n| format!("; {n:.0} ns per solve"))
                .unwrap_or_default()
        );
        let _ = writeln!(s, "  {}", b.ordering.join(" "));
        let _ = writeln!(
            s,
            "{:<10} {:>8} {:>6} {:>8}",
            "ordering", "flops", "width", "fill-in"
        );
        let _ = writeln!(
            s,
            "{:<10} {:>8} {:>6} {:>8}",
            "searched", b.flops, b.width, b.fill_in
        );
        for (n, c) in &r.named {
            match c {
                Ok(c) => {
                    let _ = writeln!(
                        s,
                        "{n:<10} {:>8} {:>6} {:>8}  ({:.2}x the searched flops)",
                        c.flops,
                        c.width,
                        c.fill_in,
                        c.flops as f64 / b.flops as f64
                    );
                }
                Err(e) => {
                    let _ = writeln!(s, "{n:<10} (not plannable: {e})");
                }
            }
        }
        s
    };
    crate::write_out(out, &text)
}
