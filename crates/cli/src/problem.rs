//! The factor-graph problem options shared by `plan` and the visualisation commands
//! (`--problem`, `--known-qdd`, `--known-tau`, `--ordering`, `--ordering-file`), and the
//! ordering options of `--method graph` ([`OrderingOpts`]).
//!
//! A command flattens [`ProblemArgs`] into its clap arguments and calls
//! [`ProblemArgs::load_with`] (model file in, [`Problem`] with the robot, the known/unknown choice,
//! the ordering and the symbolic [`DynamicsPlan`] out), or the pieces [`ProblemArgs::known`],
//! [`ProblemArgs::ordering`] and [`plan_problem`].

use crate::model::ModelOpts;
use crate::CliError;
use clap::{Args, ValueEnum};
use fgdyn_dynamics::{DynamicsGraph, DynamicsPlan, Known, LoopProblem, Ordering, TreeJoint};
use fgdyn_model::{Contact, Robot};
use std::path::{Path, PathBuf};

/// A bad problem or ordering option, or a problem whose graph cannot be built or planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// A bad option: the message names the option and the value.
    #[error("{0}")]
    Option(String),
    /// Building or planning the problem's dynamics graph.
    #[error(transparent)]
    Graph(#[from] fgdyn_dynamics::DynamicsError),
}

impl From<ProblemError> for CliError {
    fn from(e: ProblemError) -> CliError {
        match e {
            ProblemError::Option(message) => CliError::Other(message),
            ProblemError::Graph(e) => CliError::Dynamics(e),
        }
    }
}

/// `--ordering NAME` / `--ordering-file FILE`.
#[derive(Args, Debug, Clone, Default, PartialEq)]
pub struct OrderingOpts {
    /// Elimination ordering of the factor graph: rnea, crba, aba, natural, colamd, amd, nd, md
    /// [default: rnea for inverse dynamics, aba for forward and hybrid dynamics].
    #[arg(long, value_name = "NAME")]
    pub ordering: Option<String>,
    /// A custom elimination ordering: one variable name per line (`Vdot[2]`, `F[link2]`,
    /// `tau[joint1]`, `qdd[3]`, ...); blank lines and `#` comments are ignored.
    #[arg(long, value_name = "FILE")]
    pub ordering_file: Option<PathBuf>,
}

impl OrderingOpts {
    /// Whether an ordering was given at all.
    pub fn is_given(&self) -> bool {
        self.ordering.is_some() || self.ordering_file.is_some()
    }

    /// The chosen ordering, or `None` for the default of each problem ([`default_ordering`]).
    /// Reads the ordering file; a bad name or file is an error naming it.
    pub fn resolve(&self) -> Result<Option<Ordering>, ProblemError> {
        match (&self.ordering, &self.ordering_file) {
            (None, None) => Ok(None),
            (Some(name), None) => name
                .parse::<Ordering>()
                .map(Some)
                .map_err(|e| ProblemError::Option(format!("--ordering: {e}"))),
            (name, Some(path)) => {
                if let Some(name) = name {
                    if !name.trim().eq_ignore_ascii_case("custom") {
                        return Err(ProblemError::Option(format!(
                            "--ordering {name} and --ordering-file: give one (the file is a custom ordering)"
                        )));
                    }
                }
                Ok(Some(Ordering::Custom(read_ordering_file(path)?)))
            }
        }
    }
}

/// The default ordering of a problem: `rnea` for inverse dynamics (every q̈ known), `aba` for
/// forward and hybrid dynamics.
/// The default ordering of a robot: [`default_ordering`] for a tree, colamd for a mechanism
/// with loops (where the named orderings take the tree variables as for a tree, then the loop
/// variables).
pub fn default_ordering_of(robot: &Robot, known: &[Known]) -> Ordering {
    match robot.loop_joints.is_empty() {
        true => default_ordering(known),
        false => Ordering::Generic(fgdyn_dynamics::OrderingMethod::Colamd),
    }
}

pub fn default_ordering(known: &[Known]) -> Ordering {
    if known.iter().all(|k| *k == Known::Qdd) {
        Ordering::Rnea
    } else {
        Ordering::Aba
    }
}

/// The variable names of an ordering file: one per line, blank lines and `#` comments ignored.
pub fn parse_ordering_list(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty())
        .map(str::to_string)
        .collect()
}

