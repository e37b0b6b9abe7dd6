//! One call's inputs read and checked ([`Job`]) and [`run`], which solves them: by the graph
//! (one state on the calling thread, batches on the lane executor with the GIL released, loops
//! state by state) or by the classic algorithms.

use crate::arrays::{self, Arg, Wrenches};
use crate::layout;
use crate::shared::{pooled, pooled_in_process, DerivativeBuffers, OrderingSpec, Shared, Solver};
use crate::SolveError;
use fgdyn_classic as classic;
use fgdyn_dynamics::{
    derivatives_batch_into, solve_batch_joints_into, Derivatives, DynamicsPlan, Input, Known,
};
use fgdyn_spatial::{Vec3, Wrench};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// One call's inputs, read and checked.
pub struct Job {
    pub known: Vec<Known>,
    pub q: Arg,
    pub qd: Arg,
    pub qdd: Option<Arg>,
    pub tau: Option<Arg>,
    pub gravity: Vec3,
    pub ext: Option<Wrenches>,
    /// `None`: one state of shape (n,).
    pub rows: Option<usize>,
}

/// A call's arguments as Python gave them (`qdd`, `tau`: where the call takes them).
pub struct CallArgs<'a, 'py> {
    pub q: &'a Bound<'py, PyAny>,
    pub qd: &'a Bound<'py, PyAny>,
    pub qdd: Option<&'a Bound<'py, PyAny>>,
    pub tau: Option<&'a Bound<'py, PyAny>>,
    pub gravity: Option<&'a Bound<'py, PyAny>>,
    pub external_wrenches: Option<&'a Bound<'py, PyAny>>,
}

impl Job {
    /// Reads and checks the arrays of a call with the known/unknown choice `known`.
    pub fn read(
        robot: &fgdyn_model::Robot,
        known: Vec<Known>,
        args: &CallArgs<'_, '_>,
    ) -> PyResult<Job> {
        let CallArgs {
            q,
            qd,
            qdd,
            tau,
            gravity,
            external_wrenches,
        } = *args;
        let (nq, nv) = (robot.nq(), robot.nv());
        let (q_names, v_names) = (
            layout::column_names(robot, true),
            layout::column_names(robot, false),
        );
        let q = arrays::read(q, "q", nq)?;
        let qd = arrays::read(qd, "qd", nv)?;
        arrays::check_finite(&q, "q", &q_names, None)?;
        arrays::check_finite(&qd, "qd", &v_names, None)?;
        if robot.floating_base.is_some() {
            for k in 0..q.rows.unwrap_or(1) {
                robot.split_q(q.row(k)).map_err(|e| match q.rows {
                    None => PyValueError::new_err(e.to_string()),
                    Some(_) => PyValueError::new_err(format!("state {k}: {e}")),
                })?;
            }
        }
        let qdd_cols = layout::qdd_columns(robot, &known);
        let tau_cols: Vec<bool> = qdd_cols.iter().map(|x| !x).collect();
        let opt = |obj: Option<&Bound<'_, PyAny>>, name: &str, cols: &[bool]| {
            obj.map(|o| {
                let a = arrays::read(o, name, nv)?;
                arrays::check_finite(&a, name, &v_names, Some(cols))?;
                Ok::<Arg, PyErr>(a)
            })
            .transpose()
        };
        let qdd = opt(qdd, "qdd", &qdd_cols)?;
        let tau = opt(tau, "tau", &tau_cols)?;
        let ext = Wrenches::read(external_wrenches, robot)?;
        let mut args: Vec<(&Arg, &str)> = vec![(&q, "q"), (&qd, "qd")];
        if let Some(a) = &qdd {
            args.push((a, "qdd"));
        }
        if let Some(a) = &tau {
            args.push((a, "tau"));
        }
        if let Some(w) = &ext {
            args.extend(w.args());
        }
        let rows = arrays::batch_of(&args)?;
        let gravity = arrays::gravity(gravity)?;
        Ok(Job {
            known,
            q,
            qd,
            qdd,
            tau,
            gravity,
            ext,
            rows,
        })
    }

    /// The solver's input of state `k` (`zeros`: `nv` zeros for an argument the call has not;
    /// `ext`: [`Job::body_wrenches`], `nb` per state).
    fn input<'a>(&'a self, k: usize, zeros: &'a [f64], ext: &'a [Wrench], nb: usize) -> Input<'a> {
        let mut i = Input::new(
            self.q.row(k),
            self.qd.row(k),
            self.qdd.as_ref().map_or(zeros, |a| a.row(k)),
            self.tau.as_ref().map_or(zeros, |a| a.row(k)),
        );
        i.gravity = self.gravity;
        if !ext.is_empty() {
            i.ext = Some(&ext[k * nb..(k + 1) * nb]);
        }
        i
    }

    pub fn states(&self) -> usize {
        self.rows.unwrap_or(1)
    }

    /// Per-body external wrenches of every state (empty without wrenches; with a floating base
    /// `dof() + 1` per state, the base's last).
    fn body_wrenches(&self, robot: &fgdyn_model::Robot) -> Vec<Wrench> {
        let n = robot.dof() + usize::from(robot.floating_base.is_some());
        let Some(ext) = &self.ext else {
            return Vec::new();
        };
        let mut all = vec![Wrench::zeros(); n * self.states()];
        for k in 0..self.states() {
            ext.on_bodies(robot, k, self.q.row(k), &mut all[k * n..(k + 1) * n]);
        }
        all
    }
}

