//! In-process checks of a loaded model: random cases solved by the classical algorithms and by
//! the factor graph under several orderings; the verdicts (solved or error) must agree, solved
//! values must be finite and agree, and every answer must satisfy the equations of motion.

use crate::rng::Rng;
use fgdyn_classic::{self as classic, Gravity, Known};
use fgdyn_dynamics::{self as dynamics, DynamicsGraph, Ordering};
use fgdyn_model::Robot;
use fgdyn_spatial::{Twist, Vec3};

/// What a check found wrong, by class.
#[derive(Clone, Debug)]
pub struct Finding {
    /// `nonfinite`, `wrong` (an answer that misses the equations), `verdict` (solved by one
    /// method, refused by another: the pivot test of elim, another engineer's), `plan`.
    pub class: &'static str,
    /// What happened.
    pub detail: String,
}

/// The answer of one method: complete (q̈, τ), or the error text.
type Answer = Result<(Vec<f64>, Vec<f64>), String>;

fn finite(a: &Answer) -> bool {
    match a {
        Ok((x, y)) => x.iter().chain(y).all(|v| v.is_finite()),
        Err(_) => true,
    }
}

/// `max |rnea(q, q̇, q̈) − τ|` relative to the size of the terms, or `None` if RNEA fails.
fn residual(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    tau: &[f64],
    g: &Gravity,
) -> Option<f64> {
    let n = robot.dof();
    let zero = vec![0.0; n];
    let full = classic::rnea(robot, q, qd, qdd, g, None).ok()?;
    let inertial = classic::rnea(robot, q, &zero, qdd, &Gravity(Vec3::zeros()), None).ok()?;
    let bias = classic::rnea(robot, q, qd, &zero, g, None).ok()?;
    let amax = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let scale = 1e-300 + amax(tau) + amax(&inertial) + amax(&bias);
    let r = full
        .iter()
        .zip(tau)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    Some(r / scale)
}

fn classic_answer(
    robot: &Robot,
    q: &[f64],
    qd: &[f64],
    known: &[Known],
    qdd: &[f64],
    tau: &[f64],
    g: &Gravity,
) -> Answer {
    let mut data = classic::Data::new(robot);
    let (mut a, mut t) = (qdd.to_vec(), tau.to_vec());
    classic::hybrid_into(robot, &mut data, q, qd, known, g, None, &mut a, &mut t)
        .map_err(|e| e.to_string())?;
    Ok((a, t))
}

#[allow(clippy::too_many_arguments)]
fn graph_answer(
    robot: &Robot,
    ordering: &Ordering,
    q: &[f64],
    qd: &[f64],
    known: &[dynamics::Known],
    qdd: &[f64],
    tau: &[f64],
    g: &Gravity,
) -> Result<Answer, String> {
    let plan = DynamicsGraph::new(robot, known)
        .and_then(|graph| graph.plan(ordering))
        .map_err(|e| e.to_string())?;
    let mut ws = plan.new_workspace();
    let mut out = dynamics::Output::new(robot.dof());
    let input = dynamics::Input {
        q,
        qd,
        qdd,
        tau,
        gravity: g.0,
        base_accel: Twist::zeros(),
        ext: None,
    };
    Ok(plan
        .solve_into(&mut ws, &input, &mut out)
        .map(|_| (out.qdd.clone(), out.tau.clone()))
        .map_err(|e| e.to_string()))
}

fn value(rng: &mut Rng) -> f64 {
    match rng.below(40) {
        0 => *rng.pick(&[0.0, 1e-300, -1e300, 1e150, 1e-12, 1e12]),
        _ => rng.range(-3.0, 3.0),
    }
}

/// A few random cases on `robot`; every finding.
pub fn check(robot: &Robot, rng: &mut Rng) -> Vec<Finding> {
    let n = robot.dof();
    let mut findings = Vec::new();
    if n == 0 || n > 40 {
        return findings;
    }
    let orderings = Ordering::all();
    for _ in 0..2 {
        let q: Vec<f64> = (0..n).map(|_| value(rng)).collect();
        let qd: Vec<f64> = (0..n).map(|_| value(rng)).collect();
        let qdd: Vec<f64> = (0..n).map(|_| value(rng)).collect();
        let tau: Vec<f64> = (0..n).map(|_| value(rng)).collect();
        let pattern = rng.below(3);
        let known: Vec<Known> = (0..n)
            .map(|_| match pattern {
                0 => Known::Qdd,
                1 => Known::Tau,
                _ if rng.chance(0.5) => Known::Qdd,
                _ => Known::Tau,
            })
            .collect();
        let gknown: Vec<dynamics::Known> = known
            .iter()
            .map(|k| match k {
                Known::Qdd => dynamics::Known::Qdd,
                Known::Tau => dynamics::Known::Tau,
            })
            .collect();
        let g = Gravity::default();
        let reference = classic_answer(robot, &q, &qd, &known, &qdd, &tau, &g);
        let case = || format!("q {q:?} qd {qd:?} known {known:?} qdd {qdd:?} tau {tau:?}");
        if !finite(&reference) {
            findings.push(Finding {
                class: "nonfinite",
                detail: format!("classic: {reference:?} for {}", case()),
            });
        }
        let picks = [rng.below(orderings.len()), rng.below(orderings.len())];
        for &k in &picks {
            let ordering = &orderings[k];
            let answer = match graph_answer(robot, ordering, &q, &qd, &gknown, &qdd, &tau, &g) {
                Ok(a) => a,
                // The named orderings do not fit every pattern; the generic ones always plan.
                Err(e) if matches!(ordering, Ordering::Rnea | Ordering::Crba | Ordering::Aba) => {
                    let _ = e;
                    continue;
                }
                Err(e) => {
                    findings.push(Finding {
                        class: "plan",
                        detail: format!("{}: {e}", ordering.name()),
                    });
                    continue;
                }
            };
            if !finite(&answer) {
                findings.push(Finding {
                    class: "nonfinite",
                    detail: format!("{}: {answer:?} for {}", ordering.name(), case()),
                });
                continue;
            }
            match (&reference, &answer) {
                (Ok((a1, t1)), Ok((a2, t2))) => {
                    let close = a1
                        .iter()
                        .chain(t1)
                        .zip(a2.iter().chain(t2))
                        .all(|(x, y)| (x - y).abs() <= 1e-6 * (1.0 + x.abs().max(y.abs())));
                    if close {
                        continue;
                    }
                    // Disagreeing values: an answer that misses the equations is wrong.
                    let r1 = residual(robot, &q, &qd, a1, t1, &g);
                    let r2 = residual(robot, &q, &qd, a2, t2, &g);
                    for (who, r) in [("classic", r1), (ordering.name(), r2)] {
                        if r.is_some_and(|r| r > 1e-6) {
                            findings.push(Finding {
                                class: "wrong",
                                detail: format!("{who}: residual {r:?} (classic {a1:?} {t1:?}, graph {a2:?} {t2:?}) for {}", case()),
                            });
                        }
                    }
                }
                (Err(e1), Err(_)) => {
                    let _ = e1;
                }
                (r, a) => findings.push(Finding {
                    class: "verdict",
                    detail: format!(
                        "classic {} but {} {} for {}",
                        r.as_ref()
                            .map_or_else(|e| format!("refuses ({e})"), |_| "solves".into()),
                        ordering.name(),
                        a.as_ref().map_or_else(
                            |e| format!("refuses ({e})"),
                            |s| format!("solves ({s:?})")
                        ),
                        case()
                    ),
                }),
            }
        }
    }
    findings
}