/// Reads an ordering file ([`parse_ordering_list`]); it must name at least one variable.
pub fn read_ordering_file(path: &Path) -> Result<Vec<String>, ProblemError> {
    let shown = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| {
        ProblemError::Option(format!("--ordering-file {shown}: cannot read it: {e}"))
    })?;
    let names = parse_ordering_list(&text);
    if names.is_empty() {
        return Err(ProblemError::Option(format!(
            "--ordering-file {shown}: no variable names (one per line)"
        )));
    }
    Ok(names)
}

/// Checks every name of a custom ordering against the robot: each must be a variable of its
/// inverse or of its forward dynamics graph (`Vdot[..]`, `F[..]`, `qdd[..]`, `tau[..]` with an
/// index, link or joint name). Whether the list fits a particular problem is only known when
/// it is planned.
pub fn check_custom_names(robot: &Robot, names: &[String]) -> Result<(), ProblemError> {
    let n = robot.dof();
    let graph = |k| DynamicsGraph::new(robot, &vec![k; n]).map_err(ProblemError::Graph);
    let (inverse, forward) = (graph(Known::Qdd)?, graph(Known::Tau)?);
    for name in names {
        if let Err(e) = inverse.resolve_var(name) {
            if forward.resolve_var(name).is_err() {
                return Err(ProblemError::Option(format!("custom ordering: {e}")));
            }
        }
    }
    Ok(())
}

/// `--problem`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProblemKind {
    /// Every q̈ known, τ solved.
    Inverse,
    /// Every τ known, q̈ solved.
    Forward,
    /// Some q̈ and some τ known (see --known-qdd / --known-tau).
    Hybrid,
}

/// `--problem`, `--known-qdd`, `--known-tau`: which of q̈, τ is known at each joint (flattened
/// into [`ProblemArgs`] and into `bench`'s arguments).
#[derive(Args, Debug, Clone, Default, PartialEq)]
pub struct KnownArgs {
    /// Which problem [default: hybrid when --known-qdd or --known-tau is given; when none of
    /// the three is given, `bench` times and `explain` explains inverse dynamics, the other
    /// commands ask for one].
    #[arg(long, value_enum)]
    pub problem: Option<ProblemKind>,
    /// Hybrid: the joints with known q̈, comma-separated (the others have known τ)
    /// [default: q̈ known for the first joint, τ for the others, as in the paper's Fig. 8].
    #[arg(long, value_name = "J1,J2,..", conflicts_with = "known_tau")]
    pub known_qdd: Option<String>,
    /// Hybrid: the joints with known τ, comma-separated (the others have known q̈).
    #[arg(long, value_name = "J1,J2,..")]
    pub known_tau: Option<String>,
}

/// The dynamics problem of a factor-graph command (flatten it into the command's arguments).
#[derive(Args, Debug, Clone, PartialEq)]
pub struct ProblemArgs {
    #[command(flatten)]
    pub select: KnownArgs,
    #[command(flatten)]
    pub ordering: OrderingOpts,
}

/// `--contacts FILE` of the picture commands, `plan` and `explain`.
#[derive(Args, Debug, Clone, Default, PartialEq)]
pub struct ContactsArg {
    /// Rigid contacts: a JSON array `[{"link": L, "type": "point"|"6d", "frame":
    /// "link"|"world"}]` (a `solve` case's "contacts", CONTRACT.md); the graph holds them as
    /// closures to the world.
    #[arg(long, value_name = "FILE")]
    pub contacts: Option<PathBuf>,
}

impl ContactsArg {
    /// The contacts of the file on `robot` (none without `--contacts`); an error names the
    /// file and the entry.
    pub fn load(&self, robot: &Robot) -> Result<Vec<Contact>, CliError> {
        let Some(file) = &self.contacts else {
            return Ok(Vec::new());
        };
        let name = file.display().to_string();
        if !robot.loop_joints.is_empty() {
            return Err(CliError::Other(format!(
                "--contacts {name}: contacts on models with loop-closing joints are not supported yet"
            )));
        }
        let text = std::fs::read_to_string(file)
            .map_err(|e| CliError::Other(format!("{name}: cannot read the contacts file: {e}")))?;
        robot
            .contacts_from_str(&text, &name)
            .map_err(CliError::from)
    }
}

