//! Loop descriptions (`Robot::with_loops_file` / `with_loops_str`): fourbar_tree.urdf +
//! fourbar_loop.json against fourbar.sdf (same tree, same loop joint jC), the other forms
//! (`closures`, `axis`, prismatic, fixed, a closure onto the root link), `actuated` and
//! `tree_joints`, and one test per kind of bad input (an error naming the file, the closure or
//! field and the problem; never a panic).
#![allow(non_snake_case)]

mod common;
use common::*;
use fgdyn_model::{JointKind, LoopJoint, ModelError, RawJointKind, Robot};
use fgdyn_spatial::{Pose, Vec3, Vec6};
use serde_json::{json, Value};

fn tree() -> Robot {
    Robot::from_urdf_file(models().join("fourbar_tree.urdf")).unwrap()
}

fn loop_json() -> Value {
    let text = std::fs::read_to_string(models().join("fourbar_loop.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn with(json: &Value) -> Result<Robot, ModelError> {
    tree().with_loops_str(&json.to_string(), "loops.json")
}

/// The message of a description that must be rejected.
fn error_of(json: &Value) -> String {
    match with(json) {
        Ok(_) => panic!("bad loop description was accepted: {json}"),
        Err(e) => e.to_string(),
    }
}

fn error_of_text(text: &str) -> String {
    match tree().with_loops_str(text, "loops.json") {
        Ok(_) => panic!("bad loop description was accepted: {text}"),
        Err(e) => e.to_string(),
    }
}

/// The fourbar's description with `f` applied to its closure object.
fn closure_with(f: impl FnOnce(&mut Value)) -> Value {
    let mut j = loop_json();
    f(&mut j["closure"]);
    j
}

/// World pose of a loop joint's parent-side and child-side frames at `q`.
fn sides(robot: &Robot, lj: &LoopJoint, q: &[f64]) -> (Pose, Pose) {
    let bodies = robot.forward_kinematics(q).unwrap();
    let side = |b: Option<usize>, x: &Pose| b.map_or(*x, |b| bodies[b].compose(x));
    (
        side(lj.parent, &lj.parent_body_T_joint),
        side(lj.child, &lj.child_body_T_joint),
    )
}

/// The joint coordinate of a revolute loop joint about `axis` from `P_T_C`.
fn revolute_angle(p: &Pose, c: &Pose, axis: &Vec3) -> f64 {
    let r = p.rot.transpose() * c.rot;
    // sin θ from the skew part about the axis, cos θ from the trace.
    let s = 0.5
        * Vec3::new(
            r[(2, 1)] - r[(1, 2)],
            r[(0, 2)] - r[(2, 0)],
            r[(1, 0)] - r[(0, 1)],
        );
    let cos = 0.5 * (r.trace() - 1.0);
    s.dot(axis).atan2(cos)
}

#[test]
fn fourbar_urdf_plus_json_equals_sdf() {
    let sdf = Robot::from_sdf_file(models().join("fourbar.sdf")).unwrap();
    let robot = tree()
        .with_loops_file(models().join("fourbar_loop.json"))
        .unwrap();
    // The tree is the URDF's, unchanged apart from the passive joints' effort.
    let worst = compare(&sdf, &robot, &["crank", "coupler", "rocker"], 11);
    eprintln!("fourbar tree: urdf+json vs sdf: worst difference {worst:.3e}");
    assert!(worst < 1e-10, "{worst}");
    assert_eq!(robot.loop_joints.len(), 1);
    let (a, b) = (&sdf.loop_joints[0], &robot.loop_joints[0]);
    // Names, kind, axis, links, bodies and limits: exactly equal.
    assert_eq!(b.name, "jC");
    assert_eq!(
        (
            &a.name,
            a.kind,
            &a.parent_link,
            &a.child_link,
            a.parent,
            a.child,
            a.limits
        ),
        (
            &b.name,
            b.kind,
            &b.parent_link,
            &b.child_link,
            b.parent,
            b.child,
            b.limits
        )
    );
    assert_eq!(b.kind, RawJointKind::Movable(JointKind::Revolute));
    assert!((a.axis - b.axis).amax() < 1e-15 && (a.screw_axis - b.screw_axis).amax() < 1e-15);
    // The joint frame: in the link frames and in the body frames.
    let mut worst = 0.0f64;
    for (x, y) in [
        (&a.parent_link_T_joint, &b.parent_link_T_joint),
        (&a.child_link_T_joint, &b.child_link_T_joint),
        (&a.parent_body_T_joint, &b.parent_body_T_joint),
        (&a.child_body_T_joint, &b.child_body_T_joint),
    ] {
        worst = worst.max(pose_diff(x, y));
    }
    eprintln!("jC: urdf+json vs sdf: worst pose difference {worst:.3e}");
    assert!(worst < 1e-10, "{worst}");
    // At random configurations (closed or not): the same joint origins and axes in the world,
    // and the same joint coordinate θ.
    let mut rng = Lcg(5);
    let mut worst = 0.0f64;
    for _ in 0..20 {
        let q: Vec<f64> = (0..3).map(|_| 3.0 * rng.uniform()).collect();
        let (pa, ca) = sides(&sdf, a, &q);
        let (pb, cb) = sides(&robot, b, &q);
        worst = worst
            .max((pa.trans - pb.trans).amax())
            .max((ca.trans - cb.trans).amax())
            .max((pa.rot * a.axis - pb.rot * b.axis).amax())
            .max((ca.rot * a.axis - cb.rot * b.axis).amax());
        let (ta, tb) = (
            revolute_angle(&pa, &ca, &a.axis),
            revolute_angle(&pb, &cb, &b.axis),
        );
        worst = worst.max((ta - tb).abs());
    }
    eprintln!("jC: urdf+json vs sdf at random q: worst difference {worst:.3e}");
    assert!(worst < 1e-10, "{worst}");
    // Closed at q = 0 with θ = 0.
    let (p, c) = sides(&robot, b, &[0.0; 3]);
    assert!(pose_diff(&p, &c) < 1e-10);
}

#[test]
fn actuated_makes_the_other_tree_joints_passive() {
    let urdf = tree();
    let robot = tree()
        .with_loops_file(models().join("fourbar_loop.json"))
        .unwrap();
    let effort: Vec<f64> = robot
        .joints
        .iter()
        .map(|j| j.limits.unwrap().effort)
        .collect();
    assert_eq!(robot.joint_names(), ["jA", "jB", "jD"]);
    assert_eq!(effort, [1000.0, 0.0, 0.0]);
    // Nothing else changes.
    for (a, b) in urdf.joints.iter().zip(&robot.joints) {
        let (la, lb) = (a.limits.unwrap(), b.limits.unwrap());
        assert_eq!(
            (la.lower, la.upper, la.velocity),
            (lb.lower, lb.upper, lb.velocity)
        );
        assert_eq!(a.parent_T_joint, b.parent_T_joint);
    }
    assert_eq!(urdf.bodies, robot.bodies);
    assert_eq!(urdf.links, robot.links);
    // Without `actuated` the limits stay the URDF's.
    let mut j = loop_json();
    j.as_object_mut().unwrap().remove("actuated");
    let all = with(&j).unwrap();
    assert_eq!(all.joints, urdf.joints);
    assert_eq!(all.loop_joints, robot.loop_joints);
    // A joint without limits gets unlimited ones with effort 0.
    let text = std::fs::read_to_string(models().join("fourbar_tree.urdf"))
        .unwrap()
        .replacen("type=\"revolute\"", "type=\"continuous\"", 3)
        .replace(
            "<limit lower=\"-6.2832\" upper=\"6.2832\" effort=\"1000\" velocity=\"100\"/>",
            "",
        );
    let cont = Robot::from_urdf_str(&text, "cont.urdf").unwrap();
    assert!(cont.joints.iter().all(|j| j.limits.is_none()));
    let cont = cont
        .with_loops_str(&loop_json().to_string(), "loops.json")
        .unwrap();
    assert!(cont.joints[0].limits.is_none());
    let l = cont.joints[1].limits.unwrap();
    assert_eq!(
        (l.lower, l.upper, l.effort, l.velocity),
        (f64::NEG_INFINITY, f64::INFINITY, 0.0, f64::INFINITY)
    );
}

#[test]
fn file_and_str_agree_and_a_missing_file_is_an_error() {
    let path = models().join("fourbar_loop.json");
    let a = tree().with_loops_file(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let b = tree()
        .with_loops_str(&text, &path.display().to_string())
        .unwrap();
    assert_eq!(a, b);
    let e = tree()
        .with_loops_file("/nonexistent/loops.json")
        .unwrap_err();
    assert!(matches!(e, ModelError::Io { .. }));
    assert_mentions(
        &e.to_string(),
        &["/nonexistent/loops.json", "cannot read the file"],
    );
}

#[test]
fn other_forms() {
    let one = with(&loop_json()).unwrap();
    // `closures` with one entry, and `revolute` with an axis (normalised), give the same joint.
    let mut j = loop_json();
    let c = j.as_object_mut().unwrap().remove("closure").unwrap();
    j["closures"] = json!([c]);
    assert_eq!(with(&j).unwrap(), one);
    let j = closure_with(|c| {
        c["type"] = json!("revolute");
        c["axis"] = json!([0, 2.5, 0]);
    });
    assert_eq!(with(&j).unwrap(), one);

    // Several closures, in order, onto the root link on either side, fixed and prismatic. The
    // coupler's tip (= the rocker's) at q = 0, from the rocker's assembly angle:
    let a = loop_json()["assembly_abs_angles_rad"]["rocker"]
        .as_f64()
        .unwrap();
    let tip = [2.0 + 1.5 * a.cos(), 0.0, -1.5 * a.sin()];
    let j = json!({"closures": [
        {"name": "pin", "type": "revolute_y", "body1": "ground", "point1": [2, 0, 0],
         "body2": "rocker", "point2": [0, 0, 0]},
        {"name": "weld", "type": "fixed", "body1": "crank", "point1": [1, 0, 0],
         "body2": "coupler", "point2": [0, 0, 0]},
        {"name": "slide", "type": "prismatic_x", "body1": "coupler", "point1": [2, 0, 0],
         "body2": "ground", "point2": tip}]});
    let r = with(&j).unwrap();
    let names: Vec<&str> = r.loop_joints.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(names, ["pin", "weld", "slide"]);
    let (pin, weld, slide) = (&r.loop_joints[0], &r.loop_joints[1], &r.loop_joints[2]);
    assert_eq!((pin.parent, pin.child), (None, r.body_index("rocker")));
    // at (2, 0, 0) on the ground, turned like the rocker at q = 0 (θ = 0 there)
    assert_eq!(pin.parent_body_T_joint.trans, 2.0 * Vec3::x());
    assert_eq!(pin.child_body_T_joint, Pose::identity());
    let (p, c) = sides(&r, pin, &[0.0; 3]);
    assert!(pose_diff(&p, &c) < 1e-12);
    let (p, c) = sides(&r, pin, &[0.0, 0.0, 0.3]);
    assert!((revolute_angle(&p, &c, &Vec3::y()) - 0.3).abs() < 1e-12);
    assert_eq!(weld.kind, RawJointKind::Fixed);
    assert_eq!((weld.axis, weld.screw_axis), (Vec3::zeros(), Vec6::zeros()));
    assert_eq!(slide.kind, RawJointKind::Movable(JointKind::Prismatic));
    assert_eq!((slide.parent, slide.child), (r.body_index("coupler"), None));
    let (p, c) = sides(&r, slide, &[0.0; 3]);
    assert!(pose_diff(&p, &c) < 1e-9, "{}", pose_diff(&p, &c));
    // In the joint frame (the ground's orientation) the axis is the coupler's x axis at q = 0.
    let poses = r.link_poses(&[0.0; 3]).unwrap();
    let coupler = poses.iter().find(|(n, _)| n == "coupler").unwrap().1;
    assert!((c.rot * slide.axis - coupler.rot * Vec3::x()).amax() < 1e-12);
    assert!(
        (slide.screw_axis - Vec6::new(0.0, 0.0, 0.0, slide.axis.x, 0.0, slide.axis.z)).amax()
            == 0.0
    );
    assert!((slide.axis.norm() - 1.0).abs() < 1e-15);
    // Documentation fields and nulls are ignored; tree_joints may list fixed joints too.
    let j = json!({"closure": loop_json()["closure"], "comment": "x", "description": [1],
                   "mechanism": null, "actuated": null, "tree_joints": ["jD", "jB", "jA"]});
    assert_eq!(with(&j).unwrap().loop_joints, one.loop_joints);
    // A loop description on an SDF model adds to its loop joints.
    let sdf = Robot::from_sdf_file(models().join("fourbar.sdf")).unwrap();
    let j = json!({"closure": {"name": "pin", "type": "revolute_y", "body1": "world",
                   "point1": [2, 0, 0], "body2": "rocker", "point2": [0, 0, 0]},
                   "tree_joints": ["jA", "jB", "jD"]});
    let both = sdf.with_loops_str(&j.to_string(), "more.json").unwrap();
    let names: Vec<&str> = both.loop_joints.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(names, ["jC", "pin"]);
}

// ---------------------------------------------------------------- bad input, one per kind

#[test]
fn malformed_json() {
    let m = error_of_text("{\"closure\": {\"name\": \"jC\",");
    assert_mentions(&m, &["loops.json: malformed JSON", "line 1"]);
    let m = error_of_text("");
    assert_mentions(&m, &["loops.json: malformed JSON"]);
}

#[test]
fn not_an_object() {
    let m = error_of(&json!([1, 2]));
    assert_mentions(&m, &["loops.json", "must be a JSON object", "[1,2]"]);
}

#[test]
fn unknown_top_level_field() {
    let mut j = loop_json();
    j["actuate"] = json!(["jA"]);
    let m = error_of(&j);
    assert_mentions(
        &m,
        &["loops.json", "field \"actuate\"", "unknown", "actuated"],
    );
}

#[test]
fn no_closure_or_both_or_empty() {
    let m = error_of(&json!({"tree_joints": ["jA", "jB", "jD"]}));
    assert_mentions(&m, &["loops.json", "has no \"closure\"", "\"closures\""]);
    let mut j = loop_json();
    j["closures"] = json!([j["closure"].clone()]);
    assert_mentions(&error_of(&j), &["both \"closure\" and \"closures\""]);
    assert_mentions(
        &error_of(&json!({"closures": []})),
        &["\"closures\"", "is empty"],
    );
    assert_mentions(
        &error_of(&json!({"closures": {"name": "jC"}})),
        &["\"closures\"", "must be an array"],
    );
}

#[test]
fn closure_of_the_wrong_type() {
    let m = error_of(&json!({"closure": "jC"}));
    assert_mentions(&m, &["loops.json: closure:", "must be an object", "\"jC\""]);
    let m = error_of(&json!({"closures": [loop_json()["closure"], 3]}));
    assert_mentions(&m, &["closures[1]", "must be an object", "got 3"]);
}

#[test]
fn missing_or_wrong_name() {
    let m = error_of(&closure_with(|c| {
        c.as_object_mut().unwrap().remove("name");
    }));
    assert_mentions(&m, &["loops.json: closure: has no \"name\""]);
    let m = error_of(&closure_with(|c| c["name"] = json!(7)));
    assert_mentions(&m, &["closure", "\"name\" must be a string, got 7"]);
}

#[test]
fn unknown_closure_field() {
    let m = error_of(&closure_with(|c| c["point_1"] = json!([0, 0, 0])));
    assert_mentions(
        &m,
        &["closure \"jC\"", "unknown field \"point_1\"", "point1"],
    );
}

#[test]
fn bad_types_and_axes() {
    let cases: [(&str, Value, &[&str]); 6] = [
        (
            "hinge_y",
            Value::Null,
            &["unknown type \"hinge_y\"", "revolute_x"],
        ),
        ("revolute_w", Value::Null, &["unknown type \"revolute_w\""]),
        (
            "revolute",
            Value::Null,
            &["type \"revolute\" needs \"axis\""],
        ),
        (
            "revolute_y",
            json!([0, 1, 0]),
            &["\"axis\" goes with type", "revolute_y"],
        ),
        ("fixed", json!([0, 1, 0]), &["a fixed joint has no axis"]),
        (
            "prismatic",
            json!([0, 0, 0]),
            &["\"axis\" [0, 0, 0] is zero"],
        ),
    ];
    for (ty, axis, parts) in cases {
        let m = error_of(&closure_with(|c| {
            c["type"] = json!(ty);
            c["axis"] = axis;
        }));
        assert_mentions(&m, &["loops.json: closure \"jC\": "]);
        assert_mentions(&m, parts);
    }
    let m = error_of(&closure_with(|c| c["type"] = json!(["revolute_y"])));
    assert_mentions(&m, &["closure \"jC\"", "\"type\" must be a string"]);
    let m = error_of(&closure_with(|c| {
        c["type"] = json!("prismatic");
        c["axis"] = json!("x");
    }));
    assert_mentions(&m, &["\"axis\" must be an array [x, y, z], got \"x\""]);
}

#[test]
fn unknown_link() {
    let m = error_of(&closure_with(|c| c["body1"] = json!("couplr")));
    assert_mentions(
        &m,
        &[
            "loops.json: closure \"jC\": body1",
            "robot \"fourbar\" has no link named \"couplr\"",
            "ground, crank, coupler, rocker",
            "root link",
        ],
    );
    let m = error_of(&closure_with(|c| c["body2"] = json!("world")));
    assert_mentions(&m, &["body2", "no link named \"world\"", "\"ground\""]);
    let m = error_of(&closure_with(|c| {
        c.as_object_mut().unwrap().remove("body2");
    }));
    assert_mentions(&m, &["closure \"jC\": has no \"body2\""]);
}

#[test]
fn wrong_array_lengths() {
    let m = error_of(&closure_with(|c| c["point1"] = json!([2, 0])));
    assert_mentions(
        &m,
        &[
            "closure \"jC\"",
            "\"point1\" must hold 3 numbers [x, y, z], it holds 2",
        ],
    );
    let m = error_of(&closure_with(|c| {
        c["type"] = json!("revolute");
        c["axis"] = json!([0, 1, 0, 0]);
    }));
    assert_mentions(&m, &["\"axis\" must hold 3 numbers", "it holds 4"]);
    let m = error_of(&closure_with(|c| c["point2"] = json!(1.5)));
    assert_mentions(&m, &["\"point2\" must be an array [x, y, z], got 1.5"]);
    let m = error_of(&closure_with(|c| {
        c.as_object_mut().unwrap().remove("point2");
    }));
    assert_mentions(&m, &["closure \"jC\": has no \"point2\""]);
}

#[test]
fn non_finite_and_non_numbers() {
    // JSON has no NaN or infinity: the strings are not numbers, an overflow is malformed.
    for bad in ["NaN", "inf", "-Infinity"] {
        let m = error_of(&closure_with(|c| c["point2"] = json!([bad, 0, 0])));
        assert_mentions(
            &m,
            &[
                "closure \"jC\"",
                &format!("point2[0] must be a number, got \"{bad}\""),
            ],
        );
    }
    let text = loop_json()
        .to_string()
        .replace("\"point1\":[2.0,0,0]", "\"point1\":[2.0,1e999,0]");
    assert!(text.contains("1e999"));
    let m = error_of_text(&text);
    assert_mentions(
        &m,
        &[
            "loops.json: malformed JSON",
            "number out of range",
            "line 1",
        ],
    );
    let m = error_of_text(&text.replace("1e999", "NaN"));
    assert_mentions(&m, &["loops.json: malformed JSON"]);
    let m = error_of(&closure_with(|c| c["point1"] = json!([2, null, 0])));
    assert_mentions(&m, &["point1[1] must be a number, got null"]);
}

#[test]
fn points_that_do_not_coincide_at_q_zero() {
    let m = error_of(&closure_with(|c| c["point2"] = json!([1.4, 0, 0])));
    assert_mentions(
        &m,
        &[
            "loops.json: closure \"jC\": ",
            "point1 on \"coupler\" and point2 on \"rocker\" are 1.000e-1 apart at q = 0",
            "assembled configuration",
        ],
    );
    // Within 1e-6 is accepted.
    let j = closure_with(|c| c["point2"] = json!([1.5 + 5e-7, 0, 0]));
    assert!(with(&j).is_ok());
}

#[test]
fn both_sides_on_one_body() {
    let m = error_of(&closure_with(|c| {
        c["body2"] = json!("coupler");
        c["point2"] = json!([2, 0, 0]);
    }));
    assert_mentions(
        &m,
        &[
            "closure \"jC\"",
            "one rigid body \"coupler\"",
            "constrain nothing",
        ],
    );
    let m = error_of(&closure_with(|c| {
        c["body1"] = json!("ground");
        c["body2"] = json!("ground");
        c["point1"] = json!([0, 0, 0]);
        c["point2"] = json!([0, 0, 0]);
    }));
    assert_mentions(&m, &["both fixed to the world"]);
}

#[test]
fn joint_names_taken() {
    let m = error_of(&closure_with(|c| c["name"] = json!("jB")));
    assert_mentions(
        &m,
        &[
            "loops.json: closure \"jB\"",
            "the name is taken",
            "named \"jB\"",
        ],
    );
    let c = loop_json()["closure"].clone();
    let m = error_of(&json!({"closures": [c, c]}));
    assert_mentions(&m, &["closures[1] \"jC\"", "the name is taken"]);
}

#[test]
fn tree_joints_that_do_not_match() {
    let mut j = loop_json();
    j["tree_joints"] = json!(["jA", "jB"]);
    assert_mentions(
        &error_of(&j),
        &[
            "loops.json: \"tree_joints\"",
            "does not list the model's joint jD",
        ],
    );
    j["tree_joints"] = json!(["jA", "jB", "jD", "jE"]);
    assert_mentions(
        &error_of(&j),
        &[
            "\"tree_joints\"",
            "\"jE\" is not a joint of robot \"fourbar\"",
            "jA, jB, jD",
        ],
    );
    j["tree_joints"] = json!(["jA", "jB", "jD", "jC"]);
    assert_mentions(&error_of(&j), &["\"jC\" is a loop-closing joint"]);
    j["tree_joints"] = json!(["jA", "jB", "jD", "jA"]);
    assert_mentions(
        &error_of(&j),
        &["\"tree_joints\"[3]", "\"jA\" is listed twice"],
    );
    j["tree_joints"] = json!(["jA", 2, "jD"]);
    assert_mentions(
        &error_of(&j),
        &["\"tree_joints\"[1]", "must be a joint name"],
    );
    j["tree_joints"] = json!("jA jB jD");
    assert_mentions(&error_of(&j), &["\"tree_joints\"", "must be an array"]);
}

#[test]
fn actuated_that_does_not_fit() {
    let mut j = loop_json();
    j["actuated"] = json!(["jA", "jX"]);
    assert_mentions(
        &error_of(&j),
        &[
            "loops.json: \"actuated\"",
            "\"jX\" is not a joint of the model",
            "jA, jB, jD",
        ],
    );
    j["actuated"] = json!(["jC"]);
    assert_mentions(
        &error_of(&j),
        &["\"jC\" is a loop-closing joint", "passive"],
    );
    j["actuated"] = json!([true]);
    assert_mentions(&error_of(&j), &["\"actuated\"[0]", "got true"]);
    j["actuated"] = json!({"jA": 1});
    assert_mentions(&error_of(&j), &["\"actuated\"", "must be an array"]);
    // A listed joint the model already makes passive (effort 0).
    let text = std::fs::read_to_string(models().join("fourbar_tree.urdf"))
        .unwrap()
        .replacen("effort=\"1000\"", "effort=\"0\"", 1);
    let m = Robot::from_urdf_str(&text, "t.urdf")
        .unwrap()
        .with_loops_str(&loop_json().to_string(), "loops.json")
        .unwrap_err()
        .to_string();
    assert_mentions(
        &m,
        &["\"actuated\"", "joint \"jA\" is listed", "effort limit"],
    );
}
