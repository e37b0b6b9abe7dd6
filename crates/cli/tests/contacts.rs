//! Rigid contacts in `fgdyn solve --method classic` (CONTRACT.md, "Contacts"): Solo-12 (four
//! point feet) and G1 (two 6d ankles) against Pinocchio's values (tests/reference/
//! solo12_contacts.json, g1_contacts.json), per-case `"contacts"` and `--contacts FILE`, a
//! fixed-base arm on a wall, per-case errors with the other cases solved, and the graph
//! method (the default) against the same references.

mod common;
use common::{fgdyn, reference_dir};
use serde_json::{json, Value};

fn urdf(name: &str) -> String {
    reference_dir()
        .join(format!("models/{name}"))
        .display()
        .to_string()
}

use fgdyn_testdata::reference_json as reference;

use fgdyn_testdata::floats;

/// ≤ 1e-9 absolute, or 1e-10 relative above 10 (the tolerance of `fgdyn_testdata`).
fn close(what: &str, got: &[f64], expected: &[f64]) -> f64 {
    assert_eq!(got.len(), expected.len(), "{what}");
    let mut worst = 0.0f64;
    for (k, (a, b)) in got.iter().zip(expected).enumerate() {
        let e = if b.abs() > 10.0 {
            (a - b).abs() / b.abs() * 10.0
        } else {
            (a - b).abs()
        };
        assert!(e <= 1e-9, "{what}[{k}]: {a} vs {b}");
        worst = worst.max((a - b).abs() / b.abs().max(1.0));
    }
    worst
}

/// A temporary file with `text`, removed on drop.
struct TempFile(std::path::PathBuf);

impl TempFile {
    fn new(name: &str, text: &str) -> TempFile {
        let path = std::env::temp_dir().join(format!("fgdyn-{}-{name}", std::process::id()));
        std::fs::write(&path, text).unwrap();
        TempFile(path)
    }
    fn path(&self) -> String {
        self.0.display().to_string()
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The reference's contacts in the case form, with `frame` chosen so that the output equals
/// Pinocchio's λ up to the [m; f] order: point contacts in world axes, 6d in link axes.
fn contacts_json(r: &Value) -> Value {
    let list: Vec<Value> = r["contacts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let frame = if c["type"] == "point" {
                "world"
            } else {
                "link"
            };
            json!({"link": c["link"], "type": c["type"], "frame": frame})
        })
        .collect();
    Value::Array(list)
}

/// Pinocchio's λ in our output form: per contact, a point's force, a 6d's [m; f].
fn wrenches(r: &Value, lam: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    let mut at = 0;
    for c in r["contacts"].as_array().unwrap() {
        if c["type"] == "point" {
            out.extend_from_slice(&lam[at..at + 3]);
            at += 3;
        } else {
            out.extend_from_slice(&lam[at + 3..at + 6]);
            out.extend_from_slice(&lam[at..at + 3]);
            at += 6;
        }
    }
    out
}

fn flat(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().flat_map(floats).collect()
}

/// Forward cases with the per-case `"contacts"`, inverse cases through `--contacts FILE`, by
/// the classical method, the graph (default) and the graph under `nd`.
fn check(name: &str, model: &str) {
    for method in [&["--method", "classic"][..], &[], &["--ordering", "nd"]] {
        check_method(name, model, method);
    }
}

