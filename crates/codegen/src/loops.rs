//! Closed loops between bodies on symbolic values: the factors of every loop-closing joint `k`
//! of `fgdyn_dynamics::loops` (parent side body `a`, child side body `b`, either may be the
//! world under a fixed base; frames `P` on `a`, `C` on `b`; screw axis `A` in `C`), filled as
//! `DynamicsGraph::fill_loops` fills them, from the tree's symbolic poses and twists.
//!
//! * Closure (5) around the loop: `S [Ad(C_T_b) V̇_b − Ad(C_T_a) V̇_a − A θ̈_k] = S rhs6`,
//!   `rhs6 = ad(V_C) A θ̇_k` with `V_C = Ad(C_T_b) V_b` and `θ̇_k = Aᵀ (V_C − Ad(C_T_a) V_a) /
//!   AᵀA` (a point closure: `rhs6 −= [0; ω × v]` of the relative twist, the classical
//!   acceleration). `C_T_a = (0_T_C)⁻¹ 0_T_a` from the bodies' poses in the base frame
//!   (relative poses: a floating base's own pose cancels), `Ad(C_T_b)` a constant.
//! * Wrench balances (6): `+Ad(C_T_a)ᵀ Floop[k]` in `a`'s, `−Ad(C_T_b)ᵀ Floop[k]` in `b`'s.
//! * Torque (7) of a movable loop joint: `Aᵀ Floop[k] − τ_k = 0`, `τ_k` solved (a driving loop
//!   joint, `TreeJoint::Driving`) or given as 0 (a passive one).
//! * Planar wrench factor (paper Fig. 12): `S⊥ Floop[k] = 0`, constant rows.
//!
//! Gravity: the fill keeps `V̇_i − [0; g_i]` (see `crate::fill`). Between two bodies the shift
//! cancels in (5) (`Ad(C_T_b) [0; g_b] = [0; g_C] = Ad(C_T_a) [0; g_a]`, gravity being a
//! uniform linear acceleration); a world side accelerates at `[0; −g]` instead of 0, so
//! `rhs6` gains `+[0; g_C]` for a world child side and `−[0; g_C]` for a world parent side,
//! `g_C` the world's gravity in `C`'s axes — as `fill_loops` adds the base acceleration.
//!
//! The generated solver writes per loop joint, in the graph's order, `Floop[k]` (the wrench
//! the loop joint transmits from `a` onto `b` about `C`'s origin in `C`'s axes, `[m; f]`: 6,
//! a point closure's force: 3), then for a movable loop joint `θ̈_k`, then for a driving one
//! `τ_k`, into its `loops` array.

use crate::contacts::{factor, is_contact};
use crate::expr::{Tape, E};
use crate::fill::{add3, block_of, const_m3, const_v3, cross, mat_mul, mat_tr_vec, mat_vec, sub3};
use crate::fill::{snap, Filled, M3, V3};
use crate::CodegenError;
use fgdyn_dynamics::{DynamicsGraph, FactorRole, PlaneMode};
use fgdyn_elim::VarId;
use fgdyn_spatial::Vec3;

/// One loop-closing joint of the graph.
pub struct LoopVars {
    /// The loop index `k`.
    pub k: usize,
    /// `Floop[k]` (6, a point closure's 3).
    pub wrench: VarId,
    /// Its dimension.
    pub dim: usize,
    /// `θ̈_k` of a movable loop joint.
    pub qdd: Option<VarId>,
    /// `τ_k` of an actuated one (`TreeJoint::Driving`: its motion follows from the others').
    pub tau: Option<VarId>,
}

impl LoopVars {
    /// Entries of the `loops` output array for this loop joint.
    pub fn len(&self) -> usize {
        self.dim + usize::from(self.qdd.is_some()) + usize::from(self.tau.is_some())
    }
}

/// The loop-closing joints of `g` (every loop that is not a contact), checked to be what is
/// generated: `θ̈_k` solved (passive loop joints, `τ_k = 0` given, or driving ones, `τ_k`
/// solved too), a determined problem (no
/// minimum-norm torques), world sides under a fixed base only, no contacts besides.
pub fn loops(g: &DynamicsGraph) -> Result<Vec<LoopVars>, CodegenError> {
    let robot = g.robot();
    let mut out = Vec::new();
    let mut contacts = 0;
    for (k, spec) in g.loop_specs().enumerate() {
        if is_contact(g, k, spec) {
            contacts += 1;
            continue;
        }
        let unsupported = |why: &str| {
            CodegenError::Unsupported(format!(
                "{} on robot \"{}\": loop-closing joint \"{}\" {why}",
                g.problem_name(),
                robot.name,
                spec.name
            ))
        };
        let (wrench, qdd, tau) = g.loop_vars(k);
        if spec.movable() && qdd.is_none() {
            return Err(unsupported(
                "has its acceleration given: code is generated for loop joints whose θ̈ is \
                 solved (passive, τ = 0, or driving, τ solved) only",
            ));
        }
        if robot.floating_base.is_some() && (spec.parent.is_none() || spec.child.is_none()) {
            return Err(unsupported(
                "closes a loop to the world on a floating-base robot: not generated (loops \
                 between bodies are)",
            ));
        }
        out.push(LoopVars {
            k,
            wrench,
            dim: g.graph().var_dim(wrench),
            qdd,
            tau,
        });
    }
    if !out.is_empty() && contacts > 0 {
        return Err(CodegenError::Unsupported(format!(
            "robot \"{}\": loop-closing joints together with rigid contacts are not generated \
             (either alone is)",
            robot.name
        )));
    }
    if !out.is_empty() && g.is_min_norm() {
        return Err(CodegenError::Unsupported(format!(
            "{} on robot \"{}\": more accelerations are given than the closed mechanism has \
             degrees of freedom (mobility {}), so the torques are the minimum-norm ones (a \
             null-space solve): not generated; give q̈ at no more joints than the mobility \
             (e.g. --known-qdd with the actuated joints, τ elsewhere)",
            g.problem_name(),
            robot.name,
            g.mobility()
        )));
    }
    Ok(out)
}

