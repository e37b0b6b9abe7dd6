//! [`LANES`] states of one robot through one compiled plan at once (the lane executor of
//! `fgdyn_elim`, [`fgdyn_elim::Plan::solve_lanes`]): the fill of [`DynamicsPlan::solve_into`]
//! per state, written straight into the interleaved values, then one lane solve, then the read
//! back per state. A state that fails validation, or whose lane fails (ill-conditioned pivot,
//! non-finite values), is solved again by [`DynamicsPlan::solve_into`], so results and errors
//! are those of the scalar solve.
//!
//! The fill below is [`DynamicsPlan::solve_into`]'s, operation for operation (so that lanes
//! agree with scalar solves to the last bit); the lane tests compare the two on every
//! reference robot.

use super::{DynamicsPlan, Input, Output, Workspace};
use crate::{DynamicsError, Known};
use fgdyn_elim::{Lane, LaneWorkspace, LANES};
use fgdyn_model::JointMotion;
use fgdyn_spatial::{Pose, Twist, Vec3};

/// Per-thread buffers of the lane path.
#[derive(Clone, Debug)]
pub(crate) struct LaneSolver {
    elim: LaneWorkspace,
    /// Twist (angular, linear) of each body, lanes.
    twist: Vec<(V3, V3)>,
    /// Gravity in each body's frame, lanes.
    gravity: Vec<V3>,
    /// q, q̇ and the known one of q̈, τ of each joint, lanes.
    q: Vec<Lane>,
    qd: Vec<Lane>,
    qkn: Vec<Lane>,
    /// For the states solved one at a time.
    scalar: Workspace,
}

/// Reads lane `j` of `values[off..off + 6]`.
#[inline(always)]
fn get_lane6(values: &[Lane], off: usize, j: usize) -> Twist {
    let s = &values[off..off + 6];
    Twist::new(s[0][j], s[1][j], s[2][j], s[3][j], s[4][j], s[5][j])
}

// Lane arithmetic: element-wise on `[f64; LANES]`, no branches, so that it vectorises.
type V3 = [Lane; 3];

#[inline(always)]
fn add(a: Lane, b: Lane) -> Lane {
    std::array::from_fn(|j| a[j] + b[j])
}
#[inline(always)]
fn sub(a: Lane, b: Lane) -> Lane {
    std::array::from_fn(|j| a[j] - b[j])
}
#[inline(always)]
fn mul(a: Lane, b: Lane) -> Lane {
    std::array::from_fn(|j| a[j] * b[j])
}
#[inline(always)]
fn scale(a: Lane, s: f64) -> Lane {
    std::array::from_fn(|j| a[j] * s)
}
#[inline(always)]
fn neg(a: Lane) -> Lane {
    std::array::from_fn(|j| -a[j])
}
#[inline(always)]
fn add3(a: &V3, b: &V3) -> V3 {
    std::array::from_fn(|k| add(a[k], b[k]))
}
#[inline(always)]
fn sub3(a: &V3, b: &V3) -> V3 {
    std::array::from_fn(|k| sub(a[k], b[k]))
}
/// `a × b` (nalgebra's order of operations).
#[inline(always)]
fn cross(a: &V3, b: &V3) -> V3 {
    [
        sub(mul(a[1], b[2]), mul(a[2], b[1])),
        sub(mul(a[2], b[0]), mul(a[0], b[2])),
        sub(mul(a[0], b[1]), mul(a[1], b[0])),
    ]
}
/// `a × c` with a constant `c`.
#[inline(always)]
fn cross_c(a: &V3, c: &Vec3) -> V3 {
    [
        sub(scale(a[1], c.z), scale(a[2], c.y)),
        sub(scale(a[2], c.x), scale(a[0], c.z)),
        sub(scale(a[0], c.y), scale(a[1], c.x)),
    ]
}
/// `c × b` with a constant `c`.
#[inline(always)]
fn c_cross(c: &Vec3, b: &V3) -> V3 {
    [
        sub(scale(b[2], c.y), scale(b[1], c.z)),
        sub(scale(b[0], c.z), scale(b[2], c.x)),
        sub(scale(b[1], c.x), scale(b[0], c.y)),
    ]
}
/// `Rᵀ v` with `r[row][col]`.
#[inline(always)]
fn tr_mul(r: &[V3; 3], v: &V3) -> V3 {
    std::array::from_fn(|k| {
        add(
            add(mul(r[0][k], v[0]), mul(r[1][k], v[1])),
            mul(r[2][k], v[2]),
        )
    })
}
/// `M v` with a constant `M`.
#[inline(always)]
fn cmat_mul(m: &fgdyn_spatial::Mat3, v: &V3) -> V3 {
    std::array::from_fn(|k| {
        add(
            add(scale(v[0], m[(k, 0)]), scale(v[1], m[(k, 1)])),
            scale(v[2], m[(k, 2)]),
        )
    })
}
/// `Ad(T)⁻¹ V` for `T = (R, p)`: `(Rᵀ ω, Rᵀ (v − p × ω))`.
#[inline(always)]
fn inv_act(r: &[V3; 3], p: &V3, w: &V3, l: &V3) -> (V3, V3) {
    let la = sub3(l, &cross(p, w));
    (tr_mul(r, w), tr_mul(r, &la))
}
fn lanes3(f: impl Fn(usize) -> Vec3) -> V3 {
    let v: [Vec3; LANES] = std::array::from_fn(f);
    std::array::from_fn(|k| std::array::from_fn(|j| v[j][k]))
}
fn lanes6(f: impl Fn(usize) -> Twist) -> (V3, V3) {
    let v: [Twist; LANES] = std::array::from_fn(f);
    (
        std::array::from_fn(|k| std::array::from_fn(|j| v[j][k])),
        std::array::from_fn(|k| std::array::from_fn(|j| v[j][3 + k])),
    )
}

