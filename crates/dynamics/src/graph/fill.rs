//! The numeric fill of the one graph for one state: the input checks, kinematics (eq. 4) and
//! the values of eqs. (5)–(7) per joint from its `FillJoint`, the floating base's eq. (6), then
//! the loop factors (`crate::loops`).

use super::{DynamicsGraph, Input, Layout, Output};
use crate::DynamicsError;
use fgdyn_model::floating::{self, ROOT_NQ, ROOT_NV};
use fgdyn_spatial::{OriginInertia, Pose, Twist, Vec3};

/// Writes `[a; b]` into `dst[off..off + 6]`.
#[inline(always)]
pub(super) fn put_pair(dst: &mut [f64], off: usize, a: &Vec3, b: &Vec3) {
    let dst: &mut [f64; 6] = (&mut dst[off..off + 6]).try_into().expect("6 entries");
    *dst = [a.x, a.y, a.z, b.x, b.y, b.z];
}

/// Writes the blocks of `Ad = Ad(T_{i,p})`, `T_{i,p} = parent_T_body⁻¹ = (Rᵀ, −Rᵀ p)`:
/// `−Ad` at `neg_off` and `Adᵀ` at `tr_off` (6×6, column-major), from `R` and `p` without
/// forming the inverse or the 6×6 matrix. `Ad = [Rᵀ 0; L Rᵀ]` with `L = ([p] R)ᵀ`, i.e. row `r`
/// of `L` is `u_r = p × R e_r`. The zero blocks (upper right of `Ad`, lower left of `Adᵀ`) are
/// not written: they hold the zeros of [`Graph::new_values`] and nothing else writes there.
#[inline(always)]
pub(super) fn put_adjoint_pair(
    values: &mut [f64],
    neg_off: usize,
    tr_off: usize,
    parent_T_body: &Pose,
) {
    let u = adjoint_u(parent_T_body);
    let r = &parent_T_body.rot;
    let neg: &mut [f64; 36] = (&mut values[neg_off..neg_off + 36])
        .try_into()
        .expect("6×6 block");
    for c in 0..3 {
        for k in 0..3 {
            // column c: rows 0..3 = −(Rᵀ) e_c = −(row c of R), rows 3..6 = −L e_c.
            neg[k + 6 * c] = -r[(c, k)];
            neg[3 + k + 6 * c] = -u[k][c];
            // column 3 + c: rows 3..6 = −(row c of R).
            neg[3 + k + 6 * (3 + c)] = -r[(c, k)];
        }
    }
    put_adjoint_tr(values, tr_off, r, &u);
}

/// Rows `u_r = p × R e_r` of `L` (see [`put_adjoint_pair`]).
#[inline(always)]
fn adjoint_u(parent_T_body: &Pose) -> [Vec3; 3] {
    let (r, p) = (&parent_T_body.rot, &parent_T_body.trans);
    let col = |c: usize| Vec3::new(r[(0, c)], r[(1, c)], r[(2, c)]);
    [p.cross(&col(0)), p.cross(&col(1)), p.cross(&col(2))]
}

/// The `Adᵀ` block of [`put_adjoint_pair`] alone.
#[inline(always)]
fn put_adjoint_tr(values: &mut [f64], tr_off: usize, r: &fgdyn_spatial::Mat3, u: &[Vec3; 3]) {
    let tr: &mut [f64; 36] = (&mut values[tr_off..tr_off + 36])
        .try_into()
        .expect("6×6 block");
    for c in 0..3 {
        for k in 0..3 {
            // Adᵀ column c: rows 0..3 = R e_c; column 3 + c: rows 0..3 = u_c, rows 3..6 = R e_c.
            tr[k + 6 * c] = r[(k, c)];
            tr[k + 6 * (3 + c)] = u[c][k];
            tr[3 + k + 6 * (3 + c)] = r[(k, c)];
        }
    }
}

/// The bias of eq. (6): `ad(V)ᵀ G V + G [0; g]` as (moment, force), with `G V = (m_o, f) =
/// [I_o ω + h × v; m v − h × ω]`, `ad(V)ᵀ (m_o, f) = [−ω × m_o − v × f; −ω × f]` and
/// `G [0; g] = [h × g; m g]`.
#[inline(always)]
pub(super) fn wrench_bias(gi: &OriginInertia, w: &Vec3, v: &Vec3, gravity: &Vec3) -> (Vec3, Vec3) {
    let mo = gi.io * w + gi.h.cross(v);
    let fl = v * gi.mass - gi.h.cross(w);
    (
        gi.h.cross(gravity) - w.cross(&mo) - v.cross(&fl),
        gravity * gi.mass - w.cross(&fl),
    )
}

