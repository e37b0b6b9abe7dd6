//! Loading a model, in one place: SDFormat or URDF by extension, then the global options of
//! every command that takes a MODEL ([`ModelOpts`]: `--floating-base`, `--loops FILE`), passed
//! here as an argument.

use crate::CliError;
use clap::Args;
use fgdyn_model::{ModelError, Robot};
use std::path::{Path, PathBuf};

/// The global options that change the model a command loads.
#[derive(Args, Debug, Clone, Default, PartialEq)]
pub struct ModelOpts {
    /// Loop description (JSON) adding loop-closing joints to MODEL, e.g. a URDF spanning tree
    /// (see CONTRACT.md, "Models with loops"); any command that takes a MODEL.
    #[arg(long, global = true, value_name = "FILE")]
    pub loops: Option<PathBuf>,
    /// Give the model's root link a free-flyer joint `root_joint`, first in every vector
    /// (Pinocchio's conventions, see CONTRACT.md, "Floating base"); any command that takes a MODEL.
    #[arg(long, global = true)]
    pub floating_base: bool,
}

/// Loads a model: SDFormat by extension (`.sdf`, `.world`), otherwise URDF; with
/// `--floating-base` gives it its free-flyer root joint; then, with `--loops FILE`, adds that
/// loop description's loop-closing joints ([`Robot::with_loops_file`]).
pub fn load(path: &Path, opts: &ModelOpts) -> Result<Robot, ModelError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let robot = match ext.as_deref() {
        Some("sdf" | "world") => Robot::from_file(path)?,
        _ => Robot::from_urdf_file(path)?,
    };
    let robot = match opts.floating_base {
        true => robot.with_floating_base(),
        false => robot,
    };
    match &opts.loops {
        None => Ok(robot),
        Some(file) => robot.with_loops_file(file),
    }
}

/// An error for a floating-base robot in a command that does not handle one yet.
pub fn reject_floating(robot: &Robot, command: &str) -> Result<(), CliError> {
    match &robot.floating_base {
        None => Ok(()),
        Some(_) => Err(CliError::Other(format!(
            "floating base: `fgdyn {command}` does not handle one yet (`fgdyn solve`, \
             `bench`, `info`, `plan`, `explain` and the picture commands do)"
        ))),
    }
}

/// Loads a model for the commands that handle kinematic trees only (`explain`, `bench`): a
/// model with loop-closing joints is an error naming them, never a silently opened loop.
pub fn load_tree(path: &Path, opts: &ModelOpts) -> Result<Robot, CliError> {
    let robot = load(path, opts)?;
    reject_floating(&robot, "with this command")?;
    if !robot.loop_joints.is_empty() {
        let names: Vec<&str> = robot.loop_joints.iter().map(|j| j.name.as_str()).collect();
        let with = opts.loops.as_ref().map_or(String::new(), |f| {
            format!(" (with --loops {})", f.display())
        });
        return Err(CliError::Other(format!(
            "{}{with}: the model has loop-closing joints ({}); this command handles kinematic \
             trees only: use `fgdyn info`, `solve`, `inverse`, `forward`, `hybrid`, `graph`, \
             `matrix`, `plan`, `dag`, `tree` or `algorithm` for closed loops",
            path.display(),
            names.join(", ")
        )));
    }
    Ok(robot)
}
