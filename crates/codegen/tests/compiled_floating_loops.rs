//! Generated C and Rust for loop-closing joints on a **floating base**: to the **world** (a
//! `LoopSpec` with one side on no body, `DynamicsGraph::with_loops` on a robot given a floating
//! base: the closure rows need the root pose `q[0..7]` at run time) and between two bodies,
//! compiled with the system C
//! compiler (`-O3 -march=native`) and rustc, against `DynamicsPlan::solve_into` under the
//! orderings `rnea`, `crba`, `aba`, `colamd` and `md` (those that plan), to `1e-12 · (1 + max|solve_into|)` per state over `solved` and `loops`.
//!
//! The robot: a free-flying trunk with a spatial 3R arm (axes z, y, x), closed to the world
//! three ways: `pin` (a revolute loop joint from the world onto the arm's tip, 6 closure rows),
//! `ball` (a point closure from the second link onto the world: the world on the child side)
//! and `slide` (a prismatic loop joint from the world onto the first link); and the fourbar's
//! loop between two bodies (`fourbar.sdf` given a floating base, its ground a mass; states
//! assembled with the base fixed, the root pose and twist drawn). Problems: forward
//! dynamics (every τ given, the trunk free), hybrid (q̈ given at the first joint) and inverse
//! dynamics: of the arm on the free trunk (every joint's q̈ given, τ_root given: the joints' τ
//! and the trunk's q̈ solved, determined: 3 given q̈ ≤ the mobility), of the fourbar's crank
//! and base (their q̈ given, as many as the mobility: the base wrench and τ_jA solved).
//!
//! The states of the loops to the world are assembled here, not by `DynamicsGraph::assemble`
//! (which takes the root pose and twist as given and solves the tree's dependent coordinates):
//! tree q, qd and the loop joint's θ, θ̇ are drawn, and the base pose
//! and twist are the ones that close the loop at position and velocity level (eq. 5 around
//! the loop, `P_T_C = exp([A] θ)`). The closure is checked on the graph's own kinematics
//! (`Output::world_T_loop`, `loop_q`, `loop_qd`, `twist`), and `solve_into`'s accelerations
//! are checked to hold it too (the time derivative of the velocity closure, by central
//! differences along `q ⊕ t q̇`, `q̇ + t q̈`): the graph solves these models.

mod common;

use common::{build_mains, fmt, run, state, Solver};
use fgdyn_codegen::{generate, CodegenError, Lang, Options};
use fgdyn_dynamics::{
    DynamicsGraph, DynamicsPlan, Input, LoopProblem, LoopSpec, Ordering, PlaneMode, TreeJoint,
};
use fgdyn_model::floating::{integrate_root, pose_from_q, v_from_twist, ROOT_NQ, ROOT_NV};
use fgdyn_model::Robot;
use fgdyn_spatial::{
    screw_axis, screw_exp, unit_quat_from_rot, Inertia, Mat3, Pose, Twist, Vec3, Vec6,
};

const STATES: usize = 4;

/// A trunk (the floating base) with a spatial 3R arm: j1 about z, j2 about y, j3 about x.
const URDF: &str = r#"<robot name="pinned_trunk">
  <link name="trunk"><inertial><origin xyz="0.05 -0.02 0.01"/><mass value="4.0"/>
    <inertia ixx="0.12" ixy="0.01" ixz="0" iyy="0.2" iyz="0.02" izz="0.25"/></inertial></link>
  <link name="l1"><inertial><origin xyz="0 0 0.2"/><mass value="1.5"/>
    <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.004"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.25 0 0"/><mass value="1.0"/>
    <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0.15 0.01 0"/><mass value="0.6"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.006"/></inertial></link>
  <joint name="j1" type="continuous"><parent link="trunk"/><child link="l1"/>
    <origin xyz="0.1 0 0.15"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.4" rpy="0.1 0 0"/><axis xyz="0 1 0"/></joint>
  <joint name="j3" type="continuous"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.5 0 0"/><axis xyz="1 0 0"/></joint>
