//! [`LANES`] states of one robot through one compiled plan at once (the lane executor of
//! `fgdyn_elim`, [`fgdyn_elim::Plan::solve_lanes`]): the fill of [`DynamicsPlan::solve_into`]
//! per state, written straight into the interleaved values, then one lane solve, then the read
//! back per state. A state that fails validation, or whose lane fails (ill-conditioned pivot,
//! non-finite values), is solved again by [`DynamicsPlan::solve_into`], so results and errors
//! are those of the scalar solve.
//!
//! The fill (`super::lane_fill`) computes [`DynamicsPlan::solve_into`]'s formulas on lane
//! values, so lanes agree with scalar solves to rounding; the lane tests compare the two on
//! every reference robot, fixed and floating base.
//!
//! Trees with one of q̈, τ given at every joint run here, with a fixed or a floating base (the
//! root joint's 7 q / 6 q̇ lead the state; its q̈ or τ given, the other solved); loops take the
//! scalar solve.

use super::{DynamicsPlan, Input, Output, Workspace};
use crate::{DynamicsError, Known};
use fgdyn_elim::simd::LaneBuf;
use fgdyn_elim::{Lane, LaneWorkspace, LANES};
use fgdyn_model::floating::{self, ROOT_NV};
use fgdyn_spatial::Twist;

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
    pub(super) elim: LaneWorkspace,
    /// Twist of each body, lanes: angular at [`L3`] `2 i`, linear at `2 i + 1` (see [`l3`]).
    pub(super) twist: LaneBuf,
    /// Gravity in each body's frame, lanes: [`L3`] `i`.
    pub(super) gravity: LaneBuf,
    /// q, q̇ and the known one of q̈, τ of each joint, lanes.
    pub(super) q: LaneBuf,
    pub(super) qd: LaneBuf,
    pub(super) qkn: LaneBuf,
    /// The known one of q̈, τ when it is the same for every joint (inverse or forward
    /// dynamics), for the read-back.
    pub(super) uniform: Option<Known>,
    /// `T_{p,i}(q_i)` of each joint, lanes: `R` row-major at `12 i..12 i + 9`, `p` after it;
    /// written by the fill only when not empty (the lane batches of derivatives, whose
    /// right-hand sides need each state's joint transforms: `new_lane_solver_with_poses`).
    pub(super) pose: LaneBuf,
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

