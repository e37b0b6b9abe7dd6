//! `fgdyn`: the command-line tool of the fgdyn workspace, and the only crate that prints or
//! touches files. See `CONTRACT.md` for the JSON Lines interface of `fgdyn solve`.
//!
//! Exit status: 0 on success; 1 when the command could not run (model file, cases file, flags,
//! an unsolvable human command); 2 when `solve` had at least one bad case (every other case is
//! still solved) — and 2 for command-line usage errors (clap's convention).

#![allow(non_snake_case)]

mod bench;
mod case;
mod codegen_cmd;
mod contacts_cmd;
mod demo;
mod error;
mod explain;
mod floating_cmd;
mod info;
mod loops_cmd;
mod model;
mod output;
mod plan;
mod plan_cache;
mod problem;
mod solve;
mod viz_cmd;

use case::{parse_cli_gravity, parse_cli_vector, parse_json_case, Case, CaseError, Kind, Partial};
use clap::{Args, Parser, Subcommand, ValueEnum};
use fgdyn_classic::Gravity;
use fgdyn_model::{ModelError, Robot};
use model::ModelOpts;
use problem::{ContactsArg, OrderingOpts};
use solve::{GraphOptions, Method, SolveError, Solver};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Robot dynamics on URDF and SDFormat models: inverse, forward and hybrid dynamics.
#[derive(Parser, Debug)]
#[command(name = "fgdyn", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    #[command(flatten)]
    model: ModelOpts,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Joints (in the order of every vector), bodies, links and masses of a model.
    Info {
        /// URDF or SDFormat file.
        model: PathBuf,
        /// Print JSON instead of tables.
        #[arg(long)]
        json: bool,
    },
    /// Inverse dynamics: tau from q, qd, qdd.
    Inverse(DynArgs),
    /// Forward dynamics: qdd from q, qd, tau.
    Forward(DynArgs),
    /// Hybrid dynamics: for each joint exactly one of qdd and tau given (name=value pairs).
    Hybrid(DynArgs),
    /// Batch interface: JSON Lines cases in, JSON Lines results out (see CONTRACT.md).
    Solve {
        /// URDF or SDFormat file.
        model: PathBuf,
        /// JSON Lines file of cases, `-` for standard input (the default).
        #[arg(long, value_name = "FILE|-")]
        cases: Option<String>,
        #[command(flatten)]
        method: MethodOpts,
        /// Gravity of cases that give none, in the world frame [default: 0,0,-9.81].
        #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
        gravity: Option<String>,
        /// Models with loops: the closure rows of every loop — `auto` (planar loops detected
        /// from their joint axes get the planar closure and wrench factor), `spatial` (all 6
        /// rows), or a plane normal `X,Y,Z` in the world (planar with that normal).
        #[arg(long, value_name = "auto|spatial|X,Y,Z", allow_hyphen_values = true)]
        plane: Option<String>,
        /// Add the Jacobians of the solved values w.r.t. q, qd and the known values to every
        /// line (`"derivatives"`, see CONTRACT.md); --method graph: trees (fixed or floating
        /// base), rigid contacts (with the contact wrenches' rows) and closed loops (along the
        /// independent coordinates).
        #[arg(long)]
        derivatives: bool,
        /// Rigid contacts of every case without its own `"contacts"`: a JSON array
        /// `[{"link": L, "type": "point"|"6d", "frame": "link"|"world"}]` (CONTRACT.md,
        /// "Contacts"); --method classic.
        #[arg(long, value_name = "FILE")]
        contacts: Option<PathBuf>,
    },
    /// The symbolic elimination of a dynamics factor graph: ordering, Bayes net, Bayes tree,
    /// width, fill-in and flops.
    Plan {
        #[command(flatten)]
        target: problem::ModelProblem,
        /// Print one JSON object instead of a summary.
        #[arg(long)]
        json: bool,
    },
    #[command(flatten)]
    Viz(viz_cmd::VizCommand),
    /// One self-contained HTML page explaining the elimination: factor graph, a step slider
    /// (factor graph shrinking, Bayes net growing), matrix with fill-in, Bayes tree, algorithm,
    /// and a table of flops, fill-in and width for every ordering.
    Explain(explain::ExplainArgs),
    /// Timing of the factor-graph solve under each ordering next to the classical algorithms
    /// (the paper's Tables I/II), optionally against Pinocchio, over threads, or as a scaling plot.
    Bench(bench::BenchArgs),
    /// One self-contained C or Rust source file solving one robot, problem and ordering:
    /// the fill of eqs. (4)-(7) and the elimination, unrolled, with the robot's constants folded.
    Codegen(codegen_cmd::CodegenArgs),
    /// Search the elimination orderings for the fewest flops (or the fastest solve): prints the
    /// best against every named ordering and writes it as an --ordering-file.
    Search(codegen_cmd::SearchArgs),
    /// Inverse, forward and hybrid dynamics of the bundled PUMA 560, with a consistency check.
    Demo {
        /// Folder with the bundled models [default: the workspace's models/].
        #[arg(long, value_name = "DIR")]
        models: Option<PathBuf>,
        /// Folder for the paper's figures of the bundled 3R arm and PUMA 560.
        #[arg(long, value_name = "DIR", default_value = "out/figures")]
        figures: PathBuf,
    },
}

