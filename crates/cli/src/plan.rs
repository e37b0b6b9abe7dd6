//! `fgdyn plan`: the symbolic elimination of a dynamics factor graph, as JSON or a summary.

use crate::model::ModelOpts;
use crate::problem::{ModelProblem, Problem};
use crate::CliError;
use serde_json::{json, Value};
use std::fmt::Write;

/// The output of `fgdyn plan MODEL ...`.
pub fn run(target: &ModelProblem, opts: &ModelOpts, as_json: bool) -> Result<String, CliError> {
    let problem = target.load(opts)?;
    let robot = &problem.robot;
    let lp = &problem.plan;
    if lp.dynamics_graph().num_loops() > 0 {
        let names: Vec<&str> = lp
            .dynamics_graph()
            .loop_specs()
            .map(|l| l.name.as_str())
            .collect();
        let header = format!(
            "closed-loop dynamics of \"{}\" ({} tree joints{}, loop joints {}; mobility {}{})",
            robot.name,
            robot.dof(),
            if robot.floating_base.is_some() {
                " and a floating base"
            } else {
                ""
            },
            names.join(", "),
            lp.dynamics_graph().mobility(),
            if lp.dynamics_graph().is_min_norm() {
                "; redundant actuation: minimum-norm torques"
            } else {
                ""
            }
        );
        return Ok(if as_json {
            format!("{}\n", json_of(lp.plan()))
        } else {
            text_of(&header, lp.ordering_name(), lp.plan())
        });
    }
    Ok(if as_json {
        format!("{}\n", plan_json(&problem))
    } else {
        plan_text(&problem)
    })
}

/// `{"ordering", "conditionals": [{"frontal", "parents"}], "cliques": [{"frontals",
/// "separator"}], "width", "fill_in", "flops"}` on one line, keys in this order, variables by
/// name.
pub fn plan_json(problem: &Problem) -> String {
    json_of(problem.plan.plan())
}

fn json_of(plan: &fgdyn_elim::Plan) -> String {
    let names =
        |vs: &[fgdyn_elim::VarId]| -> Vec<&str> { vs.iter().map(|&v| plan.var_name(v)).collect() };
    let conditionals: Vec<Value> = plan
        .conditionals()
        .iter()
        .map(|c| json!({"frontal": [plan.var_name(c.frontal)], "parents": names(&c.parents)}))
        .collect();
    let tree = plan.bayes_tree();
    let cliques: Vec<Value> = tree
        .cliques
        .iter()
        .map(|c| json!({"frontals": names(&c.frontals), "separator": names(&c.separator)}))
        .collect();
    // serde_json sorts object keys: write the top level by hand to keep the documented order.
    let fields: [(&str, Value); 6] = [
        ("ordering", json!(names(plan.ordering().as_slice()))),
        ("conditionals", Value::Array(conditionals)),
        ("cliques", Value::Array(cliques)),
        ("width", json!(tree.width())),
        ("fill_in", json!(plan.fill_in())),
        ("flops", json!(plan.flops())),
    ];
    let body: Vec<String> = fields
        .iter()
        .map(|(k, v)| format!("{}:{v}", Value::from(*k)))
        .collect();
    format!("{{{}}}", body.join(","))
}

/// A readable summary: problem, ordering, Bayes net, Bayes tree, statistics.
pub fn plan_text(problem: &Problem) -> String {
    let graph = problem.plan.dynamics_graph();
    let robot = &problem.robot;
    // In info order: a floating base's root joint first.
    let known: Vec<String> = (robot.floating_base.iter().map(|f| &f.joint_name))
        .chain(robot.joints.iter().map(|j| &j.name))
        .zip(&problem.known)
        .map(|(j, k)| {
            let what = match k {
                fgdyn_model::Known::Qdd => "qdd",
                fgdyn_model::Known::Tau => "tau",
            };
            format!("{j}={what}")
        })
        .collect();
    let header = format!(
        "{} of \"{}\" ({} joints; known: {})",
        graph.problem_name(),
        robot.name,
        robot.dof(),
        known.join(", ")
    );
    text_of(&header, problem.ordering.name(), problem.plan.plan())
}

/// The summary of `plan` under `header`.
fn text_of(header: &str, ordering: &str, plan: &fgdyn_elim::Plan) -> String {
    let names = |vs: &[fgdyn_elim::VarId]| -> String {
        vs.iter()
            .map(|&v| plan.var_name(v))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut s = String::new();
    let _ = writeln!(s, "{header}");
    let _ = writeln!(
        s,
        "ordering {}: {}",
        ordering,
        names(plan.ordering().as_slice())
    );
    let _ = writeln!(
        s,
        "Bayes net ({} conditionals, elimination order):",
        plan.conditionals().len()
    );
    for c in plan.conditionals() {
        let frontal = plan.var_name(c.frontal);
        if c.parents.is_empty() {
            let _ = writeln!(s, "  {frontal}");
        } else {
            let _ = writeln!(s, "  {frontal} | {}", names(&c.parents));
        }
    }
    let tree = plan.bayes_tree();
    let _ = writeln!(s, "Bayes tree ({} cliques):", tree.cliques.len());
    for (k, c) in tree.cliques.iter().enumerate() {
        let parent = c
            .parent
            .map(|p| format!(", parent #{p}"))
            .unwrap_or_default();
        if c.separator.is_empty() {
            let _ = writeln!(s, "  #{k}: {}{parent}", names(&c.frontals));
        } else {
            let _ = writeln!(
                s,
                "  #{k}: {} : {}{parent}",
                names(&c.frontals),
                names(&c.separator)
            );
        }
    }
    let _ = writeln!(
        s,
        "width {}, fill-in {}, flops {}",
        tree.width(),
        plan.fill_in(),
        plan.flops()
    );
    s
}