</robot>"#;

/// The robot with a floating base and its loops to the world, one model per loop.
fn models() -> Vec<(&'static str, Robot, LoopSpec)> {
    let robot = Robot::from_urdf_str(URDF, "pinned_trunk.urdf")
        .unwrap()
        .with_floating_base();
    let frame = |rpy: [f64; 3], xyz: [f64; 3]| {
        Pose::from_xyz_rpy(
            Vec3::new(xyz[0], xyz[1], xyz[2]),
            Vec3::new(rpy[0], rpy[1], rpy[2]),
        )
    };
    let axis = |x: f64, y: f64, z: f64| Vec3::new(x, y, z).normalize();
    let pin = LoopSpec {
        name: "pin".into(),
        parent: None,
        parent_T_joint: frame([0.3, -0.2, 0.5], [0.4, 0.1, 0.6]),
        child: Some(2),
        child_T_joint: frame([0.0, 0.2, -0.1], [0.3, 0.0, 0.02]),
        screw_axis: screw_axis(true, &axis(0.2, 0.3, 1.0)),
        plane: PlaneMode::Auto,
    };
    let ball = LoopSpec {
        name: "ball".into(),
        parent: Some(1),
        parent_T_joint: frame([0.0, 0.0, 0.0], [0.5, 0.0, 0.0]),
        child: None,
        child_T_joint: frame([0.4, 0.1, -0.3], [0.2, -0.3, 0.8]),
        screw_axis: Vec6::zeros(),
        plane: PlaneMode::Point,
    };
    let slide = LoopSpec {
        name: "slide".into(),
        parent: None,
        parent_T_joint: frame([-0.2, 0.4, 0.1], [0.0, 0.5, 0.3]),
        child: Some(0),
        child_T_joint: frame([0.1, 0.0, 0.3], [0.0, 0.05, 0.3]),
        screw_axis: screw_axis(false, &axis(1.0, -0.5, 0.2)),
        plane: PlaneMode::Auto,
    };
    // The fourbar's loop between two bodies on a floating base (its ground given a mass).
    let path = fgdyn_testdata::reference_dir().join("models/fourbar.sdf");
    let mut fourbar = Robot::from_file(path).unwrap().with_floating_base();
    if let Some(base) = fourbar.floating_base.as_mut() {
        let inertia = Mat3::from_diagonal(&Vec3::new(0.2, 0.3, 0.4));
        base.body.inertia = Inertia::new(2.0, Vec3::new(1.0, 0.1, -0.2), inertia);
    }
    let jc = LoopSpec::from_loop_joint(&fourbar.loop_joints[0]);
    vec![
        ("pin", robot.clone(), pin),
        ("ball", robot.clone(), ball),
        ("slide", robot, slide),
        ("fourbar", fourbar, jc),
    ]
}

/// The problems: forward, hybrid (q̈ given at j1) and inverse dynamics: of the arm on the free
/// trunk for a loop to the world (every joint's q̈ given, τ_root given), of the crank and the
/// base for the fourbar (the base's and jA's q̈ given: as many as the mobility; every joint's
/// would overdetermine its loop).
fn problems(robot: &Robot, to_world: bool) -> Vec<(&'static str, LoopProblem)> {
    let n = robot.dof();
    let mut hybrid = LoopProblem::forward(robot);
    hybrid.joints[0] = TreeJoint::Actuated;
    let inverse = match to_world {
        true => LoopProblem::inverse(&vec![true; n]).with_root(TreeJoint::Free),
        false => hybrid.clone().with_root(TreeJoint::Actuated),
    };
    vec![
        ("forward", LoopProblem::forward(robot)),
        ("hybrid", hybrid),
        ("inverse", inverse),
    ]
}

