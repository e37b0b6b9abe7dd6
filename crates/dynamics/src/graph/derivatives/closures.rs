//! The closure factors' part of the derivatives: rigid contacts (world-fixed loops) and closed
//! loops between bodies ([`crate::loops`]).
//!
//! The tree terms of `A ∂x/∂θ = ∂b/∂θ − (∂A/∂θ) x` are written by the parent module; this adds
//! the rows of the loop factors to the same right-hand-side matrix before the one pass through
//! the plan's factorisation, and reads the loop wrenches' rows after it.
//!
//! **Perturbations of the two sides.** For each input column (a `q` or `q̇` entry) every body
//! `i` gets its pose perturbation `ξ_i` (a body twist: `T_{w,i} → T_{w,i} exp(ξ_i)`) and the
//! derivative of its twist `∂V_i`, by the tree recursion
//!
//! ```text
//! ξ_i  = Ad(T_{i,p}) ξ_p  + [i = j] A_j                       (q_j column)
//! ∂V_i = Ad(T_{i,p}) ∂V_p + [i = j] ad(V_j) A_j   (q_j)   or  + [i = j] A_j   (q̇_j)
//! ```
//!
//! with the floating base's `ξ_0 = [dω; dv]` (its tangent `q ⊕ dq`) and `∂V_0 = e` (its `q̇`
//! columns). With `C_T_a = C_T_w T_{w,a}` and `C_T_w = (T_{w,b} b_T_C)⁻¹`, the loop's relative
//! pose moves as `C_T_a → exp([η]) C_T_a` with
//!
//! ```text
//! η = Ad(C_T_a) ξ_a − Ad(C_T_b) ξ_b          (ξ = 0 on a world side)
//! ∂Ad(C_T_a) = ad(η) Ad(C_T_a)               (Ad(C_T_b) is constant)
//! ```
//!
//! **Closure (5)** `S [Ad(C_T_b) V̇_b − Ad(C_T_a) V̇_a − A θ̈] = S ρ`, `ρ = ad(V_C) A θ̇ − [0; ω ×
//! v]` (the last term for a point closure, `(ω; v)` the relative twist `r = V_C − Ad(C_T_a)
//! V_a`, `V_C = Ad(C_T_b) V_b`, `θ̇ = Aᵀ r / AᵀA`; a world parent's `V̇_0` is on the right as
//! `+Ad(C_T_w) V̇_0`). Its right-hand-side column is
//!
//! ```text
//! S [∂ρ + ad(η) Ad(C_T_a) V̇_a],   ∂r = Ad(C_T_b) ∂V_b − ad(η) Ad(C_T_a) V_a − Ad(C_T_a) ∂V_a,
//! ∂ρ = ad(∂V_C) A θ̇ + ad(V_C) A ∂θ̇ − [0; ∂ω × v + ω × ∂v],   ∂θ̇ = Aᵀ ∂r / AᵀA,
//! ```
//!
//! with `V̇_a` the solved twist acceleration (or the given `V̇_0` of a world parent).
//!
//! **Wrench balance (6)** of the parent body `a`: `+Ad(C_T_a)ᵀ Floop` gives
//! `− Ad(C_T_a)ᵀ ad(η)ᵀ Floop` (the child's `−Ad(C_T_b)ᵀ` is constant; so are the loop torque
//! (7) `Aᵀ Floop` and the planar factor `S⊥ Floop`).
//!
//! **Minimum-norm contact wrenches** (inverse dynamics with contacts on a floating base):
//! `λ_k − S_k Ad(C_k_T_0) μ = 0` gives `+ S_k ad(ζ) Ad(C_k_T_0) μ` with
//! `ζ = Ad(C_k_T_0) ξ_0 − Ad(C_T_b) ξ_b`.
//!
//! The velocity closure `S r = 0` of the loops between bodies is linear in `(q̇, θ̇)`: the
//! `q̇` columns of `S ∂r` are its Jacobian `G` (which is also the position closure's tangent
//! Jacobian), the `q` columns `H = ∂(S r)/∂q` at fixed `q̇`; [`super::loop_total`] uses both to
//! move along the independent coordinates.

use super::{DerivativeWorkspace, Derivatives};
use crate::graph::{DynamicsPlan, Input, Output};
use crate::loops::PlaneMode;
use crate::DynamicsError;
use fgdyn_model::floating::{self, ROOT_NV};
use fgdyn_spatial::{ad_mul, ad_transpose_mul, Mat6, Pose, Twist, Vec3, Vec6};
use nalgebra::DMatrix;

