//! `fgdyn plan`: the Bayes net of the paper's Fig. 5d, the hybrid known sets, errors.

mod common;
use common::*;
use serde_json::Value;
use std::collections::BTreeSet;

fn plan_json(args: &[&str]) -> Value {
    let urdf = model("rrr.urdf");
    let mut all = vec!["plan", urdf.as_str()];
    all.extend(args);
    all.push("--json");
    let run = fgdyn(&all, "");
    assert_eq!(run.code, 0, "{args:?}: {}", run.stderr);
    serde_json::from_str(run.stdout.trim()).unwrap()
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_str().unwrap().to_string())
        .collect()
}

fn set(names: &[&str]) -> BTreeSet<String> {
    names.iter().map(|s| s.to_string()).collect()
}

/// frontal → set of parents.
fn bayes_net(plan: &Value) -> Vec<(String, BTreeSet<String>)> {
    plan["conditionals"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let frontal = strings(&c["frontal"]);
            assert_eq!(frontal.len(), 1, "{c}");
            (
                frontal[0].clone(),
                strings(&c["parents"]).into_iter().collect(),
            )
        })
        .collect()
}

#[test]
fn rnea_gives_fig_5d() {
    let plan = plan_json(&["--problem", "inverse", "--ordering", "rnea"]);
    // Exactly the documented keys.
    let keys: BTreeSet<&str> = plan
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    assert_eq!(
        keys,
        [
            "cliques",
            "conditionals",
            "fill_in",
            "flops",
            "ordering",
            "width"
        ]
        .into_iter()
        .collect()
    );
    let order = strings(&plan["ordering"]);
    assert_eq!(
        order,
        ["tau[3]", "tau[2]", "tau[1]", "F[1]", "F[2]", "F[3]", "Vdot[3]", "Vdot[2]", "Vdot[1]"]
    );
    let expected: Vec<(&str, &[&str])> = vec![
        ("tau[3]", &["F[3]"]),
        ("tau[2]", &["F[2]"]),
        ("tau[1]", &["F[1]"]),
        ("F[1]", &["Vdot[1]", "F[2]"]),
        ("F[2]", &["Vdot[2]", "F[3]"]),
        ("F[3]", &["Vdot[3]"]),
        ("Vdot[3]", &["Vdot[2]"]),
        ("Vdot[2]", &["Vdot[1]"]),
        ("Vdot[1]", &[]),
    ];
    let net = bayes_net(&plan);
    assert_eq!(net.len(), expected.len());
    for ((frontal, parents), (f, p)) in net.iter().zip(&expected) {
        assert_eq!(frontal, f);
        assert_eq!(parents, &set(p), "parents of {f}");
    }
    // The cliques cover every variable once as a frontal; the root has no separator.
    let cliques = plan["cliques"].as_array().unwrap();
    let mut frontals: Vec<String> = cliques
        .iter()
        .flat_map(|c| strings(&c["frontals"]))
        .collect();
    frontals.sort();
    let mut all = order.clone();
    all.sort();
    assert_eq!(frontals, all);
    assert!(cliques.iter().any(|c| strings(&c["separator"]).is_empty()));
    assert_eq!(plan["fill_in"], 0, "RNEA has no fill-in");
    assert!(plan["width"].as_u64().unwrap() >= 2);
    assert!(plan["flops"].as_u64().unwrap() > 0);
    // rnea is the default for inverse dynamics.
    assert_eq!(plan_json(&["--problem", "inverse"]), plan);
}

#[test]
fn forward_defaults_to_aba() {
    let plan = plan_json(&["--problem", "forward"]);
    assert_eq!(
        plan,
        plan_json(&["--problem", "forward", "--ordering", "aba"])
    );
    let order = strings(&plan["ordering"]);
    assert_eq!(&order[..4], ["F[3]", "Vdot[3]", "qdd[3]", "F[2]"]);
    assert!(order.iter().all(|v| !v.starts_with("tau")));
}

fn joint_vars(plan: &Value) -> BTreeSet<String> {
    strings(&plan["ordering"])
        .into_iter()
        .filter(|v| v.starts_with("qdd") || v.starts_with("tau"))
        .collect()
}

