//! `--method graph` specifics: the default method, custom ordering files, bad orderings, mixed
//! batches, graph errors as per-case lines.

mod common;
use common::*;
use serde_json::Value;

const TOL: f64 = 1e-10;

/// Inverse, forward, hybrid (both patterns) and inverse again on rrr, for a mixed batch.
fn mixed_batch() -> (String, usize) {
    let mut input = String::new();
    let cases = [
        r#"{"q": [0.1, -0.2, 0.3], "qd": [0.5, -0.4, 0.3], "qdd": [1, -2, 0.5]}"#,
        r#"{"q": [0.1, -0.2, 0.3], "qd": [0.5, -0.4, 0.3], "tau": [1, -2, 0.5]}"#,
        r#"{"q": [0.1, -0.2, 0.3], "qd": [0.5, -0.4, 0.3], "qdd": {"j1": 1}, "tau": {"j2": 0.2, "j3": -0.1}}"#,
        r#"{"q": [0.1, -0.2, 0.3], "qd": [0.5, -0.4, 0.3], "qdd": [null, 0.4, null], "tau": [2, null, 0.3]}"#,
        r#"{"q": [-0.7, 0.2, 1.3], "qd": [0.1, 0.2, 0.3], "qdd": [0, 0, 0], "gravity": [0, 0, 0]}"#,
        r#"{"q": [0.4, 0.4, 0.4], "qd": [0, 0, 0], "tau": [0, 0, 0], "external_wrenches": [{"link": "tool", "wrench": [0, 0, 0, 0, 0, 5]}]}"#,
    ];
    for _ in 0..3 {
        for c in cases {
            input += c;
            input += "\n";
        }
    }
    (input, 3 * cases.len())
}

fn solve(args: &[&str], input: &str) -> Vec<Value> {
    let urdf = model("rrr.urdf");
    let mut all = vec!["solve", urdf.as_str()];
    all.extend(args);
    let run = fgdyn(&all, input);
    assert_eq!(run.code, 0, "{args:?}: {}", run.stderr);
    run.lines()
}

fn assert_same(what: &str, a: &[Value], b: &[Value]) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(x.get("error").is_none(), "{what} {k}: {x}");
        assert_eq!(x["joints"], y["joints"]);
        assert_eq!(x["q"], y["q"]);
        for key in ["qdd", "tau"] {
            assert_close(
                &format!("{what} case {k} {key}"),
                &floats(&x[key]),
                &floats(&y[key]),
                TOL,
            );
        }
    }
}

#[test]
fn mixed_batch_matches_classic_under_every_ordering() {
    let (input, n) = mixed_batch();
    let classic = solve(&["--method", "classic"], &input);
    assert_eq!(classic.len(), n);
    assert_same("default", &solve(&[], &input), &classic);
    assert_same(
        "--method graph",
        &solve(&["--method", "graph"], &input),
        &classic,
    );
    for ordering in [
        "rnea", "crba", "aba", "natural", "colamd", "amd", "nd", "md",
    ] {
        let lines = solve(&["--ordering", ordering], &input);
        assert_same(ordering, &lines, &classic);
    }
}

