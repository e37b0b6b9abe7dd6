//! The optimality-system path ([`super::min_norm`]) against central differences of our own
//! solves (step `H`, tolerance `TOL` relative to `max(1, |column|∞)`, as
//! [`super::closure_tests`]), under every ordering that plans, on the four-bar
//! four-bars (tests/reference/models/fourbar.sdf and gtdynamics/four_bar_linkage_pure.sdf,
//! mobility 1, the crank joint 0 independent) and five-bars (models/fivebar.sdf and
//! fivebar_gtdynamics.sdf, mobility 2, joints 0 and 1 independent), GTDynamics' jumping robot
//! (mobility 3, joints 0–2 independent; its forward and hybrid dynamics, through the replay,
//! too):
//!
//! * redundant actuation with surplus given accelerations: inverse dynamics with every tree
//!   joint actuated (q̈ given on all, the minimum-norm τ), and on the GTDynamics five-bar the
//!   loop joint's θ̈ given too;
//! * surplus given accelerations alone: the four-bar's crank q̈ given and the loop joint
//!   passive (θ̈ and τ = 0 given), the other joints' τ given.
//!
//! The perturbed states are re-closed at position and velocity level by
//! [`DynamicsGraph::assemble`]; the given accelerations at every perturbed state are the
//! consistent ones with the crank's q̈ held (from a hybrid solve: crank q̈ given, the rest τ),
//! which is the convention of the derivatives (the surplus follows the closure). The known
//! columns of the surplus joints must be zero.
//!
//! Measured: q columns ≤ 2.5e-7 (five-bar; the O(H²) truncation; the jumping robot's hybrid
//! dynamics 1.3e-6), q̇ and known ≤ 3.3e-10.
//! Without the `(∂A)ᵀ λ` term of (M4) the four-bar's redundant q column is off by 0.22.

use super::closure_tests::{closed, col_err, solved, stacked, H, TOL};
use crate::{Derivatives, DynamicsGraph, Input, LoopProblem, Ordering, TreeJoint};
use fgdyn_model::Robot;
use fgdyn_testdata::reference_dir;

/// The consistent accelerations (tree joints, then the loop joints' θ̈) at `(q, qd)` with the
/// independent coordinates' q̈ `a_ind` (`hybrid`: q̈ given there, τ = 0 elsewhere).
fn consistent_qdd(
    hybrid: &crate::DynamicsPlan,
    ind: &[usize],
    q: &[f64],
    qd: &[f64],
    a_ind: &[f64],
) -> Vec<f64> {
    let n = q.len();
    let mut a = vec![0.0; n];
    for (k, &j) in ind.iter().enumerate() {
        a[j] = a_ind[k];
    }
    let out = hybrid.solve(&Input::new(q, qd, &a, &vec![0.0; n])).unwrap();
    let mut v = out.qdd.clone();
    v.extend(out.loop_qdd.iter());
    v
}

/// The hybrid problem of `robot` with the q̈ of `ind` given, every other joint's τ.
fn hybrid_problem(robot: &Robot, ind: &[usize]) -> LoopProblem {
    let joints = (0..robot.dof())
        .map(|j| match ind.contains(&j) {
            true => TreeJoint::Actuated,
            false => TreeJoint::Free,
        })
        .collect();
    LoopProblem {
        joints,
        ..LoopProblem::forward(robot)
    }
}

