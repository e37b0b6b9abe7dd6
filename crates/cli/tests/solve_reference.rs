//! `fgdyn solve` against Pinocchio's reference values (tests/reference): inverse, forward
//! and hybrid cases, array and object-keyed forms, in one batch per robot — for the classic
//! method and the factor-graph method under several orderings.

mod common;
use common::*;
use serde_json::{json, Map, Value};

const TOL: f64 = 1e-9;

/// Our joint order (from `info --json`).
fn our_joints(urdf: &str) -> Vec<String> {
    let run = ok(&["info", urdf, "--json"]);
    let info: Value = serde_json::from_str(&run.stdout).unwrap();
    info["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["name"].as_str().unwrap().to_string())
        .collect()
}

/// The method flags every reference batch is solved with (the default is the graph method
/// with rnea for inverse cases and aba for forward and hybrid ones).
const METHODS: [&[&str]; 9] = [
    &[],
    &["--method", "classic"],
    &["--method", "graph", "--ordering", "rnea"],
    &["--ordering", "aba"],
    &["--ordering", "crba"],
    &["--ordering", "colamd"],
    &["--ordering", "md"],
    &["--ordering", "nd"],
    &["--ordering", "natural"],
];

fn check_robot(robot: &str) {
    for method in METHODS {
        check_robot_with(robot, method);
    }
}

fn check_robot_with(robot: &str, method: &[&str]) {
    let reference = reference(robot);
    let urdf = reference_dir()
        .join(reference["urdf"].as_str().unwrap())
        .display()
        .to_string();
    let ref_names: Vec<String> = reference["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect();
    let ours = our_joints(&urdf);
    assert_eq!(ours.len(), ref_names.len());
    // perm[k] = index in the reference vectors of our joint k.
    let perm: Vec<usize> = ours
        .iter()
        .map(|n| ref_names.iter().position(|r| r == n).expect("joint name"))
        .collect();
    let ordered = |v: &Value| -> Vec<f64> {
        let v = floats(v);
        perm.iter().map(|&i| v[i]).collect()
    };
    let keyed = |v: &Value, only: Option<&Vec<usize>>| -> Value {
        let v = floats(v);
        let mut m = Map::new();
        for (i, name) in ref_names.iter().enumerate() {
            if only.is_none_or(|o| o.contains(&i)) {
                m.insert(name.clone(), json!(v[i]));
            }
        }
        Value::Object(m)
    };
    let cases = reference["cases"].as_array().unwrap();
    let mut input = String::new();
    let mut expected: Vec<(&str, Vec<f64>, Vec<f64>)> = Vec::new();
    for c in cases {
        let (q, v) = (&c["q"], &c["v"]);
        // Inverse, arrays in our order.
        input += &format!(
            "{}\n",
            json!({"q": ordered(q), "qd": ordered(v), "qdd": ordered(&c["a"])})
        );
        expected.push(("inverse", ordered(&c["a"]), ordered(&c["tau_rnea"])));
        // Forward, arrays.
        input += &format!(
            "{}\n",
            json!({"q": ordered(q), "qd": ordered(v), "tau": ordered(&c["tau"])})
        );
        expected.push(("forward", ordered(&c["a_aba"]), ordered(&c["tau"])));
        // Inverse, object-keyed (in the reference's order: the keys decide).
        input += &format!(
            "{}\n",
            json!({"q": keyed(q, None), "qd": keyed(v, None), "qdd": keyed(&c["a"], None)})
        );
        expected.push(("inverse-keyed", ordered(&c["a"]), ordered(&c["tau_rnea"])));
        // Hybrid: known qdd from a_full on acc_known_idx, known tau on torque_known_idx.
        let h = &c["hybrid"];
        let acc: Vec<usize> = floats(&h["acc_known_idx"])
            .iter()
            .map(|&x| x as usize)
            .collect();
        let trq: Vec<usize> = floats(&h["torque_known_idx"])
            .iter()
            .map(|&x| x as usize)
            .collect();
        input += &format!(
            "{}\n",
            json!({"q": keyed(q, None), "qd": keyed(v, None),
                   "qdd": keyed(&h["a_full"], Some(&acc)), "tau": keyed(&h["tau_full"], Some(&trq))})
        );
        expected.push(("hybrid", ordered(&h["a_full"]), ordered(&h["tau_full"])));
    }
    let mut args = vec!["solve", urdf.as_str()];
    args.extend(method);
    let run = fgdyn(&args, &input);
    assert_eq!(run.code, 0, "{robot} {method:?}: {}", run.stderr);
    let lines = run.lines();
    assert_eq!(lines.len(), expected.len());
    for (k, (line, (kind, qdd, tau))) in lines.iter().zip(&expected).enumerate() {
        assert!(
            line.get("error").is_none(),
            "{robot} {method:?} case {k}: {line}"
        );
        let joints: Vec<&str> = line["joints"]
            .as_array()
            .unwrap()
            .iter()
            .map(|j| j.as_str().unwrap())
            .collect();
        assert_eq!(joints, ours);
        let c = &cases[k / 4];
        assert_eq!(
            floats(&line["q"]),
            ordered(&c["q"]),
            "{robot} {k} q echoed exactly"
        );
        assert_eq!(
            floats(&line["qd"]),
            ordered(&c["v"]),
            "{robot} {k} qd echoed exactly"
        );
        let what = format!("{robot} {method:?} case {} {kind}", k / 4);
        assert_close(&format!("{what} qdd"), &floats(&line["qdd"]), qdd, TOL);
        assert_close(&format!("{what} tau"), &floats(&line["tau"]), tau, TOL);
    }
}

#[test]
fn puma560_std() {
    check_robot("puma560_std");
}

#[test]
fn planar_rr() {
    check_robot("planar_rr");
}

#[test]
fn ur5() {
    check_robot("ur5");
}

#[test]
fn panda() {
    check_robot("panda");
}

#[test]
fn talos_reduced() {
    check_robot("talos_reduced");
}

#[test]
fn cases_file_and_gravity_flags() {
    let urdf = model("planar_rr.urdf");
    let still = r#"{"q": [0.3, -0.2], "qd": [0, 0], "qdd": [0, 0]}"#;
    let zero_g = r#"{"q": [0.3, -0.2], "qd": [0, 0], "qdd": [0, 0], "gravity": [0, 0, 0]}"#;
    let file = temp_file("gravity_cases.jsonl", &format!("{still}\n{zero_g}\n"));
    // Default gravity: torques hold the arm; per-case zero gravity: none.
    let run = ok(&["solve", &urdf, "--cases", &file]);
    let lines = run.lines();
    assert!(floats(&lines[0]["tau"]).iter().any(|t| t.abs() > 1.0));
    assert_eq!(floats(&lines[1]["tau"]), vec![0.0, 0.0]);
    // --gravity 0,0,0 applies to the first case; a case's own gravity overrides it.
    let strong = r#"{"q": [0.3, -0.2], "qd": [0, 0], "qdd": [0, 0], "gravity": [0, 0, -9.81]}"#;
    let run = fgdyn(
        &[
            "solve",
            &urdf,
            "--gravity",
            "0,0,0",
            "--method",
            "classic",
            "--cases",
            "-",
        ],
        &format!("{still}\n{strong}\n"),
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    let lines = run.lines();
    assert_eq!(floats(&lines[0]["tau"]), vec![0.0, 0.0]);
    let default = fgdyn(
        &["solve", &urdf, "--method", "classic"],
        &format!("{still}\n"),
    )
    .lines();
    assert_eq!(lines[1]["tau"], default[0]["tau"]);
    // Negative gravity value given with a leading minus.
    let run = fgdyn(
        &["solve", &urdf, "--gravity", "-9.81,0,0"],
        &format!("{still}\n"),
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    // A missing cases file: exit 1 naming the file.
    let run = fgdyn(&["solve", &urdf, "--cases", "/nonexistent/cases.jsonl"], "");
    assert_eq!(run.code, 1);
    assert!(
        run.stderr.contains("/nonexistent/cases.jsonl"),
        "{}",
        run.stderr
    );
}
