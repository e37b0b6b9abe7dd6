//! The fill of eqs. (4)–(7) on symbolic values: the same formulas as
//! `DynamicsPlan::new_workspace` and `DynamicsPlan::fill`, with the robot's constants folded.
//!
//! One difference in form, not in result: gravity enters as the fictitious base acceleration
//! `V̇_0 = [0; −g]` (as in Featherstone's and Pinocchio's RNEA) instead of `G_i [0; g_i]` in
//! every (6). Then `V̇_i` holds `V̇_i − [0; g_i]`, which satisfies (5) with the same `Ad`
//! (gravity is the same vector rotated into each body), and (6) loses its gravity term, so
//! `F`, `τ` and `q̈` are unchanged. The generated code never rotates gravity body by body.

use crate::expr::{Input, Tape, E};
use crate::CodegenError;
use fgdyn_dynamics::{DynamicsGraph, Known};
use fgdyn_model::JointMotion;
use fgdyn_spatial::{Mat3, OriginInertia, Vec3};

type V3 = [E; 3];
/// A 3×3 matrix of symbolic entries, row-major.
type M3 = [[E; 3]; 3];

/// Coefficients below this (in rotations, metres) are rounding noise of `rpy` angles at
/// multiples of π/2 and are folded to zero: the change in any result is below 1e-15
/// relative.
const SNAP: f64 = 1e-15;

fn snap(x: f64) -> f64 {
    if x.abs() < SNAP {
        0.0
    } else {
        x
    }
}

fn cross(t: &mut Tape, a: &V3, b: &V3) -> V3 {
    let mut out = [E::C(0.0); 3];
    for (k, o) in out.iter_mut().enumerate() {
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        let x = t.mul(a[i], b[j]);
        let y = t.mul(a[j], b[i]);
        *o = t.sub(x, y);
    }
    out
}

fn add3(t: &mut Tape, a: &V3, b: &V3) -> V3 {
    [t.add(a[0], b[0]), t.add(a[1], b[1]), t.add(a[2], b[2])]
}

