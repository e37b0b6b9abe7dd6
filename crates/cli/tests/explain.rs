//! `fgdyn explain` (the self-contained HTML report) and the figures of `fgdyn demo`. The
//! browser test of the report is tests/browser/explain.test.mjs (run by .ci/run).

mod common;
use common::*;
use std::path::PathBuf;

fn out_dir(name: &str) -> PathBuf {
    fresh_dir(&format!("explain_{name}"))
}

/// The JSON of `<script id="report-data">`.
fn report_data(html: &str) -> serde_json::Value {
    let start = html
        .find(r#"<script type="application/json" id="report-data">"#)
        .expect("report data");
    let rest = &html[start..];
    let body = &rest[rest.find('>').unwrap() + 1..rest.find("</script>").unwrap()];
    serde_json::from_str(body).expect("report data is JSON")
}

/// The names of the report's orderings, in its order.
fn ordering_names(orderings: &[serde_json::Value]) -> Vec<&str> {
    (orderings.iter())
        .map(|o| o["name"].as_str().unwrap())
        .collect()
}

#[test]
fn explain_writes_one_self_contained_page() {
    let rrr = model("rrr.urdf");
    let args: &[&str] = &["explain", &rrr, "--problem", "inverse"];
    let html = written_by("explain_inverse", "report.html", args);
    assert!(html.starts_with("<!DOCTYPE html>"));
    // No external assets: no links, sources or URLs other than the SVG namespace.
    let without_ns = html.replace("http://www.w3.org/2000/svg", "");
    for needle in [
        "http://", "https://", "<link", " src=", "@import", "url(http",
    ] {
        assert!(!without_ns.contains(needle), "external reference {needle}");
    }
    for id in [
        "factor-graph-view",
        "ordering-select",
        "flops-table",
        "step-slider",
        "step-label",
        "graph-view",
        "dag-view",
        "matrix-view",
        "filled-view",
        "tree-view",
        "algorithm-view",
    ] {
        assert!(html.contains(&format!("id=\"{id}\"")), "#{id}");
    }
    let data = report_data(&html);
    let orderings = data["orderings"].as_array().unwrap();
    let names = ordering_names(orderings);
    assert_eq!(names, ["rnea", "colamd", "amd", "nd", "md", "natural"]);
    assert_eq!(data["selected"], 0);
    assert_eq!(
        html.matches("<tr class=\"ordering-row").count(),
        names.len()
    );
    for o in orderings {
        // Steps 0..=n (labels), drawn from one inline SVG of each view: the elimination
        // (every factor with the steps it lives, every variable with its step) and the
        // whole Bayes net (every edge with its step).
        let steps = o["steps"].as_array().unwrap();
        assert_eq!(steps.len(), 10, "9 variables");
        assert!(steps.iter().all(|s| s["label"].is_string()));
        for k in ["graph", "dag"] {
            let svg = o[k].as_str().unwrap();
            assert!(svg.starts_with("<svg") && !svg.contains("<?xml"));
            assert_eq!(svg.matches(" data-elim=").count(), 9, "{k}");
        }
        let graph = o["graph"].as_str().unwrap();
        // 9 original factors (3 per joint), each drawn once with its lifetime.
        assert!(graph.matches("<g class=\"factor\" data-born=\"0\"").count() == 9);
        let dag = o["dag"].as_str().unwrap();
        // Every edge of the net (a forward or backward pass arrow) carries its step.
        let arrows = |tagged: &str| {
            ["forward", "backward"]
                .iter()
                .map(|c| dag.matches(&format!("<path class=\"{c}\"{tagged}")).count())
                .sum::<usize>()
        };
        assert!(arrows("") > 0);
        assert_eq!(arrows(" data-step="), arrows(""));
        // Flops, fill-in and width as `fgdyn plan` prints them.
        let name = o["name"].as_str().unwrap();
        let plan = ok(&[
            "plan",
            &rrr,
            "--problem",
            "inverse",
            "--ordering",
            name,
            "--json",
        ]);
        let plan: serde_json::Value = serde_json::from_str(&plan.stdout).unwrap();
        for k in ["flops", "fill_in", "width"] {
            assert_eq!(o[k], plan[k], "{name} {k}");
        }
        assert!(o["algorithm"].as_str().unwrap().contains("total:"));
    }
    // Marker ids are prefixed per view, so no two inline pictures share one.
    assert!(!html.contains("id=\"arrow-") && !html.contains("id=\\\"arrow-"));
    let steps = orderings[0]["steps"].as_array().unwrap();
    assert!(orderings[0]["dag"]
        .as_str()
        .unwrap()
        .contains("id=\"dag-arrow-"));
    assert!(steps[3]["label"]
        .as_str()
        .unwrap()
        .starts_with("Step 3 of 9 (rnea): eliminate τ₁"));
}

#[test]
fn explain_adds_a_custom_ordering_and_selects_it() {
    let dir = out_dir("custom");
    let order = dir.join("order.txt");
    std::fs::write(
        &order,
        "tau[3]\nF[3]\nVdot[3]\ntau[2]\nF[2]\nVdot[2]\ntau[1]\nF[1]\nVdot[1]\n",
    )
    .unwrap();
    let run = ok(&[
        "explain",
        &model("rrr.urdf"),
        "--problem",
        "inverse",
        "--ordering-file",
        order.to_str().unwrap(),
    ]);
    let data = report_data(&run.stdout);
    assert_eq!(data["selected"], 0);
    assert_eq!(data["orderings"][0]["name"], "custom");
    assert_eq!(data["orderings"][1]["name"], "rnea");
    // Without --problem: inverse dynamics (as said in the help), rnea shown first.
    let run = ok(&["explain", &model("rrr.urdf")]);
    let data = report_data(&run.stdout);
    assert_eq!(data["orderings"][0]["name"], "rnea");
    assert_eq!(data["selected"], 0);
    assert_eq!(
        report_data(&ok(&["explain", &model("rrr.urdf"), "--problem", "inverse"]).stdout),
        data
    );
    // Forward dynamics: the classic crba and aba, aba shown first.
    let run = ok(&["explain", &model("rrr.urdf"), "--problem", "forward"]);
    let data = report_data(&run.stdout);
    assert_eq!(data["orderings"][0]["name"], "crba");
    assert_eq!(data["orderings"][1]["name"], "aba");
    assert_eq!(data["selected"], 1);
    // A bad ordering is an error naming it.
    let run = fgdyn(
        &[
            "explain",
            &model("rrr.urdf"),
            "--problem",
            "inverse",
            "--ordering",
            "zigzag",
        ],
        "",
    );
    assert_eq!(run.code, 1);
    assert!(run.stderr.contains("zigzag"), "{}", run.stderr);
}

#[test]
fn demo_writes_the_figures_where_it_says() {
    let dir = out_dir("demo");
    let figures = dir.join("figs");
    let run = ok(&["demo", "--figures", figures.to_str().unwrap()]);
    assert!(run.stdout.contains("ok (tolerance"));
    assert!(
        run.stdout.contains(figures.to_str().unwrap()),
        "{}",
        run.stdout
    );
    for robot in ["rrr", "puma560"] {
        for f in [
            "fig01_factor_graph_known.svg",
            "fig04b_matrix_rnea.svg",
            "fig05d_dag_rnea.svg",
            "fig06b_matrix_filled_rnea.svg",
            "fig07a_dag_crba.svg",
            "fig07b_dag_aba.svg",
            "fig08_factor_graph_hybrid.svg",
            "fig09b_matrix_filled_hybrid_md.svg",
            "algorithm1_rnea.txt",
        ] {
            let text = std::fs::read_to_string(figures.join(robot).join(f))
                .unwrap_or_else(|e| panic!("{robot}/{f}: {e}"));
            assert!(!text.is_empty());
        }
    }
    let index = std::fs::read_to_string(figures.join("index.html")).unwrap();
    assert!(index.contains("puma560/fig01_factor_graph_known.svg"));
}

/// `--floating-base --contacts FILE`: Solo-12 on its four feet, forward dynamics: the report
/// draws the base as link 0 (`V̇₀`; `F₀` is given), the contact forces, their closures to the
/// world, and every ordering eliminates all 41 variables.
#[test]
fn explain_a_floating_base_on_contacts() {
    let dir = out_dir("floating");
    let (solo, feet) = solo12_feet("explain");
    let file = dir.join("x.html");
    for problem in ["forward", "inverse"] {
        ok(&[
            "explain",
            &solo,
            "--floating-base",
            "--contacts",
            &feet,
            "--problem",
            problem,
            "-o",
            file.to_str().unwrap(),
        ]);
        let html = std::fs::read_to_string(&file).unwrap();
        assert!(
            html.contains("root_joint: "),
            "the root joint's choice is listed"
        );
        let data = report_data(&html);
        let orderings = data["orderings"].as_array().unwrap();
        let names = ordering_names(orderings);
        let classic: &[&str] = match problem {
            "forward" => &["crba", "aba"],
            _ => &["rnea"],
        };
        assert_eq!(&names[..classic.len()], classic);
        assert_eq!(names.len(), classic.len() + 5);
        for o in orderings {
            let graph = o["graph"].as_str().unwrap();
            let nvars = graph.matches(" data-elim=").count();
            assert_eq!(o["steps"].as_array().unwrap().len(), nvars + 1);
            assert!(graph.contains("(6) wrench balance of the floating base"));
            assert_eq!(graph.matches("<g class=\"ground\">").count(), 4);
            match problem {
                "forward" => {
                    assert_eq!(nvars, 41, "V̇₀, 12 × (V̇, F, q̈), 4 contact forces");
                    assert!(graph.contains(">V\u{307}₀</text>"));
                    assert!(graph.contains(">F\u{2097}₄</text>"));
                    assert_eq!(graph.matches("closure (acceleration) factor of").count(), 4);
                }
                _ => {
                    assert_eq!(nvars, 41, "μ₀, 12 × (V̇, F, τ), 4 contact forces");
                    assert!(graph.contains(">μ₀</text>"));
                    let min_norm = "minimum-norm contact wrench factor of";
                    assert_eq!(graph.matches(min_norm).count(), 4);
                }
            }
            assert!(o["algorithm"].as_str().unwrap().contains("total:"));
        }
    }
    // Without contacts, the tree of a floating base: F₀ is a variable of inverse dynamics.
    ok(&[
        "explain",
        &solo,
        "--floating-base",
        "--problem",
        "inverse",
        "-o",
        file.to_str().unwrap(),
    ]);
    let html = std::fs::read_to_string(&file).unwrap();
    let data = report_data(&html);
    let graph = data["orderings"][0]["graph"].as_str().unwrap();
    assert!(graph.contains(">F₀</text>") && !graph.contains("Vdot[0]"));
}
