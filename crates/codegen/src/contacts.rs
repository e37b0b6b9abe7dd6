//! Rigid contacts on symbolic values: the closure factors of `DynamicsGraph::with_contacts`
//! (each contact a fixed loop joint from the world onto the contact link's body `b`, frame
//! `C` = the link frame, `link_pose` constant; see `fgdyn_dynamics::loops`), filled as
//! `DynamicsGraph::fill_loops` fills them.
//!
//! * Closure (5) of contact `k`: `S Ad(C_T_b) V̇_b = S rhs6`, with `rhs6 = 0` for a 6d contact
//!   (`S = I`, the link frame's spatial acceleration held) and `rhs6 = −[0; ω_C × v_C]` for a
//!   point (`S` the 3 translational rows: the origin's classical acceleration `v̇ + ω × v`
//!   held), `V_C = Ad(C_T_b) V_b`. The block `S Ad(C_T_b)` is a constant of the robot.
//! * The contact wrench `Floop[k]` (the wrench the world applies about `C`'s origin in `C`'s
//!   axes: `[m; f]`, a point's force `f` alone) enters body `b`'s wrench balance (6) as
//!   `−Ad(C_T_b)ᵀ Floop[k]` (a point: the last 3 columns), also constant.
//!
//! The world is the closure's parent side, so no world pose enters the rows: only gravity
//! does. The fill keeps `V̇_i − [0; g_i]` (the fictitious base acceleration `[0; −g]`, see
//! `crate::fill`), so the closure's right-hand side loses `S Ad(C_T_b) [0; g_b] = S [0; g_C]`,
//! `g_C = R_bCᵀ g_b` the world's gravity in `C` — the same as a world side that accelerates at
//! `[0; −g]` (its `Ad(C_T_w) V̇_w` on the right-hand side, as `fill_loops` adds the base
//! acceleration). `Floop`, `τ` and `q̈` are unchanged.
//!
//! The generated solver writes `Floop[k]` of every contact, in the order of the contacts,
//! into its `contacts` array: a point's force (3), a 6d contact's `[moment; force]` (6), in
//! the link's axes about the link origin (`fgdyn_model::ContactFrame::Link`).

use crate::expr::{Tape, E};
use crate::fill::{
    add3, block_of, const_m3, const_v3, cross, mat_mul, mat_tr_vec, mat_vec, snap, sub3, Filled, V3,
};
use crate::CodegenError;
use fgdyn_dynamics::{DynamicsGraph, FactorRole, LoopSpec, PlaneMode};
use fgdyn_elim::{FactorId, VarId};

/// One rigid contact of the graph.
pub struct ContactVars {
    /// The loop index `k`.
    pub k: usize,
    /// `Floop[k]` (3 for a point, 6 for a 6d contact).
    pub wrench: VarId,
    /// Its dimension.
    pub dim: usize,
}

/// The contacts of `g` (its loops that are rigid contacts, [`is_contact`]: closures
/// to the world, fixed, world on the parent side, point or 6d, after the robot's own
/// loop-closing joints), with one of q̈ and τ given everywhere. The other loops are the
/// loop-closing joints of [`crate::loops`].
pub fn contacts(g: &DynamicsGraph) -> Result<Vec<ContactVars>, CodegenError> {
    let mut out = Vec::new();
    for (k, spec) in g.loop_specs().enumerate() {
        if !is_contact(g, k, spec) {
            continue;
        }
        let (wrench, _, _) = g.loop_vars(k);
        out.push(ContactVars {
            k,
            wrench,
            dim: g.graph().var_dim(wrench),
        });
    }
    Ok(out)
}

/// Whether loop `k` of `g` is a rigid contact (a fixed closure from the world onto a body,
/// point or 6d, not one of the robot's own loop-closing joints): this module generates it
/// (`crate::loops` the others).
pub fn is_contact(g: &DynamicsGraph, k: usize, spec: &LoopSpec) -> bool {
    k >= g.robot().loop_joints.len()
        && spec.is_world_fixed()
        && spec.parent.is_none()
        && spec.child.is_some()
        && matches!(spec.plane, PlaneMode::Point | PlaneMode::Spatial)
}

/// The factor of `role`, if it is in the graph.
pub(crate) fn factor(g: &DynamicsGraph, role: FactorRole) -> Option<FactorId> {
    (0..g.graph().num_factors())
        .map(FactorId)
        .find(|&f| g.factor_role(f) == role)
}

