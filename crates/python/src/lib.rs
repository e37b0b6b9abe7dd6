//! `fgdyn._fgdyn`: the Python bindings of fgdyn (pyo3 + rust-numpy, abi3 for CPython ≥ 3.9),
//! packaged by maturin as the Python package `fgdyn` (`pip install .` at the repository root;
//! the Python side, its stubs and `py.typed` are in `python/fgdyn`).
//!
//! A thin layer, no physics: arrays in ([`arrays`]: shapes, dtypes, finiteness, batches), the
//! core crates' calls (the `Robot` class in [`robot`]; what it holds in [`shared`]: the model
//! loaded by `fgdyn-model`, cached `fgdyn-dynamics` plans; [`job`]: one call's inputs, solved
//! by the plan — batches through `solve_batch_joints_into` with the GIL released — or by
//! `fgdyn-classic`; [`contacts`]: the calls with contacts), arrays out.
//! Symbolic plans ([`plan`]) wrap `DynamicsPlan` / `DynamicsPlan` and draw with `fgdyn-viz`.
//!
//! Conventions at this interface: every vector in the robot's joint order (`joint_names`; a
//! floating base's root joint first with Pinocchio's `[x y z qx qy qz qw]`, `[v; ω]`, `[f; m]`,
//! see [`layout`]);
//! external wrenches `[f; m]` (Pinocchio's order, force first), permuted to the core's `[m; f]`
//! in [`arrays::wrench`].

use pyo3::prelude::*;

mod arrays;
mod contacts;
mod job;
mod layout;
mod plan;
mod robot;
mod shared;

pyo3::create_exception!(
    fgdyn,
    ModelError,
    pyo3::exceptions::PyValueError,
    "A robot or loop description file could not be read: the message names the file, the \
     element (with its line) and the problem."
);
pyo3::create_exception!(
    fgdyn,
    SolveError,
    pyo3::exceptions::PyValueError,
    "A state could not be solved (e.g. forward dynamics of a subtree without inertia, an \
     overflow, an inconsistent closed-loop state); a batch names the failing state's index."
);

/// The extension module.
#[pymodule]
fn _fgdyn(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<robot::Robot>()?;
    m.add_class::<plan::Plan>()?;
    m.add("ModelError", m.py().get_type::<ModelError>())?;
    m.add("SolveError", m.py().get_type::<SolveError>())?;
    m.add_function(wrap_pyfunction!(robot::_robot_from_state, m)?)?;
    m.add_function(wrap_pyfunction!(robot::_plan_from_state, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