impl DynamicsGraph {
    /// Checks the lengths and finiteness of one state's inputs; gives `world_T_base` (the
    /// identity for a fixed base).
    pub(crate) fn check_input(&self, input: &Input) -> Result<Pose, DynamicsError> {
        let g = self;
        let robot = &g.robot;
        let (n, nl) = (robot.dof(), g.loops.len());
        // Fast path for the valid case (no early exit, so the test vectorises).
        let finite = fgdyn_model::all_in_range;
        // Entries of the root joint in q̇, q̈, τ (6 with a floating base).
        let ov = if g.base.is_some() { ROOT_NV } else { 0 };
        let world_T_base = if ov == 0 {
            for (what, v) in [("q", input.q), ("qd", input.qd)] {
                if v.len() != n || !finite(v) {
                    robot.check_vector(what, v)?;
                }
            }
            Pose::identity()
        } else {
            let (world_T_base, _) = robot.split_q(input.q)?;
            if input.qd.len() != n + ov {
                return Err(DynamicsError::Length {
                    what: "qd",
                    got: input.qd.len(),
                    expected: n + ov,
                });
            }
            if !finite(input.qd) {
                let j = input.qd.iter().position(|x| !fgdyn_model::in_range(*x));
                let j = j.unwrap_or(0);
                return Err(fgdyn_model::QueryError::bad_value(
                    format!("qd[{j}] ({})", g.layout_name(j)),
                    input.qd[j],
                )
                .into());
            }
            if input.base_accel != Twist::zeros() {
                return Err(DynamicsError::Unsupported(format!(
                    "robot \"{}\": a base acceleration V̇_0 with a floating base (give the \
                     root joint's q̈ instead)",
                    robot.name
                )));
            }
            world_T_base
        };
        let joints = &g.problem.joints;
        for (what, v, given) in [
            (
                "qdd",
                input.qdd,
                crate::TreeJoint::qdd_known as fn(_) -> bool,
            ),
            ("tau", input.tau, crate::TreeJoint::tau_known),
        ] {
            // The root joint's entries, the tree joints, optionally followed by the loop joints.
            if v.len() != n + ov && (nl == 0 || v.len() != n + ov + nl) {
                return Err(DynamicsError::Length {
                    what,
                    got: v.len(),
                    expected: n + ov + nl,
                });
            }
            // Every entry in range (the ones not given too): nothing to look for per joint.
            if finite(v) {
                continue;
            }
            let root = std::iter::repeat_n(&g.problem.root, ov);
            let modes = root.chain(joints).chain(&g.problem.loops);
            for (j, (x, mode)) in v.iter().zip(modes).enumerate() {
                if given(*mode) && !fgdyn_model::in_range(*x) {
                    return Err(fgdyn_model::QueryError::bad_value(
                        format!("{what}[{j}] ({})", g.layout_name(j)),
                        *x,
                    )
                    .into());
                }
            }
        }
        if let Some(e) = input.ext {
            let expected = n + usize::from(ov > 0);
            if e.len() != expected {
                return Err(DynamicsError::Length {
                    what: "external wrenches",
                    got: e.len(),
                    expected,
                });
            }
        }
        Ok(world_T_base)
    }

    /// The joint of entry `j` of `q̇`, `q̈`, `τ` (the root joint's 6 with a floating base,
    /// then the tree joints, then the loop joints).
    pub(crate) fn layout_name(&self, j: usize) -> &str {
        let ov = if self.base.is_some() { ROOT_NV } else { 0 };
        let n = self.robot.dof();
        match (j.checked_sub(ov), &self.robot.floating_base) {
            (None, Some(f)) => &f.joint_name,
            (Some(k), _) if k < n => &self.robot.joints[k].name,
            (Some(k), _) => self.loops.get(k - n).map_or("?", |l| &l.spec.name),
            (None, None) => "?",
        }
    }

