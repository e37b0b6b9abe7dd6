//! The floating base in the graph against Pinocchio's values (tests/reference/solo12_ff.json,
//! g1_ff.json) under every ordering: inverse = RNEA (τ_root the wrench on the base), forward =
//! ABA (τ_root given), the reference's hybrid split, and the root q̈-known with the joints
//! τ-known; then identities (forward(inverse) = id with external wrenches on a leg and on the
//! base) and the errors of bad inputs.

use fgdyn_dynamics::{DynamicsError, DynamicsGraph, Input, Known, LoopProblem, Ordering};
use fgdyn_model::Robot;
use fgdyn_spatial::{Vec3, Wrench};
use fgdyn_testdata::{assert_close, Reference};

fn robot(r: &Reference) -> Robot {
    Robot::from_urdf_file(r.urdf_path())
        .unwrap()
        .with_floating_base()
}

/// Known per joint in `info` order (the root first) from the reference's known-q̈ entries.
fn known_of(robot: &Robot, acc_known_idx: &[usize], root: Known) -> Vec<Known> {
    let mut known = vec![Known::Tau; robot.dof() + 1];
    known[0] = root;
    for &k in acc_known_idx {
        assert!(k >= 6, "the reference root is force-known");
        known[k - 5] = Known::Qdd;
    }
    known
}

fn check(name: &str) {
    let r = Reference::load(name);
    let robot = robot(&r);
    let layout: Vec<String> = robot.joint_layout().into_iter().map(|s| s.name).collect();
    assert_eq!(layout, r.joint_names);
    let (n, nv) = (robot.dof(), robot.nv());
    let gravity = Vec3::from(r.gravity);
    let zeros = vec![0.0; nv];
    let inverse = DynamicsGraph::new(&robot, &vec![Known::Qdd; n + 1]).unwrap();
    let forward = DynamicsGraph::new(&robot, &vec![Known::Tau; n + 1]).unwrap();
    let mut root_accel = vec![Known::Tau; n + 1];
    root_accel[0] = Known::Qdd;
    let root_accel = DynamicsGraph::new(&robot, &root_accel).unwrap();
    let hy = &r.cases[0].hybrid;
    let hybrid = DynamicsGraph::new(&robot, &known_of(&robot, &hy.acc_known_idx, Known::Tau));
    let hybrid = hybrid.unwrap();
    for ordering in Ordering::all() {
        let o = ordering.name();
        let mut worst = [0.0f64; 4];
        let plans = [&inverse, &forward, &hybrid, &root_accel].map(|g| g.plan(&ordering).unwrap());
        if ["rnea", "crba", "aba"].contains(&o) {
            for (p, what) in plans
                .iter()
                .zip(["inverse", "forward", "hybrid", "root-accel"])
            {
                assert!(p.plan().is_compiled(), "{name} {o} {what}: compiled");
            }
        }
        let mut ws: Vec<_> = plans.iter().map(|p| p.new_workspace()).collect();
        let mut out = plans[0].new_output();
        for case in &r.cases {
            let solve = |k: usize, qdd: &[f64], tau: &[f64], ws: &mut [_], out: &mut _| {
                let mut input = Input::new(&case.q, &case.v, qdd, tau);
                input.gravity = gravity;
                plans[k].solve_into(&mut ws[k], &input, out).unwrap();
            };
            solve(0, &case.a, &zeros, &mut ws, &mut out);
            let what = format!("{name} {o} inverse tau");
            worst[0] = worst[0].max(assert_close(&what, &out.tau, &case.tau_rnea));
            assert_eq!(out.qdd, case.a, "the known q̈ passes through");
            solve(1, &zeros, &case.tau, &mut ws, &mut out);
            let what = format!("{name} {o} forward qdd");
            worst[1] = worst[1].max(assert_close(&what, &out.qdd, &case.a_aba));
            let hy = &case.hybrid;
            solve(2, &hy.a_full, &hy.tau_full, &mut ws, &mut out);
            let what = format!("{name} {o} hybrid");
            worst[2] = worst[2].max(assert_close(&format!("{what} qdd"), &out.qdd, &hy.a_full));
            worst[2] = worst[2].max(assert_close(&format!("{what} tau"), &out.tau, &hy.tau_full));
            // The root q̈-known (ABA's answer), the joints τ-known: τ_root is what was applied.
            solve(3, &case.a_aba, &case.tau, &mut ws, &mut out);
            let what = format!("{name} {o} root q̈-known");
            worst[3] = worst[3].max(assert_close(&format!("{what} qdd"), &out.qdd, &case.a_aba));
            worst[3] = worst[3].max(assert_close(&format!("{what} tau"), &out.tau, &case.tau));
        }
        eprintln!(
            "{name} {o}: max error inverse {:.1e} forward {:.1e} hybrid {:.1e} root-accel {:.1e}",
            worst[0], worst[1], worst[2], worst[3]
        );
    }
}

#[test]
fn solo12_ff_every_ordering() {
    check("solo12_ff");
}

#[test]
fn g1_ff_every_ordering() {
    check("g1_ff");
}

