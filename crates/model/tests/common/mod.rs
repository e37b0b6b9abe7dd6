//! Helpers shared by the model tests: reference models, message checks, pseudo-random numbers,
//! and comparing two robots dynamics-wise.
#![allow(dead_code, non_snake_case)]

use fgdyn_model::Robot;
use fgdyn_spatial::{Inertia, Pose, Vec6};
use serde_json::Value;
use std::path::PathBuf;

/// A reference file (tests/reference) and the robot of its `urdf`.
pub fn reference(name: &str) -> (Value, Robot) {
    let data = fgdyn_testdata::reference_json(name);
    let urdf = fgdyn_testdata::reference_dir().join(data["urdf"].as_str().unwrap());
    (data, Robot::from_urdf_file(urdf).unwrap())
}

/// Pinocchio's joint names of a reference file, in its order.
pub fn joint_names(data: &Value) -> Vec<&str> {
    (data["joint_names"].as_array().unwrap().iter())
        .map(|v| v.as_str().unwrap())
        .collect()
}

/// The world pose of every link frame against Pinocchio's, every case of `data` (its `q` and
/// `link_poses_world`, 4×4 row-major), to 1e-9.
pub fn check_link_poses(name: &str, robot: &Robot, data: &Value) {
    let mut worst = 0.0f64;
    for case in data["cases"].as_array().unwrap() {
        let poses = robot
            .link_poses(&fgdyn_testdata::floats(&case["q"]))
            .unwrap();
        let expected = case["link_poses_world"].as_object().unwrap();
        assert_eq!(poses.len(), expected.len(), "{name}: number of link frames");
        for (link, pose) in &poses {
            let m = pose.to_matrix4();
            let e = expected[link.as_str()].as_array().unwrap();
            for r in 0..4 {
                for c in 0..4 {
                    let ev = e[r].as_array().unwrap()[c].as_f64().unwrap();
                    worst = worst.max((m[(r, c)] - ev).abs());
                }
            }
        }
    }
    eprintln!("{name}: max abs pose error {worst:.3e}");
    assert!(worst <= 1e-9, "{name}: pose error {worst}");
}

/// `tests/reference/models`, relative to this crate.
pub fn models() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/reference/models")
}

/// Asserts that `message` contains every one of `parts`.
pub fn assert_mentions(message: &str, parts: &[&str]) {
    for p in parts {
        assert!(
            message.contains(p),
            "error message\n  {message}\nshould mention\n  {p}"
        );
    }
}

pub use fgdyn_testdata::states::Lcg;

/// Largest entry of the difference of the two 4×4 matrices.
pub fn pose_diff(a: &Pose, b: &Pose) -> f64 {
    (a.to_matrix4() - b.to_matrix4()).amax()
}

/// Largest entry of the difference of the two 6×6 spatial inertias.
pub fn inertia_diff(a: &Inertia, b: &Inertia) -> f64 {
    (a.matrix() - b.matrix()).amax()
}

/// Per joint (by name): world screw axis, and world spatial inertia of its body, at `q`
/// given in `names` order. Frame-independent, so two robots with the same dynamics agree even
/// if their body frames differ.
pub fn world_dynamics(robot: &Robot, names: &[&str], q_by_name: &[f64]) -> Vec<(Vec6, Inertia)> {
    let mut q = vec![0.0; robot.dof()];
    for (k, n) in names.iter().enumerate() {
        q[robot.joint_index(n).unwrap()] = q_by_name[k];
    }
    let world_T_body = robot.forward_kinematics(&q).unwrap();
    names
        .iter()
        .map(|n| {
            let j = robot.joint_index(n).unwrap();
            (
                world_T_body[j].act_twist(&robot.joints[j].screw_axis),
                robot.bodies[j].inertia.transformed(&world_T_body[j]),
            )
        })
        .collect()
}

/// Compares two robots at random q: world screw axes, world body inertias, and the world pose
/// of every link they share by name. Returns the worst difference.
pub fn compare(a: &Robot, b: &Robot, links: &[&str], seed: u64) -> f64 {
    let names = a.joint_names();
    let mut sorted_a = names.clone();
    sorted_a.sort();
    let mut sorted_b = b.joint_names();
    sorted_b.sort();
    assert_eq!(sorted_a, sorted_b, "same joints");
    let mut rng = Lcg(seed);
    let mut worst = 0.0f64;
    for _ in 0..20 {
        let q: Vec<f64> = names.iter().map(|_| 3.0 * rng.uniform()).collect();
        let da = world_dynamics(a, &names, &q);
        let db = world_dynamics(b, &names, &q);
        for ((sa, ia), (sb, ib)) in da.iter().zip(&db) {
            worst = worst.max((sa - sb).amax()).max(inertia_diff(ia, ib));
        }
        let qa: Vec<f64> = a
            .joint_names()
            .iter()
            .map(|n| q[names.iter().position(|m| m == n).unwrap()])
            .collect();
        let qb: Vec<f64> = b
            .joint_names()
            .iter()
            .map(|n| q[names.iter().position(|m| m == n).unwrap()])
            .collect();
        let pa = a.link_poses(&qa).unwrap();
        let pb = b.link_poses(&qb).unwrap();
        for l in links {
            let x = &pa.iter().find(|(n, _)| n == l).unwrap().1;
            let y = &pb.iter().find(|(n, _)| n == l).unwrap().1;
            worst = worst.max(pose_diff(x, y));
        }
    }
    worst
}
