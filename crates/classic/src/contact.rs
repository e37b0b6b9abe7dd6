//! Constrained dynamics with rigid contacts (the classical reference of issue 14), for a fixed
//! base and a free-flyer. The contacts are `fgdyn_model::Contact`s; vectors are laid out as
//! [`Robot::joint_layout`] (Pinocchio's conventions at the interface, see
//! `fgdyn_model::floating`).
//!
//! **Constraint rows**, stacked in the order of the contacts (`m` rows in all), `J` (m × nv) and
//! `γ = J̇ q̇` (the contacts' acceleration at `q̈ = 0`), so that a contact holds when
//!
//! ```text
//! J q̈ + γ = 0                                                    (C1)
//! ```
//!
//! * point contact (3 rows): the linear acceleration of the link frame's origin in **world
//!   axes** (Pinocchio's `LOCAL_WORLD_ALIGNED` 3D contact), its **classical** acceleration
//!   `p̈ = R (v̇ + ω × v)` with `V_link = [ω; v]` the link's body twist and `R` its world
//!   orientation;
//! * 6d contact (6 rows): the spatial acceleration of the link frame in **its own axes**
//!   (`LOCAL`), Pinocchio's order `[linear; angular]`: `V̇_link = Ad(link_T_body) V̇_body`.
//!
//! Column `k` of a link's body Jacobian is `Ad(link_T_body_k) A_k` for every joint `k` on the
//! path from the root to the link (zero elsewhere); with a floating base the root's 6 columns
//! are `Ad(link_T_base) [v; ω]`-unit twists (linear first, as `q̇_root`).
//!
//! **Dynamics** with `λ` the contact forces/wrenches the environment applies (Pinocchio's rows:
//! point = the force in world axes; 6d = `[force; moment]` in link axes about the link origin):
//!
//! ```text
//! M q̈ + h = τ + Jᵀ λ,        h = C q̇ + g − Σ Jₑᵀ F_ext             (C2)
//! ```
//!
//! * [`forward_contacts`]: `τ` given (nv; a floating base's 6 root entries are the wrench applied
//!   to it, 0 for an unactuated base) → `q̈`, `λ`: the exact solution of the KKT system
//!   (C1)–(C2), by the Schur complement: `q̈₀ = M⁻¹ (τ − h)`, `(J M⁻¹ Jᵀ) λ = −γ − J q̈₀`,
//!   `q̈ = q̈₀ + M⁻¹ Jᵀ λ` (C3) (dense Cholesky factorisations of `M` and `J M⁻¹ Jᵀ`), plus
//!   one step of iterative refinement on the residuals of (C1)–(C2). A rank-deficient `J`
//!   (contacts constraining dependent motions) is an error naming the contacts.
//! * [`inverse_contacts`]: `q̈` given (it must satisfy (C1), to [`CONTACT_ACCEL_TOL`]) → `τ`,
//!   `λ`, with `M q̈ + h` by RNEA. The root is unactuated (`τ_root = 0`): `λ` is the
//!   **minimum-norm** solution (Σ|f|² + |m|², moments about the link origins) of the 6 base rows
//!   `J_bᵀ λ = (M q̈ + h)_b` (C4), then `τ = M q̈ + h − Jᵀ λ` (C5) on the joints. An error when
//!   the base rows have no solution (the contacts cannot supply the wrench the base needs).
//!   **Fixed base**: there are no unactuated rows, so `λ` is not determined by the dynamics;
//!   the minimum-norm rule gives `λ = 0` and `τ` = RNEA (the environment is not asked to push;
//!   forward dynamics of that `τ` returns the same `q̈` and `λ = 0`).
//! * [`hybrid_contacts`]: q̈ known on some joints, τ on the others (C6)–(C7): the KKT system
//!   on the τ-known joints.
//!
//! The wrenches are also returned in fgdyn's output convention ([`ContactSolution::wrenches`]):
//! point = the force (3), 6d = `[moment; force]` (6), in each contact's `frame`.

use crate::floating::check_nv;
use crate::passes::kinematics_pass;
use crate::{
    crba_into, mass_matrix_ff, rnea_ff_into, rnea_into, ClassicError, Data, Gravity, SolveInto,
};
use fgdyn_model::floating::{twist_from_v, ROOT_NQ, ROOT_NV};
use fgdyn_model::{Contact, ContactFrame, ContactKind, Robot};
use fgdyn_spatial::{angular, linear, Pose, Twist, Vec3, Vec6, Wrench};
use nalgebra::{DMatrix, DVector};

