//! Checks through the `fgdyn` binary, for what in-process checks cannot catch (a stack overflow
//! aborts the process) and for the `fgdyn solve` JSON Lines path: exit status, no panic, one
//! answer per case, graph == classic verdicts and values per line.

use crate::check::{verdict_class, Finding, State};
use fgdyn_classic::Known;
use fgdyn_model::Robot;
use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// What a run gave: exit status (`None`: killed by a signal or by the timeout), stdout, stderr.
pub struct Run {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
    pub timed_out: bool,
}

/// Runs `fgdyn args` with `stdin`, killed after `timeout`.
pub fn run(fgdyn: &Path, args: &[&str], stdin: &str, timeout: Duration) -> Run {
    let mut child = Command::new(fgdyn)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", fgdyn.display()));
    let mut input = child.stdin.take().expect("piped");
    let text = stdin.to_string();
    let writer = std::thread::spawn(move || {
        let _ = input.write_all(text.as_bytes());
    });
    // Read both pipes while the child runs (a full pipe would block it).
    let read = |mut r: Box<dyn std::io::Read + Send>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            let _ = r.read_to_end(&mut buf);
            String::from_utf8_lossy(&buf).into_owned()
        })
    };
    let stdout = read(Box::new(child.stdout.take().expect("piped")));
    let stderr = read(Box::new(child.stderr.take().expect("piped")));
    let start = Instant::now();
    let mut timed_out = false;
    while child.try_wait().ok().flatten().is_none() {
        if start.elapsed() > timeout {
            let _ = child.kill(); // our own child, by its handle
            timed_out = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let status = child.wait().expect("the child ends");
    let _ = writer.join();
    Run {
        code: status.code(),
        stdout: stdout.join().unwrap_or_default(),
        stderr: stderr.join().unwrap_or_default(),
        timed_out,
    }
}

/// Findings of a run whose acceptable exit statuses are `ok`.
fn judge(run: &Run, ok: &[i32], what: &str) -> Vec<Finding> {
    let mut f = Vec::new();
    if run.timed_out {
        f.push(Finding {
            class: "hang",
            detail: format!("{what}: no answer within the timeout"),
        });
    } else if run.stderr.contains("panicked") || !run.code.is_some_and(|c| ok.contains(&c)) {
        f.push(Finding {
            class: "crash",
            detail: format!("{what}: exit {:?}, stderr {:.300}", run.code, run.stderr),
        });
    }
    f
}

/// `fgdyn info FILE` on a model text (written to `dir`): exit 0 or 1, never a crash.
pub fn check_model(
    fgdyn: &Path,
    dir: &Path,
    text: &str,
    ext: &str,
    timeout: Duration,
) -> Vec<Finding> {
    let file: PathBuf = dir.join(format!("model.{ext}"));
    std::fs::write(&file, text).expect("the scratch folder is writable");
    let run = run(
        fgdyn,
        &["info", &file.display().to_string(), "--json"],
        "",
        timeout,
    );
    let mut f = judge(&run, &[0, 1], "fgdyn info");
    if run.code == Some(0) {
        // Masses are numbers (serde_json writes a non-finite number as null).
        let v: Value = serde_json::from_str(&run.stdout).unwrap_or(Value::Null);
        let bodies = v["bodies"].as_array().cloned().unwrap_or_default();
        let masses = [&v["total_mass"], &v["moving_mass"]]
            .into_iter()
            .chain(bodies.iter().map(|b| &b["mass"]));
        if !v.is_object() || masses.into_iter().any(|m| !m.is_number()) {
            let out: String = run.stdout.chars().take(300).collect();
            f.push(Finding {
                class: "nonfinite",
                detail: format!("fgdyn info --json: {out}"),
            });
        }
    }
    f
}

/// `q` and the known/unknown pattern of a case line (arrays in joint order, or objects by
/// joint name), or `None` when the line does not say (then both verdicts are errors anyway).
type CaseProblem = (Vec<f64>, Vec<f64>, Vec<Known>, Vec<f64>, Vec<f64>);

fn case_problem(robot: &Robot, line: &str) -> Option<CaseProblem> {
    let v: Value = serde_json::from_str(line.trim_start_matches('\u{feff}')).ok()?;
    let n = robot.dof();
    let get = |key: &str, j: usize| -> Option<&Value> {
        match &v[key] {
            Value::Array(a) => a.get(j).filter(|x| !x.is_null()),
            Value::Object(o) => o.get(&robot.joints[j].name).filter(|x| !x.is_null()),
            _ => None,
        }
    };
    let vector = |key: &str| {
        (0..n)
            .map(|j| get(key, j).and_then(Value::as_f64))
            .collect::<Option<Vec<f64>>>()
    };
    let (q, qd) = (vector("q")?, vector("qd")?);
    let given = |key: &str| -> Vec<f64> {
        (0..n)
            .map(|j| get(key, j).and_then(Value::as_f64).unwrap_or(0.0))
            .collect()
    };
    let known = (0..n)
        .map(
            |j| match (get("qdd", j).is_some(), get("tau", j).is_some()) {
                (true, false) => Some(Known::Qdd),
                (false, true) => Some(Known::Tau),
                _ => None,
            },
        )
        .collect::<Option<Vec<Known>>>()?;
    Some((q, qd, known, given("qdd"), given("tau")))
}

/// `fgdyn solve MODEL` on case lines, with the graph and the classic method: one answer per
/// line, finite numbers, the same verdicts, close values (verdicts of problems past
/// [`crate::check::ILL_CONDITIONED`] are `illcond`).
pub fn check_cases(
    fgdyn: &Path,
    model: &Path,
    robot: &Robot,
    cases: &[String],
    timeout: Duration,
) -> Vec<Finding> {
    let input: String = cases.iter().map(|c| format!("{c}\n")).collect();
    let expected = cases.iter().filter(|c| !c.trim().is_empty()).count();
    let model = model.display().to_string();
    let mut findings = Vec::new();
    let mut answers: Vec<Vec<Value>> = Vec::new();
    for method in ["graph", "classic"] {
        let run = run(
            fgdyn,
            &["solve", &model, "--method", method],
            &input,
            timeout,
        );
        findings.extend(judge(
            &run,
            &[0, 2],
            &format!("fgdyn solve --method {method}"),
        ));
        let lines: Vec<Value> = run
            .stdout
            .lines()
            .map(|l| serde_json::from_str(l).unwrap_or(Value::Null))
            .collect();
        if lines.len() != expected || lines.iter().any(|l| !l.is_object()) {
            findings.push(Finding {
                class: "lost",
                detail: format!("{method}: {} answers for {expected} cases", lines.len()),
            });
            return findings;
        }
        answers.push(lines);
    }
    let nums = |v: &Value| -> Vec<f64> {
        ["qdd", "tau"]
            .iter()
            .flat_map(|k| v[k].as_array().cloned().unwrap_or_default())
            .map(|x| x.as_f64().unwrap_or(f64::NAN))
            .collect()
    };
    for (k, (g, c)) in answers[0].iter().zip(&answers[1]).enumerate() {
        match (g.get("error"), c.get("error")) {
            (None, None) => {
                let (a, b) = (nums(g), nums(c));
                if a.iter().chain(&b).any(|x| !x.is_finite()) {
                    findings.push(Finding {
                        class: "nonfinite",
                        detail: format!("case {k}: {g} / {c}"),
                    });
                } else if !a
                    .iter()
                    .zip(&b)
                    .all(|(x, y)| (x - y).abs() <= 1e-6 * (1.0 + x.abs().max(y.abs())))
                {
                    findings.push(Finding {
                        class: "values",
                        detail: format!(
                            "case {k}: graph {g}, classic {c}, input {:.300}",
                            cases[k]
                        ),
                    });
                }
            }
            (Some(_), Some(_)) => {}
            _ => {
                let (class, k_m, k_g) = match case_problem(robot, &cases[k]) {
                    Some((q, qd, known, qdd, tau)) => {
                        verdict_class(robot, &State::new(&q, &qd, &known, &qdd, &tau))
                    }
                    None => ("verdict", f64::NAN, f64::NAN),
                };
                findings.push(Finding {
                    class,
                    detail: format!(
                        "case {k}: graph {g:.300}, classic {c:.300} (condition: M_uu {k_m:.3e}, graph {k_g:.3e}), input {:.300}",
                        cases[k]
                    ),
                })
            }
        }
    }
    findings
}