impl DynamicsPlan {
    /// Lane buffers, or `None` when the plan does not run on the compiled executor.
    pub(crate) fn new_lane_solver(&self) -> Option<LaneSolver> {
        let g = &self.graph;
        let one_given = |j: &crate::TreeJoint| j.qdd_known() != j.tau_known();
        if !g.loops.is_empty()
            || !g.problem.joints.iter().all(one_given)
            || (g.base.is_some() && !one_given(&g.problem.root))
        {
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
            pose: LaneBuf::zeros(0),
            scalar,
            scratch: self.new_output(),
        })
    }

    /// [`Self::new_lane_solver`] whose fill keeps every joint transform (`LaneSolver::pose`).
    pub(crate) fn new_lane_solver_with_poses(&self) -> Option<LaneSolver> {
        let mut s = self.new_lane_solver()?;
        s.pose = LaneBuf::zeros(12 * self.graph.robot.dof());
        Some(s)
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
        // q̈ and τ per state: the root joint's 6 first with a floating base.
        let n = self.graph.robot.nv();
        let mut first = None;
        let mut dest = dest;
        for (c, ins) in inputs.chunks(LANES).enumerate() {
            let (mut group, rest) = dest.split_at(ins.len(), n);
            dest = rest;
            let solved = self.solve_lane_group(s, ins);
            for (j, input) in ins.iter().enumerate() {
                let ok = solved & (1 << j) != 0;
                let result = match &mut group {
                    Dest::Full(outs) => {
                        if ok {
                            self.graph.shape_output(&mut outs[j]);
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

    /// Fills and solves up to [`LANES`] states on the lanes: the mask of the lanes solved (bit
    /// `j` for `ins[j]`). The others — a state alone, inputs the lanes do not take
    /// (`lane_input_fits`), non-finite values, a lane the executor flags — must be solved by
    /// [`DynamicsPlan::solve_into`], which gives their result or error.
    pub(crate) fn solve_lane_group(&self, s: &mut LaneSolver, ins: &[Input]) -> u32 {
        let mut filled = 0u32;
        if ins.len() > 1 {
            for (j, input) in ins.iter().enumerate() {
                if self.lane_input_fits(input) {
                    filled |= 1 << j;
                }
            }
        }
        if filled != 0 {
            // Lanes with non-finite inputs compute garbage and are solved again.
            filled &= self.fill_group(s, ins, filled);
        }
        // Unused lanes (a short last group) compute on a copy of a filled lane's input.
        if filled != 0 {
            // A lane workspace of another plan solves nothing: every state is then solved
            // through the scalar workspace, which reports it.
            self.plan.solve_lanes(&mut s.elim).unwrap_or(0) & filled
        } else {
            0
        }
    }

    /// Whether `input` has the robot's sizes, and with a floating base no base acceleration
    /// (else the scalar solve must judge it), and not refined ([`super::refines`]: the scalar
    /// solve refines it). Its values are checked on the lanes
    /// ([`Self::fill_group`]).
    fn lane_input_fits(&self, input: &Input) -> bool {
        let robot = &self.graph.robot;
        let (nq, nv) = (robot.nq(), robot.nv());
        // External wrenches: one per body, the floating base's last.
        let bodies = robot.dof() + usize::from(self.graph.base.is_some());
        input.q.len() == nq
            && input.qd.len() == nv
            && input.qdd.len() == nv
            && input.tau.len() == nv
            && input.ext.is_none_or(|e| e.len() == bodies)
            && (self.graph.base.is_none() || input.base_accel == Twist::zeros())
            // Extreme inputs (and every input of a wide-range model) are checked and refined,
            // which the scalar solve does.
            && !super::refines(input)
            && !self.checks_every_solve()
            // Values beyond ±MAX_INPUT are refused by the scalar solve's check (q̇, q̈, τ that
            // large are already handed over by `refines`).
            && fgdyn_model::all_in_range(input.q)
    }

    /// [`Self::read_lane`] of q̈ and τ only ([`fgdyn_model::Robot::nv`] each): with a floating
    /// base the root joint's first (as [`DynamicsPlan::solve_into`]: q̈_root = [v̇; ω̇] of V̇_0,
    /// τ_root = [f; m] of F_0, or the given values), then the joints'.
    fn read_lane_joints(
        &self,
        s: &LaneSolver,
        j: usize,
        input: &Input,
        qdd: &mut [f64],
        tau: &mut [f64],
    ) {
        let sol = s.elim.solution();
        let ov = match &self.layout.base {
            None => 0,
            Some(b) => {
                let [accel, wrench] = b.solution;
                let root_qdd = &mut qdd[..ROOT_NV];
                match accel {
                    Some(o) => {
                        root_qdd.copy_from_slice(&floating::v_from_twist(&get_lane6(sol, o, j)))
                    }
                    None => root_qdd.copy_from_slice(&input.qdd[..ROOT_NV]),
                }
                let root_tau = &mut tau[..ROOT_NV];
                match wrench {
                    Some(o) => {
                        root_tau.copy_from_slice(&floating::tau_from_wrench(&get_lane6(sol, o, j)))
                    }
                    None => root_tau.copy_from_slice(&input.tau[..ROOT_NV]),
                }
                ROOT_NV
            }
        };
        let (qdd, tau) = (&mut qdd[ov..], &mut tau[ov..]);
        let (gqdd, gtau) = (&input.qdd[ov..], &input.tau[ov..]);
        let lay = &self.layout.solution;
        match s.uniform {
            Some(Known::Qdd) => {
                qdd.copy_from_slice(gqdd);
                for (t, &[_, _, x]) in tau.iter_mut().zip(lay) {
                    *t = sol[x][j];
                }
            }
            Some(Known::Tau) => {
                tau.copy_from_slice(gtau);
                for (a, &[_, _, x]) in qdd.iter_mut().zip(lay) {
                    *a = sol[x][j];
                }
            }
            None => {
                for (i, &[_, _, x]) in lay.iter().enumerate() {
                    let x = sol[x][j];
                    (qdd[i], tau[i]) = match self.graph.known[i] {
                        Known::Qdd => (gqdd[i], x),
                        Known::Tau => (x, gtau[i]),
                    };
                }
            }
        }
    }

    /// The read-back of [`DynamicsPlan::solve_into`] from lane `j`, a lane that was solved:
    /// its inputs were checked finite by the fill and its solution by the lane executor.
    /// `out` has the robot's sizes. q̈ and τ as [`Self::read_lane_joints`], then each joint's
    /// twist, twist acceleration and wrench.
    pub(crate) fn read_lane(&self, s: &LaneSolver, j: usize, input: &Input, out: &mut Output) {
        assert!(j < LANES, "lane {j}");
        self.read_lane_joints(s, j, input, &mut out.qdd, &mut out.tau);
        let sol = s.elim.solution();
        let vectors = out
            .twist
            .iter_mut()
            .zip(out.twist_accel.iter_mut().zip(out.wrench.iter_mut()));
        for (i, (&[va, f, _], (tw, (ta, wr)))) in
            self.layout.solution.iter().zip(vectors).enumerate()
        {
            *tw = get_lane6(&s.twist, 6 * i, j);
            *ta = get_lane6(sol, va, j);
            *wr = get_lane6(sol, f, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::simd::Portable;
    use super::*;
    use crate::{DynamicsGraph, Ordering};
    use fgdyn_model::Robot;

    /// Every copy of the lane fill the CPU can run (portable; AVX2 and AVX-512 on x86-64)
    /// equals the dispatched one (which every other test runs) to rounding: factor values
    /// and twists; fixed bases and a floating one (solo12 with a free-flyer).
    /// The inputs of owned states `[q, q̇, q̈, τ]`.
    fn inputs_of(data: &[[Vec<f64>; 4]]) -> Vec<Input<'_>> {
        data.iter()
            .map(|[q, qd, qdd, tau]| Input::new(q, qd, qdd, tau))
            .collect()
    }

    /// A copy of the lane fill, as the tests call it.
    type FillCopy = unsafe fn(&DynamicsPlan, &mut LaneSolver, &[Input], u32) -> u32;

    /// The fill copies this CPU runs: the portable one, then AVX2 and AVX-512 where supported.
    fn fill_copies() -> Vec<(&'static str, FillCopy)> {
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
        copies
    }

    #[test]
    fn every_fill_copy_equals_the_dispatched_one() {
        for (name, floating) in [
            ("puma560_std", false),
            ("panda", false),
            ("talos_reduced", false),
            ("solo12", true),
        ] {
            let robot = Robot::from_urdf_file(format!(
                "{}/../../tests/reference/models/{name}.urdf",
                env!("CARGO_MANIFEST_DIR")
            ))
            .unwrap();
            let robot = if floating {
                robot.with_floating_base()
            } else {
                robot
            };
            let (n, nq, nv) = (robot.dof(), robot.nq(), robot.nv());
            // Per problem: the tree joints, and the root joint first with a floating base.
            let joints = n + usize::from(floating);
            let mut x = 0x2545_f491_4f6c_dd1du64;
            let mut next = move |s: f64| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                ((x >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * s
            };
            let data: Vec<[Vec<f64>; 4]> = (0..LANES)
                .map(|_| {
                    let mut d: [Vec<f64>; 4] = std::array::from_fn(|k| {
                        let len = if k == 0 { nq } else { nv };
                        (0..len).map(|_| next([3.0, 2.0, 5.0, 20.0][k])).collect()
                    });
                    if floating {
                        // A unit quaternion at q[3..7].
                        let norm = d[0][3..7].iter().map(|v| v * v).sum::<f64>().sqrt();
                        d[0][3..7].iter_mut().for_each(|v| *v /= norm);
                    }
                    d
                })
                .collect();
            let inputs = inputs_of(&data);
            for (known, ordering) in [(Known::Qdd, Ordering::Rnea), (Known::Tau, Ordering::Aba)] {
                let plan = DynamicsGraph::new(&robot, &vec![known; joints])
                    .unwrap()
                    .plan(&ordering)
                    .unwrap();
                let mut a = plan.new_lane_solver().unwrap();
                let all = (1 << LANES) - 1;
                assert_eq!(plan.fill_group(&mut a, &inputs, all), all);
                for (what, copy) in fill_copies() {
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
                    let bad_inputs = inputs_of(&bad);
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
        let full = inputs_of(&data);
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
            let mut copies = fill_copies();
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
    /// A floating base runs on the lanes (not the scalar fallback): solo12 with a free-flyer,
    /// inverse and forward, a full group fills, solves on every lane and reads back
    /// [`DynamicsPlan::solve_into`]'s output to 1e-12.
    #[test]
    fn floating_base_solves_on_every_lane() {
        let robot = Robot::from_urdf_file(format!(
            "{}/../../tests/reference/models/solo12.urdf",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap()
        .with_floating_base();
        let (n, nv) = (robot.dof(), robot.nv());
        let data: Vec<[Vec<f64>; 4]> = (0..LANES)
            .map(|l| {
                let x = |k: usize, j: usize| ((l * 31 + k * 7 + j) as f64 * 0.37).sin();
                let mut q = vec![0.1 * x(0, 0), 0.2, -0.1 * x(0, 1)];
                let quat = [x(1, 0), x(1, 1), x(1, 2), x(1, 3) + 1.5];
                let norm = quat.iter().map(|v| v * v).sum::<f64>().sqrt();
                q.extend(quat.iter().map(|v| v / norm));
                q.extend((0..n).map(|j| 2.0 * x(2, j)));
                let v = |k: usize, s: f64| (0..nv).map(|j| s * x(k, j)).collect();
                [q, v(3, 2.0), v(4, 5.0), v(5, 10.0)]
            })
            .collect();
        let inputs = inputs_of(&data);
        for (known, ordering) in [(Known::Qdd, Ordering::Rnea), (Known::Tau, Ordering::Aba)] {
            let plan = DynamicsGraph::new(&robot, &vec![known; n + 1])
                .unwrap()
                .plan(&ordering)
                .unwrap();
            let mut s = plan.new_lane_solver().expect("a lane solver");
            let all = (1 << LANES) - 1;
            assert!(inputs.iter().all(|i| plan.lane_input_fits(i)));
            assert_eq!(
                plan.fill_group(&mut s, &inputs, all),
                all,
                "{ordering:?} fill"
            );
            assert_eq!(
                plan.plan.solve_lanes(&mut s.elim).unwrap(),
                all,
                "{ordering:?}"
            );
            for (j, input) in inputs.iter().enumerate() {
                let single = plan.solve(input).unwrap();
                let mut out = plan.new_output();
                plan.read_lane(&s, j, input, &mut out);
                let (mut qdd, mut tau) = (vec![0.0; nv], vec![0.0; nv]);
                plan.read_lane_joints(&s, j, input, &mut qdd, &mut tau);
                for (what, got, want) in [
                    ("qdd", &out.qdd, &single.qdd),
                    ("tau", &out.tau, &single.tau),
                    ("joints qdd", &qdd, &single.qdd),
                    ("joints tau", &tau, &single.tau),
                ] {
                    for (k, (a, b)) in got.iter().zip(want.iter()).enumerate() {
                        assert!(
                            (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                            "{ordering:?} lane {j} {what}[{k}]: {a} vs {b}"
                        );
                    }
                }
            }
        }
    }
}