/// Writes the contacts' blocks and right-hand sides into `filled.values` (see the module
/// docs).
pub fn fill_contacts(
    t: &mut Tape,
    g: &DynamicsGraph,
    cs: &[ContactVars],
    filled: &mut Filled,
) -> Result<(), CodegenError> {
    let graph = g.graph();
    let specs: Vec<_> = g.loop_specs().collect();
    for c in cs {
        let spec = specs[c.k];
        let b = spec.child.ok_or_else(|| {
            CodegenError::Internal(format!("contact \"{}\" has no body", spec.name))
        })?;
        let link_pose = spec.child_T_joint;
        let ad = link_pose.inverse().adjoint();
        // The rows of S: the translational ones for a point, all 6 for a 6d contact.
        let sel: Vec<usize> = match c.dim {
            3 => vec![3, 4, 5],
            _ => (0..6).collect(),
        };
        // −Ad(C_T_b)ᵀ on Floop[k] in body b's (6), column-major 6 × dim: column i is row
        // sel[i] of Ad.
        let wf = g.factors_of(b)[1];
        let r = block_of(graph, wf, c.wrench)?;
        for (i, &s) in sel.iter().enumerate() {
            for row in 0..6 {
                filled.values[r.start + row + 6 * i] = E::C(snap(-ad[(s, row)]));
            }
        }
        if let (Some(f), Some(mu)) = (
            factor(g, FactorRole::ContactMinNorm(c.k)),
            graph.var("mu[0]"),
        ) {
            // λ_k − S Ad(C_T_0) μ = 0: the block −S Ad(C_T_0) on μ, C_T_0 = (Rᵀ, −Rᵀ p) with
            // (R, p) = 0_T_C = 0_T_b · b_T_C; Ad(C_T_0) = [Rᵀ 0; −Rᵀ [p] Rᵀ].
            let (rb, pb) = filled.base_pose[b];
            let rc = const_m3(&link_pose.rot);
            let rot = mat_mul(t, &rb, &rc);
            let rp = mat_vec(t, &rb, &const_v3(&link_pose.trans));
            let p = add3(t, &pb, &rp);
            let r = block_of(graph, f, mu)?;
            let d = sel.len();
            for (i, &s) in sel.iter().enumerate() {
                for col in 0..3 {
                    // Row s of Ad(C_T_0): s < 3: [Rᵀ e_s-row, 0]; s ≥ 3: [−(Rᵀ [p])_row, Rᵀ_row].
                    let (left, right) = match s {
                        0..=2 => (rot[col][s], E::C(0.0)),
                        _ => {
                            let row = s - 3;
                            // (Rᵀ [p])[row][col] = Σ_m R[m][row] [p][m][col].
                            let rt_row = [rot[0][row], rot[1][row], rot[2][row]];
                            let p_col = skew_col(t, &p, col);
                            let x = t.dot(&rt_row, &p_col);
                            (t.neg(x), rot[col][row])
                        }
                    };
                    filled.values[r.start + i + d * col] = t.neg(left);
                    filled.values[r.start + i + d * (3 + col)] = t.neg(right);
                }
            }
        }
        let Some(f) = factor(g, FactorRole::Closure(c.k)) else {
            continue;
        };
        // S Ad(C_T_b) on V̇_b, column-major dim × 6.
        let r = block_of(graph, f, g.twist_accel_vars()[b])?;
        let d = sel.len();
        for (i, &s) in sel.iter().enumerate() {
            for col in 0..6 {
                filled.values[r.start + i + d * col] = E::C(snap(ad[(s, col)]));
            }
        }
        // Right-hand side: S (rhs6 − [0; g_C]).
        let rot = const_m3(&link_pose.rot);
        let g_c = mat_tr_vec(t, &rot, &filled.gravity_body[b]);
        let mut lin = [t.neg(g_c[0]), t.neg(g_c[1]), t.neg(g_c[2])];
        if d == 3 {
            // V_C = [Rᵀ ω_b; Rᵀ (v_b − p × ω_b)], (R, p) = link_pose; − ω_C × v_C.
            let (w, v) = filled.twist[b];
            let w_c = mat_tr_vec(t, &rot, &w);
            let pxw = cross(t, &const_v3(&link_pose.trans), &w);
            let dv = sub3(t, &v, &pxw);
            let v_c = mat_tr_vec(t, &rot, &dv);
            let wv = cross(t, &w_c, &v_c);
            lin = sub3(t, &lin, &wv);
        }
        let rhs = graph.rhs_range(f).start;
        let (ang, at) = if d == 3 { (0, rhs) } else { (3, rhs + 3) };
        for k in 0..ang {
            filled.values[rhs + k] = E::C(0.0);
        }
        filled.values[at..at + 3].copy_from_slice(&lin);
    }
    Ok(())
}

/// Column `c` of `[p]` (the cross-product matrix): `p × e_c`.
fn skew_col(t: &mut Tape, p: &V3, c: usize) -> V3 {
    let mut e = [E::C(0.0); 3];
    e[c] = E::C(1.0);
    cross(t, p, &e)
}
