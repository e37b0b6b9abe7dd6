//! The lane fill: [`DynamicsPlan::solve_into`]'s fill (kinematics, eq. 4, and the values of
//! (5)–(7)) for [`LANES`] states at once, on lane values ([`super::simd::Simd`]: AVX-512 or
//! AVX2 registers where the CPU has them, with fused multiply-adds and a branch-free sin/cos),
//! written straight into the interleaved values of the lane executor. The floating base's
//! quantities (its pose from the root q, `V_0`, `g_0 = R_0ᵀ g`, `V̇_0` and eq. (6) of the base)
//! are computed per lane with the scalar fill's formulas.

use super::fill::wrench_bias;
use super::lanes::LaneSolver;
use super::{BaseFill, DynamicsPlan, Input};
use crate::Known;
use fgdyn_elim::{Lane, LANES};
use fgdyn_model::floating::{self, ROOT_NQ, ROOT_NV};
use fgdyn_model::JointMotion;
use fgdyn_spatial::{Pose, Twist, Vec3};

#[cfg(target_arch = "x86_64")]
use super::simd::{Avx2, Avx512};
use super::simd::{Portable, Simd, SinCos};

/// `[e(0), e(1), e(2)]` for `arr3!(|k| e(k))`, written out: closures that compute on lane
/// values are not always inlined into the `target_feature` callers, and then call every
/// intrinsic as a function.
macro_rules! arr3 {
    (|$k:ident| $e:expr) => {
        [
            {
                let $k = 0;
                $e
            },
            {
                let $k = 1;
                $e
            },
            {
                let $k = 2;
                $e
            },
        ]
    };
}

/// Three lane values (a 3-vector per state).
type V3<S> = [S; 3];
/// A 3-vector per state in memory.
type L3 = [Lane; 3];

/// [`L3`] number `k` of `buf`.
#[inline(always)]
fn l3(buf: &[Lane], k: usize) -> &L3 {
    (&buf[3 * k..3 * k + 3]).try_into().expect("3 lanes")
}
#[inline(always)]
fn l3_mut(buf: &mut [Lane], k: usize) -> &mut L3 {
    (&mut buf[3 * k..3 * k + 3]).try_into().expect("3 lanes")
}

