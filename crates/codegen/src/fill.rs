//! The fill of eqs. (4)–(7) on symbolic values: the same formulas as
//! `DynamicsPlan::new_workspace` and `DynamicsPlan::fill`, with the robot's constants folded.
//!
//! One difference in form, not in result: gravity enters as the fictitious base acceleration
//! `V̇_0 = [0; −g]` (as in Featherstone's and Pinocchio's RNEA) instead of `G_i [0; g_i]` in
//! every (6). Then `V̇_i` holds `V̇_i − [0; g_i]`, which satisfies (5) with the same `Ad`
//! (gravity is the same vector rotated into each body), and (6) loses its gravity term, so
//! `F`, `τ` and `q̈` are unchanged. The generated code never rotates gravity body by body.
//!
//! A floating base (link 0, no parent joint; `fgdyn_model::floating`'s conventions) takes the
//! same trick with `g_0 = R_0ᵀ g`, `R_0` from the root quaternion `q[3..7]` (normalised): a
//! given base acceleration enters as `V̇_0 − [0; g_0]` (the children's (5) and the base's own
//! (6)); an unknown `V̇_0` is solved as `V̇_0 − [0; g_0]`, and [`Filled::base_shift`] is added
//! back when it is written out. Joint `j`'s entries sit at `q[7 + j]`, `qd[6 + j]`,
//! `known[6 + j]`; the root's 6 come first, `[v; ω]`, `[f; m]` (Pinocchio's order).

use crate::expr::{Input, Tape, E};
use crate::CodegenError;
use fgdyn_dynamics::{DynamicsGraph, FactorRole, Known};
use fgdyn_elim::{FactorId, Graph, VarId};
use fgdyn_model::floating::{ROOT_NQ, ROOT_NV};
use fgdyn_model::JointMotion;
use fgdyn_spatial::{Mat3, OriginInertia, Vec3};
use std::ops::Range;

pub(crate) type V3 = [E; 3];
/// A 3×3 matrix of symbolic entries, row-major.
pub(crate) type M3 = [[E; 3]; 3];

/// Coefficients below this (in rotations, metres) are rounding noise of `rpy` angles at
/// multiples of π/2 and are folded to zero: the change in any result is below 1e-15
/// relative.
const SNAP: f64 = 1e-15;

pub(crate) fn snap(x: f64) -> f64 {
    if x.abs() < SNAP {
        0.0
    } else {
        x
    }
}

pub(crate) fn cross(t: &mut Tape, a: &V3, b: &V3) -> V3 {
    let mut out = [E::C(0.0); 3];
    for (k, o) in out.iter_mut().enumerate() {
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        let x = t.mul(a[i], b[j]);
        let y = t.mul(a[j], b[i]);
        *o = t.sub(x, y);
    }
    out
}

pub(crate) fn add3(t: &mut Tape, a: &V3, b: &V3) -> V3 {
    [t.add(a[0], b[0]), t.add(a[1], b[1]), t.add(a[2], b[2])]
}

pub(crate) fn sub3(t: &mut Tape, a: &V3, b: &V3) -> V3 {
    [t.sub(a[0], b[0]), t.sub(a[1], b[1]), t.sub(a[2], b[2])]
}

fn scale3(t: &mut Tape, a: &Vec3, s: E) -> V3 {
    [
        t.mul(E::C(a.x), s),
        t.mul(E::C(a.y), s),
        t.mul(E::C(a.z), s),
    ]
}

/// `m v` for a symbolic matrix.
pub(crate) fn mat_vec(t: &mut Tape, m: &M3, v: &V3) -> V3 {
    [t.dot(&m[0], v), t.dot(&m[1], v), t.dot(&m[2], v)]
}

/// `a b` for symbolic matrices.
pub(crate) fn mat_mul(t: &mut Tape, a: &M3, b: &M3) -> M3 {
    let mut out = [[E::C(0.0); 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, e) in row.iter_mut().enumerate() {
            *e = t.dot(&a[r], &[b[0][c], b[1][c], b[2][c]]);
        }
    }
    out
}

