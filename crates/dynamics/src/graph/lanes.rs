//! [`LANES`] states of one robot through one compiled plan at once (the lane executor of
//! `fgdyn_elim`, [`fgdyn_elim::Plan::solve_lanes`]): the fill of [`DynamicsPlan::solve_into`]
//! per state, written straight into the interleaved values, then one lane solve, then the read
//! back per state. A state that fails validation, or whose lane fails (ill-conditioned pivot,
//! non-finite values), is solved again by [`DynamicsPlan::solve_into`], so results and errors
//! are those of the scalar solve.
//!
//! The fill below computes [`DynamicsPlan::solve_into`]'s formulas on lane values
//! ([`super::simd::Simd`]: AVX-512 or AVX2 registers where the CPU has them, with fused
//! multiply-adds and a branch-free sin/cos), so lanes agree with scalar solves to rounding; the
//! lane tests compare the two on every reference robot.

use super::{DynamicsPlan, Input, Output, Workspace};
use crate::{DynamicsError, Known};
use fgdyn_elim::simd::LaneBuf;
use fgdyn_elim::{Lane, LaneWorkspace, LANES};
use fgdyn_model::JointMotion;
use fgdyn_spatial::{Pose, Twist, Vec3};

#[cfg(target_arch = "x86_64")]
use super::simd::{Avx2, Avx512};
use super::simd::{Portable, Simd, SinCos};

/// Where a batch's results go: whole [`Output`]s, or q̈ and τ only (`n` per state,
/// state-major).
pub(crate) enum Dest<'a> {
    Full(&'a mut [Output]),
    Joints {
        qdd: &'a mut [f64],
        tau: &'a mut [f64],
    },
}

impl<'a> Dest<'a> {
    /// The first `k` states and the rest (`n` joints per state).
    pub(crate) fn split_at(self, k: usize, n: usize) -> (Dest<'a>, Dest<'a>) {
        match self {
            Dest::Full(o) => {
                let (a, b) = o.split_at_mut(k);
                (Dest::Full(a), Dest::Full(b))
            }
            Dest::Joints { qdd, tau } => {
                let (qa, qb) = qdd.split_at_mut(k * n);
                let (ta, tb) = tau.split_at_mut(k * n);
                (
                    Dest::Joints { qdd: qa, tau: ta },
                    Dest::Joints { qdd: qb, tau: tb },
                )
            }
        }
    }
}

/// Per-thread buffers of the lane path.
#[derive(Clone, Debug)]
pub(crate) struct LaneSolver {
    elim: LaneWorkspace,
    /// Twist of each body, lanes: angular at [`L3`] `2 i`, linear at `2 i + 1` (see [`l3`]).
    twist: LaneBuf,
    /// Gravity in each body's frame, lanes: [`L3`] `i`.
    gravity: LaneBuf,
    /// q, q̇ and the known one of q̈, τ of each joint, lanes.
    q: LaneBuf,
    qd: LaneBuf,
    qkn: LaneBuf,
    /// The known one of q̈, τ when it is the same for every joint (inverse or forward
    /// dynamics), for the read-back.
    uniform: Option<Known>,
    /// For the states solved one at a time.
    scalar: Workspace,
    /// Their output when the batch keeps only q̈ and τ.
    scratch: Output,
}

/// Reads lane `j` of `values[off..off + 6]`.
#[inline(always)]
fn get_lane6(values: &[Lane], off: usize, j: usize) -> Twist {
    let s: &[Lane; 6] = values[off..off + 6].try_into().expect("6 lanes");
    Twist::new(s[0][j], s[1][j], s[2][j], s[3][j], s[4][j], s[5][j])
}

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

