//! GTDynamics' closed-loop tests of the paper era, re-encoded (values from the tests, which
//! derive them from GTDynamics' own linear factor graphs and, for the four-bar, from virtual
//! work), plus identities with actuators on loop-closing joints.
//!
//! * borglab/GTDynamics `cpp/tests/testLinearClosedLoop.cpp` (Mandy Xie): the five-bar it
//!   builds in code (`example::urdf_5r`), here `models/fivebar_gtdynamics.sdf`; joints j1 and
//!   the loop-closing j5 actuated, j2–j4 passive; inverse dynamics with gravity along −y (and
//!   joint velocities) and along +x, then forward dynamics with those torques.
//! * borglab/GTDynamics `cpp/tests/testSimpleLoopDynamics.cpp` (Yetong Zhang) and
//!   `testLinearSimpleLoop.cpp`: the four-bar in code, a 2 m square of rods (1 kg, centre of
//!   mass at the middle); our `four_bar_linkage_pure.sdf` from the same repository is the same
//!   square with I_xx = 1 about each centre of mass, so the values are derived here by
//!   virtual work in the same way (see the test's comment).
#![allow(non_snake_case)]

mod common;
use common::closure_accel_residual;

use fgdyn_dynamics::{
    DynamicsGraph, Input, LoopProblem, OrderingMethod, Output, PlaneMode, TreeJoint,
};
use fgdyn_model::Robot;
use fgdyn_spatial::Vec3;
use fgdyn_testdata::reference_dir;

use common::METHODS;

fn diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn fivebar() -> Robot {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/fivebar_gtdynamics.sdf"
    );
    let robot = Robot::from_file(path).unwrap();
    assert_eq!(robot.joint_names(), ["j1", "j2", "j3", "j4"]);
    assert_eq!(robot.loop_joints.len(), 1);
    assert_eq!(robot.loop_joints[0].name, "j5");
    robot
}

/// Tree joints then loop joints.
fn all(out: &Output, what: &str) -> Vec<f64> {
    let (t, l) = match what {
        "qdd" => (&out.qdd, &out.loop_qdd),
        _ => (&out.tau, &out.loop_tau),
    };
    t.iter().chain(l).copied().collect()
}

/// j1 and j5 actuated, j2–j4 passive: q̈ given on every joint (loop joint j5 included), τ of
/// j1 and j5 solved.
fn inverse_j1_j5() -> LoopProblem {
    use TreeJoint::*;
    LoopProblem {
        joints: vec![Actuated, Passive, Passive, Passive],
        loops: vec![Actuated],
        root: TreeJoint::Free,
    }
}

/// `testLinearClosedLoop.cpp`, `ID_factor_graph.gravity_y` / `gravity_x` and the matching
/// `FD_factor_graph` tests: q = 0, the test's q̇ (the second assignment,
/// [0.15, −0.15, 0.15, 0, −0.15], consistent with the closure) for gravity −y and q̇ = 0 for
/// gravity +x, q̈ = 0; expected τ = [−15.3492717, 0, 0, 0, −19.9866815] and
/// [32.2696392, 0, 0, 0, −2.67740979] (the test's tolerance 1e-5); forward dynamics with those
/// torques gives q̈ = 0 back.
#[test]
fn gtdynamics_fivebar_j1_j5_actuated() {
    let robot = fivebar();
    let inv = DynamicsGraph::from_robot(&robot, inverse_j1_j5()).unwrap();
    assert_eq!(inv.mobility(), 2);
    assert!(!inv.is_min_norm());
    let n = inv.loop_plane(0).unwrap();
    assert!(n.cross(&Vec3::z()).norm() < 1e-12, "{n}");
    let fwd = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
    let q = [0.0; 4];
    let cases: [(Vec3, [f64; 4], [f64; 5]); 2] = [
        (
            Vec3::new(0.0, -9.8, 0.0),
            [0.15, -0.15, 0.15, 0.0],
            [-15.3492717, 0.0, 0.0, 0.0, -19.9866815],
        ),
        (
            Vec3::new(9.8, 0.0, 0.0),
            [0.0; 4],
            [32.2696392, 0.0, 0.0, 0.0, -2.67740979],
        ),
    ];
    let (mut e_gtd, mut e_back, mut e_close) = (0.0f64, 0.0f64, 0.0f64);
    for (gravity, qd, expected) in cases {
        for m in METHODS {
            let mut input = Input::new(&q, &qd, &[0.0; 5], &[0.0; 5]);
            input.gravity = gravity;
            let out = inv.plan(&m).unwrap().solve(&input).unwrap();
            // j5's θ̇ follows from the tree: the test's −0.15.
            assert!((out.loop_qd[0] - (-qd.iter().sum::<f64>())).abs() < 1e-12);
            let tau = all(&out, "tau");
            e_gtd = e_gtd.max(diff(&tau, &expected));
            // Forward with the test's own (rounded) torques: q̈ = 0 to the test's tolerance;
            // with ours exactly.
            for (t, tol) in [(expected.to_vec(), 1e-5), (tau.clone(), 1e-9)] {
                let mut input = Input::new(&q, &qd, &[0.0; 5], &t);
                input.gravity = gravity;
                let back = fwd.plan(&m).unwrap().solve(&input).unwrap();
                let e = diff(&all(&back, "qdd"), &[0.0; 5]);
                assert!(e < tol, "{}: forward q̈ {e:e}", m.name());
                if tol < 1e-6 {
                    e_back = e_back.max(e);
                }
                e_close = e_close.max(closure_accel_residual(&fwd, &q, &back));
            }
        }
    }
    eprintln!(
        "GTDynamics five-bar: τ vs the test {e_gtd:.1e}, forward(inverse) {e_back:.1e}, \
         closure {e_close:.1e}"
    );
    assert!(e_gtd < 1e-5, "{e_gtd}");
    assert!(e_close < 1e-10, "{e_close}");
}

