//! The joint-space inertia matrix by the composite rigid-body algorithm, and forward dynamics
//! by CRBA and the tree-sparse `Lᵀ D L` factorisation.

use crate::frames::Xform;
use crate::passes::{
    check_fixed, check_inputs, check_output, check_output_len, check_vector, MotionOps,
};
use crate::{rnea_into, ClassicError, Data, Gravity};
use fgdyn_model::Robot;
use fgdyn_spatial::Wrench;
use nalgebra::DMatrix;

/// The joint-space inertia matrix by the composite rigid-body algorithm (Featherstone §6.2),
/// into `data.mass_matrix` (full symmetric).
///
/// One backward pass, tip to base; at joint i (its composite inertia `G^c_i` complete):
/// * `F_i = G^c_i A_i`, and `M_ij = M_ji = A_iᵀ F_j` for every `j` in i's subtree (each `F_j`
///   already carried to frame i);
/// * the subtree's `F_j ← Ad(T_{i,p})ᵀ F_j` and `G^c_p += Ad(T_{i,p})ᵀ G^c_i Ad(T_{i,p})`.
pub fn crba_into(robot: &Robot, data: &mut Data, q: &[f64]) -> Result<(), ClassicError> {
    check_fixed(robot)?;
    check_vector(robot, "q", q)?;
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports the features `crba_avx2` is compiled for.
            unsafe { crba_avx2(robot, data, q) };
            return Ok(());
        }
    }
    crba_pass(robot, data, q);
    Ok(())
}

/// [`crba_pass`] compiled for AVX2 + FMA.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn crba_avx2(robot: &Robot, data: &mut Data, q: &[f64]) {
    crba_pass(robot, data, q)
}

/// The passes of [`crba_into`] (inputs checked).
#[inline(always)]
pub(crate) fn crba_pass(robot: &Robot, data: &mut Data, q: &[f64]) {
    let n = robot.dof();
    for (i, &qi) in q.iter().enumerate() {
        data.xform[i] = Xform::new(robot, &data.joint_frame[i], i, qi);
    }
    data.composite.copy_from_slice(&data.origin_inertia);
    // Entries of joints on different branches are zero; clear what an earlier call (or the
    // in-place factorisation of forward_dynamics_crba_into) left there.
    let m = data.mass_matrix.as_mut_slice(); // column-major: (i, j) at i + j n
    m.fill(0.0);
    // One backward pass (Pinocchio's local-convention CRBA). At joint i the composite inertia
    // is complete and the columns F_j = Ad(T_{j,i})ᵀ G^c_j A_j of its whole subtree are in
    // frame i: M_ij = A_iᵀ F_j. Then the subtree's columns and the composite move to the
    // parent together (independent work, unlike one column walked to the root at a time).
    for i in (0..n).rev() {
        let axis = &robot.joints[i].screw_axis;
        let motion = robot.joints[i].motion();
        let force = data.composite[i].mul_twist(axis);
        m[i + i * n] = motion.dot(axis, &force);
        data.col_force[i] = force;
        let end = data.subtree_end[i];
        for j in i + 1..end {
            let mij = motion.dot(axis, &data.col_force[j]);
            m[i + j * n] = mij;
            m[j + i * n] = mij;
        }
        if let Some(p) = robot.joints[i].parent {
            // By the factored transform (frames.rs): plane rotations and a translation.
            let x = &data.xform[i];
            x.act_wrenches(&mut data.col_force[i..end]);
            let in_parent = x.transform_inertia(&data.composite[i]);
            data.composite[p] += &in_parent;
        }
    }
}

/// The joint-space inertia matrix M(q). See [`crba_into`].
pub fn crba(robot: &Robot, q: &[f64]) -> Result<DMatrix<f64>, ClassicError> {
    let mut data = Data::new(robot);
    crba_into(robot, &mut data, q)?;
    Ok(data.mass_matrix)
}

