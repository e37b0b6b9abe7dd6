//! The picture commands: `graph`, `matrix`, `dag`, `tree`, `algorithm` (fgdyn-viz draws, this
//! module writes the files).

use crate::model::ModelOpts;
use crate::problem::ModelProblem;
use crate::CliError;
use clap::{Args, Subcommand, ValueEnum};
use fgdyn_viz::FactorGraphOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The picture commands (flattened into the top-level commands).
#[derive(Subcommand, Debug)]
pub enum VizCommand {
    /// Draw the dynamics factor graph (paper Fig. 3; with --known, Fig. 1's known squares).
    Graph {
        #[command(flatten)]
        out: VizArgs,
        /// Also draw the known quantities (given q̈ or τ, base acceleration V̇₀) as squares.
        #[arg(long)]
        known: bool,
    },
    /// Draw the block-sparse matrix: rows = factors, columns = variables in elimination order
    /// (SVG, or DOT as one table).
    Matrix {
        #[command(flatten)]
        out: VizArgs,
        /// Draw the eliminated system R (the Bayes net) with its fill-in blocks instead.
        #[arg(long)]
        filled: bool,
    },
    /// Draw the Bayes net (DAG) of the elimination, edges coloured by pass (paper Fig. 5d).
    Dag {
        #[command(flatten)]
        out: VizArgs,
        /// Also write the graph after every elimination step into DIR (paper Fig. 5a–c), one
        /// file per step (stepNN_VAR.svg or .dot, by --format).
        #[arg(long, value_name = "DIR")]
        steps: Option<PathBuf>,
    },
    /// Draw the Bayes tree: cliques "frontals : separator", the width in the title.
    Tree {
        #[command(flatten)]
        out: VizArgs,
    },
    /// Print the back-substitution program the ordering implies (paper Algorithm 1 for rnea).
    Algorithm {
        #[command(flatten)]
        target: ModelProblem,
        /// Write the listing to FILE instead of standard output.
        #[arg(short = 'o', long, value_name = "FILE")]
        output: Option<PathBuf>,
    },
}

/// Model, problem, format and output file of a picture command.
#[derive(Args, Debug)]
pub struct VizArgs {
    #[command(flatten)]
    target: ModelProblem,
    /// Picture format.
    #[arg(long, value_enum, default_value_t = Format::Svg)]
    format: Format,
    /// Output file [default: standard output].
    #[arg(short = 'o', long, value_name = "FILE")]
    output: Option<PathBuf>,
}

/// `--format`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// SVG, drawn by fgdyn itself.
    Svg,
    /// Graphviz DOT, positions pinned for neato.
    Dot,
}

impl Format {
    fn ext(self) -> &'static str {
        match self {
            Format::Svg => "svg",
            Format::Dot => "dot",
        }
    }
}

/// Runs a picture command.
pub fn run(
    cmd: VizCommand,
    opts: &ModelOpts,
    stdout: &mut impl Write,
) -> Result<ExitCode, CliError> {
    match cmd {
        VizCommand::Graph { out, known } => {
            if out.target.problem.ordering.is_given() {
                return Err(CliError::Other(
                    "graph: the factor graph has no ordering; --ordering and --ordering-file are for matrix, dag, tree and algorithm".into(),
                ));
            }
            let robot = crate::model::load(&out.target.model, opts)?;
            let contacts = out.target.contacts.load(&robot)?;
            let k = out.target.problem.known(&robot)?;
            // With loops: the loop graph (inverse: actuation from the effort limits).
            let graph = crate::problem::graph_with(&robot, &k, &contacts)
                .map_err(|e| CliError::Other(format!("{}: {e}", out.target.model.display())))?;
            let opts = FactorGraphOptions { show_known: known };
            let text = match out.format {
                Format::Svg => fgdyn_viz::factor_graph_svg(&graph, opts),
                Format::Dot => fgdyn_viz::factor_graph_dot(&graph, opts),
            };
            emit(out.output.as_deref(), &text, stdout)
        }
        VizCommand::Matrix { out, filled } => {
            let p = out.target.load(opts)?;
            let text = match out.format {
                Format::Svg => fgdyn_viz::matrix_svg(&p.plan, filled),
                Format::Dot => fgdyn_viz::matrix_dot(&p.plan, filled),
            };
            emit(out.output.as_deref(), &text, stdout)
        }
        VizCommand::Dag { out, steps } => {
            let p = out.target.load(opts)?;
            if steps.is_some() && p.plan.dynamics_graph().num_loops() > 0 {
                return Err(CliError::Other(format!(
                    "{}: --steps draws the elimination game of kinematic trees only (the \
                     explain report steps through closed loops)",
                    out.target.model.display()
                )));
            }
            if let Some(dir) = &steps {
                std::fs::create_dir_all(dir).map_err(|source| CliError::Io {
                    what: format!("--steps {}: cannot create the folder", dir.display()),
                    source,
                })?;
                let pictures = match out.format {
                    Format::Svg => fgdyn_viz::elimination_steps_svg(&p.plan),
                    Format::Dot => fgdyn_viz::elimination_steps_dot(&p.plan),
                };
                for (name, text) in pictures {
                    let path = dir.join(format!("{name}.{}", out.format.ext()));
                    write_file(&path, &text)?;
                }
            }
            let text = match out.format {
                Format::Svg => fgdyn_viz::dag_svg(&p.plan),
                Format::Dot => fgdyn_viz::dag_dot(&p.plan),
            };
            emit(out.output.as_deref(), &text, stdout)
        }
        VizCommand::Tree { out } => {
            let p = out.target.load(opts)?;
            let text = match out.format {
                Format::Svg => fgdyn_viz::bayes_tree_svg(&p.plan),
                Format::Dot => fgdyn_viz::bayes_tree_dot(&p.plan),
            };
            emit(out.output.as_deref(), &text, stdout)
        }
        VizCommand::Algorithm { target, output } => {
            let p = target.load(opts)?;
            emit(
                output.as_deref(),
                &fgdyn_viz::algorithm_listing(&p.plan),
                stdout,
            )
        }
    }
}

fn write_file(path: &Path, text: &str) -> Result<(), CliError> {
    std::fs::write(path, text).map_err(|source| CliError::Io {
        what: format!("{}: cannot write it", path.display()),
        source,
    })
}

/// Writes `text` to `path`, or to standard output without one.
fn emit(path: Option<&Path>, text: &str, stdout: &mut impl Write) -> Result<ExitCode, CliError> {
    match path {
        Some(p) => write_file(p, text)?,
        None => crate::write_out(stdout, text)?,
    }
    Ok(ExitCode::SUCCESS)
}
