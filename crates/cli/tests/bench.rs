//! `fgdyn bench`: output structure, errors, the scaling plot. Never asserts on timing values
//! (only on their consistency: min ≤ median ≤ max).

mod common;
use common::*;
use serde_json::Value;

fn bench_json(args: &[&str]) -> Value {
    let urdf = model("rrr.urdf");
    let mut all = vec!["bench", urdf.as_str(), "--reps", "200", "--json"];
    all.extend(args);
    let run = fgdyn(&all, "");
    assert_eq!(run.code, 0, "{args:?}: {}", run.stderr);
    assert_eq!(
        run.stdout.lines().count(),
        1,
        "one JSON object: {}",
        run.stdout
    );
    serde_json::from_str(run.stdout.trim()).unwrap()
}

/// Every row has exactly the contract's keys (graph-batch rows add threads, states_per_s), and
/// consistent times.
fn check_rows(v: &Value) -> Vec<(String, String)> {
    let rows = v["rows"].as_array().expect("rows");
    let mut out = Vec::new();
    for r in rows {
        let obj = r.as_object().unwrap();
        let method = r["method"].as_str().unwrap().to_string();
        let mut keys: Vec<&str> = obj.keys().map(String::as_str).collect();
        keys.sort();
        let mut expected = vec![
            "flops",
            "max_ns",
            "median_ns",
            "method",
            "min_ns",
            "ordering",
        ];
        if method.starts_with("graph-batch") {
            expected.extend(["states_per_s", "threads"]);
            expected.sort();
        }
        assert_eq!(keys, expected, "{r}");
        let median = r["median_ns"].as_f64().unwrap();
        let min = r["min_ns"].as_f64().unwrap();
        let max = r["max_ns"].as_f64().unwrap();
        assert!(median > 0.0, "{r}");
        assert!(min <= median && median <= max, "{r}");
        match method.as_str() {
            "graph" | "graph-batch" | "graph-batch-joints" => {
                assert!(r["flops"].as_u64().unwrap() > 0, "{r}")
            }
            "classic" => assert!(r["flops"].is_null(), "{r}"),
            m => panic!("unexpected method {m}"),
        }
        out.push((method, r["ordering"].as_str().unwrap().to_string()));
    }
    out
}

fn pairs(list: &[(&str, &str)]) -> Vec<(String, String)> {
    list.iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}

#[test]
fn inverse_json_has_every_ordering_and_rnea() {
    let v = bench_json(&[]);
    assert_eq!(v["problem"], "inverse");
    assert!(v["model"].as_str().unwrap().ends_with("rrr.urdf"));
    // The three keys, plus "simd" (the dispatched kernels' instruction set), "dof"
    // and "check" (per ordering, the largest difference from the classical solve).
    let keys: Vec<&String> = v.as_object().unwrap().keys().collect();
    assert_eq!(
        keys,
        ["check", "dof", "model", "problem", "rows", "simd"],
        "{v}"
    );
    for c in v["check"].as_array().unwrap() {
        assert!(c["max_rel_diff"].as_f64().unwrap() < 1e-10, "{c}");
    }
    assert!(
        ["portable", "avx2", "avx512"].contains(&v["simd"].as_str().unwrap()),
        "{v}"
    );
    assert_eq!(
        check_rows(&v),
        pairs(&[
            ("graph", "rnea"),
            ("graph", "crba"),
            ("graph", "aba"),
            ("graph", "colamd"),
            ("graph", "nd"),
            ("graph", "md"),
            ("classic", "rnea"),
        ])
    );
}

