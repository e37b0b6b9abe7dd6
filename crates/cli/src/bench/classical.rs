//! The classical algorithms of `fgdyn-classic` next to the graph rows, and the reference values
//! every ordering is checked against.

use super::*;

/// A classical algorithm on the states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClassicAlgo {
    Rnea,
    Aba,
    FdCrba,
    /// The joint-space inertia matrix only (a row that does not solve the problem, for the
    /// comparison with Pinocchio's crba).
    Crba,
    Hybrid,
}

impl ClassicAlgo {
    pub fn name(self) -> &'static str {
        match self {
            ClassicAlgo::Rnea => "rnea",
            ClassicAlgo::Aba => "aba",
            ClassicAlgo::FdCrba => "fd_crba",
            ClassicAlgo::Crba => "crba",
            ClassicAlgo::Hybrid => "hybrid",
        }
    }
}

/// The classical algorithms of a problem: inverse → RNEA; forward → ABA, CRBA + Cholesky and
/// CRBA alone (M(q), not a solve); hybrid → the articulated-body hybrid algorithm.
pub(super) fn classic_algos(robot: &Robot, known: &[Known]) -> Vec<ClassicAlgo> {
    let floating = robot.floating_base.is_some();
    if known.iter().all(|k| *k == Known::Qdd) {
        vec![ClassicAlgo::Rnea]
    } else if known.iter().all(|k| *k == Known::Tau) && floating {
        vec![ClassicAlgo::Aba]
    } else if known.iter().all(|k| *k == Known::Tau) {
        vec![ClassicAlgo::Aba, ClassicAlgo::FdCrba, ClassicAlgo::Crba]
    } else {
        vec![ClassicAlgo::Hybrid]
    }
}

/// Runs `algo` on every state once (checking it) and returns a closure-free timing of it.
pub(super) fn time_classic(
    robot: &Robot,
    states: &States,
    known: &[Known],
    algo: ClassicAlgo,
    reps: usize,
) -> Result<Timing, CliError> {
    let n = robot.nv();
    let mut data = Data::new(robot);
    let gravity = Gravity::default();
    let (mut out, mut qdd_buf, mut tau_buf) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    // The free-flyer versions on a floating base (same arguments, nv-vectors).
    let floating = robot.floating_base.is_some();
    let (rnea, aba): (SolveInto, SolveInto) = match floating {
        false => (classic::rnea_into, classic::aba_into),
        true => (classic::rnea_ff_into, classic::aba_ff_into),
    };
    // The algorithms of one input vector: the function and whether that input is q̈ (else τ).
    let one_input = match algo {
        ClassicAlgo::Rnea => Some((rnea, true)),
        ClassicAlgo::Aba => Some((aba, false)),
        ClassicAlgo::FdCrba => Some((classic::forward_dynamics_crba_into as SolveInto, false)),
        ClassicAlgo::Crba | ClassicAlgo::Hybrid => None,
    };
    let hybrid = match floating {
        false => classic::hybrid_into,
        true => classic::hybrid_ff_into,
    };
    let mut call = |k: usize| -> Result<f64, classic::ClassicError> {
        let r = states.range(k);
        let (q, qd) = (&states.q[states.range_q(k)], &states.qd[r.clone()]);
        match (algo, one_input) {
            (_, Some((f, from_qdd))) => {
                let given = if from_qdd {
                    &states.qdd[r]
                } else {
                    &states.tau[r]
                };
                f(robot, &mut data, q, qd, given, &gravity, None, &mut out)?
            }
            (ClassicAlgo::Crba, None) => {
                classic::crba_into(robot, &mut data, q)?;
                out[0] = data.mass_matrix[(0, n - 1)];
            }
            (_, None) => {
                qdd_buf.copy_from_slice(&states.qdd[r.clone()]);
                tau_buf.copy_from_slice(&states.tau[r]);
                hybrid(
                    robot,
                    &mut data,
                    q,
                    qd,
                    known,
                    &gravity,
                    None,
                    &mut qdd_buf,
                    &mut tau_buf,
                )?;
                out[0] = qdd_buf[n - 1] + tau_buf[0];
            }
        }
        Ok(out[0])
    };
    for k in 0..states.count {
        call(k)
            .map_err(|e| CliError::Other(format!("classic {} on state {k}: {e}", algo.name())))?;
    }
    Ok(time_calls(reps, states.count, MIN_BATCH, |k| {
        call(k).unwrap_or(0.0)
    }))
}

/// (q̈, τ) of every state by the classical algorithm of the problem (for the check).
pub(super) fn classic_reference(
    robot: &Robot,
    states: &States,
    known: &[Known],
) -> Result<(Vec<f64>, Vec<f64>), CliError> {
    let mut data = Data::new(robot);
    let (mut qdd, mut tau) = (states.qdd.clone(), states.tau.clone());
    let hybrid = match robot.floating_base {
        None => classic::hybrid_into,
        Some(_) => classic::hybrid_ff_into,
    };
    for k in 0..states.count {
        let r = states.range(k);
        hybrid(
            robot,
            &mut data,
            &states.q[states.range_q(k)],
            &states.qd[r.clone()],
            known,
            &Gravity::default(),
            None,
            &mut qdd[r.clone()],
            &mut tau[r],
        )
        .map_err(|e| CliError::Other(format!("classic reference, state {k}: {e}")))?;
    }
    debug_assert_eq!(qdd.len(), robot.nv() * states.count);
    Ok((qdd, tau))
}

/// (q̈, τ) of every state by `fgdyn-classic`'s contact solves (the check with `--contacts`).
pub(super) fn contact_reference(
    robot: &Robot,
    states: &States,
    known: &[Known],
    contacts: &[Contact],
) -> Result<(Vec<f64>, Vec<f64>), CliError> {
    let mut data = Data::new(robot);
    let (mut qdd, mut tau) = (states.qdd.clone(), states.tau.clone());
    for k in 0..states.count {
        let r = states.range(k);
        let s = classic::hybrid_contacts(
            robot,
            &mut data,
            &states.q[states.range_q(k)],
            &states.qd[r.clone()],
            known,
            &states.qdd[r.clone()],
            &states.tau[r.clone()],
            contacts,
            &Gravity::default(),
            None,
        )
        .map_err(|e| CliError::Other(format!("classic reference with contacts, state {k}: {e}")))?;
        qdd[r.clone()].copy_from_slice(&s.qdd);
        tau[r].copy_from_slice(&s.tau);
    }
    Ok((qdd, tau))
}
