//! `fgdyn explain MODEL [problem options] -o report.html`: one self-contained HTML page (inline
//! SVG, CSS and JavaScript) that explains the elimination of the factor graph under every
//! ordering that applies (fgdyn-viz builds the page, this module writes it).

use crate::model::ModelOpts;
use crate::problem::{
    default_ordering_of, plan_problem_with, ModelProblem, ProblemArgs, ProblemKind,
};
use crate::CliError;
use clap::Args;
use fgdyn_dynamics::DynamicsPlan;
use fgdyn_model::{Contact, Robot};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// The arguments of `fgdyn explain`.
#[derive(Args, Debug)]
pub struct ExplainArgs {
    /// The model and the problem (without --problem, --known-qdd and --known-tau: inverse
    /// dynamics); --ordering / --ordering-file choose the ordering shown first (and add a
    /// custom one to the comparison).
    #[command(flatten)]
    target: ModelProblem,
    /// Output file, e.g. report.html [default: standard output].
    #[arg(short = 'o', long, value_name = "FILE")]
    output: Option<PathBuf>,
}

/// The plans an explain report compares, and the index of the one shown first: the orderings
/// of [`fgdyn_viz::explain_orderings`], plus the given ordering when it is not one of them.
pub fn explain_plans(
    robot: &Robot,
    problem: &ProblemArgs,
    contacts: &[Contact],
) -> Result<(Vec<DynamicsPlan>, usize), CliError> {
    let known = problem
        .select
        .or_problem(ProblemKind::Inverse)
        .known(robot)?;
    let given = problem.ordering.resolve()?;
    let first = given
        .clone()
        .unwrap_or_else(|| default_ordering_of(robot, &known));
    let mut orderings = fgdyn_viz::explain_orderings(&known);
    let selected = match orderings.iter().position(|o| *o == first) {
        Some(k) => k,
        None => {
            orderings.insert(0, first);
            0
        }
    };
    let plans = orderings
        .iter()
        .map(|o| plan_problem_with(robot, &known, contacts, o).map_err(CliError::from))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((plans, selected))
}

/// Runs `fgdyn explain`.
pub fn run(
    args: ExplainArgs,
    opts: &ModelOpts,
    stdout: &mut impl Write,
) -> Result<ExitCode, CliError> {
    let t = &args.target;
    let robot = crate::model::load(&t.model, opts)?;
    let contacts = t.contacts.load(&robot)?;
    let (plans, selected) = explain_plans(&robot, &t.problem, &contacts)?;
    let html = fgdyn_viz::explain_html(&plans, selected);
    match &args.output {
        Some(path) => std::fs::write(path, html).map_err(|source| CliError::Io {
            what: format!("{}: cannot write it", path.display()),
            source,
        })?,
        None => crate::write_out(stdout, &html)?,
    }
    Ok(ExitCode::SUCCESS)
}
