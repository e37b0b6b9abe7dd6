//! Derivatives of the problems the plan's replay cannot differentiate: **redundant actuation**
//! (the minimum-norm torques of soft rows `τ_u = 0`) and loop problems with **more given
//! accelerations than the mobility** (the surplus given q̈ are held by the closure).
//!
//! **Optimality system.** The solve is the equality-constrained least-squares problem
//!
//! ```text
//! min ½ ‖A_s x − b_s‖²   s.t.   A(q) x = b(q, q̇, known)                               (M1)
//! ```
//!
//! (`A_s x = b_s` the soft rows, `τ_u = 0` with weight 1; `A x = b` the hard factors, eqs.
//! 5–7 and the loop factors), whose optimality (KKT) system is
//!
//! ```text
//! [W  Aᵀ] [x]   [A_sᵀ b_s]
//! [A  0 ] [λ] = [b      ],     W = A_sᵀ A_s.                                            (M2)
//! ```
//!
//! Differentiating (M2) with respect to an input `θ` (the soft rows are constant):
//!
//! ```text
//! [W  Aᵀ] [∂x]   [−(∂A)ᵀ λ   ]
//! [A  0 ] [∂λ] = [∂b − (∂A) x].                                                         (M3)
//! ```
//!
//! The lower right-hand side is the column the fill already writes for the replay (parent
//! module); the upper one needs the multipliers `λ` of the hard rows and the transposed action
//! of the linearised factors. `A` depends on `q` only, so `(∂A)ᵀ λ` is zero in the q̇ and known
//! columns; in the column of `q_j` the blocks of `A` that move are (fixed base)
//!
//! ```text
//! (5)_j on V̇_p:      −Ad(T_{j,p})       ∂ = +ad(A_j) Ad(T_{j,p})    → (∂A)ᵀλ[V̇_p] += Ad(T_{j,p})ᵀ ad(A_j)ᵀ λ_(5)j
//! (6)_p on F_j:      Ad(T_{j,p})ᵀ       ∂ = −Ad(T_{j,p})ᵀ ad(A_j)ᵀ → (∂A)ᵀλ[F_j]  −= ad(A_j) Ad(T_{j,p}) λ_(6)p
//! closure on V̇_a:    −S Ad(C_T_a)       ∂ = −S ad(η) Ad(C_T_a)     → (∂A)ᵀλ[V̇_a] −= Ad(C_T_a)ᵀ ad(η)ᵀ Sᵀ λ_cl   (M4)
//! (6)_a on Floop:    Ad(C_T_a)ᵀ         ∂ = Ad(C_T_a)ᵀ ad(η)ᵀ      → (∂A)ᵀλ[Floop] += ad(η) Ad(C_T_a) λ_(6)a
//! ```
//!
//! (`η` the loop's relative pose perturbation of the column, [`super::closures`]; every other
//! block is constant: identities, `G_i`, `A_j`, `Ad(C_T_b)`, `S⊥`). `λ` comes from (M2) itself:
//! with the factorisation of the KKT matrix, the right-hand side `[A_sᵀ b_s − W x*; 0]` has the
//! solution `[0; λ]` exactly when the solve's `x*` is optimal for (M1) — checked (relative
//! `1e-8`), so a mismatch of conventions is an error, never a wrong derivative.
//!
//! **Surplus given accelerations** (more given q̈ than the mobility `m`, [`super::loop_total`]'s
//! independent coordinates `I`, `|I| = m`): they must satisfy the acceleration closure, so
//! they are not free. The convention: the given q̈ of the independent coordinates are the
//! inputs; the surplus ones — the given q̈ of dependent tree joints and every given loop-joint
//! θ̈ — follow the closure. They become unknowns of (M1) (their columns `−∂b/∂q̈_j`, i.e.
//! `−A_j` in (5)_j, `−S A` in a closure; constant), so that the partial derivatives hold
//! `q̈_I` and the known τ while `q̈_D` follows `G q̈ + Ġ q̇ = 0`; the total derivatives along
//! `I` then follow as for every loop problem. The known columns of the surplus joints are
//! zero. A **passive** tree joint (q̈ and τ given, e.g. `LoopProblem::inverse` with some joints
//! not actuated) is allowed here: its τ is held (no column), its q̈ an input (independent) or
//! surplus, and its rows are zero (nothing is solved at it). This needs every independent
//! coordinate's q̈ given (`g − surplus = m`, else an error:
//! choose the independent coordinates among them with
//! [`super::DerivativeWorkspace::set_independent`]).
//!
//! The system is dense (`unknowns + surplus + hard rows` square; loop models are small: the
//! four-bar's is 94), factorised by LU with partial pivoting in buffers sized once per plan
//! ([`KktWorkspace`]); a singular system (dependent hard rows, a minimum-norm solution that is
//! not unique) is [`DynamicsError::Unsupported`].

