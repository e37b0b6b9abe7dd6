//! GTDynamics' jumping_robot.sdf (tree j0 j1 j2 j3 j5, loop joint j4; planar about x,
//! mobility 3): identities between forward, exactly actuated and redundantly actuated inverse
//! closed-loop dynamics, with every ordering method.
use fgdyn_dynamics::{Input, LoopDynamicsGraph, LoopProblem, OrderingMethod};
use fgdyn_model::Robot;
use fgdyn_testdata::reference_dir;

fn diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn jumping_robot_identities() {
    let robot =
        Robot::from_file(reference_dir().join("models/gtdynamics/jumping_robot.sdf")).unwrap();
    assert_eq!(robot.joint_names(), ["j0", "j1", "j2", "j3", "j5"]);
    assert_eq!(robot.loop_joints.len(), 1);
    let fwd = LoopDynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
    assert_eq!(fwd.mobility(), 3);
    assert_eq!(fwd.closure_rows(0), 3);
    let exact = LoopDynamicsGraph::from_robot(
        &robot,
        LoopProblem::inverse(&[true, true, false, true, false]),
    )
    .unwrap();
    assert!(!exact.is_min_norm());
    let redundant =
        LoopDynamicsGraph::from_robot(&robot, LoopProblem::inverse(&[true; 5])).unwrap();
    assert!(redundant.is_min_norm());
    let z = [0.0; 5];
    let tau = [3.0, -2.0, 1.5, 0.5, -1.0];
    let mut worst = 0.0f64;
    for m in [
        OrderingMethod::Colamd,
        OrderingMethod::MinDegree,
        OrderingMethod::NestedDissection,
        OrderingMethod::Natural,
    ] {
        let f = fwd.plan(&m).unwrap();
        let a = f.solve(&Input::new(&z, &z, &z, &tau)).unwrap().tree.qdd;
        // exactly actuated: τ of the passive joints is 0, so feed forward(τ with those zeroed)
        let tau_e = [tau[0], tau[1], 0.0, tau[3], 0.0];
        let a_e = f.solve(&Input::new(&z, &z, &z, &tau_e)).unwrap().tree.qdd;
        let back = exact
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&z, &z, &a_e, &z))
            .unwrap();
        worst = worst.max(diff(&back.tree.tau, &tau_e));
        // redundant: the minimum-norm τ* reproduces a and is no larger than τ
        let star = redundant
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&z, &z, &a, &z))
            .unwrap();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(norm(&star.tree.tau) <= norm(&tau) + 1e-12);
        let again = f.solve(&Input::new(&z, &z, &z, &star.tree.tau)).unwrap();
        worst = worst.max(diff(&again.tree.qdd, &a));
        eprintln!("{}: a {:?}\n  tau* {:?}", m.name(), a, star.tree.tau);
    }
    eprintln!("jumping robot identities: {worst:.1e}");
    assert!(worst < 1e-9);
}
