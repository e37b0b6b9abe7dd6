//! Many states through one plan: [`solve_batch`] (or [`solve_batch_into`] with reused
//! buffers) splits them across scoped threads, one set of buffers per thread (no thread pool,
//! no allocation per state), and on each thread solves
//! [`fgdyn_elim::LANES`] states at a time through the compiled program when the plan has one
//! (SIMD across states, `fgdyn_elim::Plan::solve_lanes`).

use crate::graph::LaneSolver;
use crate::{DynamicsError, DynamicsPlan, Input, Output, Workspace};

/// Solves `inputs[k]` into `outputs[k]` for every `k` with `plan`, on up to `threads` threads
/// (`std::thread::scope`; each thread takes one contiguous chunk of the states and its own
/// buffers). `threads <= 1`, or a single state, solves on the calling thread.
///
/// When the plan runs on the compiled executor ([`fgdyn_elim::Plan::is_compiled`], e.g. the
/// `rnea`, `crba` and `aba` orderings) each thread solves [`fgdyn_elim::LANES`] states at once:
/// the factor values of each state are filled into interleaved lanes and the block program runs
/// on short vectors (AVX2 when the CPU has it). Results are those of
/// [`DynamicsPlan::solve_into`] on each state (the same arithmetic); a state whose lane meets an
/// ill-conditioned pivot or a non-finite value, or whose input is invalid, is solved again on its
/// own, so it gets the single solve's result or error. Plans with QR steps solve one state at a
/// time.
///
/// Every state is attempted; on failure the error of the lowest failing index is returned with
/// that index (the outputs of the other states are still written). `inputs` and `outputs` must
/// have the same length (else `Err((0, DynamicsError::Length { .. }))`). Outputs that are not
/// sized for the robot are resized (see [`DynamicsPlan::solve_into`]).
///
/// ```
/// use fgdyn_dynamics::{solve_batch, DynamicsGraph, Input, Known, Ordering, Output};
/// let robot = fgdyn_model::Robot::from_urdf_file(
///     concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/rrr.urdf")).unwrap();
/// let plan = DynamicsGraph::new(&robot, &[Known::Qdd; 3]).unwrap().plan(&Ordering::Rnea).unwrap();
/// let q: Vec<[f64; 3]> = (0..10).map(|k| [0.1 * k as f64, 0.2, 0.3]).collect();
/// let z = [0.0; 3];
/// let inputs: Vec<Input> = q.iter().map(|q| Input::new(q, &z, &z, &z)).collect();
/// let mut outputs = vec![Output::new(3); inputs.len()];
/// solve_batch(&plan, &inputs, &mut outputs, 2).unwrap();
/// let single = plan.solve(&inputs[7]).unwrap();
/// assert!(outputs[7].tau.iter().zip(&single.tau).all(|(a, b)| (a - b).abs() < 1e-12));
/// ```
pub fn solve_batch(
    plan: &DynamicsPlan,
    inputs: &[Input],
    outputs: &mut [Output],
    threads: usize,
) -> Result<(), (usize, DynamicsError)> {
    let mut ws = plan.new_batch_workspace(threads.clamp(1, inputs.len().max(1)));
    solve_batch_into(plan, &mut ws, inputs, outputs)
}

/// Per-thread buffers of [`solve_batch_into`]: make one with
/// [`DynamicsPlan::new_batch_workspace`] and reuse it; batches then allocate nothing but the
/// threads' stacks.
#[derive(Clone, Debug)]
pub struct BatchWorkspace {
    threads: Vec<ChunkSolver>,
    /// The [`DynamicsPlan`] it was made for.
    plan_id: u64,
}

#[derive(Clone, Debug)]
enum ChunkSolver {
    Lanes(Box<LaneSolver>),
    Scalar(Workspace),
}

impl BatchWorkspace {
    /// The number of threads a batch runs on.
    pub fn threads(&self) -> usize {
        self.threads.len()
    }
}

impl DynamicsPlan {
    /// Buffers for [`solve_batch_into`] on `threads` threads (at least 1).
    pub fn new_batch_workspace(&self, threads: usize) -> BatchWorkspace {
        let one = || match self.new_lane_solver() {
            Some(l) => ChunkSolver::Lanes(Box::new(l)),
            None => ChunkSolver::Scalar(self.new_workspace()),
        };
        BatchWorkspace {
            threads: (0..threads.max(1)).map(|_| one()).collect(),
            plan_id: self.id,
        }
    }
}