/// # Safety
/// The CPU must support `S`.
#[inline(always)]
unsafe fn load3<S: Simd>(v: &L3) -> V3<S> {
    [S::load(&v[0]), S::load(&v[1]), S::load(&v[2])]
}
#[inline(always)]
fn store3<S: Simd>(v: &V3<S>, dst: &mut L3) {
    for k in 0..3 {
        v[k].store(&mut dst[k]);
    }
}
/// # Safety
/// The CPU must support `S`.
#[inline(always)]
unsafe fn splat3<S: Simd>(c: &Vec3) -> V3<S> {
    [S::splat(c.x), S::splat(c.y), S::splat(c.z)]
}
#[inline(always)]
fn add3<S: Simd>(a: &V3<S>, b: &V3<S>) -> V3<S> {
    [a[0].add(b[0]), a[1].add(b[1]), a[2].add(b[2])]
}
#[inline(always)]
fn sub3<S: Simd>(a: &V3<S>, b: &V3<S>) -> V3<S> {
    [a[0].sub(b[0]), a[1].sub(b[1]), a[2].sub(b[2])]
}
#[inline(always)]
fn scale3<S: Simd>(a: &V3<S>, s: f64) -> V3<S> {
    [a[0].scale(s), a[1].scale(s), a[2].scale(s)]
}
/// `a s` for a lane value `s` and a constant vector `a`.
#[inline(always)]
fn cvec_times<S: Simd>(a: &Vec3, s: S) -> V3<S> {
    [s.scale(a.x), s.scale(a.y), s.scale(a.z)]
}
/// `a × b`.
#[inline(always)]
fn cross<S: Simd>(a: &V3<S>, b: &V3<S>) -> V3<S> {
    [
        a[1].mul(b[2]).sub(a[2].mul(b[1])),
        a[2].mul(b[0]).sub(a[0].mul(b[2])),
        a[0].mul(b[1]).sub(a[1].mul(b[0])),
    ]
}
/// `c × b` with a constant `c`.
#[inline(always)]
fn c_cross<S: Simd>(c: &Vec3, b: &V3<S>) -> V3<S> {
    [
        b[2].scale(c.y).sub(b[1].scale(c.z)),
        b[0].scale(c.z).sub(b[2].scale(c.x)),
        b[1].scale(c.x).sub(b[0].scale(c.y)),
    ]
}
/// `Rᵀ v` with `r[row][col]`.
#[inline(always)]
fn tr_mul<S: Simd>(r: &[V3<S>; 3], v: &V3<S>) -> V3<S> {
    arr3!(|k| r[2][k].madd(v[2], r[1][k].madd(v[1], r[0][k].mul(v[0]))))
}
/// `M v` with a constant `M`.
#[inline(always)]
fn cmat_mul<S: Simd>(m: &fgdyn_spatial::Mat3, v: &V3<S>) -> V3<S> {
    arr3!(|k| v[2].madd_c(m[(k, 2)], v[1].madd_c(m[(k, 1)], v[0].scale(m[(k, 0)]))))
}
/// `Ad(T)⁻¹ V` for `T = (R, p)`: `(Rᵀ ω, Rᵀ (v − p × ω))`.
#[inline(always)]
fn inv_act<S: Simd>(r: &[V3<S>; 3], p: &V3<S>, w: &V3<S>, l: &V3<S>) -> (V3<S>, V3<S>) {
    let la = sub3(l, &cross(p, w));
    (tr_mul(r, w), tr_mul(r, &la))
}
/// A 3-vector of every lane's state, in memory.
#[inline(always)]
fn lanes3(f: impl Fn(usize) -> Vec3) -> L3 {
    let v: [Vec3; LANES] = std::array::from_fn(f);
    std::array::from_fn(|k| std::array::from_fn(|j| v[j][k]))
}
/// The angular and linear halves of every lane's 6-vector, in memory.
#[inline(always)]
fn lanes6(f: impl Fn(usize) -> Twist) -> (L3, L3) {
    let v: [Twist; LANES] = std::array::from_fn(f);
    (
        std::array::from_fn(|k| std::array::from_fn(|j| v[j][k])),
        std::array::from_fn(|k| std::array::from_fn(|j| v[j][3 + k])),
    )
}
/// Writes `[a; b]` into `values[off..off + 6]`.
#[inline(always)]
fn put_lanes<S: Simd>(values: &mut [Lane], off: usize, a: &V3<S>, b: &V3<S>) {
    let dst: &mut [Lane; 6] = (&mut values[off..off + 6]).try_into().expect("6 entries");
    for k in 0..3 {
        a[k].store(&mut dst[k]);
        b[k].store(&mut dst[3 + k]);
    }
}

/// The rhs of (6) and (7) of joint `i` from its twist `(w, l)` and gravity, as in the scalar
/// fill: G V = (m_o, f) = [I_o ω + h × v; m v − h × ω], rhs = [h × g − ω × m_o − v × f;
/// m g − ω × f] (+ F^ext, read through `input` when some lane has external wrenches); τ_j
/// if known, else 0.
#[inline(always)]
fn wrench_torque_rhs<'a, S: Simd, F: Fn(usize) -> &'a Input<'a>>(
    values: &mut [Lane],
    f: &super::FillJoint,
    i: usize,
    (w, l, gravity): (&V3<S>, &V3<S>, &V3<S>),
    qkn: &Lane,
    input: Option<&F>,
) {
    let gi = &f.inertia;
    let mo = add3(&cmat_mul(&gi.io, w), &c_cross(&gi.h, l));
    let fl = sub3(&scale3(l, gi.mass), &c_cross(&gi.h, w));
    let hg = c_cross(&gi.h, gravity);
    let (wm, lf, wf) = (cross(w, &mo), cross(l, &fl), cross(w, &fl));
    let mut fw = sub3(&sub3(&hg, &wm), &lf);
    let mut ff = sub3(&scale3(gravity, gi.mass), &wf);
    if let Some(input) = input {
        // A lane without external wrenches adds zeros (exact).
        let (ew, el) = lanes6(|j| input(j).ext.map_or(Twist::zeros(), |e| e[i]));
        // SAFETY: `w` exists, so the CPU supports `S`.
        let (ew, el) = unsafe { (load3(&ew), load3(&el)) };
        fw = add3(&fw, &ew);
        ff = add3(&ff, &el);
    }
    put_lanes(values, f.wrench_rhs, &fw, &ff);
    values[f.torque_rhs] = if f.qdd_known { [0.0; LANES] } else { *qkn };
}