/// Body twists (each in its own frame, eq. 4) of the tree at `q`, `qd` with base twist `v0`.
fn twists(robot: &Robot, q: &[f64], qd: &[f64], v0: &Twist) -> Vec<Twist> {
    let mut out: Vec<Twist> = Vec::with_capacity(robot.dof());
    for (i, joint) in robot.joints.iter().enumerate() {
        let parent = joint.parent.map_or(*v0, |p| out[p]);
        let t = robot.joint_transform(i, q[i]).inverse().act_twist(&parent);
        out.push(t + joint.screw_axis * qd[i]);
    }
    out
}

/// The relative twist `V_C − Ad(C_T_a) V_a` of the loop in `C` (eq. 5 around the loop, velocity
/// level) and `w_T_C`, at the full state `q`, `qd` (root first, Pinocchio's conventions).
fn relative_twist(robot: &Robot, s: &LoopSpec, q: &[f64], qd: &[f64]) -> (Twist, Pose) {
    let base = pose_from_q("q", &q[..ROOT_NQ]).unwrap();
    let (qt, qdt) = (&q[ROOT_NQ..], &qd[ROOT_NV..]);
    let v0 = fgdyn_model::floating::twist_from_v(&qd[..ROOT_NV]);
    let fk = robot.forward_kinematics(qt).unwrap();
    let tw = twists(robot, qt, qdt, &v0);
    let world = |b: Option<usize>| b.map_or(Pose::identity(), |b| base.compose(&fk[b]));
    let twist = |b: Option<usize>| b.map_or(Twist::zeros(), |b| tw[b]);
    let w_t_c = world(s.child).compose(&s.child_T_joint);
    let c_t_a = w_t_c.inv_compose(&world(s.parent));
    let v_c = s.child_T_joint.inverse().act_twist(&twist(s.child));
    (v_c - c_t_a.act_twist(&twist(s.parent)), w_t_c)
}