/// [`solve_batch`] with reused buffers: `ws.threads()` threads (the calling thread solves the
/// first chunk, the others are spawned with `std::thread::scope`). A workspace made for
/// another plan is a [`DynamicsError::ForeignWorkspace`] error.
///
/// ```
/// use fgdyn_dynamics::{solve_batch_into, DynamicsGraph, Input, Known, Ordering, Output};
/// let robot = fgdyn_model::Robot::from_urdf_file(
///     concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/rrr.urdf")).unwrap();
/// let plan = DynamicsGraph::new(&robot, &[Known::Tau; 3]).unwrap().plan(&Ordering::Aba).unwrap();
/// let mut ws = plan.new_batch_workspace(2);
/// let q: Vec<[f64; 3]> = (0..16).map(|k| [0.1 * k as f64, 0.2, 0.3]).collect();
/// let z = [0.0; 3];
/// let inputs: Vec<Input> = q.iter().map(|q| Input::new(q, &z, &z, &z)).collect();
/// let mut outputs = vec![Output::new(3); inputs.len()];
/// for _ in 0..3 {
///     solve_batch_into(&plan, &mut ws, &inputs, &mut outputs).unwrap();
/// }
/// let single = plan.solve(&inputs[5]).unwrap();
/// assert!(outputs[5].qdd.iter().zip(&single.qdd).all(|(a, b)| (a - b).abs() < 1e-12));
/// ```
pub fn solve_batch_into(
    plan: &DynamicsPlan,
    ws: &mut BatchWorkspace,
    inputs: &[Input],
    outputs: &mut [Output],
) -> Result<(), (usize, DynamicsError)> {
    if inputs.len() != outputs.len() {
        return Err((
            0,
            DynamicsError::Length {
                what: "batch outputs",
                got: outputs.len(),
                expected: inputs.len(),
            },
        ));
    }
    if ws.plan_id != plan.id {
        return Err((
            0,
            DynamicsError::ForeignWorkspace {
                what: "batch_workspace",
            },
        ));
    }
    if inputs.is_empty() {
        return Ok(());
    }
    // Chunks of whole lane groups, at most one per thread.
    let chunk = inputs
        .len()
        .div_ceil(ws.threads.len())
        .next_multiple_of(fgdyn_elim::LANES);
    let mut first: Option<(usize, DynamicsError)> = None;
    let mut work = inputs
        .chunks(chunk)
        .zip(outputs.chunks_mut(chunk))
        .zip(ws.threads.iter_mut());
    let ((ins0, outs0), solver0) = work.next().expect("at least one state and one thread");
    if ins0.len() == inputs.len() {
        return solve_chunk(plan, solver0, ins0, outs0, 0);
    }
    std::thread::scope(|s| {
        // The calling thread solves the first chunk itself, the others are spawned.
        let handles: Vec<_> = work
            .enumerate()
            .map(|(t, ((ins, outs), solver))| {
                s.spawn(move || solve_chunk(plan, solver, ins, outs, (t + 1) * chunk))
            })
            .collect();
        let own = solve_chunk(plan, solver0, ins0, outs0, 0);
        // Chunks are in index order: the first error found is the lowest index.
        let joined = handles.into_iter().map(|h| match h.join() {
            Ok(r) => r,
            Err(panic) => std::panic::resume_unwind(panic),
        });
        for result in std::iter::once(own).chain(joined) {
            if let Err(e) = result {
                first.get_or_insert(e);
            }
        }
    });
    first.map_or(Ok(()), Err)
}

