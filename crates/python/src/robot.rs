//! `fgdyn.Robot`: a loaded model, its cached plans and buffers, and the inverse, forward and
//! hybrid dynamics calls (one state on the calling thread; batches through the lane executor,
//! `fgdyn_dynamics::solve_batch_joints_into`, on every core with the GIL released).

use crate::arrays::{self, Arg, Wrenches};
use crate::layout;
use crate::{ModelError, SolveError};
use fgdyn_classic as classic;
use fgdyn_dynamics::{
    solve_batch_joints_into, BatchWorkspace, DynamicsGraph, DynamicsPlan, Input, Known,
    LoopProblem, Ordering, OrderingMethod, Output, Workspace,
};
use fgdyn_spatial::{Vec3, Wrench};
use numpy::{AllowTypeChange, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyString, PyTuple};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// The text a robot was read from (what a pickle carries, so workers need no files).
#[derive(Clone)]
pub struct Source {
    pub text: String,
    pub file: String,
    /// The loop description (text, file name), if `loops=` was given.
    pub loops: Option<(String, String)>,
    /// `floating_base=True`: a free-flyer root joint.
    pub floating_base: bool,
}

/// How the elimination is ordered: the problem's default, a name, or a custom variable list.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum OrderingSpec {
    Default,
    Named(String),
    Custom(Vec<String>),
}

impl OrderingSpec {
    /// `None`, a name (`"rnea"`, `"aba"`, `"colamd"`, ...) or a list of variable names.
    pub fn read(obj: Option<&Bound<'_, PyAny>>) -> PyResult<OrderingSpec> {
        let Some(obj) = obj.filter(|o| !o.is_none()) else {
            return Ok(OrderingSpec::Default);
        };
        if let Ok(s) = obj.cast::<PyString>() {
            return Ok(OrderingSpec::Named(
                s.extract::<String>()?.trim().to_string(),
            ));
        }
        let names: Vec<String> = obj.extract().map_err(|_| {
            PyTypeError::new_err(
                "ordering: expected None, a name (rnea, crba, aba, natural, colamd, amd, nd, md) \
                 or a list of variable names (\"Vdot[2]\", \"F[link2]\", \"tau[joint1]\", ...)",
            )
        })?;
        Ok(OrderingSpec::Custom(names))
    }

    /// Back to Python (for pickling).
    pub fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(match self {
            OrderingSpec::Default => py.None().into_bound(py),
            OrderingSpec::Named(s) => PyString::new(py, s).into_any(),
            OrderingSpec::Custom(v) => PyList::new(py, v)?.into_any(),
        })
    }
}

/// A symbolic plan with pools of its buffers (each call takes one and gives it back, so
/// threads sharing a robot never share buffers).
pub enum Solver {
    Tree {
        plan: DynamicsPlan,
        single: Mutex<Vec<(Workspace, Output)>>,
        /// Batch workspaces with the id of the process that made them (their worker threads
        /// live in that process only).
        batch: Mutex<Vec<(u32, BatchWorkspace)>>,
    },
    Loop {
        plan: DynamicsPlan,
        pool: Mutex<Vec<(Workspace, Output)>>,
    },
}

/// At most this many plans are cached per robot (hybrid masks may be up to 2ⁿ).
const MAX_PLANS: usize = 256;

/// The plans of a robot, by known/unknown choice and ordering.
type Plans = HashMap<(Vec<Known>, OrderingSpec), Arc<Solver>>;

/// What a `Robot` holds: the model, its source, cached plans and classic buffers.
pub struct Shared {
    pub robot: fgdyn_model::Robot,
    pub source: Source,
    plans: Mutex<Plans>,
    classic: Mutex<Vec<classic::Data>>,
    /// Plans of the calls with contacts.
    contact_plans: crate::contacts::ContactPlans,
}

/// Takes a buffer from a pool (or makes one), runs `f`, puts it back.
fn pooled<B, R>(pool: &Mutex<Vec<B>>, make: impl FnOnce() -> B, f: impl FnOnce(&mut B) -> R) -> R {
    let taken = pool.lock().unwrap_or_else(|e| e.into_inner()).pop();
    let mut b = taken.unwrap_or_else(make);
    let r = f(&mut b);
    pool.lock().unwrap_or_else(|e| e.into_inner()).push(b);
    r
}