/// A resolved [`ProblemArgs`]: what the factor-graph commands draw or print.
#[derive(Clone, Debug)]
pub struct Problem {
    /// The robot.
    pub robot: Robot,
    /// Which of q̈, τ is known at each joint.
    pub known: Vec<Known>,
    /// The elimination ordering (the default one filled in).
    pub ordering: Ordering,
    /// The symbolic elimination of the graph under the ordering (with the `--contacts` held as
    /// closures to the world).
    pub plan: DynamicsPlan,
}

impl ProblemArgs {
    /// Which of q̈, τ is known at each joint of `robot` ([`KnownArgs::known`]).
    pub fn known(&self, robot: &Robot) -> Result<Vec<Known>, ProblemError> {
        self.select.known(robot)
    }
}

impl KnownArgs {
    /// These options, or `--problem default` when none of the three is given (`bench` and
    /// `explain`: inverse dynamics).
    pub fn or_problem(&self, default: ProblemKind) -> KnownArgs {
        match self {
            KnownArgs {
                problem: None,
                known_qdd: None,
                known_tau: None,
            } => KnownArgs {
                problem: Some(default),
                ..KnownArgs::default()
            },
            given => given.clone(),
        }
    }

    /// Which of q̈, τ is known at each joint of `robot` (in info order: a floating base's root
    /// joint first, τ-known in a hybrid problem unless listed).
    pub fn known(&self, robot: &Robot) -> Result<Vec<Known>, ProblemError> {
        let root = usize::from(robot.floating_base.is_some());
        let n = robot.dof() + root;
        let list = match (&self.known_qdd, &self.known_tau) {
            (Some(_), Some(_)) => {
                return Err(ProblemError::Option(
                    "--known-qdd and --known-tau: give one of them".into(),
                ))
            }
            (Some(l), None) => Some(("--known-qdd", l, Known::Qdd, Known::Tau)),
            (None, Some(l)) => Some(("--known-tau", l, Known::Tau, Known::Qdd)),
            (None, None) => None,
        };
        let problem = match (self.problem, &list) {
            (Some(p), _) => p,
            (None, Some(_)) => ProblemKind::Hybrid,
            (None, None) => {
                return Err(ProblemError::Option(
                    "--problem inverse|forward|hybrid is required".into(),
                ))
            }
        };
        match (problem, list) {
            (ProblemKind::Inverse, None) => Ok(vec![Known::Qdd; n]),
            (ProblemKind::Forward, None) => Ok(vec![Known::Tau; n]),
            (ProblemKind::Hybrid, None) => Ok((0..n)
                .map(|j| if j == root { Known::Qdd } else { Known::Tau })
                .collect()),
            (ProblemKind::Hybrid, Some((flag, text, listed, others))) => {
                let mut known = vec![others; n];
                for name in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
                    if robot
                        .floating_base
                        .as_ref()
                        .is_some_and(|f| f.joint_name == name)
                    {
                        known[0] = listed;
                        continue;
                    }
                    let j = root
                        + robot.joint_index(name).map_err(|_| {
                            ProblemError::Option(format!(
                                "{flag}: robot \"{}\" has no joint named \"{name}\" (joints: {})",
                                robot.name,
                                robot.joint_names().join(", ")
                            ))
                        })?;
                    known[j] = listed;
                }
                Ok(known)
            }
            (p, Some((flag, ..))) => Err(ProblemError::Option(format!(
                "{flag} is for --problem hybrid, not {}",
                match p {
                    ProblemKind::Inverse => "inverse",
                    _ => "forward",
                }
            ))),
        }
    }
}

impl ProblemArgs {
    /// The ordering: the given one, or the default of the problem ([`default_ordering_of`]).
    pub fn ordering(&self, robot: &Robot, known: &[Known]) -> Result<Ordering, ProblemError> {
        Ok(self
            .ordering
            .resolve()?
            .unwrap_or_else(|| default_ordering_of(robot, known)))
    }

    /// Robot, known/unknown choice, ordering and plan of a model file, with the rigid
    /// contacts of `contacts` (none without `--contacts`). A floating base
    /// (`--floating-base`) is link 0 of the graph.
    pub fn load_with(
        &self,
        model: &Path,
        opts: &ModelOpts,
        contacts: &ContactsArg,
    ) -> Result<Problem, CliError> {
        let robot = crate::model::load(model, opts)?;
        let contacts = contacts.load(&robot)?;
        let known = self.known(&robot)?;
        let ordering = self.ordering(&robot, &known)?;
        let plan = plan_problem_with(&robot, &known, &contacts, &ordering)?;
        Ok(Problem {
            robot,
            known,
            ordering,
            plan,
        })
    }
}

