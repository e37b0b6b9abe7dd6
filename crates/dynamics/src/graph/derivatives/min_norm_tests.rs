//! The optimality-system path ([`super::min_norm`]) against central differences of our own
//! solves (step `H`, tolerance `TOL` relative to `max(1, |column|∞)`, as
//! [`super::closure_tests`]), under every ordering that plans, on the four-bar
//! (tests/reference/models/fourbar.sdf, mobility 1, the crank joint 0 independent):
//!
//! * redundant actuation with surplus given accelerations: inverse dynamics with all three
//!   tree joints actuated (q̈ given on all, the minimum-norm τ);
//! * surplus given accelerations alone: the crank's q̈ given and the loop joint passive (θ̈ and
//!   τ = 0 given), the other joints' τ given.
//!
//! The perturbed states are re-closed at position and velocity level by
//! [`DynamicsGraph::assemble`]; the given accelerations at every perturbed state are the
//! consistent ones with the crank's q̈ held (from a hybrid solve: crank q̈ given, the rest τ),
//! which is the convention of the derivatives (the surplus follows the closure). The known
//! columns of the surplus joints must be zero.

use super::closure_tests::{closed, col_err, solved, stacked, H, TOL};
use crate::{Derivatives, DynamicsGraph, Input, LoopProblem, Ordering, TreeJoint};
use fgdyn_model::Robot;
use fgdyn_testdata::reference_dir;

/// The consistent accelerations (tree joints, then the loop joint's θ̈) of the four-bar at
/// `(q, qd)` with the crank's q̈ `a0`.
fn consistent_qdd(hybrid: &crate::DynamicsPlan, q: &[f64], qd: &[f64], a0: f64) -> Vec<f64> {
    let out = hybrid
        .solve(&Input::new(q, qd, &[a0, 0.0, 0.0], &[0.0; 3]))
        .unwrap();
    let mut v = out.qdd.clone();
    v.extend(out.loop_qdd.iter());
    v
}

/// Every column along the crank and every known column against central differences, for the
/// tree joints' choice `joints` and the loop joint's `loop_joint`; `surplus` lists the tree
/// joints whose known columns must be zero. Returns the worst errors (q, q̇, known).
fn check_fourbar(what: &str, joints: &[TreeJoint], loop_joint: TreeJoint, surplus: &[usize]) {
    let robot = Robot::from_file(reference_dir().join("models/fourbar.sdf")).unwrap();
    let n = robot.dof();
    let problem = LoopProblem {
        joints: joints.to_vec(),
        ..LoopProblem::forward(&robot)
    }
    .with_loops(vec![loop_joint]);
    let graph = DynamicsGraph::from_robot(&robot, problem).unwrap();
    let hybrid_graph = DynamicsGraph::from_robot(
        &robot,
        LoopProblem {
            joints: vec![TreeJoint::Actuated, TreeJoint::Free, TreeJoint::Free],
            ..LoopProblem::forward(&robot)
        },
    )
    .unwrap();
    let hybrid = hybrid_graph.plan(&Ordering::Rnea).unwrap();
    // (crank q, crank q̇, crank q̈, the given τ of the joints whose τ is given)
    let states = [
        (0.3, 0.7, 0.4, [0.0, 0.12, -0.2]),
        (-0.5, -1.2, 1.5, [0.0, 0.45, -0.2]),
        (1.0, 2.0, -0.8, [0.0, -0.24, 0.3]),
    ];
    let mut planned = 0;
    for ordering in Ordering::all() {
        let Ok(plan) = graph.plan(&ordering) else {
            continue;
        };
        // Orderings whose elimination cannot solve the problem at all (a named ordering's
        // pivots on a minimum-norm problem) are not the derivatives' concern.
        let (q, qd) = closed(&graph, &[0], Err(&[0.3]), &[0.7]);
        let qdd = consistent_qdd(&hybrid, &q, &qd, 0.4);
        if let Err(e) = plan.solve(&Input::new(&q, &qd, &qdd, &[0.0; 4])) {
            eprintln!("fourbar {what} {}: no solve ({e})", ordering.name());
            continue;
        }
        planned += 1;
        let mut worst = [0.0f64; 3];
        for (q0, qd0, a0, taus) in &states {
            let tau: Vec<f64> = (0..n)
                .map(|j| if joints[j].tau_known() { taus[j] } else { 0.0 })
                .collect();
            let mut tau_all = tau.clone();
            tau_all.push(0.0);
            let (q, qd) = closed(&graph, &[0], Err(&[*q0]), &[*qd0]);
            let qdd = consistent_qdd(&hybrid, &q, &qd, *a0);
            let mut dws = plan.new_derivative_workspace();
            let (mut out, mut d) = (plan.new_output(), Derivatives::new(n));
            plan.derivatives_into(
                &mut dws,
                &Input::new(&q, &qd, &qdd, &tau_all),
                &mut out,
                &mut d,
            )
            .unwrap();
            assert_eq!(d.independent, [0], "{what}: independent coordinates");
            let solve = |q: &[f64], qd: &[f64], a0: f64, tau: &[f64]| {
                let qdd = consistent_qdd(&hybrid, q, qd, a0);
                solved(&plan, &plan.solve(&Input::new(q, qd, &qdd, tau)).unwrap())
            };
            let (qp, qdp) = closed(&graph, &[0], Err(&[q0 + H]), &[*qd0]);
            let (qm, qdm) = closed(&graph, &[0], Err(&[q0 - H]), &[*qd0]);
            worst[0] = worst[0].max(col_err(
                &stacked(&d, 0),
                0,
                &solve(&qp, &qdp, *a0, &tau_all),
                &solve(&qm, &qdm, *a0, &tau_all),
            ));
            let (_, vp) = closed(&graph, &[0], Ok(&q), &[qd0 + H]);
            let (_, vm) = closed(&graph, &[0], Ok(&q), &[qd0 - H]);
            worst[1] = worst[1].max(col_err(
                &stacked(&d, 1),
                0,
                &solve(&q, &vp, *a0, &tau_all),
                &solve(&q, &vm, *a0, &tau_all),
            ));
            for c in 0..n {
                let known = stacked(&d, 2);
                if surplus.contains(&c) {
                    assert_eq!(known.column(c).amax(), 0.0, "{what}: surplus column {c}");
                    continue;
                }
                let (mut tp, mut tm) = (tau_all.clone(), tau_all.clone());
                let (mut ap, mut am) = (*a0, *a0);
                if c == 0 && joints[0].qdd_known() {
                    (ap, am) = (a0 + H, a0 - H);
                } else {
                    tp[c] += H;
                    tm[c] -= H;
                }
                worst[2] = worst[2].max(col_err(
                    &known,
                    c,
                    &solve(&q, &qd, ap, &tp),
                    &solve(&q, &qd, am, &tm),
                ));
            }
        }
        eprintln!(
            "fourbar {what} {}: q {:.1e} qd {:.1e} known {:.1e}",
            ordering.name(),
            worst[0],
            worst[1],
            worst[2]
        );
        assert!(
            worst.iter().all(|&e| e < TOL),
            "fourbar {what} {}: {worst:?}",
            ordering.name()
        );
    }
    assert!(planned >= 4, "{what}: {planned} orderings plan");
}