/// What one loop's linearisation reads, computed once per call.
#[derive(Clone, Debug)]
pub(super) struct LoopLin {
    /// `Ad(C_T_a)`, `Ad(C_T_b)` (identity-free: the world side has its constant pose).
    pub(super) ad_ca: Mat6,
    pub(super) ad_cb: Mat6,
    /// `V_C = Ad(C_T_b) V_b`, `Ad(C_T_a) V_a`, `θ̇`, `Ad(C_T_a) V̇_a`, `Floop` (6, `[m; f]`).
    pub(super) v_c: Twist,
    pub(super) v_pc: Twist,
    pub(super) theta_d: f64,
    pub(super) a_c: Twist,
    pub(super) floop: Vec6,
    /// `Ad(C_T_0)` and `μ` of the minimum-norm contact factor, when it has a μ block.
    pub(super) min_norm: Option<(Mat6, Twist)>,
}

/// Buffers of the closure terms (inside [`DerivativeWorkspace`]).
#[derive(Clone, Debug, Default)]
pub(super) struct ClosureWorkspace {
    pub(super) lin: Vec<LoopLin>,
    /// Per body and column: `ξ_i`, `∂V_i`.
    xi: Vec<Twist>,
    dv: Vec<Twist>,
    /// The velocity closure's Jacobian `G` (rows of the loops between bodies × (nv + movable
    /// loops): `q̇` columns, then `−S A` per movable loop) and `H = ∂(S r)/∂q`.
    pub(super) g: DMatrix<f64>,
    pub(super) h: DMatrix<f64>,
    /// The independent coordinates chosen by [`DerivativeWorkspace::set_independent`].
    pub(super) chosen: Option<Vec<usize>>,
    /// The buffers of the total derivatives along the independent coordinates.
    pub(super) total: super::loop_total::TotalWorkspace,
    /// Per loop and q column: `η` (loop `k`, column `c` at `k · nv + c`), for the transposed
    /// linearisation of the minimum-norm path ([`super::min_norm`]).
    pub(super) eta: Vec<Twist>,
    /// The minimum-norm / surplus-acceleration path's buffers ([`super::min_norm`]).
    pub(super) kkt: super::min_norm::KktWorkspace,
}

impl DerivativeWorkspace {
    /// Chooses the independent coordinates of closed loops (entries of q̇ in `info` order; a
    /// floating base's 6 included), or `None` for the default rule (the earliest joints, see
    /// the module docs of `derivatives`). The others must close the loops (checked per call).
    /// Trees and rigid contacts ignore it (every coordinate is independent).
    pub fn set_independent(&mut self, independent: Option<Vec<usize>>) {
        self.closures.chosen = independent;
    }
}

/// Whether loop `k` constrains the tree's positions (every loop but a rigid contact, which
/// holds the acceleration of a body wherever it is).
pub(super) fn constrains_q(l: &crate::loops::LoopVars) -> bool {
    !l.spec.is_world_fixed()
}

impl DynamicsPlan {
    /// The problems whose derivatives are defined: exactly one of q̈, τ given at every tree
    /// joint and at a floating base's root (or both at the root of inverse dynamics with
    /// contacts: its rows are then zero; or both at a tree joint of a loop problem with more
    /// given accelerations than the mobility: its rows are zero); redundant actuation (soft rows) and loop problems
    /// with more given accelerations than the mobility on a fixed base only, without
    /// minimum-norm contact wrenches ([`super::min_norm`]).
    pub(super) fn check_derivative_problem(&self) -> Result<(), DynamicsError> {
        let g = &self.graph;
        // A passive tree joint (q̈ and τ given) of a loop problem with surplus given
        // accelerations: its q̈ follows the closure or is an input, its τ is held (min_norm.rs).
        let surplus = g.loops.iter().any(constrains_q) && self.given_accelerations() > g.mobility;
        let exactly_one = |j: &crate::TreeJoint| {
            j.qdd_known() != j.tau_known() || (surplus && *j == crate::TreeJoint::Passive)
        };
        let root_ok = g.base.is_none()
            || exactly_one(&g.problem.root)
            || (g.problem.root == crate::TreeJoint::Passive && g.contact_min_norm.is_some());
        let why = if !g.problem.joints.iter().all(exactly_one) || !root_ok {
            Some(
                "one of q̈, τ given per tree joint (the root joint's 6 entries included; both \
                 only with more given accelerations than the loops' mobility)",
            )
        } else if self.needs_kkt() && (g.base.is_some() || g.contact_min_norm.is_some()) {
            Some(
                "a fixed base and no minimum-norm contact wrenches with redundant actuation or \
                 more given accelerations than the mobility",
            )
        } else {
            None
        };
        match why {
            None => Ok(()),
            Some(w) => Err(DynamicsError::Unsupported(format!(
                "derivatives of {} on robot \"{}\": analytical derivatives need {w}",
                g.problem_name(),
                g.robot.name
            ))),
        }
    }

