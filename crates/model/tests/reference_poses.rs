//! World pose of every URDF link frame against Pinocchio (tests/reference), all cases.

mod common;
use common::{check_link_poses, joint_names};

fn check(name: &str) {
    let (data, robot) = common::reference(name);
    assert_eq!(
        robot.joint_names(),
        joint_names(&data),
        "{name}: joint order"
    );
    check_link_poses(name, &robot, &data);
}

fgdyn_testdata::per_robot_tests!(check: planar_rr, puma560_std, ur5, panda, talos_reduced);
