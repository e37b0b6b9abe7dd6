//! `fgdyn info` and `fgdyn solve` on a model with a loop-closing joint — fourbar.sdf, and the
//! same mechanism as fourbar_tree.urdf with `--loops fourbar_loop.json` — against Pinocchio's
//! constrained dynamics (tests/reference/fourbar.json, convention `M a + h = τ + Jᵀλ`,
//! `J = J_p1 − J_p2`: `λ` acts on the coupler at p1, `−λ` on the rocker), and against each other.
//!
//! Longer than our ~800-line rule on purpose: one end-to-end test per command and option on the
//! same two models and their shared fixtures, read as a list.

mod common;
use common::*;
use serde_json::{json, Value};

const TOL: f64 = 1e-9;

fn sdf() -> String {
    reference_dir()
        .join("models/fourbar.sdf")
        .display()
        .to_string()
}

/// The two forms of the fourbar.
#[derive(Clone, Copy, Debug)]
enum Form {
    /// fourbar.sdf (jC closes the loop in the file).
    Sdf,
    /// fourbar_tree.urdf --loops fourbar_loop.json.
    UrdfLoops,
}
const FORMS: [Form; 2] = [Form::Sdf, Form::UrdfLoops];

fn models_dir(file: &str) -> String {
    reference_dir()
        .join("models")
        .join(file)
        .display()
        .to_string()
}

/// The model argument, then `--loops FILE` for the URDF form.
fn model_args(form: Form) -> Vec<String> {
    match form {
        Form::Sdf => vec![sdf()],
        Form::UrdfLoops => vec![
            models_dir("fourbar_tree.urdf"),
            "--loops".into(),
            models_dir("fourbar_loop.json"),
        ],
    }
}

/// `fgdyn CMD MODEL [--loops FILE] extra..`.
fn run_on(form: Form, cmd: &str, extra: &[&str], stdin: &str) -> Run {
    let model = model_args(form);
    let mut args = vec![cmd];
    args.extend(model.iter().map(String::as_str));
    args.extend(extra);
    fgdyn(&args, stdin)
}

fn obj(names: &[&str], v: &[f64]) -> Value {
    let mut m = serde_json::Map::new();
    for (n, x) in names.iter().zip(v) {
        m.insert(n.to_string(), json!(x));
    }
    Value::Object(m)
}