/// Assembled states: tree q (±0.8), qd and the loop joint's θ, θ̇ drawn (a point closure: a
/// relative angular velocity drawn), the base pose and twist those of the closed loop:
/// a world parent side `w_t_0 = w_T_P exp([A] θ) (0_T_C)⁻¹`, a world child side
/// `w_t_0 = w_T_C exp([A] θ)⁻¹ (0_T_P)⁻¹`; the base twist from the side body's twist that
/// gives the relative twist `A θ̇`.
fn states(robot: &Robot, s: &LoopSpec, seed: &mut u64) -> Vec<(Vec<f64>, Vec<f64>)> {
    let n = robot.dof();
    let mut out = Vec::new();
    if s.parent.is_some() && s.child.is_some() {
        // Between two bodies: the tree assembled with the base fixed (the loop sees relative
        // poses and twists only), the root pose and twist drawn.
        let mut fixed = robot.clone();
        fixed.floating_base = None;
        let g = DynamicsGraph::with_loops(
            &fixed,
            std::slice::from_ref(s),
            LoopProblem::forward(&fixed),
        )
        .unwrap();
        let m = g.mobility() as usize;
        while out.len() < STATES {
            let (q, qd) = (state(n, seed), state(n, seed));
            let given = |v: &[f64], k: f64| -> Vec<Option<f64>> {
                (0..n).map(|j| (j < m).then_some(k * v[j])).collect()
            };
            let Ok((qt, qdt)) = g.assemble(&given(&q, 0.4), &given(&qd, 1.0)) else {
                continue;
            };
            let root = state(ROOT_NQ + ROOT_NV, seed);
            let norm = root[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
            let mut q = root[..ROOT_NQ].to_vec();
            q[3..].iter_mut().for_each(|x| *x /= norm);
            q.extend(qt);
            let mut qd = root[ROOT_NQ..].to_vec();
            qd.extend(qdt);
            out.push((q, qd));
        }
        return out;
    }
    for _ in 0..STATES {
        let qt: Vec<f64> = state(n, seed).iter().map(|x| 0.8 * x).collect();
        let qdt = state(n, seed);
        let [theta, theta_d, wx, wy, wz] = <[f64; 5]>::try_from(state(5, seed)).unwrap();
        let fk = robot.forward_kinematics(&qt).unwrap();
        let p_t_c = screw_exp(&s.screw_axis, theta);
        let mut rel = s.screw_axis * theta_d;
        if s.plane == PlaneMode::Point {
            rel += Vec6::new(wx, wy, wz, 0.0, 0.0, 0.0);
        }
        let zero = Twist::zeros();
        let tw = twists(robot, &qt, &qdt, &zero);
        // The side on a body: its base-relative pose T = 0_T_side, the twist it must have.
        let (base, side, t, want) = match (s.parent, s.child) {
            (None, Some(b)) => {
                let o_t_c = fk[b].compose(&s.child_T_joint);
                let base = s.parent_T_joint.compose(&p_t_c).compose(&o_t_c.inverse());
                (base, b, fk[b], s.child_T_joint.act_twist(&rel))
            }
            (Some(a), None) => {
                let o_t_p = fk[a].compose(&s.parent_T_joint);
                let base = s
                    .child_T_joint
                    .compose(&p_t_c.inverse())
                    .compose(&o_t_p.inverse());
                let a_t_c = s.parent_T_joint.compose(&p_t_c);
                (base, a, fk[a], -a_t_c.act_twist(&rel))
            }
            _ => panic!("{}: a loop to the world", s.name),
        };
        // V_side = Ad(side_T_0) V_0 + V_side(V_0 = 0).
        let v0 = t.act_twist(&(want - tw[side]));
        let mut q = vec![base.trans.x, base.trans.y, base.trans.z];
        q.extend(unit_quat_from_rot(&base.rot));
        q.extend(&qt);
        let mut qd = v_from_twist(&v0).to_vec();
        qd.extend(&qdt);
        out.push((q, qd));
    }
    out
}

/// The closure at position and velocity level on the graph's kinematics (its `world_T_loop`,
/// `loop_q`, `loop_qd`), and at acceleration level for `solve_into`'s q̈ and θ̈: the derivative
/// of the relative twist in `C` (central differences along `q ⊕ t q̇`, `q̇ + t q̈`) is `A θ̈`
/// in the closure rows. The largest violations: (position and velocity, acceleration).
fn closure_residual(
    robot: &Robot,
    g: &DynamicsGraph,
    s: &LoopSpec,
    (q, qd): (&[f64], &[f64]),
    out: &fgdyn_dynamics::Output,
) -> (f64, f64) {
    let (sel, _) = g.loop_selection(0);
    let rows = |v: &Vec6| sel.iter().map(|r| r.dot(v).abs()).fold(0.0, f64::max);
    let base = pose_from_q("q", &q[..ROOT_NQ]).unwrap();
    let fk = robot.forward_kinematics(&q[ROOT_NQ..]).unwrap();
    let world = |b: Option<usize>| b.map_or(Pose::identity(), |b| base.compose(&fk[b]));
    let w_t_p = world(s.parent).compose(&s.parent_T_joint);
    let err = screw_exp(&s.screw_axis, out.loop_q[0])
        .inverse()
        .compose(&w_t_p.inv_compose(&out.world_T_loop[0]));
    let r = err.rot;
    let vee = Vec3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    );
    let e = Vec6::new(
        vee.x / 2.0,
        vee.y / 2.0,
        vee.z / 2.0,
        err.trans.x,
        err.trans.y,
        err.trans.z,
    );
    let (rel, w_t_c) = relative_twist(robot, s, q, qd);
    let pos = rows(&e).max((w_t_c.trans - out.world_T_loop[0].trans).norm());
    let vel = rows(&(rel - s.screw_axis * out.loop_qd[0]));
    let h = 1e-5;
    let at = |t: f64| {
        let dq: Vec<f64> = qd.iter().map(|x| x * t).collect();
        let mut qt = integrate_root(&q[..ROOT_NQ], &dq[..ROOT_NV])
            .unwrap()
            .to_vec();
        qt.extend(q[ROOT_NQ..].iter().zip(&dq[ROOT_NV..]).map(|(a, b)| a + b));
        let qdt: Vec<f64> = qd.iter().zip(&out.qdd).map(|(v, a)| v + t * a).collect();
        relative_twist(robot, s, &qt, &qdt).0
    };
    let d_rel = (at(h) - at(-h)) / (2.0 * h);
    let acc = rows(&(d_rel - s.screw_axis * out.loop_qdd[0]));
    (pos.max(vel), acc)
}