    /// Whether the derivatives take the dense optimality-system path ([`super::min_norm`]):
    /// redundant actuation, or loops between bodies with more given accelerations than the
    /// mobility.
    pub(super) fn needs_kkt(&self) -> bool {
        let g = &self.graph;
        !g.soft_tau.is_empty()
            || (g.loops.iter().any(constrains_q) && self.given_accelerations() > g.mobility)
    }

    /// The given accelerations: tree joints, a floating base's root (6) and movable loop
    /// joints whose q̈ (θ̈) is given.
    pub(super) fn given_accelerations(&self) -> i64 {
        let g = &self.graph;
        let tree = g.problem.joints.iter().filter(|j| j.qdd_known()).count();
        let root = match g.base {
            Some(_) if g.problem.root.qdd_known() => ROOT_NV,
            _ => 0,
        };
        let loops = (g.loops.iter())
            .filter(|l| l.spec.movable() && l.mode.qdd_known())
            .count();
        (tree + root + loops) as i64
    }

    /// Sizes the closure buffers of `dws` for this plan (allocates only when they change).
    pub(super) fn shape_closure_workspace(&self, dws: &mut DerivativeWorkspace) {
        let g = &self.graph;
        let (n, nv) = (g.robot.dof(), g.robot.nv());
        let c = &mut dws.closures;
        c.lin.reserve(g.loops.len().saturating_sub(c.lin.len()));
        c.xi.resize(n, Twist::zeros());
        c.dv.resize(n, Twist::zeros());
        let rows: usize = (g.loops.iter().filter(|l| constrains_q(l)))
            .map(|l| l.rows.sel.len())
            .sum();
        let movable = (g.loops.iter())
            .filter(|l| constrains_q(l) && l.spec.movable())
            .count();
        if c.g.shape() != (rows, nv + movable) {
            c.g = DMatrix::zeros(rows, nv + movable);
            c.h = DMatrix::zeros(rows, nv);
        }
        c.total
            .shape(rows, nv, nv + movable, nv.max(6 * g.loops.len()));
        c.eta.resize(g.loops.len() * nv, Twist::zeros());
        if self.needs_kkt() {
            self.shape_kkt(&mut c.kkt);
        }
    }