/// Writes `Ad(T_{i,p})ᵀ` at `tr_off` (6×6, column-major; its zero block untouched) from `R`
/// and the rows `u_r = p × R e_r` of `L` (as the scalar fill's `put_adjoint_tr`).
#[inline(always)]
fn put_adjoint_tr<S: Simd>(values: &mut [Lane], tr_off: usize, r: &[V3<S>; 3], u: &[V3<S>; 3]) {
    let tr: &mut [Lane; 36] = (&mut values[tr_off..tr_off + 36])
        .try_into()
        .expect("6×6 block");
    for c in 0..3 {
        for k in 0..3 {
            r[k][c].store(&mut tr[k + 6 * c]);
            u[c][k].store(&mut tr[k + 6 * (3 + c)]);
            r[k][c].store(&mut tr[3 + k + 6 * (3 + c)]);
        }
    }
}

/// The floating base of one lane: `V_0 = q̇_root`, `g_0 = R_0ᵀ g`, `V̇_0 = q̈_root` where it
/// is given (else 0), and `F_0 = τ_root` where it is given (else 0), in the graph's
/// `[ω; v]`, `[m; f]` order.
#[derive(Clone, Copy)]
struct BaseState {
    twist: Twist,
    gravity: Vec3,
    accel: Twist,
    wrench: Twist,
}

/// [`BaseState`] of `input`, and whether its root entries pass the scalar solve's checks (a
/// unit quaternion, finite q̇_root and given q̈_root or τ_root); a failing lane computes on
/// zeros and is solved again on its own.
fn base_state(input: &Input, qdd_known: bool, tau_known: bool) -> (BaseState, bool) {
    let zero = BaseState {
        twist: Twist::zeros(),
        gravity: input.gravity,
        accel: Twist::zeros(),
        wrench: Twist::zeros(),
    };
    let Ok(world_T_base) = floating::pose_from_q("q", &input.q[..ROOT_NQ]) else {
        return (zero, false);
    };
    let finite = fgdyn_model::all_in_range;
    let (qd, qdd, tau) = (
        &input.qd[..ROOT_NV],
        &input.qdd[..ROOT_NV],
        &input.tau[..ROOT_NV],
    );
    let ok = finite(qd) && (!qdd_known || finite(qdd)) && (!tau_known || finite(tau));
    if !ok {
        return (zero, false);
    }
    let state = BaseState {
        twist: floating::twist_from_v(qd),
        gravity: world_T_base.rot.tr_mul(&input.gravity),
        accel: if qdd_known {
            floating::twist_from_v(qdd)
        } else {
            Twist::zeros()
        },
        wrench: if tau_known {
            floating::wrench_from_tau(tau)
        } else {
            Twist::zeros()
        },
    };
    (state, true)
}

/// The rhs of the floating base's (6) for one lane, as the scalar fill: `ad(V_0)ᵀ G_0 V_0 +
/// G_0 [0; g_0] + F^ext_0`, `+ F_0` where τ_root is given, `− G_0 V̇_0` where q̈_root is given.
fn base_wrench_rhs(b: &BaseFill, st: &BaseState, ext: Option<Twist>) -> (Vec3, Vec3) {
    let gi = &b.inertia;
    let v3 = |t: &Twist, k: usize| Vec3::new(t[k], t[k + 1], t[k + 2]);
    let (base_w, base_v) = (v3(&st.twist, 0), v3(&st.twist, 3));
    let (mut rw, mut rv) = wrench_bias(gi, &base_w, &base_v, &st.gravity);
    if let Some(e) = ext {
        rw += v3(&e, 0);
        rv += v3(&e, 3);
    }
    if b.tau_known {
        rw += v3(&st.wrench, 0);
        rv += v3(&st.wrench, 3);
    }
    if b.qdd_known {
        let (aw, av) = (v3(&st.accel, 0), v3(&st.accel, 3));
        rw -= gi.io * aw + gi.h.cross(&av);
        rv -= av * gi.mass - gi.h.cross(&aw);
    }
    (rw, rv)
}