fn value_err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

impl Shared {
    fn load(source: Source) -> PyResult<Shared> {
        let model_err = |e: fgdyn_model::ModelError| ModelError::new_err(e.to_string());
        // As `fgdyn_model::Robot::from_file`: by extension, otherwise by the root element.
        let lower = source.file.to_ascii_lowercase();
        let robot = if lower.ends_with(".urdf") {
            fgdyn_model::Robot::from_urdf_str(&source.text, &source.file)
        } else if lower.ends_with(".sdf") || lower.ends_with(".world") {
            fgdyn_model::Robot::from_sdf_str(&source.text, &source.file)
        } else {
            fgdyn_model::Robot::from_str_any(&source.text, &source.file)
        };
        let mut robot = robot.map_err(model_err)?;
        if let Some((text, file)) = &source.loops {
            robot = robot.with_loops_str(text, file).map_err(model_err)?;
        }
        if source.floating_base {
            robot = robot.with_floating_base();
        }
        Ok(Shared {
            robot,
            source,
            plans: Mutex::new(HashMap::new()),
            classic: Mutex::new(Vec::new()),
            contact_plans: Mutex::new(Vec::new()),
        })
    }

    fn has_loops(&self) -> bool {
        !self.robot.loop_joints.is_empty()
    }

    /// The cached plan of `known` under `ordering` (planned on first use).
    pub fn solver(&self, known: &[Known], ordering: &OrderingSpec) -> PyResult<Arc<Solver>> {
        let key = (known.to_vec(), ordering.clone());
        if let Some(s) = self
            .plans
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(&key)
        {
            return Ok(s.clone());
        }
        let solver = Arc::new(self.make_solver(known, ordering)?);
        let mut plans = self.plans.lock().unwrap_or_else(|e| e.into_inner());
        if plans.len() >= MAX_PLANS {
            plans.clear();
        }
        plans.insert(key, solver.clone());
        Ok(solver)
    }

    fn make_solver(&self, known: &[Known], ordering: &OrderingSpec) -> PyResult<Solver> {
        let robot = &self.robot;
        if self.has_loops() {
            let method = match ordering {
                OrderingSpec::Default => OrderingMethod::Colamd,
                OrderingSpec::Custom(v) => OrderingMethod::Custom(v.clone()),
                OrderingSpec::Named(name) => match name.parse::<Ordering>().map_err(value_err)? {
                    Ordering::Generic(m) => m,
                    other => {
                        return Err(PyValueError::new_err(format!(
                            "ordering: robot \"{}\" has loop-closing joints: ordering {} is \
                             for trees; use a generic one (natural, colamd, amd, nd, md) or a \
                             custom list",
                            robot.name,
                            other.name()
                        )))
                    }
                },
            };
            let problem = loop_problem(robot, known);
            let plan = DynamicsGraph::from_robot(robot, problem)
                .and_then(|g| g.plan(&method))
                .map_err(value_err)?;
            return Ok(Solver::Loop {
                plan,
                pool: Mutex::new(Vec::new()),
            });
        }
        let ordering = match ordering {
            OrderingSpec::Default if known.iter().all(|k| *k == Known::Qdd) => Ordering::Rnea,
            OrderingSpec::Default => Ordering::Aba,
            OrderingSpec::Named(name) => name
                .parse::<Ordering>()
                .map_err(|e| PyValueError::new_err(format!("ordering: {e}")))?,
            OrderingSpec::Custom(v) => Ordering::Custom(v.clone()),
        };
        let plan = DynamicsGraph::new(robot, known)
            .and_then(|g| g.plan(&ordering))
            .map_err(value_err)?;
        Ok(Solver::Tree {
            plan,
            single: Mutex::new(Vec::new()),
            batch: Mutex::new(Vec::new()),
        })
    }
}