/// A symbolic 6×6 matrix, row-major.
type M6 = [[E; 6]; 6];

/// `Ad(T)` of `T = (R, p)` (`x_C = R x_a + p`): `[R 0; [p] R  R]`.
fn adjoint(t: &mut Tape, rot: &M3, p: &V3) -> M6 {
    let mut m = [[E::C(0.0); 6]; 6];
    for c in 0..3 {
        let col = [rot[0][c], rot[1][c], rot[2][c]];
        let pc = cross(t, p, &col);
        for r in 0..3 {
            m[r][c] = rot[r][c];
            m[3 + r][3 + c] = rot[r][c];
            m[3 + r][c] = pc[r];
        }
    }
    m
}

fn const_m6(m: &fgdyn_spatial::Mat6) -> M6 {
    let mut out = [[E::C(0.0); 6]; 6];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, e) in row.iter_mut().enumerate() {
            *e = E::C(snap(m[(r, c)]));
        }
    }
    out
}

fn m6_vec(t: &mut Tape, m: &M6, v: &[E; 6]) -> [E; 6] {
    std::array::from_fn(|r| t.dot(&m[r], v))
}

/// `[ω; v]` as 6 entries.
fn six((w, v): &(V3, V3)) -> [E; 6] {
    [w[0], w[1], w[2], v[0], v[1], v[2]]
}

fn split(x: &[E; 6]) -> (V3, V3) {
    ([x[0], x[1], x[2]], [x[3], x[4], x[5]])
}

/// Row `s` (constant) times the matrix: `(sᵀ M)_c`.
fn row_times(t: &mut Tape, s: &fgdyn_spatial::Vec6, m: &M6, c: usize) -> E {
    let col: Vec<E> = (0..6).map(|r| m[r][c]).collect();
    let s: Vec<E> = s.iter().map(|x| E::C(*x)).collect();
    t.dot(&s, &col)
}

