//! Derivative batches: [`derivatives_batch_into`] splits the states across threads as
//! [`super::solve_batch_into`] does, and on each thread solves [`fgdyn_elim::LANES`] states at a
//! time through the lane executor, then computes each state's derivatives from its lane
//! (`graph/derivatives/lanes.rs`).

use super::{run_chunks, Share};
use crate::graph::DerivativeLanes;
use crate::pool::Pool;
use crate::{Derivatives, DynamicsError, DynamicsPlan, Input, Output};

/// Per-thread buffers of [`derivatives_batch_into`]: make one with
/// [`DynamicsPlan::new_derivative_batch_workspace`] and reuse it. Batches on one thread
/// allocate nothing; on more, the first batch spawns the worker threads (kept until the
/// workspace is dropped) and each batch allocates four short vectors (one entry per worker).
#[derive(Debug)]
pub struct DerivativeBatchWorkspace {
    threads: Vec<DerivativeLanes>,
    /// The [`DynamicsPlan`] it was made for.
    plan_id: u64,
    pool: Option<Pool>,
}

impl Clone for DerivativeBatchWorkspace {
    /// The buffers; the clone makes its own worker threads when it needs them.
    fn clone(&self) -> Self {
        DerivativeBatchWorkspace {
            threads: self.threads.clone(),
            plan_id: self.plan_id,
            pool: None,
        }
    }
}

impl DerivativeBatchWorkspace {
    /// The number of threads a batch runs on.
    pub fn threads(&self) -> usize {
        self.threads.len()
    }
}

impl DynamicsPlan {
    /// Buffers for [`derivatives_batch_into`] on `threads` threads (at least 1).
    pub fn new_derivative_batch_workspace(&self, threads: usize) -> DerivativeBatchWorkspace {
        DerivativeBatchWorkspace {
            threads: (0..threads.max(1))
                .map(|_| self.new_derivative_lanes())
                .collect(),
            plan_id: self.id,
            pool: None,
        }
    }
}

/// The outputs and derivatives of a batch's states, split between the threads.
struct Dest<'a> {
    outputs: &'a mut [Output],
    derivs: &'a mut [Derivatives],
}

impl Share for Dest<'_> {
    fn split_at(self, k: usize, _n: usize) -> (Self, Self) {
        let (oa, ob) = self.outputs.split_at_mut(k);
        let (da, db) = self.derivs.split_at_mut(k);
        (
            Dest {
                outputs: oa,
                derivs: da,
            },
            Dest {
                outputs: ob,
                derivs: db,
            },
        )
    }
}

/// [`DynamicsPlan::derivatives_into`] of every state: `inputs[k]` solved into `outputs[k]`,
/// its Jacobians into `derivs[k]`, on `ws.threads()` threads (the calling thread takes the
/// first chunk, the workspace's persistent workers the others).
///
/// When the plan runs on the compiled executor and is a tree (fixed or floating base, one of
/// q̈, τ given per joint: where [`super::solve_batch_into`] uses the lanes), each thread fills
/// and solves [`fgdyn_elim::LANES`] states at once on the lane executor, and then computes
/// each state's derivatives from its lane: the right-hand sides of the linearised factors and
/// the replay of that state's factorisation, as in [`DynamicsPlan::derivatives_into`]
/// ([`fgdyn_elim::Plan::load_lane`]). Results are those of `derivatives_into` on each state, to
/// rounding; a state whose lane is not solved (an ill-conditioned pivot, a non-finite value,
/// an invalid or extreme input) takes `derivatives_into` itself, so it gets the single call's
/// result or error, and so do the states of a group of at most four (a chunk's last group:
/// the lanes would cost them more than they save). Other plans (loops, generic orderings) run `derivatives_into` state by
/// state on each thread.
///
/// Every state is attempted; on failure the error of the lowest failing index is returned
/// with that index. `inputs`, `outputs` and `derivs` must have the same length (else
/// `Err((0, DynamicsError::Length { .. }))`); a workspace made for another plan is a
/// [`DynamicsError::ForeignWorkspace`] error. Outputs and derivatives not sized for the robot
/// are resized ([`DynamicsPlan::new_output`], [`DynamicsPlan::new_derivatives`] make them so
/// that nothing is allocated).
///
/// ```
/// use fgdyn_dynamics::{derivatives_batch_into, DynamicsGraph, Input, Known, Ordering};
/// let robot = fgdyn_model::Robot::from_urdf_file(
///     concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/rrr.urdf")).unwrap();
/// let plan = DynamicsGraph::new(&robot, &[Known::Tau; 3]).unwrap().plan(&Ordering::Aba).unwrap();
/// let mut ws = plan.new_derivative_batch_workspace(2);
/// let q: Vec<[f64; 3]> = (0..20).map(|k| [0.1 * k as f64, 0.2, 0.3]).collect();
/// let (qd, z) = ([0.5, -0.5, 1.0], [0.0; 3]);
/// let inputs: Vec<Input> = q.iter().map(|q| Input::new(q, &qd, &z, &z)).collect();
/// let mut outputs = vec![plan.new_output(); inputs.len()];
/// let mut derivs = vec![plan.new_derivatives(); inputs.len()];
/// derivatives_batch_into(&plan, &mut ws, &inputs, &mut outputs, &mut derivs).unwrap();
/// let (_, single) = plan.derivatives(&inputs[13]).unwrap();
/// // ∂q̈/∂q of state 13, as its single call computes it.
/// assert!((&derivs[13].d_solved_d_q - &single.d_solved_d_q).amax() < 1e-9);
/// ```
pub fn derivatives_batch_into(
    plan: &DynamicsPlan,
    ws: &mut DerivativeBatchWorkspace,
    inputs: &[Input],
    outputs: &mut [Output],
    derivs: &mut [Derivatives],
) -> Result<(), (usize, DynamicsError)> {
    if ws.plan_id != plan.id {
        return Err((
            0,
            DynamicsError::ForeignWorkspace {
                what: "derivative_batch_workspace",
            },
        ));
    }
    for (what, got) in [
        ("batch outputs", outputs.len()),
        ("batch derivatives", derivs.len()),
    ] {
        if got != inputs.len() {
            return Err((
                0,
                DynamicsError::Length {
                    what,
                    got,
                    expected: inputs.len(),
                },
            ));
        }
    }
    run_chunks(
        plan,
        (&mut ws.threads, &mut ws.pool),
        inputs,
        Dest { outputs, derivs },
        |s, ins, d, offset| plan.derivatives_lanes_chunk(s, ins, d.outputs, d.derivs, offset),
    )
}