/// One state: the independent coordinates' q, q̇, q̈, and τ per tree joint (read where given).
type State = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// Every column along the independent coordinates `ind` and every known column of `graph`'s
/// problem against central differences (`hybrid`: [`hybrid_problem`] on the same loops);
/// `surplus` lists the tree joints whose known columns must be zero.
fn check_model(
    what: &str,
    graph: &DynamicsGraph,
    hybrid: &DynamicsGraph,
    (ind, surplus): (&[usize], &[usize]),
    states: &[State],
) {
    let n = graph.robot().dof();
    let nl = graph.num_loops();
    let joints = graph.problem.joints.clone();
    let hybrid = hybrid.plan(&Ordering::Rnea).unwrap();
    let mut planned = 0;
    for ordering in Ordering::all() {
        let Ok(plan) = graph.plan(&ordering) else {
            continue;
        };
        // Orderings whose elimination cannot solve the problem at all are not the
        // derivatives' concern.
        let (q_ind, qd_ind, a_ind, _) = &states[0];
        let (q, qd) = closed(graph, ind, Err(q_ind), qd_ind);
        let qdd = consistent_qdd(&hybrid, ind, &q, &qd, a_ind);
        if let Err(e) = plan.solve(&Input::new(&q, &qd, &qdd, &vec![0.0; n + nl])) {
            eprintln!("{what} {}: no solve ({e})", ordering.name());
            continue;
        }
        planned += 1;
        let mut worst = [0.0f64; 3];
        for (q_ind, qd_ind, a_ind, taus) in states {
            let mut tau: Vec<f64> = (0..n)
                .map(|j| if joints[j].tau_known() { taus[j] } else { 0.0 })
                .collect();
            tau.resize(n + nl, 0.0);
            let (q, qd) = closed(graph, ind, Err(q_ind), qd_ind);
            let qdd = consistent_qdd(&hybrid, ind, &q, &qd, a_ind);
            let mut dws = plan.new_derivative_workspace();
            let (mut out, mut d) = (plan.new_output(), Derivatives::new(n));
            plan.derivatives_into(&mut dws, &Input::new(&q, &qd, &qdd, &tau), &mut out, &mut d)
                .unwrap();
            assert_eq!(d.independent, ind, "{what}: independent coordinates");
            let solve = |q: &[f64], qd: &[f64], a_ind: &[f64], tau: &[f64]| {
                let qdd = consistent_qdd(&hybrid, ind, q, qd, a_ind);
                solved(&plan, &plan.solve(&Input::new(q, qd, &qdd, tau)).unwrap())
            };
            let shifted = |v: &[f64], k: usize, s: f64| {
                let mut v = v.to_vec();
                v[k] += s;
                v
            };
            for (k, &c) in ind.iter().enumerate() {
                let (qp, qdp) = closed(graph, ind, Err(&shifted(q_ind, k, H)), qd_ind);
                let (qm, qdm) = closed(graph, ind, Err(&shifted(q_ind, k, -H)), qd_ind);
                worst[0] = worst[0].max(col_err(
                    &stacked(&d, 0),
                    c,
                    &solve(&qp, &qdp, a_ind, &tau),
                    &solve(&qm, &qdm, a_ind, &tau),
                ));
                let (_, vp) = closed(graph, ind, Ok(&q), &shifted(qd_ind, k, H));
                let (_, vm) = closed(graph, ind, Ok(&q), &shifted(qd_ind, k, -H));
                worst[1] = worst[1].max(col_err(
                    &stacked(&d, 1),
                    c,
                    &solve(&q, &vp, a_ind, &tau),
                    &solve(&q, &vm, a_ind, &tau),
                ));
            }
            let known = stacked(&d, 2);
            for c in 0..n {
                if surplus.contains(&c) {
                    assert_eq!(known.column(c).amax(), 0.0, "{what}: surplus column {c}");
                    continue;
                }
                let (mut tp, mut tm) = (tau.clone(), tau.clone());
                let (mut ap, mut am) = (a_ind.clone(), a_ind.clone());
                match ind.iter().position(|&i| i == c) {
                    Some(k) if joints[c].qdd_known() => {
                        (ap, am) = (shifted(a_ind, k, H), shifted(a_ind, k, -H));
                    }
                    _ => {
                        assert!(joints[c].tau_known(), "{what}: column {c}");
                        tp[c] += H;
                        tm[c] -= H;
                    }
                }
                worst[2] = worst[2].max(col_err(
                    &known,
                    c,
                    &solve(&q, &qd, &ap, &tp),
                    &solve(&q, &qd, &am, &tm),
                ));
            }
        }
        eprintln!(
            "{what} {}: q {:.1e} qd {:.1e} known {:.1e}",
            ordering.name(),
            worst[0],
            worst[1],
            worst[2]
        );
        assert!(
            worst.iter().all(|&e| e < TOL),
            "{what} {}: {worst:?}",
            ordering.name()
        );
    }
    assert!(planned >= 4, "{what}: {planned} orderings plan");
}