/// One thread's share: every state attempted, the first error (with its global index) kept.
fn solve_chunk(
    plan: &DynamicsPlan,
    solver: &mut ChunkSolver,
    inputs: &[Input],
    outputs: &mut [Output],
    offset: usize,
) -> Result<(), (usize, DynamicsError)> {
    match solver {
        ChunkSolver::Lanes(lanes) => plan.solve_lanes_chunk(lanes, inputs, outputs, offset),
        ChunkSolver::Scalar(ws) => {
            let mut first = None;
            for (k, (input, out)) in inputs.iter().zip(outputs.iter_mut()).enumerate() {
                if let Err(e) = plan.solve_into(ws, input, out) {
                    first.get_or_insert((offset + k, e));
                }
            }
            first.map_or(Ok(()), Err)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DynamicsGraph, Known, Ordering};
    use fgdyn_model::Robot;

    fn robot() -> Robot {
        Robot::from_urdf_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/puma560.urdf"
        ))
        .unwrap()
    }

    /// Deterministic states: (q, qd, qdd, tau) flattened per state.
    fn states(n: usize, count: usize) -> Vec<[Vec<f64>; 4]> {
        let mut x = 0x9e3779b97f4a7c15u64;
        let mut next = move || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        (0..count)
            .map(|_| {
                let mut v = |s: f64| (0..n).map(|_| s * next()).collect::<Vec<f64>>();
                [v(3.0), v(2.0), v(5.0), v(20.0)]
            })
            .collect()
    }

    #[test]
    fn batch_matches_single_calls() {
        let robot = robot();
        let n = robot.dof();
        let data = states(n, 37);
        for (known, ordering) in [
            (vec![Known::Qdd; n], Ordering::Rnea),
            (vec![Known::Tau; n], Ordering::Aba),
            (vec![Known::Tau; n], Ordering::Crba),
        ] {
            let plan = DynamicsGraph::new(&robot, &known)
                .unwrap()
                .plan(&ordering)
                .unwrap();
            let inputs: Vec<Input> = data
                .iter()
                .map(|[q, qd, qdd, tau]| Input::new(q, qd, qdd, tau))
                .collect();
            let expected: Vec<Output> = inputs.iter().map(|i| plan.solve(i).unwrap()).collect();
            for threads in [0, 1, 2, 3, 8, 100] {
                let mut outputs = vec![Output::default(); inputs.len()];
                solve_batch(&plan, &inputs, &mut outputs, threads).unwrap();
                // Same plan, the same operations on lanes: equal to rounding (the lane fill
                // mirrors `solve_into`'s; tests/lanes.rs checks every output on every robot).
                for (got, exp) in outputs.iter().zip(&expected) {
                    for (g, e) in got
                        .tau
                        .iter()
                        .zip(&exp.tau)
                        .chain(got.qdd.iter().zip(&exp.qdd))
                    {
                        assert!(
                            (g - e).abs() <= 1e-12 * e.abs().max(1.0),
                            "{ordering:?}, {threads} threads: {g} vs {e}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn empty_batch_and_length_mismatch() {
        let robot = robot();
        let n = robot.dof();
        let plan = DynamicsGraph::new(&robot, &vec![Known::Qdd; n])
            .unwrap()
            .plan(&Ordering::Rnea)
            .unwrap();
        solve_batch(&plan, &[], &mut [], 4).unwrap();
        let z = vec![0.0; n];
        let inputs = [Input::new(&z, &z, &z, &z)];
        let err = solve_batch(&plan, &inputs, &mut [], 2).unwrap_err();
        assert_eq!(err.0, 0);
        assert!(matches!(err.1, DynamicsError::Length { .. }), "{:?}", err.1);
    }

    #[test]
    fn workspaces_of_another_plan_are_errors() {
        let robot = robot();
        let n = robot.dof();
        let graph = DynamicsGraph::new(&robot, &vec![Known::Qdd; n]).unwrap();
        // Same graph, same sizes, different plans: still refused (the constant blocks of a
        // workspace belong to its plan).
        let (a, b) = (
            graph.plan(&Ordering::Rnea).unwrap(),
            graph.plan(&Ordering::Rnea).unwrap(),
        );
        let z = vec![0.1; n];
        let inputs = vec![Input::new(&z, &z, &z, &z); 9];
        let mut outputs = vec![Output::new(n); inputs.len()];
        let mut ws = a.new_workspace();
        let err = b
            .solve_into(&mut ws, &inputs[0], &mut outputs[0])
            .unwrap_err();
        assert!(
            matches!(err, DynamicsError::ForeignWorkspace { .. }),
            "{err}"
        );
        assert!(err.to_string().contains("another plan"), "{err}");
        let mut bws = a.new_batch_workspace(2);
        let (k, err) = solve_batch_into(&b, &mut bws, &inputs, &mut outputs).unwrap_err();
        assert_eq!(k, 0);
        assert!(
            matches!(err, DynamicsError::ForeignWorkspace { .. }),
            "{err}"
        );
        // A clone is the same plan.
        let a2 = a.clone();
        solve_batch_into(&a2, &mut bws, &inputs, &mut outputs).unwrap();
        assert_eq!(bws.threads(), 2);
        a2.solve_into(&mut ws, &inputs[0], &mut outputs[0]).unwrap();
    }

    #[test]
    fn reports_the_lowest_failing_index() {
        let robot = robot();
        let n = robot.dof();
        let plan = DynamicsGraph::new(&robot, &vec![Known::Qdd; n])
            .unwrap()
            .plan(&Ordering::Rnea)
            .unwrap();
        let good = vec![0.1; n];
        let bad = vec![f64::NAN; n];
        let inputs: Vec<Input> = (0..20)
            .map(|k| {
                let qdd = if k == 13 || k == 17 { &bad } else { &good };
                Input::new(&good, &good, qdd, &good)
            })
            .collect();
        for threads in [1, 2, 4] {
            let mut outputs = vec![Output::default(); inputs.len()];
            let (k, _) = solve_batch(&plan, &inputs, &mut outputs, threads).unwrap_err();
            assert_eq!(k, 13, "{threads} threads");
            // The states after the failure were still solved.
            let single = plan.solve(&inputs[19]).unwrap();
            for (g, e) in outputs[19].tau.iter().zip(&single.tau) {
                assert!((g - e).abs() <= 1e-12 * e.abs().max(1.0), "{g} vs {e}");
            }
        }
    }
}
