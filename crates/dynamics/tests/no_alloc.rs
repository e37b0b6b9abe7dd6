//! 10⁴ solves with one plan allocate nothing after the first (block filling included), for
//! trees and for closed loops; nor do single-thread batches with a reused batch workspace. One test function: the allocation counter is global.

use fgdyn_dynamics::{DynamicsGraph, Input, Known, LoopProblem, Ordering, OrderingMethod, Output};
use fgdyn_model::Robot;
use fgdyn_testdata::{assert_counting, thread_allocations, CountingAllocator};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn ten_thousand_solves_allocate_nothing() {
    assert_counting();
    floating_base_solves_allocate_nothing();
    let robot =
        Robot::from_urdf_file(fgdyn_testdata::reference_dir().join("models/puma560_std.urdf"))
            .unwrap();
    let n = robot.dof();
    for (known, ordering) in [
        (Known::Qdd, Ordering::Rnea),
        (Known::Tau, Ordering::Aba),
        (Known::Tau, Ordering::Crba),
        (
            Known::Tau,
            Ordering::Generic(fgdyn_dynamics::OrderingMethod::Colamd),
        ),
    ] {
        let plan = DynamicsGraph::new(&robot, &vec![known; n])
            .unwrap()
            .plan(&ordering)
            .unwrap();
        let mut ws = plan.new_workspace();
        let mut out = Output::new(n);
        let mut q = vec![0.1; n];
        let qd = vec![0.2; n];
        let qdd = vec![0.3; n];
        let tau = vec![0.4; n];
        plan.solve_into(&mut ws, &Input::new(&q, &qd, &qdd, &tau), &mut out)
            .unwrap();
        let before = thread_allocations();
        for k in 0..10_000 {
            q[k % n] += 1e-4;
            plan.solve_into(&mut ws, &Input::new(&q, &qd, &qdd, &tau), &mut out)
                .unwrap();
        }
        let after = thread_allocations();
        assert_eq!(
            after - before,
            0,
            "{}: allocations during solves",
            ordering.name()
        );
        assert!(out.qdd.iter().chain(&out.tau).all(|x| x.is_finite()));
        // Batches on the calling thread with a reused batch workspace (lanes where compiled).
        let states: Vec<Vec<f64>> = (0..37).map(|k| vec![0.01 * k as f64; n]).collect();
        let inputs: Vec<Input> = states
            .iter()
            .map(|q| Input::new(q, &qd, &qdd, &tau))
            .collect();
        let mut outputs = vec![Output::new(n); inputs.len()];
        let mut bws = plan.new_batch_workspace(1);
        fgdyn_dynamics::solve_batch_into(&plan, &mut bws, &inputs, &mut outputs).unwrap();
        let before = thread_allocations();
        for _ in 0..100 {
            fgdyn_dynamics::solve_batch_into(&plan, &mut bws, &inputs, &mut outputs).unwrap();
        }
        assert_eq!(
            thread_allocations() - before,
            0,
            "{}: allocations during batches",
            ordering.name()
        );
    }
    closed_loops_allocate_nothing();
    loop_joint_actuated_allocates_nothing();
}

/// GTDynamics' five-bar (models/fivebar_gtdynamics.sdf) with the loop-closing joint j5
/// actuated: forward with τ on j1 and j5, inverse with q̈ given on every joint (j5's too) and
/// τ of j1 and j5 solved, and j5 driving (q̈ of the tree only).
fn loop_joint_actuated_allocates_nothing() {
    use fgdyn_dynamics::TreeJoint::*;
    let robot = Robot::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/fivebar_gtdynamics.sdf"
    ))
    .unwrap();
    let inverse = LoopProblem {
        joints: vec![Actuated, Passive, Passive, Passive],
        loops: vec![Actuated],
        root: fgdyn_dynamics::TreeJoint::Free,
    };
    for problem in [
        LoopProblem::forward(&robot),
        inverse,
        LoopProblem::inverse_from_limits(&robot),
    ] {
        let graph = DynamicsGraph::from_robot(&robot, problem).unwrap();
        for method in [OrderingMethod::Colamd, OrderingMethod::Natural] {
            let plan = graph.plan(&method).unwrap();
            let mut ws = plan.new_workspace();
            let mut out = plan.new_output();
            let (q, qd) = ([0.0; 4], [0.15, -0.15, 0.15, 0.0]);
            let (qdd, mut tau) = ([0.0; 5], [-15.0, 0.0, 0.0, 0.0, -20.0]);
            plan.solve_into(&mut ws, &Input::new(&q, &qd, &qdd, &tau), &mut out)
                .unwrap();
            let before = thread_allocations();
            for k in 0..10_000 {
                tau[4] += 1e-4 * (k % 7) as f64;
                plan.solve_into(&mut ws, &Input::new(&q, &qd, &qdd, &tau), &mut out)
                    .unwrap();
            }
            let after = thread_allocations();
            assert_eq!(
                after - before,
                0,
                "five-bar {}: allocations during closed-loop solves",
                method.name()
            );
            assert!(out.loop_tau.iter().chain(&out.tau).all(|x| x.is_finite()));
        }
    }
}