/// `--method`, and the `--ordering` / `--ordering-file` of the graph method.
#[derive(Args, Debug, Clone)]
struct MethodOpts {
    /// Solution method.
    #[arg(long, value_enum, default_value_t = MethodArg::Graph)]
    method: MethodArg,
    #[command(flatten)]
    ordering: OrderingOpts,
}

/// Names of the methods on the command line.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum MethodArg {
    /// Elimination of the dynamics factor graph (fgdyn-dynamics) under --ordering.
    Graph,
    /// RNEA, ABA and articulated-body hybrid dynamics (fgdyn-classic).
    Classic,
}

impl MethodOpts {
    /// The method; a bad ordering name or file is an error naming it.
    fn to_method(&self, robot: &Robot) -> Result<Method, CliError> {
        Ok(match self.method {
            MethodArg::Classic => {
                if self.ordering.is_given() {
                    return Err(CliError::Other(
                        "--ordering and --ordering-file are options of --method graph".into(),
                    ));
                }
                Method::Classic
            }
            MethodArg::Graph => {
                let ordering = self.ordering.resolve()?;
                if let Some(fgdyn_dynamics::Ordering::Custom(names)) = &ordering {
                    problem::check_custom_names(robot, names).map_err(|e| {
                        let file = self.ordering.ordering_file.as_deref().map(shown);
                        CliError::Other(format!(
                            "--ordering-file {}: {e}",
                            file.unwrap_or_default()
                        ))
                    })?;
                }
                Method::Graph(GraphOptions {
                    ordering,
                    derivatives: false,
                })
            }
        })
    }
}

#[derive(Args, Debug)]
struct DynArgs {
    /// URDF or SDFormat file.
    model: PathBuf,
    /// Joint positions: `v1,v2,..` in `info` order, or `name=value,..` for every joint.
    #[arg(long, value_name = "VALUES", allow_hyphen_values = true)]
    q: String,
    /// Joint velocities, like --q.
    #[arg(long, value_name = "VALUES", allow_hyphen_values = true)]
    qd: String,
    /// Joint accelerations, like --q (hybrid: name=value pairs of the joints with known qdd).
    #[arg(long, value_name = "VALUES", allow_hyphen_values = true)]
    qdd: Option<String>,
    /// Joint torques, like --q (hybrid: name=value pairs of the joints with known tau).
    #[arg(long, value_name = "VALUES", allow_hyphen_values = true)]
    tau: Option<String>,
    /// Gravity in the world frame [default: 0,0,-9.81].
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    gravity: Option<String>,
    #[command(flatten)]
    method: MethodOpts,
    /// Print the JSON object of the solve contract instead of a table.
    #[arg(long)]
    json: bool,
}

