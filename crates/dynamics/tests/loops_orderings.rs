//! Every ordering — the paper's named ones (their tree part, loop variables last) and every
//! generic one — solves the one graph of a closed-loop mechanism, and they agree (1e-9): forward
//! dynamics with a torque on the loop-closing joint, and inverse dynamics with that joint
//! actuated (inverse(forward(τ)) = τ), on the bundled and GTDynamics' loop models; the closure
//! accelerations hold to 1e-10 in every solve.

use fgdyn_dynamics::{DynamicsGraph, Input, LoopProblem, Ordering, TreeJoint};
use fgdyn_model::Robot;

mod common;
use common::closure_accel_residual;

fn models() -> Vec<Robot> {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    [
        "models/fivebar.sdf",
        "models/fivebar_gtdynamics.sdf",
        "tests/reference/models/fourbar.sdf",
        "tests/reference/models/gtdynamics/four_bar_linkage_pure.sdf",
    ]
    .iter()
    .map(|p| Robot::from_file(format!("{root}/{p}")).unwrap())
    .collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn every_ordering_agrees_on_loops_with_an_actuated_loop_joint() {
    for robot in models() {
        let n = robot.dof();
        let nl = robot.loop_joints.len();
        // A consistent state: the first `mobility` joints given, the others from the closures.
        let forward = LoopProblem::forward(&robot);
        let fwd = DynamicsGraph::from_robot(&robot, forward.clone()).unwrap();
        let m = fwd.mobility() as usize;
        let mut q = vec![None; n];
        let mut qd = vec![None; n];
        for j in 0..m {
            q[j] = Some(0.2 - 0.1 * j as f64);
            qd[j] = Some(0.7 + 0.2 * j as f64);
        }
        let (q, qd) = fwd.assemble(&q, &qd).unwrap();
        // Torques on every tree joint and on the loop joint(s).
        let tau: Vec<f64> = (0..n + nl).map(|j| 0.3 - 0.2 * j as f64).collect();
        let zeros = vec![0.0; n + nl];
        let mut reference: Option<Vec<f64>> = None;
        for ordering in Ordering::all() {
            let plan = fwd.plan(&ordering).unwrap();
            let out = plan.solve(&Input::new(&q, &qd, &zeros, &tau)).unwrap();
            let qdd: Vec<f64> = out.qdd.iter().chain(&out.loop_qdd).copied().collect();
            // The closure accelerations hold (eq. 5 around every loop, all 6 rows).
            let r = closure_accel_residual(&fwd, &q, &out);
            assert!(
                r < 1e-10,
                "{}: forward {}: closure {r:e}",
                robot.name,
                ordering.name()
            );
            match &reference {
                None => reference = Some(qdd),
                Some(r) => {
                    let d = max_diff(r, &qdd);
                    assert!(
                        d < 1e-9,
                        "{}: forward {}: {d:e}",
                        robot.name,
                        ordering.name()
                    );
                }
            }
        }
        let qdd = reference.unwrap();
        // Inverse: the loop joints and the first `mobility − 1` tree joints actuated (q̈ given,
        // τ solved), the others passive with their torques given: the torques come back.
        let mut joints = vec![TreeJoint::Passive; n];
        for j in joints.iter_mut().take(m.saturating_sub(nl)) {
            *j = TreeJoint::Actuated;
        }
        let inverse = LoopProblem {
            joints,
            loops: vec![TreeJoint::Actuated; nl],
            root: TreeJoint::Free,
        };
        let inv = DynamicsGraph::from_robot(&robot, inverse).unwrap();
        let mut tau_in = tau.clone();
        for t in tau_in.iter_mut().take(m.saturating_sub(nl)) {
            *t = 0.0;
        }
        for k in 0..nl {
            tau_in[n + k] = 0.0;
        }
        for ordering in Ordering::all() {
            let plan = inv.plan(&ordering).unwrap();
            let out = plan.solve(&Input::new(&q, &qd, &qdd, &tau_in)).unwrap();
            let back: Vec<f64> = out.tau.iter().chain(&out.loop_tau).copied().collect();
            let r = closure_accel_residual(&inv, &q, &out);
            assert!(
                r < 1e-10,
                "{}: inverse {}: closure {r:e}",
                robot.name,
                ordering.name()
            );
            let d = max_diff(&back, &tau);
            assert!(
                d < 1e-9,
                "{}: inverse {}: {d:e}",
                robot.name,
                ordering.name()
            );
        }
    }
}
