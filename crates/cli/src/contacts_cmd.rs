//! Rigid contacts in `fgdyn solve` (CONTRACT.md, "Contacts"): a case's `"contacts"` array, or
//! `--contacts FILE` for every case without its own, fixed base or free-flyer, solved by the
//! graph (contacts as closures to the world, `DynamicsGraph::with_contacts`; one plan per known
//! pattern and contact list) or by `--method classic` (`fgdyn_classic::hybrid_contacts`). The
//! JSON form, its checks and the reported frames are `fgdyn_model::contact`'s.

use crate::error::LineError;
use fgdyn_classic::{Gravity, Known};
use fgdyn_model::{Contact, Robot};
use fgdyn_spatial::Wrench;
use serde_json::{Map, Value};

/// The case field.
pub const FIELD: &str = "contacts";

/// The contacts of one case: its own `"contacts"` (an empty array: none), else `default`
/// (those of `--contacts`). `None` when there are none.
pub fn case_contacts(
    robot: &Robot,
    obj: &Map<String, Value>,
    default: &[Contact],
) -> Result<Option<Vec<Contact>>, fgdyn_model::ContactError> {
    let contacts = match obj.get(FIELD) {
        None | Some(Value::Null) => default.to_vec(),
        Some(v) => robot.contacts_from_json(v)?,
    };
    Ok((!contacts.is_empty()).then_some(contacts))
}

/// The solved `(q̈, τ, contact wrenches)` of a case with contacts.
pub type Solved = (Vec<f64>, Vec<f64>, Vec<Vec<f64>>);

/// The graph method's plans for cases with contacts (made on first use of a known pattern and
/// contact list, then reused).
#[derive(Default)]
pub struct GraphContacts {
    plans: crate::plan_cache::PlanCache<(Vec<Known>, Vec<Contact>)>,
}

impl GraphContacts {
    /// Solves a case with contacts by the graph, with the same meaning as
    /// `fgdyn_classic::hybrid_contacts`:
    /// a q̈-known floating root is unactuated (its τ 0 given too: inverse dynamics with the
    /// minimum-norm wrenches), a τ-known one takes its given τ; joints q̈-known are actuated
    /// (τ solved), τ-known ones free. `ordering`: `None` = `rnea` when every q̈ is given, else
    /// `aba`. With `derivatives`, also the Jacobians (`DynamicsPlan::derivatives_into`: the
    /// solved values' and the contact wrenches' rows, see CONTRACT.md).
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        robot: &Robot,
        ordering: Option<&fgdyn_dynamics::Ordering>,
        known: &[Known],
        state: (&[f64], &[f64]),
        given: (&[f64], &[f64]),
        contacts: &[Contact],
        gravity: &Gravity,
        ext: Option<&[Wrench]>,
        derivatives: bool,
    ) -> Result<(Solved, Option<fgdyn_dynamics::Derivatives>), LineError> {
        let case = (robot, ordering, known, contacts);
        self.run(case, state, given, gravity, ext, derivatives)
    }

    #[allow(clippy::type_complexity)]
    fn run(
        &mut self,
        (robot, ordering, known, contacts): (
            &Robot,
            Option<&fgdyn_dynamics::Ordering>,
            &[Known],
            &[Contact],
        ),
        (q, qd): (&[f64], &[f64]),
        (qdd, tau): (&[f64], &[f64]),
        gravity: &Gravity,
        ext: Option<&[Wrench]>,
        derivatives: bool,
    ) -> Result<(Solved, Option<fgdyn_dynamics::Derivatives>), LineError> {
        let mut input = fgdyn_dynamics::Input::new(q, qd, qdd, tau);
        input.gravity = gravity.0;
        input.ext = ext;
        let make = || {
            let ordering =
                (ordering.cloned()).unwrap_or_else(|| crate::problem::default_ordering(known));
            let plan = crate::problem::contact_graph(robot, known, contacts)
                .and_then(|g| g.plan(&ordering))
                .map_err(LineError::from)?;
            Ok(((known.to_vec(), contacts.to_vec()), plan))
        };
        let nv = robot.nv();
        let s = (self.plans).slot(
            |(k, c)| k == known && c == contacts,
            make,
            derivatives.then_some(nv),
        )?;
        let d = match derivatives {
            false => {
                (s.plan)
                    .solve_into(&mut s.ws, &input, &mut s.out)
                    .map_err(LineError::from)?;
                None
            }
            true => {
                let plan = &s.plan;
                let (dws, d) = s.derivatives.get_or_insert_with(|| {
                    (
                        plan.new_derivative_workspace(),
                        fgdyn_dynamics::Derivatives::new(nv),
                    )
                });
                plan.derivatives_into(dws, &input, &mut s.out, d)
                    .map_err(LineError::from)?;
                Some(d.clone())
            }
        };
        let out = &s.out;
        // The contacts come after the robot's own loop joints.
        let first = out.loop_wrench.len() - contacts.len();
        let wrenches = (contacts.iter().enumerate())
            .map(|(i, c)| c.report(&out.world_T_loop[first + i], &out.loop_wrench[first + i]))
            .collect();
        Ok(((out.qdd.clone(), out.tau.clone(), wrenches), d))
    }
}
