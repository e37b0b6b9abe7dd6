//! Rendering: the solve contract's JSON objects and plain-text tables.

use crate::case::Case;
use crate::solve::Solution;
use fgdyn_classic::Known;
use fgdyn_model::Robot;
use serde_json::{json, Value};

/// The output object of one solved case (keys: joints, q, qd, qdd, tau; with `--derivatives`
/// also derivatives; with contacts also contact_wrenches).
pub fn solution_json(robot: &Robot, case: &Case, sol: &Solution) -> Value {
    let mut v = json!({
        "joints": robot.joint_names(),
        "q": case.q,
        "qd": case.qd,
        "qdd": sol.qdd,
        "tau": sol.tau,
    });
    if let Some(w) = &sol.contact_wrenches {
        v["contact_wrenches"] = json!(w);
    }
    if let Some(d) = &sol.derivatives {
        v["derivatives"] = derivatives_json(d);
    }
    v
}

/// The `"derivatives"` object: each matrix as its rows (`nv` rows of `nv` columns); with
/// loops or contacts also the loop wrenches' rows (`6` per loop joint or contact, `nv` columns)
/// and, with loops between bodies, the `independent` columns (CONTRACT.md).
pub fn derivatives_json(d: &fgdyn_dynamics::Derivatives) -> Value {
    let nv = d.d_solved_d_q.ncols();
    let rows = |m: &dyn std::ops::Index<(usize, usize), Output = f64>, r: usize| {
        (0..r)
            .map(|i| (0..nv).map(|j| m[(i, j)]).collect())
            .collect::<Vec<Vec<f64>>>()
    };
    let n = d.d_solved_d_q.nrows();
    let nl = d.d_loop_wrench_d_q.nrows();
    let mut v = json!({
        "d_solved_d_q": rows(&d.d_solved_d_q, n),
        "d_solved_d_qd": rows(&d.d_solved_d_qd, n),
        "d_solved_d_known": rows(&d.d_solved_d_known, n),
    });
    if nl > 0 {
        v["d_loop_wrench_d_q"] = json!(rows(&d.d_loop_wrench_d_q, nl));
        v["d_loop_wrench_d_qd"] = json!(rows(&d.d_loop_wrench_d_qd, nl));
        v["d_loop_wrench_d_known"] = json!(rows(&d.d_loop_wrench_d_known, nl));
    }
    if d.independent.len() != nv {
        v["independent"] = json!(d.independent);
    }
    v
}

/// The output object of a failed case.
pub fn error_json(message: &str) -> Value {
    json!({ "error": message })
}

/// Column alignment.
#[derive(Clone, Copy)]
pub enum Align {
    /// Text.
    Left,
    /// Numbers.
    Right,
}

/// A plain-text table with a header row, columns two spaces apart, each line indented by two.
pub fn table(headers: &[&str], align: &[Align], rows: &[Vec<String>]) -> String {
    let mut width: Vec<usize> = headers.iter().map(|h| h.chars().count()).collect();
    for row in rows {
        for (c, cell) in row.iter().enumerate() {
            width[c] = width[c].max(cell.chars().count());
        }
    }
    let mut out = String::new();
    let mut line = |cells: Vec<&str>| {
        let mut s = String::from(" ");
        for (c, cell) in cells.iter().enumerate() {
            let pad = width[c] - cell.chars().count();
            s.push(' ');
            match align[c] {
                Align::Left => {
                    s.push_str(cell);
                    s.push_str(&" ".repeat(pad));
                }
                Align::Right => {
                    s.push_str(&" ".repeat(pad));
                    s.push_str(cell);
                }
            }
            s.push(' ');
        }
        out.push_str(s.trim_end());
        out.push('\n');
    };
    line(headers.to_vec());
    let rule: Vec<String> = width.iter().map(|w| "-".repeat(*w)).collect();
    line(rule.iter().map(String::as_str).collect());
    for row in rows {
        line(row.iter().map(String::as_str).collect());
    }
    out
}

/// A number for a human table: 6 decimals, scientific when very large or small.
pub fn num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 {
        "0".to_string()
    } else if !(1e-4..1e6).contains(&a) {
        format!("{x:.6e}")
    } else {
        format!("{x:.6}")
    }
}

/// A number for `info`: up to 6 decimals, trailing zeros dropped.
pub fn short(x: f64) -> String {
    let s = num(x);
    if s.contains('e') || !s.contains('.') {
        return s;
    }
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The joint, q, qd, qdd, tau table of a solved case; solved values are marked `*`.
pub fn solution_table(robot: &Robot, case: &Case, sol: &Solution) -> String {
    let rows: Vec<Vec<String>> = (0..robot.dof())
        .map(|j| {
            let (a, t) = match case.known[j] {
                Known::Qdd => (num(sol.qdd[j]), format!("{}*", num(sol.tau[j]))),
                Known::Tau => (format!("{}*", num(sol.qdd[j])), num(sol.tau[j])),
            };
            vec![
                robot.joints[j].name.clone(),
                num(case.q[j]),
                num(case.qd[j]),
                a,
                t,
            ]
        })
        .collect();
    use Align::*;
    let mut s = table(
        &["joint", "q", "qd", "qdd", "tau"],
        &[Left, Right, Right, Right, Right],
        &rows,
    );
    s.push_str("  (* = solved; q in rad or m, qd in /s, qdd in /s^2, tau in N m or N)\n");
    s
}
