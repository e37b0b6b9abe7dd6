//! Rigid contacts from Python: `Robot.forward_contacts` (forward dynamics with contacts, the
//! KKT system: Pinocchio's `constraintDynamics`) and `Robot.inverse_contacts` (inverse dynamics
//! with the minimum-norm contact wrenches), one state or a batch (one state at a time per
//! thread, every core, the GIL released), by the graph (contacts as closures to
//! the world, `DynamicsGraph::with_contacts`) or by `fgdyn-classic`'s KKT solves. Contacts are
//! given as the JSON form of `fgdyn solve` (`[{"link": .., "type": "point"|"6d", "frame":
//! "link"|"world"}]`, read by `fgdyn_model::Robot::contacts_from_json`); the wrenches come back
//! as `fgdyn solve` reports them (`Contact::report`).

use crate::arrays;
use crate::layout;
use crate::shared::Shared;
use crate::SolveError;
use fgdyn_classic as classic;
use fgdyn_dynamics::{
    DynamicsGraph, DynamicsPlan, Input, Known, LoopProblem, Ordering, Output, TreeJoint, Workspace,
};
use fgdyn_model::{Contact, ContactKind};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::sync::Arc;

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

/// The size of a contact's reported wrench: a point's force (3), a 6d contact's wrench (6).
fn wrench_len(c: &Contact) -> usize {
    match c.kind {
        ContactKind::Point => 3,
        ContactKind::SixD => 6,
    }
}

/// The solver of one method, shared by the threads of a batch.
enum Method {
    Classic,
    Graph(Arc<DynamicsPlan>),
}

/// One thread's buffers.
enum Buffers {
    Classic(Box<classic::Data>),
    Graph(Box<(Workspace, Output)>),
}

/// The result of a call with contacts: the solved vector of every state (`nv` each) and the
/// wrenches of every state (the contacts' in order, [`wrench_len`] each), `rows` as the input.
pub struct Solved {
    pub x: Vec<f64>,
    pub wrenches: Vec<f64>,
    pub rows: Option<usize>,
    pub lens: Vec<usize>,
}

