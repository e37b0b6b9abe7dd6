//! The picture commands: `graph`, `matrix`, `dag` (with `--steps`), `tree`, `algorithm`.

mod common;
use common::*;
use std::path::PathBuf;

fn out_dir(name: &str) -> PathBuf {
    fresh_dir(&format!("viz_{name}"))
}

#[test]
fn graph_writes_svg_to_a_file_and_dot_to_stdout() {
    let dir = out_dir("graph");
    let file = dir.join("g.svg");
    let rrr = model("rrr.urdf");
    let run = ok(&[
        "graph",
        &rrr,
        "--problem",
        "inverse",
        "--known",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert!(run.stdout.is_empty());
    let svg = std::fs::read_to_string(&file).unwrap();
    assert!(svg.starts_with("<?xml") && svg.trim_end().ends_with("</svg>"));
    assert_eq!(svg.matches("<g class=\"known\">").count(), 4);
    let run = ok(&["graph", &rrr, "--problem", "forward", "--format", "dot"]);
    assert!(run.stdout.starts_with("graph factor_graph {"));
    assert!(run.stdout.contains("qdd3 [label=\"q\u{308}₃\""));
}

#[test]
fn dag_steps_write_one_file_per_elimination_step() {
    let dir = out_dir("steps");
    let steps = dir.join("steps");
    let rrr = model("rrr.urdf");
    let dag = dir.join("dag.svg");
    ok(&[
        "dag",
        &rrr,
        "--problem",
        "inverse",
        "--ordering",
        "rnea",
        "--steps",
        steps.to_str().unwrap(),
        "-o",
        dag.to_str().unwrap(),
    ]);
    let mut names: Vec<String> = std::fs::read_dir(&steps)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names.len(), 9);
    assert_eq!(names[0], "step01_tau3.svg");
    assert_eq!(names[8], "step09_Vdot1.svg");
    let svg = std::fs::read_to_string(&dag).unwrap();
    assert_eq!(svg.matches("class=\"forward\"").count(), 2);
    let run = ok(&["dag", &rrr, "--problem", "inverse", "--format", "dot"]);
    assert!(run.stdout.starts_with("digraph bayes_net {"));
    assert!(run
        .stdout
        .contains("Vdot1 -> Vdot2 [color=\"#2b6cb0\", class=\"forward\"]"));
}

#[test]
fn matrix_tree_and_algorithm() {
    let puma = model("puma560.urdf");
    let run = ok(&[
        "matrix",
        &puma,
        "--problem",
        "forward",
        "--ordering",
        "crba",
        "--filled",
    ]);
    assert!(run.stdout.contains("fill-in blocks in red"));
    let run = ok(&["tree", &puma, "--problem", "forward", "--ordering", "aba"]);
    assert!(run.stdout.contains("width"));
    let run = ok(&["algorithm", &model("rrr.urdf"), "--problem", "inverse"]);
    let f = run.stdout.find("forward pass").unwrap();
    let b = run.stdout.find("backward pass").unwrap();
    let v1 = run.stdout.find("V̇₁ ← Ad(T₁₀)V̇₀").unwrap();
    let f3 = run.stdout.find("F₃ ←").unwrap();
    assert!(f < v1 && v1 < b && b < f3);
    let dir = out_dir("algorithm");
    let file = dir.join("a.txt");
    ok(&[
        "algorithm",
        &puma,
        "--known-qdd",
        "joint1",
        "-o",
        file.to_str().unwrap(),
    ]);
    assert!(std::fs::read_to_string(&file)
        .unwrap()
        .contains("hybrid dynamics"));
}

#[test]
fn bad_picture_options_are_errors() {
    let rrr = model("rrr.urdf");
    let run = fgdyn(
        &["graph", &rrr, "--problem", "inverse", "--ordering", "aba"],
        "",
    );
    assert_eq!(run.code, 1);
    let run = fgdyn(&["dag", &rrr], "");
    assert_eq!(run.code, 1);
    assert!(run.stderr.contains("--problem"), "{}", run.stderr);
    let run = fgdyn(
        &["tree", &rrr, "--problem", "inverse", "--ordering", "nope"],
        "",
    );
    assert_eq!(run.code, 1);
    assert!(run.stderr.contains("nope"), "{}", run.stderr);
}