    /// Kinematics (eq. 4) and the numeric values of (5)–(7) for one state (inputs checked),
    /// then the loop factors if there are loops. `parent_T_body` (empty, or one per joint)
    /// receives each joint's `T_{p,i}(q_i)`.
    #[inline(always)]
    pub(super) fn fill(
        &self,
        lay: &Layout,
        (values, body_gravity, world_T_body, parent_T_body_out): (
            &mut [f64],
            &mut [Vec3],
            &mut [Pose],
            &mut [Pose],
        ),
        input: &Input,
        world_T_base: &Pose,
        out: &mut Output,
    ) {
        let g = self;
        let robot = &g.robot;
        let ext = input.ext;
        let loops = !g.loops.is_empty();
        // The root: a fixed base (V_0 = 0, V̇_0 = input.base_accel, gravity in the world frame),
        // or the floating base (V_0 = q̇_root, g_0 = R_0ᵀ g, V̇_0 = q̈_root where it is given).
        let (oq, ov) = if lay.base.is_some() {
            (ROOT_NQ, ROOT_NV)
        } else {
            (0, 0)
        };
        let (base_twist, base_gravity, base_accel) = match &lay.base {
            None => (Twist::zeros(), input.gravity, input.base_accel),
            Some(b) => (
                floating::twist_from_v(&input.qd[..ROOT_NV]),
                world_T_base.rot.tr_mul(&input.gravity),
                match b.qdd_known {
                    true => floating::twist_from_v(&input.qdd[..ROOT_NV]),
                    false => Twist::zeros(),
                },
            ),
        };
        let base_w = Vec3::new(base_twist[0], base_twist[1], base_twist[2]);
        let base_v = Vec3::new(base_twist[3], base_twist[4], base_twist[5]);
        let (q_in, qd_in) = (&input.q[oq..], &input.qd[ov..]);
        let (qdd_in, tau_in) = (&input.qdd[ov..], &input.tau[ov..]);
        for (i, f) in lay.fill.iter().enumerate() {
            // parent_T_body = (R, p); body_T_parent = (Rᵀ, −Rᵀ p) is never formed.
            let parent_T_body = robot.joint_transform(i, q_in[i]);
            let (r, p) = (&parent_T_body.rot, &parent_T_body.trans);
            // (4): V_i = Ad(T_{i,p}) V_p + A_i q̇_i, i.e. ω = Rᵀ ω_p + A_ω q̇,
            // v = Rᵀ (v_p − p × ω_p) + A_v q̇; gravity in the body frame g_i = Rᵀ g_p.
            let (qd, (aw, av)) = (qd_in[i], (&f.axis_ang, &f.axis_lin));
            let (jw, jv) = (aw * qd, av * qd);
            let (w, v, gravity_body) = match f.parent {
                None => (
                    r.tr_mul(&base_w) + jw,
                    r.tr_mul(&(base_v - p.cross(&base_w))) + jv,
                    r.tr_mul(&base_gravity),
                ),
                Some(pi) => {
                    let tp = &out.twist[pi];
                    let wp = Vec3::new(tp[0], tp[1], tp[2]);
                    let vp = Vec3::new(tp[3], tp[4], tp[5]);
                    (
                        r.tr_mul(&wp) + jw,
                        r.tr_mul(&(vp - p.cross(&wp))) + jv,
                        r.tr_mul(&body_gravity[pi]),
                    )
                }
            };
            out.twist[i] = Twist::new(w.x, w.y, w.z, v.x, v.y, v.z);
            body_gravity[i] = gravity_body;
            if loops {
                world_T_body[i] = match f.parent {
                    None => world_T_base.compose(&parent_T_body),
                    Some(pi) => world_T_body[pi].compose(&parent_T_body),
                };
            }
            // (5) rhs: ad(V_i) A_i q̇_i = [ω × jω; v × jω + ω × jv] (+ A_i q̈_i if known,
            // + Ad V̇_0 at the root).
            let mut rhs_w = w.cross(&jw);
            let mut rhs_v = v.cross(&jw) + w.cross(&jv);
            if f.qdd_known {
                let qdd = qdd_in[i];
                rhs_w += aw * qdd;
                rhs_v += av * qdd;
            }
            match f.adjoint {
                // −Ad(T_{i,p}) on V̇_p in (5), Ad(T_{i,p})ᵀ on F_i in the parent's (6).
                Some((off, child_off)) => put_adjoint_pair(values, off, child_off, &parent_T_body),
                None => {
                    if let Some(tr) = f.base_tr {
                        put_adjoint_tr(values, tr, r, &adjoint_u(&parent_T_body));
                    }
                    let a = parent_T_body.inv_act_twist(&base_accel);
                    rhs_w += Vec3::new(a[0], a[1], a[2]);
                    rhs_v += Vec3::new(a[3], a[4], a[5]);
                }
            }
            put_pair(values, f.accel_rhs, &rhs_w, &rhs_v);
            // (6) rhs: ad(V_i)ᵀ G_i V_i + G_i [0; g_i] + F^ext_i (see `wrench_bias`).
            let (mut rhs_w, mut rhs_v) = wrench_bias(&f.inertia, &w, &v, &gravity_body);
            if let Some(e) = ext {
                rhs_w += Vec3::new(e[i][0], e[i][1], e[i][2]);
                rhs_v += Vec3::new(e[i][3], e[i][4], e[i][5]);
            }
            put_pair(values, f.wrench_rhs, &rhs_w, &rhs_v);
            // (7) rhs: τ_j if known, else 0.
            values[f.torque_rhs] = if f.tau_known { tau_in[i] } else { 0.0 };
            if let Some(t) = parent_T_body_out.get_mut(i) {
                *t = parent_T_body;
            }
        }
        if let Some(b) = &lay.base {
            // (6) of the floating base: ad(V_0)ᵀ G_0 V_0 + G_0 [0; g_0] + F^ext_0, + F_0 where
            // τ_root is given, − G_0 V̇_0 where q̈_root is given.
            let gi = &b.inertia;
            let (mut rhs_w, mut rhs_v) = wrench_bias(gi, &base_w, &base_v, &base_gravity);
            if let Some(e) = ext {
                let e = &e[robot.dof()];
                rhs_w += Vec3::new(e[0], e[1], e[2]);
                rhs_v += Vec3::new(e[3], e[4], e[5]);
            }
            if b.tau_known {
                let f = floating::wrench_from_tau(&input.tau[..ROOT_NV]);
                rhs_w += Vec3::new(f[0], f[1], f[2]);
                rhs_v += Vec3::new(f[3], f[4], f[5]);
            }
            if b.qdd_known {
                let a = &base_accel;
                let (aw, av) = (Vec3::new(a[0], a[1], a[2]), Vec3::new(a[3], a[4], a[5]));
                rhs_w -= gi.io * aw + gi.h.cross(&av);
                rhs_v -= av * gi.mass - gi.h.cross(&aw);
            }
            put_pair(values, b.wrench_rhs, &rhs_w, &rhs_v);
        }
        if loops {
            g.fill_loops(input, values, (world_T_base, world_T_body), out);
        }
    }