/// A model and a problem on it, with `--contacts FILE`: the arguments `plan`, the picture
/// commands and `explain` share (flatten it into the command's arguments).
#[derive(Args, Debug)]
pub struct ModelProblem {
    /// URDF or SDFormat file.
    pub model: PathBuf,
    #[command(flatten)]
    pub problem: ProblemArgs,
    #[command(flatten)]
    pub contacts: ContactsArg,
}

impl ModelProblem {
    /// Loads the model and plans the problem ([`ProblemArgs::load_with`]).
    pub fn load(&self, opts: &ModelOpts) -> Result<Problem, CliError> {
        self.problem.load_with(&self.model, opts, &self.contacts)
    }
}

/// Builds the dynamics graph of `robot` with `known` (with its loop-closing joints, if any:
/// the problem of [`loop_problem`]) held by rigid `contacts` ([`graph_with`])
/// and eliminates it symbolically under `ordering`.
pub fn plan_problem_with(
    robot: &Robot,
    known: &[Known],
    contacts: &[Contact],
    ordering: &Ordering,
) -> Result<DynamicsPlan, ProblemError> {
    graph_with(robot, known, contacts)
        .and_then(|g| g.plan(ordering))
        .map_err(ProblemError::Graph)
}

/// [`graph_of`], or with rigid `contacts` the graph of
/// [`contact_graph`] (a q̈-known floating root: inverse dynamics with
/// the minimum-norm contact wrenches).
pub fn graph_with(
    robot: &Robot,
    known: &[Known],
    contacts: &[Contact],
) -> Result<DynamicsGraph, fgdyn_dynamics::DynamicsError> {
    match contacts.is_empty() {
        true => graph_of(robot, known),
        false => contact_graph(robot, known, contacts),
    }
}

/// The one dynamics graph of `robot` for `known`: a tree's, or with the robot's loop-closing
/// joints the problem of [`loop_problem`] (inverse dynamics actuates the
/// joints whose effort limit is not 0).
pub fn graph_of(
    robot: &Robot,
    known: &[Known],
) -> Result<DynamicsGraph, fgdyn_dynamics::DynamicsError> {
    match robot.loop_joints.is_empty() {
        true => DynamicsGraph::new(robot, known),
        false => DynamicsGraph::from_robot(robot, loop_problem(robot, known)),
    }
}

/// The loop problem of the picture and plan commands from their `--problem`/`--known-*`
/// choice (`known` in info order, a floating base's root joint first): inverse dynamics
/// actuates the joints whose effort limit is not 0 (the others are passive; a floating root's
/// q̈ given, its wrench solved); otherwise a joint with q̈ known is actuated and one with τ
/// known is free, the root joint's choice as `DynamicsGraph::new` reads it.
pub fn loop_problem(robot: &Robot, known: &[Known]) -> LoopProblem {
    if known.iter().all(|&k| k == Known::Qdd) {
        return LoopProblem::inverse_from_limits(robot);
    }
    // Loop joints free, τ = 0 (passive).
    let root = usize::from(robot.floating_base.is_some()).min(known.len());
    let mut problem = LoopProblem::from_known(&known[root..]);
    if let Some(&k) = known[..root].first() {
        problem.root = LoopProblem::from_known(&[k]).joints[0];
    }
    problem
}

/// The graph of a case with contacts, `known` per joint in info order (a floating root first):
/// a q̈-known root is unactuated (its τ = 0 given too: inverse dynamics with the minimum-norm
/// wrenches), a τ-known one takes its given τ; q̈-known joints are actuated (τ solved), τ-known
/// ones free.
pub fn contact_graph(
    robot: &Robot,
    known: &[Known],
    contacts: &[Contact],
) -> Result<DynamicsGraph, fgdyn_dynamics::DynamicsError> {
    let root = usize::from(robot.floating_base.is_some());
    let mut problem = LoopProblem::from_known(&known[root..]);
    if root == 1 {
        problem.root = match known[0] {
            Known::Qdd => TreeJoint::Passive,
            Known::Tau => TreeJoint::Free,
        };
    }
    DynamicsGraph::with_contacts(robot, contacts, problem)
}
