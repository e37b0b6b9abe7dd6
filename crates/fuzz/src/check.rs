//! In-process checks of a loaded model: random cases solved by the classical algorithms and by
//! the factor graph under several orderings; the verdicts (solved or error) must agree, solved
//! values must be finite and agree, and every answer must satisfy the equations of motion.

use crate::rng::Rng;
use fgdyn_classic::{self as classic, Gravity, Known};
use fgdyn_dynamics::{self as dynamics, DynamicsGraph, Ordering};
use fgdyn_model::Robot;
use fgdyn_spatial::Twist;

/// What a check found wrong, by class.
#[derive(Clone, Debug)]
pub struct Finding {
    /// `nonfinite`, `wrong` (an answer that misses the equations), `verdict` (solved by one
    /// method, refused by another), `illcond` and `overflow` (the same on a problem double
    /// precision cannot decide: [`verdict_class`]; not failures), `plan`.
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
    classic::rnea_residual(robot, (q, qd), (qdd, tau), g).ok()
}

/// The harness's bound on conditioning (see [`condition`]): a verdict disagreement on a
/// problem with `condition ≥ ILL_CONDITIONED` is classified `illcond`, not `verdict`. At this
/// bound `κ ε` (ε = 2.2e-16) reaches 1e-6, the harness's own tolerance on values: a
/// backward-stable solve may then differ from the exact answer, and two solves from each
/// other, by more than the harness accepts, so double precision cannot decide the problem to
/// the harness's standard (and a rank-revealing refusal, `RANK_TOL` 1e-11 against magnitudes
/// that bound the entries from above, is as right as a solve). Below it every disagreement is
/// a finding.
pub const ILL_CONDITIONED: f64 = 1e-6 / f64::EPSILON;

/// The condition of the linear system a hybrid problem solves: the joint-space inertia
/// matrix restricted to the joints of unknown q̈, `M_uu` (classic CRBA at `q`), after Jacobi
/// scaling (`S = D^-1/2 M_uu D^-1/2`, `D = diag M_uu`; within a factor `n` of the best diagonal
/// scaling, van der Sluis, so units of prismatic vs revolute joints do not count), as
/// `κ₂(S) = λmax / λmin` of its symmetric eigenvalues. 1 when no q̈ is unknown (no system to
/// solve); infinite when `M_uu` has a non-positive or non-finite diagonal entry or eigenvalue
/// (numerically singular or not a mass matrix).
pub fn condition(robot: &Robot, q: &[f64], known: &[Known]) -> f64 {
    let unknown: Vec<usize> = (0..known.len())
        .filter(|&j| known[j] == Known::Tau)
        .collect();
    if unknown.is_empty() {
        return 1.0;
    }
    let Ok(m) = classic::crba(robot, q) else {
        return f64::INFINITY;
    };
    let k = unknown.len();
    let d: Vec<f64> = unknown.iter().map(|&j| m[(j, j)]).collect();
    if d.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
        return f64::INFINITY;
    }
    let s = nalgebra::DMatrix::from_fn(k, k, |a, b| {
        m[(unknown[a], unknown[b])] / (d[a].sqrt() * d[b].sqrt())
    });
    if s.iter().any(|x| !x.is_finite()) {
        return f64::INFINITY;
    }
    let eig = s.symmetric_eigenvalues();
    let (lo, hi) = eig.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| {
        (lo.min(x), hi.max(x))
    });
    if lo > 0.0 && lo.is_finite() {
        hi / lo
    } else {
        f64::INFINITY
    }
}

/// `|q̇|` from which the velocity products of the equations overflow: `√f64::MAX` ≈ 1.34e154.
pub const OVERFLOW_VELOCITY: f64 = 1.3407807929942596e154;

/// The class of a verdict disagreement and the two conditions: `overflow` when some
/// `|q̇_j| ≥ OVERFLOW_VELOCITY` (both verdicts acceptable: a finite answer or "non-finite
/// values"); `illcond` when the
/// mass-matrix block's [`condition`] or the graph system's [`graph_condition`] (the same for
/// every ordering: an ordering only permutes the elimination) is at least
/// [`ILL_CONDITIONED`], else `verdict`.
pub fn verdict_class(robot: &Robot, state: &State) -> (&'static str, f64, f64) {
    let State { q, qd, known, .. } = *state;
    // Products of two velocities (ad(V)ᵀ G V, ad(V) A q̇) are not representable past
    // √f64::MAX: which formulation overflows then depends on the exact zeros it multiplies.
    if qd.iter().any(|x| x.abs() >= OVERFLOW_VELOCITY) {
        return ("overflow", f64::NAN, f64::NAN);
    }
    let k_m = condition(robot, q, known);
    let natural = Ordering::Generic(dynamics::OrderingMethod::Natural);
    let g = Gravity::default();
    let k_g = graph_answer(robot, &natural, state, &g, true).map_or(f64::INFINITY, |(_, k)| k);
    let class = if k_m.max(k_g) >= ILL_CONDITIONED {
        "illcond"
    } else {
        "verdict"
    };
    (class, k_m, k_g)
}

