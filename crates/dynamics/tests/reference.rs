//! Graph dynamics against Pinocchio's values in tests/reference, for every robot and every
//! ordering that applies: inverse = RNEA τ, forward = ABA q̈, hybrid = reference hybrid.

use fgdyn_dynamics::{DynamicsGraph, Input, Known, Ordering};
use fgdyn_model::Robot;
use fgdyn_spatial::Vec3;
use fgdyn_testdata::{assert_close, Reference};

fn check(name: &str) {
    let r = Reference::load(name);
    let robot = Robot::from_urdf_file(r.urdf_path()).unwrap();
    assert_eq!(robot.joint_names(), r.joint_names);
    let n = robot.dof();
    let gravity = Vec3::from(r.gravity);
    let zeros = vec![0.0; n];
    let inverse = DynamicsGraph::new(&robot, &vec![Known::Qdd; n]).unwrap();
    let forward = DynamicsGraph::new(&robot, &vec![Known::Tau; n]).unwrap();
    for ordering in Ordering::all() {
        let mut worst = [0.0f64; 3];
        let inv = inverse.plan(&ordering).unwrap();
        let fwd = forward.plan(&ordering).unwrap();
        let mut ws_inv = inv.new_workspace();
        let mut ws_fwd = fwd.new_workspace();
        let mut out = fgdyn_dynamics::Output::new(n);
        for case in &r.cases {
            let mut input = Input::new(&case.q, &case.v, &case.a, &zeros);
            input.gravity = gravity;
            inv.solve_into(&mut ws_inv, &input, &mut out).unwrap();
            worst[0] = worst[0].max(assert_close(
                &format!("{name} {} tau", ordering.name()),
                &out.tau,
                &case.tau_rnea,
            ));
            let mut input = Input::new(&case.q, &case.v, &zeros, &case.tau);
            input.gravity = gravity;
            fwd.solve_into(&mut ws_fwd, &input, &mut out).unwrap();
            worst[1] = worst[1].max(assert_close(
                &format!("{name} {} qdd", ordering.name()),
                &out.qdd,
                &case.a_aba,
            ));
            // hybrid: a plan per known set (the reference uses the same split in every case)
            let hy = &case.hybrid;
            let mut known = vec![Known::Tau; n];
            for &j in &hy.acc_known_idx {
                known[j] = Known::Qdd;
            }
            let hybrid = DynamicsGraph::new(&robot, &known)
                .unwrap()
                .plan(&ordering)
                .unwrap();
            let mut input = Input::new(&case.q, &case.v, &hy.a_full, &hy.tau_full);
            input.gravity = gravity;
            let h = hybrid.solve(&input).unwrap();
            worst[2] = worst[2].max(assert_close(
                &format!("{name} {} hybrid qdd", ordering.name()),
                &h.qdd,
                &hy.a_full,
            ));
            worst[2] = worst[2].max(assert_close(
                &format!("{name} {} hybrid tau", ordering.name()),
                &h.tau,
                &hy.tau_full,
            ));
        }
        eprintln!(
            "{name:14} {:8} inverse {:.1e} forward {:.1e} hybrid {:.1e}  (flops inv {} fwd {})",
            ordering.name(),
            worst[0],
            worst[1],
            worst[2],
            inv.plan().flops(),
            fwd.plan().flops()
        );
    }
}

fgdyn_testdata::per_robot_tests!(check: planar_rr, puma560_std, ur5, panda, talos_reduced);
