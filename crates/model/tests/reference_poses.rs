//! World pose of every URDF link frame against Pinocchio (tests/reference), all cases.

use fgdyn_model::Robot;
use serde_json::Value;
use std::path::PathBuf;

fn reference_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/reference")
}

fn check(name: &str) {
    let dir = reference_dir();
    let data: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap())
            .unwrap();
    let robot = Robot::from_urdf_file(dir.join(data["urdf"].as_str().unwrap())).unwrap();
    let names: Vec<&str> = data["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(robot.joint_names(), names, "{name}: joint order");
    let mut worst = 0.0f64;
    for case in data["cases"].as_array().unwrap() {
        let q: Vec<f64> = case["q"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let poses = robot.link_poses(&q).unwrap();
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

#[test]
fn planar_rr() {
    check("planar_rr");
}
#[test]
fn puma560_std() {
    check("puma560_std");
}
#[test]
fn ur5() {
    check("ur5");
}
#[test]
fn panda() {
    check("panda");
}
#[test]
fn talos_reduced() {
    check("talos_reduced");
}
