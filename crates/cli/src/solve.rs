//! Method dispatch: a [`Case`] in, the complete `(q̈, τ)` out.
//!
//! Every method sees the same [`Case`] (parsed in [`crate::case`]) and the same per-body external
//! wrenches ([`body_wrenches`]); it only has to fill in the unknown half of q̈ and τ.
//!
//! Two methods: the factor graphs of `fgdyn-dynamics` eliminated under an ordering
//! ([`Method::Graph`], the default) and the recursive algorithms of `fgdyn-classic`
//! ([`Method::Classic`]). The graph backend plans once per known/unknown pattern: a batch of
//! any size of one kind of case plans once, a mixed batch once per pattern.
//!
//! **Adding a method**: add a variant to [`Method`] (carrying its options), a matching
//! [`Backend`] variant holding its per-robot state, built in [`Solver::new`], a `solve_*`
//! function below, an error variant in [`SolveError`], and the command-line name in
//! `MethodArg` / `MethodOpts` in `main.rs`. Nothing else changes: parsing, output and the
//! `solve` loop are method-independent.

use crate::case::{Case, Kind};
use crate::problem::default_ordering;
use fgdyn_classic::{self as classic, ClassicError, Gravity};
use fgdyn_dynamics::{self as dynamics, DynamicsError, DynamicsGraph, DynamicsPlan, Ordering};
use fgdyn_elim::ElimError;
use fgdyn_model::{QueryError, Robot};
use fgdyn_spatial::{Pose, Twist, Wrench};
use std::collections::HashMap;

/// How to solve a case.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// The dynamics factor graph of `fgdyn-dynamics`, eliminated under an ordering.
    Graph(GraphOptions),
    /// The classical recursive algorithms of `fgdyn-classic`: RNEA (inverse), ABA (forward),
    /// Featherstone's single-pass hybrid dynamics (mixed).
    Classic,
}

impl Default for Method {
    fn default() -> Method {
        Method::Graph(GraphOptions::default())
    }
}

/// Options of [`Method::Graph`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GraphOptions {
    /// The elimination ordering of every case; `None`: `rnea` for inverse cases, `aba` for
    /// forward and hybrid ones ([`default_ordering`]).
    pub ordering: Option<Ordering>,
    /// Also compute the Jacobians of the solved values (`--derivatives`).
    pub derivatives: bool,
}