/// Identities with the loop joint actuated at a general state (q from the closure, nonzero
/// q̇): forward(τ) with τ on j1 and j5 → q̈; inverse(q̈) with j1, j5 actuated → τ back; the
/// closure accelerations hold; every ordering agrees; the spatial (6-row) closure with the
/// planar wrench factor dropped is rank deficient (planar loop), so planar vs spatial is
/// checked on the 3-D formulation with an explicit normal (same rows) — see also
/// `loops_spatial.rs`.
#[test]
fn fivebar_loop_joint_actuated_identities() {
    let robot = fivebar();
    let fwd = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
    let inv = DynamicsGraph::from_robot(&robot, inverse_j1_j5()).unwrap();
    // Driving: τ of j5 solved, its θ̈ from the tree's q̈ (what `inverse_from_limits` gives).
    let drv = DynamicsGraph::from_robot(&robot, LoopProblem::inverse_from_limits(&robot)).unwrap();
    assert_eq!(drv.loop_mode(0), TreeJoint::Driving);
    assert!(!drv.is_min_norm());
    // A consistent state: j1 and j2 given, j3 and j4 from the closure.
    let (q, qd) = fwd
        .assemble(
            &[Some(0.3), Some(-0.2), None, None],
            &[Some(0.7), Some(-0.4), None, None],
        )
        .unwrap();
    let tau = [2.5, 0.0, 0.0, 0.0, -1.75];
    let (mut worst, mut close, mut orderings) = (0.0f64, 0.0f64, 0.0f64);
    let mut first: Option<Vec<f64>> = None;
    for m in METHODS {
        let a = fwd
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&q, &qd, &[0.0; 5], &tau))
            .unwrap();
        close = close.max(closure_accel_residual(&fwd, &q, &a));
        let qdd = all(&a, "qdd");
        match &first {
            None => first = Some(qdd.clone()),
            Some(f) => orderings = orderings.max(diff(f, &qdd)),
        }
        let back = inv
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&q, &qd, &qdd, &[0.0; 5]))
            .unwrap();
        worst = worst.max(diff(&all(&back, "tau"), &tau));
        close = close.max(closure_accel_residual(&inv, &q, &back));
        // The tree's q̈ alone (n entries): j5 driving.
        let back = drv
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&q, &qd, &qdd[..4], &[0.0; 4]))
            .unwrap();
        worst = worst.max(diff(&all(&back, "tau"), &tau));
        worst = worst.max((back.loop_qdd[0] - qdd[4]).abs());
        // Hybrid: q̈ of j1 given, τ of j5 given, the rest passive/free.
        let hyb = DynamicsGraph::from_robot(
            &robot,
            LoopProblem {
                joints: vec![
                    TreeJoint::Actuated,
                    TreeJoint::Free,
                    TreeJoint::Free,
                    TreeJoint::Free,
                ],
                loops: vec![TreeJoint::Free],
                root: TreeJoint::Free,
            },
        )
        .unwrap();
        let mut given_qdd = [0.0; 5];
        given_qdd[0] = qdd[0];
        let h = hyb
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&q, &qd, &given_qdd, &tau))
            .unwrap();
        worst = worst.max(diff(&all(&h, "qdd"), &qdd));
        worst = worst.max(diff(&all(&h, "tau"), &tau));
    }
    // Planar (auto) against an explicit normal and against the spatial 6-row closure on a
    // copy of the five-bar lifted out of its plane is in loops_spatial.rs; here: the explicit
    // normal gives the same answer as detection.
    let specs: Vec<_> = (robot.loop_joints.iter())
        .map(|l| {
            fgdyn_dynamics::LoopSpec::from_loop_joint(l).with_plane(PlaneMode::Normal(Vec3::z()))
        })
        .collect();
    let normal = DynamicsGraph::with_loops(&robot, &specs, LoopProblem::forward(&robot))
        .unwrap()
        .plan(&OrderingMethod::Colamd)
        .unwrap()
        .solve(&Input::new(&q, &qd, &[0.0; 5], &tau))
        .unwrap();
    orderings = orderings.max(diff(first.as_ref().unwrap(), &all(&normal, "qdd")));
    eprintln!(
        "five-bar, j5 actuated: inverse(forward(τ)) {worst:.1e}, closure {close:.1e}, orderings \
         {orderings:.1e}"
    );
    assert!(worst < 1e-9, "{worst}");
    assert!(close < 1e-10, "{close}");
    assert!(orderings < 1e-9, "{orderings}");
}