#[test]
fn hybrid_known_sets() {
    // Default (Fig. 8): qdd known for the first joint, tau for the others.
    let plan = plan_json(&["--problem", "hybrid"]);
    assert_eq!(joint_vars(&plan), set(&["tau[1]", "qdd[2]", "qdd[3]"]));
    assert_eq!(
        plan,
        plan_json(&["--problem", "hybrid", "--ordering", "aba"])
    );
    // --known-qdd: listed joints have known qdd (tau solved), others known tau.
    let plan = plan_json(&["--problem", "hybrid", "--known-qdd", "j1,j3"]);
    assert_eq!(joint_vars(&plan), set(&["tau[1]", "qdd[2]", "tau[3]"]));
    // A list implies hybrid.
    assert_eq!(plan, plan_json(&["--known-qdd", "j3,j1"]));
    // --known-tau: the converse.
    let plan = plan_json(&["--problem", "hybrid", "--known-tau", "j2"]);
    assert_eq!(joint_vars(&plan), set(&["tau[1]", "qdd[2]", "tau[3]"]));
    // Any ordering works on hybrid problems.
    for ordering in ["rnea", "crba", "natural", "colamd", "amd", "nd", "md"] {
        let plan = plan_json(&["--known-tau", "j2", "--ordering", ordering]);
        assert_eq!(strings(&plan["ordering"]).len(), 9, "{ordering}");
    }
}

#[test]
fn summary() {
    let urdf = model("rrr.urdf");
    let run = ok(&["plan", &urdf, "--problem", "inverse"]);
    for needle in [
        "inverse dynamics of \"rrr\"",
        "ordering rnea: tau[3], tau[2], tau[1], F[1]",
        "  F[1] | ",
        "  tau[3] | F[3]\n",
        "  Vdot[3] | Vdot[2]\n",
        "  Vdot[1]\n",
        "Bayes tree",
        "width ",
        "fill-in 0",
        "flops ",
    ] {
        assert!(run.stdout.contains(needle), "{needle:?}:\n{}", run.stdout);
    }
}

#[test]
fn custom_ordering_file() {
    let file = temp_file(
        "plan_custom.txt",
        "# rnea with the wrench pass reversed\ntau[3]\ntau[2]\ntau[1]\nF[3]\nF[2]\nF[1]\nVdot[3]\nVdot[2]\nVdot[1]\n",
    );
    let plan = plan_json(&["--problem", "inverse", "--ordering-file", &file]);
    assert_eq!(
        strings(&plan["ordering"]),
        ["tau[3]", "tau[2]", "tau[1]", "F[3]", "F[2]", "F[1]", "Vdot[3]", "Vdot[2]", "Vdot[1]"]
    );
}

#[test]
fn errors() {
    let urdf = model("rrr.urdf");
    let cases: [(&[&str], i32, &[&str]); 8] = [
        (
            &["--known-qdd", "j1,elbow"],
            1,
            &["--known-qdd", "no joint named \"elbow\"", "j1, j2, j3"],
        ),
        (
            &["--problem", "hybrid", "--known-tau", "wrist"],
            1,
            &["--known-tau", "\"wrist\""],
        ),
        (
            &["--known-qdd", "j1", "--known-tau", "j2"],
            2,
            &["--known-qdd", "--known-tau"],
        ),
        (&["--problem", "sideways"], 2, &["sideways"]),
        (&[], 1, &["--problem"]),
        (
            &["--problem", "inverse", "--known-qdd", "j1"],
            1,
            &["--known-qdd", "hybrid"],
        ),
        (
            &["--problem", "inverse", "--ordering", "fastest"],
            1,
            &["fastest"],
        ),
        (
            &[
                "--problem",
                "forward",
                "--ordering-file",
                "/nonexistent/o.txt",
            ],
            1,
            &["/nonexistent/o.txt"],
        ),
    ];
    for (args, code, needles) in cases {
        let mut all = vec!["plan", urdf.as_str()];
        all.extend(args);
        let run = fgdyn(&all, "");
        assert_eq!(run.code, code, "{args:?}: {}", run.stderr);
        for needle in needles {
            assert!(run.stderr.contains(needle), "{args:?}: {}", run.stderr);
        }
    }
    // A custom ordering that does not fit the problem: exit 1 naming the variable.
    let file = temp_file("plan_bad_custom.txt", "tau[3]\ntau[2]\ntau[1]\n");
    let run = fgdyn(
        &[
            "plan",
            &urdf,
            "--problem",
            "forward",
            "--ordering-file",
            &file,
        ],
        "",
    );
    assert_eq!(run.code, 1);
    assert!(run.stderr.contains("tau[3]"), "{}", run.stderr);
}