impl Method {
    /// The `--method` name.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Graph(_) => "graph",
            Method::Classic => "classic",
        }
    }

    /// The algorithm used for a kind of case, for human output.
    pub fn algorithm(&self, kind: Kind) -> String {
        match (self, kind) {
            (Method::Graph(o), _) => {
                let name = match (&o.ordering, kind) {
                    (Some(o), _) => o.name(),
                    (None, Kind::Inverse) => Ordering::Rnea.name(),
                    (None, _) => Ordering::Aba.name(),
                };
                format!("factor-graph elimination, ordering {name}")
            }
            (Method::Classic, Kind::Inverse) => "RNEA".into(),
            (Method::Classic, Kind::Forward) => "ABA".into(),
            (Method::Classic, Kind::Hybrid) => "articulated-body hybrid dynamics".into(),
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
    /// From the factor graph (planning under the ordering, overflow).
    #[error(transparent)]
    Graph(#[from] DynamicsError),
    /// Contacts: the classical or graph solve's error, or the graph method's refusal.
    #[error("{0}")]
    Contacts(crate::error::LineError),
    /// From the factor graph, with what it means for the dynamics.
    #[error("{source}: {meaning}")]
    GraphExplained {
        /// The graph's error (naming the variables with their joints and links).
        source: DynamicsError,
        /// What it means.
        meaning: &'static str,
    },
}

/// Adds what a numeric elimination failure means for the dynamics (the inputs are finite and
/// inverse dynamics is always solvable, so rank deficiency is a singular inertia of the joints
/// with known τ, and non-finite values are an overflow).
fn graph_error(e: DynamicsError) -> SolveError {
    let meaning = match &e {
        DynamicsError::Elim { source, .. } => match source {
            ElimError::RankDeficient { .. } => Some(
                "the accelerations are undetermined: a joint with known tau moves a subtree \
                 with no inertia along its axis (or the joint-space inertia of the joints with \
                 known tau is otherwise singular)",
            ),
            ElimError::NonFinite { .. } => Some("a result is not finite: the input overflows"),
            _ => None,
        },
        _ => None,
    };
    match meaning {
        Some(meaning) => SolveError::GraphExplained { source: e, meaning },
        None => SolveError::Graph(e),
    }
}

/// The complete solution of a case.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// Every joint's acceleration.
    pub qdd: Vec<f64>,
    /// Every joint's torque.
    pub tau: Vec<f64>,
    /// The Jacobians of the solved values w.r.t. q, q̇ and the known values (`--derivatives`).
    pub derivatives: Option<dynamics::Derivatives>,
    /// With contacts: the contact wrenches, one per contact in the case's order (point: the
    /// force, 6d: `[moment; force]`, in each contact's frame).
    pub contact_wrenches: Option<Vec<Vec<f64>>>,
}

/// Per-robot state of a method, reused across cases.
enum Backend {
    Classic(Box<classic::Data>),
    Graph(GraphBackend),
}

/// Plans with their buffers, one per known/unknown pattern seen so far (a failed plan is kept
/// too, so a batch does not re-plan it for every case).
struct GraphBackend {
    ordering: Option<Ordering>,
    derivatives: bool,
    plans: HashMap<Vec<fgdyn_model::Known>, Result<Box<GraphEntry>, DynamicsError>>,
    /// The plans of cases with contacts.
    contacts: crate::contacts_cmd::GraphContacts,
}

struct GraphEntry {
    plan: DynamicsPlan,
    ws: dynamics::Workspace,
    out: dynamics::Output,
    /// With `--derivatives`: its buffers and result.
    derivatives: Option<(dynamics::DerivativeWorkspace, dynamics::Derivatives)>,
}

/// At most this many patterns are kept (a hybrid batch may have up to 2ⁿ of them).
const MAX_PLANS: usize = 4096;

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
        let backend = match &method {
            Method::Classic => Backend::Classic(Box::new(classic::Data::new(robot))),
            Method::Graph(o) => Backend::Graph(GraphBackend {
                ordering: o.ordering.clone(),
                derivatives: o.derivatives,
                plans: HashMap::new(),
                contacts: Default::default(),
            }),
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
        if let Some(contacts) = &case.contacts {
            let mut derivatives = None;
            let (qdd, tau, wrenches) = match &mut self.backend {
                Backend::Classic(data) => fgdyn_classic::hybrid_contacts(
                    robot,
                    data,
                    &case.q,
                    &case.qd,
                    &case.known,
                    &case.qdd,
                    &case.tau,
                    contacts,
                    &gravity,
                    ext,
                )
                .map(|s| (s.qdd, s.tau, s.wrenches))
                .map_err(Into::into),
                Backend::Graph(g) => g
                    .contacts
                    .solve(
                        robot,
                        g.ordering.as_ref(),
                        &case.known,
                        (&case.q, &case.qd),
                        (&case.qdd, &case.tau),
                        contacts,
                        &gravity,
                        ext,
                        g.derivatives,
                    )
                    .map(|(s, d)| {
                        derivatives = d;
                        s
                    }),
            }
            .map_err(SolveError::Contacts)?;
            return Ok(Solution {
                qdd,
                tau,
                derivatives,
                contact_wrenches: Some(wrenches),
            });
        }
        match &mut self.backend {
            Backend::Classic(data) => solve_classic(robot, data, case, &gravity, ext),
            Backend::Graph(g) => solve_graph(robot, g, case, &gravity, ext),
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
    Ok(Solution {
        qdd,
        tau,
        derivatives: None,
        contact_wrenches: None,
    })
}

fn plan_graph(
    robot: &Robot,
    known: &[fgdyn_model::Known],
    ordering: &Option<Ordering>,
    derivatives: bool,
) -> Result<Box<GraphEntry>, DynamicsError> {
    let ordering = ordering.clone().unwrap_or_else(|| default_ordering(known));
    let plan = DynamicsGraph::new(robot, known)?.plan(&ordering)?;
    Ok(Box::new(GraphEntry {
        ws: plan.new_workspace(),
        out: dynamics::Output::new(robot.dof()),
        derivatives: derivatives.then(|| {
            (
                plan.new_derivative_workspace(),
                dynamics::Derivatives::new(robot.dof()),
            )
        }),
        plan,
    }))
}

fn solve_graph(
    robot: &Robot,
    backend: &mut GraphBackend,
    case: &Case,
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<Solution, SolveError> {
    let known = case.known.clone();
    if !backend.plans.contains_key(&known) && backend.plans.len() >= MAX_PLANS {
        backend.plans.clear();
    }
    let (ordering, derivatives) = (&backend.ordering, backend.derivatives);
    let entry = backend
        .plans
        .entry(known)
        .or_insert_with_key(|known| plan_graph(robot, known, ordering, derivatives));
    let entry = match entry {
        Ok(e) => e,
        Err(e) => return Err(graph_error(e.clone())),
    };
    let input = dynamics::Input {
        q: &case.q,
        qd: &case.qd,
        qdd: &case.qdd,
        tau: &case.tau,
        gravity: gravity.0,
        base_accel: Twist::zeros(),
        ext,
    };
    let derivatives = match &mut entry.derivatives {
        None => {
            entry
                .plan
                .solve_into(&mut entry.ws, &input, &mut entry.out)
                .map_err(graph_error)?;
            None
        }
        Some((dws, d)) => {
            entry
                .plan
                .derivatives_into(dws, &input, &mut entry.out, d)
                .map_err(graph_error)?;
            Some(d.clone())
        }
    };
    Ok(Solution {
        qdd: entry.out.qdd.clone(),
        tau: entry.out.tau.clone(),
        derivatives,
        contact_wrenches: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use fgdyn_classic::Known;

    fn robot() -> Robot {
        Robot::from_urdf_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/rrr.urdf"
        ))
        .unwrap()
    }

    fn case(known: [Known; 3]) -> Case {
        Case {
            q: vec![0.1, -0.2, 0.3],
            qd: vec![0.5, -0.4, 0.3],
            known: known.to_vec(),
            qdd: vec![1.0, -2.0, 0.5],
            tau: vec![0.3, 0.2, 0.1],
            gravity: None,
            ext_wrenches: Vec::new(),
            contacts: None,
        }
    }

    fn num_plans(s: &Solver) -> usize {
        match &s.backend {
            Backend::Graph(g) => g.plans.len(),
            Backend::Classic(_) => 0,
        }
    }

    #[test]
    fn graph_plans_once_per_pattern() {
        use Known::{Qdd, Tau};
        let robot = robot();
        let mut graph = Solver::new(&robot, Method::default(), Gravity::default());
        let mut classic = Solver::new(&robot, Method::Classic, Gravity::default());
        let patterns = [[Qdd; 3], [Tau; 3], [Qdd, Tau, Tau], [Tau, Qdd, Tau]];
        for round in 0..50 {
            for p in patterns {
                let c = case(p);
                let (a, b) = (graph.solve(&c).unwrap(), classic.solve(&c).unwrap());
                for (x, y) in a.qdd.iter().chain(&a.tau).zip(b.qdd.iter().chain(&b.tau)) {
                    assert!((x - y).abs() < 1e-10, "{p:?} round {round}: {x} vs {y}");
                }
            }
            assert_eq!(num_plans(&graph), patterns.len());
        }
    }

    #[test]
    fn failed_plans_are_kept_and_explained() {
        let robot = robot();
        let names = ["tau[3]", "tau[2]", "tau[1]", "F[1]", "F[2]", "F[3]"]
            .iter()
            .chain(&["Vdot[3]", "Vdot[2]", "Vdot[1]"])
            .map(|s| s.to_string())
            .collect();
        let method = Method::Graph(GraphOptions {
            ordering: Some(Ordering::Custom(names)),
            derivatives: false,
        });
        let mut s = Solver::new(&robot, method, Gravity::default());
        assert!(s.solve(&case([Known::Qdd; 3])).is_ok());
        for _ in 0..3 {
            let e = s.solve(&case([Known::Tau; 3])).unwrap_err().to_string();
            assert!(e.contains("tau") && e.contains("known"), "{e}");
        }
        assert_eq!(num_plans(&s), 2);
        assert_eq!(
            Method::default().algorithm(Kind::Hybrid),
            "factor-graph elimination, ordering aba"
        );
    }
}