/// States with contacts (one of shape `(n,)` or a batch `(B, n)`, 1-D arguments shared by
/// every state): the solved vectors and the contact wrenches. `inverse`: `given` is q̈ (a
/// floating root unactuated, its τ 0), else τ (a floating root's entries the wrench on the
/// base, normally 0). A batch runs one state per thread step on every core with the GIL
/// released (the contact plans are not on the lane executor: the graph's closures take the
/// scalar solve).
#[allow(clippy::too_many_arguments)]
pub fn solve(
    py: Python<'_>,
    shared: &Shared,
    inverse: bool,
    (q, qd, given): (&Bound<'_, PyAny>, &Bound<'_, PyAny>, &Bound<'_, PyAny>),
    contacts: &[Contact],
    gravity: fgdyn_spatial::Vec3,
    method: &str,
    ordering: Option<&str>,
) -> PyResult<Solved> {
    let robot = &shared.robot;
    let (nq, nv) = (robot.nq(), robot.nv());
    let given_name = if inverse { "qdd" } else { "tau" };
    let (q, qd, given) = (
        arrays::read(q, "q", nq)?,
        arrays::read(qd, "qd", nv)?,
        arrays::read(given, given_name, nv)?,
    );
    let (q_names, v_names) = (
        layout::column_names(robot, true),
        layout::column_names(robot, false),
    );
    arrays::check_finite(&q, "q", &q_names, None)?;
    arrays::check_finite(&qd, "qd", &v_names, None)?;
    arrays::check_finite(&given, given_name, &v_names, None)?;
    let rows = arrays::batch_of(&[(&q, "q"), (&qd, "qd"), (&given, given_name)])?;
    let b = rows.unwrap_or(1);
    let known = vec![if inverse { Known::Qdd } else { Known::Tau }; layout::joints(robot)];
    let err = |e: String| SolveError::new_err(e);
    let method = match method {
        "classic" => Method::Classic,
        "graph" => {
            let name = ordering
                .unwrap_or(if inverse { "rnea" } else { "aba" })
                .to_string();
            let key = (inverse, contacts.to_vec(), name.clone());
            Method::Graph(shared.contact_plans.get_or_make(key, || {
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
            })?)
        }
        other => {
            return Err(PyValueError::new_err(format!(
                "method: expected \"graph\" or \"classic\", got {other:?}"
            )))
        }
    };
    let lens: Vec<usize> = contacts.iter().map(wrench_len).collect();
    let nw: usize = lens.iter().sum();
    let zeros = vec![0.0; nv];
    // One state into its slices of the results.
    let one = |k: usize, bufs: &mut Buffers, x: &mut [f64], w: &mut [f64]| -> Result<(), String> {
        let (q, qd, given) = (q.row(k), qd.row(k), given.row(k));
        let (qdd_in, tau_in) = if inverse {
            (given, &zeros[..])
        } else {
            (&zeros[..], given)
        };
        let (solved, wrenches): (&[f64], Vec<Vec<f64>>) = match (&method, bufs) {
            (Method::Classic, Buffers::Classic(data)) => {
                let s = classic::hybrid_contacts(
                    robot,
                    data,
                    q,
                    qd,
                    &known,
                    qdd_in,
                    tau_in,
                    contacts,
                    &classic::Gravity(gravity),
                    None,
                )
                .map_err(|e| e.to_string())?;
                x.copy_from_slice(if inverse { &s.tau } else { &s.qdd });
                (x, s.wrenches)
            }
            (Method::Graph(plan), Buffers::Graph(wo)) => {
                let (ws, out) = &mut **wo;
                let mut input = Input::new(q, qd, qdd_in, tau_in);
                input.gravity = gravity;
                plan.solve_into(ws, &input, out)
                    .map_err(|e| e.to_string())?;
                let first = out.loop_wrench.len() - contacts.len();
                let wrenches = (contacts.iter().enumerate())
                    .map(|(i, c)| {
                        c.report(&out.world_T_loop[first + i], &out.loop_wrench[first + i])
                    })
                    .collect();
                x.copy_from_slice(if inverse { &out.tau } else { &out.qdd });
                (x, wrenches)
            }
            _ => return Err("internal: buffers of another method".into()),
        };
        debug_assert_eq!(solved.len(), nv);
        let mut at = 0;
        for wk in wrenches {
            w[at..at + wk.len()].copy_from_slice(&wk);
            at += wk.len();
        }
        Ok(())
    };
    let new_buffers = || match &method {
        Method::Classic => Buffers::Classic(Box::new(classic::Data::new(robot))),
        Method::Graph(plan) => Buffers::Graph(Box::new((plan.new_workspace(), plan.new_output()))),
    };
    let (mut x, mut w) = (vec![0.0; b * nv], vec![0.0; b * nw]);
    let at = |k: usize, e: String| match rows {
        None => err(e),
        Some(_) => err(format!("state {k}: {e}")),
    };
    if b == 1 {
        let mut bufs = new_buffers();
        one(0, &mut bufs, &mut x, &mut w).map_err(|e| at(0, e))?;
    } else {
        let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
        let chunk = b.div_ceil(threads.clamp(1, b));
        // Every state attempted; the error of the lowest failing state reported.
        let work = |c: usize, xs: &mut [f64], ws: &mut [f64]| {
            let mut bufs = new_buffers();
            let mut first = None;
            for (i, (xk, wk)) in xs.chunks_mut(nv).zip(ws.chunks_mut(nw)).enumerate() {
                let k = c * chunk + i;
                if let Err(e) = one(k, &mut bufs, xk, wk) {
                    first.get_or_insert((k, e));
                }
            }
            first
        };
        let work = &work;
        // Every state attempted; the error of the lowest failing state reported.
        let first = py.detach(|| {
            std::thread::scope(|scope| {
                let mut parts = x.chunks_mut(chunk * nv).zip(w.chunks_mut(chunk * nw));
                let own = parts.next();
                let handles: Vec<_> = (parts.enumerate())
                    .map(|(c, (xs, ws))| scope.spawn(move || work(c + 1, xs, ws)))
                    .collect();
                let mut first = own.and_then(|(xs, ws)| work(0, xs, ws));
                for (c, h) in handles.into_iter().enumerate() {
                    // A panic (a bug) is reported at the first state of its chunk.
                    let r = h.join().unwrap_or_else(|_| {
                        Some((
                            (c + 1) * chunk,
                            "internal error: a worker thread panicked".into(),
                        ))
                    });
                    if first.is_none() {
                        first = r;
                    }
                }
                first
            })
        });
        if let Some((k, e)) = first {
            return Err(at(k, e));
        }
    }
    Ok(Solved {
        x,
        wrenches: w,
        rows,
        lens,
    })
}

/// The result as `(array, [wrench arrays])`: one state `(nv,)` and per contact `(3,)` or
/// `(6,)`; a batch `(B, nv)` and per contact `(B, 3)` or `(B, 6)`.
pub fn to_py<'py>(py: Python<'py>, s: Solved) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
    let n = s.x.len() / s.rows.unwrap_or(1).max(1);
    let b = s.rows.unwrap_or(1);
    let nw: usize = s.lens.iter().sum();
    let x = arrays::output(py, s.x, s.rows, n, None, "out")?;
    let mut offset = 0;
    let mut w: Vec<Bound<'py, PyAny>> = Vec::with_capacity(s.lens.len());
    for &len in &s.lens {
        let vals: Vec<f64> = (0..b)
            .flat_map(|k| {
                s.wrenches[k * nw + offset..k * nw + offset + len]
                    .iter()
                    .copied()
            })
            .collect();
        w.push(arrays::output(py, vals, s.rows, len, None, "wrenches")?);
        offset += len;
    }
    pyo3::types::PyTuple::new(py, [x, pyo3::types::PyList::new(py, w)?.into_any()])
}
