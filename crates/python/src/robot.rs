//! `fgdyn.Robot`: a loaded model, its cached plans and buffers, and the inverse, forward and
//! hybrid dynamics calls (one state on the calling thread; batches through the lane executor,
//! `fgdyn_dynamics::solve_batch_joints_into`, on every core with the GIL released).

use crate::arrays;
use crate::job::{run, run_derivatives, CallArgs, Job};
use crate::layout;
use crate::plan::Plan;
use crate::shared::{value_err, OrderingSpec, Shared, Source};
use crate::ModelError;
use fgdyn_dynamics::{DynamicsGraph, Known, LoopProblem};
use numpy::{AllowTypeChange, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use std::sync::Arc;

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
        arrays: (&Bound<'py, PyAny>, &Bound<'py, PyAny>, &Bound<'py, PyAny>),
        contacts: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
        method: &str,
        ordering: Option<String>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let shared = &self.shared;
        let contacts = crate::contacts::read(shared, py, contacts)?;
        let gravity = arrays::gravity(gravity)?;
        let result = crate::contacts::solve(
            py,
            shared,
            inverse,
            arrays,
            &contacts,
            gravity,
            method,
            ordering.as_deref(),
        )?;
        crate::contacts::to_py(py, result)
    }

    /// Reads a call's arrays and solves them under `known`: `(qdd, tau, rows)`.
    fn solve<'py>(
        &self,
        py: Python<'py>,
        known: Vec<Known>,
        args: &CallArgs<'_, 'py>,
        method: &str,
        ordering: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Vec<f64>, Vec<f64>, Option<usize>)> {
        let job = Job::read(&self.shared.robot, known, args)?;
        let ordering = OrderingSpec::read(ordering)?;
        let (a, t) = run(py, &self.shared, &job, method, &ordering)?;
        Ok((a, t, job.rows))
    }

    /// Reads a call's arrays and returns the three Jacobians of its solved values under
    /// `known` (`run_derivatives`), each of shape `(nv, nv)` or `(B, nv, nv)`.
    fn derivatives<'py>(
        &self,
        py: Python<'py>,
        known: Vec<Known>,
        args: &CallArgs<'_, 'py>,
        ordering: Option<&Bound<'py, PyAny>>,
        what: &str,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let job = Job::read(&self.shared.robot, known, args)?;
        let ordering = OrderingSpec::read(ordering)?;
        let n = self.shared.robot.nv();
        let shape = match job.rows {
            None => vec![n, n],
            Some(b) => vec![b, n, n],
        };
        // The three buffers, checked before the solve.
        let outs: [Option<Bound<'py, PyAny>>; 3] = match out.filter(|o| !o.is_none()) {
            None => [None, None, None],
            Some(o) => {
                let (a, b, c): (Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>) =
                    o.extract().map_err(|_| {
                        PyTypeError::new_err(format!(
                            "out: expected a triple of float64 arrays of shape {shape:?}"
                        ))
                    })?;
                for (k, x) in [&a, &b, &c].into_iter().enumerate() {
                    arrays::check_out(x, &shape, &format!("out[{k}]"))?;
                }
                [Some(a), Some(b), Some(c)]
            }
        };
        let mats = run_derivatives(py, &self.shared, &job, &ordering, what)?;
        let arrays = (mats.into_iter().zip(outs).enumerate())
            .map(|(k, (m, o))| {
                arrays::output_shaped(py, m, &shape, o.as_ref(), &format!("out[{k}]"))
            })
            .collect::<PyResult<Vec<_>>>()?;
        PyTuple::new(py, arrays)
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
        let args = CallArgs {
            q,
            qd,
            qdd: Some(qdd),
            tau: None,
            gravity,
            external_wrenches,
        };
        let known = vec![Known::Qdd; layout::joints(robot)];
        let (_, tau, rows) = self.solve(py, known, &args, method, ordering)?;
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
        let args = CallArgs {
            q,
            qd,
            qdd: None,
            tau: Some(tau),
            gravity,
            external_wrenches,
        };
        let known = vec![Known::Tau; layout::joints(robot)];
        let (qdd, _, rows) = self.solve(py, known, &args, method, ordering)?;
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
        let args = CallArgs {
            q,
            qd,
            qdd: Some(qdd),
            tau: Some(tau),
            gravity,
            external_wrenches,
        };
        let (out_a, out_t) = match out.filter(|o| !o.is_none()) {
            None => (None, None),
            Some(o) => {
                let pair: (Bound<'py, PyAny>, Bound<'py, PyAny>) = o.extract().map_err(|_| {
                    PyTypeError::new_err("out: expected a pair (qdd_out, tau_out) of arrays")
                })?;
                (Some(pair.0), Some(pair.1))
            }
        };
        let (a, t, rows) = self.solve(py, known, &args, method, ordering)?;
        let n = robot.nv();
        let a = arrays::output(py, a, rows, n, out_a.as_ref(), "out[0]")?;
        let t = arrays::output(py, t, rows, n, out_t.as_ref(), "out[1]")?;
        PyTuple::new(py, [a, t])
    }

    /// Derivatives of inverse dynamics (Pinocchio's `computeRNEADerivatives`):
    /// `(dtau_dq, dtau_dqd, M)` at q, q̇, q̈, each of shape `(nv, nv)` for one state or
    /// `(B, nv, nv)` for a batch (row: τ_i, column: an entry of q, q̇, q̈; `M = ∂τ/∂q̈`). With a
    /// floating base the root's q columns are the tangent `[dv; dω]` of `q ⊕ dq` (Pinocchio's
    /// `integrate`), so `dtau_dq` is `nv × nv` too. External wrenches are held fixed in the body
    /// frames. Options as `inverse` (graph only); `out`: a triple of float64 arrays of that
    /// shape to write the three into (returned). Models with loop-closing joints: the q and q̇
    /// columns along the independent coordinates (docs/derivatives.md); inverse dynamics of a
    /// loop with passive joints is not covered (`SolveError`).
    #[pyo3(signature = (q, qd, qdd, *, gravity = None, external_wrenches = None, ordering = None, out = None))]
    #[allow(clippy::too_many_arguments)]
    fn inverse_derivatives<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
        external_wrenches: Option<&Bound<'py, PyAny>>,
        ordering: Option<&Bound<'py, PyAny>>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let args = CallArgs {
            q,
            qd,
            qdd: Some(qdd),
            tau: None,
            gravity,
            external_wrenches,
        };
        let known = vec![Known::Qdd; layout::joints(&self.shared.robot)];
        self.derivatives(py, known, &args, ordering, "inverse_derivatives", out)
    }

    /// Derivatives of forward dynamics (Pinocchio's `computeABADerivatives`):
    /// `(dqdd_dq, dqdd_dqd, Minv)` at q, q̇, τ (row: q̈_i; `Minv = ∂q̈/∂τ = M⁻¹`). Shapes,
    /// floating base and options as `inverse_derivatives` (default ordering "aba").
    #[pyo3(signature = (q, qd, tau, *, gravity = None, external_wrenches = None, ordering = None, out = None))]
    #[allow(clippy::too_many_arguments)]
    fn forward_derivatives<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
        external_wrenches: Option<&Bound<'py, PyAny>>,
        ordering: Option<&Bound<'py, PyAny>>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let args = CallArgs {
            q,
            qd,
            qdd: None,
            tau: Some(tau),
            gravity,
            external_wrenches,
        };
        let known = vec![Known::Tau; layout::joints(&self.shared.robot)];
        self.derivatives(py, known, &args, ordering, "forward_derivatives", out)
    }

    /// Derivatives of hybrid dynamics: `(d_solved_d_q, d_solved_d_qd, d_solved_d_known)` at the
    /// state of `hybrid(q, qd, qdd, tau, qdd_known)`. Row `i` is the solved value of entry `i`
    /// (τ_i where `qdd_known[i]`, else q̈_i); column `j` of the third is the known value of
    /// entry `j` (q̈_j where `qdd_known[j]`, else τ_j). Shapes, floating base and options as
    /// `inverse_derivatives` (default ordering "aba").
    #[pyo3(signature = (q, qd, qdd, tau, qdd_known, *, gravity = None, external_wrenches = None, ordering = None, out = None))]
    #[allow(clippy::too_many_arguments)]
    fn hybrid_derivatives<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        qdd_known: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
        external_wrenches: Option<&Bound<'py, PyAny>>,
        ordering: Option<&Bound<'py, PyAny>>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let known = self
            .mask(Some(qdd_known), "qdd_known")?
            .ok_or_else(|| PyValueError::new_err("qdd_known: a boolean mask is required"))?;
        let args = CallArgs {
            q,
            qd,
            qdd: Some(qdd),
            tau: Some(tau),
            gravity,
            external_wrenches,
        };
        self.derivatives(py, known, &args, ordering, "hybrid_derivatives", out)
    }

    /// Forward dynamics with rigid contacts (the KKT system; Pinocchio's `constraintDynamics`):
    /// `(qdd, wrenches)` from q, q̇, τ (one state `(n,)` or a batch `(B, n)`, 1-D arguments
    /// shared by every state; a floating root's τ is the wrench on the base, normally 0). `contacts`: a list `[{"link": "FL_FOOT", "type": "point"}, ..]` (or its
    /// JSON text), as a `fgdyn solve` case's `"contacts"` (`"type"`: `"point"` holds the link
    /// origin, `"6d"` the link frame; `"frame"`: `"link"` (default) or `"world"`). `wrenches`:
    /// one array per contact, what the ground applies: a point's force (3), a 6d contact's
    /// `[mx, my, mz, fx, fy, fz]` (6), in its frame; for a batch each of shape `(B, 3)` or
    /// `(B, 6)`. A batch runs on every core with the GIL released (one state at a time per
    /// thread: contact plans are not on the lane executor). `method`: "graph" (contacts as
    /// closures of the factor graph, `ordering` default "aba") or "classic" (dense KKT).
    #[pyo3(signature = (q, qd, tau, contacts, *, gravity = None, method = "graph", ordering = None))]
    #[allow(clippy::too_many_arguments)]
    fn forward_contacts<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        contacts: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
        method: &str,
        ordering: Option<String>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        self.with_contacts(py, false, (q, qd, tau), contacts, gravity, method, ordering)
    }

    /// Inverse dynamics with rigid contacts: `(tau, wrenches)` from q, q̇, q̈ (one state or a
    /// batch, as `forward_contacts`; q̈ must hold the contacts). With a floating base the root is unactuated (its τ 0) and the
    /// wrenches are the minimum-norm ones (Σ |f|² + |m|², moments about the link origins);
    /// on a fixed base they are zero. Arguments as `forward_contacts` (`ordering` default
    /// "rnea").
    #[pyo3(signature = (q, qd, qdd, contacts, *, gravity = None, method = "graph", ordering = None))]
    #[allow(clippy::too_many_arguments)]
    fn inverse_contacts<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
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
    ) -> PyResult<Plan> {
        let this = slf.get();
        let known = this.known_of(problem, known_qdd)?;
        let ordering = OrderingSpec::read(ordering)?;
        let solver = this.shared.solver(&known, &ordering)?;
        Ok(Plan::new(
            (slf.clone().into_any().unbind(), this.shared.clone()),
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
        let first = OrderingSpec::read(ordering)?.tree_ordering(&known)?;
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

/// Unpickles a `Plan` (planned again from the robot, problem, ordering and mask).
#[pyfunction]
pub fn _plan_from_state(
    robot: &Bound<'_, Robot>,
    problem: &str,
    ordering: &Bound<'_, PyAny>,
    known_qdd: &Bound<'_, PyAny>,
) -> PyResult<Plan> {
    let mask = (problem == "hybrid").then_some(known_qdd);
    Robot::plan(robot, problem, Some(ordering), mask)
}