/// Solves a job: `(qdd, tau)` of every state, `n` entries per state. Batches release the GIL.
pub fn run(
    py: Python<'_>,
    shared: &Shared,
    job: &Job,
    method: &str,
    ordering: &OrderingSpec,
) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let robot = &shared.robot;
    let n = robot.nv();
    let nb = robot.dof() + usize::from(robot.floating_base.is_some());
    let b = job.states();
    let zeros = vec![0.0; n];
    let ext = job.body_wrenches(robot);
    let input = |k: usize| job.input(k, &zeros, &ext, nb);
    let (mut qdd, mut tau) = (vec![0.0; n * b], vec![0.0; n * b]);
    let at = |k: usize, e: String| match job.rows {
        None => SolveError::new_err(e),
        Some(_) => SolveError::new_err(format!("state {k}: {e}")),
    };
    match method {
        "graph" => {}
        "classic" => {
            if shared.has_loops() {
                return Err(PyValueError::new_err(format!(
                    "method=\"classic\": robot \"{}\" has loop-closing joints; the recursive \
                     algorithms solve trees only: use method=\"graph\"",
                    robot.name
                )));
            }
            if *ordering != OrderingSpec::Default {
                return Err(PyValueError::new_err(
                    "ordering: only for method=\"graph\" (the classic algorithms have none)",
                ));
            }
            let g = classic::Gravity(job.gravity);
            let hybrid = match robot.floating_base {
                None => classic::hybrid_into,
                Some(_) => classic::hybrid_ff_into,
            };
            let mut work = || {
                pooled(
                    &shared.classic,
                    || classic::Data::new(robot),
                    |data| {
                        for k in 0..b {
                            let i = input(k);
                            let (a, t) =
                                (&mut qdd[k * n..(k + 1) * n], &mut tau[k * n..(k + 1) * n]);
                            a.copy_from_slice(i.qdd);
                            t.copy_from_slice(i.tau);
                            hybrid(robot, data, i.q, i.qd, &job.known, &g, i.ext, a, t)
                                .map_err(|e| at(k, e.to_string()))?;
                        }
                        Ok::<(), PyErr>(())
                    },
                )
            };
            if b > 1 {
                py.detach(work)?
            } else {
                work()?
            };
            return Ok((qdd, tau));
        }
        other => {
            return Err(PyValueError::new_err(format!(
                "method: expected \"graph\" (factor-graph elimination) or \"classic\" (RNEA, \
                 ABA, articulated-body hybrid dynamics), got {other:?}"
            )))
        }
    }
    let solver = shared.solver(&job.known, ordering)?;
    match &*solver {
        Solver::Tree {
            plan,
            single,
            batch,
            ..
        } => {
            if job.rows.is_none() {
                let (a, t) = pooled(
                    single,
                    || (plan.new_workspace(), plan.new_output()),
                    |(ws, out)| {
                        plan.solve_into(ws, &input(0), out)
                            .map(|_| (out.qdd.clone(), out.tau.clone()))
                    },
                )
                .map_err(|e| at(0, e.to_string()))?;
                return Ok((a, t));
            }
            let threads = available_threads();
            py.detach(|| {
                let inputs: Vec<Input> = (0..b).map(input).collect();
                pooled_in_process(
                    batch,
                    || plan.new_batch_workspace(threads),
                    |ws| solve_batch_joints_into(plan, ws, &inputs, &mut qdd, &mut tau),
                )
            })
            .map_err(|(k, e)| at(k, e.to_string()))?;
        }
        Solver::Loop { plan, pool, .. } => {
            let mut work = || {
                pooled(
                    pool,
                    || (plan.new_workspace(), plan.new_output()),
                    |(ws, out)| {
                        for k in 0..b {
                            plan.solve_into(ws, &input(k), out)
                                .map_err(|e| at(k, e.to_string()))?;
                            qdd[k * n..(k + 1) * n].copy_from_slice(&out.qdd);
                            tau[k * n..(k + 1) * n].copy_from_slice(&out.tau);
                        }
                        Ok::<(), PyErr>(())
                    },
                )
            };
            if b > 1 {
                py.detach(work)?
            } else {
                work()?
            }
        }
    }
    Ok((qdd, tau))
}