/// The same for the closed-loop graphs of fourbar.sdf: forward, inverse and redundantly
/// actuated inverse dynamics (soft rows), under colamd and natural orderings.
fn closed_loops_allocate_nothing() {
    let robot =
        Robot::from_file(fgdyn_testdata::reference_dir().join("models/fourbar.sdf")).unwrap();
    let redundant = LoopProblem::inverse(&[true, true, true]);
    for problem in [
        LoopProblem::forward(&robot),
        LoopProblem::inverse_named(&robot, &["jA"]).unwrap(),
        redundant,
    ] {
        let graph = DynamicsGraph::from_robot(&robot, problem).unwrap();
        for method in [OrderingMethod::Colamd, OrderingMethod::Natural] {
            let plan = graph.plan(&method).unwrap();
            let mut ws = plan.new_workspace();
            let mut out = plan.new_output();
            let (q, qd) = ([0.0; 3], [0.0; 3]);
            // q = 0 is assembled; q̈ consistent with the closure: the crank alone at rest.
            let mut tau = [0.5, 0.0, 0.0];
            let fwd = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot))
                .unwrap()
                .plan(&method)
                .unwrap()
                .solve(&Input::new(&q, &qd, &[0.0; 3], &tau))
                .unwrap();
            let qdd = fwd.qdd.clone();
            plan.solve_into(&mut ws, &Input::new(&q, &qd, &qdd, &tau), &mut out)
                .unwrap();
            let before = thread_allocations();
            for k in 0..10_000 {
                tau[0] += 1e-4 * (k % 7) as f64;
                plan.solve_into(&mut ws, &Input::new(&q, &qd, &qdd, &tau), &mut out)
                    .unwrap();
            }
            let after = thread_allocations();
            assert_eq!(
                after - before,
                0,
                "fourbar {}: allocations during closed-loop solves",
                method.name()
            );
            assert!(out.qdd.iter().chain(&out.tau).all(|x| x.is_finite()));
        }
    }
}

/// A floating base (Solo-12, Pinocchio's free-flyer layout) under the named orderings and a
/// generic one: inverse and forward solves allocate nothing after the first.
fn floating_base_solves_allocate_nothing() {
    let robot = Robot::from_urdf_file(fgdyn_testdata::reference_dir().join("models/solo12.urdf"))
        .unwrap()
        .with_floating_base();
    let (n, nv) = (robot.dof(), robot.nv());
    let mut q = vec![0.1; robot.nq()];
    q[3..7].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
    let (qd, qdd, tau) = (vec![0.2; nv], vec![0.3; nv], vec![0.0; nv]);
    for (known, ordering) in [
        (Known::Qdd, Ordering::Rnea),
        (Known::Tau, Ordering::Aba),
        (Known::Tau, Ordering::Generic(OrderingMethod::MinDegree)),
    ] {
        let plan = DynamicsGraph::new(&robot, &vec![known; n + 1])
            .unwrap()
            .plan(&ordering)
            .unwrap();
        let (mut ws, mut out) = (plan.new_workspace(), plan.new_output());
        plan.solve_into(&mut ws, &Input::new(&q, &qd, &qdd, &tau), &mut out)
            .unwrap();
        let before = thread_allocations();
        for k in 0..2_000 {
            q[7 + k % n] += 1e-4;
            plan.solve_into(&mut ws, &Input::new(&q, &qd, &qdd, &tau), &mut out)
                .unwrap();
        }
        assert_eq!(
            thread_allocations() - before,
            0,
            "floating base {}: allocations during solves",
            ordering.name()
        );
    }
}

#[test]
/// Derivatives with rigid contacts (Solo-12 on four point feet, forward dynamics with
/// contacts under `aba` and `md`): `derivatives_into` allocates nothing after the first call.
fn contact_derivatives_allocate_nothing() {
    assert_counting();
    let robot = Robot::from_urdf_file(fgdyn_testdata::reference_dir().join("models/solo12.urdf"))
        .unwrap()
        .with_floating_base();
    let nv = robot.nv();
    let feet: Vec<_> = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]
        .iter()
        .map(|f| {
            robot
                .contact(
                    f,
                    fgdyn_model::ContactKind::Point,
                    fgdyn_model::ContactFrame::World,
                )
                .unwrap()
        })
        .collect();
    let graph = DynamicsGraph::with_contacts(&robot, &feet, LoopProblem::forward(&robot)).unwrap();
    let mut q = vec![0.1; robot.nq()];
    q[3..7].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
    let (qd, qdd, tau) = (vec![0.2; nv], vec![0.0; nv], vec![0.3; nv]);
    for ordering in [Ordering::Aba, Ordering::Generic(OrderingMethod::MinDegree)] {
        let plan = graph.plan(&ordering).unwrap();
        let mut dws = plan.new_derivative_workspace();
        let (mut out, mut d) = (plan.new_output(), fgdyn_dynamics::Derivatives::new(nv));
        let input = Input::new(&q, &qd, &qdd, &tau);
        plan.derivatives_into(&mut dws, &input, &mut out, &mut d)
            .unwrap();
        let before = thread_allocations();
        for _ in 0..200 {
            plan.derivatives_into(&mut dws, &input, &mut out, &mut d)
                .unwrap();
        }
        assert_eq!(
            thread_allocations() - before,
            0,
            "contacts {}: allocations during derivatives",
            ordering.name()
        );
    }
}