impl DynamicsPlan {
    /// Lane buffers, or `None` when the plan does not run on the compiled executor.
    pub(crate) fn new_lane_solver(&self) -> Option<LaneSolver> {
        if !self.graph.is_tree_problem() {
            // Loops, and joints with both or neither of q̈, τ given, take the scalar fill.
            return None;
        }
        let mut elim = self.plan.new_lane_workspace()?;
        let scalar = self.new_workspace();
        let n = self.graph.robot.dof();
        // The constant blocks (screw axes, inertias, identities) in every lane.
        for (dst, &v) in elim.values_mut().iter_mut().zip(scalar.values()) {
            *dst = [v; LANES];
        }
        Some(LaneSolver {
            elim,
            twist: LaneBuf::zeros(6 * n),
            gravity: LaneBuf::zeros(3 * n),
            q: LaneBuf::zeros(n),
            qd: LaneBuf::zeros(n),
            qkn: LaneBuf::zeros(n),
            uniform: [Known::Qdd, Known::Tau]
                .into_iter()
                .find(|&k| self.graph.known.iter().all(|&kj| kj == k)),
            scalar,
            scratch: Output::new(n),
        })
    }

    /// Solves `inputs[k]` into `dest`'s state `k`, [`LANES`] states at a time; every state is
    /// attempted and the first error is returned with index `offset + k`.
    pub(crate) fn solve_lanes_chunk(
        &self,
        s: &mut LaneSolver,
        inputs: &[Input],
        dest: Dest,
        offset: usize,
    ) -> Result<(), (usize, DynamicsError)> {
        let n = self.graph.robot.dof();
        let mut first = None;
        let mut dest = dest;
        for (c, ins) in inputs.chunks(LANES).enumerate() {
            let (mut group, rest) = dest.split_at(ins.len(), n);
            dest = rest;
            let mut filled = 0u32;
            if ins.len() > 1 {
                for (j, input) in ins.iter().enumerate() {
                    if self.lane_input_fits(input) {
                        filled |= 1 << j;
                    }
                }
            }
            if filled != 0 {
                // Lanes with non-finite inputs compute garbage and are solved again below.
                filled &= self.fill_group(s, ins, filled);
            }
            // Unused lanes (a short last group) compute on a copy of a filled lane's input.
            let solved = if filled != 0 {
                // A lane workspace of another plan solves nothing: every state is solved
                // again below through the scalar workspace, which reports it.
                self.plan.solve_lanes(&mut s.elim).unwrap_or(0) & filled
            } else {
                0
            };
            for (j, input) in ins.iter().enumerate() {
                let ok = solved & (1 << j) != 0;
                let result = match &mut group {
                    Dest::Full(outs) => {
                        if ok {
                            outs[j].reshape(n);
                            self.read_lane(s, j, input, &mut outs[j]);
                            continue;
                        }
                        self.solve_into(&mut s.scalar, input, &mut outs[j])
                    }
                    Dest::Joints { qdd, tau } => {
                        let (qdd, tau) =
                            (&mut qdd[j * n..(j + 1) * n], &mut tau[j * n..(j + 1) * n]);
                        if ok {
                            self.read_lane_joints(s, j, input, qdd, tau);
                            continue;
                        }
                        let r = self.solve_into(&mut s.scalar, input, &mut s.scratch);
                        qdd.copy_from_slice(&s.scratch.qdd);
                        tau.copy_from_slice(&s.scratch.tau);
                        r
                    }
                };
                if let Err(e) = result {
                    first.get_or_insert((offset + c * LANES + j, e));
                }
            }
        }
        first.map_or(Ok(()), Err)
    }

    /// Whether `input` has the robot's sizes (else the scalar solve must judge it). Its values
    /// are checked on the lanes ([`Self::fill_group`]).
    fn lane_input_fits(&self, input: &Input) -> bool {
        let n = self.graph.robot.dof();
        input.q.len() == n
            && input.qd.len() == n
            && input.qdd.len() == n
            && input.tau.len() == n
            && input.ext.is_none_or(|e| e.len() == n)
    }

    /// The fill of [`DynamicsPlan::solve_into`] for the lanes in `filled` (their inputs in
    /// `ins`; the other lanes compute on a copy of the first filled lane's input, whatever
    /// its values, and are ignored):
    /// kinematics (eq. 4) and the values of (5)–(7), on all lanes at once. Returns the mask of
    /// lanes whose q, q̇ and known q̈ or τ are finite (the checks of
    /// [`DynamicsPlan::solve_into`]; the other lanes must be solved on their own).
    fn fill_group(&self, s: &mut LaneSolver, ins: &[Input], filled: u32) -> u32 {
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
    unsafe fn fill_group_avx512(&self, s: &mut LaneSolver, ins: &[Input], filled: u32) -> u32 {
        self.fill_group_impl::<Avx512>(s, ins, filled)
    }

    /// [`Self::fill_group`] compiled for AVX2 + FMA, on pairs of AVX2 registers.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn fill_group_avx2(&self, s: &mut LaneSolver, ins: &[Input], filled: u32) -> u32 {
        self.fill_group_impl::<Avx2>(s, ins, filled)
    }