/// The loop problem of a known/unknown choice: inverse dynamics actuates the joints whose
/// effort limit is not 0 (the others are passive, τ = 0); otherwise q̈ known = actuated, τ
/// known = free (as `fgdyn plan` and the picture commands).
pub fn loop_problem(robot: &fgdyn_model::Robot, known: &[Known]) -> LoopProblem {
    if known.iter().all(|&k| k == Known::Qdd) {
        return LoopProblem::inverse_from_limits(robot);
    }
    // Loop joints free, τ = 0 (passive).
    LoopProblem::from_known(known)
}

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

impl Job {
    #[allow(clippy::too_many_arguments)]
    pub fn read(
        robot: &fgdyn_model::Robot,
        known: Vec<Known>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
        qdd: Option<&Bound<'_, PyAny>>,
        tau: Option<&Bound<'_, PyAny>>,
        gravity: Option<&Bound<'_, PyAny>>,
        external_wrenches: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Job> {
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

    fn states(&self) -> usize {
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
    let input = |k: usize| {
        let mut i = Input::new(
            job.q.row(k),
            job.qd.row(k),
            job.qdd.as_ref().map_or(&zeros[..], |a| a.row(k)),
            job.tau.as_ref().map_or(&zeros[..], |a| a.row(k)),
        );
        i.gravity = job.gravity;
        if !ext.is_empty() {
            i.ext = Some(&ext[k * nb..(k + 1) * nb]);
        }
        i
    };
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
            let ck: Vec<classic::Known> = job
                .known
                .iter()
                .map(|k| match k {
                    Known::Qdd => classic::Known::Qdd,
                    Known::Tau => classic::Known::Tau,
                })
                .collect();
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
                            hybrid(robot, data, i.q, i.qd, &ck, &g, i.ext, a, t)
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
            let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
            py.detach(|| {
                let inputs: Vec<Input> = (0..b).map(input).collect();
                let pid = std::process::id();
                pooled(
                    batch,
                    || (pid, plan.new_batch_workspace(threads)),
                    |(made_by, ws)| {
                        if *made_by != pid {
                            // A fork (multiprocessing's default on Linux) copied the workspace
                            // but not its worker threads: waiting for them would hang, joining
                            // them on drop too. Leak the copy, make a new one.
                            std::mem::forget(std::mem::replace(
                                ws,
                                plan.new_batch_workspace(threads),
                            ));
                            *made_by = pid;
                        }
                        solve_batch_joints_into(plan, ws, &inputs, &mut qdd, &mut tau)
                    },
                )
            })
            .map_err(|(k, e)| at(k, e.to_string()))?;
        }
        Solver::Loop { plan, pool } => {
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

/// A robot model (URDF or SDFormat) and its dynamics.
///
/// Load one with `Robot.from_file(path)`. Every vector is in the order of `joint_names`
/// (Pinocchio's depth-first order). Arrays are float64 of shape `(n,)` for one state or
/// `(B, n)` for a batch of `B` states (1-D arguments apply to every state of a batch); results
/// have the same shape. A `Robot` is immutable, picklable and safe to share between threads
/// (plans and buffers are cached inside it).
#[pyclass(frozen, module = "fgdyn")]
pub struct Robot {
    pub shared: Arc<Shared>,
}

impl Robot {
    /// Which joints have known q̈ from a mask (`None`: `default`).
    fn mask(&self, obj: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Option<Vec<Known>>> {
        let Some(obj) = obj.filter(|o| !o.is_none()) else {
            return Ok(None);
        };
        let robot = &self.shared.robot;
        let n = robot.nv();
        let arr: PyArrayLikeDyn<'_, bool, AllowTypeChange> = obj.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "{name}: expected a boolean mask of shape ({n},) (True: q̈ known), got {}",
                arrays::type_name(obj)
            ))
        })?;
        if arr.shape() != [n] {
            return Err(PyValueError::new_err(format!(
                "{name}: expected shape ({n},) (one flag per joint), got {:?}",
                arr.shape()
            )));
        }
        let mask: Vec<bool> = arr.as_array().iter().copied().collect();
        layout::known_of_mask(robot, &mask, name).map(Some)
    }

    /// The known/unknown choice of a problem name and mask.
    pub fn known_of(
        &self,
        problem: &str,
        known_qdd: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<Known>> {
        let robot = &self.shared.robot;
        let (n, root) = (layout::joints(robot), layout::joints(robot) - robot.dof());
        let mask = self.mask(known_qdd, "known_qdd")?;
        match (problem, mask) {
            ("inverse", None) => Ok(vec![Known::Qdd; n]),
            ("forward", None) => Ok(vec![Known::Tau; n]),
            // q̈ known at the first 1-DoF joint (a floating root τ-known).
            ("hybrid", None) => Ok((0..n)
                .map(|j| if j == root { Known::Qdd } else { Known::Tau })
                .collect()),
            ("hybrid", Some(m)) => Ok(m),
            ("inverse" | "forward", Some(_)) => Err(PyValueError::new_err(format!(
                "known_qdd is for problem=\"hybrid\", not {problem:?}"
            ))),
            _ => Err(PyValueError::new_err(format!(
                "problem: expected \"inverse\", \"forward\" or \"hybrid\", got {problem:?}"
            ))),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn with_contacts<'py>(
        &self,
        py: Python<'py>,
        inverse: bool,
        (q, qd, given): (Vec<f64>, Vec<f64>, Vec<f64>),
        contacts: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
        method: &str,
        ordering: Option<String>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let shared = &self.shared;
        let contacts = crate::contacts::read(shared, py, contacts)?;
        let gravity = arrays::gravity(gravity)?;
        let plans = &shared.contact_plans;
        let result = crate::contacts::solve(
            shared,
            plans,
            inverse,
            (&q, &qd, &given),
            &contacts,
            gravity,
            method,
            ordering.as_deref(),
        )?;
        crate::contacts::to_py(py, result)
    }

    fn solve<'py>(
        &self,
        py: Python<'py>,
        job: Job,
        method: &str,
        ordering: &Bound<'py, PyAny>,
    ) -> PyResult<(Vec<f64>, Vec<f64>, Option<usize>)> {
        let ordering = OrderingSpec::read(Some(ordering))?;
        let (a, t) = run(py, &self.shared, &job, method, &ordering)?;
        Ok((a, t, job.rows))
    }
}

#[pymethods]
impl Robot {
    /// Loads a URDF or SDFormat file (by extension: `.urdf`; `.sdf`, `.world`; otherwise by
    /// the root element).
    ///
    /// `loops`: a loop description (JSON) adding loop-closing joints, e.g. to a URDF spanning
    /// tree. SDFormat files with a link of two parents have their loops already.
    /// `floating_base=True` gives the root link a free-flyer joint `root_joint`, first in every
    /// vector, with Pinocchio's conventions: `q = [x, y, z, qx, qy, qz, qw, joints..]` (`nq`
    /// entries), `qd`, `qdd` = the base twist `[v; ω]` in the base frame and its derivative,
    /// `tau` = the wrench `[f; m]` on the base (0 for a free body), then the joints (`nv`).
    /// Bad files raise `fgdyn.ModelError` naming the file, the element and the problem.
    #[staticmethod]
    #[pyo3(signature = (path, floating_base = false, loops = None))]
    fn from_file(
        path: std::path::PathBuf,
        floating_base: bool,
        loops: Option<std::path::PathBuf>,
    ) -> PyResult<Robot> {
        let read = |p: &std::path::Path| {
            std::fs::read_to_string(p)
                .map(|t| (t, p.display().to_string()))
                .map_err(|e| {
                    ModelError::new_err(format!("{}: cannot read the file: {e}", p.display()))
                })
        };
        let (text, file) = read(&path)?;
        let loops = loops.as_deref().map(read).transpose()?;
        Ok(Robot {
            shared: Arc::new(Shared::load(Source {
                text,
                file,
                loops,
                floating_base,
            })?),
        })
    }

    /// The robot's name.
    #[getter]
    fn name(&self) -> String {
        self.shared.robot.name.clone()
    }

    /// The joint names: the order of every vector (a floating base's `root_joint` first).
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        layout::names(&self.shared.robot)
    }

    /// Loop-closing joints (models with closed loops; their q, q̇ follow from the tree).
    #[getter]
    fn loop_joint_names(&self) -> Vec<String> {
        (self.shared.robot.loop_joints.iter())
            .map(|j| j.name.clone())
            .collect()
    }

    /// Size of q (the number of joints; 7 more with a floating base).
    #[getter]
    fn nq(&self) -> usize {
        self.shared.robot.nq()
    }

    /// Size of q̇, q̈ and τ (6 more than the joints with a floating base).
    #[getter]
    fn nv(&self) -> usize {
        self.shared.robot.nv()
    }

    /// The model as a dict, the same as `fgdyn info --json`: joints, bodies, links, masses,
    /// fixed joints (and loop joints with the mobility).
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let robot = &self.shared.robot;
        let mut v = fgdyn_model::info::info_json(robot);
        if !robot.loop_joints.is_empty() {
            let mobility = DynamicsGraph::from_robot(robot, LoopProblem::forward(robot))
                .map(|g| serde_json::json!(g.mobility()))
                .unwrap_or(serde_json::Value::Null);
            if let serde_json::Value::Object(m) = &mut v {
                m.insert(
                    "loop_joints".into(),
                    fgdyn_model::info::loop_joints_json(robot),
                );
                m.insert("mobility".into(), mobility);
            }
        }
        py.import("json")?.call_method1("loads", (v.to_string(),))
    }