fn check_method(name: &str, model: &str, method: &[&str]) {
    let r = reference(name);
    let contacts = contacts_json(&r);
    let cases = r["cases"].as_array().unwrap();
    let mut forward = String::new();
    let mut inverse = String::new();
    for c in cases {
        let mut tau = vec![0.0; 6];
        tau.extend(floats(&c["forward"]["tau"]));
        forward += &format!(
            "{}\n",
            json!({"q": c["q"], "qd": c["v"], "tau": tau, "contacts": contacts})
        );
        inverse += &format!(
            "{}\n",
            json!({"q": c["q"], "qd": c["v"], "qdd": c["inverse"]["a"]})
        );
    }
    let base: Vec<&str> = ["solve", model, "--floating-base"]
        .into_iter()
        .chain(method.iter().copied())
        .collect();
    let run = fgdyn(&base, &forward);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let mut worst = [0.0f64; 4];
    for (line, c) in run.lines().iter().zip(cases) {
        worst[0] = worst[0].max(close(
            "forward qdd",
            &floats(&line["qdd"]),
            &floats(&c["forward"]["a"]),
        ));
        let lam = floats(&c["forward"]["lam"]);
        worst[1] = worst[1].max(close(
            "forward wrenches",
            &flat(&line["contact_wrenches"]),
            &wrenches(&r, &lam),
        ));
    }
    let file = TempFile::new(&format!("{name}.json"), &contacts.to_string());
    let file_path = file.path();
    let args: Vec<&str> = base
        .iter()
        .copied()
        .chain(["--contacts", file_path.as_str()])
        .collect();
    let run = fgdyn(&args, &inverse);
    assert_eq!(run.code, 0, "{}", run.stderr);
    for (line, c) in run.lines().iter().zip(cases) {
        let tau = floats(&line["tau"]);
        assert!(tau[..6].iter().all(|&t| t == 0.0), "the root is unactuated");
        worst[2] = worst[2].max(close(
            "inverse tau",
            &tau[6..],
            &floats(&c["inverse"]["tau"]),
        ));
        let lam = floats(&c["inverse"]["lam"]);
        worst[3] = worst[3].max(close(
            "inverse wrenches",
            &flat(&line["contact_wrenches"]),
            &wrenches(&r, &lam),
        ));
        assert_eq!(
            line["contact_wrenches"].as_array().unwrap().len(),
            contacts.as_array().unwrap().len()
        );
    }
    eprintln!(
        "{name} via the CLI {method:?}: max error forward qdd {:.1e} wrenches {:.1e}, inverse tau {:.1e} wrenches {:.1e}",
        worst[0], worst[1], worst[2], worst[3]
    );
}

#[test]
fn solo12_four_point_feet_match_pinocchio() {
    check("solo12_contacts", &urdf("solo12.urdf"));
}

#[test]
fn g1_two_6d_ankles_match_pinocchio() {
    check("g1_contacts", &urdf("g1_29dof.urdf"));
}

#[test]
fn bad_contacts_are_per_case_errors() {
    let r = reference("solo12_contacts");
    let c = &r["cases"][0];
    let good =
        json!({"q": c["q"], "qd": c["v"], "qdd": c["inverse"]["a"], "contacts": contacts_json(&r)});
    let with = |contacts: Value| {
        json!({"q": c["q"], "qd": c["v"], "qdd": c["inverse"]["a"], "contacts": contacts})
            .to_string()
    };
    let mut sentinel = good.clone();
    sentinel["qd"][0] = json!(12345.678);
    let nonfinite = sentinel.to_string().replacen("12345.678", "1e999", 1);
    let lines = [
        good.to_string(),
        with(json!([{"link": "FL_FOT", "type": "point"}])),
        with(json!([{"link": "FL_FOOT", "type": "line"}])),
        with(json!([{"link": "FL_FOOT", "type": "point", "frame": "body"}])),
        with(json!({"link": "FL_FOOT", "type": "point"})),
        with(json!([{"link": "FL_FOOT", "type": "point", "force": [0, 0, 1]}])),
        nonfinite,
        good.to_string(),
    ];
    for method in ["classic", "graph"] {
        bad_lines_by(method, &lines);
    }
}

/// The per-case errors of [`bad_contacts_are_per_case_errors`] by one method.
fn bad_lines_by(method: &str, lines: &[String]) {
    let solo = urdf("solo12.urdf");
    let args = [
        "solve",
        solo.as_str(),
        "--floating-base",
        "--method",
        method,
    ];
    let run = fgdyn(&args, &lines.join("\n"));
    assert_eq!(run.code, 2, "{}", run.stderr);
    let out = run.lines();
    assert_eq!(out.len(), lines.len());
    assert!(out[0]["contact_wrenches"].is_array() && out[7]["contact_wrenches"].is_array());
    let msg = |k: usize| out[k]["error"].as_str().unwrap_or("").to_string();
    for (k, want) in [
        (
            1,
            "line 2: contacts[0].link: robot \"solo\" has no link named \"FL_FOT\" (links: ",
        ),
        (
            2,
            "line 3: contacts[0].type must be \"point\" or \"6d\", got \"line\"",
        ),
        (
            3,
            "line 4: contacts[0].frame must be \"link\" or \"world\", got \"body\"",
        ),
        (4, "line 5: contacts must be an array"),
        (5, "line 6: contacts[0]: unknown field \"force\""),
        (6, "line 7: "),
    ] {
        assert!(msg(k).starts_with(want), "line {}: {}", k + 1, msg(k));
    }
    assert!(
        msg(6).contains("not finite") || msg(6).contains("number"),
        "{}",
        msg(6)
    );
    assert!(
        run.stderr.contains("6 of 8 cases failed (first at line 2)"),
        "{}",
        run.stderr
    );
}