/// The four-bar's three states (crank q, q̇, q̈; τ of the joints whose τ is given).
fn fourbar_states() -> Vec<State> {
    vec![
        (vec![0.3], vec![0.7], vec![0.4], vec![0.0, 0.12, -0.2]),
        (vec![-0.5], vec![-1.2], vec![1.5], vec![0.0, 0.45, -0.2]),
        (vec![1.0], vec![2.0], vec![-0.8], vec![0.0, -0.24, 0.3]),
    ]
}

/// `problem` on the robot's own loops, with its hybrid problem along `ind`.
fn graphs(robot: &Robot, problem: LoopProblem, ind: &[usize]) -> (DynamicsGraph, DynamicsGraph) {
    (
        DynamicsGraph::from_robot(robot, problem).unwrap(),
        DynamicsGraph::from_robot(robot, hybrid_problem(robot, ind)).unwrap(),
    )
}

/// The four-bar's inverse dynamics with all three joints actuated (redundant, 2 surplus), from
/// tests/reference/models/fourbar.sdf, and GTDynamics' four_bar_linkage_pure.sdf.
#[test]
fn fourbar_redundant_inverse_every_ordering() {
    let robot = Robot::from_file(reference_dir().join("models/fourbar.sdf")).unwrap();
    let (g, h) = graphs(&robot, LoopProblem::inverse(&[true; 3]), &[0]);
    check_model(
        "fourbar inverse, 3 actuators",
        &g,
        &h,
        (&[0], &[1, 2]),
        &fourbar_states(),
    );
    let gt = reference_dir().join("models/gtdynamics/four_bar_linkage_pure.sdf");
    let robot = Robot::from_file(gt).unwrap();
    let (g, h) = graphs(&robot, LoopProblem::inverse(&[true; 3]), &[0]);
    check_model(
        "gtdynamics four-bar inverse",
        &g,
        &h,
        (&[0], &[1, 2]),
        &fourbar_states(),
    );
}

/// The five-bars (models/fivebar.sdf and GTDynamics' fivebar_gtdynamics.sdf: planar, mobility
/// 2): inverse dynamics with every tree joint actuated (redundant, 2 surplus), and the second
/// with its loop joint's θ̈ given too (3 surplus).
#[test]
fn fivebar_redundant_inverse_every_ordering() {
    let states: Vec<State> = vec![
        (
            vec![0.05, 0.1],
            vec![0.5, -0.3],
            vec![0.3, -0.1],
            vec![0.0; 4],
        ),
        (
            vec![-0.1, 0.04],
            vec![-0.8, 0.6],
            vec![-0.4, 0.2],
            vec![0.0; 4],
        ),
    ];
    for (name, file) in [
        ("fivebar", "fivebar.sdf"),
        ("fivebar_gtdynamics", "fivebar_gtdynamics.sdf"),
    ] {
        let robot = Robot::from_file(fgdyn_testdata::models_dir().join(file)).unwrap();
        let n = robot.dof();
        let (g, h) = graphs(&robot, LoopProblem::inverse(&vec![true; n]), &[0, 1]);
        check_model(
            &format!("{name} inverse"),
            &g,
            &h,
            (&[0, 1], &[2, 3]),
            &states,
        );
        if name == "fivebar_gtdynamics" {
            let problem =
                LoopProblem::inverse(&vec![true; n]).with_loops(vec![TreeJoint::Actuated]);
            let (g, h) = graphs(&robot, problem, &[0, 1]);
            check_model(
                &format!("{name} inverse, loop θ̈ given"),
                &g,
                &h,
                (&[0, 1], &[2, 3]),
                &states,
            );
        }
    }
}

