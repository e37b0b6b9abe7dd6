//! Method dispatch: a [`Case`] in, the complete `(q̈, τ)` out.
//!
//! Every method sees the same [`Case`] (parsed in [`crate::case`]) and the same per-body external
//! wrenches ([`body_wrenches`]); it only has to fill in the unknown half of q̈ and τ.
//!
//! **Adding a method** (the factor-graph solver of `fgdyn-dynamics` is next): add a variant to
//! [`Method`] (carrying its options, e.g. the elimination ordering from `--ordering NAME` /
//! `--ordering-file`), a matching [`Backend`] variant holding its per-robot state, built in
//! [`Solver::new`], a `solve_*` function below, an error variant in [`SolveError`], and the
//! command-line name in `MethodArg` / `MethodOpts` in `main.rs`. Nothing else changes: parsing,
//! output and the `solve` loop are method-independent.

use crate::case::{Case, Kind};
use fgdyn_classic::{self as classic, ClassicError, Gravity};
use fgdyn_model::{QueryError, Robot};
use fgdyn_spatial::{Pose, Wrench};

/// How to solve a case.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Method {
    /// The classical recursive algorithms of `fgdyn-classic`: RNEA (inverse), ABA (forward),
    /// Featherstone's single-pass hybrid dynamics (mixed).
    #[default]
    Classic,
    // Graph(GraphOptions) — factor-graph elimination (fgdyn-dynamics), to be added.
}

impl Method {
    /// The `--method` name.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Classic => "classic",
        }
    }

    /// The algorithm used for a kind of case, for human output.
    pub fn algorithm(&self, kind: Kind) -> &'static str {
        match (self, kind) {
            (Method::Classic, Kind::Inverse) => "RNEA",
            (Method::Classic, Kind::Forward) => "ABA",
            (Method::Classic, Kind::Hybrid) => "articulated-body hybrid dynamics",
        }
    }
}

/// A case could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// From the classical algorithms (massless subtree, overflow, bad input).
    #[error(transparent)]
    Classic(#[from] ClassicError),
    /// From the model (unknown link, bad vector).
    #[error(transparent)]
    Query(#[from] QueryError),
}

/// The complete solution of a case.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// Every joint's acceleration.
    pub qdd: Vec<f64>,
    /// Every joint's torque.
    pub tau: Vec<f64>,
}

/// Per-robot state of a method, reused across cases.
enum Backend {
    Classic(Box<classic::Data>),
}

/// Solves cases on one robot with one method; make one and reuse it for a batch.
pub struct Solver<'r> {
    robot: &'r Robot,
    method: Method,
    default_gravity: Gravity,
    backend: Backend,
    world_T_body: Vec<Pose>,
    ext: Vec<Wrench>,
}

impl<'r> Solver<'r> {
    /// A solver; `default_gravity` applies to cases without their own.
    pub fn new(robot: &'r Robot, method: Method, default_gravity: Gravity) -> Solver<'r> {
        let backend = match method {
            Method::Classic => Backend::Classic(Box::new(classic::Data::new(robot))),
        };
        Solver {
            robot,
            method,
            default_gravity,
            backend,
            world_T_body: vec![Pose::identity(); robot.dof()],
            ext: vec![Wrench::zeros(); robot.dof()],
        }
    }

    /// The method.
    pub fn method(&self) -> &Method {
        &self.method
    }

    /// Solves one case.
    pub fn solve(&mut self, case: &Case) -> Result<Solution, SolveError> {
        let robot = self.robot;
        let gravity = case.gravity.unwrap_or(self.default_gravity);
        let has_ext = body_wrenches(robot, case, &mut self.world_T_body, &mut self.ext)?;
        let ext = has_ext.then_some(self.ext.as_slice());
        match &mut self.backend {
            Backend::Classic(data) => solve_classic(robot, data, case, &gravity, ext),
        }
    }
}

/// Sums the case's external wrenches per body into `ext` (each in its body frame, about the body
/// origin: what the classical functions' `ext` slice and any other method expect). Returns
/// `false` when there are none. Wrenches on links fixed to the world have no effect.
pub fn body_wrenches(
    robot: &Robot,
    case: &Case,
    world_T_body: &mut [Pose],
    ext: &mut [Wrench],
) -> Result<bool, SolveError> {
    if case.ext_wrenches.is_empty() {
        return Ok(false);
    }
    robot.check_vector("q", &case.q)?;
    robot.forward_kinematics_into(&case.q, world_T_body);
    ext.fill(Wrench::zeros());
    for w in &case.ext_wrenches {
        if let Some((b, on_body)) =
            robot.external_wrench_on_body(&w.link, w.frame, &w.wrench, world_T_body)?
        {
            ext[b] += on_body;
        }
    }
    Ok(true)
}

fn solve_classic(
    robot: &Robot,
    data: &mut classic::Data,
    case: &Case,
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<Solution, SolveError> {
    let (q, qd) = (&case.q, &case.qd);
    let mut qdd = case.qdd.clone();
    let mut tau = case.tau.clone();
    match case.kind() {
        Kind::Inverse => classic::rnea_into(robot, data, q, qd, &case.qdd, gravity, ext, &mut tau)?,
        Kind::Forward => classic::aba_into(robot, data, q, qd, &case.tau, gravity, ext, &mut qdd)?,
        Kind::Hybrid => classic::hybrid_into(
            robot,
            data,
            q,
            qd,
            &case.known,
            gravity,
            ext,
            &mut qdd,
            &mut tau,
        )?,
    }
    Ok(Solution { qdd, tau })
}