/// forward(inverse(q̈)) = q̈ under every ordering, with external wrenches on a leg and on the
/// base (the base's last, as `Robot::external_wrench_on_body` lays them out), and a
/// non-trivial wrench on the base (τ_root ≠ 0).
#[test]
fn forward_of_inverse() {
    let r = Reference::load("solo12_ff");
    let robot = robot(&r);
    let n = robot.dof();
    let mut ext = vec![Wrench::zeros(); n + 1];
    ext[2] = Wrench::new(0.1, -0.2, 0.3, 1.0, 2.0, -3.0);
    ext[n] = Wrench::new(-0.4, 0.5, 0.1, 3.0, -1.0, 2.0);
    let inverse = DynamicsGraph::new(&robot, &vec![Known::Qdd; n + 1]).unwrap();
    let forward = DynamicsGraph::new(&robot, &vec![Known::Tau; n + 1]).unwrap();
    let mut worst = 0.0f64;
    for ordering in Ordering::all() {
        let (inv, fwd) = (
            inverse.plan(&ordering).unwrap(),
            forward.plan(&ordering).unwrap(),
        );
        for case in &r.cases {
            let zeros = vec![0.0; robot.nv()];
            let mut input = Input::new(&case.q, &case.v, &case.a, &zeros);
            input.ext = Some(&ext);
            let tau = inv.solve(&input).unwrap().tau;
            assert!(tau[..6].iter().any(|t| t.abs() > 1e-3), "τ_root ≠ 0");
            let mut input = Input::new(&case.q, &case.v, &zeros, &tau);
            input.ext = Some(&ext);
            let qdd = fwd.solve(&input).unwrap().qdd;
            let scale = case.a.iter().fold(1.0f64, |m, x| m.max(x.abs()));
            for (x, y) in qdd.iter().zip(&case.a) {
                worst = worst.max((x - y).abs() / scale);
            }
        }
    }
    eprintln!("forward(inverse) max relative error {worst:.1e}");
    assert!(worst < 1e-10, "forward(inverse): {worst:e}");
}

/// Bad inputs: a quaternion that is not unit, wrong lengths, a non-finite root entry, a base
/// acceleration with a floating base, and loops with a floating base.
#[test]
fn errors() {
    let r = Reference::load("solo12_ff");
    let robot = robot(&r);
    let n = robot.dof();
    let c = &r.cases[0];
    let plan = DynamicsGraph::new(&robot, &vec![Known::Qdd; n + 1])
        .unwrap()
        .plan(&Ordering::Rnea)
        .unwrap();
    let zeros = vec![0.0; robot.nv()];
    let msg = |input: &Input| plan.solve(input).unwrap_err().to_string();
    let mut q = c.q.clone();
    q[6] *= 1.001;
    let e = msg(&Input::new(&q, &c.v, &c.a, &zeros));
    assert!(e.contains("not a unit quaternion"), "{e}");
    let e = msg(&Input::new(&c.q[1..], &c.v, &c.a, &zeros));
    assert!(e.contains("q has 18 entries, expected 19"), "{e}");
    let e = msg(&Input::new(&c.q, &c.v[1..], &c.a, &zeros));
    assert!(e.contains("qd") && e.contains("17"), "{e}");
    let mut v = c.v.clone();
    v[4] = f64::NAN;
    let e = msg(&Input::new(&c.q, &v, &c.a, &zeros));
    assert!(e.contains("qd[4] (root_joint)"), "{e}");
    let mut a = c.a.clone();
    a[2] = f64::INFINITY;
    let e = msg(&Input::new(&c.q, &c.v, &a, &zeros));
    assert!(e.contains("qdd[2] (root_joint)"), "{e}");
    let mut input = Input::new(&c.q, &c.v, &c.a, &zeros);
    input.base_accel[3] = 1.0;
    assert!(msg(&input).contains("floating base"));
    let ext = vec![Wrench::zeros(); n];
    input.base_accel[3] = 0.0;
    input.ext = Some(&ext);
    let e = msg(&input);
    assert!(e.contains("external wrenches") && e.contains("13"), "{e}");
    // The known vector has the root's entry first.
    let e = DynamicsGraph::new(&robot, &vec![Known::Qdd; n]).unwrap_err();
    assert!(matches!(e, DynamicsError::Length { .. }), "{e}");
    // Both the root's q̈ and τ given, without contacts: refused as under-actuated.
    let problem =
        LoopProblem::inverse(&vec![true; n]).with_root(fgdyn_dynamics::TreeJoint::Passive);
    let e = DynamicsGraph::from_robot(&robot, problem).unwrap_err();
    assert!(matches!(e, DynamicsError::UnderActuated { .. }), "{e}");
}

/// The variables of the base are named `Vdot[0]`, `F[0]` and resolve by the base link's and the
/// root joint's names too.
#[test]
fn base_variables() {
    let r = Reference::load("solo12_ff");
    let robot = robot(&r);
    let n = robot.dof();
    let fwd = DynamicsGraph::new(&robot, &vec![Known::Tau; n + 1]).unwrap();
    let v0 = fwd.resolve_var("Vdot[0]").unwrap();
    assert_eq!(fwd.resolve_var("Vdot[base_link]").unwrap(), v0);
    assert!(fwd.describe_var("Vdot[0]").contains("floating base"));
    let e = fwd.resolve_var("F[root_joint]").unwrap_err().to_string();
    assert!(e.contains("known"), "{e}");
    let inv = DynamicsGraph::new(&robot, &vec![Known::Qdd; n + 1]).unwrap();
    assert!(inv.resolve_var("F[0]").is_ok());
    assert!(inv.resolve_var("Vdot[0]").is_err());
    assert_eq!(inv.problem_name(), "inverse dynamics");
    assert_eq!(fwd.problem_name(), "forward dynamics");
}