    /// The numeric factor values of one state (layout of [`DynamicsGraph::graph`]), with the
    /// kinematic part of the output (twists; for loops `θ_k`, `θ̇_k`, loop frames) — the linear
    /// system [`DynamicsPlan::solve`](super::DynamicsPlan::solve) eliminates, for inspection or for solving it by other
    /// means (e.g. `Graph::dense`).
    pub fn values(&self, input: &Input) -> Result<(Vec<f64>, Output), DynamicsError> {
        let world_T_base = self.check_input(input)?;
        let n = self.robot.dof();
        let mut values = self.graph.new_values();
        self.write_constants(&mut values);
        let (mut gravity_body, mut world_T_body) =
            (vec![Vec3::zeros(); n], vec![Pose::identity(); n]);
        let mut out = self.new_output();
        let bufs = (
            &mut values[..],
            &mut gravity_body[..],
            &mut world_T_body[..],
            &mut [][..],
        );
        self.fill(&self.layout(), bufs, input, &world_T_base, &mut out);
        Ok((values, out))
    }

    /// An output of the right shape: `q̈`, `τ` of [`Robot::nv`] entries (the root joint's
    /// first with a floating base), the body vectors one per tree body, the loop vectors one
    /// per loop joint.
    pub(crate) fn new_output(&self) -> Output {
        let mut out = Output::default();
        self.shape_output(&mut out);
        out
    }

    /// Shapes `out` as [`DynamicsGraph::new_output`] (allocating only if the shape changes).
    pub(crate) fn shape_output(&self, out: &mut Output) {
        out.reshape_loops(self.robot.dof(), self.loops.len());
        let nv = self.robot.nv();
        out.qdd.resize(nv, 0.0);
        out.tau.resize(nv, 0.0);
    }
}
