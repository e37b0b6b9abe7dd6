//! What a `fgdyn.Robot` holds ([`Shared`]): the model and the text it was read from, the
//! plans made on first use ([`PlanCache`], one for the calls without and one for those with
//! contacts), pools of buffers, and how an ordering is named from Python ([`OrderingSpec`]).

use crate::ModelError;
use fgdyn_classic as classic;
use fgdyn_dynamics::{
    BatchWorkspace, DerivativeBatchWorkspace, DerivativeWorkspace, Derivatives, DynamicsGraph,
    DynamicsPlan, Known, LoopProblem, Ordering, OrderingMethod, Output, Workspace,
};
use fgdyn_model::Contact;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyString};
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

    /// The ordering of a tree problem: the default is `rnea` when every q̈ is known, else `aba`.
    pub fn tree_ordering(&self, known: &[Known]) -> PyResult<Ordering> {
        Ok(match self {
            OrderingSpec::Default if known.iter().all(|k| *k == Known::Qdd) => Ordering::Rnea,
            OrderingSpec::Default => Ordering::Aba,
            OrderingSpec::Named(name) => name
                .parse::<Ordering>()
                .map_err(|e| PyValueError::new_err(format!("ordering: {e}")))?,
            OrderingSpec::Custom(v) => Ordering::Custom(v.clone()),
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
        /// Buffers of the derivative calls of one state (`DynamicsPlan::derivatives_into`).
        derivs: Mutex<Vec<DerivativeBuffers>>,
        /// Derivative batch buffers (`derivatives_batch_into`), with the id of the process
        /// that made them, as `batch`.
        derivs_batch: Mutex<Vec<(u32, DerivativeBatch)>>,
    },
    Loop {
        plan: DynamicsPlan,
        pool: Mutex<Vec<(Workspace, Output)>>,
    },
}

/// A derivative call's buffers: the workspace, the solved values and the three Jacobians.
pub type DerivativeBuffers = (DerivativeWorkspace, Output, Derivatives);

/// A derivative batch's buffers: the workspace (its threads) and the outputs and Jacobians of
/// one chunk of states (`job::DERIVATIVE_CHUNK` per thread), reused chunk after chunk so that
/// a large batch stays in cache.
pub type DerivativeBatch = (DerivativeBatchWorkspace, Vec<Output>, Vec<Derivatives>);

/// At most this many plans are cached per robot and kind of call (hybrid masks may be up to
/// 2ⁿ); past it the cache starts over.
const MAX_PLANS: usize = 256;

/// Plans by key, made on first use and shared by the threads that use the robot.
pub struct PlanCache<K, V> {
    entries: Mutex<Vec<(K, Arc<V>)>>,
}

impl<K: PartialEq, V> PlanCache<K, V> {
    fn new() -> Self {
        PlanCache {
            entries: Mutex::new(Vec::new()),
        }
    }

    /// The plan of `key`, made by `make` on first use (without holding the cache's lock).
    pub fn get_or_make(&self, key: K, make: impl FnOnce() -> PyResult<V>) -> PyResult<Arc<V>> {
        let entries = || self.entries.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, v)) = entries().iter().find(|(k, _)| *k == key) {
            return Ok(v.clone());
        }
        let v = Arc::new(make()?);
        let mut all = entries();
        if all.len() >= MAX_PLANS {
            all.clear();
        }
        all.push((key, v.clone()));
        Ok(v)
    }
}

/// The key of a plan with contacts: (inverse dynamics?, the contacts, the ordering's name).
pub type ContactKey = (bool, Vec<Contact>, String);

/// What a `Robot` holds: the model, its source, cached plans and classic buffers.
pub struct Shared {
    pub robot: fgdyn_model::Robot,
    pub source: Source,
    plans: PlanCache<(Vec<Known>, OrderingSpec), Solver>,
    pub classic: Mutex<Vec<classic::Data>>,
    /// Plans of the calls with contacts.
    pub contact_plans: PlanCache<ContactKey, DynamicsPlan>,
}

/// [`pooled`] for batch workspaces that own worker threads, kept with the id of the process
/// that made them: a workspace made in another process is replaced first. A fork
/// (multiprocessing's default on Linux) copies the workspace but not its worker threads:
/// waiting for them would hang, joining them on drop too, so the copy is leaked.
pub fn pooled_in_process<W, R>(
    pool: &Mutex<Vec<(u32, W)>>,
    make: impl Fn() -> W,
    f: impl FnOnce(&mut W) -> R,
) -> R {
    let pid = std::process::id();
    pooled(
        pool,
        || (pid, make()),
        |(made_by, ws)| {
            if *made_by != pid {
                std::mem::forget(std::mem::replace(ws, make()));
                *made_by = pid;
            }
            f(ws)
        },
    )
}

/// Takes a buffer from a pool (or makes one), runs `f`, puts it back.
pub fn pooled<B, R>(
    pool: &Mutex<Vec<B>>,
    make: impl FnOnce() -> B,
    f: impl FnOnce(&mut B) -> R,
) -> R {
    let taken = pool.lock().unwrap_or_else(|e| e.into_inner()).pop();
    let mut b = taken.unwrap_or_else(make);
    let r = f(&mut b);
    pool.lock().unwrap_or_else(|e| e.into_inner()).push(b);
    r
}

/// A core error as Python's `ValueError`.
pub fn value_err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

impl Shared {
    pub fn load(source: Source) -> PyResult<Shared> {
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
            plans: PlanCache::new(),
            classic: Mutex::new(Vec::new()),
            contact_plans: PlanCache::new(),
        })
    }

    pub fn has_loops(&self) -> bool {
        !self.robot.loop_joints.is_empty()
    }

    /// The cached plan of `known` under `ordering` (planned on first use).
    pub fn solver(&self, known: &[Known], ordering: &OrderingSpec) -> PyResult<Arc<Solver>> {
        self.plans
            .get_or_make((known.to_vec(), ordering.clone()), || {
                self.make_solver(known, ordering)
            })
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
        let ordering = ordering.tree_ordering(known)?;
        let plan = DynamicsGraph::new(robot, known)
            .and_then(|g| g.plan(&ordering))
            .map_err(value_err)?;
        Ok(Solver::Tree {
            plan,
            single: Mutex::new(Vec::new()),
            batch: Mutex::new(Vec::new()),
            derivs: Mutex::new(Vec::new()),
            derivs_batch: Mutex::new(Vec::new()),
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

/// `Robot` is shared between Python threads: its state must be `Send + Sync`.
const _: () = {
    const fn is<T: Send + Sync>() {}
    is::<Shared>();
};