fn cases() -> (Vec<String>, Vec<Value>) {
    let r = reference("fourbar");
    let names: Vec<String> = r["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap().to_string())
        .collect();
    (names, r["cases"].as_array().unwrap().clone())
}

fn solve(lines: &[Value], extra: &[&str]) -> Run {
    solve_on(Form::Sdf, lines, extra)
}

fn solve_on(form: Form, lines: &[Value], extra: &[&str]) -> Run {
    let text: String = lines.iter().map(|l| format!("{l}\n")).collect();
    run_on(form, "solve", extra, &text)
}

#[test]
fn info_shows_the_loop_joint_and_the_mobility() {
    for form in FORMS {
        info_case(form);
    }
    // A tree model gets no new keys.
    let urdf = reference_dir().join("models/fourbar_tree.urdf");
    let run = ok(&["info", urdf.to_str().unwrap(), "--json"]);
    let info: Value = serde_json::from_str(&run.stdout).unwrap();
    assert!(info.get("loop_joints").is_none() && info.get("mobility").is_none());
}

fn info_case(form: Form) {
    let run = run_on(form, "info", &[], "");
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert!(run.stdout.contains("loop-closing joints"), "{}", run.stdout);
    let line = run.stdout.lines().find(|l| l.contains(" jC ")).unwrap();
    for w in ["revolute", "coupler", "rocker"] {
        assert!(line.contains(w), "{line}");
    }
    assert!(
        run.stdout
            .contains("mechanism degrees of freedom (mobility): 1"),
        "{}",
        run.stdout
    );
    let run = run_on(form, "info", &["--json"], "");
    assert_eq!(run.code, 0, "{form:?}: {}", run.stderr);
    let info: Value = serde_json::from_str(&run.stdout).unwrap();
    assert_eq!(info["dof"], 3);
    assert_eq!(info["mobility"], 1);
    assert_eq!(
        info["loop_joints"],
        json!([{"index": 3, "name": "jC", "type": "revolute", "axis": [0.0, 1.0, 0.0],
                "parent_link": "coupler", "child_link": "rocker"}])
    );
    let names: Vec<&Value> = info["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| &j["name"])
        .collect();
    assert_eq!(names, [&json!("jA"), &json!("jB"), &json!("jD")]);
}

#[test]
fn forward_matches_pinocchio() {
    for form in FORMS {
        forward_case(form);
    }
}

fn forward_case(form: Form) {
    let (names, cases) = cases();
    let n: Vec<&str> = names.iter().map(String::as_str).collect();
    let lines: Vec<Value> = cases
        .iter()
        .map(|c| {
            let mut tau = obj(&n, &floats(&c["forward"]["tau"]));
            tau["jC"] = json!(0.0);
            json!({"q": obj(&n, &floats(&c["q"])), "qd": obj(&n, &floats(&c["v"])), "tau": tau})
        })
        .collect();
    let run = solve_on(form, &lines, &[]);
    assert_eq!(run.code, 0, "{form:?}: {}\n{}", run.stdout, run.stderr);
    assert_eq!(run.lines().len(), cases.len());
    for (k, (out, c)) in run.lines().iter().zip(&cases).enumerate() {
        assert_eq!(out["joints"], json!(["jA", "jB", "jD", "jC"]));
        let order: Vec<usize> = n
            .iter()
            .map(|name| ["jA", "jB", "jD"].iter().position(|x| x == name).unwrap())
            .collect();
        let qdd = floats(&out["qdd"]);
        let a = floats(&c["forward"]["a"]);
        for (i, &o) in order.iter().enumerate() {
            assert!(
                (qdd[o] - a[i]).abs() <= TOL,
                "case {k} qdd {}: {} vs {}",
                n[i],
                qdd[o],
                a[i]
            );
        }
        assert_eq!(floats(&out["tau"])[3], 0.0);
        // The wrench on the rocker (child side): force = −λ in world x, z; no y force; the
        // passive revolute jC transmits no moment about y at its own point.
        let w = floats(&out["loop_wrenches"]["jC"]);
        let lam = floats(&c["forward"]["lam"]);
        assert!(
            (w[3] + lam[0]).abs() <= TOL,
            "case {k}: fx {} vs {}",
            w[3],
            -lam[0]
        );
        assert!(
            (w[5] + lam[1]).abs() <= TOL,
            "case {k}: fz {} vs {}",
            w[5],
            -lam[1]
        );
        assert!(
            w[4].abs() <= TOL && w[0].abs() <= TOL && w[2].abs() <= TOL,
            "{w:?}"
        );
    }
}

fn inverse_line(n: &[&str], c: &Value, full_state: bool) -> Value {
    let q = floats(&c["q"]);
    let v = floats(&c["v"]);
    let a = floats(&c["inverse"]["a"]);
    let ja = n.iter().position(|x| *x == "jA").unwrap();
    let (q, qd) = if full_state {
        (obj(n, &q), obj(n, &v))
    } else {
        (json!({"jA": q[ja]}), json!({"jA": v[ja]}))
    };
    json!({"q": q, "qd": qd, "qdd": {"jA": a[ja]}, "tau": {"jB": 0, "jD": 0, "jC": 0}})
}

fn check_inverse(run: &Run, n: &[&str], cases: &[Value], check_state: bool) {
    assert_eq!(run.code, 0, "{}\n{}", run.stdout, run.stderr);
    assert_eq!(run.lines().len(), cases.len());
    let ours = ["jA", "jB", "jD"];
    for (k, (out, c)) in run.lines().iter().zip(cases).enumerate() {
        assert_eq!(c["inverse"]["actuated_idx"], json!([0]));
        assert_eq!(n[0], "jA");
        let tau = floats(&out["tau"]);
        let t = floats(&c["inverse"]["tau_actuated"])[0];
        assert!(
            (tau[0] - t).abs() <= TOL,
            "case {k}: tau jA {} vs {t}",
            tau[0]
        );
        assert_eq!(&tau[1..], &[0.0, 0.0, 0.0]);
        let (qdd, a) = (floats(&out["qdd"]), floats(&c["inverse"]["a"]));
        for (i, name) in n.iter().enumerate() {
            let o = ours.iter().position(|x| x == name).unwrap();
            assert!((qdd[o] - a[i]).abs() <= TOL, "case {k} qdd {name}");
            if check_state {
                let (q, qd) = (floats(&out["q"]), floats(&out["qd"]));
                let (rq, rv) = (floats(&c["q"]), floats(&c["v"]));
                assert!(
                    (q[o] - rq[i]).abs() <= TOL,
                    "case {k} q {name}: {} vs {}",
                    q[o],
                    rq[i]
                );
                assert!((qd[o] - rv[i]).abs() <= TOL, "case {k} qd {name}");
            }
        }
    }
}

#[test]
fn inverse_matches_pinocchio() {
    let (names, cases) = cases();
    let n: Vec<&str> = names.iter().map(String::as_str).collect();
    let lines: Vec<Value> = cases.iter().map(|c| inverse_line(&n, c, true)).collect();
    for form in FORMS {
        for extra in [&[][..], &["--ordering", "natural"], &["--ordering", "amd"]] {
            check_inverse(&solve_on(form, &lines, extra), &n, &cases, true);
        }
    }
}

#[test]
fn omitted_dependent_state_is_assembled() {
    let (names, cases) = cases();
    let n: Vec<&str> = names.iter().map(String::as_str).collect();
    let lines: Vec<Value> = cases.iter().map(|c| inverse_line(&n, c, false)).collect();
    check_inverse(&solve(&lines, &[]), &n, &cases, true);
    // Array form with nulls for the omitted joints, loop joint last.
    let c = &cases[0];
    let (q, v, a) = (floats(&c["q"]), floats(&c["v"]), floats(&c["inverse"]["a"]));
    let line = json!({"q": [q[0], null, null, null], "qd": [v[0], null, null],
                      "qdd": [a[0], null, null, null], "tau": [null, 0, 0, 0]});
    check_inverse(&solve(&[line], &[]), &n, &cases[..1], true);
}

#[test]
fn inconsistent_states_are_errors_naming_the_loop() {
    let (names, cases) = cases();
    let n: Vec<&str> = names.iter().map(String::as_str).collect();
    let c = &cases[0];
    let good = inverse_line(&n, c, true);
    let mut bad_q = good.clone();
    bad_q["q"]["jB"] = json!(floats(&c["q"])[1] + 0.01);
    let mut bad_qd = good.clone();
    bad_qd["qd"]["jD"] = json!(floats(&c["v"])[2] + 0.01);
    let mut bad_loop_q = good.clone();
    bad_loop_q["q"]["jC"] = json!(1.0);
    // No assembly: the crank angle alone with a ground link too long for the rest is fine, but
    // fixing jA and jD far apart leaves jB without a solution.
    let no_assembly = json!({"q": {"jA": 0.0, "jD": 3.0}, "qd": {"jA": 0.0},
                             "qdd": {"jA": 0.0}, "tau": {"jB": 0, "jD": 0, "jC": 0}});
    // A loop joint takes a known τ or a known q̈ like a tree joint, but not both.
    let mut loop_qdd = good.clone();
    loop_qdd["qdd"]["jC"] = json!(0.0);
    let run = solve(
        &[good, bad_q, bad_qd, bad_loop_q, no_assembly, loop_qdd],
        &[],
    );
    assert_eq!(run.code, 2, "{}", run.stdout);
    let lines = run.lines();
    assert!(lines[0].get("error").is_none(), "{}", lines[0]);
    let msg = |i: usize| lines[i]["error"].as_str().unwrap().to_string();
    let starts = [
        "line 2: loop joint \"jC\": the given q violate the loop closure",
        "line 3: loop joint \"jC\": the given qd violate the loop closure",
        "line 4: loop joint \"jC\": the given q = 1",
        "line 5: loop joint \"jC\": cannot assemble the state",
    ];
    for (i, start) in starts.iter().enumerate() {
        assert!(msg(i + 1).starts_with(start), "{}", msg(i + 1));
    }
    assert!(
        msg(5).contains("joint 3 (\"jC\"): both qdd and tau are given"),
        "{}",
        msg(5)
    );
    assert!(
        run.stderr.contains("5 of 6 cases failed (first at line 2)"),
        "{}",
        run.stderr
    );
    // The classic method solves trees only.
    let run = solve(&[], &["--method", "classic"]);
    assert_eq!(run.code, 1);
    assert!(run.stderr.contains("loop-closing joints"), "{}", run.stderr);
}

#[test]
fn assembly_follows_the_branch_of_the_model_configuration() {
    // Far from q = 0 the crank is reached by continuation: the rocker angle jD moves
    // continuously (no jump to the crossed branch), and the solved state is closed: given
    // back in full, it is accepted and gives the same torques.
    let angles = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0];
    let lines: Vec<Value> = angles
        .iter()
        .map(|a| {
            json!({"q": {"jA": a}, "qd": {"jA": 1.0}, "qdd": {"jA": 0.5},
                   "tau": {"jB": 0, "jD": 0, "jC": 0}})
        })
        .collect();
    let run = solve(&lines, &[]);
    assert_eq!(run.code, 0, "{}\n{}", run.stdout, run.stderr);
    let outs = run.lines();
    let jd: Vec<f64> = outs.iter().map(|o| floats(&o["q"])[2]).collect();
    for w in jd.windows(2) {
        assert!((w[1] - w[0]).abs() < 0.6, "jD jumps: {jd:?}");
    }
    let full: Vec<Value> = outs
        .iter()
        .map(|o| {
            let (q, qd) = (floats(&o["q"]), floats(&o["qd"]));
            json!({"q": q, "qd": qd, "qdd": [0.5, null, null, null], "tau": [null, 0, 0, 0]})
        })
        .collect();
    let again = solve(&full, &[]);
    assert_eq!(again.code, 0, "{}\n{}", again.stdout, again.stderr);
    for (a, b) in outs.iter().zip(again.lines()) {
        assert_close("tau", &floats(&b["tau"]), &floats(&a["tau"]), 1e-9);
        assert_close("q", &floats(&b["q"]), &floats(&a["q"]), 0.0);
    }
}

#[test]
fn every_command_takes_loops_and_reads_sdf_trees() {
    let model = sdf();
    // `explain` reports the loop graph: its factor graph with the loop factors, every ordering.
    let run = ok(&["explain", &model, "--problem", "forward"]);
    for part in [
        "closed-loop forward dynamics",
        "closure",
        "jC: τ known",
        "ordering-select",
    ] {
        assert!(run.stdout.contains(part), "explain lacks {part}");
    }
    // `bench` times the closed mechanism under every ordering, checked against the first.
    let problem = [
        "--problem",
        "forward",
        "--reps",
        "3",
        "--orderings",
        "aba,colamd",
    ];
    let run = ok(&[&["bench", model.as_str()][..], &problem].concat());
    assert!(
        run.stdout.contains("closed-loop forward dynamics")
            && run.stdout.contains("closed loops (jC)")
            && run.stdout.contains("check: graph vs ordering aba"),
        "{}",
        run.stdout
    );
    // `graph` draws the loop graph: the loop wrench, the closure and the planar wrench factor.
    for (problem, soft) in [("forward", false), ("inverse", true)] {
        let run = ok(&["graph", &model, "--problem", problem, "--format", "dot"]);
        assert!(
            run.stdout.contains("with 1 closed loop (jC)"),
            "{}",
            run.stdout
        );
        assert!(run.stdout.contains("Floop[1] (loop joint"));
        assert!(run.stdout.contains("planar wrench factor"));
        // fourbar.sdf has no effort limits: inverse dynamics actuates all (minimum norm).
        assert_eq!(run.stdout.contains("minimum norm"), soft, "{problem}");
    }
    // `dag` and `tree` draw the elimination of the loop graph: every conditional an edge group,
    // every clique a box.
    let plan = fgdyn(&["plan", &model, "--problem", "forward", "--json"], "");
    let pv: Value = serde_json::from_str(plan.stdout.trim()).unwrap();
    let edges: usize = (pv["conditionals"].as_array().unwrap().iter())
        .map(|c| c["parents"].as_array().unwrap().len())
        .sum();
    let dag = fgdyn(
        &["dag", &model, "--problem", "forward", "--format", "dot"],
        "",
    );
    assert_eq!(dag.code, 0, "{}", dag.stderr);
    assert!(dag
        .stdout
        .contains("with 1 closed loop (jC), ordering colamd"));
    assert_eq!(dag.stdout.matches(" -> ").count(), edges, "{}", dag.stdout);
    let tree = fgdyn(
        &["tree", &model, "--problem", "forward", "--format", "dot"],
        "",
    );
    assert_eq!(tree.code, 0, "{}", tree.stderr);
    let cliques = pv["cliques"].as_array().unwrap().len();
    assert_eq!(tree.stdout.matches("class=\"clique\"").count(), cliques);
    // `matrix`: A with the loop factors named, R with one block row per conditional.
    let a = fgdyn(&["matrix", &model, "--problem", "forward"], "");
    assert_eq!(a.code, 0, "{}", a.stderr);
    for label in ["closure", "planar", "torque\u{2097}", "(6) wrench"] {
        assert!(a.stdout.contains(label), "matrix lacks {label}");
    }
    let r = fgdyn(
        &[
            "matrix",
            &model,
            "--problem",
            "forward",
            "--filled",
            "--format",
            "dot",
        ],
        "",
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(r.stdout.matches(" |</").count(), 11, "{}", r.stdout);
    let run = fgdyn(
        &["dag", &model, "--problem", "forward", "--steps", "/tmp"],
        "",
    );
    assert_eq!(run.code, 1);
    assert!(run.stderr.contains("--steps"), "{}", run.stderr);
    // `algorithm`: one line per conditional, the plan's flops in the total.
    let alg = fgdyn(&["algorithm", &model, "--problem", "forward"], "");
    assert_eq!(alg.code, 0, "{}", alg.stderr);
    assert!(alg
        .stdout
        .contains("with 1 closed loop (jC) by back-substitution, ordering colamd"));
    let n_lines = alg.stdout.lines().filter(|l| l.contains(" ← ")).count();
    assert_eq!(n_lines, pv["conditionals"].as_array().unwrap().len());
    let total = format!("{} lines, {} flops", n_lines, pv["flops"]);
    assert!(alg.stdout.contains(&total), "{total}: {}", alg.stdout);
    // `plan --json` of forward dynamics under `ordering`, and its elimination order.
    let plan_forward = |ordering: &str| {
        let args = [
            "plan",
            &model,
            "--problem",
            "forward",
            "--ordering",
            ordering,
        ];
        let v = json_ok(&[&args[..], &["--json"]].concat());
        let order: Vec<String> = (v["ordering"].as_array().unwrap().iter())
            .map(|x| x.as_str().unwrap().to_string())
            .collect();
        (v, order)
    };
    // `plan` eliminates the loop graph under generic orderings; tree orderings are refused.
    for ordering in ["colamd", "md", "nd", "natural"] {
        let (v, order) = plan_forward(ordering);
        // 3 × (V̇, F, q̈) + Floop + qdd_loop, each once.
        assert_eq!(order.len(), 11, "{order:?}");
        assert!(order.iter().any(|x| x == "Floop[1]") && order.iter().any(|x| x == "qdd_loop[1]"));
        assert_eq!(v["conditionals"].as_array().unwrap().len(), 11);
    }
    let run = ok(&["plan", &model, "--problem", "inverse"]);
    let summary = "loop joints jC; mobility 1; redundant actuation";
    assert!(run.stdout.contains(summary), "{}", run.stdout);
    // The named orderings apply to loops: the tree variables as for a tree, the loop ones last.
    let (_, order) = plan_forward("aba");
    assert_eq!(
        order[..4],
        ["F[3]", "Vdot[3]", "qdd[3]", "F[2]"],
        "{order:?}"
    );
    assert_eq!(order[9..], ["Floop[1]", "qdd_loop[1]"], "{order:?}");
    // An SDF tree works with every command; it agrees with the classical method.
    let rr = reference_dir()
        .join("models/gtdynamics/simple_rr.sdf")
        .display()
        .to_string();
    let line = json!({"q": [0.3, -0.2], "qd": [0.1, 0.5], "qdd": [1.0, -1.0]}).to_string();
    let graph = fgdyn(&["solve", &rr], &line);
    let classic = fgdyn(&["solve", &rr, "--method", "classic"], &line);
    assert_eq!(
        (graph.code, classic.code),
        (0, 0),
        "{} {}",
        graph.stderr,
        classic.stderr
    );
    let tau = |r: &Run| -> Vec<f64> {
        let v: Value = serde_json::from_str(r.stdout.trim()).unwrap();
        v["tau"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    for (a, b) in tau(&graph).iter().zip(tau(&classic)) {
        assert!((a - b).abs() <= TOL, "{a} vs {b}");
    }
    ok(&["plan", &rr, "--problem", "inverse", "--json"]);
}

/// Largest difference between two output lines (same keys, same strings, numbers compared),
/// relative above 1.
fn line_diff(a: &Value, b: &Value) -> f64 {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            (x - y).abs() / y.abs().max(1.0)
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{a} vs {b}");
            x.iter()
                .zip(y)
                .map(|(x, y)| line_diff(x, y))
                .fold(0.0, f64::max)
        }
        (Value::Object(x), Value::Object(y)) => {
            let keys = |m: &serde_json::Map<String, Value>| m.keys().cloned().collect::<Vec<_>>();
            assert_eq!(keys(x), keys(y), "{a} vs {b}");
            x.iter()
                .map(|(k, v)| line_diff(v, &y[k]))
                .fold(0.0, f64::max)
        }
        _ => {
            assert_eq!(a, b);
            0.0
        }
    }
}

#[test]
fn urdf_with_loops_gives_the_sdf_outputs() {
    let (names, cases) = cases();
    let n: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut lines: Vec<Value> = Vec::new();
    for c in &cases {
        let mut tau = obj(&n, &floats(&c["forward"]["tau"]));
        tau["jC"] = json!(0.0);
        lines.push(
            json!({"q": obj(&n, &floats(&c["q"])), "qd": obj(&n, &floats(&c["v"])),
                          "tau": tau}),
        );
        lines.push(inverse_line(&n, c, true));
        lines.push(inverse_line(&n, c, false));
    }
    for a in [0.5, 1.5, 3.0] {
        lines.push(
            json!({"q": {"jA": a}, "qd": {"jA": 1.0}, "qdd": {"jA": 0.5},
                          "tau": {"jB": 0, "jD": 0, "jC": 0}, "gravity": [0, 0, -1]}),
        );
    }
    // Bad cases give the same messages.
    let mut bad_q = inverse_line(&n, &cases[0], true);
    bad_q["q"]["jB"] = json!(floats(&cases[0]["q"])[1] + 0.01);
    lines.push(bad_q);
    lines.push(json!({"q": {"jA": 0.0, "jD": 3.0}, "qd": {"jA": 0.0},
                      "qdd": {"jA": 0.0}, "tau": {"jB": 0, "jD": 0, "jC": 0}}));
    for extra in [&[][..], &["--ordering", "nd"]] {
        let sdf = solve_on(Form::Sdf, &lines, extra);
        let urdf = solve_on(Form::UrdfLoops, &lines, extra);
        assert_eq!(
            (sdf.code, urdf.code),
            (2, 2),
            "{}\n{}",
            sdf.stderr,
            urdf.stderr
        );
        assert_eq!(sdf.stderr, urdf.stderr);
        let (a, b) = (sdf.lines(), urdf.lines());
        assert_eq!(a.len(), lines.len());
        assert_eq!(b.len(), lines.len());
        let mut worst = 0.0f64;
        for (x, y) in a.iter().zip(&b) {
            worst = worst.max(line_diff(y, x));
        }
        eprintln!("solve {extra:?}: urdf --loops vs sdf: worst difference {worst:.3e}");
        assert!(worst <= TOL, "{worst}");
    }
    // Against Pinocchio: q̈ of forward dynamics, τ of jA of inverse dynamics, λ.
    let out = solve_on(Form::UrdfLoops, &lines[..3 * cases.len()], &[]).lines();
    let mut worst = 0.0f64;
    for (k, c) in cases.iter().enumerate() {
        let (fwd, inv) = (&out[3 * k], &out[3 * k + 1]);
        let qdd = floats(&fwd["qdd"]);
        for (i, a) in floats(&c["forward"]["a"]).iter().enumerate() {
            let o = ["jA", "jB", "jD"].iter().position(|x| *x == n[i]).unwrap();
            worst = worst.max((qdd[o] - a).abs());
        }
        let w = floats(&fwd["loop_wrenches"]["jC"]);
        let lam = floats(&c["forward"]["lam"]);
        worst = worst.max((w[3] + lam[0]).abs()).max((w[5] + lam[1]).abs());
        let t = floats(&c["inverse"]["tau_actuated"])[0];
        worst = worst.max((floats(&inv["tau"])[0] - t).abs());
    }
    eprintln!("solve: urdf --loops vs Pinocchio: worst difference {worst:.3e}");
    assert!(worst <= TOL, "{worst}");
}

#[test]
fn bad_loops_files_are_errors() {
    let dir = fresh_dir("bad-loops");
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let urdf = models_dir("fourbar_tree.urdf");
    let good: Value =
        serde_json::from_str(&std::fs::read_to_string(models_dir("fourbar_loop.json")).unwrap())
            .unwrap();
    let mut unknown_link = good.clone();
    unknown_link["closure"]["body2"] = json!("rockr");
    let mut open = good.clone();
    open["closure"]["point2"] = json!([1.0, 0, 0]);
    let files = [
        (
            write("malformed.json", "{\"closure\": "),
            vec!["malformed.json: malformed JSON"],
        ),
        (
            write("link.json", &unknown_link.to_string()),
            vec![
                "link.json: closure \"jC\": body2",
                "no link named \"rockr\"",
            ],
        ),
        (
            write("open.json", &open.to_string()),
            vec!["open.json: closure \"jC\"", "apart at q = 0"],
        ),
        (
            dir.join("missing.json").display().to_string(),
            vec!["missing.json: cannot read the file"],
        ),
    ];
    let case = json!({"q": {"jA": 0.1}, "qd": {"jA": 0.0}, "qdd": {"jA": 0.0},
                      "tau": {"jB": 0, "jD": 0, "jC": 0}})
    .to_string();
    for (file, parts) in &files {
        for (args, stdin) in [
            (vec!["info", urdf.as_str(), "--loops", file.as_str()], ""),
            (
                vec!["solve", urdf.as_str(), "--loops", file.as_str()],
                case.as_str(),
            ),
            (
                vec![
                    "--loops",
                    file.as_str(),
                    "plan",
                    urdf.as_str(),
                    "--problem",
                    "forward",
                ],
                "",
            ),
        ] {
            let run = fgdyn(&args, stdin);
            assert_eq!(run.code, 1, "{args:?}: {}", run.stdout);
            assert!(run.stdout.is_empty(), "{args:?}: {}", run.stdout);
            assert!(run.stderr.starts_with("fgdyn: error: "), "{}", run.stderr);
            for p in parts {
                assert!(run.stderr.contains(p), "{args:?}: {} lacks {p}", run.stderr);
            }
        }
    }
    // A good description gives every command the loop graph, `explain` included.
    let loops = models_dir("fourbar_loop.json");
    let run = ok(&["explain", &urdf, "--loops", &loops, "--problem", "forward"]);
    assert!(
        run.stdout.contains("closed loop"),
        "explain of the URDF with --loops"
    );
    // ... and `plan` eliminates the loop graph: inverse dynamics actuates jA only (the
    // description's `actuated`), so no minimum norm.
    let run = ok(&["plan", &urdf, "--problem", "inverse", "--loops", &loops]);
    assert!(
        run.stdout.contains("loop joints jC; mobility 1)"),
        "{}",
        run.stdout
    );
    // demo takes no MODEL.
    let run = fgdyn(&["demo", "--loops", &loops], "");
    assert_eq!(run.code, 1);
    assert!(run.stderr.contains("--loops"), "{}", run.stderr);
    std::fs::remove_dir_all(&dir).ok();
}

/// External wrenches on a model with loops: a pure moment `m` about the world y axis (the
/// joints' axis) on the crank acts exactly like `m` more torque at jA, and on the rocker like
/// `m` more torque at jD (a pure moment's generalised force is `m · ω/q̇` of its link's own
/// joint; the moment is the same about every point). Same q̈ and loop wrenches, both forms.
#[test]
fn external_wrenches_act_like_joint_torques() {
    let (names, cases) = cases();
    let n: Vec<&str> = names.iter().map(String::as_str).collect();
    let m = 1.75;
    for form in FORMS {
        for (link, joint) in [("crank", "jA"), ("rocker", "jD")] {
            let mut lines = Vec::new();
            for c in cases.iter().take(3) {
                let state =
                    json!({"q": obj(&n, &floats(&c["q"])), "qd": obj(&n, &floats(&c["v"]))});
                let mut tau = obj(&n, &floats(&c["forward"]["tau"]));
                tau["jC"] = json!(0.0);
                let mut with_ext = state.clone();
                with_ext["tau"] = tau.clone();
                with_ext["external_wrenches"] = json!([{"link": link, "frame": "world", "wrench": [0.0, m, 0.0, 0.0, 0.0, 0.0]}]);
                let mut shifted = state.clone();
                tau[joint] = json!(tau[joint].as_f64().unwrap() + m);
                shifted["tau"] = tau;
                lines.push(with_ext);
                lines.push(shifted);
            }
            let run = solve_on(form, &lines, &[]);
            assert_eq!(run.code, 0, "{form:?}: {}\n{}", run.stdout, run.stderr);
            let out = run.lines();
            let mut worst = 0.0f64;
            for pair in out.chunks(2) {
                for key in ["qdd", "tau"] {
                    let (a, b) = (floats(&pair[0][key]), floats(&pair[1][key]));
                    // τ differs by m at the joint; q̈ must agree.
                    if key == "qdd" {
                        worst = worst.max(
                            a.iter()
                                .zip(&b)
                                .map(|(x, y)| (x - y).abs())
                                .fold(0.0, f64::max),
                        );
                    }
                }
                let (a, b) = (
                    floats(&pair[0]["loop_wrenches"]["jC"]),
                    floats(&pair[1]["loop_wrenches"]["jC"]),
                );
                worst = worst.max(
                    a.iter()
                        .zip(&b)
                        .map(|(x, y)| (x - y).abs())
                        .fold(0.0, f64::max),
                );
                assert!(floats(&pair[0]["qdd"]).iter().any(|x| x.abs() > 1e-3));
            }
            eprintln!("{form:?} moment on {link} vs torque at {joint}: {worst:.1e}");
            assert!(worst <= TOL, "{form:?} {link}: {worst}");
        }
    }
    // A bad wrench is an error naming the field.
    let (q, v) = (floats(&cases[0]["q"]), floats(&cases[0]["v"]));
    let line = json!({"q": obj(&n, &q), "qd": obj(&n, &v), "tau": obj(&["jA", "jB", "jD", "jC"], &[0.0; 4]),
        "external_wrenches": [{"link": "nope", "wrench": [0, 0, 0, 0, 0, 0]}]});
    let run = solve(&[line], &[]);
    assert_ne!(run.code, 0);
    assert!(
        run.stdout.contains("external_wrenches[0]") || run.stderr.contains("nope"),
        "{}\n{}",
        run.stdout,
        run.stderr
    );
}

/// `solve --plane`: a given normal (either sign, any length) gives the detected plane's
/// results; `spatial` is a per-case error explaining the redundant rows; a normal that is not
/// the loop's plane, or not a normal at all, is an error before any case.
#[test]
fn plane_option() {
    let (names, cases) = cases();
    let n: Vec<&str> = names.iter().map(String::as_str).collect();
    let c = &cases[0];
    let mut tau = obj(&n, &floats(&c["forward"]["tau"]));
    tau["jC"] = json!(0.0);
    let line = json!({"q": obj(&n, &floats(&c["q"])), "qd": obj(&n, &floats(&c["v"])), "tau": tau});
    let auto = solve(std::slice::from_ref(&line), &[]);
    assert_eq!(auto.code, 0, "{}", auto.stderr);
    let given = solve(std::slice::from_ref(&line), &["--plane=0,-3,0"]);
    assert_eq!(given.code, 0, "{}", given.stderr);
    assert!(line_diff(&auto.lines()[0], &given.lines()[0]) <= TOL);
    let spatial = solve(std::slice::from_ref(&line), &["--plane", "spatial"]);
    assert_ne!(spatial.code, 0);
    let err = spatial.lines()[0]["error"].as_str().unwrap().to_string();
    assert!(
        err.contains("\"jC\" has the full 6-row") && err.contains("planar"),
        "{err}"
    );
    for (bad, says) in [
        ("0,0,1", "is not the plane of the loop"),
        ("1,2", "expected auto, spatial or a normal"),
        ("0,0,0", "is zero"),
        ("up", "expected auto, spatial or a normal"),
    ] {
        let run = solve(std::slice::from_ref(&line), &[&format!("--plane={bad}")]);
        assert_ne!(run.code, 0, "{bad}");
        assert!(run.stdout.is_empty(), "{bad}: {}", run.stdout);
        assert!(run.stderr.contains(says), "{bad}: {}", run.stderr);
    }
}