/// Forward dynamics by CRBA and a dense Cholesky factorisation: `q̈ = M⁻¹ (τ − h)`.
/// A singular M (a joint moving a subtree with no inertia) is an error naming the joint.
#[allow(clippy::too_many_arguments)]
pub fn forward_dynamics_crba_into(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
    qdd: &mut [f64],
) -> Result<(), ClassicError> {
    check_inputs(robot, &[("q", q), ("qd", qd), ("tau", tau)], ext)?;
    let n = robot.dof();
    check_output_len(robot, "qdd", qdd.len())?;
    // h − Jᵀ F_ext into qdd (RNEA with zero acceleration).
    let zeros = std::mem::take(&mut data.zeros);
    let res = rnea_into(robot, data, q, qd, &zeros, gravity, ext, qdd);
    data.zeros = zeros;
    res?;
    for j in 0..n {
        qdd[j] = tau[j] - qdd[j];
    }
    crba_into(robot, data, q)?;
    cholesky_solve_in_place(robot, &mut data.mass_matrix, qdd)?;
    check_output(robot, "qdd", qdd)
}

/// In-place tree-sparse factorisation `M = Lᵀ D L` (Featherstone, RBDA §6.5: `L` unit lower
/// triangular with the sparsity of the kinematic tree, no fill-in) and solve of `M x = b`.
/// Only the lower triangle of `m` is overwritten (by `L` below and `D` on the diagonal).
fn cholesky_solve_in_place(
    robot: &Robot,
    m: &mut DMatrix<f64>,
    b: &mut [f64],
) -> Result<(), ClassicError> {
    let n = b.len();
    let parent = |j: usize| robot.joints[j].parent;
    let scale = (0..n).fold(0.0f64, |s, i| s.max(m[(i, i)].abs()));
    let h = m.as_mut_slice(); // column-major: (i, j) at i + j n
    for k in (0..n).rev() {
        let d = h[k + k * n];
        if d <= 1e-14 * scale.max(f64::MIN_POSITIVE) || !d.is_finite() {
            return Err(ClassicError::SingularInertia {
                joint: robot.joints[k].name.clone(),
                pivot: d,
            });
        }
        let mut i = parent(k);
        while let Some(ii) = i {
            let a = h[k + ii * n] / d;
            let mut j = Some(ii);
            while let Some(jj) = j {
                h[ii + jj * n] -= a * h[k + jj * n];
                j = parent(jj);
            }
            h[k + ii * n] = a;
            i = parent(ii);
        }
    }
    // Lᵀ y = b, then D z = y, then L x = z.
    for i in (0..n).rev() {
        let bi = b[i];
        let mut j = parent(i);
        while let Some(jj) = j {
            b[jj] -= h[i + jj * n] * bi;
            j = parent(jj);
        }
    }
    for i in 0..n {
        b[i] /= h[i + i * n];
        let mut j = parent(i);
        while let Some(jj) = j {
            b[i] -= h[i + jj * n] * b[jj];
            j = parent(jj);
        }
    }
    Ok(())
}

/// Forward dynamics by CRBA + Cholesky. See [`forward_dynamics_crba_into`].
pub fn forward_dynamics_crba(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<Vec<f64>, ClassicError> {
    Data::fresh_output(robot, robot.dof(), |data, qdd| {
        forward_dynamics_crba_into(robot, data, q, qd, tau, gravity, ext, qdd)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::{robot, state};

    /// CRBA's portable pass equals the dispatched one (AVX2 + FMA on machines that have it,
    /// which every other test runs) to rounding.
    #[test]
    fn portable_crba_equals_the_dispatched_one() {
        for name in ["puma560_std", "panda", "talos_reduced"] {
            let r = robot(name);
            let n = r.dof();
            let mut a = Data::new(&r);
            let mut b = Data::new(&r);
            for seed in 0..5 {
                let q = state(n, seed, 3.0);
                crba_into(&r, &mut a, &q).unwrap();
                crba_pass(&r, &mut b, &q);
                let scale = a.mass_matrix.amax().max(1.0);
                let diff = (&a.mass_matrix - &b.mass_matrix).amax();
                assert!(diff <= 1e-13 * scale, "{name} seed {seed}: {diff:e}");
            }
        }
    }
}