/// The condition of the factor graph's own linear system for this case, `κ₂` of the dense
/// `A` (`Graph::dense` of the filled values) after one row and one column equilibration
/// (rows, then columns, scaled to a largest entry of 1, as LAPACK's `dgeequ`): the graph
/// eliminates this system, wrenches and twist accelerations included, whose conditioning can
/// exceed `M_uu`'s (an inertia of 1e300 kg m² about an axis no joint turns, a prismatic link
/// 1e150 m out). Infinite for a non-square system or non-finite values.
fn graph_condition(plan: &dynamics::DynamicsPlan, values: &[f64]) -> f64 {
    let Ok(sys) = plan.dynamics_graph().graph().dense(values) else {
        return f64::INFINITY;
    };
    let (r, c) = (sys.rows, sys.cols);
    if r != c || sys.hard_rows != r || r == 0 {
        return f64::INFINITY;
    }
    let mut a = nalgebra::DMatrix::from_row_slice(r, c, &sys.a);
    if a.iter().any(|x| !x.is_finite()) {
        return f64::INFINITY;
    }
    for i in 0..r {
        let m = a.row(i).amax();
        if m > 0.0 {
            a.row_mut(i).scale_mut(1.0 / m);
        }
    }
    for j in 0..c {
        let m = a.column(j).amax();
        if m > 0.0 {
            a.column_mut(j).scale_mut(1.0 / m);
        }
    }
    let sv = a.singular_values();
    let (lo, hi) = sv.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| {
        (lo.min(x), hi.max(x))
    });
    if lo > 0.0 {
        hi / lo
    } else {
        f64::INFINITY
    }
}

/// One hybrid-dynamics case: the state, what is known at each joint, and the given q̈ and τ
/// (entries of the other kind ignored).
#[derive(Clone, Copy)]
pub struct State<'a> {
    pub q: &'a [f64],
    pub qd: &'a [f64],
    pub known: &'a [Known],
    pub qdd: &'a [f64],
    pub tau: &'a [f64],
}

impl<'a> State<'a> {
    pub fn new(
        q: &'a [f64],
        qd: &'a [f64],
        known: &'a [Known],
        qdd: &'a [f64],
        tau: &'a [f64],
    ) -> Self {
        State {
            q,
            qd,
            known,
            qdd,
            tau,
        }
    }
}

fn classic_answer(robot: &Robot, s: &State, g: &Gravity) -> Answer {
    let mut data = classic::Data::new(robot);
    let (mut a, mut t) = (s.qdd.to_vec(), s.tau.to_vec());
    classic::hybrid_into(
        robot, &mut data, s.q, s.qd, s.known, g, None, &mut a, &mut t,
    )
    .map_err(|e| e.to_string())?;
    Ok((a, t))
}

/// The graph's answer under `ordering`, and the condition of its system ([`graph_condition`],
/// computed only when `condition` is asked for).
fn graph_answer(
    robot: &Robot,
    ordering: &Ordering,
    state: &State,
    g: &Gravity,
    condition: bool,
) -> Result<(Answer, f64), String> {
    // Classic solves the spanning tree: so does the graph here (no loops; `new` would close
    // the robot's own loop-closing joints).
    let tree = dynamics::LoopProblem::from_known(state.known);
    let plan = DynamicsGraph::with_loops(robot, &[], tree)
        .and_then(|graph| graph.plan(ordering))
        .map_err(|e| e.to_string())?;
    let mut ws = plan.new_workspace();
    let mut out = dynamics::Output::new(robot.dof());
    let input = dynamics::Input {
        q: state.q,
        qd: state.qd,
        qdd: state.qdd,
        tau: state.tau,
        gravity: g.0,
        base_accel: Twist::zeros(),
        ext: None,
    };
    let answer = plan
        .solve_into(&mut ws, &input, &mut out)
        .map(|_| (out.qdd.clone(), out.tau.clone()))
        .map_err(|e| e.to_string());
    let kappa = if condition {
        graph_condition(&plan, ws.values())
    } else {
        1.0
    };
    Ok((answer, kappa))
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
        let g = Gravity::default();
        let state = State::new(&q, &qd, &known, &qdd, &tau);
        let reference = classic_answer(robot, &state, &g);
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
            let answer = match graph_answer(robot, ordering, &state, &g, false).map(|(a, _)| a) {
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
                    // The conditions of both formulations, for triage (as for verdicts).
                    let mut conditions = None;
                    for (who, r) in [("classic", r1), (ordering.name(), r2)] {
                        if r.is_some_and(|r| r > 1e-6) {
                            let (c, k_m, k_g) =
                                *conditions.get_or_insert_with(|| verdict_class(robot, &state));
                            findings.push(Finding {
                                class: "wrong",
                                detail: format!("{who}: residual {r:?} (conditions: {c}, M_uu {k_m:.3e}, graph {k_g:.3e}) (classic {a1:?} {t1:?}, graph {a2:?} {t2:?}) for {}", case()),
                            });
                        }
                    }
                }
                (Err(e1), Err(_)) => {
                    let _ = e1;
                }
                (r, a) => {
                    // The conditions of both formulations: the mass-matrix block and the
                    // graph's own system.
                    let (class, k_m, k_g) = verdict_class(robot, &state);
                    findings.push(Finding {
                        class,
                        detail: format!(
                        "classic {} but {} {} (condition: M_uu {k_m:.3e}, graph {k_g:.3e}) for {}",
                        r.as_ref()
                            .map_or_else(|e| format!("refuses ({e})"), |_| "solves".into()),
                        ordering.name(),
                        a.as_ref().map_or_else(
                            |e| format!("refuses ({e})"),
                            |s| format!("solves ({s:?})")
                        ),
                        case()
                    ),
                    })
                }
            }
        }
    }
    findings
}