/// States per thread in one chunk of a derivative batch (four lane groups).
const DERIVATIVE_CHUNK: usize = 32;

/// The threads of a batch: the machine's.
fn available_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |t| t.get())
}

/// The Jacobians of every state of a job, each `nv × nv` row-major (row: a solved value, τ_i
/// where q̈_i is known, q̈_i where τ_i is known; column: an entry of q in the tangent space, of
/// q̇, of the known values): `[∂solved/∂q, ∂solved/∂q̇, ∂solved/∂known]`, `nv²` entries per
/// state. With the GIL released: batches of a tree by `derivatives_batch_into` (threads, and the
/// lanes), one state and loops by `DynamicsPlan::derivatives_into`; `what` names
/// the call in errors. With loop-closing joints the q and q̇ columns are taken along the
/// independent coordinates (the dependent ones following the closures; their columns zero, see
/// docs/derivatives.md), and the problems the derivatives do not cover (e.g. inverse dynamics
/// of a loop with passive joints) are a `SolveError`.
pub fn run_derivatives(
    py: Python<'_>,
    shared: &Shared,
    job: &Job,
    ordering: &OrderingSpec,
    what: &str,
) -> PyResult<[Vec<f64>; 3]> {
    let robot = &shared.robot;
    let (n, b) = (robot.nv(), job.states());
    let nb = robot.dof() + usize::from(robot.floating_base.is_some());
    let zeros = vec![0.0; n];
    let ext = job.body_wrenches(robot);
    let solver = shared.solver(&job.known, ordering)?;
    let mut all = [
        vec![0.0; b * n * n],
        vec![0.0; b * n * n],
        vec![0.0; b * n * n],
    ];
    let make = |plan: &DynamicsPlan| -> DerivativeBuffers {
        (
            plan.new_derivative_workspace(),
            plan.new_output(),
            Derivatives::new(n),
        )
    };
    let err = |k: usize, e: fgdyn_dynamics::DynamicsError| match job.rows {
        None => SolveError::new_err(format!("{what}: {e}")),
        Some(_) => SolveError::new_err(format!("{what}: state {k}: {e}")),
    };
    // State k's Jacobians, row-major, into `all`.
    let put = |all: &mut [Vec<f64>; 3], k: usize, d: &Derivatives| {
        let mats = [&d.d_solved_d_q, &d.d_solved_d_qd, &d.d_solved_d_known];
        for (dst, m) in all.iter_mut().zip(mats) {
            let dst = &mut dst[k * n * n..(k + 1) * n * n];
            for i in 0..n {
                for j in 0..n {
                    dst[i * n + j] = m[(i, j)];
                }
            }
        }
    };
    let run_states = |plan: &DynamicsPlan,
                      (dws, out, d): &mut DerivativeBuffers,
                      all: &mut [Vec<f64>; 3]|
     -> PyResult<()> {
        for k in 0..b {
            plan.derivatives_into(dws, &job.input(k, &zeros, &ext, nb), out, d)
                .map_err(|e| err(k, e))?;
            put(all, k, d);
        }
        Ok(())
    };
    py.detach(|| match &*solver {
        Solver::Tree {
            plan, derivs_batch, ..
        } if job.rows.is_some() => {
            // Batches: threads, and eight states at a time through the lanes, in chunks whose
            // outputs and Jacobians are reused (a batch of Talos' would otherwise write 30 KB
            // per state before the copy into `all`).
            let inputs: Vec<Input> = (0..b).map(|k| job.input(k, &zeros, &ext, nb)).collect();
            let make = || {
                let ws = plan.new_derivative_batch_workspace(available_threads());
                let chunk = DERIVATIVE_CHUNK * ws.threads();
                (
                    ws,
                    vec![plan.new_output(); chunk],
                    vec![plan.new_derivatives(); chunk],
                )
            };
            pooled_in_process(derivs_batch, make, |(ws, outs, ds)| {
                let size = outs.len();
                for (c, ins) in inputs.chunks(size).enumerate() {
                    let (outs, ds) = (&mut outs[..ins.len()], &mut ds[..ins.len()]);
                    let first = c * size;
                    derivatives_batch_into(plan, ws, ins, outs, ds)
                        .map_err(|(k, e)| err(first + k, e))?;
                    for (k, d) in ds.iter().enumerate() {
                        put(&mut all, first + k, d);
                    }
                }
                Ok(())
            })
        }
        Solver::Tree { plan, derivs, .. } => {
            pooled(derivs, || make(plan), |buf| run_states(plan, buf, &mut all))
        }
        // Loop plans keep no derivative buffers: one set per call.
        Solver::Loop { plan, .. } => run_states(plan, &mut make(plan), &mut all),
    })?;
    Ok(all)
}