/// `mᵀ v`.
pub(crate) fn mat_tr_vec(t: &mut Tape, m: &M3, v: &V3) -> V3 {
    let col = |k: usize| [m[0][k], m[1][k], m[2][k]];
    [t.dot(&col(0), v), t.dot(&col(1), v), t.dot(&col(2), v)]
}

pub(crate) fn const_m3(m: &Mat3) -> M3 {
    let mut out = [[E::C(0.0); 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, e) in row.iter_mut().enumerate() {
            *e = E::C(snap(m[(r, c)]));
        }
    }
    out
}

pub(crate) fn const_v3(v: &Vec3) -> V3 {
    [E::C(snap(v.x)), E::C(snap(v.y)), E::C(snap(v.z))]
}

/// `cc·c + cs·s + c1` entrywise (matrices of generation-time constants).
fn lin_m3(t: &mut Tape, cc: &Mat3, cs: &Mat3, c1: &Mat3, s: E, c: E) -> M3 {
    let mut out = [[E::C(0.0); 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (k, e) in row.iter_mut().enumerate() {
            let a = t.mul(E::C(snap(cc[(r, k)])), c);
            let b = t.mul(E::C(snap(cs[(r, k)])), s);
            let ab = t.add(a, b);
            *e = t.add(ab, E::C(snap(c1[(r, k)])));
        }
    }
    out
}

/// The joint transform `parent_T_body(q) = (R, p)` in the forms the fill needs.
struct JointPose {
    /// `R = R_0 · Rot(q)`.
    rot: M3,
    /// The factors `R_0` (constant) and `Rot(q)`, for `Rᵀ x = Rotᵀ (R_0ᵀ x)`.
    rot0: M3,
    rot_q: M3,
    /// `p`.
    trans: V3,
    /// `[p] R` (= `Lᵀ`, the upper right block of `Ad(T_{i,p})ᵀ`).
    p_cross_rot: M3,
}

fn skew(u: &Vec3) -> Mat3 {
    fgdyn_spatial::skew(u)
}

/// `oq`: the offset of joint `j`'s entry in `q` (7 with a floating base).
fn joint_pose(
    t: &mut Tape,
    g: &DynamicsGraph,
    j: usize,
    oq: usize,
) -> Result<JointPose, CodegenError> {
    let joint = &g.robot().joints[j];
    let pj = &joint.parent_T_joint;
    let r0 = pj.rot;
    let p0 = pj.trans;
    let axis = match joint.motion() {
        JointMotion::RevoluteAxis { k, sign } => {
            let mut u = Vec3::zeros();
            u[k] = sign;
            Some(u)
        }
        JointMotion::Revolute(u) => Some(u),
        JointMotion::Prismatic(_) => None,
        JointMotion::Screw => {
            return Err(CodegenError::Unsupported(format!(
                "joint \"{}\" is a general screw joint (rotation and translation): only revolute \
                 and prismatic joints are generated",
                joint.name
            )))
        }
    };
    match axis {
        Some(u) => {
            // Rot(u, q) = c (I − u uᵀ) + s [u] + u uᵀ (Rodrigues).
            let uu = u * u.transpose();
            let (cc, cs, c1) = (Mat3::identity() - uu, skew(&u), uu);
            let (s, c) = t.sin_cos(oq + j);
            let rot_q = lin_m3(t, &cc, &cs, &c1, s, c);
            let rot = lin_m3(t, &(r0 * cc), &(r0 * cs), &(r0 * c1), s, c);
            let pr = skew(&p0) * r0;
            let p_cross_rot = lin_m3(t, &(pr * cc), &(pr * cs), &(pr * c1), s, c);
            Ok(JointPose {
                rot,
                rot0: const_m3(&r0),
                rot_q,
                trans: const_v3(&p0),
                p_cross_rot,
            })
        }
        None => {
            // p = R_0 (a q) + p_0; R = R_0.
            let JointMotion::Prismatic(a) = joint.motion() else {
                unreachable!("prismatic")
            };
            let q = t.input(Input::Q, oq + j);
            let ra = r0 * a;
            let mut trans = [E::C(0.0); 3];
            for (k, e) in trans.iter_mut().enumerate() {
                let x = t.mul(E::C(snap(ra[k])), q);
                *e = t.add(x, E::C(snap(p0[k])));
            }
            let rot = const_m3(&r0);
            let mut p_cross_rot = [[E::C(0.0); 3]; 3];
            for c in 0..3 {
                let col = [rot[0][c], rot[1][c], rot[2][c]];
                let x = cross(t, &trans, &col);
                for r in 0..3 {
                    p_cross_rot[r][c] = x[r];
                }
            }
            let mut id = [[E::C(0.0); 3]; 3];
            for (k, row) in id.iter_mut().enumerate() {
                row[k] = E::C(1.0);
            }
            Ok(JointPose {
                rot,
                rot0: const_m3(&r0),
                rot_q: id,
                trans,
                p_cross_rot,
            })
        }
    }
}

impl JointPose {
    /// `Rᵀ x = Rot(q)ᵀ (R_0ᵀ x)`.
    fn tr_mul(&self, t: &mut Tape, x: &V3) -> V3 {
        let y = mat_tr_vec(t, &self.rot0, x);
        mat_tr_vec(t, &self.rot_q, &y)
    }
}

/// The range of `v`'s block in factor `f`.
pub(crate) fn block_of(graph: &Graph, f: FactorId, v: VarId) -> Result<Range<usize>, CodegenError> {
    (graph.factor_blocks(f).position(|(w, _)| w == v))
        .map(|k| graph.block_range(f, k))
        .ok_or_else(|| {
            CodegenError::Internal(format!(
                "factor {} has no block on {}",
                f.0,
                graph.var_name(v)
            ))
        })
}

/// The floating base's variables and wrench-balance factor (6), found by name and role.
pub struct BaseGraph {
    /// `Vdot[0]`, where the root's q̈ is not given.
    pub twist_accel: Option<VarId>,
    /// `F[0]`, where the root's τ is not given.
    pub wrench: Option<VarId>,
    /// Eq. (6) of the base.
    pub factor: FactorId,
}

/// The floating base of `g`, if it has one.
pub fn base_graph(g: &DynamicsGraph) -> Result<Option<BaseGraph>, CodegenError> {
    if g.robot().floating_base.is_none() {
        return Ok(None);
    }
    let graph = g.graph();
    let role = FactorRole::Wrench(g.robot().dof());
    let factor = (0..graph.num_factors())
        .map(FactorId)
        .find(|&f| g.factor_role(f) == role)
        .ok_or_else(|| CodegenError::Internal("no wrench balance of the floating base".into()))?;
    Ok(Some(BaseGraph {
        twist_accel: graph.var("Vdot[0]"),
        wrench: graph.var("F[0]"),
        factor,
    }))
}

/// The fill's result: the value arena and what the read-back of a floating base needs.
pub struct Filled {
    /// Every entry of [`fgdyn_elim::Graph::new_values`], symbolic.
    pub values: Vec<E>,
    /// Every body's twist `V_i = [ω; v]` (eq. 4), in its own frame.
    pub twist: Vec<(V3, V3)>,
    /// Every body's gravity `g_i = R_iᵀ g_p` (world gravity in its frame): the shift between
    /// the stored `V̇_i − [0; g_i]` and the true `V̇_i` (see the module docs).
    pub gravity_body: Vec<V3>,
    /// Every body's pose in the base frame (the world for a fixed base), `(0_R_i, 0_p_i)`.
    pub base_pose: Vec<(M3, V3)>,
    /// `g_0`: the world's gravity in the base frame (`R_0ᵀ g` of a floating base, `g` itself
    /// for a fixed base).
    pub gravity_base: V3,
    /// `[0; g_0]` (as `[ω; v]`) to add to the solved `Vdot[0]` (see the module docs); zero
    /// without a floating base or where its q̈ is given.
    pub base_shift: [E; 6],
}

/// `[ω; v]` from 6 input entries stored `[v; ω]` from `at` (Pinocchio's order).
fn twist_input(t: &mut Tape, inp: Input, at: usize) -> (V3, V3) {
    let e = |t: &mut Tape, k: usize| t.input(inp, at + k);
    let v = [e(t, 0), e(t, 1), e(t, 2)];
    let w = [e(t, 3), e(t, 4), e(t, 5)];
    (w, v)
}

/// `R_0 = world_R_base`, the rotation of the root quaternion `q[3..7] = (x, y, z, w)`
/// normalised (`s = 2 / |q|²` in the unit-quaternion formula, as `rot_from_unit_quat` of the
/// normalised one). The tape is hash-consed: every caller shares the same nodes.
pub(crate) fn root_rotation(t: &mut Tape) -> M3 {
    let [x, y, z, w] = [3, 4, 5, 6].map(|k| t.input(Input::Q, k));
    let sq = [x, y, z, w].map(|a| t.mul(a, a));
    let n2 = t.dot(&[E::C(1.0); 4], &sq);
    let inv = t.recip(n2);
    let s = t.mul(E::C(2.0), inv);
    let m = |t: &mut Tape, a: E, b: E| {
        let p = t.mul(a, b);
        t.mul(s, p)
    };
    let (xx, yy, zz) = (m(t, x, x), m(t, y, y), m(t, z, z));
    let (xy, xz, yz) = (m(t, x, y), m(t, x, z), m(t, y, z));
    let (xw, yw, zw) = (m(t, x, w), m(t, y, w), m(t, z, w));
    let one_minus = |t: &mut Tape, a: E, b: E| {
        let ab = t.add(a, b);
        t.sub(E::C(1.0), ab)
    };
    [
        [one_minus(t, yy, zz), t.sub(xy, zw), t.add(xz, yw)],
        [t.add(xy, zw), one_minus(t, xx, zz), t.sub(yz, xw)],
        [t.sub(xz, yw), t.add(yz, xw), one_minus(t, xx, yy)],
    ]
}

/// `0_T_w = (w_T_0)⁻¹ = (R_0ᵀ, −R_0ᵀ p_0)`: the world's pose in the base frame of a floating
/// base, from the root position `p_0 = q[0..3]` and [`root_rotation`] (what a loop joint with
/// a world side needs: the other side's pose is in the base frame).
pub(crate) fn world_in_base(t: &mut Tape) -> (M3, V3) {
    let r0 = root_rotation(t);
    let p0 = [0, 1, 2].map(|k| t.input(Input::Q, k));
    let rp = mat_tr_vec(t, &r0, &p0);
    let rt: M3 = std::array::from_fn(|r| std::array::from_fn(|c| r0[c][r]));
    (rt, [t.neg(rp[0]), t.neg(rp[1]), t.neg(rp[2])])
}

/// `g_0 = R_0ᵀ g` ([`root_rotation`]).
fn base_gravity(t: &mut Tape, gravity: &Vec3) -> V3 {
    let r = root_rotation(t);
    mat_tr_vec(t, &r, &const_v3(gravity))
}

/// The bias of eq. (6) without gravity (it is in `V̇_0`): `ad(V)ᵀ G V = [−ω × m_o − v × f;
/// −ω × f]`, `m_o = I_o ω + h × v`, `f = m v − h × ω`.
fn wrench_bias(t: &mut Tape, gi: &OriginInertia, w: &V3, v: &V3) -> (V3, V3) {
    let (mo, fl) = inertia_times(t, gi, w, v);
    let a1 = cross(t, w, &mo);
    let a2 = cross(t, v, &fl);
    let s12 = add3(t, &a1, &a2);
    let rhs_w = [t.neg(s12[0]), t.neg(s12[1]), t.neg(s12[2])];
    let wf = cross(t, w, &fl);
    let rhs_v = [t.neg(wf[0]), t.neg(wf[1]), t.neg(wf[2])];
    (rhs_w, rhs_v)
}

/// `G [ω; v] = [I_o ω + h × v; m v − h × ω]`.
fn inertia_times(t: &mut Tape, gi: &OriginInertia, w: &V3, v: &V3) -> (V3, V3) {
    let io = const_m3(&gi.io);
    let h = const_v3(&gi.h);
    let iow = mat_vec(t, &io, w);
    let hv = cross(t, &h, v);
    let mo = add3(t, &iow, &hv);
    let m = E::C(gi.mass);
    let mv = [t.mul(m, v[0]), t.mul(m, v[1]), t.mul(m, v[2])];
    let hw = cross(t, &h, w);
    (mo, sub3(t, &mv, &hw))
}

/// Writes `−Ad(T_{i,p})` at `neg` (if any) and `Ad(T_{i,p})ᵀ` at `tr`, both 6×6 column-major;
/// `Ad = [Rᵀ 0; L Rᵀ]` with `L = ([p] R)ᵀ`.
fn put_adjoint(t: &mut Tape, values: &mut [E], pose: &JointPose, neg: Option<usize>, tr: usize) {
    let (rot, pr) = (&pose.rot, &pose.p_cross_rot);
    for r in 0..3 {
        for c in 0..3 {
            // Ad: (r, c) = Rᵀ[r][c] = R[c][r]; (3 + r, c) = L[r][c] = pr[c][r];
            // (3 + r, 3 + c) = R[c][r].
            let (rt, l) = (rot[c][r], pr[c][r]);
            if let Some(neg) = neg {
                let (nrt, nl) = (t.neg(rt), t.neg(l));
                values[neg + c * 6 + r] = nrt;
                values[neg + c * 6 + 3 + r] = nl;
                values[neg + (3 + c) * 6 + 3 + r] = nrt;
            }
            // Adᵀ: (c, r) of Ad at (r, c) of Adᵀ.
            values[tr + r * 6 + c] = rt;
            values[tr + (3 + r) * 6 + c] = l;
            values[tr + (3 + r) * 6 + 3 + c] = rt;
        }
    }
}

/// The symbolic value arena of `g` for one state: every entry of [`fgdyn_elim::Graph::new_values`]
/// as the generated code computes it from `q`, `qd` and `known` (fixed or floating base).
pub fn fill(t: &mut Tape, g: &DynamicsGraph, gravity: Vec3) -> Result<Filled, CodegenError> {
    let graph = g.graph();
    let robot = g.robot();
    let n = robot.dof();
    let base = base_graph(g)?;
    let (oq, ov) = match base {
        Some(_) => (ROOT_NQ, ROOT_NV),
        None => (0, 0),
    };
    let mut values: Vec<E> = graph.new_values().into_iter().map(E::C).collect();
    let zero3 = [E::C(0.0); 3];
    // The base: its twist V_0 and the given base acceleration a_0 = V̇_0 − [0; g_0] (None
    // where V̇_0 is unknown; a fixed base: V_0 = 0, a_0 = [0; −g]).
    let (w0, v0, a0, shift, g0) = match &base {
        None => (
            zero3,
            zero3,
            Some((zero3, const_v3(&(-gravity)))),
            zero3,
            const_v3(&gravity),
        ),
        Some(b) => {
            let (w0, v0) = twist_input(t, Input::Qd, 0);
            let g0 = base_gravity(t, &gravity);
            match b.twist_accel {
                Some(_) => (w0, v0, None, g0, g0),
                None => {
                    let (aw, av) = twist_input(t, Input::Known, 0);
                    (w0, v0, Some((aw, sub3(t, &av, &g0))), zero3, g0)
                }
            }
        }
    };
    let mut twist: Vec<(V3, V3)> = Vec::with_capacity(n);
    // g_i (only the contacts' read it; the others are dead code the emitter drops).
    let mut gravity_body: Vec<V3> = Vec::with_capacity(n);
    let mut base_pose: Vec<(M3, V3)> = Vec::with_capacity(n);
    for i in 0..n {
        let [accel_f, wrench_f, torque_f] = g.factors_of(i);
        let joint = &robot.joints[i];
        let a = joint.screw_axis;
        let (aw, av) = (Vec3::new(a[0], a[1], a[2]), Vec3::new(a[3], a[4], a[5]));
        let qdd_known = g.known()[i] == Known::Qdd;
        let body = &robot.bodies[i];
        let (va_i, f_i) = (g.twist_accel_vars()[i], g.wrench_vars()[i]);
        // Constant blocks (new_workspace): −A_i on q̈_i in (5), G_i in (6), A_iᵀ in (7).
        if let (Some(qdd), _) = g.joint_unknowns(i) {
            let r = block_of(graph, accel_f, qdd)?;
            for (d, x) in values[r].iter_mut().zip(a.iter()) {
                *d = E::C(-x);
            }
        }
        let r = block_of(graph, wrench_f, va_i)?;
        let gm = body.inertia.matrix();
        for (d, x) in values[r].iter_mut().zip(gm.as_slice()) {
            *d = E::C(*x);
        }
        let r = block_of(graph, torque_f, f_i)?;
        for (d, x) in values[r].iter_mut().zip(a.iter()) {
            *d = E::C(*x);
        }
        // (4): V_i = Ad(T_{i,p}) V_p + A_i q̇_i.
        let pose = joint_pose(t, g, i, oq)?;
        let qd = t.input(Input::Qd, ov + i);
        let (jw, jv) = (scale3(t, &aw, qd), scale3(t, &av, qd));
        let (wp, vp) = match joint.parent {
            None => (w0, v0),
            Some(pi) => twist[pi],
        };
        let rw = pose.tr_mul(t, &wp);
        let pxw = cross(t, &pose.trans, &wp);
        let d = sub3(t, &vp, &pxw);
        let rv = pose.tr_mul(t, &d);
        let (w, v) = (add3(t, &rw, &jw), add3(t, &rv, &jv));
        twist.push((w, v));
        let gp = match joint.parent {
            None => g0,
            Some(pi) => gravity_body[pi],
        };
        gravity_body.push(pose.tr_mul(t, &gp));
        // 0_T_i = 0_T_p · parent_T_body (only the contacts' minimum-norm rows read it).
        base_pose.push(match joint.parent {
            None => (pose.rot, pose.trans),
            Some(pi) => {
                let (rp, pp) = base_pose[pi];
                let rot = mat_mul(t, &rp, &pose.rot);
                let rt = mat_vec(t, &rp, &pose.trans);
                (rot, add3(t, &pp, &rt))
            }
        });
        // (5) rhs: ad(V_i) A_i q̇_i (+ A_i q̈_i if known, + Ad a_0 at a root whose V̇_0 is given).
        let mut rhs_w = cross(t, &w, &jw);
        let x = cross(t, &v, &jw);
        let y = cross(t, &w, &jv);
        let mut rhs_v = add3(t, &x, &y);
        if qdd_known {
            let qdd = t.input(Input::Known, ov + i);
            let (a_w, a_v) = (scale3(t, &aw, qdd), scale3(t, &av, qdd));
            rhs_w = add3(t, &rhs_w, &a_w);
            rhs_v = add3(t, &rhs_v, &a_v);
        }
        // −Ad on V̇_p in (5) (where it is a variable), Adᵀ on F_i in the parent's (6).
        let (parent_accel, parent_wrench) = match (joint.parent, &base) {
            (Some(pi), _) => (Some(g.twist_accel_vars()[pi]), Some(g.factors_of(pi)[1])),
            (None, Some(b)) => (b.twist_accel, Some(b.factor)),
            (None, None) => (None, None),
        };
        let neg = match parent_accel {
            Some(vp) => Some(block_of(graph, accel_f, vp)?.start),
            None => None,
        };
        if let Some(pf) = parent_wrench {
            let tr = block_of(graph, pf, f_i)?.start;
            put_adjoint(t, &mut values, &pose, neg, tr);
        }
        if let (None, Some((a0w, a0v))) = (joint.parent, &a0) {
            // Ad(T_{i,0}) a_0 = [Rᵀ a_ω; Rᵀ (a_v − p × a_ω)].
            let ra = pose.tr_mul(t, a0w);
            let pxa = cross(t, &pose.trans, a0w);
            let d = sub3(t, a0v, &pxa);
            let rv = pose.tr_mul(t, &d);
            rhs_w = add3(t, &rhs_w, &ra);
            rhs_v = add3(t, &rhs_v, &rv);
        }
        let r = graph.rhs_range(accel_f).start;
        values[r..r + 3].copy_from_slice(&rhs_w);
        values[r + 3..r + 6].copy_from_slice(&rhs_v);
        // (6) rhs: ad(V_i)ᵀ G_i V_i (gravity is in V̇_0).
        let gi = OriginInertia::from_inertia(&body.inertia);
        let (rhs_w, rhs_v) = wrench_bias(t, &gi, &w, &v);
        let r = graph.rhs_range(wrench_f).start;
        values[r..r + 3].copy_from_slice(&rhs_w);
        values[r + 3..r + 6].copy_from_slice(&rhs_v);
        // (7) rhs: τ_j if known, else 0.
        values[graph.rhs_range(torque_f).start] = if qdd_known {
            E::C(0.0)
        } else {
            t.input(Input::Known, ov + i)
        };
    }
    if let (Some(b), Some(fb)) = (&base, &robot.floating_base) {
        // (6) of the base: −F_0 + Σ_c Ad(T_{c,0})ᵀ F_c + G_0 V̇_0 = ad(V_0)ᵀ G_0 V_0 (+ F_0
        // where τ_root is given, − G_0 a_0 where q̈_root is given); G_0 on V̇_0 where unknown.
        let gi = OriginInertia::from_inertia(&fb.body.inertia);
        if let Some(va) = b.twist_accel {
            let r = block_of(graph, b.factor, va)?;
            let gm = fb.body.inertia.matrix();
            for (d, x) in values[r].iter_mut().zip(gm.as_slice()) {
                *d = E::C(*x);
            }
        }
        let (mut rhs_w, mut rhs_v) = wrench_bias(t, &gi, &w0, &v0);
        if b.wrench.is_none() && b.twist_accel.is_some() {
            // τ_root = [f; m]: our wrench [m; f] (both q̈ and τ given: the unactuated root of
            // inverse dynamics with contacts, τ_root = 0).
            let (m, f) = twist_input(t, Input::Known, 0);
            rhs_w = add3(t, &rhs_w, &m);
            rhs_v = add3(t, &rhs_v, &f);
        }
        if let Some((a0w, a0v)) = &a0 {
            let (gw, gv) = inertia_times(t, &gi, a0w, a0v);
            rhs_w = sub3(t, &rhs_w, &gw);
            rhs_v = sub3(t, &rhs_v, &gv);
        }
        let r = graph.rhs_range(b.factor).start;
        values[r..r + 3].copy_from_slice(&rhs_w);
        values[r + 3..r + 6].copy_from_slice(&rhs_v);
    }
    Ok(Filled {
        values,
        twist,
        gravity_body,
        base_pose,
        gravity_base: g0,
        base_shift: [zero3[0], zero3[1], zero3[2], shift[0], shift[1], shift[2]],
    })
}
