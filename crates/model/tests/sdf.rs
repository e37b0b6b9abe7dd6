//! SDFormat reader: the reference SDF files load (closed loops split into a spanning tree and
//! loop joints), an SDF of the same tree as a URDF gives the same robot dynamics-wise, joint poses
//! in child frames, axis frames (`use_parent_model_frame`, `expressed_in`, SDF 1.4), and bad input.
#![allow(non_snake_case)]

mod common;
use common::*;
use fgdyn_model::{JointKind, RawJointKind, Robot};
use fgdyn_spatial::{Pose, Vec3, Vec6};

fn load(text: &str) -> Robot {
    Robot::from_sdf_str(text, "t.sdf").unwrap_or_else(|e| panic!("rejected good input: {e}"))
}

fn error_of(text: &str) -> String {
    match Robot::from_sdf_str(text, "bad.sdf") {
        Ok(_) => panic!("bad input was accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn describe(robot: &Robot) {
    eprintln!(
        "{}: root \"{}\", {} DoF, joints {:?}, fixed {:?}, loop joints {:?}",
        robot.source,
        robot.root_link,
        robot.dof(),
        robot.joint_names(),
        robot
            .fixed_joints
            .iter()
            .map(|f| &f.name)
            .collect::<Vec<_>>(),
        robot
            .loop_joints
            .iter()
            .map(|l| format!("{} ({} -> {})", l.name, l.parent_link, l.child_link))
            .collect::<Vec<_>>()
    );
}

// ---------------------------------------------------------------- reference files

#[test]
fn every_reference_sdf_loads() {
    let expect: [(&str, usize, &[&str], &[&str]); 4] = [
        ("fourbar.sdf", 3, &["jA", "jB", "jD"], &["jC"]),
        ("gtdynamics/simple_rr.sdf", 2, &["joint_1", "joint_2"], &[]),
        (
            "gtdynamics/four_bar_linkage_pure.sdf",
            3,
            &["j1", "j2", "j3"],
            &["j4"],
        ),
        (
            "gtdynamics/jumping_robot.sdf",
            5,
            &["j0", "j1", "j2", "j3", "j5"],
            &["j4"],
        ),
    ];
    for (file, dof, joints, loops) in expect {
        let robot = Robot::from_file(models().join(file)).unwrap_or_else(|e| panic!("{e}"));
        describe(&robot);
        assert_eq!(robot.dof(), dof, "{file}");
        assert_eq!(robot.joint_names(), joints, "{file}");
        let l: Vec<&str> = robot.loop_joints.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(l, loops, "{file}");
        // from_sdf_file and from_file agree
        assert_eq!(robot, Robot::from_sdf_file(models().join(file)).unwrap());
        // At q = 0 every loop is closed: both sides of each loop joint coincide.
        let q = vec![0.0; robot.dof()];
        let bodies = robot.forward_kinematics(&q).unwrap();
        let side = |b: Option<usize>, x: &Pose| match b {
            None => *x,
            Some(b) => bodies[b].compose(x),
        };
        for lj in &robot.loop_joints {
            let p = side(lj.parent, &lj.parent_body_T_joint);
            let c = side(lj.child, &lj.child_body_T_joint);
            let gap = pose_diff(&p, &c);
            eprintln!(
                "  loop joint {}: closure residual at q = 0: {gap:.3e}",
                lj.name
            );
            // closed by construction: the parent side follows from the file's assembled link poses
            assert!(gap < 1e-4, "{file}: loop {} open at q=0", lj.name);
        }
    }
}

#[test]
fn from_file_dispatches_on_extension_and_root_element() {
    let urdf = Robot::from_file(models().join("planar_rr.urdf")).unwrap();
    assert_eq!(
        urdf,
        Robot::from_urdf_file(models().join("planar_rr.urdf")).unwrap()
    );
    let sdf_text = std::fs::read_to_string(models().join("fourbar.sdf")).unwrap();
    let urdf_text = std::fs::read_to_string(models().join("planar_rr.urdf")).unwrap();
    assert_eq!(Robot::from_str_any(&sdf_text, "x").unwrap().dof(), 3);
    assert_eq!(Robot::from_str_any(&urdf_text, "x").unwrap().dof(), 2);
    // unknown extension: root element decides
    let dir = std::env::temp_dir().join(format!("fgdyn-model-sdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("fourbar.xml");
    std::fs::write(&p, &sdf_text).unwrap();
    assert_eq!(Robot::from_file(&p).unwrap().loop_joints.len(), 1);
    std::fs::remove_dir_all(&dir).ok();
    let m = Robot::from_str_any("<mujoco/>", "m.xml")
        .unwrap_err()
        .to_string();
    assert_mentions(&m, &["m.xml:1:", "<mujoco>", "<robot>", "<sdf>"]);
}

/// fourbar.sdf against fourbar_tree.urdf + fourbar_loop.json: the spanning tree is the URDF,
/// the loop joint is jC at the JSON's points.
#[test]
fn fourbar_sdf_matches_tree_urdf_and_loop_json() {
    let sdf = Robot::from_sdf_file(models().join("fourbar.sdf")).unwrap();
    let urdf = Robot::from_urdf_file(models().join("fourbar_tree.urdf")).unwrap();
    assert_eq!(sdf.joint_names(), urdf.joint_names());
    assert_eq!(sdf.root_link, "world");
    // Both files round their numbers to 12 digits (the SDF its positions and absolute angles,
    // the URDF its relative angles), so they agree to ~1e-11, not to machine precision.
    let worst = compare(&sdf, &urdf, &["crank", "coupler", "rocker"], 7);
    eprintln!("fourbar sdf vs urdf: worst difference {worst:.3e}");
    assert!(worst < 1e-10, "{worst}");
    for (a, b) in sdf.joints.iter().zip(&urdf.joints) {
        assert!((a.axis - b.axis).amax() < 1e-15);
        assert!(pose_diff(&a.parent_T_joint, &b.parent_T_joint) < 1e-10);
        assert_eq!(a.parent, b.parent);
    }
    for (a, b) in sdf.bodies.iter().zip(&urdf.bodies) {
        assert_eq!(a.name, b.name);
        assert!(inertia_diff(&a.inertia, &b.inertia) < 1e-12);
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(models().join("fourbar_loop.json")).unwrap())
            .unwrap();
    let c = &json["closure"];
    let lj = &sdf.loop_joints[0];
    assert_eq!(lj.name, c["name"]);
    assert_eq!(lj.parent_link, c["body1"]);
    assert_eq!(lj.child_link, c["body2"]);
    assert_eq!(lj.kind, RawJointKind::Movable(JointKind::Revolute));
    let point = |v: &serde_json::Value| {
        Vec3::new(
            v[0].as_f64().unwrap(),
            v[1].as_f64().unwrap(),
            v[2].as_f64().unwrap(),
        )
    };
    assert!((lj.parent_link_T_joint.trans - point(&c["point1"])).amax() < 1e-11);
    assert!((lj.child_link_T_joint.trans - point(&c["point2"])).amax() < 1e-15);
    assert_eq!(lj.axis, Vec3::y());
    assert_eq!(lj.parent, sdf.body_index("coupler"));
    assert_eq!(lj.child, sdf.body_index("rocker"));
}

/// planar_rr.urdf written as SDF twice: with link frames equal to the URDF's (so the robots are
/// equal to machine precision), and with link frames at the rods' centres of mass, joint poses
/// in those child frames (so the body frames differ but the dynamics must not).
#[test]
fn planar_rr_as_sdf_matches_urdf() {
    let urdf = Robot::from_urdf_file(models().join("planar_rr.urdf")).unwrap();
    let rod = "<mass>1</mass><inertia><ixx>1e-06</ixx><ixy>0</ixy><ixz>0</ixz>\
               <iyy>0.0833333333333</iyy><iyz>0</iyz><izz>0.0833333333333</izz></inertia>";
    let same = format!(
        r#"<sdf version="1.6"><model name="planar_rr">
      <link name="base_link"><inertial><mass>0</mass><inertia><ixx>0</ixx><iyy>0</iyy><izz>0</izz></inertia></inertial></link>
      <link name="link1"><inertial><pose>0.5 0 0 0 0 0</pose>{rod}</inertial></link>
      <link name="link2"><pose>1 0 0 0 0 0</pose><inertial><pose>0.5 0 0 0 0 0</pose>{rod}</inertial></link>
      <link name="tool0"><pose>2 0 0 0 0 0</pose><inertial><mass>0</mass><inertia><ixx>0</ixx><iyy>0</iyy><izz>0</izz></inertia></inertial></link>
      <joint name="joint1" type="revolute"><parent>base_link</parent><child>link1</child>
        <axis><xyz>0 1 0</xyz><limit><lower>-6.2832</lower><upper>6.2832</upper><effort>1000</effort><velocity>100</velocity></limit></axis></joint>
      <joint name="joint2" type="revolute"><parent>link1</parent><child>link2</child>
        <axis><xyz>0 1 0</xyz><limit><lower>-6.2832</lower><upper>6.2832</upper><effort>1000</effort><velocity>100</velocity></limit></axis></joint>
      <joint name="tool_fixed" type="fixed"><parent>link2</parent><child>tool0</child></joint>
    </model></sdf>"#
    );
    let a = load(&same);
    describe(&a);
    assert_eq!(a.joint_names(), urdf.joint_names());
    assert_eq!(a.root_link, "base_link");
    assert_eq!(a.joints, urdf.joints, "joints identical, limits included");
    for (x, y) in a.bodies.iter().zip(&urdf.bodies) {
        assert_eq!(x.name, y.name);
        assert!(inertia_diff(&x.inertia, &y.inertia) < 1e-15);
    }
    let worst = compare(&a, &urdf, &["base_link", "link1", "link2", "tool0"], 1);
    assert!(worst < 1e-12, "{worst}");

    // Link frames at the centres of mass, rotated by 90° about x; joints posed in them.
    let rod_c = "<mass>1</mass><inertia><ixx>1e-06</ixx><ixy>0</ixy><ixz>0</ixz>\
                 <iyy>0.0833333333333</iyy><iyz>0</iyz><izz>0.0833333333333</izz></inertia>";
    let com = format!(
        r#"<sdf version="1.7"><model name="planar_rr">
      <link name="base_link"><inertial><mass>0</mass><inertia><ixx>0</ixx><iyy>0</iyy><izz>0</izz></inertia></inertial></link>
      <link name="c1"><pose>0.5 0 0 1.5707963267948966 0 0</pose>
        <inertial><pose>0 0 0 -1.5707963267948966 0 0</pose>{rod_c}</inertial></link>
      <link name="c2"><pose>1.5 0 0 1.5707963267948966 0 0</pose>
        <inertial><pose>0 0 0 -1.5707963267948966 0 0</pose>{rod_c}</inertial></link>
      <joint name="joint1" type="revolute"><parent>base_link</parent><child>c1</child>
        <pose>-0.5 0 0 0 0 0</pose><axis><xyz>0 0 -1</xyz></axis></joint>
      <joint name="joint2" type="revolute"><parent>c1</parent><child>c2</child>
        <pose>-0.5 0 0 0 0 0</pose><axis><xyz expressed_in="__model__">0 1 0</xyz></axis></joint>
    </model></sdf>"#
    );
    let b = load(&com);
    let worst = compare(&b, &urdf, &["base_link"], 2);
    eprintln!("planar_rr com-frame sdf vs urdf: worst difference {worst:.3e}");
    assert!(worst < 1e-12, "{worst}");
    // link frames are where the SDF puts them, at every q
    let mut rng = Lcg(3);
    for _ in 0..10 {
        let q = [3.0 * rng.uniform(), 3.0 * rng.uniform()];
        let lu = urdf.link_poses(&q).unwrap();
        let lb = b.link_poses(&q).unwrap();
        let rx = Pose::from_xyz_rpy(
            Vec3::new(0.5, 0.0, 0.0),
            Vec3::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0),
        );
        assert!(pose_diff(&lu[1].1.compose(&rx), &lb[1].1) < 1e-12);
        assert!(pose_diff(&lu[2].1.compose(&rx), &lb[2].1) < 1e-12);
    }
}

/// simple_rr.sdf: joint poses are in the child link frames. All link frames are at the model
/// origin; joint_1 (axis z) is at (0, 0, 0.2) in link_1, joint_2 (axis y) at (0, 0, 0.8) in
/// link_2, so in the world the axes are the z axis through (0,0,0.2) and the y-parallel line
/// through (0,0,0.8).
#[test]
fn simple_rr_joint_poses_in_child_frames() {
    let r = Robot::from_sdf_file(models().join("gtdynamics/simple_rr.sdf")).unwrap();
    assert_eq!(r.name, "simple_rr_sdf");
    assert_eq!(r.root_link, "link_0");
    let q0 = [0.0, 0.0];
    let bodies = r.forward_kinematics(&q0).unwrap();
    let s1 = bodies[0].act_twist(&r.joints[0].screw_axis);
    let s2 = bodies[1].act_twist(&r.joints[1].screw_axis);
    // a revolute screw about unit ω through the point p is [ω; p × ω]
    let expect = |w: Vec3, p: Vec3| {
        let v = p.cross(&w);
        Vec6::new(w.x, w.y, w.z, v.x, v.y, v.z)
    };
    assert!(
        (s1 - expect(Vec3::z(), Vec3::new(0.0, 0.0, 0.2))).amax() < 1e-15,
        "{s1}"
    );
    assert!(
        (s2 - expect(Vec3::y(), Vec3::new(0.0, 0.0, 0.8))).amax() < 1e-15,
        "{s2}"
    );
    // the link frames stay where the file puts them at q = 0, offset from the joint frames
    assert!(
        pose_diff(
            &r.link("link_1").unwrap().body_T_link,
            &Pose::from_translation(Vec3::new(0.0, 0.0, -0.2))
        ) < 1e-15
    );
    for (_, p) in r.link_poses(&q0).unwrap() {
        assert!(pose_diff(&p, &Pose::identity()) < 1e-15);
    }
    // rotating joint_2 by 90° about y swings link_2's origin (0,0,0) about (0,0,0.8):
    // R_y(90°) (0,0,-0.8) = (-0.8, 0, 0), plus (0,0,0.8)
    let poses = r.link_poses(&[0.0, std::f64::consts::FRAC_PI_2]).unwrap();
    let l2 = &poses.iter().find(|(n, _)| n == "link_2").unwrap().1;
    assert!(
        (l2.trans - Vec3::new(-0.8, 0.0, 0.8)).amax() < 1e-15,
        "{}",
        l2.trans
    );
    // and its inertia (com at z = 1.1 in link_2) moves with it: com at (0.3, 0, 0.8)
    let world_T_b = r
        .forward_kinematics(&[0.0, std::f64::consts::FRAC_PI_2])
        .unwrap();
    let com = world_T_b[1].transform_point(&r.bodies[1].inertia.com);
    assert!((com - Vec3::new(0.3, 0.0, 0.8)).amax() < 1e-15, "{com}");
    assert_eq!(r.joints[0].limits.unwrap().effort, 300.0);
    assert_eq!(r.joints[0].limits.unwrap().lower, f64::NEG_INFINITY);
}

// ---------------------------------------------------------------- axis frames

/// A one-joint model: child link `b` at `link_pose`, joint pose `joint_pose`, the given axis.
fn one_joint(version: &str, link_pose: &str, joint_pose: &str, axis: &str) -> String {
    format!(
        r#"<sdf version="{version}"><model name="m">
      <link name="a"/>
      <link name="b"><pose>{link_pose}</pose></link>
      <joint name="j" type="revolute"><parent>a</parent><child>b</child>
        <pose>{joint_pose}</pose><axis>{axis}</axis></joint>
    </model></sdf>"#
    )
}

/// The world axis of the only joint.
fn world_axis(r: &Robot) -> Vec3 {
    let b = r.forward_kinematics(&[0.0]).unwrap();
    b[0].rot * r.joints[0].axis
}

#[test]
fn axis_frames() {
    let yaw90 = "0 0 0 0 0 1.5707963267948966";
    // joint frame (1.5+ default): axis x of the link rotated by 90° yaw is the world y
    for v in ["1.5", "1.6", "1.7", "1.9"] {
        let r = load(&one_joint(v, yaw90, "", "<xyz>1 0 0</xyz>"));
        assert!((world_axis(&r) - Vec3::y()).amax() < 1e-15, "{v}");
    }
    // SDF 1.4: model frame
    let r = load(&one_joint("1.4", yaw90, "", "<xyz>1 0 0</xyz>"));
    assert!((world_axis(&r) - Vec3::x()).amax() < 1e-15);
    // use_parent_model_frame (1.5-1.6)
    for (flag, want) in [
        ("true", Vec3::x()),
        ("1", Vec3::x()),
        ("false", Vec3::y()),
        ("0", Vec3::y()),
    ] {
        let r = load(&one_joint(
            "1.6",
            yaw90,
            "",
            &format!("<xyz>1 0 0</xyz><use_parent_model_frame>{flag}</use_parent_model_frame>"),
        ));
        assert!((world_axis(&r) - want).amax() < 1e-15, "{flag}");
    }
    // expressed_in (1.7+): the model frame, a link, the joint itself
    let r = load(&one_joint(
        "1.8",
        yaw90,
        "",
        r#"<xyz expressed_in="__model__">1 0 0</xyz>"#,
    ));
    assert!((world_axis(&r) - Vec3::x()).amax() < 1e-15);
    let r = load(&one_joint(
        "1.8",
        yaw90,
        "",
        r#"<xyz expressed_in="a">1 0 0</xyz>"#,
    ));
    assert!((world_axis(&r) - Vec3::x()).amax() < 1e-15);
    let r = load(&one_joint(
        "1.8",
        yaw90,
        "",
        r#"<xyz expressed_in="b">1 0 0</xyz>"#,
    ));
    assert!((world_axis(&r) - Vec3::y()).amax() < 1e-15);
    // joint pose rotated inside the child: the axis turns with the joint frame
    let r = load(&one_joint(
        "1.8",
        yaw90,
        "0 0 0 0 0 1.5707963267948966",
        "<xyz>1 0 0</xyz>",
    ));
    assert!((world_axis(&r) + Vec3::x()).amax() < 1e-15);
    let r = load(&one_joint(
        "1.8",
        yaw90,
        "0 0 0 0 0 1.5707963267948966",
        r#"<xyz expressed_in="__model__">1 0 0</xyz>"#,
    ));
    assert!((world_axis(&r) - Vec3::x()).amax() < 1e-15);
    // no <axis>: z of the joint frame
    let r = load(&one_joint("1.8", "0 0 0 1.5707963267948966 0 0", "", ""));
    assert!((world_axis(&r) + Vec3::y()).amax() < 1e-15);
}

#[test]
fn relative_to_and_frame_attributes() {
    // l2 relative to l1 (relative_to 1.8, frame 1.6) equals l2 written in the model frame
    let make = |version: &str, attr: &str, pose: &str| {
        format!(
            r#"<sdf version="{version}"><model name="m">
          <link name="l1"><pose>1 2 3 0.1 0.2 0.3</pose></link>
          <link name="l2"><pose {attr}>{pose}</pose></link>
          <joint name="j" type="revolute"><parent>l1</parent><child>l2</child>
            <pose>0.1 0 0 0 0 0</pose><axis><xyz>0 0 1</xyz></axis></joint>
          <joint name="g" type="fixed"><parent>world</parent><child>l1</child></joint>
        </model></sdf>"#
        )
    };
    let l1 = Pose::from_xyz_rpy(Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.1, 0.2, 0.3));
    let rel = Pose::from_xyz_rpy(Vec3::new(0.5, -0.5, 0.25), Vec3::new(-0.3, 0.4, 1.0));
    let world = l1.compose(&rel);
    let pose_text = "0.5 -0.5 0.25 -0.3 0.4 1.0";
    for (v, attr) in [("1.8", r#"relative_to="l1""#), ("1.6", r#"frame="l1""#)] {
        let r = load(&make(v, attr, pose_text));
        assert_eq!(r.root_link, "world");
        let p = &r.link_poses(&[0.0]).unwrap();
        let got = &p.iter().find(|(n, _)| n == "l2").unwrap().1;
        assert!(pose_diff(got, &world) < 1e-14, "{v}");
        // the joint frame is 0.1 along x of l2, in l1's frame: rel * (0.1, 0, 0)
        let expect = rel.compose(&Pose::from_translation(Vec3::new(0.1, 0.0, 0.0)));
        assert!(pose_diff(&r.joints[0].parent_T_joint, &l1.compose(&expect)) < 1e-14);
    }
    // a joint pose relative to the parent link (1.8), and a link relative to a joint frame
    let text = r#"<sdf version="1.8"><model name="m">
      <link name="l1"/>
      <link name="l2"><pose relative_to="j">0 0 -1 0 0 0</pose></link>
      <joint name="j" type="revolute"><parent>l1</parent><child>l2</child>
        <pose relative_to="l1">0 0 2 0 0 0</pose><axis><xyz>1 0 0</xyz></axis></joint>
    </model></sdf>"#;
    let r = load(text);
    assert!(
        pose_diff(
            &r.joints[0].parent_T_joint,
            &Pose::from_translation(Vec3::new(0.0, 0.0, 2.0))
        ) < 1e-15
    );
    let p = r.link_poses(&[0.0]).unwrap();
    assert!((p[1].1.trans - Vec3::new(0.0, 0.0, 1.0)).amax() < 1e-15);
    // explicit <frame>, model pose, degrees and quaternions
    let text = r#"<sdf version="1.9"><model name="m">
      <pose degrees="true">0 0 1 0 0 90</pose>
      <frame name="f" attached_to="l1"><pose relative_to="l1" rotation_format="quat_xyzw">1 0 0 0 0 0 1</pose></frame>
      <link name="l1"/>
      <link name="l2"><pose relative_to="f">1 0 0 0 0 0</pose></link>
      <joint name="j" type="prismatic"><parent>l1</parent><child>l2</child><axis><xyz>0 0 1</xyz></axis></joint>
    </model></sdf>"#;
    let r = load(text);
    let p = r.link_poses(&[0.0]).unwrap();
    // model at (0,0,1) yawed 90°: l1 there; l2 at 2 along the model x = world y
    assert!((p[0].1.trans - Vec3::new(0.0, 0.0, 1.0)).amax() < 1e-15);
    assert!(
        (p[1].1.trans - Vec3::new(0.0, 2.0, 1.0)).amax() < 1e-15,
        "{}",
        p[1].1.trans
    );
    assert_eq!(r.joints[0].kind, JointKind::Prismatic);
}

#[test]
fn model_selection() {
    let text = r#"<sdf version="1.6"><world name="w">
      <include><uri>model://ground_plane</uri></include>
      <model name="first"><link name="a"/><link name="b"/>
        <joint name="j" type="continuous"><parent>a</parent><child>b</child></joint></model>
      <model name="second"><link name="a"/></model>
    </world></sdf>"#;
    let r = load(text);
    assert_eq!(r.name, "first");
    assert_eq!(r.joints[0].kind, JointKind::Continuous);
    let s = Robot::from_sdf_str_model(text, "t.sdf", "second").unwrap();
    assert_eq!((s.name.as_str(), s.dof()), ("second", 0));
    let m = Robot::from_sdf_str_model(text, "t.sdf", "third")
        .unwrap_err()
        .to_string();
    assert_mentions(&m, &["t.sdf:1:", "third", "\"first\", \"second\""]);
}

#[test]
fn default_inertial_and_loop_with_fixed_world() {
    // a link without <inertial> has SDFormat's default: mass 1, unit moments
    let r = load(&one_joint("1.6", "0 0 0 0 0 0", "", "<xyz>0 0 1</xyz>"));
    assert_eq!(r.bodies[0].inertia.mass, 1.0);
    assert_eq!(
        r.bodies[0].inertia.inertia_com,
        fgdyn_spatial::Mat3::identity()
    );
    // a loop closed onto the world: the loop joint's parent is fixed to the world
    let text = r#"<sdf version="1.7"><model name="m">
      <link name="a"><pose>1 0 0 0 0 0</pose></link>
      <joint name="j1" type="revolute"><parent>world</parent><child>a</child><axis><xyz>0 1 0</xyz></axis></joint>
      <joint name="j0" type="fixed"><parent>world</parent><child>a</child></joint>
    </model></sdf>"#;
    let r = load(text);
    assert_eq!(r.dof(), 0);
    assert_eq!(r.fixed_joints[0].name, "j0");
    let lj = &r.loop_joints[0];
    assert_eq!((lj.name.as_str(), lj.parent, lj.child), ("j1", None, None));
    assert!(pose_diff(&lj.parent_body_T_joint, &Pose::from_translation(Vec3::x())) < 1e-15);
}

// ---------------------------------------------------------------- bad input

#[test]
fn bad_inputs() {
    let m = |body: &str| {
        format!("<sdf version=\"1.7\">\n<model name=\"m\">\n{body}\n</model>\n</sdf>\n")
    };
    let cases: Vec<(String, Vec<&str>)> = vec![
        ("<sdf version='1.6'><model name='m'><link name='a'></model></sdf>".into(), vec!["bad.sdf", "malformed XML"]),
        ("<robot name='r'/>".into(), vec!["bad.sdf:1:", "<robot>", "must be <sdf>"]),
        ("<sdf><model name='m'/></sdf>".into(), vec!["bad.sdf:1:", "version"]),
        ("<sdf version='1.3'><model name='m'/></sdf>".into(), vec!["not supported yet", "1.3"]),
        ("<sdf version='2.x'/>".into(), vec!["\"2.x\" is not an SDFormat version"]),
        ("<sdf version='1.6'><world name='w'/></sdf>".into(), vec!["has no <model>"]),
        ("<sdf version='1.6'><world name='w'><include><uri>x</uri></include></world></sdf>".into(), vec!["<include>", "not supported yet"]),
        (m(""), vec!["bad.sdf:2:", "model \"m\"", "has no links"]),
        (m("<link name='a'><pose>1 2 3</pose></link>"), vec!["bad.sdf:3:", "link \"a\" <pose>", "6 numbers", "holds 3"]),
        (m("<link name='a'><pose>1 2 3 0 0 nan</pose></link>"), vec!["bad.sdf:3:", "link \"a\" <pose>", "not finite"]),
        (m("<link name='a'><pose>1 2 3 0 0 inf</pose></link>"), vec!["link \"a\" <pose>", "not finite"]),
        (m("<link name='a'><pose>1 2 x 0 0 0</pose></link>"), vec!["\"x\" is not a number"]),
        (m("<link name='a'><pose relative_to='nowhere'/></link>"), vec!["link \"a\" <pose>", "\"nowhere\"", "not a link, joint or frame"]),
        (m("<link name='a'><pose relative_to='b'/></link>\n<link name='b'><pose relative_to='a'/></link>"), vec!["cycle"]),
        (m("<link name='a'><inertial><mass>-1</mass></inertial></link>"), vec!["bad.sdf:3:", "link \"a\" <inertial>", "negative mass"]),
        (m("<link name='a'/><link name='b'><inertial><mass>1</mass><inertia><ixx>1</ixx><iyy>1</iyy><izz>-5</izz></inertia></inertial></link><joint name='j' type='continuous'><parent>a</parent><child>b</child></joint>"), vec!["link \"b\" <inertial>", "positive semi-definite"]),
        (m("<link name='a'><inertial><mass>NaN</mass></inertial></link>"), vec!["<mass>", "not finite"]),
        (m("<link name='a'/>\n<link name='a'/>"), vec!["bad.sdf:4:", "link \"a\"", "second link"]),
        (m("<link name='world'/>"), vec!["reserved"]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='ball'><parent>a</parent><child>b</child></joint>"), vec!["bad.sdf:4:", "joint \"j\"", "not supported yet", "\"ball\""]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='universal'><parent>a</parent><child>b</child></joint>"), vec!["joint \"j\"", "not supported yet", "universal"]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='hinge'><parent>a</parent><child>b</child></joint>"), vec!["joint \"j\"", "unknown joint type \"hinge\""]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j'><parent>a</parent><child>b</child></joint>"), vec!["joint \"j\"", "\"type\""]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='fixed'><parent>a</parent></joint>"), vec!["bad.sdf:4:", "joint \"j\"", "has no <child>"]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='fixed'><parent link='a'/><child>b</child></joint>"), vec!["joint \"j\"", "<parent> names no link"]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='fixed'><parent>a</parent><child>c</child></joint>"), vec!["bad.sdf:4:", "joint \"j\"", "child link \"c\" does not exist"]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='fixed'><parent>z</parent><child>b</child></joint>"), vec!["parent link \"z\" does not exist"]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='fixed'><parent>a</parent><child>world</child></joint>"), vec!["joint \"j\"", "child is the world"]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='revolute'><parent>a</parent><child>b</child><axis><xyz>0 0 0</xyz></axis></joint>"), vec!["bad.sdf:4:", "joint \"j\"", "<axis> is zero"]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='revolute'><parent>a</parent><child>b</child><axis><xyz>0 1</xyz></axis></joint>"), vec!["joint \"j\"", "<axis><xyz>", "3 numbers"]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='revolute'><parent>a</parent><child>b</child><axis><xyz expressed_in='q'>0 0 1</xyz></axis></joint>"), vec!["expressed_in", "\"q\""]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='revolute'><parent>a</parent><child>b</child><axis><xyz>0 0 1</xyz><use_parent_model_frame>yes</use_parent_model_frame></axis></joint>"), vec!["<use_parent_model_frame>", "not a boolean"]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='revolute'><parent>a</parent><child>b</child><axis><xyz>0 0 1</xyz><limit><lower>inf</lower></limit></axis></joint>"), vec!["<lower>", "not finite"]),
        (m("<link name='a'/><link name='b'/>\n<joint name='j' type='revolute'><parent>a</parent><child>b</child><pose>0 0</pose></joint>"), vec!["joint \"j\" <pose>", "6 numbers"]),
        (m("<link name='a'/>\n<link name='b'/>"), vec!["bad.sdf:4:", "two root links", "\"a\" and \"b\""]),
        (m("<link name='a'/><link name='b'/><link name='c'/>\n<joint name='j' type='fixed'><parent>world</parent><child>a</child></joint>"), vec!["link \"b\"", "not connected to the root link \"world\""]),
        (m("<model name='inner'/>"), vec!["nested <model>", "not supported yet"]),
        (m("<link name='a'><pose rotation_format='quat_xyzw'>0 0 0 0 0 0 0</pose></link>"), vec!["quaternion is zero"]),
    ];
    for (text, parts) in &cases {
        let msg = error_of(text);
        eprintln!("{msg}");
        assert_mentions(&msg, parts);
    }
    // a reference model cut anywhere gives an error, never a panic
    let text = std::fs::read_to_string(models().join("gtdynamics/jumping_robot.sdf")).unwrap();
    for cut in (0..text.len()).step_by(97) {
        let _ = Robot::from_sdf_str(&text[..cut], "cut.sdf");
    }
}

#[test]
fn urdf_still_rejects_loops() {
    let text = r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>
      <joint name="j2" type="fixed"><parent link="a"/><child link="c"/></joint>
      <joint name="j3" type="fixed"><parent link="c"/><child link="b"/></joint></robot>"#;
    let m = Robot::from_urdf_str(text, "r.urdf")
        .unwrap_err()
        .to_string();
    assert_mentions(&m, &["joint \"j3\"", "two parents", "closes a loop"]);
    let r = Robot::from_urdf_file(models().join("fourbar_tree.urdf")).unwrap();
    assert!(r.loop_joints.is_empty());
}

#[test]
fn joint_named_like_a_link_and_relative_to() {
    // joint "b" (same name as link "b") posed relative to the parent link: its own pose is used
    let text = r#"<sdf version="1.8"><model name="m">
      <link name="a"/>
      <link name="b"><pose>0 0 5 0 0 0</pose></link>
      <joint name="b" type="revolute"><parent>a</parent><child>b</child>
        <pose relative_to="a">0 0 1 0 0 0</pose><axis><xyz>1 0 0</xyz></axis></joint>
    </model></sdf>"#;
    let r = load(text);
    assert!((r.joints[0].parent_T_joint.trans - Vec3::new(0.0, 0.0, 1.0)).amax() < 1e-15);
    assert!((r.link("b").unwrap().body_T_link.trans - Vec3::new(0.0, 0.0, 4.0)).amax() < 1e-15);
}