/// Hybrid with a q̈-known root (Pinocchio's forward a) and τ-known joints, and with the root
/// τ-known: both give Pinocchio's forward solution (`--method classic`: the first needs the
/// minimum-norm rule, which the graph's hybrid dynamics with contacts refuses).
#[test]
fn hybrid_with_contacts_matches_pinocchio_forward() {
    let r = reference("solo12_contacts");
    let c = &r["cases"][0];
    let mut tau = vec![Value::Null; 6];
    tau.extend(c["forward"]["tau"].as_array().unwrap().iter().cloned());
    let mut qdd: Vec<Value> = c["forward"]["a"].as_array().unwrap()[..6].to_vec();
    qdd.extend(vec![Value::Null; 12]);
    let root_qdd =
        json!({"q": c["q"], "qd": c["v"], "qdd": qdd, "tau": tau, "contacts": contacts_json(&r)});
    // The front-left leg q̈-known, the root (0) and the other legs τ-known.
    let a_ref = c["forward"]["a"].as_array().unwrap();
    let mut qdd = vec![Value::Null; 18];
    qdd[6..9].clone_from_slice(&a_ref[6..9]);
    let mut tau: Vec<Value> = vec![json!(0.0); 6];
    tau.extend(vec![Value::Null; 3]);
    tau.extend(c["forward"]["tau"].as_array().unwrap()[3..].iter().cloned());
    let hybrid =
        json!({"q": c["q"], "qd": c["v"], "qdd": qdd, "tau": tau, "contacts": contacts_json(&r)});
    let run = fgdyn(
        &[
            "solve",
            &urdf("solo12.urdf"),
            "--floating-base",
            "--method",
            "classic",
        ],
        &format!("{root_qdd}\n{hybrid}\n"),
    );
    assert_eq!(run.code, 0, "{}", run.stderr);
    let mut want_tau = vec![0.0; 6];
    want_tau.extend(floats(&c["forward"]["tau"]));
    let lam = floats(&c["forward"]["lam"]);
    for line in run.lines() {
        close(
            "hybrid qdd",
            &floats(&line["qdd"]),
            &floats(&c["forward"]["a"]),
        );
        close("hybrid tau", &floats(&line["tau"]), &want_tau);
        close(
            "hybrid wrenches",
            &flat(&line["contact_wrenches"]),
            &wrenches(&r, &lam),
        );
    }
}

