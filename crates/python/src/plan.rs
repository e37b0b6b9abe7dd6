//! `fgdyn.Plan`: one symbolic elimination (robot, known/unknown choice, ordering) — its
//! Bayes net, Bayes tree, cost, pictures (`fgdyn-viz`) and numeric solves.

use crate::arrays;
use crate::job::{run, CallArgs, Job};
use crate::shared::{OrderingSpec, Shared, Solver};
use fgdyn_dynamics::Known;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use std::sync::Arc;

/// A symbolic plan: made by `Robot.plan(problem, ordering, known_qdd)`, reused for any number
/// of solves. Immutable, picklable, safe to share between threads.
#[pyclass(frozen, module = "fgdyn")]
pub struct Plan {
    /// The `fgdyn.Robot` it was made by (`Plan.robot`, pickling); its model and caches are
    /// `shared`, so this module needs no `Robot` type (robot.rs makes plans).
    robot: Py<PyAny>,
    shared: Arc<Shared>,
    problem: String,
    known: Vec<Known>,
    ordering: OrderingSpec,
    solver: Arc<Solver>,
}

impl Plan {
    pub fn new(
        (robot, shared): (Py<PyAny>, Arc<Shared>),
        problem: String,
        known: Vec<Known>,
        ordering: OrderingSpec,
        solver: Arc<Solver>,
    ) -> Plan {
        Plan {
            robot,
            shared,
            problem,
            known,
            ordering,
            solver,
        }
    }

    fn elim(&self) -> &fgdyn_elim::Plan {
        match &*self.solver {
            Solver::Tree { plan, .. } => plan.plan(),
            Solver::Loop { plan, .. } => plan.plan(),
        }
    }

    fn names(&self, vs: &[fgdyn_elim::VarId]) -> Vec<String> {
        let p = self.elim();
        vs.iter().map(|&v| p.var_name(v).to_string()).collect()
    }

    fn picture(&self, kind: &str, dot: bool) -> PyResult<String> {
        use fgdyn_viz as viz;
        let bad = || {
            PyValueError::new_err(format!(
                "kind: expected \"graph\" (factor graph), \"matrix\" (block matrix), \"filled\" \
                 (the eliminated matrix with fill-in), \"dag\" (Bayes net) or \"tree\" (Bayes \
                 tree), got {kind:?}"
            ))
        };
        // Trees and loops are one graph: the pictures draw either.
        let plan = match &*self.solver {
            Solver::Tree { plan, .. } | Solver::Loop { plan, .. } => plan,
        };
        let opts = viz::FactorGraphOptions { show_known: false };
        Ok(match (kind, dot) {
            ("graph", false) => viz::factor_graph_svg(plan.dynamics_graph(), opts),
            ("graph", true) => viz::factor_graph_dot(plan.dynamics_graph(), opts),
            ("matrix" | "filled", false) => viz::matrix_svg(plan, kind == "filled"),
            ("matrix" | "filled", true) => viz::matrix_dot(plan, kind == "filled"),
            ("dag", false) => viz::dag_svg(plan),
            ("dag", true) => viz::dag_dot(plan),
            ("tree", false) => viz::bayes_tree_svg(plan),
            ("tree", true) => viz::bayes_tree_dot(plan),
            _ => return Err(bad()),
        })
    }
}

#[pymethods]
impl Plan {
    /// "inverse", "forward" or "hybrid".
    #[getter]
    fn problem(&self) -> String {
        self.problem.clone()
    }