/// Under-actuation names the loop: inverse dynamics with q̈ on every joint and only j1
/// actuated (mobility 2).
#[test]
fn fivebar_under_actuated_names_the_loop() {
    let robot = fivebar();
    let e = DynamicsGraph::from_robot(&robot, LoopProblem::inverse_named(&robot, &["j1"]).unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("under-actuated") && e.contains("\"j5\""), "{e}");
    // Actuating j5 by name (a loop-closing joint) is enough.
    let g = DynamicsGraph::from_robot(
        &robot,
        LoopProblem::inverse_named(&robot, &["j1", "j5"]).unwrap(),
    )
    .unwrap();
    assert_eq!(g.loop_mode(0), TreeJoint::Actuated);
    // A q̈ vector that stops after the tree joints reads j5's θ̈ as 0; a wrong length is an
    // error naming the expected length (tree + loop joints).
    let plan = g.plan(&OrderingMethod::Colamd).unwrap();
    let z = [0.0; 4];
    let e = plan
        .solve(&Input::new(&z, &z, &[0.0; 3], &[0.0; 5]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("qdd") && e.contains('5'), "{e}");
}

/// `four_bar_linkage_pure.sdf` (GTDynamics) with torques on the loop-closing joint j4, in the
/// manner of GTDynamics' `ForwardDynamics.torque1` / `InverseDynamics.torque1` (a torque on one
/// joint, values by virtual work; their code four-bar has I = 1/3, so the numbers differ).
///
/// The parallelogram of `graph/loops.rs`' `gtdynamics_four_bar_static_and_release`: cranks l2 and l4
/// turn by φ = q1, the coupler l3 translates; the effective inertia about φ is
/// M = 2 (1 + 1²) + 1 · 2² = 8. All four axes are +x, so the relative angles around the loop
/// sum to zero: q1 + q2 + q3 + θ4 = φ − φ + φ + θ4 = 0, θ4 = −φ. A torque τ4 on j4 does the
/// work τ4 θ̇4 = −τ4 φ̇: with gravity off and τ = (0, 0, 0, τ4), φ̈ = −τ4 / 8. Inverse dynamics
/// with j4 alone actuated gives τ4 back. Under the file's gravity (−z), V = g (3 − 4 sin φ),
/// ∂V/∂φ = −4 g at φ = 0; at rest the actuator's virtual work balances the potential's,
/// τ4 δθ4 = δV, so the holding torque on j4 alone is τ4 = (∂V/∂φ)/(∂θ4/∂φ) = +4 g (j1 alone:
/// τ1 = ∂V/∂φ = −4 g, as in `graph/loops.rs`).
#[test]
fn gtdynamics_four_bar_loop_joint_actuated() {
    let path = reference_dir().join("models/gtdynamics/four_bar_linkage_pure.sdf");
    let robot = Robot::from_file(path).unwrap();
    assert_eq!(robot.loop_joints[0].name, "j4");
    let z = [0.0; 3];
    let fwd = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
    let inv = DynamicsGraph::from_robot(
        &robot,
        LoopProblem::inverse(&[false; 3]).with_loops(vec![TreeJoint::Actuated]),
    )
    .unwrap();
    let g = 9.81;
    let mut worst = 0.0f64;
    for m in METHODS {
        // No gravity, τ4 = 10.
        let mut input = Input::new(&z, &z, &[0.0; 4], &[0.0, 0.0, 0.0, 10.0]);
        input.gravity = Vec3::zeros();
        let out = fwd.plan(&m).unwrap().solve(&input).unwrap();
        let phi = -10.0 / 8.0;
        worst = worst.max(diff(&all(&out, "qdd"), &[phi, -phi, phi, -phi]));
        worst = worst.max(closure_accel_residual(&fwd, &z, &out));
        // Inverse: q̈ of every joint given, only j4 actuated.
        let qdd = all(&out, "qdd");
        let mut input = Input::new(&z, &z, &qdd, &[0.0; 4]);
        input.gravity = Vec3::zeros();
        let back = inv.plan(&m).unwrap().solve(&input).unwrap();
        worst = worst.max(diff(&all(&back, "tau"), &[0.0, 0.0, 0.0, 10.0]));
        // Gravity (the file's −z): holding torque on j4 alone.
        let back = inv
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&z, &z, &[0.0; 4], &[0.0; 4]))
            .unwrap();
        worst = worst.max(diff(&all(&back, "tau"), &[0.0, 0.0, 0.0, 4.0 * g]));
        let still = fwd
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&z, &z, &[0.0; 4], &[0.0, 0.0, 0.0, 4.0 * g]))
            .unwrap();
        worst = worst.max(diff(&all(&still, "qdd"), &[0.0; 4]));
    }
    eprintln!("four-bar, loop joint j4 actuated: {worst:.1e}");
    assert!(worst < 1e-9, "{worst}");
}
