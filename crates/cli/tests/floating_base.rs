//! `--floating-base`: `fgdyn info --json` layout, `fgdyn solve --method classic` against
//! Pinocchio's free-flyer values (tests/reference/solo12_ff.json), input forms, per-case errors,
//! and the graph method's clear refusal.

mod common;
use common::{fgdyn, reference_dir};
use serde_json::{json, Value};

fn solo() -> String {
    reference_dir()
        .join("models/solo12.urdf")
        .display()
        .to_string()
}

fn reference() -> Value {
    fgdyn_testdata::reference_json("solo12_ff")
}

use fgdyn_testdata::floats;

fn close(what: &str, got: &Value, expected: &Value) {
    let (g, e) = (floats(got), floats(expected));
    assert_eq!(g.len(), e.len(), "{what}");
    for (k, (a, b)) in g.iter().zip(&e).enumerate() {
        assert!(
            (a - b).abs() <= 1e-9 * b.abs().max(1.0),
            "{what}[{k}]: {a} vs {b}"
        );
    }
}

#[test]
fn info_json_gives_the_layout() {
    let r = fgdyn(&["info", &solo(), "--json", "--floating-base"], "");
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: Value = serde_json::from_str(&r.stdout).unwrap();
    let reference = reference();
    assert_eq!(v["nq"], reference["nq"]);
    assert_eq!(v["nv"], reference["nv"]);
    let joints = v["joints"].as_array().unwrap();
    let names: Vec<&str> = joints.iter().map(|j| j["name"].as_str().unwrap()).collect();
    let expected: Vec<&str> = reference["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert_eq!(names, expected);
    assert_eq!(joints[0]["type"], "floating");
    assert_eq!(
        (joints[0]["nq"].clone(), joints[0]["nv"].clone()),
        (json!(7), json!(6))
    );
    assert_eq!(
        (joints[1]["idx_q"].clone(), joints[1]["idx_v"].clone()),
        (json!(7), json!(6))
    );
    assert_eq!(joints[12]["idx_v"], json!(17));
    assert_eq!(v["floating_base"]["body"], "base_link");
    // Fixed base: the offsets are the joint indices.
    let r = fgdyn(&["info", &solo(), "--json"], "");
    let v: Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(v["nq"], json!(12));
    assert_eq!(v["joints"][3]["idx_q"], json!(3));
    assert_eq!(v["floating_base"], Value::Null);
    let r = fgdyn(&["info", &solo(), "--floating-base"], "");
    assert!(
        r.stdout.contains("root_joint") && r.stdout.contains("nq = 19"),
        "{}",
        r.stdout
    );
}

/// Every method (classic, the graph under its default and other orderings) against
/// Pinocchio: inverse, forward and the reference's hybrid split.
#[test]
fn solve_matches_pinocchio_by_every_method() {
    let reference = reference();
    let mut input = String::new();
    for case in reference["cases"].as_array().unwrap() {
        let (q, v, a, tau) = (&case["q"], &case["v"], &case["a"], &case["tau"]);
        input += &format!("{}\n", json!({"q": q, "qd": v, "qdd": a}));
        input += &format!("{}\n", json!({"q": q, "qd": v, "tau": tau}));
        let hy = &case["hybrid"];
        let (mut qdd, mut t) = (vec![Value::Null; 18], vec![Value::Null; 18]);
        for k in hy["acc_known_idx"].as_array().unwrap() {
            let k = k.as_u64().unwrap() as usize;
            qdd[k] = hy["a_full"][k].clone();
        }
        for k in hy["torque_known_idx"].as_array().unwrap() {
            let k = k.as_u64().unwrap() as usize;
            t[k] = hy["tau_full"][k].clone();
        }
        input += &format!("{}\n", json!({"q": q, "qd": v, "qdd": qdd, "tau": t}));
    }
    let model = solo();
    let base = ["solve", model.as_str(), "--floating-base"];
    for extra in [
        &["--method", "classic"][..],
        &[],
        &["--ordering", "crba"],
        &["--ordering", "nd"],
        &["--ordering", "md"],
    ] {
        let args: Vec<&str> = base.iter().chain(extra).copied().collect();
        let r = fgdyn(&args, &input);
        assert_eq!(r.code, 0, "{args:?}: {}", r.stderr);
        check_lines(&reference, &r.lines());
    }
}

fn check_lines(reference: &Value, lines: &[Value]) {
    for (k, case) in reference["cases"].as_array().unwrap().iter().enumerate() {
        let (inv, fwd, hyb) = (&lines[3 * k], &lines[3 * k + 1], &lines[3 * k + 2]);
        assert_eq!(inv["joints"], reference["joint_names"]);
        close("tau_rnea", &inv["tau"], &case["tau_rnea"]);
        close("a_aba", &fwd["qdd"], &case["a_aba"]);
        close("hybrid qdd", &hyb["qdd"], &case["hybrid"]["a_full"]);
        close("hybrid tau", &hyb["tau"], &case["hybrid"]["tau_full"]);
        assert_eq!(inv["q"].as_array().unwrap().len(), 19);
    }
}

#[test]
fn objects_by_joint_name_and_per_case_errors() {
    let reference = reference();
    let case = &reference["cases"][0];
    let names = reference["joint_names"].as_array().unwrap();
    let by_name = |v: &Value, root: usize| -> Value {
        let v = v.as_array().unwrap();
        let mut m = serde_json::Map::new();
        m.insert("root_joint".into(), Value::Array(v[..root].to_vec()));
        for (k, n) in names.iter().enumerate().skip(1) {
            m.insert(n.as_str().unwrap().into(), v[root + k - 1].clone());
        }
        Value::Object(m)
    };
    let good = json!({"q": by_name(&case["q"], 7), "qd": by_name(&case["v"], 6),
                      "qdd": by_name(&case["a"], 6)});
    let mut q_short = case["q"].clone();
    q_short.as_array_mut().unwrap().remove(3);
    let mut q_bad = case["q"].clone();
    q_bad[6] = json!(case["q"][6].as_f64().unwrap() * 1.01);
    let mut root_short = good.clone();
    root_short["q"]["root_joint"] = json!([0, 0, 0, 0, 0, 1]);
    let mut half = case["a"].clone();
    half[2] = Value::Null;
    let input = [
        good.to_string(),
        json!({"q": q_short, "qd": case["v"], "qdd": case["a"]}).to_string(),
        json!({"q": q_bad, "qd": case["v"], "qdd": case["a"]}).to_string(),
        root_short.to_string(),
        json!({"q": case["q"], "qd": case["v"], "qdd": half}).to_string(),
        r#"{"q": [0,0,0,0,0,0,1,0,0,0,0,0,0,0,0,0,0,0,0], "qd": [1e400]}"#.to_string(),
    ]
    .join("\n");
    let r = fgdyn(
        &["solve", &solo(), "--floating-base", "--method", "classic"],
        &input,
    );
    assert_eq!(r.code, 2, "{}", r.stderr);
    let lines = r.lines();
    close("by name", &lines[0]["tau"], &case["tau_rnea"]);
    let msg = |k: usize| lines[k]["error"].as_str().unwrap().to_string();
    assert!(
        msg(1).contains("q has 18 entries, expected 19"),
        "{}",
        msg(1)
    );
    assert!(msg(2).contains("not a unit quaternion"), "{}", msg(2));
    assert!(
        msg(3).contains("q.root_joint must be an array of 7 numbers"),
        "{}",
        msg(3)
    );
    assert!(
        msg(4).contains("root_joint") && msg(4).contains("5 of its 6"),
        "{}",
        msg(4)
    );
    assert!(msg(5).starts_with("line 6: "), "{}", msg(5));
}

#[test]
fn commands_without_a_floating_base_refuse_it() {
    let model = solo();
    for (cmd, given) in [("forward", "--tau"), ("inverse", "--qdd")] {
        let args = [
            cmd,
            model.as_str(),
            "--floating-base",
            "--q",
            "0",
            "--qd",
            "0",
            given,
            "0",
        ];
        let r = fgdyn(&args, "");
        assert_eq!(r.code, 1, "{args:?}");
        assert!(r.stderr.contains("does not handle one yet"), "{}", r.stderr);
    }
}