    /// Per joint: True where q̈ is known (τ solved).
    #[getter]
    fn known_qdd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v: Vec<bool> = self.known.iter().map(|k| *k == Known::Qdd).collect();
        PyArray1::from_vec(py, v)
    }

    /// The robot.
    #[getter]
    fn robot(&self, py: Python<'_>) -> Py<PyAny> {
        self.robot.clone_ref(py)
    }

    /// The ordering's name ("rnea", "aba", "colamd", ..., "custom").
    #[getter]
    fn ordering_name(&self) -> String {
        match &*self.solver {
            Solver::Tree { plan, .. } => plan.ordering_name().to_string(),
            Solver::Loop { plan, .. } => plan.ordering_name().to_string(),
        }
    }

    /// The elimination order: variable names (`Vdot[1]`, `F[1]`, `tau[1]`, ...).
    #[getter]
    fn ordering(&self) -> Vec<String> {
        self.names(self.elim().ordering().as_slice())
    }

    /// Multiply-adds of one numeric solve.
    #[getter]
    fn flops(&self) -> u64 {
        self.elim().flops()
    }

    /// The Bayes tree's width (largest clique, in variables).
    #[getter]
    fn width(&self) -> usize {
        self.elim().bayes_tree().width()
    }

    /// Fill-in blocks of the elimination.
    #[getter]
    fn fill_in(&self) -> usize {
        self.elim().fill_in()
    }

    /// The Bayes net in elimination order: `{"frontal": name, "parents": [names]}` each.
    #[getter]
    fn conditionals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let p = self.elim();
        let items = p
            .conditionals()
            .iter()
            .map(|c| {
                let d = PyDict::new(py);
                d.set_item("frontal", p.var_name(c.frontal))?;
                d.set_item("parents", self.names(&c.parents))?;
                Ok(d)
            })
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, items)
    }

    /// The Bayes tree: `{"frontals": [names], "separator": [names], "parent": index or None}`.
    #[getter]
    fn cliques<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let items = (self.elim().bayes_tree().cliques.iter())
            .map(|c| {
                let d = PyDict::new(py);
                d.set_item("frontals", self.names(&c.frontals))?;
                d.set_item("separator", self.names(&c.separator))?;
                d.set_item("parent", c.parent)?;
                Ok(d)
            })
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, items)
    }

    /// Whether solves run on the compiled block program (and batches on SIMD lanes).
    #[getter]
    fn compiled(&self) -> bool {
        self.elim().is_compiled()
    }

    /// Solves states with this plan: q, q̇, and q̈ where known and τ where known (shapes as
    /// `Robot.inverse`). Returns τ (inverse), q̈ (forward) or `(qdd, tau)` (hybrid).
    #[pyo3(signature = (q, qd, qdd = None, tau = None, *, gravity = None, external_wrenches = None))]
    #[allow(clippy::too_many_arguments)]
    fn solve<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: Option<&Bound<'py, PyAny>>,
        tau: Option<&Bound<'py, PyAny>>,
        gravity: Option<&Bound<'py, PyAny>>,
        external_wrenches: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let model = &self.shared.robot;
        let needs_qdd = self.known.contains(&Known::Qdd);
        let needs_tau = self.known.contains(&Known::Tau);
        for (need, given, name) in [(needs_qdd, qdd, "qdd"), (needs_tau, tau, "tau")] {
            if need && given.is_none_or(|g| g.is_none()) {
                return Err(PyValueError::new_err(format!(
                    "{name} is required: the {} plan has joints with known {name}",
                    self.problem
                )));
            }
        }
        let qdd = qdd.filter(|_| needs_qdd);
        let tau = tau.filter(|_| needs_tau);
        let args = CallArgs {
            q,
            qd,
            qdd,
            tau,
            gravity,
            external_wrenches,
        };
        let job = Job::read(model, self.known.clone(), &args)?;
        let (a, t) = run(py, &self.shared, &job, "graph", &self.ordering)?;
        let n = model.nv();
        let a = arrays::output(py, a, job.rows, n, None, "qdd")?;
        let t = arrays::output(py, t, job.rows, n, None, "tau")?;
        Ok(match self.problem.as_str() {
            "inverse" => t,
            "forward" => a,
            _ => PyTuple::new(py, [a, t])?.into_any(),
        })
    }

    /// A picture of the plan as SVG: "graph" (the factor graph), "matrix" (the block matrix,
    /// columns in elimination order), "filled" (the eliminated matrix with fill-in), "dag"
    /// (the Bayes net) or "tree" (the Bayes tree).
    #[pyo3(signature = (kind = "dag"))]
    fn svg(&self, kind: &str) -> PyResult<String> {
        self.picture(kind, false)
    }

    /// The same pictures as Graphviz DOT.
    #[pyo3(signature = (kind = "dag"))]
    fn dot(&self, kind: &str) -> PyResult<String> {
        self.picture(kind, true)
    }

    /// The back-substitution program the ordering implies (Algorithm 1 of the paper for rnea).
    fn algorithm(&self) -> String {
        match &*self.solver {
            Solver::Tree { plan, .. } => fgdyn_viz::algorithm_listing(plan),
            Solver::Loop { plan, .. } => fgdyn_viz::algorithm_listing(plan),
        }
    }

    /// Notebooks show the Bayes net.
    fn _repr_svg_(&self) -> PyResult<String> {
        self.picture("dag", false)
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let f = py.import("fgdyn._fgdyn")?.getattr("_plan_from_state")?;
        let mask = self.known_qdd(py);
        let args = PyTuple::new(
            py,
            [
                self.robot.clone_ref(py).into_bound(py),
                self.problem.clone().into_pyobject(py)?.into_any(),
                self.ordering.to_py(py)?,
                mask.into_any(),
            ],
        )?;
        PyTuple::new(py, [f, args.into_any()])
    }

    fn __repr__(&self) -> String {
        format!(
            "<fgdyn.Plan {} of \"{}\", ordering {}: {} conditionals, width {}, fill-in {}, {} flops>",
            self.problem,
            self.shared.robot.name,
            self.ordering_name(),
            self.elim().conditionals().len(),
            self.width(),
            self.fill_in(),
            self.flops()
        )
    }
}