mod hybrid;
pub use hybrid::hybrid_contacts;

/// Singular values of at most this times the largest count as zero (rank tests).
pub const CONTACT_RANK_TOL: f64 = 1e-9;
/// How far `J q̈ + γ` may be from 0 in [`inverse_contacts`], relative to
/// `max(1, |J|∞ |q̈|∞, |γ|∞)`.
pub const CONTACT_ACCEL_TOL: f64 = 1e-8;

/// The contact rows at a state: `J` (m × nv), `γ = J̇ q̇` (m) and each contact link's world pose.
#[derive(Clone, Debug)]
pub struct ContactJacobian {
    /// Stacked constraint rows (C1), in the order of the contacts.
    pub j: DMatrix<f64>,
    /// `J̇ q̇`: the contacts' acceleration at `q̈ = 0`.
    pub gamma: DVector<f64>,
    /// `world_T_link` of every contact.
    pub world_T_link: Vec<Pose>,
    /// First row of each contact.
    pub row: Vec<usize>,
}

/// The solution of a problem with contacts.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactSolution {
    /// Every acceleration (nv).
    pub qdd: Vec<f64>,
    /// Every generalized force (nv; an unactuated root's entries are 0).
    pub tau: Vec<f64>,
    /// `λ` in Pinocchio's rows (point: force, world axes; 6d: `[force; moment]`, link axes).
    pub lambda: Vec<f64>,
    /// Per contact, fgdyn's convention: point = force (3), 6d = `[moment; force]` (6), in the
    /// contact's `frame` (link: link axes about the link origin; world: world axes about the
    /// world origin).
    pub wrenches: Vec<Vec<f64>>,
}

/// The q̇-layout offset of the 1-DoF joints (6 with a floating base).
fn joint_offset(robot: &Robot) -> usize {
    if robot.floating_base.is_some() {
        ROOT_NV
    } else {
        0
    }
}

/// Checks `q` (nq), the nv-vectors and that the contacts belong to this robot; returns
/// `world_T_base` (identity for a fixed base).
fn check_state(
    robot: &Robot,
    q: &[f64],
    vectors: &[(&str, &[f64])],
    contacts: &[Contact],
) -> Result<Pose, ClassicError> {
    let (world_T_base, _) = robot.split_q(q)?;
    for (what, v) in vectors {
        if robot.floating_base.is_some() {
            check_nv(robot, what, v)?;
        } else {
            robot.check_vector(what, v)?;
        }
    }
    for c in contacts {
        let ok = c.body < robot.dof() || (c.body == robot.dof() && robot.floating_base.is_some());
        if !ok {
            return Err(ClassicError::ForeignContact {
                link: c.link.clone(),
                robot: robot.name.clone(),
            });
        }
    }
    Ok(world_T_base)
}

/// Pass 1: `parent_T_body`, twists `V_i` and `c_i` ([`kinematics_pass`]); the body poses in the
/// base frame `base_T_body_i`; the twist accelerations at `q̈ = 0` without gravity,
/// `V̇⁰_i = Ad(T_{i,p}) V̇⁰_p + c_i` with `V̇⁰_base = 0`. Returns (`base_T_body`, `V̇⁰`).
fn zero_accel_pass(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
) -> (Vec<Pose>, Vec<Twist>) {
    let n = robot.dof();
    let off = joint_offset(robot);
    let base_twist = (off > 0).then(|| twist_from_v(&qd[..ROOT_NV]));
    let q_joints = &q[if off > 0 { ROOT_NQ } else { 0 }..];
    kinematics_pass(robot, data, q_joints, &qd[off..], base_twist.as_ref());
    let mut base_T_body = vec![Pose::identity(); n];
    let mut accel0 = vec![Twist::zeros(); n];
    for (i, joint) in robot.joints.iter().enumerate() {
        let (parent_pose, parent_accel) = match joint.parent {
            None => (Pose::identity(), Twist::zeros()),
            Some(p) => (base_T_body[p], accel0[p]),
        };
        base_T_body[i] = parent_pose.compose(&data.parent_T_body[i]);
        accel0[i] = data.parent_T_body[i].inv_act_twist(&parent_accel) + data.bias_accel[i];
    }
    (base_T_body, accel0)
}