/// Why a command failed.
#[derive(Debug, thiserror::Error)]
enum CliError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("{0}")]
    Input(#[from] CaseError),
    /// Building or planning a dynamics graph.
    #[error(transparent)]
    Dynamics(#[from] fgdyn_dynamics::DynamicsError),
    /// A contacts file (`--contacts FILE`): the file, the entry and the problem.
    #[error(transparent)]
    Contact(#[from] fgdyn_model::ContactError),
    /// A closed-loop, floating-base or contact solver could not be made or run.
    #[error(transparent)]
    Line(#[from] error::LineError),
    #[error(transparent)]
    Solve(#[from] SolveError),
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{0}")]
    Other(String),
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(CliError::Io { source, .. }) if source.kind() == std::io::ErrorKind::BrokenPipe => {
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("fgdyn: error: {e}");
            ExitCode::from(1)
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode, CliError> {
    let mut stdout = std::io::stdout().lock();
    let opts = &cli.model;
    match cli.command {
        Command::Info { model, json } => {
            let robot = model::load(&model, opts)?;
            let text = if json {
                let mut v = info::info_json(&robot);
                loops_cmd::add_info_json(&robot, &mut v);
                floating_cmd::add_info_json(&robot, &mut v);
                format!("{v:#}\n")
            } else {
                info::info_text(&robot)
                    + &floating_cmd::info_text(&robot)
                    + &loops_cmd::info_text(&robot)
            };
            write_out(&mut stdout, &text)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Inverse(args) => human(Kind::Inverse, &args, opts, &mut stdout),
        Command::Forward(args) => human(Kind::Forward, &args, opts, &mut stdout),
        Command::Hybrid(args) => human(Kind::Hybrid, &args, opts, &mut stdout),
        Command::Solve {
            model,
            cases,
            method,
            gravity,
            plane,
            derivatives,
            contacts,
        } => {
            let robot = model::load(&model, opts)?;
            let contacts = ContactsArg { contacts }.load(&robot)?;
            let gravity = default_gravity(gravity.as_deref())?;
            let mut method = method.to_method(&robot)?;
            if derivatives {
                match &mut method {
                    Method::Graph(o) => o.derivatives = true,
                    Method::Classic => {
                        return Err(CliError::Other(
                            "--derivatives is an option of --method graph".into(),
                        ))
                    }
                }
            }
            let plane = loops_cmd::parse_plane(plane.as_deref())?;
            let mut loops = match robot.loop_joints.is_empty() {
                true => None,
                false => Some(loops_cmd::LoopSolver::new(&robot, &method, gravity, plane)?),
            };
            if robot.floating_base.is_some() && loops.is_some() {
                return Err(CliError::Other(
                    "a floating base with loop-closing joints is not supported yet".into(),
                ));
            }
            let mut floating = match robot.floating_base {
                None => None,
                Some(_) => Some(floating_cmd::FloatingSolver::new(&robot, &method, gravity)?),
            };
            if let Some(f) = &mut floating {
                f.default_contacts = contacts.clone();
            }
            let line_solver: Option<&mut dyn LineSolver> = match (&mut loops, &mut floating) {
                (Some(l), _) => Some(l),
                (None, Some(f)) => Some(f),
                (None, None) => None,
            };
            let input: Box<dyn Read> = match cases.as_deref() {
                None | Some("-") => Box::new(std::io::stdin().lock()),
                Some(path) => {
                    Box::new(std::fs::File::open(path).map_err(|source| CliError::Io {
                        what: format!("{path}: cannot open the cases file"),
                        source,
                    })?)
                }
            };
            let name = cases.unwrap_or_else(|| "-".into());
            let mut solver = Solver::new(&robot, method, gravity);
            let stats = solve_stream(
                (&robot, &contacts),
                &mut solver,
                line_solver,
                input,
                &name,
                &mut stdout,
            )?;
            if stats.failed > 0 {
                eprintln!(
                    "fgdyn: {} of {} cases failed (first at line {})",
                    stats.failed, stats.cases, stats.first_failed_line
                );
                return Ok(ExitCode::from(2));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Plan { target, json } => {
            let text = plan::run(&target, opts, json)?;
            write_out(&mut stdout, &text)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Viz(cmd) => viz_cmd::run(cmd, opts, &mut stdout),
        Command::Explain(args) => explain::run(args, opts, &mut stdout),
        Command::Bench(args) => bench::run(args, opts, &mut stdout),
        Command::Codegen(args) => {
            codegen_cmd::run_codegen(args, opts, &mut stdout)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Search(args) => {
            codegen_cmd::run_search(args, opts, &mut stdout)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Demo { models, figures } => {
            if let Some(file) = &opts.loops {
                return Err(CliError::Other(format!(
                    "--loops {}: demo runs the bundled tree models; --loops applies to commands \
                     that take a MODEL",
                    shown(file)
                )));
            }
            let dir = models.unwrap_or_else(|| {
                PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models"))
            });
            let text = demo::run(&dir, &figures)?;
            write_out(&mut stdout, &text)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn write_out(out: &mut impl Write, text: &str) -> Result<(), CliError> {
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .map_err(|source| CliError::Io {
            what: "cannot write the output".into(),
            source,
        })
}

fn default_gravity(text: Option<&str>) -> Result<Gravity, CliError> {
    match text {
        None => Ok(Gravity::default()),
        Some(t) => Ok(parse_cli_gravity(t)?),
    }
}

/// `inverse`, `forward`, `hybrid`.
fn human(
    kind: Kind,
    args: &DynArgs,
    opts: &ModelOpts,
    out: &mut impl Write,
) -> Result<ExitCode, CliError> {
    let robot = model::load(&args.model, opts)?;
    model::reject_floating(&robot, "with this command")?;
    let gravity = default_gravity(args.gravity.as_deref())?;
    let method = args.method.to_method(&robot)?;
    if !robot.loop_joints.is_empty() {
        // Closed loops: the same case through the closed-loop solve.
        let one_vector = match kind {
            Kind::Inverse if args.tau.is_some() => Some("inverse takes --qdd, not --tau"),
            Kind::Inverse if args.qdd.is_none() => Some("inverse needs --qdd"),
            Kind::Forward if args.qdd.is_some() => Some("forward takes --tau, not --qdd"),
            Kind::Forward if args.tau.is_none() => Some("forward needs --tau"),
            _ => None,
        };
        if let Some(e) = one_vector {
            return Err(CliError::Other(e.into()));
        }
        let loop_args = loops_cmd::HumanArgs {
            kind,
            q: &args.q,
            qd: &args.qd,
            qdd: args.qdd.as_deref(),
            tau: args.tau.as_deref(),
            json: args.json,
        };
        let text = loops_cmd::human(&robot, &method, gravity, &loop_args)
            .map_err(|e| CliError::Other(format!("{}: {e}", args.model.display())))?;
        write_out(out, &text)?;
        return Ok(ExitCode::SUCCESS);
    }
    let n = robot.dof();
    let vector = |flag: &str, text: &Option<String>| -> Result<Partial, CliError> {
        match text {
            None => Ok(vec![None; n]),
            Some(t) => Ok(parse_cli_vector(&robot, flag, t)?),
        }
    };
    let q = parse_cli_vector(&robot, "--q", &args.q)?;
    let qd = parse_cli_vector(&robot, "--qd", &args.qd)?;
    let (qdd, tau) = match kind {
        Kind::Inverse => {
            if args.tau.is_some() {
                return Err(CliError::Other(
                    "inverse takes --qdd, not --tau (use hybrid to mix them)".into(),
                ));
            }
            let Some(_) = args.qdd else {
                return Err(CliError::Other("inverse needs --qdd".into()));
            };
            (vector("--qdd", &args.qdd)?, vec![None; n])
        }
        Kind::Forward => {
            if args.qdd.is_some() {
                return Err(CliError::Other(
                    "forward takes --tau, not --qdd (use hybrid to mix them)".into(),
                ));
            }
            let Some(_) = args.tau else {
                return Err(CliError::Other("forward needs --tau".into()));
            };
            (vec![None; n], vector("--tau", &args.tau)?)
        }
        Kind::Hybrid => (vector("--qdd", &args.qdd)?, vector("--tau", &args.tau)?),
    };
    // In inverse and forward the one given vector must be complete: say so in its own terms.
    let flag = match kind {
        Kind::Inverse => Some(("--qdd", &qdd)),
        Kind::Forward => Some(("--tau", &tau)),
        Kind::Hybrid => None,
    };
    if let Some((flag, v)) = flag {
        if let Some(j) = v.iter().position(Option::is_none) {
            return Err(CliError::Other(format!(
                "{flag}: no value for joint {j} (\"{}\"); give every joint",
                robot.joints[j].name
            )));
        }
    }
    let case = Case::from_parts(&robot, q, qd, qdd, tau, None, Vec::new())?;
    let mut solver = Solver::new(&robot, method, gravity);
    let sol = solver.solve(&case)?;
    let text = if args.json {
        format!("{}\n", output::solution_json(&robot, &case, &sol))
    } else {
        let g = gravity.0;
        format!(
            "{} dynamics of \"{}\" ({}: {}), gravity ({}, {}, {})\n{}",
            case.kind().name(),
            robot.name,
            solver.method().name(),
            solver.method().algorithm(case.kind()),
            g.x,
            g.y,
            g.z,
            output::solution_table(&robot, &case, &sol)
        )
    };
    write_out(out, &text)?;
    Ok(ExitCode::SUCCESS)
}

struct Stats {
    cases: usize,
    failed: usize,
    first_failed_line: usize,
}

/// The `solve` loop: one output line per non-empty input line. Output is flushed whenever the
/// input has no more buffered data, so a program talking to `fgdyn solve` through pipes gets each
/// answer before it sends the next case, while batch files are written in large blocks.
/// A `solve` backend that takes a case line as a whole (closed loops, floating base).
trait LineSolver {
    /// The output object of one case line, or the error message.
    fn solve_line(&mut self, text: &str) -> Result<serde_json::Value, error::LineError>;
}

impl LineSolver for loops_cmd::LoopSolver {
    fn solve_line(&mut self, text: &str) -> Result<serde_json::Value, error::LineError> {
        loops_cmd::LoopSolver::solve_line(self, text)
    }
}

impl LineSolver for floating_cmd::FloatingSolver<'_> {
    fn solve_line(&mut self, text: &str) -> Result<serde_json::Value, error::LineError> {
        floating_cmd::FloatingSolver::solve_line(self, text)
    }
}

fn solve_stream(
    (robot, contacts): (&Robot, &[fgdyn_model::Contact]),
    solver: &mut Solver,
    mut loops: Option<&mut dyn LineSolver>,
    input: Box<dyn Read>,
    input_name: &str,
    out: &mut impl Write,
) -> Result<Stats, CliError> {
    let mut reader = BufReader::with_capacity(1 << 16, input);
    let mut out = std::io::BufWriter::with_capacity(1 << 16, out);
    let write_err = |source| CliError::Io {
        what: "cannot write the output".into(),
        source,
    };
    let mut stats = Stats {
        cases: 0,
        failed: 0,
        first_failed_line: 0,
    };
    let mut buf = Vec::new();
    let mut line_no = 0usize;
    loop {
        if reader.buffer().is_empty() {
            out.flush().map_err(write_err)?;
        }
        buf.clear();
        let n = reader
            .read_until(b'\n', &mut buf)
            .map_err(|source| CliError::Io {
                what: format!("{input_name}: cannot read the cases"),
                source,
            })?;
        if n == 0 {
            break;
        }
        line_no += 1;
        let result = match std::str::from_utf8(&buf) {
            Err(e) => Err(format!("not valid UTF-8 text: {e}")),
            Ok(text) => {
                // A UTF-8 byte-order mark before the first case (editors write one) is not JSON.
                let text = match line_no {
                    1 => text.strip_prefix('\u{feff}').unwrap_or(text),
                    _ => text,
                };
                let text = text.trim();
                if text.is_empty() {
                    continue;
                }
                if let Some(ls) = loops.as_deref_mut() {
                    ls.solve_line(text).map_err(|e| e.to_string())
                } else {
                    parse_json_case(robot, text, contacts)
                        .map_err(|e| e.to_string())
                        .and_then(|case| {
                            solver
                                .solve(&case)
                                .map(|sol| output::solution_json(robot, &case, &sol))
                                .map_err(|e| e.to_string())
                        })
                }
            }
        };
        stats.cases += 1;
        let value = result.unwrap_or_else(|msg| {
            stats.failed += 1;
            if stats.first_failed_line == 0 {
                stats.first_failed_line = line_no;
            }
            output::error_json(&format!("line {line_no}: {msg}"))
        });
        writeln!(out, "{value}").map_err(write_err)?;
    }
    out.flush().map_err(write_err)?;
    Ok(stats)
}

/// A path for messages.
fn shown(p: &Path) -> String {
    p.display().to_string()
}