impl DynamicsPlan {
    /// The fill of [`DynamicsPlan::solve_into`] for the lanes in `filled` (their inputs in
    /// `ins`; the other lanes compute on a copy of the first filled lane's input, whatever
    /// its values, and are ignored):
    /// kinematics (eq. 4) and the values of (5)–(7), on all lanes at once, and with a
    /// floating base its eq. (6). Returns the mask of lanes whose q, q̇ and known q̈ or τ are
    /// finite and whose root quaternion is a unit one (the checks of
    /// [`DynamicsPlan::solve_into`]; the other lanes must be solved on their own).
    pub(super) fn fill_group(&self, s: &mut LaneSolver, ins: &[Input], filled: u32) -> u32 {
        use fgdyn_elim::simd::Level;
        match fgdyn_elim::simd::level() {
            // SAFETY (all three): `level` checked that the CPU supports the features the copy
            // is compiled for; `Portable` runs on any CPU.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { self.fill_group_avx512(s, ins, filled) },
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { self.fill_group_avx2(s, ins, filled) },
            _ => unsafe { self.fill_group_impl::<Portable>(s, ins, filled) },
        }
    }

    /// [`Self::fill_group`] compiled for AVX-512F, on AVX-512 registers.
    ///
    /// # Safety
    /// The CPU must support AVX-512F, AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    pub(super) unsafe fn fill_group_avx512(
        &self,
        s: &mut LaneSolver,
        ins: &[Input],
        filled: u32,
    ) -> u32 {
        self.fill_group_impl::<Avx512>(s, ins, filled)
    }

    /// [`Self::fill_group`] compiled for AVX2 + FMA, on pairs of AVX2 registers.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn fill_group_avx2(
        &self,
        s: &mut LaneSolver,
        ins: &[Input],
        filled: u32,
    ) -> u32 {
        self.fill_group_impl::<Avx2>(s, ins, filled)
    }

    /// # Safety
    /// The CPU must support `S` (AVX2 and FMA for [`Avx2`], also AVX-512F for [`Avx512`]).
    #[inline(always)]
    pub(super) unsafe fn fill_group_impl<S: SinCos>(
        &self,
        s: &mut LaneSolver,
        ins: &[Input],
        filled: u32,
    ) -> u32 {
        let g = &self.graph;
        let robot = &g.robot;
        let n = robot.dof();
        let lay = &self.layout;
        let src = filled.trailing_zeros() as usize;
        let lane: [usize; LANES] =
            std::array::from_fn(|j| if filled & (1 << j) != 0 { j } else { src });
        let input = |j: usize| &ins[lane[j]];
        let any_ext = (0..LANES).any(|j| input(j).ext.is_some());
        // The floating base per lane: the root entries lead q (7) and q̇, q̈, τ (6).
        let (oq, ov) = if lay.base.is_some() {
            (ROOT_NQ, ROOT_NV)
        } else {
            (0, 0)
        };
        let mut base_ok = u32::MAX;
        let base = lay.base.as_ref().map(|b| {
            let per_lane: [BaseState; LANES] = std::array::from_fn(|j| {
                let (st, ok) = base_state(input(j), b.qdd_known, b.tau_known);
                if !ok {
                    base_ok &= !(1 << j);
                }
                st
            });
            per_lane
        });
        // The joint vectors, lanes (q̈ and τ only where known).
        for j in 0..LANES {
            let inp = input(j);
            let (q, qd) = (&inp.q[oq..oq + n], &inp.qd[ov..ov + n]);
            for ((dq, dqd), (&q, &qd)) in s.q.iter_mut().zip(s.qd.iter_mut()).zip(q.iter().zip(qd))
            {
                (dq[j], dqd[j]) = (q, qd);
            }
            match s.uniform {
                Some(k) => {
                    let kn = if k == Known::Qdd {
                        &inp.qdd[ov..ov + n]
                    } else {
                        &inp.tau[ov..ov + n]
                    };
                    for (d, &v) in s.qkn.iter_mut().zip(kn) {
                        d[j] = v;
                    }
                }
                None => {
                    for (i, d) in s.qkn.iter_mut().enumerate() {
                        d[j] = match g.known[i] {
                            Known::Qdd => inp.qdd[ov + i],
                            Known::Tau => inp.tau[ov + i],
                        };
                    }
                }
            }
        }
        let finite =
            fgdyn_elim::simd::finite_mask::<S>(s.q.iter().chain(s.qd.iter()).chain(s.qkn.iter()));
        let values = s.elim.values_mut();
        let ext = any_ext.then_some(&input);
        for (i, f) in lay.fill.iter().enumerate() {
            let joint = &robot.joints[i];
            let pj = &joint.parent_T_joint;
            // parent_T_body = (R, p), built in place (returning the 12 registers from a
            // `match` made the compiler copy them through memory).
            let mut r: [V3<S>; 3] = arr3!(|row| arr3!(|col| S::splat(pj.rot[(row, col)])));
            let mut p: V3<S> = splat3(&pj.trans);
            match joint.motion() {
                // `Robot::joint_transform`'s plane rotation, on lanes.
                JointMotion::RevoluteAxis { k, sign } => {
                    let (k1, k2) = match k {
                        0 => (1, 2),
                        1 => (2, 0),
                        _ => (0, 1),
                    };
                    let (sn, cs) = S::load(&s.q[i]).scale(sign).sin_cos();
                    for (row, rr) in r.iter_mut().enumerate() {
                        let (a, b) = (pj.rot[(row, k1)], pj.rot[(row, k2)]);
                        rr[k1] = sn.madd_c(b, cs.scale(a));
                        rr[k2] = cs.scale(b).sub(sn.scale(a));
                    }
                }
                // R = R_o (I + sin q K + (1 − cos q) K²), K = [axis]× (Rodrigues, as
                // `rot_about_axis`): R_o plus two constant matrices times lane scalars.
                JointMotion::Revolute(axis) => {
                    let kx = fgdyn_spatial::skew(&axis);
                    let (a, b) = (pj.rot * kx, pj.rot * kx * kx);
                    let (sn, cs) = S::load(&s.q[i]).sin_cos();
                    let omc = S::splat(1.0).sub(cs);
                    for (row, rr) in r.iter_mut().enumerate() {
                        for (col, v) in rr.iter_mut().enumerate() {
                            *v = sn.madd_c(a[(row, col)], omc.madd_c(b[(row, col)], *v));
                        }
                    }
                }
                // p = p_o + R_o axis q.
                JointMotion::Prismatic(axis) => {
                    let c = pj.rot * axis;
                    let q = S::load(&s.q[i]);
                    for (k, v) in p.iter_mut().enumerate() {
                        *v = q.madd_c(c[k], *v);
                    }
                }
                JointMotion::Screw => {
                    let poses: [Pose; LANES] =
                        std::array::from_fn(|j| robot.joint_transform(i, s.q[i][j]));
                    for (row, rr) in r.iter_mut().enumerate() {
                        for (c, v) in rr.iter_mut().enumerate() {
                            *v = S::load(&std::array::from_fn(|j| poses[j].rot[(row, c)]));
                        }
                    }
                    for (k, v) in p.iter_mut().enumerate() {
                        *v = S::load(&std::array::from_fn(|j| poses[j].trans[k]));
                    }
                }
            }
            if !s.pose.is_empty() {
                // Kept for the derivatives' right-hand sides (`LaneSolver::pose`).
                let pose = &mut s.pose[12 * i..12 * i + 12];
                for (row, rr) in r.iter().enumerate() {
                    for (col, v) in rr.iter().enumerate() {
                        v.store(&mut pose[3 * row + col]);
                    }
                }
                for (k, v) in p.iter().enumerate() {
                    v.store(&mut pose[9 + k]);
                }
            }
            // (4), as in the scalar fill.
            let qd = S::load(&s.qd[i]);
            let jw = cvec_times(&f.axis_ang, qd);
            let jl = cvec_times(&f.axis_lin, qd);
            let (w, l, gravity) = match (f.parent, &base) {
                // A fixed base: V_0 = 0, gravity in the world frame.
                (None, None) => (jw, jl, tr_mul(&r, &load3(&lanes3(|j| input(j).gravity)))),
                // The floating base: V_i = Ad(T_{i,0}) V_0 + A_i q̇_i, g_i = Rᵀ g_0.
                (None, Some(b)) => {
                    let (bw, bl) = lanes6(|j| b[j].twist);
                    let (w, l) = inv_act(&r, &p, &load3(&bw), &load3(&bl));
                    (
                        add3(&w, &jw),
                        add3(&l, &jl),
                        tr_mul(&r, &load3(&lanes3(|j| b[j].gravity))),
                    )
                }
                (Some(pa), _) => {
                    let (pw, pl) = (load3(l3(&s.twist, 2 * pa)), load3(l3(&s.twist, 2 * pa + 1)));
                    let (w, l) = inv_act(&r, &p, &pw, &pl);
                    (
                        add3(&w, &jw),
                        add3(&l, &jl),
                        tr_mul(&r, &load3(l3(&s.gravity, pa))),
                    )
                }
            };
            store3(&w, l3_mut(&mut s.twist, 2 * i));
            store3(&l, l3_mut(&mut s.twist, 2 * i + 1));
            store3(&gravity, l3_mut(&mut s.gravity, i));
            // (5) rhs: ad(V_i) A_i q̇_i (+ A_i q̈_i if known, + Ad V̇_0 at the root).
            let mut rw = cross(&w, &jw);
            let mut rl = add3(&cross(&l, &jw), &cross(&w, &jl));
            if f.qdd_known {
                let qdd = S::load(&s.qkn[i]);
                rw = add3(&rw, &cvec_times(&f.axis_ang, qdd));
                rl = add3(&rl, &cvec_times(&f.axis_lin, qdd));
            }
            match f.adjoint {
                Some((neg_off, tr_off)) => {
                    // −Ad(T_{i,p}) on V̇_p in (5), Ad(T_{i,p})ᵀ on F_i in the parent's (6):
                    // Ad = [Rᵀ 0; L Rᵀ], row `r` of L is u_r = p × R e_r.
                    let u: [V3<S>; 3] = arr3!(|c| cross(&p, &[r[0][c], r[1][c], r[2][c]]));
                    let neg: &mut [Lane; 36] = (&mut values[neg_off..neg_off + 36])
                        .try_into()
                        .expect("6×6 block");
                    for c in 0..3 {
                        for k in 0..3 {
                            let (rck, ukc) = (r[c][k].neg(), u[k][c].neg());
                            rck.store(&mut neg[k + 6 * c]);
                            ukc.store(&mut neg[3 + k + 6 * c]);
                            rck.store(&mut neg[3 + k + 6 * (3 + c)]);
                        }
                    }
                    put_adjoint_tr(values, tr_off, &r, &u);
                }
                None => {
                    if let Some(tr_off) = f.base_tr {
                        // Ad(T_{i,0})ᵀ on F_i in the floating base's (6) (V̇_0 given).
                        let u: [V3<S>; 3] = arr3!(|c| cross(&p, &[r[0][c], r[1][c], r[2][c]]));
                        put_adjoint_tr(values, tr_off, &r, &u);
                    }
                    // V̇_0: the given base acceleration, or the floating base's q̈_root.
                    let (bw, bl) = match &base {
                        None => lanes6(|j| input(j).base_accel),
                        Some(b) => lanes6(|j| b[j].accel),
                    };
                    let (bw, bl) = inv_act(&r, &p, &load3(&bw), &load3(&bl));
                    rw = add3(&rw, &bw);
                    rl = add3(&rl, &bl);
                }
            }
            put_lanes(values, f.accel_rhs, &rw, &rl);
            if S::FUSED_FILL {
                wrench_torque_rhs(values, f, i, (&w, &l, &gravity), &s.qkn[i], ext);
            }
        }
        if !S::FUSED_FILL {
            // Second pass (fewer live registers than one fused pass): the rhs of (6) and (7)
            // from the stored twists and gravities.
            for (i, f) in lay.fill.iter().enumerate() {
                let (w, l, gravity) = (
                    load3::<S>(l3(&s.twist, 2 * i)),
                    load3::<S>(l3(&s.twist, 2 * i + 1)),
                    load3::<S>(l3(&s.gravity, i)),
                );
                wrench_torque_rhs(values, f, i, (&w, &l, &gravity), &s.qkn[i], ext);
            }
        }
        if let (Some(b), Some(states)) = (&lay.base, &base) {
            // (6) of the floating base, per lane with the scalar fill's formulas.
            for (j, st) in states.iter().enumerate() {
                let ext = input(j).ext.map(|e| e[n]);
                let (mw, mv) = base_wrench_rhs(b, st, ext);
                for k in 0..3 {
                    values[b.wrench_rhs + k][j] = mw[k];
                    values[b.wrench_rhs + 3 + k][j] = mv[k];
                }
            }
        }
        finite & base_ok
    }
}
