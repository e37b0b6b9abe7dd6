//! The floating base (`fgdyn_model::floating`): link poses against Pinocchio's free-flyer models
//! (tests/reference/solo12_ff.json, g1_ff.json), the layout of the generalized vectors, and a
//! URDF `floating` joint from a `world` link.

mod common;
use fgdyn_model::{Robot, ROOT_JOINT};
use serde_json::Value;
use std::path::PathBuf;

fn reference_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/reference")
}

fn check_poses(name: &str) {
    let (data, robot) = common::reference(name);
    let robot = robot.with_floating_base();
    let layout = robot.joint_layout();
    let names: Vec<&str> = layout.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, common::joint_names(&data), "{name}: joint order");
    let nq: Vec<usize> = layout.iter().map(|s| s.nq).collect();
    let nv: Vec<usize> = layout.iter().map(|s| s.nv).collect();
    assert_eq!(Value::from(nq), data["joint_nq"]);
    assert_eq!(Value::from(nv), data["joint_nv"]);
    assert_eq!(Value::from(robot.nq()), data["nq"]);
    assert_eq!(Value::from(robot.nv()), data["nv"]);
    for w in layout.windows(2) {
        assert_eq!(w[1].idx_q, w[0].idx_q + w[0].nq);
        assert_eq!(w[1].idx_v, w[0].idx_v + w[0].nv);
    }
    common::check_link_poses(name, &robot, &data);
}

#[test]
fn solo12_link_poses() {
    check_poses("solo12_ff");
}

#[test]
fn g1_link_poses() {
    check_poses("g1_ff");
}

#[test]
fn the_base_carries_every_link_fixed_to_the_root() {
    let fixed = Robot::from_urdf_file(reference_dir().join("models/solo12.urdf")).unwrap();
    let free = fixed.clone().with_floating_base();
    let base = free.floating_base.as_ref().unwrap();
    assert_eq!(base.joint_name, ROOT_JOINT);
    assert_eq!(base.body.name, "base_link");
    assert_eq!(base.body.children, fixed.base_children);
    assert!(base.body.inertia.mass > 0.0);
    assert!((free.moving_mass() - fixed.total_mass()).abs() < 1e-12);
    assert!(fixed.moving_mass() < fixed.total_mass());
    // Idempotent.
    assert_eq!(free.clone().with_floating_base(), free);
}

#[test]
fn configuration_errors() {
    let r = Robot::from_urdf_file(reference_dir().join("models/solo12.urdf"))
        .unwrap()
        .with_floating_base();
    let mut q = vec![0.0; 19];
    q[6] = 1.0;
    assert!(r.split_q(&q).is_ok());
    let e = r.split_q(&q[..18]).unwrap_err().to_string();
    assert!(e.contains("q has 18 entries, expected 19"), "{e}");
    q[6] = 0.9;
    let e = r.split_q(&q).unwrap_err().to_string();
    assert!(e.contains("not a unit quaternion"), "{e}");
    q[6] = 1.0;
    q[10] = f64::INFINITY;
    let e = r.split_q(&q).unwrap_err().to_string();
    assert!(e.contains("not finite") && e.contains("FR_HAA"), "{e}");
}

const ARM: &str = r#"<link name="base"><inertial><mass value="2"/><origin xyz="0.1 0 0"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
    <link name="arm"><inertial><mass value="1"/><origin xyz="0 0 -1"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
    <joint name="hinge" type="continuous"><parent link="base"/><child link="arm"/>
      <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/></joint>"#;

#[test]
fn urdf_floating_joint_from_world_is_the_floating_base() {
    let plain = Robot::from_urdf_str(&format!("<robot name=\"t\">{ARM}</robot>"), "t.urdf")
        .unwrap()
        .with_floating_base_named("free");
    let text = format!(
        r#"<robot name="t"><link name="world"/>{ARM}
           <joint name="free" type="floating"><parent link="world"/><child link="base"/></joint>
           </robot>"#
    );
    let urdf = Robot::from_urdf_str(&text, "t.urdf").unwrap();
    assert_eq!(urdf.floating_base, plain.floating_base);
    assert_eq!(urdf.joints, plain.joints);
    assert_eq!(urdf.bodies, plain.bodies);
    assert_eq!(urdf.root_link, "base");
    assert_eq!((urdf.nq(), urdf.nv()), (8, 7));
    // An <origin> on it is not supported.
    let bad = text.replace(
        r#"<child link="base"/></joint>"#,
        r#"<child link="base"/><origin xyz="0 0 1"/></joint>"#,
    );
    let e = Robot::from_urdf_str(&bad, "t.urdf")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("t.urdf:") && e.contains("joint \"free\"") && e.contains("<origin>"),
        "{e}"
    );
}
