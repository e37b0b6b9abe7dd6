//! The generalized vectors at this interface: `q` has [`Robot::nq`] entries and `q̇`, `q̈`, `τ`
//! [`Robot::nv`], in `joint_names` order. With a floating base the root joint comes first (7
//! and 6 entries, Pinocchio's conventions, `fgdyn_model::floating`); its choice of q̈ or τ
//! covers its 6 entries. The core's known/unknown vector has one entry per joint (root first).

use fgdyn_dynamics::Known;
use fgdyn_model::floating::ROOT_NV;
use fgdyn_model::Robot;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Joints in `joint_names` order: the root joint (floating base) then the 1-DoF joints.
pub fn joints(robot: &Robot) -> usize {
    robot.dof() + usize::from(robot.floating_base.is_some())
}

/// The joint names in order (the root joint first with a floating base).
pub fn names(robot: &Robot) -> Vec<String> {
    robot.joint_layout().into_iter().map(|s| s.name).collect()
}

/// The joint of every entry of `q` (`is_q`) or of the `nv`-vectors.
pub fn column_names(robot: &Robot, is_q: bool) -> Vec<String> {
    let mut out = Vec::new();
    for s in robot.joint_layout() {
        let k = if is_q { s.nq } else { s.nv };
        out.extend(std::iter::repeat_n(s.name, k));
    }
    out
}

/// Whether q̈ is given at every entry of the `nv`-vectors, from one `Known` per joint.
pub fn qdd_columns(robot: &Robot, known: &[Known]) -> Vec<bool> {
    (robot.per_velocity_entry(known).iter())
        .map(|k| *k == Known::Qdd)
        .collect()
}

/// One `Known` per joint from a mask over the `nv` entries (True: q̈ given); a floating
/// root's 6 entries must agree.
pub fn known_of_mask(robot: &Robot, mask: &[bool], name: &str) -> PyResult<Vec<Known>> {
    let of = |b: bool| if b { Known::Qdd } else { Known::Tau };
    let Some(_) = &robot.floating_base else {
        return Ok(mask.iter().map(|&b| of(b)).collect());
    };
    if mask[..ROOT_NV].iter().any(|&b| b != mask[0]) {
        return Err(PyValueError::new_err(format!(
            "{name}: the root joint's {ROOT_NV} entries must all be True or all False (its q̈ or \
             its τ is given), got {:?}",
            &mask[..ROOT_NV]
        )));
    }
    Ok(std::iter::once(of(mask[0]))
        .chain(mask[ROOT_NV..].iter().map(|&b| of(b)))
        .collect())
}
