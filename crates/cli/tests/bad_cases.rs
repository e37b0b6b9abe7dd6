//! `fgdyn solve` with one bad case between two good ones: the bad line gets
//! `{"error": "line 2: ..."}` naming the problem, the good ones are still solved, exit status 2.

mod common;
use common::*;

const GOOD: &str = r#"{"q": [0.1, 0.2], "qd": [0.3, -0.1], "qdd": [1.0, 2.0]}"#;

/// The methods every bad case is checked with (the default is the graph method).
const METHODS: [&str; 2] = ["graph", "classic"];

/// Runs GOOD, `bad`, GOOD on planar_rr with every method and checks the error of line 2
/// contains every needle.
fn bad_on(urdf: &str, good: &str, bad: &str, needles: &[&str]) {
    for method in METHODS {
        bad_with(urdf, method, good, bad, needles);
    }
}

/// [`bad_on`] with one method.
fn bad_with(urdf: &str, method: &str, good: &str, bad: &str, needles: &[&str]) {
    let run = fgdyn(
        &["solve", urdf, "--method", method],
        &format!("{good}\n{bad}\n{good}\n"),
    );
    assert_eq!(run.code, 2, "exit status; stderr: {}", run.stderr);
    assert!(run.stderr.contains("1 of 3 cases failed"), "{}", run.stderr);
    let lines = run.lines();
    assert_eq!(lines.len(), 3, "{}", run.stdout);
    for k in [0, 2] {
        assert!(
            lines[k].get("error").is_none(),
            "good case failed: {}",
            lines[k]
        );
        assert_eq!(floats(&lines[k]["tau"]).len(), 2);
    }
    assert_eq!(lines[0], lines[2]);
    let obj = lines[1].as_object().unwrap();
    assert_eq!(obj.len(), 1, "only an error key: {}", lines[1]);
    let msg = lines[1]["error"].as_str().unwrap();
    assert!(msg.starts_with("line 2: "), "{msg}");
    for n in needles {
        assert!(
            msg.contains(n),
            "{method}: error {msg:?} does not contain {n:?}"
        );
    }
}

fn bad(line: &str, needles: &[&str]) {
    bad_on(&model("planar_rr.urdf"), GOOD, line, needles);
}