impl DynamicsPlan {
    /// Lane buffers, or `None` when the plan does not run on the compiled executor.
    pub(crate) fn new_lane_solver(&self) -> Option<LaneSolver> {
        let mut elim = self.plan.new_lane_workspace()?;
        let scalar = self.new_workspace();
        // The constant blocks (screw axes, inertias, identities) in every lane.
        for (dst, &v) in elim.values_mut().iter_mut().zip(scalar.values()) {
            *dst = [v; LANES];
        }
        Some(LaneSolver {
            elim,
            twist: vec![([[0.0; LANES]; 3], [[0.0; LANES]; 3]); self.graph.robot.dof()],
            gravity: vec![[[0.0; LANES]; 3]; self.graph.robot.dof()],
            q: vec![[0.0; LANES]; self.graph.robot.dof()],
            qd: vec![[0.0; LANES]; self.graph.robot.dof()],
            qkn: vec![[0.0; LANES]; self.graph.robot.dof()],
            scalar,
        })
    }

    /// Solves `inputs[k]` into `outputs[k]`, [`LANES`] states at a time; every state is
    /// attempted and the first error is returned with index `offset + k`.
    pub(crate) fn solve_lanes_chunk(
        &self,
        s: &mut LaneSolver,
        inputs: &[Input],
        outputs: &mut [Output],
        offset: usize,
    ) -> Result<(), (usize, DynamicsError)> {
        let mut first = None;
        for (c, (ins, outs)) in inputs
            .chunks(LANES)
            .zip(outputs.chunks_mut(LANES))
            .enumerate()
        {
            let mut filled = 0u32;
            if ins.len() > 1 {
                for (j, (input, out)) in ins.iter().zip(outs.iter_mut()).enumerate() {
                    if self.lane_input_ok(input, out) {
                        filled |= 1 << j;
                    }
                }
            }
            if filled != 0 {
                self.fill_group(s, ins, outs, filled);
            }
            // Unused lanes (a short last group) keep the values of earlier states.
            let solved = if filled != 0 {
                self.plan.solve_lanes(&mut s.elim) & filled
            } else {
                0
            };
            for (j, (input, out)) in ins.iter().zip(outs.iter_mut()).enumerate() {
                if solved & (1 << j) != 0 && self.read_lane(s, j, input, out) {
                    continue;
                }
                if let Err(e) = self.solve_into(&mut s.scalar, input, out) {
                    first.get_or_insert((offset + c * LANES + j, e));
                }
            }
        }
        first.map_or(Ok(()), Err)
    }

    /// Whether `input` passes the checks of [`DynamicsPlan::solve_into`] (else the scalar
    /// solve must judge it); sizes `out`.
    fn lane_input_ok(&self, input: &Input, out: &mut Output) -> bool {
        let g = &self.graph;
        let n = g.robot.dof();
        if input.q.len() != n
            || input.qd.len() != n
            || input.qdd.len() != n
            || input.tau.len() != n
            || input.ext.is_some_and(|e| e.len() != n)
        {
            return false;
        }
        let finite = |v: &[f64]| v.iter().fold(true, |ok, x| ok & x.is_finite());
        let known_finite = |v: &[f64], k: Known| {
            v.iter()
                .zip(&g.known)
                .fold(true, |ok, (x, known)| ok & (*known != k || x.is_finite()))
        };
        if !(finite(input.q)
            && finite(input.qd)
            && known_finite(input.qdd, Known::Qdd)
            && known_finite(input.tau, Known::Tau))
        {
            return false;
        }
        out.reshape(n);
        true
    }