/// Writes every loop joint's blocks and right-hand sides into `filled.values` (see the module
/// docs); `gravity` is the world's (for loops to the world).
pub fn fill_loops(
    t: &mut Tape,
    g: &DynamicsGraph,
    ls: &[LoopVars],
    filled: &mut Filled,
    gravity: Vec3,
) -> Result<(), CodegenError> {
    let graph = g.graph();
    let specs: Vec<_> = g.loop_specs().collect();
    let zero3 = [E::C(0.0); 3];
    let identity = const_m3(&fgdyn_spatial::Mat3::identity());
    for l in ls {
        let spec = specs[l.k];
        let (sel, perp) = g.loop_selection(l.k);
        let aa = spec.screw_axis;
        // Poses in the base frame (the world under a fixed base) and twists; the world: (I, 0).
        let pose = |b: Option<usize>| b.map_or((identity, zero3), |b| filled.base_pose[b]);
        let twist = |b: Option<usize>| b.map_or((zero3, zero3), |b| filled.twist[b]);
        let ((ra, pa), (rb, pb)) = (pose(spec.parent), pose(spec.child));
        // 0_T_C = 0_T_b · b_T_C; C_T_a = (R_Cᵀ R_a, R_Cᵀ (p_a − p_C)).
        let b_t_c = spec.child_T_joint;
        let rc = mat_mul(t, &rb, &const_m3(&b_t_c.rot));
        let pbc = mat_vec(t, &rb, &const_v3(&b_t_c.trans));
        let pc = add3(t, &pb, &pbc);
        let rc_t: M3 = std::array::from_fn(|r| std::array::from_fn(|c| rc[c][r]));
        let r_ca = mat_mul(t, &rc_t, &ra);
        let dp = sub3(t, &pa, &pc);
        let p_ca = mat_vec(t, &rc_t, &dp);
        let ad_ca = adjoint(t, &r_ca, &p_ca);
        let ad_cb = const_m6(&b_t_c.inverse().adjoint());
        // V_C, the parent side's twist in C, their difference, θ̇_k.
        let v_c = m6_vec(t, &ad_cb, &six(&twist(spec.child)));
        let v_pc = m6_vec(t, &ad_ca, &six(&twist(spec.parent)));
        let rel: [E; 6] = std::array::from_fn(|i| t.sub(v_c[i], v_pc[i]));
        let mut rhs6 = [E::C(0.0); 6];
        if spec.movable() {
            // θ̇ = Aᵀ rel / AᵀA; rhs6 = ad(V_C) (A θ̇) = [ω × x_ω; ω × x_v + v × x_ω].
            let a_over: Vec<E> = (aa.iter())
                .map(|x| E::C(snap(x / aa.norm_squared())))
                .collect();
            let theta_d = t.dot(&a_over, &rel);
            let x: [E; 6] = std::array::from_fn(|i| t.mul(E::C(aa[i]), theta_d));
            let ((w, v), (xw, xv)) = (split(&v_c), split(&x));
            let top = cross(t, &w, &xw);
            let (p1, p2) = (cross(t, &w, &xv), cross(t, &v, &xw));
            let bottom = add3(t, &p1, &p2);
            rhs6 = [top[0], top[1], top[2], bottom[0], bottom[1], bottom[2]];
        }
        if spec.plane == PlaneMode::Point {
            let (w, v) = split(&rel);
            let c = cross(t, &w, &v);
            for i in 0..3 {
                rhs6[3 + i] = t.sub(rhs6[3 + i], c[i]);
            }
        }
        // A world side accelerates at [0; −g] (the fill's shift): ±[0; g_C], g_C = R_Cᵀ g.
        let g_c = mat_tr_vec(t, &rc, &const_v3(&gravity));
        for (side, sign) in [(spec.child, 1.0), (spec.parent, -1.0)] {
            if side.is_none() {
                for i in 0..3 {
                    let x = t.mul(E::C(sign), g_c[i]);
                    rhs6[3 + i] = t.add(rhs6[3 + i], x);
                }
            }
        }
        let rows = sel.len();
        if let Some(f) = factor(g, FactorRole::Closure(l.k)) {
            // S Ad(C_T_b) on V̇_b, −S Ad(C_T_a) on V̇_a, −S A on θ̈_k (column-major rows × dim).
            for (side, m, sign) in [(spec.child, &ad_cb, 1.0), (spec.parent, &ad_ca, -1.0)] {
                let Some(b) = side else { continue };
                let r = block_of(graph, f, g.twist_accel_vars()[b])?;
                for (i, s) in sel.iter().enumerate() {
                    for c in 0..6 {
                        let x = row_times(t, s, m, c);
                        filled.values[r.start + i + rows * c] = t.mul(E::C(sign), x);
                    }
                }
            }
            if let Some(qdd) = l.qdd {
                let r = block_of(graph, f, qdd)?;
                for (i, s) in sel.iter().enumerate() {
                    filled.values[r.start + i] = E::C(-s.dot(&aa));
                }
            }
            let r = graph.rhs_range(f).start;
            for (i, s) in sel.iter().enumerate() {
                let s: Vec<E> = s.iter().map(|x| E::C(*x)).collect();
                filled.values[r + i] = t.dot(&s, &rhs6);
            }
        }
        // Floop in the wrench balances: +Ad(C_T_a)ᵀ (parent), −Ad(C_T_b)ᵀ (child), a point's
        // force the last 3 columns; column-major 6 × dim, Adᵀ(r, c) = Ad(c, r).
        let first = 6 - l.dim;
        for (side, m, sign) in [(spec.parent, &ad_ca, 1.0), (spec.child, &ad_cb, -1.0)] {
            let Some(b) = side else { continue };
            let r = block_of(graph, g.factors_of(b)[1], l.wrench)?;
            for cc in 0..l.dim {
                for (row, &x) in m[first + cc].iter().enumerate() {
                    filled.values[r.start + row + 6 * cc] = t.mul(E::C(sign), x);
                }
            }
        }
        // (7): Aᵀ Floop[k] − τ_k = 0, right-hand side 0 (τ_k solved, or given as 0); the
        // block −1 on τ_k is the graph's constant.
        if let Some(f) = factor(g, FactorRole::LoopTorque(l.k)) {
            let r = block_of(graph, f, l.wrench)?;
            for cc in 0..l.dim {
                filled.values[r.start + cc] = E::C(aa[first + cc]);
            }
            filled.values[graph.rhs_range(f).start] = E::C(0.0);
        }
        if let Some(f) = factor(g, FactorRole::Planar(l.k)) {
            let r = block_of(graph, f, l.wrench)?;
            let n = perp.len();
            for (i, p) in perp.iter().enumerate() {
                for c in 0..6 {
                    filled.values[r.start + i + n * c] = E::C(p[c]);
                }
            }
            for i in 0..n {
                filled.values[graph.rhs_range(f).start + i] = E::C(0.0);
            }
        }
    }
    Ok(())
}