fn sub3(t: &mut Tape, a: &V3, b: &V3) -> V3 {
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
fn mat_vec(t: &mut Tape, m: &M3, v: &V3) -> V3 {
    [t.dot(&m[0], v), t.dot(&m[1], v), t.dot(&m[2], v)]
}

/// `mᵀ v`.
fn mat_tr_vec(t: &mut Tape, m: &M3, v: &V3) -> V3 {
    let col = |k: usize| [m[0][k], m[1][k], m[2][k]];
    [t.dot(&col(0), v), t.dot(&col(1), v), t.dot(&col(2), v)]
}

fn const_m3(m: &Mat3) -> M3 {
    let mut out = [[E::C(0.0); 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, e) in row.iter_mut().enumerate() {
            *e = E::C(snap(m[(r, c)]));
        }
    }
    out
}

fn const_v3(v: &Vec3) -> V3 {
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

fn joint_pose(t: &mut Tape, g: &DynamicsGraph, j: usize) -> Result<JointPose, CodegenError> {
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
            let (s, c) = t.sin_cos(j);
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
            let q = t.input(Input::Q, j);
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

/// The symbolic value arena of `g` for one state: every entry of [`fgdyn_elim::Graph::new_values`]
/// as the generated code computes it from `q`, `qd` and `known`.
pub fn fill(t: &mut Tape, g: &DynamicsGraph, gravity: Vec3) -> Result<Vec<E>, CodegenError> {
    let graph = g.graph();
    let robot = g.robot();
    let n = robot.dof();
    let mut values: Vec<E> = graph.new_values().into_iter().map(E::C).collect();
    let mut twist: Vec<(V3, V3)> = Vec::with_capacity(n);
    for i in 0..n {
        let [accel_f, wrench_f, torque_f] = g.factors_of(i);
        let joint = &robot.joints[i];
        let a = joint.screw_axis;
        let (aw, av) = (Vec3::new(a[0], a[1], a[2]), Vec3::new(a[3], a[4], a[5]));
        let qdd_known = g.known()[i] == Known::Qdd;
        let body = &robot.bodies[i];
        // Constant blocks (new_workspace): −A_i on q̈_i in (5), G_i in (6), A_iᵀ in (7).
        if !qdd_known {
            let k = if joint.parent.is_some() { 2 } else { 1 };
            let r = graph.block_range(accel_f, k);
            for (d, x) in values[r].iter_mut().zip(a.iter()) {
                *d = E::C(-x);
            }
        }
        let k = 1 + body.children.len();
        let r = graph.block_range(wrench_f, k);
        let gm = body.inertia.matrix();
        for (d, x) in values[r].iter_mut().zip(gm.as_slice()) {
            *d = E::C(*x);
        }
        let r = graph.block_range(torque_f, 0);
        for (d, x) in values[r].iter_mut().zip(a.iter()) {
            *d = E::C(*x);
        }
        // (4): V_i = Ad(T_{i,p}) V_p + A_i q̇_i.
        let pose = joint_pose(t, g, i)?;
        let qd = t.input(Input::Qd, i);
        let (jw, jv) = (scale3(t, &aw, qd), scale3(t, &av, qd));
        let (w, v) = match joint.parent {
            None => (jw, jv),
            Some(pi) => {
                let (wp, vp) = twist[pi];
                let rw = pose.tr_mul(t, &wp);
                let pxw = cross(t, &pose.trans, &wp);
                let d = sub3(t, &vp, &pxw);
                let rv = pose.tr_mul(t, &d);
                (add3(t, &rw, &jw), add3(t, &rv, &jv))
            }
        };
        twist.push((w, v));
        // (5) rhs: ad(V_i) A_i q̇_i (+ A_i q̈_i if known, + Ad V̇_0 = [0; −Rᵀ g] at a root).
        let mut rhs_w = cross(t, &w, &jw);
        let x = cross(t, &v, &jw);
        let y = cross(t, &w, &jv);
        let mut rhs_v = add3(t, &x, &y);
        if qdd_known {
            let qdd = t.input(Input::Known, i);
            let (a_w, a_v) = (scale3(t, &aw, qdd), scale3(t, &av, qdd));
            rhs_w = add3(t, &rhs_w, &a_w);
            rhs_v = add3(t, &rhs_v, &a_v);
        }
        match joint.parent {
            Some(_) => {
                // −Ad at (5)'s block on V̇_p, Adᵀ at the parent's (6) block on F_i, both 6×6
                // column-major; Ad = [Rᵀ 0; L Rᵀ] with L = ([p] R)ᵀ.
                let neg = graph.block_range(accel_f, 1).start;
                let pi = joint.parent.expect("parent");
                let kc = robot.bodies[pi]
                    .children
                    .iter()
                    .position(|&c| c == i)
                    .expect("a child of its parent");
                let tr = graph.block_range(g.factors_of(pi)[1], 1 + kc).start;
                let (rot, pr) = (&pose.rot, &pose.p_cross_rot);
                for r in 0..3 {
                    for c in 0..3 {
                        // Ad: (r, c) = Rᵀ[r][c] = R[c][r]; (3 + r, c) = L[r][c] = pr[c][r];
                        // (3 + r, 3 + c) = R[c][r].
                        let (rt, l) = (rot[c][r], pr[c][r]);
                        let (nrt, nl) = (t.neg(rt), t.neg(l));
                        values[neg + c * 6 + r] = nrt;
                        values[neg + c * 6 + 3 + r] = nl;
                        values[neg + (3 + c) * 6 + 3 + r] = nrt;
                        // Adᵀ: (c, r) of Ad at (r, c) of Adᵀ.
                        values[tr + r * 6 + c] = rt;
                        values[tr + (3 + r) * 6 + c] = l;
                        values[tr + (3 + r) * 6 + 3 + c] = rt;
                    }
                }
            }
            None => {
                let neg_g = const_v3(&(-gravity));
                let a0 = pose.tr_mul(t, &neg_g);
                rhs_v = add3(t, &rhs_v, &a0);
            }
        }
        let r = graph.rhs_range(accel_f).start;
        values[r..r + 3].copy_from_slice(&rhs_w);
        values[r + 3..r + 6].copy_from_slice(&rhs_v);
        // (6) rhs: ad(V_i)ᵀ G_i V_i = [−ω × m_o − v × f; −ω × f], with
        // m_o = I_o ω + h × v, f = m v − h × ω (gravity is in V̇_0).
        let gi = OriginInertia::from_inertia(&body.inertia);
        let io = const_m3(&gi.io);
        let h = const_v3(&gi.h);
        let iow = mat_vec(t, &io, &w);
        let hv = cross(t, &h, &v);
        let mo = add3(t, &iow, &hv);
        let mv = scale3(t, &Vec3::new(gi.mass, gi.mass, gi.mass), E::C(1.0));
        let mv = [t.mul(mv[0], v[0]), t.mul(mv[1], v[1]), t.mul(mv[2], v[2])];
        let hw = cross(t, &h, &w);
        let fl = sub3(t, &mv, &hw);
        let a1 = cross(t, &w, &mo);
        let a2 = cross(t, &v, &fl);
        let s12 = add3(t, &a1, &a2);
        let rhs_w = [t.neg(s12[0]), t.neg(s12[1]), t.neg(s12[2])];
        let wf = cross(t, &w, &fl);
        let rhs_v = [t.neg(wf[0]), t.neg(wf[1]), t.neg(wf[2])];
        let r = graph.rhs_range(wrench_f).start;
        values[r..r + 3].copy_from_slice(&rhs_w);
        values[r + 3..r + 6].copy_from_slice(&rhs_v);
        // (7) rhs: τ_j if known, else 0.
        values[graph.rhs_range(torque_f).start] = if qdd_known {
            E::C(0.0)
        } else {
            t.input(Input::Known, i)
        };
    }
    Ok(values)
}
