//! Rigid contacts from Python: `Robot.forward_contacts` (forward dynamics with contacts, the
//! KKT system: Pinocchio's `constraintDynamics`) and `Robot.inverse_contacts` (inverse dynamics
//! with the minimum-norm contact wrenches), one state, by the graph (contacts as closures to
//! the world, `DynamicsGraph::with_contacts`) or by `fgdyn-classic`'s KKT solves. Contacts are
//! given as the JSON form of `fgdyn solve` (`[{"link": .., "type": "point"|"6d", "frame":
//! "link"|"world"}]`, read by `fgdyn_model::Robot::contacts_from_json`); the wrenches come back
//! as `fgdyn solve` reports them (`Contact::report`).

use crate::arrays;
use crate::layout;
use crate::shared::Shared;
use crate::SolveError;
use fgdyn_classic as classic;
use fgdyn_dynamics::{DynamicsGraph, Input, Known, LoopProblem, Ordering, TreeJoint};
use fgdyn_model::Contact;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Reads `contacts` (a list of dicts, or its JSON text) on the robot.
pub fn read(shared: &Shared, py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<Vec<Contact>> {
    let text: String = match obj.extract::<String>() {
        Ok(s) => s,
        Err(_) => py
            .import("json")?
            .call_method1("dumps", (obj,))?
            .extract()?,
    };
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| PyValueError::new_err(format!("contacts: not JSON: {e}")))?;
    let contacts = (shared.robot)
        .contacts_from_json(&value)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    if contacts.is_empty() {
        return Err(PyValueError::new_err("contacts: give at least one contact"));
    }
    Ok(contacts)
}

/// One state with contacts: `(solved vector, contact wrenches)`. `inverse`: `given` is q̈ (a
/// floating root unactuated, its τ 0), else τ (a floating root's entries the wrench on the
/// base, normally 0).
#[allow(clippy::too_many_arguments)]
pub fn solve(
    shared: &Shared,
    inverse: bool,
    (q, qd, given): (&[f64], &[f64], &[f64]),
    contacts: &[Contact],
    gravity: fgdyn_spatial::Vec3,
    method: &str,
    ordering: Option<&str>,
) -> PyResult<(Vec<f64>, Vec<Vec<f64>>)> {
    let robot = &shared.robot;
    let (nq, nv) = (robot.nq(), robot.nv());
    for (what, v, n) in [
        ("q", q, nq),
        ("qd", qd, nv),
        (if inverse { "qdd" } else { "tau" }, given, nv),
    ] {
        if v.len() != n {
            return Err(PyValueError::new_err(format!(
                "{what}: expected shape ({n},), got ({},)",
                v.len()
            )));
        }
    }
    let known = vec![if inverse { Known::Qdd } else { Known::Tau }; layout::joints(robot)];
    let zeros = vec![0.0; nv];
    let (qdd_in, tau_in) = if inverse {
        (given, &zeros[..])
    } else {
        (&zeros[..], given)
    };
    let err = |e: String| SolveError::new_err(e);
    match method {
        "classic" => {
            let mut data = classic::Data::new(robot);
            let s = classic::hybrid_contacts(
                robot,
                &mut data,
                q,
                qd,
                &known,
                qdd_in,
                tau_in,
                contacts,
                &classic::Gravity(gravity),
                None,
            )
            .map_err(|e| err(e.to_string()))?;
            Ok((if inverse { s.tau } else { s.qdd }, s.wrenches))
        }
        "graph" => {
            let name = ordering
                .unwrap_or(if inverse { "rnea" } else { "aba" })
                .to_string();
            let key = (inverse, contacts.to_vec(), name.clone());
            let plan = shared.contact_plans.get_or_make(key, || {
                let ord: Ordering = name
                    .parse()
                    .map_err(|e| PyValueError::new_err(format!("ordering: {e}")))?;
                let problem = match inverse {
                    true => {
                        LoopProblem::inverse(&vec![true; robot.dof()]).with_root(TreeJoint::Passive)
                    }
                    false => LoopProblem::forward(robot),
                };
                DynamicsGraph::with_contacts(robot, contacts, problem)
                    .and_then(|g| g.plan(&ord))
                    .map_err(|e| err(e.to_string()))
            })?;
            let mut input = Input::new(q, qd, qdd_in, tau_in);
            input.gravity = gravity;
            let out = plan.solve(&input).map_err(|e| err(e.to_string()))?;
            let first = out.loop_wrench.len() - contacts.len();
            let wrenches = (contacts.iter().enumerate())
                .map(|(i, c)| c.report(&out.world_T_loop[first + i], &out.loop_wrench[first + i]))
                .collect();
            Ok((if inverse { out.tau } else { out.qdd }, wrenches))
        }
        other => Err(PyValueError::new_err(format!(
            "method: expected \"graph\" or \"classic\", got {other:?}"
        ))),
    }
}

/// The result as `(array, [wrench arrays])`.
pub fn to_py<'py>(
    py: Python<'py>,
    (x, wrenches): (Vec<f64>, Vec<Vec<f64>>),
) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
    let n = x.len();
    let x = arrays::output(py, x, None, n, None, "out")?;
    let w: Vec<Bound<'py, PyAny>> = (wrenches.into_iter())
        .map(|w| numpy::PyArray1::from_vec(py, w).into_any())
        .collect();
    pyo3::types::PyTuple::new(py, [x, pyo3::types::PyList::new(py, w)?.into_any()])
}