    /// Adds the loop factors' columns (module docs) to the right-hand sides in `dws.rhs`,
    /// after the solve of `input` into `dws.ws`/`out` and the tree terms.
    pub(super) fn add_closure_rhs(
        &self,
        dws: &mut DerivativeWorkspace,
        input: &Input,
        out: &Output,
    ) -> Result<(), DynamicsError> {
        let g = &self.graph;
        let robot = &g.robot;
        let nv = robot.nv();
        let ov = if g.base.is_some() { ROOT_NV } else { 0 };
        let k_cols = super::rhs_cols(nv);
        let rhs_col = |is_q: bool, c: usize| super::column(usize::from(!is_q), c, nv);
        self.shape_closure_workspace(dws);
        let world_T_base = match g.base {
            Some(_) => robot.split_q(input.q)?.0,
            None => Pose::identity(),
        };
        // Per loop: the frames and values at this state.
        dws.closures.lin.clear();
        let world_T_body = &dws.ws.world_T_body;
        let pose_of = |b: Option<usize>| b.map_or(Pose::identity(), |b| world_T_body[b]);
        let twist_of = |b: Option<usize>| b.map_or(Twist::zeros(), |b| out.twist[b]);
        for (k, l) in g.loops.iter().enumerate() {
            let s = &l.spec;
            let w_T_P = pose_of(s.parent).compose(&s.parent_T_joint);
            let w_T_C = pose_of(s.child).compose(&s.child_T_joint);
            let C_T_a = w_T_C
                .inv_compose(&w_T_P)
                .compose(&s.parent_T_joint.inverse());
            let C_T_b = s.child_T_joint.inverse();
            let v_c = C_T_b.act_twist(&twist_of(s.child));
            let v_pc = C_T_a.act_twist(&twist_of(s.parent));
            let aa = s.screw_axis;
            let theta_d = if s.movable() {
                aa.dot(&(v_c - v_pc)) / aa.norm_squared()
            } else {
                0.0
            };
            let vdot_a = s.parent.map_or(input.base_accel, |a| out.twist_accel[a]);
            let min_norm = match (&g.contact_min_norm, g.base.is_some()) {
                (Some((Some(mu), fs)), true) if fs.iter().any(|(kk, _)| *kk == k) => {
                    let o = g.graph.var_offset(*mu);
                    let m = Twist::from_column_slice(&dws.ws.solution[o..o + 6]);
                    Some((w_T_C.inv_compose(&world_T_base).adjoint(), m))
                }
                _ => None,
            };
            dws.closures.lin.push(LoopLin {
                ad_ca: C_T_a.adjoint(),
                ad_cb: C_T_b.adjoint(),
                v_c,
                v_pc,
                theta_d,
                a_c: C_T_a.act_twist(&vdot_a),
                floop: out.loop_wrench[k],
                min_norm,
            });
        }
        // Columns: q (0..nv), then q̇ (nv..2nv); the known columns have no loop terms.
        for col in 0..2 * nv {
            let (is_q, c) = (col < nv, col % nv);
            let rc = rhs_col(is_q, c);
            // ξ_0, ∂V_0 of a floating base; the joint j moved by a joint column.
            let (xi0, dv0, joint) = if c < ov {
                let mut unit = [0.0; ROOT_NV];
                unit[c] = 1.0;
                let e = floating::twist_from_v(&unit);
                if is_q {
                    (e, Twist::zeros(), None)
                } else {
                    (Twist::zeros(), e, None)
                }
            } else {
                (Twist::zeros(), Twist::zeros(), Some(c - ov))
            };
            let cw = &mut dws.closures;
            for (i, f) in self.layout.fill.iter().enumerate() {
                let t = &dws.ws.parent_T_body[i];
                let (xp, dp) = f.parent.map_or((xi0, dv0), |p| (cw.xi[p], cw.dv[p]));
                let (mut xi, mut dv) = (t.inv_act_twist(&xp), t.inv_act_twist(&dp));
                if joint == Some(i) {
                    let axis = super::screw_axis(f);
                    if is_q {
                        xi += axis;
                        dv += ad_mul(&out.twist[i], &axis);
                    } else {
                        dv += axis;
                    }
                }
                cw.xi[i] = xi;
                cw.dv[i] = dv;
            }
            let mut grow = 0;
            for (k, l) in g.loops.iter().enumerate() {
                let s = &l.spec;
                let lin = &cw.lin[k];
                let side = |b: Option<usize>, v: &[Twist]| b.map_or(Twist::zeros(), |b| v[b]);
                let xi_c = lin.ad_cb * side(s.child, &cw.xi);
                let eta = lin.ad_ca * side(s.parent, &cw.xi) - xi_c;
                if is_q {
                    cw.eta[k * nv + c] = eta;
                }
                let dv_c = lin.ad_cb * side(s.child, &cw.dv);
                let dr = dv_c - ad_mul(&eta, &lin.v_pc) - lin.ad_ca * side(s.parent, &cw.dv);
                let aa = s.screw_axis;
                if constrains_q(l) {
                    for (r, srow) in l.rows.sel.iter().enumerate() {
                        if is_q {
                            cw.h[(grow + r, c)] = srow.dot(&dr);
                        } else {
                            cw.g[(grow + r, c)] = srow.dot(&dr);
                        }
                    }
                    grow += l.rows.sel.len();
                }
                if let Some(f) = l.closure {
                    let dtheta_d = if s.movable() {
                        aa.dot(&dr) / aa.norm_squared()
                    } else {
                        0.0
                    };
                    let mut drho = ad_mul(&dv_c, &(aa * lin.theta_d))
                        + ad_mul(&lin.v_c, &(aa * dtheta_d))
                        + ad_mul(&eta, &lin.a_c);
                    if s.plane == PlaneMode::Point {
                        let rel = lin.v_c - lin.v_pc;
                        let (w, v) = (ang(&rel), lnr(&rel));
                        let (dw, dvv) = (ang(&dr), lnr(&dr));
                        let dc = dw.cross(&v) + w.cross(&dvv);
                        drho -= Vec6::new(0.0, 0.0, 0.0, dc.x, dc.y, dc.z);
                    }
                    let blk = dws.rhs.rhs_mut(f);
                    for (r, srow) in l.rows.sel.iter().enumerate() {
                        blk[r * k_cols + rc] += srow.dot(&drho);
                    }
                }
                if let Some(a) = s.parent {
                    // −Ad(C_T_a)ᵀ ad(η)ᵀ Floop in the (6) of the parent body.
                    let w = -(lin.ad_ca.transpose() * ad_transpose_mul(&eta, &lin.floop));
                    let blk = dws.rhs.rhs_mut(g.wrench_factor[a]);
                    for r in 0..6 {
                        blk[r * k_cols + rc] += w[r];
                    }
                }
                if let (Some((ad_c0, mu)), true) = (&lin.min_norm, is_q) {
                    let zeta = ad_c0 * xi0 - xi_c;
                    let v = ad_mul(&zeta, &(ad_c0 * mu));
                    if let Some((_, fs)) = &g.contact_min_norm {
                        if let Some(&(_, f)) = fs.iter().find(|(kk, _)| *kk == k) {
                            let blk = dws.rhs.rhs_mut(f);
                            for (r, srow) in l.rows.sel.iter().enumerate() {
                                blk[r * k_cols + rc] += srow.dot(&v);
                            }
                        }
                    }
                }
            }
        }
        // −S A: the loop joint coordinates' columns of G.
        let mut grow = 0;
        let mut gcol = nv;
        let cw = &mut dws.closures;
        for l in g.loops.iter().filter(|l| constrains_q(l)) {
            if l.spec.movable() {
                for (r, srow) in l.rows.sel.iter().enumerate() {
                    cw.g[(grow + r, gcol)] = -srow.dot(&l.spec.screw_axis);
                }
                gcol += 1;
            }
            grow += l.rows.sel.len();
        }
        Ok(())
    }

