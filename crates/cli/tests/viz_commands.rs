//! The picture commands: `graph`, `matrix`, `dag` (with `--steps`), `tree`, `algorithm`.

mod common;
use common::*;
use std::path::PathBuf;

fn out_dir(name: &str) -> PathBuf {
    fresh_dir(&format!("viz_{name}"))
}

#[test]
fn graph_writes_svg_to_a_file_and_dot_to_stdout() {
    let rrr = model("rrr.urdf");
    let args: &[&str] = &["graph", &rrr, "--problem", "inverse", "--known"];
    let svg = written_by("viz_graph", "g.svg", args);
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
    let args: &[&str] = &["algorithm", &puma, "--known-qdd", "joint1"];
    assert!(written_by("viz_algorithm", "a.txt", args).contains("hybrid dynamics"));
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

/// Whether `text` is well-formed XML as far as tags go: every element closed in order.
fn tags_balance(text: &str) -> bool {
    let mut stack: Vec<String> = Vec::new();
    let mut rest = text;
    while let Some(k) = rest.find('<') {
        rest = &rest[k + 1..];
        let Some(end) = rest.find('>') else {
            return false;
        };
        let tag = &rest[..end];
        rest = &rest[end + 1..];
        if tag.starts_with('?') || tag.starts_with('!') || tag.ends_with('/') {
            continue;
        }
        let name = |t: &str| t.split_whitespace().next().unwrap_or("").to_string();
        match tag.strip_prefix('/') {
            Some(close) => {
                if stack.pop() != Some(name(close)) {
                    return false;
                }
            }
            None => stack.push(name(tag)),
        }
    }
    stack.is_empty()
}

/// `--floating-base`: the base is link 0 (`V̇₀`, `F₀`, its wrench balance) in the factor graph,
/// with `--contacts` the contacts' forces, closures, world boxes and (inverse) `μ₀` with the
/// minimum-norm factors; every picture command and every ordering works.
#[test]
fn floating_base_pictures_with_and_without_contacts() {
    let (solo, feet) = solo12_feet("viz");
    let dir = out_dir("floating");
    let svg = |name: &str, args: &[&str]| {
        let file = dir.join(name);
        let mut all = args.to_vec();
        all.extend(["-o", file.to_str().unwrap()]);
        ok(&all);
        let text = std::fs::read_to_string(&file).unwrap();
        assert!(text.starts_with("<?xml") && tags_balance(&text), "{name}");
        text
    };
    let tree = svg(
        "tree_forward.svg",
        &[
            "graph",
            &solo,
            "--floating-base",
            "--problem",
            "forward",
            "--known",
        ],
    );
    assert!(tree.contains(">V\u{307}₀</text>") && tree.contains("floating base as link 0"));
    assert!(tree.contains("(6) wrench balance of the floating base"));
    // τ of the root given: F₀ is a known square, not a variable.
    assert!(tree.contains("<title>F[0]: wrench on the floating base"));
    let inverse = svg(
        "tree_inverse.svg",
        &["graph", &solo, "--floating-base", "--problem", "inverse"],
    );
    assert!(inverse.contains(">F₀</text>") && !inverse.contains(">V\u{307}₀</text>"));
    let on_feet = |problem: &str| {
        let (solo, feet) = (solo.as_str(), feet.as_str());
        let args = [
            "graph",
            solo,
            "--floating-base",
            "--contacts",
            feet,
            "--problem",
            problem,
        ];
        svg(&format!("contacts_{problem}.svg"), &args)
    };
    let forward = on_feet("forward");
    assert!(forward.contains("4 rigid contacts"));
    assert_eq!(forward.matches("<g class=\"ground\">").count(), 4);
    assert_eq!(
        forward.matches("closure (acceleration) factor of").count(),
        4
    );
    assert!(forward.contains(">V\u{307}₀</text>") && forward.contains(">F\u{2097}₄</text>"));
    let inverse = on_feet("inverse");
    assert!(inverse.contains(">μ₀</text>"));
    assert_eq!(
        inverse
            .matches("minimum-norm contact wrench factor of")
            .count(),
        4
    );
    for problem in ["inverse", "forward", "hybrid"] {
        for contacts in [&[][..], &["--contacts", feet.as_str()][..]] {
            let mut base = vec![solo.as_str(), "--floating-base", "--problem", problem];
            base.extend(contacts);
            for ordering in [
                "rnea", "crba", "aba", "colamd", "amd", "nd", "md", "natural",
            ] {
                let named = ordering == "rnea" || ordering == "crba" || ordering == "aba";
                if named && (problem == "inverse") != (ordering == "rnea") {
                    continue;
                }
                let mut args = vec!["plan"];
                args.extend(&base);
                args.extend(["--ordering", ordering]);
                ok(&args);
            }
            for cmd in ["matrix", "dag", "tree", "algorithm"] {
                let mut args = vec![cmd];
                args.extend(&base);
                let run = ok(&args);
                assert!(!run.stdout.is_empty(), "{args:?}");
                if cmd != "algorithm" {
                    assert!(tags_balance(&run.stdout), "{args:?}");
                }
            }
        }
    }
}