/// The contact rows `J`, `γ` (C1) at `(q, q̇)` (`q`: nq entries, `q̇`: nv).
pub fn contact_jacobian(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    contacts: &[Contact],
) -> Result<ContactJacobian, ClassicError> {
    let world_T_base = check_state(robot, q, &[("qd", qd)], contacts)?;
    Ok(contact_rows(robot, data, &world_T_base, q, qd, contacts))
}

/// Pass 2: each contact's rows of `J` and `γ` (inputs checked).
fn contact_rows(
    robot: &Robot,
    data: &mut Data,
    world_T_base: &Pose,
    q: &[f64],
    qd: &[f64],
    contacts: &[Contact],
) -> ContactJacobian {
    let (nv, off) = (robot.nv(), joint_offset(robot));
    let (base_T_body, accel0) = zero_accel_pass(robot, data, q, qd);
    let rows: usize = contacts.iter().map(Contact::rows).sum();
    let mut j = DMatrix::zeros(rows, nv);
    let mut gamma = DVector::zeros(rows);
    let mut world_T_link = Vec::with_capacity(contacts.len());
    let mut first = Vec::with_capacity(contacts.len());
    let mut r0 = 0;
    for c in contacts {
        let on_base = c.body == robot.dof();
        let (base_T_link, twist, accel) = if on_base {
            let base_twist = twist_from_v(&qd[..ROOT_NV]);
            (
                c.body_T_link,
                c.body_T_link.inv_act_twist(&base_twist),
                Twist::zeros(),
            )
        } else {
            let b = c.body;
            let to_link = &c.body_T_link;
            (
                base_T_body[b].compose(to_link),
                to_link.inv_act_twist(&data.twist[b]),
                to_link.inv_act_twist(&accel0[b]),
            )
        };
        let w_T_l = world_T_base.compose(&base_T_link);
        // The link's body-Jacobian columns (6 × nv), [ω; v] in link axes.
        let mut cols: Vec<(usize, Vec6)> = Vec::new();
        if off > 0 {
            for k in 0..ROOT_NV {
                let mut e = [0.0; ROOT_NV];
                e[k] = 1.0;
                cols.push((k, base_T_link.inv_act_twist(&twist_from_v(&e))));
            }
        }
        let mut k = (!on_base).then_some(c.body);
        while let Some(i) = k {
            let link_T_body = base_T_link.inv_compose(&base_T_body[i]);
            cols.push((off + i, link_T_body.act_twist(&robot.joints[i].screw_axis)));
            k = robot.joints[i].parent;
        }
        match c.kind {
            ContactKind::Point => {
                let rot = &w_T_l.rot;
                for (col, s) in &cols {
                    let lin = rot * linear(s);
                    for r in 0..3 {
                        j[(r0 + r, *col)] = lin[r];
                    }
                }
                // Classical acceleration of the origin: R (v̇ + ω × v).
                let a = rot * (linear(&accel) + angular(&twist).cross(&linear(&twist)));
                for r in 0..3 {
                    gamma[r0 + r] = a[r];
                }
            }
            ContactKind::SixD => {
                for (col, s) in &cols {
                    for r in 0..3 {
                        j[(r0 + r, *col)] = s[3 + r];
                        j[(r0 + 3 + r, *col)] = s[r];
                    }
                }
                for r in 0..3 {
                    gamma[r0 + r] = accel[3 + r];
                    gamma[r0 + 3 + r] = accel[r];
                }
            }
        }
        world_T_link.push(w_T_l);
        first.push(r0);
        r0 += c.rows();
    }
    ContactJacobian {
        j,
        gamma,
        world_T_link,
        row: first,
    }
}