/// A UR5 (fixed base) holding its tool on a wall: forward and hybrid dynamics give the wall's
/// force; a contact on the world link is an error; the graph method agrees with classic.
#[test]
fn fixed_base_arm_on_a_wall_and_refusals() {
    let ur5 = urdf("ur5.urdf");
    let q = [0.3, -1.2, 1.5, -0.8, 1.4, 0.2];
    let zeros = [0.0; 6];
    let tool = json!([{"link": "tool0", "type": "point", "frame": "world"}]);
    let lines = [
        json!({"q": q, "qd": zeros, "tau": [1, -2, 0.5, 0.3, -0.2, 0.1], "contacts": tool}),
        json!({"q": q, "qd": zeros, "qdd": zeros, "contacts": [{"link": "world", "type": "6d"}]}),
        json!({"q": q, "qd": zeros, "qdd": [0, null, null, 0, null, null],
               "tau": [null, 1, -2, null, 0.3, 0.1], "contacts": tool}),
        json!({"q": q, "qd": zeros, "qdd": zeros, "contacts": []}),
    ];
    let text: Vec<String> = lines.iter().map(Value::to_string).collect();
    let run = fgdyn(&["solve", &ur5, "--method", "classic"], &text.join("\n"));
    assert_eq!(run.code, 2, "{}", run.stderr);
    let out = run.lines();
    let w = out[0]["contact_wrenches"].as_array().unwrap();
    assert_eq!((w.len(), w[0].as_array().unwrap().len()), (1, 3));
    assert_eq!(floats(&out[0]["tau"]), vec![1.0, -2.0, 0.5, 0.3, -0.2, 0.1]);
    let e = out[1]["error"].as_str().unwrap();
    assert!(
        e.contains("contacts[0].link: link \"world\" is fixed to the world"),
        "{e}"
    );
    // Hybrid: q̈ of joints 1 and 4 given, the wrench follows; the given values are echoed.
    assert_eq!(out[2]["contact_wrenches"].as_array().unwrap().len(), 1);
    let (a, t) = (floats(&out[2]["qdd"]), floats(&out[2]["tau"]));
    assert_eq!(
        (a[0], a[3], t[1], t[2], t[4], t[5]),
        (0.0, 0.0, 1.0, -2.0, 0.3, 0.1)
    );
    assert!(out[3].get("contact_wrenches").is_none() && out[3]["tau"].is_array());
    // Inverse on a fixed base: zero wrenches, tau = RNEA (the same line without contacts).
    let with = json!({"q": q, "qd": zeros, "qdd": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]});
    let mut contacted = with.clone();
    contacted["contacts"] = json!([{"link": "tool0", "type": "6d"}]);
    let run = fgdyn(
        &["solve", &ur5, "--method", "classic"],
        &format!("{with}\n{contacted}\n"),
    );
    let out = run.lines();
    let e = out[1]["error"].as_str().unwrap_or("");
    // That qdd moves the tool: refused, naming the contact.
    assert!(e.contains("not consistent with contact \"tool0\""), "{e}");
    // The graph method (the default) gives the classical answers, line by line, and refuses
    // the same impossible motion.
    let classic = fgdyn(&["solve", &ur5, "--method", "classic"], &text.join("\n")).lines();
    let graph = fgdyn(&["solve", &ur5], &text.join("\n")).lines();
    for (k, (c, g)) in classic.iter().zip(&graph).enumerate() {
        match c.get("error") {
            Some(e) => assert_eq!(Some(e), g.get("error"), "line {k}"),
            None => {
                for key in ["qdd", "tau"] {
                    close(
                        &format!("line {k} {key}"),
                        &floats(&g[key]),
                        &floats(&c[key]),
                    );
                }
                if let Some(w) = c.get("contact_wrenches") {
                    close(
                        &format!("line {k} wrenches"),
                        &flat(&g["contact_wrenches"]),
                        &flat(w),
                    );
                }
            }
        }
    }
    let run = fgdyn(&["solve", &ur5], &format!("{with}\n{contacted}\n"));
    let out = run.lines();
    let e = out[1]["error"].as_str().unwrap_or("");
    assert!(
        e.contains("contact tool0") && e.contains("not consistent"),
        "{e}"
    );
}

#[test]
fn contacts_file_errors_stop_before_any_case() {
    let solo = urdf("solo12.urdf");
    let bad = TempFile::new(
        "bad-contacts.json",
        r#"[{"link": "FL_FOOT", "type": "point"}, {"link": "nope", "type": "6d"}]"#,
    );
    let run = fgdyn(
        &[
            "solve",
            &solo,
            "--floating-base",
            "--method",
            "classic",
            "--contacts",
            &bad.path(),
        ],
        "",
    );
    assert_eq!(run.code, 1);
    assert!(
        run.stderr.contains(&format!(
            "{}: contacts[1].link: robot \"solo\" has no link named \"nope\"",
            bad.path()
        )),
        "{}",
        run.stderr
    );
    let run = fgdyn(
        &[
            "solve",
            &solo,
            "--method",
            "classic",
            "--contacts",
            "/nonexistent/contacts.json",
        ],
        "",
    );
    assert_eq!(run.code, 1);
    assert!(
        run.stderr.contains("cannot read the contacts file"),
        "{}",
        run.stderr
    );
}

/// Models with loop-closing joints do not take contacts yet: `--contacts` stops the command.
#[test]
fn loops_refuse_contacts() {
    let file = TempFile::new(
        "loop-contacts.json",
        r#"[{"link": "coupler", "type": "point"}]"#,
    );
    let run = fgdyn(
        &["solve", &urdf("fourbar.sdf"), "--contacts", &file.path()],
        "",
    );
    assert_eq!(run.code, 1);
    assert!(
        run.stderr
            .contains("contacts on models with loop-closing joints are not supported yet"),
        "{}",
        run.stderr
    );
}