#[test]
fn not_json() {
    bad(r#"{"q": [0.1, 0.2], "qd": "#, &["not valid JSON"]);
    bad("hello", &["not valid JSON"]);
    bad("[1, 2]", &["must be a JSON object", "an array"]);
}

#[test]
fn unknown_joint_name() {
    bad(
        r#"{"q": {"joint1": 0, "elbow": 1}, "qd": [0, 0], "qdd": [0, 0]}"#,
        &["q: ", "no joint named \"elbow\"", "joint1, joint2"],
    );
}

#[test]
fn wrong_length() {
    bad(
        r#"{"q": [0, 0], "qd": [0, 0], "qdd": [0, 0, 0]}"#,
        &["qdd has 3 entries", "2 joints"],
    );
}

#[test]
fn both_qdd_and_tau() {
    bad(
        r#"{"q": [0, 0], "qd": [0, 0], "qdd": [0, 0], "tau": {"joint2": 1}}"#,
        &["joint 1 (\"joint2\")", "both qdd and tau"],
    );
}

#[test]
fn neither_qdd_nor_tau() {
    bad(
        r#"{"q": [0, 0], "qd": [0, 0], "qdd": {"joint1": 1}}"#,
        &["joint 1 (\"joint2\")", "neither qdd nor tau"],
    );
    bad(
        r#"{"q": [0, 0], "qd": [0, 0]}"#,
        &["joint 0 (\"joint1\")", "neither qdd nor tau"],
    );
}

#[test]
fn missing_q_or_qd() {
    bad(r#"{"qd": [0, 0], "qdd": [0, 0]}"#, &["missing field \"q\""]);
    bad(r#"{"q": [0, 0], "qdd": [0, 0]}"#, &["missing field \"qd\""]);
    bad(
        r#"{"q": {"joint1": 0}, "qd": [0, 0], "qdd": [0, 0]}"#,
        &["q: no value for joint 1 (\"joint2\")"],
    );
    bad(
        r#"{"q": [0, null], "qd": [0, 0], "qdd": [0, 0]}"#,
        &["q[1] (\"joint2\") is null"],
    );
}

#[test]
fn non_number() {
    bad(
        r#"{"q": [0, 0], "qd": [0, "fast"], "qdd": [0, 0]}"#,
        &["qd[1] (\"joint2\") is not a number", "\"fast\""],
    );
    bad(
        r#"{"q": [0, 0], "qd": [0, 0], "qdd": [0, 0], "gravity": "down"}"#,
        &["gravity must be an array"],
    );
    bad(
        r#"{"q": [0, 0], "qd": [0, 0], "qdd": [0, 0], "gravity": [0, -9.81]}"#,
        &["gravity must have 3 entries"],
    );
}

#[test]
fn nan() {
    bad(
        r#"{"q": [0, 0], "qd": [0, 0], "qdd": [NaN, 0]}"#,
        &["not valid JSON", "NaN and infinities are not JSON numbers"],
    );
    bad(
        r#"{"q": [0, 0], "qd": [0, 0], "qdd": ["NaN", 0]}"#,
        &["qdd[0] (\"joint1\")", "NaN and infinities are not allowed"],
    );
    bad(
        r#"{"q": [0, 1e999], "qd": [0, 0], "qdd": [0, 0]}"#,
        &["not valid JSON", "number out of range"],
    );
}

#[test]
fn unknown_link_in_wrench() {
    bad(
        r#"{"q": [0, 0], "qd": [0, 0], "qdd": [0, 0], "external_wrenches": [{"link": "gripper", "wrench": [0, 0, 0, 1, 0, 0]}]}"#,
        &["external_wrenches[0]", "no link named \"gripper\"", "tool0"],
    );
}

#[test]
fn wrong_wrench_length() {
    bad(
        r#"{"q": [0, 0], "qd": [0, 0], "qdd": [0, 0], "external_wrenches": [{"link": "link2", "wrench": [0, 0, 1, 0, 0]}]}"#,
        &["external_wrenches[0].wrench must have 6 entries", "got 5"],
    );
}

#[test]
fn unknown_frame() {
    bad(
        r#"{"q": [0, 0], "qd": [0, 0], "qdd": [0, 0], "external_wrenches": [{"link": "link2", "wrench": [0, 0, 0, 1, 0, 0], "frame": "body"}]}"#,
        &[
            "external_wrenches[0].frame must be \"link\" or \"world\"",
            "\"body\"",
        ],
    );
}

#[test]
fn unknown_field() {
    bad(
        r#"{"q": [0, 0], "qd": [0, 0], "qddot": [0, 0]}"#,
        &[
            "unknown field \"qddot\"",
            "q, qd, qdd, tau, gravity, external_wrenches",
        ],
    );
    bad(
        r#"{"q": [0, 0], "qd": [0, 0], "qdd": [0, 0], "external_wrenches": [{"link": "link2", "wrench": [0, 0, 0, 1, 0, 0], "point": [1, 0, 0]}]}"#,
        &["external_wrenches[0]: unknown field \"point\""],
    );
}

/// Velocities of 1e200 used to overflow inside the solve ("not finite … overflows"); every
/// state value beyond ±1e100 (`fgdyn_model::MAX_INPUT`) is now refused before any solver runs,
/// with the same message from both methods.
#[test]
fn out_of_range_velocities_are_refused() {
    let urdf = model("planar_rr.urdf");
    for bad in [
        r#"{"q": [0, 0], "qd": [1e200, 1e200], "qdd": [0, 0]}"#,
        r#"{"q": [0, 0], "qd": [1e200, 1e200], "tau": [0, 0]}"#,
    ] {
        for method in ["classic", "graph"] {
            bad_with(
                &urdf,
                method,
                GOOD,
                bad,
                &["qd[0]", "1e200", "beyond ±1e100"],
            );
        }
    }
}

/// A 2-joint arm whose second link has no mass: inverse dynamics is fine, forward is not.
const MASSLESS_TIP: &str = r#"<robot name="massless_tip">
  <link name="base"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <link name="upper"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="wrist" type="revolute"><parent link="upper"/><child link="tip"/>
    <origin xyz="1 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <link name="tip"/>
</robot>"#;

#[test]
fn massless_subtree() {
    let urdf = temp_file("massless_tip.urdf", MASSLESS_TIP);
    bad_on(
        &urdf,
        r#"{"q": [0.1, 0.2], "qd": [0, 0], "qdd": [1, 1]}"#,
        r#"{"q": [0.1, 0.2], "qd": [0, 0], "tau": [1, 0]}"#,
        &["joint \"wrist\"", "no inertia", "undetermined"],
    );
    // Hybrid with the wrist's torque known: the same.
    bad_on(
        &urdf,
        r#"{"q": [0.1, 0.2], "qd": [0, 0], "qdd": [1, 1]}"#,
        r#"{"q": [0.1, 0.2], "qd": [0, 0], "qdd": [1, null], "tau": [null, 0]}"#,
        &["joint \"wrist\"", "no inertia", "undetermined"],
    );
}

#[test]
fn empty_lines_skipped_and_counted() {
    let input = format!("\n{GOOD}\n   \n\r\n{{\"q\": [0]}}\n{GOOD}\r\n");
    let run = fgdyn(&["solve", &model("planar_rr.urdf")], &input);
    assert_eq!(run.code, 2);
    let lines = run.lines();
    assert_eq!(lines.len(), 3);
    let msg = lines[1]["error"].as_str().unwrap();
    assert!(msg.starts_with("line 5: q has 1 entries"), "{msg}");
    assert!(lines[2].get("tau").is_some());
    // Only empty lines: nothing out, success.
    let run = fgdyn(&["solve", &model("planar_rr.urdf")], "\n\n");
    assert_eq!((run.code, run.stdout.as_str()), (0, ""));
}

#[test]
fn bad_model_file() {
    let run = fgdyn(&["solve", "/nonexistent/robot.urdf"], GOOD);
    assert_eq!(run.code, 1);
    assert!(
        run.stderr.contains("/nonexistent/robot.urdf"),
        "{}",
        run.stderr
    );
    assert!(run.stderr.contains("cannot read"), "{}", run.stderr);
    let broken = temp_file("broken.urdf", "<robot name=\"x\"><link name=\"a\"></robot>");
    let run = fgdyn(&["info", &broken], "");
    assert_eq!(run.code, 1);
    assert!(
        run.stderr.contains("broken.urdf") && run.stderr.contains("malformed XML"),
        "{}",
        run.stderr
    );
}