    /// Marks in `written` (graph factor × right-hand-side column, see
    /// [`fgdyn_elim::Plan::set_rhs_sparsity`]) every entry [`DynamicsPlan::add_closure_rhs`]
    /// writes: it writes each q and q̇ column of a loop's closure factor and of its parent
    /// body's wrench balance (6), and each q column of a contact's minimum-norm factor, whatever
    /// the state (the columns are not pruned by the tree's subtrees).
    pub(super) fn closure_pattern(&self, written: &mut [Vec<bool>]) {
        let g = &self.graph;
        let nv = g.robot.nv();
        let mut mark = |f: fgdyn_elim::FactorId, kinds: &[usize]| {
            for c in 0..nv {
                for &kind in kinds {
                    written[f.0][super::column(kind, c, nv)] = true;
                }
            }
        };
        for (k, l) in g.loops.iter().enumerate() {
            if let Some(f) = l.closure {
                mark(f, &[0, 1]);
            }
            if let Some(a) = l.spec.parent {
                mark(g.wrench_factor[a], &[0, 1]);
            }
            if let (Some((Some(_), fs)), true) = (&g.contact_min_norm, g.base.is_some()) {
                if let Some(&(_, f)) = fs.iter().find(|(kk, _)| *kk == k) {
                    mark(f, &[0]);
                }
            }
        }
    }

    /// Reads the loop wrenches' rows (`Floop[k]` as 6 entries `[m; f]` in `C`, a point
    /// closure's moment rows zero) from the multi-right-hand-side solution `x`.
    pub(super) fn read_loop_rows(&self, x: &[f64], d: &mut Derivatives) {
        let g = &self.graph;
        let nv = g.robot.nv();
        let k = super::rhs_cols(nv);
        let rows = 6 * g.loops.len();
        for m in [
            &mut d.d_loop_wrench_d_q,
            &mut d.d_loop_wrench_d_qd,
            &mut d.d_loop_wrench_d_known,
        ] {
            if m.shape() != (rows, nv) {
                *m = DMatrix::zeros(rows, nv);
            }
        }
        for (kk, l) in g.loops.iter().enumerate() {
            let o = g.graph.var_offset(l.wrench);
            let dim = g.graph.var_dim(l.wrench);
            for r in 0..dim {
                let row = 6 * kk + 6 - dim + r;
                let src = &x[(o + r) * k..(o + r + 1) * k];
                for c in 0..nv {
                    d.d_loop_wrench_d_q[(row, c)] = src[super::column(0, c, nv)];
                    d.d_loop_wrench_d_qd[(row, c)] = src[super::column(1, c, nv)];
                    d.d_loop_wrench_d_known[(row, c)] = src[super::column(2, c, nv)];
                }
            }
        }
    }
}

fn ang(v: &Vec6) -> Vec3 {
    Vec3::new(v[0], v[1], v[2])
}

fn lnr(v: &Vec6) -> Vec3 {
    Vec3::new(v[3], v[4], v[5])
}