#[test]
fn forward_and_hybrid_rows() {
    let v = bench_json(&["--problem", "forward", "--orderings", "aba,crba"]);
    assert_eq!(v["problem"], "forward");
    assert_eq!(
        check_rows(&v),
        pairs(&[
            ("graph", "aba"),
            ("graph", "crba"),
            ("classic", "aba"),
            ("classic", "fd_crba"),
            ("classic", "crba"),
        ])
    );
    let v = bench_json(&["--known-tau", "j2", "--orderings", "natural,aba"]);
    assert_eq!(v["problem"], "hybrid");
    assert_eq!(
        check_rows(&v),
        pairs(&[
            ("graph", "natural"),
            ("graph", "aba"),
            ("classic", "hybrid")
        ])
    );
}

#[test]
fn threads_add_batch_rows() {
    let v = bench_json(&["--orderings", "rnea", "--threads", "2"]);
    let rows = check_rows(&v);
    assert_eq!(rows.len(), 6, "{v}");
    for method in ["graph-batch", "graph-batch-joints"] {
        let batch: Vec<&Value> = v["rows"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|r| r["method"] == method)
            .collect();
        assert_eq!(batch.len(), 2, "{method}");
        assert_eq!(batch[0]["threads"], 1);
        assert_eq!(batch[1]["threads"], 2);
        assert!(batch[1]["states_per_s"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn human_table() {
    let urdf = model("rrr.urdf");
    let run = ok(&["bench", &urdf, "--reps", "3", "--orderings", "rnea,aba"]);
    let lines: Vec<&str> = run.stdout.lines().collect();
    assert!(
        lines[0].starts_with("inverse dynamics of \"rrr\""),
        "{}",
        run.stdout
    );
    assert!(lines[1]
        .split_whitespace()
        .eq(["method", "ordering", "flops", "median", "µs", "min", "µs", "max", "µs", "ratio"]));
    assert!(lines[2].starts_with("graph        rnea"), "{}", run.stdout);
    assert!(lines[4].starts_with("classic      rnea"), "{}", run.stdout);
    // No progress output when stderr is not a terminal.
    assert_eq!(run.stderr, "");
}

#[test]
fn bad_ordering_is_an_error() {
    let urdf = model("rrr.urdf");
    for bad in ["rnea,bogus", "custom", ","] {
        let run = fgdyn(&["bench", &urdf, "--reps", "3", "--orderings", bad], "");
        assert_eq!(run.code, 1, "{bad}: {}", run.stderr);
        assert!(run.stderr.contains("--orderings"), "{}", run.stderr);
        assert!(run.stdout.is_empty());
    }
    let run = fgdyn(
        &["bench", &urdf, "--reps", "3", "--orderings", "rnea,bogus"],
        "",
    );
    assert!(run.stderr.contains("bogus"), "{}", run.stderr);
}

#[test]
fn other_errors() {
    let urdf = model("rrr.urdf");
    let run = fgdyn(&["bench", "/nonexistent.urdf", "--reps", "3"], "");
    assert_eq!(run.code, 1, "{}", run.stderr);
    let run = fgdyn(&["bench", &urdf, "--reps", "0"], "");
    assert_eq!(run.code, 1, "{}", run.stderr);
    let run = fgdyn(&["bench", &urdf, "--known-qdd", "nojoint"], "");
    assert_eq!(run.code, 1, "{}", run.stderr);
    assert!(run.stderr.contains("nojoint"), "{}", run.stderr);
    // Neither a model nor --plot: a usage error (clap's 2).
    let run = fgdyn(&["bench"], "");
    assert_eq!(run.code, 2, "{}", run.stderr);
}

#[test]
fn missing_pinocchio_harness_is_a_clear_error() {
    let urdf = model("rrr.urdf");
    let args = [
        "bench",
        urdf.as_str(),
        "--reps",
        "3",
        "--vs-pinocchio",
        "/nonexistent",
    ];
    let run = fgdyn(&args, "");
    assert_eq!(run.code, 1, "{}", run.stderr);
    let named = run.stderr.contains("--vs-pinocchio /nonexistent");
    assert!(named, "{}", run.stderr);
    assert!(run.stderr.contains("no such file"), "{}", run.stderr);
    assert!(run.stdout.is_empty());
}

/// `fgdyn bench MODEL --reps 3 --orderings rnea [extra…] --vs-pinocchio HARNESS` with `script`
/// as the (executable) harness.
fn bench_with_harness(urdf: &str, name: &str, script: &str, extra: &[&str]) -> Run {
    let path = temp_file(name, script);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let mut args = vec!["bench", urdf, "--reps", "3", "--orderings", "rnea"];
    args.extend(extra);
    args.extend(["--vs-pinocchio", &path]);
    fgdyn(&args, "")
}

#[test]
fn failing_pinocchio_harness_is_a_clear_error() {
    // A "harness" that runs but fails, and one that prints no result line.
    let urdf = model("rrr.urdf");
    for (name, script, expect) in [
        ("fail.sh", "#!/bin/sh\necho boom >&2\nexit 3\n", "boom"),
        ("empty.sh", "#!/bin/sh\necho hello\n", "no result line"),
    ] {
        let run = bench_with_harness(&urdf, name, script, &[]);
        assert_eq!(run.code, 1, "{}", run.stderr);
        assert!(run.stderr.contains("--vs-pinocchio"), "{}", run.stderr);
        assert!(run.stderr.contains(expect), "{}", run.stderr);
    }
}

#[test]
fn fake_pinocchio_rows_are_parsed() {
    let urdf = model("rrr.urdf");
    let script = "#!/bin/sh\n\
echo 'model nq nv |  rnea aba crba nle fd_crba_sp fd_crba_llt  (median ns/call over 3 reps; min in [])'\n\
echo 'rrr.urdf  3  3 |  100.5 200.0 50.0 90.0 150.0 160.0   [99 198 49 88 149 158]  check 1e-15'\n";
    let run = bench_with_harness(&urdf, "fake_pin.sh", script, &["--json"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let v: Value = serde_json::from_str(run.stdout.trim()).unwrap();
    let pin: Vec<&Value> = v["rows"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["method"] == "pinocchio")
        .collect();
    let names: Vec<&str> = pin
        .iter()
        .map(|r| r["ordering"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        ["rnea", "aba", "crba", "nle", "fd_crba_sp", "fd_crba_llt"]
    );
    assert_eq!(pin[0]["median_ns"], 100.5);
    assert_eq!(pin[0]["min_ns"], 99.0);
    assert!(pin[0]["max_ns"].is_null());
    assert!(pin[0]["flops"].is_null());
}

/// A minimal well-formedness check (the CLI has no XML parser as a dependency): one root
/// `<svg>`, and every element opened is closed in order.
fn assert_well_formed_svg(text: &str) {
    let t = text.trim();
    assert!(t.starts_with("<svg"), "{}", &t[..t.len().min(80)]);
    assert!(t.ends_with("</svg>"));
    let mut stack: Vec<String> = Vec::new();
    let mut rest = t;
    while let Some(start) = rest.find('<') {
        let end = rest[start..].find('>').expect("unclosed tag") + start;
        let tag = &rest[start + 1..end];
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.trim()),
                "mismatched </{name}>"
            );
        } else if !tag.ends_with('/') {
            let name = tag.split_whitespace().next().unwrap().to_string();
            stack.push(name);
        }
        // Attribute values must not contain raw '<'.
        assert!(!tag.contains('<'), "{tag}");
        rest = &rest[end + 1..];
        if stack.is_empty() {
            assert!(rest.trim().is_empty(), "content after </svg>");
        }
    }
    assert!(stack.is_empty(), "unclosed: {stack:?}");
}

#[test]
fn plot_writes_an_svg() {
    let path = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("scaling_test.svg");
    let _ = std::fs::remove_file(&path);
    let shown = path.display().to_string();
    let run = ok(&[
        "bench",
        "--plot",
        &shown,
        "--plot-links",
        "12",
        "--reps",
        "3",
        "--json",
    ]);
    let svg = std::fs::read_to_string(&path).unwrap();
    assert_well_formed_svg(&svg);
    for label in [
        "graph inverse",
        "graph forward",
        "classic RNEA",
        "classic ABA",
    ] {
        assert!(svg.contains(label), "legend {label}");
    }
    assert_eq!(svg.matches("<polyline").count(), 4);
    // Without a model, stdout has the plotted points.
    let v: Value = serde_json::from_str(run.stdout.trim()).unwrap();
    let series = v["plot"].as_array().unwrap();
    assert_eq!(series.len(), 4);
    let links: Vec<u64> = series[0]["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["links"].as_u64().unwrap())
        .collect();
    assert_eq!(links, [1, 2, 3, 5, 7, 10, 12]);
}

#[test]
fn plot_with_a_model_keeps_the_report_on_stdout() {
    let path = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("scaling_test2.svg");
    let shown = path.display().to_string();
    let v = bench_json(&["--orderings", "rnea", "--plot", &shown, "--plot-links", "3"]);
    assert_eq!(check_rows(&v).len(), 2);
    assert_well_formed_svg(&std::fs::read_to_string(&path).unwrap());
}

/// `--rounds N` repeats the timing and keeps each row's best round: the same rows; 0 rounds is
/// a usage error.
#[test]
fn rounds_keep_the_rows() {
    let v = bench_json(&["--orderings", "rnea,aba", "--rounds", "3"]);
    assert_eq!(
        check_rows(&v),
        pairs(&[("graph", "rnea"), ("graph", "aba"), ("classic", "rnea")])
    );
    let urdf = model("rrr.urdf");
    let run = fgdyn(&["bench", urdf.as_str(), "--rounds", "0"], "");
    assert_eq!(run.code, 2, "{}", run.stderr);
    assert!(run.stderr.contains("--rounds"), "{}", run.stderr);
}

/// `--floating-base`: the graph rows of every ordering asked for, the free-flyer RNEA / ABA
/// rows, and the check against them (on Solo-12, a real quadruped).
#[test]
fn floating_base_rows() {
    let urdf = reference_dir()
        .join("models/solo12.urdf")
        .display()
        .to_string();
    for (problem, classic) in [
        ("inverse", "rnea"),
        ("forward", "aba"),
        ("hybrid", "hybrid"),
    ] {
        let v = bench_floating_json(&urdf, problem, &[]);
        assert_eq!(v["dof"], 12);
        assert_eq!(
            check_rows(&v),
            pairs(&[
                ("graph", "rnea"),
                ("graph", "aba"),
                ("graph", "nd"),
                ("classic", classic)
            ]),
            "{problem}"
        );
        for c in v["check"].as_array().unwrap() {
            let worst = c["max_rel_diff"].as_f64().unwrap();
            assert!(worst < 1e-8, "{problem}: {c}");
        }
    }
}

/// `--floating-base --contacts FILE`: Solo-12 on its four feet, forward (the KKT system) and
/// inverse (minimum-norm wrenches), the graph rows checked against the classical contact solves.
#[test]
fn floating_base_with_contacts() {
    for problem in ["forward", "inverse"] {
        let v = bench_solo12_feet("bench", problem, &[]);
        assert_eq!(v["contacts"], true);
        assert_eq!(check_rows(&v), pairs(&[("graph", "aba"), ("graph", "md")]));
        for c in v["check"].as_array().unwrap() {
            assert!(c["max_rel_diff"].as_f64().unwrap() < 1e-6, "{problem}: {c}");
        }
    }
    let (urdf, _) = solo12_feet("bench");
    let run = fgdyn(
        &[
            "bench",
            &urdf,
            "--floating-base",
            "--contacts",
            "/nonexistent.json",
        ],
        "",
    );
    assert_eq!(run.code, 1);
    assert!(run.stderr.contains("/nonexistent.json"), "{}", run.stderr);
}