use super::closures::constrains_q;
use super::{column, screw_axis, DerivativeWorkspace, Derivatives};
use crate::graph::DynamicsPlan;
use crate::DynamicsError;
use fgdyn_elim::{FactorId, FactorKind};
use fgdyn_spatial::{ad_mul, ad_transpose_mul, Twist, Vec6};

/// A pivot below this fraction of the KKT matrix's largest entry is singular.
const SINGULAR_TOL: f64 = 1e-12;
/// The solve's `x*` must be optimal for (M1) to this relative tolerance (module docs).
const OPTIMAL_TOL: f64 = 1e-8;

/// A given acceleration that follows the closure (module docs): tree joint `j`, or loop `k`.
#[derive(Clone, Copy, Debug)]
enum Surplus {
    Tree(usize),
    Loop(usize),
}

/// Buffers of the optimality-system path, sized by [`DynamicsPlan::shape_kkt`] once per plan.
#[derive(Clone, Debug, Default)]
pub(crate) struct KktWorkspace {
    /// Per graph factor: its first row among the hard rows (`usize::MAX` for a soft factor).
    row_of: Vec<usize>,
    hard_rows: usize,
    /// The flat solution's length.
    n_x: usize,
    surplus: Vec<Surplus>,
    /// The KKT matrix (column-major, at most `nk × nk`) and its row pivots.
    kkt: Vec<f64>,
    piv: Vec<usize>,
    /// The right-hand sides, column-major `nk × (k + 1)`, `k` = [`super::rhs_cols`] (the last
    /// the multipliers').
    b: Vec<f64>,
    /// The multipliers of the hard rows.
    lam: Vec<f64>,
    /// The solution's rows `n_x × k`, row-major (as [`fgdyn_elim::RhsWorkspace::solution`]).
    x: Vec<f64>,
}

impl DynamicsPlan {
    /// Sizes `w` for this plan (allocates only when a size changes).
    pub(super) fn shape_kkt(&self, w: &mut KktWorkspace) {
        let g = &self.graph;
        let gg = &g.graph;
        let nv = g.robot.nv();
        if w.row_of.len() != gg.num_factors() {
            w.row_of = vec![usize::MAX; gg.num_factors()];
            let mut r = 0;
            for f in 0..gg.num_factors() {
                if gg.factor_kind(FactorId(f)) == FactorKind::Hard {
                    w.row_of[f] = r;
                    r += gg.factor_rows(FactorId(f));
                }
            }
            w.hard_rows = r;
        }
        w.n_x = gg.solution_len();
        let max_surplus = g.problem.joints.iter().filter(|j| j.qdd_known()).count()
            + (g.loops.iter())
                .filter(|l| l.spec.movable() && l.mode.qdd_known())
                .count();
        let nk = w.n_x + max_surplus + w.hard_rows;
        if w.kkt.len() != nk * nk {
            w.kkt = vec![0.0; nk * nk];
            w.piv = vec![0; nk];
            w.b = vec![0.0; nk * (super::rhs_cols(nv) + 1)];
            w.lam = vec![0.0; w.hard_rows];
            w.x = vec![0.0; w.n_x * super::rhs_cols(nv)];
        }
        w.surplus
            .reserve(max_surplus.saturating_sub(w.surplus.len()));
    }

