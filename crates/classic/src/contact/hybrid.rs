//! Hybrid dynamics with rigid contacts: q̈ known on some joints, τ on the others ((C6)–(C8) of
//! the parent module's docs).

use super::{
    check_state, contact_rows, finish, inverse_contacts, kkt_solve, mass_and_bias, rnea_nv,
    ContactSolution, CONTACT_ACCEL_TOL, CONTACT_RANK_TOL,
};
use crate::floating::check_len;
use crate::{ClassicError, Data, Gravity, Known};
use fgdyn_model::floating::ROOT_NV;
use fgdyn_model::{Contact, Robot};
use fgdyn_spatial::Wrench;
use nalgebra::{DMatrix, DVector};

/// Hybrid dynamics with contacts: per joint of [`Robot::joint_layout`] (`known`, the root
/// first) q̈ or τ known, the given values in `qdd` / `tau` (nv; other entries ignored). With
/// `T` the entries whose τ is known and `Q` those whose q̈ is, the unknowns are `q̈_T`, `λ`
/// and `τ_Q`:
///
/// ```text
/// [M_TT  −J_Tᵀ] [q̈_T]   [τ_T − (M_TQ q̈_Q + h_T)]
/// [J_T     0  ] [ λ ] = [−γ − J_Q q̈_Q         ]       (C6)
/// τ_Q = (M q̈ + h − Jᵀ λ)_Q                             (C7)
/// ```
///
/// (`M_TQ q̈_Q + h` by one RNEA pass with `q̈_T = 0`), solved as (C3) on the τ-known joints;
/// `J_T` must have full row rank (the joints with known τ can move every contact), else an
/// error naming the contacts. Every joint τ-known is [`forward_contacts`](super::forward_contacts); every joint q̈-known
/// is [`inverse_contacts`]. A q̈-known floating base (unactuated: `τ_root = 0` too) adds its 6
/// rows to the system, which is then solved for the minimum-norm `λ` (C8), as inverse dynamics
/// does; an error when no solution exists or the τ-known joints' q̈ are not determined.
///
/// ```text
/// [M_TT  −J_Tᵀ]            [τ_T − (M q̈_Q + h)_T]
/// [M_rT  −J_rᵀ] [q̈_T; λ] = [   − (M q̈_Q + h)_r]     (C8)
/// [J_T     0  ]            [−γ − J_Q q̈_Q       ]
/// ```
#[allow(clippy::too_many_arguments)]
pub fn hybrid_contacts(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    known: &[Known],
    qdd: &[f64],
    tau: &[f64],
    contacts: &[Contact],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<ContactSolution, ClassicError> {
    let layout = robot.joint_layout();
    check_len(
        "known (one per joint, the root first)",
        known.len(),
        layout.len(),
    )?;
    for (what, v) in [("qdd", qdd), ("tau", tau)] {
        check_len(what, v.len(), robot.nv())?;
    }
    if known.iter().all(|k| *k == Known::Qdd) {
        return inverse_contacts(robot, data, q, qd, qdd, contacts, gravity, ext);
    }
    let root_accel = robot.floating_base.is_some() && known[0] == Known::Qdd;
    // Per entry of the nv-vectors: is τ known? Inputs as for a full vector, the unknown
    // entries zeroed (so non-finite placeholders do not matter).
    let mut tau_known = vec![false; robot.nv()];
    for (slot, k) in layout.iter().zip(known) {
        tau_known[slot.idx_v..slot.idx_v + slot.nv].fill(*k == Known::Tau);
    }
    let pick = |v: &[f64], want: bool| -> Vec<f64> {
        v.iter()
            .zip(&tau_known)
            .map(|(x, &t)| if t == want { *x } else { 0.0 })
            .collect()
    };
    let (a_q, tau_t) = (pick(qdd, false), pick(tau, true));
    let world_T_base = check_state(
        robot,
        q,
        &[("qd", qd), ("qdd", &a_q), ("tau", &tau_t)],
        contacts,
    )?;
    let (m, _) = mass_and_bias(robot, data, q, qd, gravity, ext)?;
    let mut bias = vec![0.0; robot.nv()]; // M q̈_Q + h (q̈_T = 0)
    rnea_nv(robot)(robot, data, q, qd, &a_q, gravity, ext, &mut bias)?;
    let cj = contact_rows(robot, data, &world_T_base, q, qd, contacts);
    let t: Vec<usize> = (0..robot.nv()).filter(|&k| tau_known[k]).collect();
    let m_tt = m.select_rows(&t).select_columns(&t);
    let j_t = cj.j.select_columns(&t);
    let f = DVector::from_iterator(t.len(), t.iter().map(|&k| tau_t[k] - bias[k]));
    let g = -&cj.gamma - &cj.j * DVector::from_column_slice(&a_q);
    let (a_t, lambda) = if root_accel {
        // The unactuated root's rows (τ_root = 0) join the system (C8).
        let u: Vec<usize> = (0..ROOT_NV).collect();
        let k = stack(&[
            (m_tt.clone(), -j_t.transpose()),
            (
                m.select_rows(&u).select_columns(&t),
                -cj.j.select_columns(&u).transpose(),
            ),
            (j_t.clone(), DMatrix::zeros(cj.j.nrows(), cj.j.nrows())),
        ]);
        let rhs: Vec<f64> = f
            .iter()
            .copied()
            .chain(u.iter().map(|&k| -bias[k]))
            .chain(g.iter().copied())
            .collect();
        min_norm_lambda(contacts, &k, &DVector::from_vec(rhs), t.len())?
    } else {
        kkt_solve(contacts, &cj, &m_tt, &j_t, &f, &g)?
    };
    let mut a = a_q;
    for (i, &k) in t.iter().enumerate() {
        a[k] = a_t[i];
    }
    // (C7) by RNEA at the complete q̈; the τ-known entries echoed.
    let mut out = vec![0.0; robot.nv()];
    rnea_nv(robot)(robot, data, q, qd, &a, gravity, ext, &mut out)?;
    let jt_lambda = cj.j.transpose() * &lambda;
    for k in 0..robot.nv() {
        out[k] = if tau_known[k] {
            tau_t[k]
        } else {
            out[k] - jt_lambda[k]
        };
    }
    if root_accel {
        out[..ROOT_NV].fill(0.0); // unactuated, its rows solved to the tolerance
    }
    finish(robot, contacts, &cj, &a, out, lambda)
}

/// Blocks `[A_i B_i]` stacked row-wise.
fn stack(blocks: &[(DMatrix<f64>, DMatrix<f64>)]) -> DMatrix<f64> {
    let rows: usize = blocks.iter().map(|(a, _)| a.nrows()).sum();
    let (ca, cb) = (blocks[0].0.ncols(), blocks[0].1.ncols());
    let mut out = DMatrix::zeros(rows, ca + cb);
    let mut r = 0;
    for (a, b) in blocks {
        out.view_mut((r, 0), (a.nrows(), ca)).copy_from(a);
        out.view_mut((r, ca), (b.nrows(), cb)).copy_from(b);
        r += a.nrows();
    }
    out
}

/// (C8): `K [q̈_T; λ] = r` (the τ-known rows, the unactuated root's rows, the contact rows) with
/// a q̈-known root: the minimum-norm solution by the SVD of the row-equilibrated `K` (row
/// scaling keeps the solution set, so the norm minimised is still `|q̈_T|² + |λ|²`, which is
/// `|λ|²` plus a constant when `q̈_T` is determined — checked: the null space of `K` must not
/// move `q̈_T`). Errors: `q̈_T` undetermined, or no solution (the base rows cannot be met).
fn min_norm_lambda(
    contacts: &[Contact],
    k: &DMatrix<f64>,
    r: &DVector<f64>,
    n_t: usize,
) -> Result<(DVector<f64>, DVector<f64>), ClassicError> {
    let mut ks = k.clone();
    let mut rs = r.clone();
    for i in 0..ks.nrows() {
        let scale = ks.row(i).amax();
        if scale > 0.0 {
            ks.row_mut(i).scale_mut(1.0 / scale);
            rs[i] /= scale;
        }
    }
    let svd = ks.clone().svd(true, true);
    let (u, vt) = (svd.u.as_ref().expect("u"), svd.v_t.as_ref().expect("v_t"));
    let max = svd.singular_values.max();
    let mut x = DVector::zeros(ks.ncols());
    for (i, &sv) in svd.singular_values.iter().enumerate() {
        if sv > CONTACT_RANK_TOL * max {
            x += vt.row(i).transpose() * (u.column(i).dot(&rs) / sv);
        }
    }
    // Null directions: the rows of Vᵀ beyond the rank (and those of dropped singular values).
    let rank = svd
        .singular_values
        .iter()
        .filter(|&&sv| sv > CONTACT_RANK_TOL * max)
        .count();
    let names = || {
        let n: Vec<String> = contacts.iter().map(|c| format!("\"{}\"", c.link)).collect();
        n.join(", ")
    };
    if rank < n_t + contacts.iter().map(Contact::rows).sum::<usize>() {
        // Which unknowns the missing rank leaves free: the complement of the row space.
        let row_space = vt.rows(0, rank).transpose(); // columns span the row space
        for j in 0..n_t {
            let mut e = DVector::zeros(ks.ncols());
            e[j] = 1.0;
            let proj = &row_space * (row_space.transpose() * &e);
            if (e - proj).amax() > 1e-8 {
                return Err(ClassicError::UndeterminedHybrid { contacts: names() });
            }
        }
    }
    let residual = (&ks * &x - &rs).amax();
    if residual > CONTACT_ACCEL_TOL * 1f64.max(rs.amax()) || !residual.is_finite() {
        return Err(ClassicError::UnsupportedBase {
            contacts: names(),
            residual,
        });
    }
    Ok((
        x.rows(0, n_t).into_owned(),
        x.rows(n_t, x.len() - n_t).into_owned(),
    ))
}