    /// # Safety
    /// The CPU must support `S` (AVX2 and FMA for [`Avx2`], also AVX-512F for [`Avx512`]).
    #[inline(always)]
    unsafe fn fill_group_impl<S: SinCos>(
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
        // The joint vectors, lanes (q̈ and τ only where known).
        for j in 0..LANES {
            let inp = input(j);
            let (q, qd) = (&inp.q[..n], &inp.qd[..n]);
            for ((dq, dqd), (&q, &qd)) in s.q.iter_mut().zip(s.qd.iter_mut()).zip(q.iter().zip(qd))
            {
                (dq[j], dqd[j]) = (q, qd);
            }
            match s.uniform {
                Some(k) => {
                    let kn = if k == Known::Qdd {
                        &inp.qdd[..n]
                    } else {
                        &inp.tau[..n]
                    };
                    for (d, &v) in s.qkn.iter_mut().zip(kn) {
                        d[j] = v;
                    }
                }
                None => {
                    for (i, d) in s.qkn.iter_mut().enumerate() {
                        d[j] = match g.known[i] {
                            Known::Qdd => inp.qdd[i],
                            Known::Tau => inp.tau[i],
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
            // (4), as in the scalar fill.
            let qd = S::load(&s.qd[i]);
            let jw = cvec_times(&f.axis_ang, qd);
            let jl = cvec_times(&f.axis_lin, qd);
            let (w, l, gravity) = match f.parent {
                None => (jw, jl, tr_mul(&r, &load3(&lanes3(|j| input(j).gravity)))),
                Some(pa) => {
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
                None => {
                    let (bw, bl) = lanes6(|j| input(j).base_accel);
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
        finite
    }

    /// [`Self::read_lane`] of q̈ and τ only (state-major, `n` each).
    fn read_lane_joints(
        &self,
        s: &LaneSolver,
        j: usize,
        input: &Input,
        qdd: &mut [f64],
        tau: &mut [f64],
    ) {
        let sol = s.elim.solution();
        let n = self.graph.robot.dof();
        let lay = &self.layout.solution;
        match s.uniform {
            Some(Known::Qdd) => {
                qdd.copy_from_slice(&input.qdd[..n]);
                for (t, &[_, _, x]) in tau.iter_mut().zip(lay) {
                    *t = sol[x][j];
                }
            }
            Some(Known::Tau) => {
                tau.copy_from_slice(&input.tau[..n]);
                for (a, &[_, _, x]) in qdd.iter_mut().zip(lay) {
                    *a = sol[x][j];
                }
            }
            None => {
                for (i, &[_, _, x]) in lay.iter().enumerate() {
                    let x = sol[x][j];
                    (qdd[i], tau[i]) = match self.graph.known[i] {
                        Known::Qdd => (input.qdd[i], x),
                        Known::Tau => (x, input.tau[i]),
                    };
                }
            }
        }
    }

    /// The read-back of [`DynamicsPlan::solve_into`] from lane `j`, a lane that was solved:
    /// its inputs were checked finite by the fill and its solution by the lane executor.
    /// `out` has the robot's sizes.
    fn read_lane(&self, s: &LaneSolver, j: usize, input: &Input, out: &mut Output) {
        assert!(j < LANES, "lane {j}");
        let sol = s.elim.solution();
        let joints = self.layout.solution.iter().zip(&self.graph.known);
        let vectors = out
            .twist
            .iter_mut()
            .zip(out.twist_accel.iter_mut().zip(out.wrench.iter_mut()));
        let scalars = out.qdd.iter_mut().zip(out.tau.iter_mut());
        let given = input.qdd.iter().zip(input.tau.iter());
        for (i, ((&[va, f, x], known), ((tw, (ta, wr)), ((qdd, tau), (&gqdd, &gtau))))) in
            joints.zip(vectors.zip(scalars.zip(given))).enumerate()
        {
            *tw = get_lane6(&s.twist, 6 * i, j);
            *ta = get_lane6(sol, va, j);
            *wr = get_lane6(sol, f, j);
            let x = sol[x][j];
            (*qdd, *tau) = match known {
                Known::Qdd => (gqdd, x),
                Known::Tau => (x, gtau),
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DynamicsGraph, Ordering};
    use fgdyn_model::Robot;

    /// Every copy of the lane fill the CPU can run (portable; AVX2 and AVX-512 on x86-64)
    /// equals the dispatched one (which every other test runs) to rounding: factor values
    /// and twists.
    #[test]
    fn every_fill_copy_equals_the_dispatched_one() {
        for name in ["puma560_std", "panda", "talos_reduced"] {
            let robot = Robot::from_urdf_file(format!(
                "{}/../../tests/reference/models/{name}.urdf",
                env!("CARGO_MANIFEST_DIR")
            ))
            .unwrap();
            let n = robot.dof();
            let mut x = 0x2545_f491_4f6c_dd1du64;
            let mut next = move |s: f64| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                ((x >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * s
            };
            let data: Vec<[Vec<f64>; 4]> = (0..LANES)
                .map(|_| {
                    std::array::from_fn(|k| {
                        (0..n).map(|_| next([3.0, 2.0, 5.0, 20.0][k])).collect()
                    })
                })
                .collect();
            let inputs: Vec<Input> = data
                .iter()
                .map(|[q, qd, qdd, tau]| Input::new(q, qd, qdd, tau))
                .collect();
            for (known, ordering) in [(Known::Qdd, Ordering::Rnea), (Known::Tau, Ordering::Aba)] {
                let plan = DynamicsGraph::new(&robot, &vec![known; n])
                    .unwrap()
                    .plan(&ordering)
                    .unwrap();
                let mut a = plan.new_lane_solver().unwrap();
                let all = (1 << LANES) - 1;
                assert_eq!(plan.fill_group(&mut a, &inputs, all), all);
                type FillCopy = unsafe fn(&DynamicsPlan, &mut LaneSolver, &[Input], u32) -> u32;
                let mut copies: Vec<(&str, FillCopy)> = vec![("portable", |p, s, i, f| unsafe {
                    p.fill_group_impl::<Portable>(s, i, f)
                })];
                #[cfg(target_arch = "x86_64")]
                {
                    use fgdyn_elim::simd::{cpu_level, Level};
                    if cpu_level() >= Level::Avx2 {
                        copies.push(("avx2", DynamicsPlan::fill_group_avx2));
                    }
                    if cpu_level() >= Level::Avx512 {
                        copies.push(("avx512", DynamicsPlan::fill_group_avx512));
                    }
                }
                for (what, copy) in copies {
                    let mut b = plan.new_lane_solver().unwrap();
                    // SAFETY: only the copies the CPU supports are listed.
                    let mask = unsafe { copy(&plan, &mut b, &inputs, all) };
                    assert_eq!(mask, all, "{what}");
                    // Non-finite inputs clear their lanes: q in lane 1, q̇ in lane 4, the
                    // known q̈ or τ in lane 6; not the unknown one (lane 7).
                    let mut bad = data.clone();
                    bad[1][0][n - 1] = f64::NAN;
                    bad[4][1][0] = f64::INFINITY;
                    let (kn, unk) = if known == Known::Qdd { (2, 3) } else { (3, 2) };
                    bad[6][kn][n / 2] = f64::NEG_INFINITY;
                    bad[7][unk][0] = f64::NAN;
                    let bad_inputs: Vec<Input> = bad
                        .iter()
                        .map(|[q, qd, qdd, tau]| Input::new(q, qd, qdd, tau))
                        .collect();
                    let mut c = plan.new_lane_solver().unwrap();
                    let mask = unsafe { copy(&plan, &mut c, &bad_inputs, all) };
                    assert_eq!(mask, all & !(1 << 1 | 1 << 4 | 1 << 6), "{what}");
                    let pairs = [
                        ("value", a.elim.values(), b.elim.values()),
                        ("twist", &a.twist[..], &b.twist[..]),
                    ];
                    for (kind, xa, xb) in pairs {
                        for (k, (va, vb)) in xa.iter().zip(xb).enumerate() {
                            for j in 0..LANES {
                                assert!(
                                    (va[j] - vb[j]).abs() <= 1e-12 * va[j].abs().max(1.0),
                                    "{name} {ordering:?} {what} {kind} {k} lane {j}: {} vs {}",
                                    va[j],
                                    vb[j]
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    /// The edge of the unsafe fill copies' indexing: a partial group. Fewer inputs than
    /// lanes, a gap in the `filled` mask (an input of the wrong size, which the copies must
    /// not read), and a first filled lane other than 0: every copy fills the filled lanes as
    /// a full group does and the others with the first filled lane's values.
    #[test]
    fn every_fill_copy_handles_a_partial_group() {
        let robot = Robot::from_urdf_file(format!(
            "{}/../../tests/reference/models/puma560_std.urdf",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap();
        let n = robot.dof();
        let data: Vec<[Vec<f64>; 4]> = (0..LANES)
            .map(|l| {
                std::array::from_fn(|k| {
                    (0..n)
                        .map(|j| ((l * 31 + k * 7 + j) as f64 * 0.37).sin() * (k + 1) as f64)
                        .collect()
                })
            })
            .collect();
        let full: Vec<Input> = data
            .iter()
            .map(|[q, qd, qdd, tau]| Input::new(q, qd, qdd, tau))
            .collect();
        let short = vec![0.0; n - 1];
        let [_, qd1, qdd1, tau1] = &data[1];
        // Lane 0: the wrong size (not filled); lanes 1 and 3 filled; 4 inputs only.
        let partial = [
            Input::new(&short, qd1, qdd1, tau1),
            full[1],
            full[2],
            full[3],
        ];
        let filled = 1 << 1 | 1 << 3;
        for (known, ordering) in [(Known::Qdd, Ordering::Rnea), (Known::Tau, Ordering::Aba)] {
            let plan = DynamicsGraph::new(&robot, &vec![known; n])
                .unwrap()
                .plan(&ordering)
                .unwrap();
            let all = (1 << LANES) - 1;
            let mut a = plan.new_lane_solver().unwrap();
            assert_eq!(plan.fill_group(&mut a, &full, all), all);
            type FillCopy = unsafe fn(&DynamicsPlan, &mut LaneSolver, &[Input], u32) -> u32;
            // SAFETY: `Portable` runs on any CPU.
            let mut copies: Vec<(&str, FillCopy)> = vec![("portable", |p, s, i, f| unsafe {
                p.fill_group_impl::<Portable>(s, i, f)
            })];
            #[cfg(target_arch = "x86_64")]
            {
                use fgdyn_elim::simd::{cpu_level, Level};
                if cpu_level() >= Level::Avx2 {
                    copies.push(("avx2", DynamicsPlan::fill_group_avx2));
                }
                if cpu_level() >= Level::Avx512 {
                    copies.push(("avx512", DynamicsPlan::fill_group_avx512));
                }
            }
            copies.push(("dispatched", |p, s, i, f| p.fill_group(s, i, f)));
            for (what, copy) in copies {
                let mut b = plan.new_lane_solver().unwrap();
                // SAFETY: only the copies the CPU supports are listed.
                let mask = unsafe { copy(&plan, &mut b, &partial, filled) };
                assert_eq!(mask & filled, filled, "{what}");
                for (k, (va, vb)) in a.elim.values().iter().zip(b.elim.values()).enumerate() {
                    for j in 0..LANES {
                        // Filled lanes: their own input; the others: lane 1's.
                        let want = if filled & (1 << j) != 0 { va[j] } else { va[1] };
                        assert!(
                            (want - vb[j]).abs() <= 1e-12 * want.abs().max(1.0),
                            "{ordering:?} {what} value {k} lane {j}: {want} vs {}",
                            vb[j]
                        );
                    }
                }
            }
        }
    }
}