#[test]
fn custom_ordering_file() {
    let file = temp_file(
        "rnea_by_name.txt",
        "# the RNEA ordering of rrr, by index, link and joint names\n\
         tau[3]\ntau[j2]   # joint name\ntau[1]\n\n\
         F[1]\nF[link2]\nF[3]\n   \n\
         Vdot[3]\nVdot[2]\nVdot[link1]\n",
    );
    let input = "{\"q\": [0.1, -0.2, 0.3], \"qd\": [0.5, -0.4, 0.3], \"qdd\": [1, -2, 0.5]}\n";
    let classic = solve(&["--method", "classic"], input);
    assert_same(
        "custom",
        &solve(&["--ordering-file", &file], input),
        &classic,
    );
    assert_same(
        "custom",
        &solve(&["--ordering", "custom", "--ordering-file", &file], input),
        &classic,
    );
    // The same file does not fit a forward case (tau is known there): a per-case error.
    let urdf = model("rrr.urdf");
    let forward = "{\"q\": [0, 0, 0], \"qd\": [0, 0, 0], \"tau\": [1, 2, 3]}\n";
    let run = fgdyn(
        &["solve", &urdf, "--ordering-file", &file],
        &format!("{input}{forward}{input}"),
    );
    assert_eq!(run.code, 2, "{}", run.stderr);
    let lines = run.lines();
    assert!(lines[0].get("error").is_none());
    let err = lines[1]["error"].as_str().unwrap();
    assert!(
        err.starts_with("line 2: ") && err.contains("tau") && err.contains("known"),
        "{err}"
    );
    assert!(lines[2].get("error").is_none());
    // The human commands take it too.
    let run = ok(&[
        "inverse",
        &urdf,
        "--q",
        "0.1,-0.2,0.3",
        "--qd",
        "0.5,-0.4,0.3",
        "--qdd",
        "1,-2,0.5",
        "--ordering-file",
        &file,
    ]);
    assert!(
        run.stdout.contains("graph") && run.stdout.contains("ordering custom"),
        "{}",
        run.stdout
    );
}

#[test]
fn bad_orderings_are_command_errors() {
    let urdf = model("rrr.urdf");
    let input = "{\"q\": [0, 0, 0], \"qd\": [0, 0, 0], \"qdd\": [1, 2, 3]}\n";
    let bad_name_file = temp_file("bad_names.txt", "tau[3]\nVdot[elbow]\n");
    let empty_file = temp_file("empty_ordering.txt", "# nothing\n\n");
    let cases: [(&[&str], &[&str]); 6] = [
        (&["--ordering", "fastest"], &["unknown ordering", "fastest"]),
        (&["--ordering", "custom"], &["custom", "--ordering-file"]),
        (
            &["--ordering-file", "/nonexistent/order.txt"],
            &["/nonexistent/order.txt", "cannot read"],
        ),
        (
            &["--ordering-file", &bad_name_file],
            &["bad_names.txt", "Vdot[elbow]"],
        ),
        (
            &["--ordering-file", &empty_file],
            &["empty_ordering.txt", "no variable"],
        ),
        (
            &["--method", "classic", "--ordering", "rnea"],
            &["--method graph"],
        ),
    ];
    for (args, needles) in cases {
        let mut all = vec!["solve", urdf.as_str()];
        all.extend(args);
        let run = fgdyn(&all, input);
        assert_eq!(run.code, 1, "{args:?}: {}", run.stderr);
        assert!(run.stdout.is_empty(), "{args:?}");
        for needle in needles {
            assert!(run.stderr.contains(needle), "{args:?}: {}", run.stderr);
        }
    }
    // Human commands too.
    let run = fgdyn(
        &[
            "forward",
            &urdf,
            "--q",
            "0,0,0",
            "--qd",
            "0,0,0",
            "--tau",
            "0,0,0",
            "--ordering",
            "fastest",
        ],
        "",
    );
    assert_eq!(run.code, 1);
    assert!(run.stderr.contains("fastest"), "{}", run.stderr);
}

#[test]
fn human_commands_name_the_graph_method() {
    let urdf = model("rrr.urdf");
    let run = ok(&[
        "forward", &urdf, "--q", "0,0,0", "--qd", "0,0,0", "--tau", "0,0,0",
    ]);
    assert!(
        run.stdout.starts_with(
            "forward dynamics of \"rrr\" (graph: factor-graph elimination, ordering aba)"
        ),
        "{}",
        run.stdout
    );
    let run = fgdyn(
        &[
            "inverse", &urdf, "--q", "0,0,0", "--qd", "0,0,0", "--qdd", "0,0,0",
        ],
        "",
    );
    assert!(run.stdout.contains("ordering rnea"), "{}", run.stdout);
}