/// `M(q)` (nv × nv) and `h = C q̇ + g − Σ Jₑᵀ F_ext` (nv) for either base.
fn mass_and_bias(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<(DMatrix<f64>, DVector<f64>), ClassicError> {
    let nv = robot.nv();
    let zeros = vec![0.0; nv];
    let mut h = vec![0.0; nv];
    let m = if robot.floating_base.is_some() {
        rnea_ff_into(robot, data, q, qd, &zeros, gravity, ext, &mut h)?;
        mass_matrix_ff(robot, q)?
    } else {
        rnea_into(robot, data, q, qd, &zeros, gravity, ext, &mut h)?;
        crba_into(robot, data, q)?;
        data.mass_matrix.clone()
    };
    Ok((m, DVector::from_vec(h)))
}

/// The rank of the rows of `J` of the contacts `set` (singular values above
/// [`CONTACT_RANK_TOL`] times the largest).
fn rank_of(contacts: &[Contact], cj: &ContactJacobian, set: &[usize]) -> (usize, usize) {
    let rows: usize = set.iter().map(|&k| contacts[k].rows()).sum();
    if rows == 0 {
        return (0, 0);
    }
    let mut m = DMatrix::zeros(rows, cj.j.ncols());
    let mut at = 0;
    for &k in set {
        let n = contacts[k].rows();
        m.rows_mut(at, n).copy_from(&cj.j.rows(cj.row[k], n));
        at += n;
    }
    let sv = m.svd(false, false).singular_values;
    let max = sv.max();
    (
        sv.iter().filter(|&&s| s > CONTACT_RANK_TOL * max).count(),
        rows,
    )
}

/// `None` when `J` has full row rank; else the error naming the contacts involved: the first
/// contact `k` whose rows add less than their number to the rank of the contacts before it,
/// and those before it without which the rest is independent (all before it when no single
/// one is).
fn rank_error(contacts: &[Contact], cj: &ContactJacobian) -> Option<ClassicError> {
    let all: Vec<usize> = (0..contacts.len()).collect();
    let (full, total) = rank_of(contacts, cj, &all);
    if full == total {
        return None;
    }
    let k = (0..contacts.len()).find(|&k| {
        let (r, rows) = rank_of(contacts, cj, &all[..=k]);
        r < rows
    })?;
    let mut involved: Vec<usize> = (0..k)
        .filter(|&j| {
            let rest: Vec<usize> = (0..=k).filter(|&i| i != j).collect();
            let (r, rows) = rank_of(contacts, cj, &rest);
            r == rows
        })
        .collect();
    if involved.is_empty() {
        involved = (0..k).collect();
    }
    involved.push(k);
    let names: Vec<String> = involved
        .iter()
        .map(|&i| format!("\"{}\" ({})", contacts[i].link, contacts[i].kind.name()))
        .collect();
    Some(ClassicError::RankDeficientContacts {
        contacts: names.join(", "),
        rank: full,
        rows: total,
    })
}

/// Forward dynamics with contacts: `τ` (nv) → `q̈`, `λ` by the KKT system (C1)–(C3). See the
/// module docs.
#[allow(clippy::too_many_arguments)]
pub fn forward_contacts(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    contacts: &[Contact],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<ContactSolution, ClassicError> {
    let world_T_base = check_state(robot, q, &[("qd", qd), ("tau", tau)], contacts)?;
    let (m, h) = mass_and_bias(robot, data, q, qd, gravity, ext)?;
    let cj = contact_rows(robot, data, &world_T_base, q, qd, contacts);
    let force = DVector::from_column_slice(tau) - &h;
    let (qdd, lambda) = kkt_solve(contacts, &cj, &m, &cj.j, &force, &(-&cj.gamma))?;
    finish(robot, contacts, &cj, qdd.as_slice(), tau.to_vec(), lambda)
}

/// The KKT system `[M −Jᵀ; J 0] [q̈; λ] = [f; g]` by (C3) (Cholesky of `M` and of the Schur
/// complement `J M⁻¹ Jᵀ`) and one step of iterative refinement. `J` may be the columns of `cj.j`
/// of the joints whose q̈ is solved; a rank-deficient `J` is the error naming the contacts.
fn kkt_solve(
    contacts: &[Contact],
    cj: &ContactJacobian,
    m: &DMatrix<f64>,
    j: &DMatrix<f64>,
    f: &DVector<f64>,
    g: &DVector<f64>,
) -> Result<(DVector<f64>, DVector<f64>), ClassicError> {
    let restricted = ContactJacobian {
        j: j.clone(),
        ..cj.clone()
    };
    if let Some(e) = rank_error(contacts, &restricted) {
        return Err(e);
    }
    let chol = m
        .clone()
        .cholesky()
        .ok_or(ClassicError::NotPositiveDefinite)?;
    // (C3): q̈₀ = M⁻¹ f; S = J M⁻¹ Jᵀ; S λ = g − J q̈₀; q̈ = q̈₀ + M⁻¹ Jᵀ λ.
    let minv_jt = chol.solve(&j.transpose());
    let schur = (j * &minv_jt).cholesky().ok_or_else(|| {
        rank_error(contacts, &restricted).unwrap_or(ClassicError::NotPositiveDefinite)
    })?;
    let solve = |r1: &DVector<f64>, r2: &DVector<f64>| {
        let a0 = chol.solve(r1);
        let lambda = schur.solve(&(r2 - j * &a0));
        (a0 + &minv_jt * &lambda, lambda)
    };
    let (mut qdd, mut lambda) = solve(f, g);
    // One step of iterative refinement on the residuals of (C2) and (C1).
    let r1 = f + j.transpose() * &lambda - m * &qdd;
    let r2 = g - j * &qdd;
    let (dq, dl) = solve(&r1, &r2);
    qdd += dq;
    lambda += dl;
    Ok((qdd, lambda))
}

/// The RNEA of `robot`'s base (`M q̈ + h`, nv): [`rnea_ff_into`] or [`rnea_into`].
fn rnea_nv(robot: &Robot) -> SolveInto {
    if robot.floating_base.is_some() {
        rnea_ff_into
    } else {
        rnea_into
    }
}

/// Inverse dynamics with contacts: `q̈` (nv, satisfying (C1)) → `τ`, `λ` by (C4)–(C5) (minimum-
/// norm `λ` on a floating base, `λ = 0` on a fixed base). See the module docs.
#[allow(clippy::too_many_arguments)]
pub fn inverse_contacts(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    contacts: &[Contact],
    gravity: &Gravity,
    ext: Option<&[Wrench]>,
) -> Result<ContactSolution, ClassicError> {
    let world_T_base = check_state(robot, q, &[("qd", qd), ("qdd", qdd)], contacts)?;
    // M q̈ + h by one RNEA pass.
    let mut rhs = vec![0.0; robot.nv()];
    rnea_nv(robot)(robot, data, q, qd, qdd, gravity, ext, &mut rhs)?;
    let rhs = DVector::from_vec(rhs);
    let cj = contact_rows(robot, data, &world_T_base, q, qd, contacts);
    check_contact_accel(contacts, &cj, &DVector::from_column_slice(qdd))?;
    let lambda = if robot.floating_base.is_some() {
        base_rows_min_norm(contacts, &cj, &rhs)?
    } else {
        DVector::zeros(cj.j.nrows())
    };
    // (C5): τ = M q̈ + h − Jᵀ λ; the unactuated root's residual is below the tolerance: 0.
    let mut tau = rhs - cj.j.transpose() * &lambda;
    for t in tau.iter_mut().take(joint_offset(robot)) {
        *t = 0.0;
    }
    finish(robot, contacts, &cj, qdd, tau.as_slice().to_vec(), lambda)
}

/// (C1) at the given `q̈`: an error naming the contact with the largest violation.
fn check_contact_accel(
    contacts: &[Contact],
    cj: &ContactJacobian,
    a: &DVector<f64>,
) -> Result<(), ClassicError> {
    let r = &cj.j * a + &cj.gamma;
    let scale = 1f64.max(cj.j.amax() * a.amax()).max(cj.gamma.amax());
    let (mut worst, mut at) = (0.0f64, 0);
    for (k, c) in contacts.iter().enumerate() {
        let v = r.rows(cj.row[k], c.rows()).amax();
        if v > worst {
            (worst, at) = (v, k);
        }
    }
    if worst > CONTACT_ACCEL_TOL * scale || !worst.is_finite() {
        return Err(ClassicError::ContactAccel {
            link: contacts[at].link.clone(),
            violation: worst,
        });
    }
    Ok(())
}

/// (C4): the minimum-norm `λ` of `J_bᵀ λ = (M q̈ + h)_b` by the SVD of `J_bᵀ` (6 × m), singular
/// values below [`CONTACT_RANK_TOL`] times the largest dropped; an error when the rows are not
/// satisfied (to 1e-8 relative).
fn base_rows_min_norm(
    contacts: &[Contact],
    cj: &ContactJacobian,
    rhs: &DVector<f64>,
) -> Result<DVector<f64>, ClassicError> {
    let jbt = cj.j.columns(0, ROOT_NV).transpose();
    let b = rhs.rows(0, ROOT_NV).into_owned();
    let m = jbt.ncols();
    if m == 0 {
        if b.amax() > CONTACT_ACCEL_TOL * 1f64.max(rhs.amax()) {
            return Err(ClassicError::UnsupportedBase {
                contacts: "none".into(),
                residual: b.amax(),
            });
        }
        return Ok(DVector::zeros(0));
    }
    let svd = jbt.clone().svd(true, true);
    let (u, vt) = (svd.u.as_ref().expect("u"), svd.v_t.as_ref().expect("v_t"));
    let max = svd.singular_values.max();
    let mut lambda = DVector::zeros(m);
    for (k, &s) in svd.singular_values.iter().enumerate() {
        if s > CONTACT_RANK_TOL * max {
            let coef = u.column(k).dot(&b) / s;
            lambda += vt.row(k).transpose() * coef;
        }
    }
    let residual = (&jbt * &lambda - &b).amax();
    if residual > CONTACT_ACCEL_TOL * 1f64.max(b.amax()) || !residual.is_finite() {
        let names: Vec<String> = contacts.iter().map(|c| format!("\"{}\"", c.link)).collect();
        return Err(ClassicError::UnsupportedBase {
            contacts: names.join(", "),
            residual,
        });
    }
    Ok(lambda)
}

/// Checks finiteness and converts `λ` to the output convention.
fn finish(
    robot: &Robot,
    contacts: &[Contact],
    cj: &ContactJacobian,
    qdd: &[f64],
    tau: Vec<f64>,
    lambda: DVector<f64>,
) -> Result<ContactSolution, ClassicError> {
    let joint_of = |k: usize| {
        robot
            .joint_layout()
            .iter()
            .rfind(|s| s.idx_v <= k)
            .map_or_else(|| k.to_string(), |s| s.name.clone())
    };
    for (what, v) in [("qdd", qdd), ("tau", &tau[..])] {
        if let Some(k) = v.iter().position(|x| !x.is_finite()) {
            return Err(ClassicError::Overflow {
                what,
                joint: joint_of(k),
                value: v[k],
            });
        }
    }
    if let Some(k) = lambda.iter().position(|x| !x.is_finite()) {
        let c = cj.row.iter().rposition(|&r| r <= k).unwrap_or(0);
        return Err(ClassicError::ContactOverflow {
            link: contacts[c].link.clone(),
            value: lambda[k],
        });
    }
    let wrenches = contact_wrenches(contacts, &cj.world_T_link, lambda.as_slice());
    Ok(ContactSolution {
        qdd: qdd.to_vec(),
        tau,
        lambda: lambda.as_slice().to_vec(),
        wrenches,
    })
}

/// `λ` (Pinocchio's rows) in fgdyn's output convention, per contact: point = the force (3),
/// 6d = `[moment; force]` (6); with `ContactFrame::Link` in link axes about the link origin,
/// with `ContactFrame::World` in world axes about the world origin (`m_w = R m + p × f_w`).
pub fn contact_wrenches(
    contacts: &[Contact],
    world_T_link: &[Pose],
    lambda: &[f64],
) -> Vec<Vec<f64>> {
    let mut r0 = 0;
    let v3 = |s: &[f64]| Vec3::new(s[0], s[1], s[2]);
    contacts
        .iter()
        .zip(world_T_link)
        .map(|(c, pose)| {
            let l = &lambda[r0..r0 + c.rows()];
            r0 += c.rows();
            match (c.kind, c.frame) {
                (ContactKind::Point, ContactFrame::World) => l.to_vec(),
                (ContactKind::Point, ContactFrame::Link) => {
                    (pose.rot.transpose() * v3(l)).as_slice().to_vec()
                }
                (ContactKind::SixD, frame) => {
                    let w = Wrench::new(l[3], l[4], l[5], l[0], l[1], l[2]);
                    let w = match frame {
                        ContactFrame::Link => w,
                        ContactFrame::World => pose.act_wrench(&w),
                    };
                    w.as_slice().to_vec()
                }
            }
        })
        .collect()
}