    /// Inverse dynamics: τ from q, q̇, q̈ (same shape as q).
    ///
    /// `gravity`: 3 numbers in the world frame (default (0, 0, -9.81)).
    /// `external_wrenches`: `{link: [fx, fy, fz, mx, my, mz]}` (force first, about the link
    /// origin in link axes; `(wrench, "world")` for world axes about the world origin); each of
    /// shape (6,) or (B, 6). `method`: "graph" (factor-graph elimination) or "classic"
    /// (RNEA). `ordering`: the elimination ordering (default "rnea"; any of crba, aba,
    /// natural, colamd, amd, nd, md, or a list of variable names). `out`: an array to write
    /// τ into.
    #[pyo3(signature = (q, qd, qdd, *, gravity = None, external_wrenches = None, method = "graph", ordering = None, out = None))]
    #[allow(clippy::too_many_arguments)]
    fn inverse<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
        external_wrenches: Option<&Bound<'py, PyAny>>,
        method: &str,
        ordering: Option<&Bound<'py, PyAny>>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let robot = &self.shared.robot;
        let known = vec![Known::Qdd; layout::joints(robot)];
        let job = Job::read(
            robot,
            known,
            q,
            qd,
            Some(qdd),
            None,
            gravity,
            external_wrenches,
        )?;
        let none = py.None().into_bound(py);
        let (_, tau, rows) = self.solve(py, job, method, ordering.unwrap_or(&none))?;
        arrays::output(py, tau, rows, robot.nv(), out, "out")
    }

    /// Forward dynamics: q̈ from q, q̇, τ (same shape as q). Options as `inverse` (default
    /// ordering "aba"; method "classic" is ABA).
    #[pyo3(signature = (q, qd, tau, *, gravity = None, external_wrenches = None, method = "graph", ordering = None, out = None))]
    #[allow(clippy::too_many_arguments)]
    fn forward<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
        external_wrenches: Option<&Bound<'py, PyAny>>,
        method: &str,
        ordering: Option<&Bound<'py, PyAny>>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let robot = &self.shared.robot;
        let known = vec![Known::Tau; layout::joints(robot)];
        let job = Job::read(
            robot,
            known,
            q,
            qd,
            None,
            Some(tau),
            gravity,
            external_wrenches,
        )?;
        let none = py.None().into_bound(py);
        let (qdd, _, rows) = self.solve(py, job, method, ordering.unwrap_or(&none))?;
        arrays::output(py, qdd, rows, robot.nv(), out, "out")
    }

    /// Hybrid dynamics: where `qdd_known[j]` is True, q̈_j is given (from `qdd`) and τ_j
    /// solved; elsewhere τ_j is given (from `tau`) and q̈_j solved. Returns the complete
    /// `(qdd, tau)` (entries that are not read may be anything, NaN included). Options as
    /// `inverse` (default ordering "aba"; method "classic" is the articulated-body hybrid
    /// algorithm); `out` is a pair of arrays.
    #[pyo3(signature = (q, qd, qdd, tau, qdd_known, *, gravity = None, external_wrenches = None, method = "graph", ordering = None, out = None))]
    #[allow(clippy::too_many_arguments)]
    fn hybrid<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        qdd_known: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
        external_wrenches: Option<&Bound<'py, PyAny>>,
        method: &str,
        ordering: Option<&Bound<'py, PyAny>>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let robot = &self.shared.robot;
        let known = self
            .mask(Some(qdd_known), "qdd_known")?
            .ok_or_else(|| PyValueError::new_err("qdd_known: a boolean mask is required"))?;
        let job = Job::read(
            robot,
            known,
            q,
            qd,
            Some(qdd),
            Some(tau),
            gravity,
            external_wrenches,
        )?;
        let (out_a, out_t) = match out.filter(|o| !o.is_none()) {
            None => (None, None),
            Some(o) => {
                let pair: (Bound<'py, PyAny>, Bound<'py, PyAny>) = o.extract().map_err(|_| {
                    PyTypeError::new_err("out: expected a pair (qdd_out, tau_out) of arrays")
                })?;
                (Some(pair.0), Some(pair.1))
            }
        };
        let none = py.None().into_bound(py);
        let (a, t, rows) = self.solve(py, job, method, ordering.unwrap_or(&none))?;
        let n = robot.nv();
        let a = arrays::output(py, a, rows, n, out_a.as_ref(), "out[0]")?;
        let t = arrays::output(py, t, rows, n, out_t.as_ref(), "out[1]")?;
        PyTuple::new(py, [a, t])
    }

    /// Forward dynamics with rigid contacts (the KKT system; Pinocchio's `constraintDynamics`):
    /// `(qdd, wrenches)` from q, q̇, τ (one state; a floating root's τ is the wrench on the
    /// base, normally 0). `contacts`: a list `[{"link": "FL_FOOT", "type": "point"}, ..]` (or its
    /// JSON text), as a `fgdyn solve` case's `"contacts"` (`"type"`: `"point"` holds the link
    /// origin, `"6d"` the link frame; `"frame"`: `"link"` (default) or `"world"`). `wrenches`:
    /// one array per contact, what the ground applies: a point's force (3), a 6d contact's
    /// `[mx, my, mz, fx, fy, fz]` (6), in its frame. `method`: "graph" (contacts as closures of
    /// the factor graph, `ordering` default "aba") or "classic" (dense KKT).
    #[pyo3(signature = (q, qd, tau, contacts, *, gravity = None, method = "graph", ordering = None))]
    #[allow(clippy::too_many_arguments)]
    fn forward_contacts<'py>(
        &self,
        py: Python<'py>,
        q: Vec<f64>,
        qd: Vec<f64>,
        tau: Vec<f64>,
        contacts: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
        method: &str,
        ordering: Option<String>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        self.with_contacts(py, false, (q, qd, tau), contacts, gravity, method, ordering)
    }

    /// Inverse dynamics with rigid contacts: `(tau, wrenches)` from q, q̇, q̈ (one state; q̈ must
    /// hold the contacts). With a floating base the root is unactuated (its τ 0) and the
    /// wrenches are the minimum-norm ones (Σ |f|² + |m|², moments about the link origins);
    /// on a fixed base they are zero. Arguments as `forward_contacts` (`ordering` default
    /// "rnea").
    #[pyo3(signature = (q, qd, qdd, contacts, *, gravity = None, method = "graph", ordering = None))]
    #[allow(clippy::too_many_arguments)]
    fn inverse_contacts<'py>(
        &self,
        py: Python<'py>,
        q: Vec<f64>,
        qd: Vec<f64>,
        qdd: Vec<f64>,
        contacts: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
        method: &str,
        ordering: Option<String>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        self.with_contacts(py, true, (q, qd, qdd), contacts, gravity, method, ordering)
    }

    /// The symbolic elimination of a problem ("inverse", "forward" or "hybrid"; `known_qdd`: a
    /// boolean mask for hybrid, default q̈ known at the first joint only) under an ordering:
    /// a `Plan` with its Bayes net, Bayes tree, flops and pictures.
    #[pyo3(signature = (problem = "inverse", ordering = None, known_qdd = None))]
    pub fn plan(
        slf: &Bound<'_, Robot>,
        problem: &str,
        ordering: Option<&Bound<'_, PyAny>>,
        known_qdd: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<crate::plan::Plan> {
        let this = slf.get();
        let known = this.known_of(problem, known_qdd)?;
        let ordering = OrderingSpec::read(ordering)?;
        let solver = this.shared.solver(&known, &ordering)?;
        Ok(crate::plan::Plan::new(
            slf.clone().unbind(),
            problem.to_string(),
            known,
            ordering,
            solver,
        ))
    }

    /// Writes the self-contained HTML report (`fgdyn explain`) of a problem to `path`: the
    /// factor graph, its elimination under every ordering that applies, the Bayes net and
    /// tree, the algorithm. Kinematic trees only.
    #[pyo3(signature = (path, problem = "inverse", ordering = None, known_qdd = None))]
    fn explain(
        &self,
        path: std::path::PathBuf,
        problem: &str,
        ordering: Option<&Bound<'_, PyAny>>,
        known_qdd: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let robot = &self.shared.robot;
        if self.shared.has_loops() {
            return Err(PyValueError::new_err(format!(
                "explain: robot \"{}\" has loop-closing joints; the report covers kinematic \
                 trees only (use plan(...).svg(kind) for closed loops)",
                robot.name
            )));
        }
        let known = self.known_of(problem, known_qdd)?;
        let first = match OrderingSpec::read(ordering)? {
            OrderingSpec::Default if known.iter().all(|k| *k == Known::Qdd) => Ordering::Rnea,
            OrderingSpec::Default => Ordering::Aba,
            OrderingSpec::Named(n) => n
                .parse::<Ordering>()
                .map_err(|e| PyValueError::new_err(format!("ordering: {e}")))?,
            OrderingSpec::Custom(v) => Ordering::Custom(v),
        };
        let mut orderings = fgdyn_viz::explain_orderings(&known);
        let selected = match orderings.iter().position(|o| *o == first) {
            Some(k) => k,
            None => {
                orderings.insert(0, first);
                0
            }
        };
        let graph = DynamicsGraph::new(robot, &known).map_err(value_err)?;
        let plans = (orderings.iter())
            .map(|o| graph.plan(o).map_err(value_err))
            .collect::<PyResult<Vec<_>>>()?;
        let html = fgdyn_viz::explain_html(&plans, selected);
        std::fs::write(&path, html).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!(
                "{}: cannot write it: {e}",
                path.display()
            ))
        })
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let s = &self.shared.source;
        let f = py.import("fgdyn._fgdyn")?.getattr("_robot_from_state")?;
        let loops = s.loops.clone();
        let args = (s.text.clone(), s.file.clone(), loops, s.floating_base).into_pyobject(py)?;
        PyTuple::new(py, [f, args.into_any()])
    }

    fn __repr__(&self) -> String {
        let r = &self.shared.robot;
        let loops = if r.loop_joints.is_empty() {
            String::new()
        } else {
            format!(", {} loop joints", r.loop_joints.len())
        };
        format!(
            "<fgdyn.Robot \"{}\" from {}: {} joints{loops}, {:.4} kg>",
            r.name,
            self.shared.source.file,
            r.dof(),
            r.total_mass()
        )
    }
}

/// Unpickles a `Robot` (the model text travels with it, so workers need no files).
#[pyfunction]
#[pyo3(signature = (text, file, loops = None, floating_base = false))]
pub fn _robot_from_state(
    text: String,
    file: String,
    loops: Option<(String, String)>,
    floating_base: bool,
) -> PyResult<Robot> {
    Ok(Robot {
        shared: Arc::new(Shared::load(Source {
            text,
            file,
            loops,
            floating_base,
        })?),
    })
}

/// `Robot` is shared between Python threads: its state must be `Send + Sync`.
const _: () = {
    const fn is<T: Send + Sync>() {}
    is::<Shared>();
};