#[test]
fn fourbar_redundant_inverse_every_ordering() {
    use TreeJoint::{Actuated, Free};
    check_fourbar("inverse, 3 actuators", &[Actuated; 3], Free, &[1, 2]);
}

#[test]
fn fourbar_surplus_loop_acceleration_every_ordering() {
    use TreeJoint::{Actuated, Free, Passive};
    check_fourbar("loop joint θ̈ given", &[Actuated, Free, Free], Passive, &[]);
}

/// With surplus given accelerations, an independent coordinate without a given q̈ has no
/// convention (its q̈ would be both an input and follow the closure): an error naming the way
/// out. The four-bar with the crank's q̈ and the loop joint's θ̈ given, the rocker (joint 2,
/// τ given) chosen independent.
#[test]
fn surplus_needs_the_independent_accelerations_given() {
    use TreeJoint::{Actuated, Free, Passive};
    let robot = Robot::from_file(reference_dir().join("models/fourbar.sdf")).unwrap();
    let problem = LoopProblem {
        joints: vec![Actuated, Free, Free],
        ..LoopProblem::forward(&robot)
    }
    .with_loops(vec![Passive]);
    let graph = DynamicsGraph::from_robot(&robot, problem.clone()).unwrap();
    let hybrid = DynamicsGraph::from_robot(&robot, problem.with_loops(vec![Free])).unwrap();
    let plan = graph.plan(&Ordering::Rnea).unwrap();
    let (q, qd) = closed(&graph, &[0], Err(&[0.3]), &[0.7]);
    let qdd = consistent_qdd(&hybrid.plan(&Ordering::Rnea).unwrap(), &q, &qd, 0.4);
    let input = Input::new(&q, &qd, &qdd, &[0.0; 4]);
    let mut dws = plan.new_derivative_workspace();
    let (mut out, mut d) = (plan.new_output(), Derivatives::new(3));
    dws.set_independent(Some(vec![2]));
    let e = plan
        .derivatives_into(&mut dws, &input, &mut out, &mut d)
        .unwrap_err();
    assert!(e.to_string().contains("needs its q̈ given"), "{e}");
    dws.set_independent(None);
    plan.derivatives_into(&mut dws, &input, &mut out, &mut d)
        .unwrap();
    assert_eq!(d.independent, [0]);
}