    /// Solves the `3 nv` right-hand sides in `dws.rhs` (written by the fill and the closure
    /// terms) through the differentiated optimality system (M3) instead of the plan's replay,
    /// and returns the solution rows (row-major `n_x × k`, `k` = [`super::rhs_cols`]). Allocates
    /// nothing (but an error's text).
    pub(super) fn solve_rhs_kkt<'a>(
        &self,
        dws: &'a mut DerivativeWorkspace,
        d: &mut Derivatives,
    ) -> Result<&'a [f64], DynamicsError> {
        let g = &self.graph;
        let gg = &g.graph;
        let (n, nv) = (g.robot.dof(), g.robot.nv());
        let k = super::rhs_cols(nv);
        let kc = k + 1;
        let bad = |why: String| {
            DynamicsError::Unsupported(format!(
                "derivatives of {} on robot \"{}\": {why}",
                g.problem_name(),
                g.robot.name
            ))
        };
        // The surplus given accelerations.
        let given = self.given_accelerations();
        let surplus = g.loops.iter().any(constrains_q) && given > g.mobility;
        if surplus {
            self.choose_independent(&mut dws.closures, d)?;
        }
        let w = &mut dws.closures.kkt;
        w.surplus.clear();
        if surplus {
            for (j, tj) in g.problem.joints.iter().enumerate() {
                if tj.qdd_known() && !d.independent.contains(&j) {
                    w.surplus.push(Surplus::Tree(j));
                }
            }
            for (kk, l) in g.loops.iter().enumerate() {
                if l.spec.movable() && l.mode.qdd_known() {
                    w.surplus.push(Surplus::Loop(kk));
                }
            }
            if given as usize != w.surplus.len() + d.independent.len() {
                return Err(bad(format!(
                    "with more given accelerations ({given}) than the mobility ({}), every \
                     independent coordinate {:?} needs its q̈ given (choose them among the \
                     joints with given q̈: DerivativeWorkspace::set_independent)",
                    d.independent.len(),
                    d.independent
                )));
            }
        }
        let (n_x, na) = (w.n_x, w.n_x + w.surplus.len());
        let nk = na + w.hard_rows;
        let kkt = &mut w.kkt[..nk * nk];
        kkt.fill(0.0);
        let b = &mut w.b[..nk * kc];
        b.fill(0.0);
        let values = &dws.ws.values;
        // (M2): A, Aᵀ and W = A_sᵀ A_s, A_sᵀ b_s (in the multipliers' column kc − 1).
        let lam_col = (kc - 1) * nk;
        for f in (0..gg.num_factors()).map(FactorId) {
            let rows = gg.factor_rows(f);
            let hard = gg.factor_kind(f) == FactorKind::Hard;
            for (k1, (v1, _)) in gg.factor_blocks(f).enumerate() {
                let a1 = &values[gg.block_range(f, k1)];
                let o1 = gg.var_offset(v1);
                if hard {
                    let r0 = na + w.row_of[f.0];
                    for c in 0..gg.var_dim(v1) {
                        for r in 0..rows {
                            let v = a1[r + c * rows];
                            kkt[(o1 + c) * nk + r0 + r] += v;
                            kkt[(r0 + r) * nk + o1 + c] += v;
                        }
                    }
                    continue;
                }
                let bs = &values[gg.rhs_range(f)];
                for c1 in 0..gg.var_dim(v1) {
                    for r in 0..rows {
                        b[lam_col + o1 + c1] += a1[r + c1 * rows] * bs[r];
                    }
                }
                for (k2, (v2, _)) in gg.factor_blocks(f).enumerate() {
                    let a2 = &values[gg.block_range(f, k2)];
                    let o2 = gg.var_offset(v2);
                    for c1 in 0..gg.var_dim(v1) {
                        for c2 in 0..gg.var_dim(v2) {
                            let s: f64 = (0..rows)
                                .map(|r| a1[r + c1 * rows] * a2[r + c2 * rows])
                                .sum();
                            kkt[(o2 + c2) * nk + o1 + c1] += s;
                        }
                    }
                }
            }
        }
        // The surplus columns: −∂b/∂q̈_j (the known column, then zeroed: not a free input) or
        // −S A of a loop's closure.
        for (si, sp) in w.surplus.iter().enumerate() {
            let col = n_x + si;
            match *sp {
                Surplus::Tree(j) => {
                    for f in (0..gg.num_factors()).map(FactorId) {
                        if w.row_of[f.0] == usize::MAX {
                            continue;
                        }
                        let r0 = na + w.row_of[f.0];
                        let blk = dws.rhs.rhs_mut(f);
                        for r in 0..gg.factor_rows(f) {
                            let v = -blk[r * k + column(2, j, nv)];
                            blk[r * k + column(2, j, nv)] = 0.0;
                            kkt[col * nk + r0 + r] = v;
                            kkt[(r0 + r) * nk + col] = v;
                        }
                    }
                }
                Surplus::Loop(kk) => {
                    let l = &g.loops[kk];
                    if let Some(f) = l.closure {
                        let r0 = na + w.row_of[f.0];
                        for (r, srow) in l.rows.sel.iter().enumerate() {
                            let v = -srow.dot(&l.spec.screw_axis);
                            kkt[col * nk + r0 + r] = v;
                            kkt[(r0 + r) * nk + col] = v;
                        }
                    }
                }
            }
        }
        // The multipliers' right-hand side [A_sᵀ b_s − W x*; 0] (W has no surplus columns).
        let x_star = &dws.ws.solution;
        for i in 0..n_x {
            let wx: f64 = (0..n_x).map(|c| kkt[c * nk + i] * x_star[c]).sum();
            b[lam_col + i] -= wx;
        }
        lu_in_place(kkt, nk, &mut w.piv[..nk]).map_err(|ratio| {
            bad(format!(
                "the minimum-norm problem's optimality system is singular (pivot {ratio:.1e} \
                 of its largest entry): dependent hard rows or a minimum-norm solution that is \
                 not unique"
            ))
        })?;
        lu_solve(kkt, nk, &w.piv[..nk], &mut b[lam_col..lam_col + nk]);
        let (y, lam) = b[lam_col..lam_col + nk].split_at(na);
        let scale = x_star.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let off = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if off > OPTIMAL_TOL * scale {
            return Err(bad(format!(
                "the solve is not the minimum-norm solution with the surplus given \
                 accelerations free ({off:.1e} off, relative to {scale:.1e})"
            )));
        }
        w.lam.copy_from_slice(lam);
        // (M3): the lower blocks are the fill's columns, the upper −(∂A)ᵀ λ of (M4).
        for f in (0..gg.num_factors()).map(FactorId) {
            if w.row_of[f.0] == usize::MAX {
                continue;
            }
            let r0 = na + w.row_of[f.0];
            let blk = dws.rhs.rhs_mut(f);
            for r in 0..gg.factor_rows(f) {
                for c in 0..k {
                    b[c * nk + r0 + r] = blk[r * k + c];
                }
            }
        }
        let lam6 = |f: FactorId| {
            let r = w.row_of[f.0];
            Twist::from_column_slice(&w.lam[r..r + 6])
        };
        let mut sub = |c: usize, var: fgdyn_elim::VarId, v: &Vec6| {
            let (o, dim) = (gg.var_offset(var), gg.var_dim(var));
            for r in 0..dim {
                b[column(0, c, nv) * nk + o + r] -= v[6 - dim + r];
            }
        };
        for j in 0..n {
            let fj = &self.layout.fill[j];
            let Some(p) = fj.parent else { continue };
            let (axis, t) = (screw_axis(fj), &dws.ws.parent_T_body[j]);
            let l5 = lam6(g.accel_factor[j]);
            sub(
                j,
                g.twist_accel[p],
                &t.act_wrench(&ad_transpose_mul(&axis, &l5)),
            );
            let l6 = lam6(g.wrench_factor[p]);
            sub(j, g.wrench[j], &(-ad_mul(&axis, &t.inv_act_twist(&l6))));
        }
        for (kk, l) in g.loops.iter().enumerate() {
            let Some(a) = l.spec.parent else { continue };
            let ad_ca = dws.closures.lin[kk].ad_ca;
            for c in 0..nv {
                let eta = dws.closures.eta[kk * nv + c];
                if let Some(f) = l.closure {
                    let r0 = w.row_of[f.0];
                    let mut sl = Vec6::zeros();
                    for (r, srow) in l.rows.sel.iter().enumerate() {
                        sl += srow * w.lam[r0 + r];
                    }
                    let v = -(ad_ca.transpose() * ad_transpose_mul(&eta, &sl));
                    sub(c, g.twist_accel[a], &v);
                }
                let v = ad_mul(&eta, &(ad_ca * lam6(g.wrench_factor[a])));
                sub(c, l.wrench, &v);
            }
        }
        for c in 0..k {
            lu_solve(kkt, nk, &w.piv[..nk], &mut b[c * nk..(c + 1) * nk]);
        }
        for s in 0..n_x {
            for c in 0..k {
                w.x[s * k + c] = b[c * nk + s];
            }
        }
        Ok(&w.x)
    }
}