struct Module {
    label: String,
    lens: [usize; 3],
    c: String,
    rust: String,
    /// (q, qd, known, expected solved and loops).
    states: Vec<[Vec<f64>; 4]>,
}

/// Every model's problems under the five orderings (those that plan): the generated modules and their
/// states against `solve_into`; the labels of the orderings skipped and why.
fn modules() -> (Vec<Module>, Vec<String>) {
    let mut seed = 41u64;
    let (mut mods, mut skipped) = (Vec::new(), Vec::new());
    for (name, robot, spec) in models() {
        let (n, nv) = (robot.dof(), robot.nv());
        let sts = states(&robot, &spec, &mut seed);
        let to_world = spec.parent.is_none() || spec.child.is_none();
        for (problem, lp) in problems(&robot, to_world) {
            let g = DynamicsGraph::with_loops(&robot, std::slice::from_ref(&spec), lp.clone())
                .unwrap_or_else(|e| panic!("{name} {problem}: {e}"));
            let (w, qdd_var, _) = g.loop_vars(0);
            let dim = g.graph().var_dim(w);
            // Per entry of `known`/`solved`: whether q̈ is given (the root's 6, then the joints).
            let qdd_given: Vec<bool> = std::iter::repeat_n(lp.root.qdd_known(), ROOT_NV)
                .chain(lp.joints.iter().map(|j| j.qdd_known()))
                .collect();
            // The named orderings and two generic ones: every kind of elimination step, at
            // half the compile time of all 8 (this test compiles one module per ordering).
            for ordering in Ordering::all()
                .into_iter()
                .filter(|o| matches!(o.name(), "rnea" | "crba" | "aba" | "colamd" | "md"))
            {
                let label = format!("{name} {problem} {}", ordering.name());
                let Ok(plan) = g.plan(&ordering) else {
                    skipped.push(format!("{label}: does not plan"));
                    continue;
                };
                let gen = |lang| generate(&plan, &Options::new(lang));
                let (c, rust) = match (gen(Lang::C), gen(Lang::Rust)) {
                    (Ok(c), Ok(r)) => (c, r),
                    (Err(e @ CodegenError::Singular(_)), _)
                        if matches!(ordering, Ordering::Generic(_)) =>
                    {
                        skipped.push(format!("{label}: {e}"));
                        continue;
                    }
                    (Err(e), _) | (_, Err(e)) => panic!("{label}: {e}"),
                };
                assert_eq!((c.nq, c.nv, c.nk), (robot.nq(), nv, nv), "{label}");
                let nl = dim + usize::from(qdd_var.is_some());
                assert_eq!(c.nl, nl, "{label}");
                let mut module_states = Vec::new();
                for (q, qd) in &sts {
                    let kn: Vec<f64> = state(nv, &mut seed).iter().map(|x| 3.0 * x).collect();
                    let (mut qdd, mut tau) = (vec![0.0; nv + 1], vec![0.0; nv]);
                    for j in 0..nv {
                        match qdd_given[j] {
                            true => qdd[j] = kn[j],
                            false => tau[j] = kn[j],
                        }
                    }
                    let out = solve(&plan, q, qd, &qdd, &tau, &label);
                    let (pv, acc) = closure_residual(&robot, &g, &spec, (q, qd), &out);
                    assert!(
                        pv < 1e-12,
                        "{label}: the state violates the closure by {pv:e}"
                    );
                    assert!(acc < 1e-6, "{label}: q̈ violates the closure by {acc:e}");
                    let mut want: Vec<f64> = (0..nv)
                        .map(|j| if qdd_given[j] { out.tau[j] } else { out.qdd[j] })
                        .collect();
                    want.extend_from_slice(&out.loop_wrench[0].as_slice()[6 - dim..]);
                    want.extend(qdd_var.map(|_| out.loop_qdd[0]));
                    module_states.push([q.clone(), qd.clone(), kn, want]);
                }
                assert_eq!(n + ROOT_NV, nv);
                mods.push(Module {
                    label,
                    lens: [robot.nq(), nv, c.nl],
                    c: c.source,
                    rust: rust.source,
                    states: module_states,
                });
            }
        }
    }
    (mods, skipped)
}