    /// The fill of [`DynamicsPlan::solve_into`] for the lanes in `filled` (their inputs in
    /// `ins`; the other lanes compute on a copy of a filled lane's input and are ignored):
    /// kinematics (eq. 4) and the values of (5)–(7), on all lanes at once.
    fn fill_group(&self, s: &mut LaneSolver, ins: &[Input], outs: &mut [Output], filled: u32) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                // SAFETY: the CPU supports the features `fill_group_avx2` is compiled for.
                return unsafe { self.fill_group_avx2(s, ins, outs, filled) };
            }
        }
        self.fill_group_impl(s, ins, outs, filled)
    }

    /// [`Self::fill_group`] compiled for AVX2 + FMA.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn fill_group_avx2(
        &self,
        s: &mut LaneSolver,
        ins: &[Input],
        outs: &mut [Output],
        filled: u32,
    ) {
        self.fill_group_impl(s, ins, outs, filled)
    }

    #[inline(always)]
    fn fill_group_impl(&self, s: &mut LaneSolver, ins: &[Input], outs: &mut [Output], filled: u32) {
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
            let (q, qd, qdd, tau) = (&inp.q[..n], &inp.qd[..n], &inp.qdd[..n], &inp.tau[..n]);
            for i in 0..n {
                s.q[i][j] = q[i];
                s.qd[i][j] = qd[i];
                s.qkn[i][j] = match g.known[i] {
                    Known::Qdd => qdd[i],
                    Known::Tau => tau[i],
                };
            }
        }
        let values = s.elim.values_mut();
        for i in 0..n {
            let joint = &robot.joints[i];
            let a = &joint.screw_axis;
            let pj = &joint.parent_T_joint;
            let (r, p): ([V3; 3], V3) = match joint.motion() {
                // `Robot::joint_transform`'s plane rotation, on lanes.
                JointMotion::RevoluteAxis { k, sign } => {
                    let (k1, k2) = match k {
                        0 => (1, 2),
                        1 => (2, 0),
                        _ => (0, 1),
                    };
                    let sc: [(f64, f64); LANES] =
                        std::array::from_fn(|j| (sign * s.q[i][j]).sin_cos());
                    let (sn, cs): (Lane, Lane) = (
                        std::array::from_fn(|j| sc[j].0),
                        std::array::from_fn(|j| sc[j].1),
                    );
                    let mut r: [V3; 3] = std::array::from_fn(|row| {
                        std::array::from_fn(|col| [pj.rot[(row, col)]; LANES])
                    });
                    for (row, rr) in r.iter_mut().enumerate() {
                        let (a, b) = (pj.rot[(row, k1)], pj.rot[(row, k2)]);
                        rr[k1] = add(scale(cs, a), scale(sn, b));
                        rr[k2] = sub(scale(cs, b), scale(sn, a));
                    }
                    (r, std::array::from_fn(|k| [pj.trans[k]; LANES]))
                }
                _ => {
                    let poses: [Pose; LANES] =
                        std::array::from_fn(|j| robot.joint_transform(i, s.q[i][j]));
                    (
                        std::array::from_fn(|row| {
                            std::array::from_fn(|c| std::array::from_fn(|j| poses[j].rot[(row, c)]))
                        }),
                        std::array::from_fn(|k| std::array::from_fn(|j| poses[j].trans[k])),
                    )
                }
            };
            let qd = s.qd[i];
            let jw: V3 = std::array::from_fn(|k| scale(qd, a[k]));
            let jl: V3 = std::array::from_fn(|k| scale(qd, a[3 + k]));
            let (w, l, gravity) = match joint.parent {
                None => (jw, jl, tr_mul(&r, &lanes3(|j| input(j).gravity))),
                Some(pa) => {
                    let (pw, pl) = &s.twist[pa];
                    let (w, l) = inv_act(&r, &p, pw, pl);
                    (add3(&w, &jw), add3(&l, &jl), tr_mul(&r, &s.gravity[pa]))
                }
            };
            for (j, out) in outs.iter_mut().enumerate() {
                if filled & (1 << j) != 0 {
                    out.twist[i] = Twist::new(w[0][j], w[1][j], w[2][j], l[0][j], l[1][j], l[2][j]);
                }
            }
            // (5): −Ad(T_{i,p}) on V̇_p, rhs ad(V_i) A_i q̇_i (+ Ad V̇_0, + A_i q̈_i if known).
            let mut rw = cross(&w, &jw);
            let mut rl = add3(&cross(&l, &jw), &cross(&w, &jl));
            match (lay.accel_parent_block[i], lay.wrench_child_block[i]) {
                (Some(neg_off), Some(tr_off)) => {
                    // Ad = [Rᵀ 0; L Rᵀ], row `r` of L is u_r = p × R e_r.
                    let u: [V3; 3] =
                        std::array::from_fn(|c| cross(&p, &[r[0][c], r[1][c], r[2][c]]));
                    let neg = &mut values[neg_off..neg_off + 36];
                    for c in 0..3 {
                        for k in 0..3 {
                            neg[k + 6 * c] = self::neg(r[c][k]);
                            neg[3 + k + 6 * c] = self::neg(u[k][c]);
                            neg[3 + k + 6 * (3 + c)] = self::neg(r[c][k]);
                        }
                    }
                    let tr = &mut values[tr_off..tr_off + 36];
                    for c in 0..3 {
                        for k in 0..3 {
                            tr[k + 6 * c] = r[k][c];
                            tr[k + 6 * (3 + c)] = u[c][k];
                            tr[3 + k + 6 * (3 + c)] = r[k][c];
                        }
                    }
                }
                _ => {
                    let (bw, bl) = lanes6(|j| input(j).base_accel);
                    let (bw, bl) = inv_act(&r, &p, &bw, &bl);
                    rw = add3(&rw, &bw);
                    rl = add3(&rl, &bl);
                }
            }
            if g.known[i] == Known::Qdd {
                let qdd = s.qkn[i];
                rw = std::array::from_fn(|k| add(rw[k], scale(qdd, a[k])));
                rl = std::array::from_fn(|k| add(rl[k], scale(qdd, a[3 + k])));
            }
            let o = lay.accel_rhs[i];
            values[o..o + 3].copy_from_slice(&rw);
            values[o + 3..o + 6].copy_from_slice(&rl);
            // (6) rhs: ad(V_i)ᵀ G_i V_i + G_i [0; g_i] + F^ext_i.
            let inertia = &robot.bodies[i].inertia;
            let (c, m) = (&inertia.com, inertia.mass);
            // G V: p = m (v + ω × c), angular momentum I_c ω + c × p.
            let mp: V3 = std::array::from_fn(|k| scale(add(l[k], cross_c(&w, c)[k]), m));
            let mm = add3(&cmat_mul(&inertia.inertia_com, &w), &c_cross(c, &mp));
            // ad(V)ᵀ F = [−(ω × m) − v × f; −(ω × f)].
            let wm = cross(&w, &mm);
            let lf = cross(&l, &mp);
            let wf = cross(&w, &mp);
            // G [0; g]: p = m g, angular c × p.
            let gp: V3 = std::array::from_fn(|k| scale(gravity[k], m));
            let gm = c_cross(c, &gp);
            let mut fw: V3 = std::array::from_fn(|k| add(sub(neg(wm[k]), lf[k]), gm[k]));
            let mut fl: V3 = std::array::from_fn(|k| add(neg(wf[k]), gp[k]));
            if any_ext {
                // A lane without external wrenches adds zeros (exact).
                let (ew, el) = lanes6(|j| input(j).ext.map_or(Twist::zeros(), |e| e[i]));
                fw = add3(&fw, &ew);
                fl = add3(&fl, &el);
            }
            let o = lay.wrench_rhs[i];
            values[o..o + 3].copy_from_slice(&fw);
            values[o + 3..o + 6].copy_from_slice(&fl);
            // (7) rhs: τ_j if known, else 0.
            values[lay.torque_rhs[i]] = match g.known[i] {
                Known::Tau => s.qkn[i],
                Known::Qdd => [0.0; LANES],
            };
            s.twist[i] = (w, l);
            s.gravity[i] = gravity;
        }
    }

    /// The read-back of [`DynamicsPlan::solve_into`] from lane `j`; `false` if a value is not
    /// finite (the scalar solve then reports it).
    fn read_lane(&self, s: &LaneSolver, j: usize, input: &Input, out: &mut Output) -> bool {
        let g = &self.graph;
        let gg = &g.graph;
        let sol = s.elim.solution();
        let mut finite = true;
        for i in 0..g.robot.dof() {
            out.twist_accel[i] = get_lane6(sol, gg.var_offset(g.twist_accel[i]), j);
            out.wrench[i] = get_lane6(sol, gg.var_offset(g.wrench[i]), j);
            let x = sol[gg.var_offset(g.joint_var[i])][j];
            let (qdd, tau) = match g.known[i] {
                Known::Qdd => (input.qdd[i], x),
                Known::Tau => (x, input.tau[i]),
            };
            out.qdd[i] = qdd;
            out.tau[i] = tau;
            finite &= qdd.is_finite() & tau.is_finite();
        }
        finite
    }
}