impl DynamicsPlan {
    /// Zeroes the rows of the passive tree joints (q̈ and τ given: nothing solved; their τ is
    /// held, their q̈ an input or, when surplus, following the closure).
    pub(super) fn zero_passive_rows(&self, d: &mut Derivatives) {
        let ov = self.graph.robot.nv() - self.graph.robot.dof();
        for (i, j) in self.graph.problem.joints.iter().enumerate() {
            if *j == crate::TreeJoint::Passive {
                for m in [
                    &mut d.d_solved_d_q,
                    &mut d.d_solved_d_qd,
                    &mut d.d_solved_d_known,
                ] {
                    m.row_mut(ov + i).fill(0.0);
                }
            }
        }
    }
}

/// LU with partial pivoting of the column-major `n × n` matrix `a`, in place (`L` unit lower
/// below the diagonal, `U` on and above; row `kk` swapped with `piv[kk]` at step `kk`). Returns
/// the offending pivot's ratio to the largest entry when one is below [`SINGULAR_TOL`].
fn lu_in_place(a: &mut [f64], n: usize, piv: &mut [usize]) -> Result<(), f64> {
    let scale = a.iter().fold(f64::MIN_POSITIVE, |m, v| m.max(v.abs()));
    for kk in 0..n {
        let (mut p, mut best) = (kk, 0.0);
        for i in kk..n {
            let v = a[kk * n + i].abs();
            if v > best {
                (p, best) = (i, v);
            }
        }
        if best <= SINGULAR_TOL * scale {
            return Err(best / scale);
        }
        piv[kk] = p;
        if p != kk {
            for j in 0..n {
                a.swap(j * n + kk, j * n + p);
            }
        }
        let dkk = a[kk * n + kk];
        for i in kk + 1..n {
            a[kk * n + i] /= dkk;
        }
        for j in kk + 1..n {
            let u = a[j * n + kk];
            if u != 0.0 {
                for i in kk + 1..n {
                    a[j * n + i] -= a[kk * n + i] * u;
                }
            }
        }
    }
    Ok(())
}

/// Solves `a x = b` in place with the factors of [`lu_in_place`].
fn lu_solve(a: &[f64], n: usize, piv: &[usize], b: &mut [f64]) {
    for (kk, &p) in piv.iter().enumerate() {
        b.swap(kk, p);
    }
    for j in 0..n {
        let v = b[j];
        if v != 0.0 {
            for i in j + 1..n {
                b[i] -= a[j * n + i] * v;
            }
        }
    }
    for j in (0..n).rev() {
        b[j] /= a[j * n + j];
        let v = b[j];
        for i in 0..j {
            b[i] -= a[j * n + i] * v;
        }
    }
}