/// GTDynamics' jumping_robot.sdf (5 tree joints, one loop joint, planar, mobility 3): inverse
/// dynamics with all five actuated (redundant, 2 surplus); j0, j1, j2 independent (at q = 0
/// the legs are straight, a singular configuration: the states are away from it).
#[test]
fn jumping_robot_redundant_inverse_every_ordering() {
    let robot =
        Robot::from_file(reference_dir().join("models/gtdynamics/jumping_robot.sdf")).unwrap();
    let ind = [0, 1, 2];
    let (g, h) = graphs(&robot, LoopProblem::inverse(&[true; 5]), &ind);
    let states: Vec<State> = vec![
        (
            vec![0.2, -0.2, 0.1],
            vec![0.3, -0.2, 0.4],
            vec![0.5, 0.2, -0.3],
            vec![0.0; 5],
        ),
        (
            vec![0.3, -0.35, 0.2],
            vec![-0.5, 0.4, 0.1],
            vec![-0.2, 0.6, 0.1],
            vec![0.0; 5],
        ),
    ];
    let (gf, hf) = graphs(&robot, LoopProblem::forward(&robot), &ind);
    check_model("jumping robot forward", &gf, &hf, (&ind, &[]), &states);
    let (gh, hh) = graphs(&robot, hybrid_problem(&robot, &ind), &ind);
    check_model("jumping robot hybrid", &gh, &hh, (&ind, &[]), &states);
    check_model("jumping robot inverse", &g, &h, (&ind, &[3, 4]), &states);
}

/// Passive tree joints (q̈ and τ = 0 given): the four-bar with only the crank actuated (jB, jD
/// passive and surplus) and the five-bar with only its cranks jA, jE actuated (jB passive and
/// independent, jD passive and surplus, jE surplus); the passive rows zero.
#[test]
fn passive_joints_every_ordering() {
    let robot = Robot::from_file(reference_dir().join("models/fourbar.sdf")).unwrap();
    let (g, h) = graphs(&robot, LoopProblem::inverse(&[true, false, false]), &[0]);
    check_model(
        "fourbar inverse, crank actuated",
        &g,
        &h,
        (&[0], &[1, 2]),
        &fourbar_states(),
    );
    let robot = Robot::from_file(fgdyn_testdata::models_dir().join("fivebar.sdf")).unwrap();
    let states: Vec<State> = vec![
        (
            vec![0.05, 0.1],
            vec![0.5, -0.3],
            vec![0.3, -0.1],
            vec![0.0; 4],
        ),
        (
            vec![-0.1, 0.04],
            vec![-0.8, 0.6],
            vec![-0.4, 0.2],
            vec![0.0; 4],
        ),
    ];
    let (g, h) = graphs(
        &robot,
        LoopProblem::inverse(&[true, false, true, false]),
        &[0, 1],
    );
    check_model(
        "fivebar inverse, cranks actuated",
        &g,
        &h,
        (&[0, 1], &[2, 3]),
        &states,
    );
}

/// The four-bar with the crank's q̈ and the loop joint's θ̈ given (surplus only, no redundancy).
#[test]
fn fourbar_surplus_loop_acceleration_every_ordering() {
    use TreeJoint::{Actuated, Free, Passive};
    let robot = Robot::from_file(reference_dir().join("models/fourbar.sdf")).unwrap();
    let problem = LoopProblem {
        joints: vec![Actuated, Free, Free],
        ..LoopProblem::forward(&robot)
    }
    .with_loops(vec![Passive]);
    let (g, h) = graphs(&robot, problem, &[0]);
    check_model(
        "fourbar loop joint θ̈ given",
        &g,
        &h,
        (&[0], &[]),
        &fourbar_states(),
    );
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
    let qdd = consistent_qdd(
        &hybrid.plan(&Ordering::Rnea).unwrap(),
        &[0],
        &q,
        &qd,
        &[0.4],
    );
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
