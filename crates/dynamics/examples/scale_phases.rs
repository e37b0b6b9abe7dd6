//! The phases of one solve, timed in one process, for `tools/scale.py`: model loading, graph,
//! plan and one solve (the median of several) per problem and ordering, and the peak resident
//! memory each phase adds (Linux: `/proc/self/clear_refs` resets `VmHWM` before a phase).
//!
//! ```text
//! cargo build --release -p fgdyn-dynamics --example scale_phases
//! target/release/examples/scale_phases MODEL.urdf [PROBLEM:ORDERING ...]
//! ```
//! PROBLEM is `inverse` or `forward`; the default is `forward:aba forward:md inverse:rnea`.
//! Prints one JSON object: `{"links", "load": [s, MB], "PROBLEM:ORDERING": {"graph": [s, MB],
//! "plan": [s, MB], "solve": [s, MB]}}` (MB: peak RSS above the RSS at the phase's start).

use fgdyn_dynamics::{DynamicsGraph, Input, Known, Ordering, Output};
use fgdyn_model::Robot;
use std::time::Instant;

/// `(VmRSS, VmHWM)` in MB, zeros where /proc is missing.
fn rss() -> (f64, f64) {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let kb = |key: &str| -> f64 {
        s.lines()
            .find(|l| l.starts_with(key))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(0.0)
            / 1024.0
    };
    (kb("VmRSS:"), kb("VmHWM:"))
}

/// Runs `f` and returns its value, seconds and the peak RSS it added (MB).
fn phase<T>(f: impl FnOnce() -> T) -> (T, f64, f64) {
    // "5" resets the peak resident set size to the current one.
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    let (before, _) = rss();
    let t = Instant::now();
    let v = f();
    let dt = t.elapsed().as_secs_f64();
    let (_, peak) = rss();
    (v, dt, (peak - before).max(0.0))
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(model) = args.first() else {
        eprintln!("usage: scale_phases MODEL.urdf [PROBLEM:ORDERING ...]");
        std::process::exit(2);
    };
    let mut specs: Vec<String> = args[1..].to_vec();
    if specs.is_empty() {
        specs = ["forward:aba", "forward:md", "inverse:rnea"]
            .map(String::from)
            .to_vec();
    }
    let (robot, t_load, m_load) = phase(|| Robot::from_urdf_file(model));
    let robot = robot.unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    let n = robot.dof();
    let mut out = format!("{{\"links\": {n}, \"load\": [{t_load:.6}, {m_load:.2}]");
    let q: Vec<f64> = (0..n).map(|i| 0.1 + 0.01 * (i % 7) as f64).collect();
    for spec in &specs {
        let (problem, ordering) = spec.split_once(':').expect("PROBLEM:ORDERING");
        let known = match problem {
            "inverse" => Known::Qdd,
            "forward" => Known::Tau,
            p => panic!("problem {p}"),
        };
        let ordering: Ordering = ordering.parse().expect("ordering");
        let (graph, t_graph, m_graph) = phase(|| DynamicsGraph::new(&robot, &vec![known; n]));
        let graph = graph.expect("graph");
        let (plan, t_plan, m_plan) = phase(|| graph.plan(&ordering));
        let plan = plan.expect("plan");
        let mut ws = plan.new_workspace();
        let mut o = Output::new(n);
        let input = Input::new(&q, &q, &q, &q);
        let mut times = Vec::new();
        let mut m_solve = 0.0f64;
        for _ in 0..5 {
            let (r, t, m) = phase(|| plan.solve_into(&mut ws, &input, &mut o));
            r.expect("solve");
            times.push(t);
            m_solve = m_solve.max(m);
        }
        times.sort_by(f64::total_cmp);
        let t_solve = times[times.len() / 2];
        out.push_str(&format!(
            ", \"{spec}\": {{\"graph\": [{t_graph:.6}, {m_graph:.2}], \"plan\": [{t_plan:.6}, {m_plan:.2}], \"solve\": [{t_solve:.7}, {m_solve:.2}]}}"
        ));
    }
    out.push('}');
    println!("{out}");
}