fn solve(
    plan: &DynamicsPlan,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    tau: &[f64],
    label: &str,
) -> fgdyn_dynamics::Output {
    let mut ws = plan.new_workspace();
    let mut out = plan.new_output();
    plan.solve_into(&mut ws, &Input::new(q, qd, qdd, tau), &mut out)
        .unwrap_or_else(|e| panic!("{label}: {e}"));
    out
}

#[test]
fn generated_loops_on_a_floating_base_agree_with_solve_into() {
    let (mods, skipped) = modules();
    eprintln!("{} modules; skipped: {}", mods.len(), skipped.join("; "));
    for name in ["pin", "ball", "slide", "fourbar"] {
        for problem in ["forward", "hybrid", "inverse"] {
            let count = (mods.iter())
                .filter(|m| m.label.starts_with(&format!("{name} {problem} ")))
                .count();
            assert!(count >= 3, "{name} {problem}: {count} orderings generated");
        }
    }
    let dir = std::env::temp_dir().join(format!(
        "fgdyn-codegen-floating-loops-{}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let solvers: Vec<Solver> = (mods.iter())
        .map(|m| Solver {
            lens: m.lens,
            extra_known: 0,
            c: &m.c,
            rust: &m.rust,
        })
        .collect();
    let (c_bin, rs_bin) = build_mains(&dir, &solvers);
    let mut input = String::new();
    for (k, m) in mods.iter().enumerate() {
        for [q, qd, kn, _] in &m.states {
            input.push_str(&format!("{k} {} {} {}\n", fmt(q), fmt(qd), fmt(kn)));
        }
    }
    for (lang, bin) in [("C", &c_bin), ("Rust", &rs_bin)] {
        let text = run(bin, &input);
        let mut lines = text.lines();
        let (mut worst, mut checked) = ((0.0f64, String::new()), 0);
        for m in &mods {
            for (s, [.., want]) in m.states.iter().enumerate() {
                let line = lines.next().expect("an output line");
                let mut it = line.split_whitespace();
                assert_eq!(it.next(), Some("0"), "{lang} {}: state {s} failed", m.label);
                let got: Vec<f64> = it.map(|x| x.parse().unwrap()).collect();
                assert_eq!(got.len(), want.len(), "{lang} {}", m.label);
                let scale = 1.0 + want.iter().fold(0.0f64, |a, x| a.max(x.abs()));
                let err =
                    (got.iter().zip(want)).fold(0.0f64, |a, (g, w)| a.max((g - w).abs())) / scale;
                assert!(
                    err <= 1e-12,
                    "{lang} {}: state {s}: error {err:e}\n got {got:?}\nwant {want:?}",
                    m.label
                );
                checked += 1;
                if err > worst.0 {
                    worst = (err, m.label.clone());
                }
            }
        }
        assert_eq!(checked, mods.len() * STATES, "{lang}: every module ran");
        eprintln!(
            "{lang}: loops on a floating base (to the world and between bodies), {checked} solves against solve_into, \
             largest relative error {:e} ({})",
            worst.0, worst.1
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
