//! Many states through one plan: [`solve_batch`] (or [`solve_batch_into`] with reused
//! buffers) splits them across threads (the caller and the persistent workers of the
//! [`BatchWorkspace`], one set of buffers each, no allocation per state), and on each thread
//! solves
//! [`fgdyn_elim::LANES`] states at a time through the compiled program when the plan has one
//! (SIMD across states, `fgdyn_elim::Plan::solve_lanes`).

use crate::graph::{Dest, LaneSolver};
use crate::pool::Pool;
use crate::{DynamicsError, DynamicsPlan, Input, Output, Workspace};

mod derivatives;
pub use derivatives::{derivatives_batch_into, DerivativeBatchWorkspace};

/// Solves `inputs[k]` into `outputs[k]` for every `k` with `plan`, on up to `threads` threads
/// (each thread takes one contiguous chunk of the states and its own buffers; the workers are
/// made for this call). `threads <= 1`, or a single state, solves on the calling thread. For
/// repeated batches use [`solve_batch_into`], whose workspace keeps its worker threads.
///
/// When the plan runs on the compiled executor ([`fgdyn_elim::Plan::is_compiled`], e.g. the
/// `rnea`, `crba` and `aba` orderings) each thread solves [`fgdyn_elim::LANES`] states at once:
/// the factor values of each state are filled into interleaved lanes and the block program runs
/// on short vectors (AVX-512 or AVX2 registers when the CPU has them). Results are those of
/// [`DynamicsPlan::solve_into`] on each state (the same operations, equal to rounding); a
/// state whose lane meets an ill-conditioned pivot or a non-finite value, or whose input is
/// invalid, is solved again on its own, so it gets the single solve's result or error. Plans
/// with QR steps solve one state at a time.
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
/// [`DynamicsPlan::new_batch_workspace`] and reuse it. Batches on one thread allocate nothing;
/// on more, the first batch spawns the worker threads (kept until the workspace is dropped;
/// an idle worker spins for 0.2 ms, then sleeps) and each batch allocates four short
/// vectors (one entry per worker).
#[derive(Debug)]
pub struct BatchWorkspace {
    threads: Vec<ChunkSolver>,
    /// The [`DynamicsPlan`] it was made for.
    plan_id: u64,
    /// The worker threads of `threads[1..]`, made by the first batch that needs them and
    /// kept until the workspace is dropped.
    pool: Option<Pool>,
}

impl Clone for BatchWorkspace {
    /// The buffers; the clone makes its own worker threads when it needs them.
    fn clone(&self) -> Self {
        BatchWorkspace {
            threads: self.threads.clone(),
            plan_id: self.plan_id,
            pool: None,
        }
    }
}

#[derive(Clone, Debug)]
enum ChunkSolver {
    Lanes(Box<LaneSolver>),
    /// The workspace and an output for joint-only batches.
    Scalar(Box<(Workspace, Output)>),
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
            None => ChunkSolver::Scalar(Box::new((
                self.new_workspace(),
                Output::new(self.dynamics_graph().robot().nv()),
            ))),
        };
        BatchWorkspace {
            threads: (0..threads.max(1)).map(|_| one()).collect(),
            plan_id: self.id,
            pool: None,
        }
    }
}

/// [`solve_batch`] with reused buffers: `ws.threads()` threads (the calling thread solves the
/// first chunk, the workspace's persistent workers the others). A workspace made for another
/// plan is a [`DynamicsError::ForeignWorkspace`] error.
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
    run_batch(plan, ws, inputs, Dest::Full(outputs))
}

/// [`solve_batch_into`] keeping only the joint results: `qdd` and `tau` hold `n` entries per
/// state (state `k` at `k n..(k + 1) n`, known and solved values, as in [`Output`]). For
/// throughput: 16 n bytes per state are written instead of [`Output`]'s five vectors (for
/// Talos, 0.5 KB instead of 5 KB), so large batches stay in cache.
///
/// ```
/// use fgdyn_dynamics::{solve_batch_joints_into, DynamicsGraph, Input, Known, Ordering};
/// let robot = fgdyn_model::Robot::from_urdf_file(
///     concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/rrr.urdf")).unwrap();
/// let plan = DynamicsGraph::new(&robot, &[Known::Qdd; 3]).unwrap().plan(&Ordering::Rnea).unwrap();
/// let mut ws = plan.new_batch_workspace(2);
/// let q: Vec<[f64; 3]> = (0..16).map(|k| [0.1 * k as f64, 0.2, 0.3]).collect();
/// let z = [0.0; 3];
/// let inputs: Vec<Input> = q.iter().map(|q| Input::new(q, &z, &z, &z)).collect();
/// let (mut qdd, mut tau) = (vec![0.0; 16 * 3], vec![0.0; 16 * 3]);
/// solve_batch_joints_into(&plan, &mut ws, &inputs, &mut qdd, &mut tau).unwrap();
/// let single = plan.solve(&inputs[5]).unwrap();
/// assert!(tau[15..18].iter().zip(&single.tau).all(|(a, b)| (a - b).abs() < 1e-12));
/// ```
pub fn solve_batch_joints_into(
    plan: &DynamicsPlan,
    ws: &mut BatchWorkspace,
    inputs: &[Input],
    qdd: &mut [f64],
    tau: &mut [f64],
) -> Result<(), (usize, DynamicsError)> {
    let expected = inputs.len() * plan.dynamics_graph().robot().nv();
    for (what, got) in [("batch qdd", qdd.len()), ("batch tau", tau.len())] {
        if got != expected {
            return Err((
                0,
                DynamicsError::Length {
                    what,
                    got,
                    expected,
                },
            ));
        }
    }
    run_batch(plan, ws, inputs, Dest::Joints { qdd, tau })
}

/// The chunking of the batch entry points: at most one chunk (whole lane groups) per thread,
/// the first on the calling thread.
fn run_batch(
    plan: &DynamicsPlan,
    ws: &mut BatchWorkspace,
    inputs: &[Input],
    dest: Dest,
) -> Result<(), (usize, DynamicsError)> {
    if ws.plan_id != plan.id {
        return Err((
            0,
            DynamicsError::ForeignWorkspace {
                what: "batch_workspace",
            },
        ));
    }
    run_chunks(
        plan,
        (&mut ws.threads, &mut ws.pool),
        inputs,
        dest,
        |solver, ins, d, offset| solve_chunk(plan, solver, ins, d, offset),
    )
}

/// A batch's destination, split between the threads: the first `k` states and the rest
/// (`n` entries of q̇ per state).
trait Share: Send + Sized {
    fn split_at(self, k: usize, n: usize) -> (Self, Self);
}

impl Share for Dest<'_> {
    fn split_at(self, k: usize, n: usize) -> (Self, Self) {
        Dest::split_at(self, k, n)
    }
}

/// `inputs` in at most one chunk (whole lane groups) per thread's buffers `solvers`, the
/// first on the calling thread, the others on the workers of `pool` (made at the first batch
/// that needs them); `solve` runs one chunk (its buffers, states, destination and the index of
/// its first state). The error of the lowest failing index is returned.
fn run_chunks<S: Send, D: Share>(
    plan: &DynamicsPlan,
    (solvers, pool): (&mut [S], &mut Option<Pool>),
    inputs: &[Input],
    dest: D,
    solve: impl Fn(&mut S, &[Input], D, usize) -> Result<(), (usize, DynamicsError)> + Sync,
) -> Result<(), (usize, DynamicsError)> {
    if inputs.is_empty() {
        return Ok(());
    }
    let n = plan.dynamics_graph().robot().nv();
    let chunk = inputs
        .len()
        .div_ceil(solvers.len())
        .next_multiple_of(fgdyn_elim::LANES);
    let (solver0, others) = solvers.split_first_mut().expect("at least one thread");
    if chunk >= inputs.len() {
        return solve(solver0, inputs, dest, 0);
    }
    // Chunks 1.. on the workers, chunk 0 here.
    let workers = pool.get_or_insert_with(|| Pool::new(others.len()));
    let (ins0, mut ins_rest) = inputs.split_at(chunk);
    let (dest0, mut dest_rest) = dest.split_at(chunk, n);
    // (solver, states, destination, offset, result) of each worker's chunk.
    let mut shares = Vec::with_capacity(others.len());
    for (t, solver) in others.iter_mut().enumerate() {
        if ins_rest.is_empty() {
            break;
        }
        let take = chunk.min(ins_rest.len());
        let (ins, rest) = ins_rest.split_at(take);
        let (d, drest) = dest_rest.split_at(take, n);
        (ins_rest, dest_rest) = (rest, drest);
        shares.push((solver, ins, Some(d), (t + 1) * chunk, Ok(())));
    }
    let solve = &solve;
    let mut jobs: Vec<_> = shares
        .iter_mut()
        .map(|(solver, ins, d, offset, result)| {
            move || {
                if let Some(d) = d.take() {
                    *result = solve(solver, ins, d, *offset);
                }
            }
        })
        .collect();
    let mut refs: Vec<&mut (dyn FnMut() + Send)> = jobs
        .iter_mut()
        .map(|j| j as &mut (dyn FnMut() + Send))
        .collect();
    let own = workers.run(&mut refs, || solve(solver0, ins0, dest0, 0));
    drop(refs);
    drop(jobs);
    // Chunks are in index order: the first error found is the lowest index.
    std::iter::once(own)
        .chain(shares.into_iter().map(|share| share.4))
        .find_map(Result::err)
        .map_or(Ok(()), Err)
}

/// One thread's share: every state attempted, the first error (with its global index) kept.
fn solve_chunk(
    plan: &DynamicsPlan,
    solver: &mut ChunkSolver,
    inputs: &[Input],
    dest: Dest,
    offset: usize,
) -> Result<(), (usize, DynamicsError)> {
    match solver {
        ChunkSolver::Lanes(lanes) => plan.solve_lanes_chunk(lanes, inputs, dest, offset),
        ChunkSolver::Scalar(solver) => {
            let (ws, scratch) = &mut **solver;
            let n = plan.dynamics_graph().robot().nv();
            let mut first = None;
            let mut dest = dest;
            for (k, input) in inputs.iter().enumerate() {
                let (one, rest) = dest.split_at(1, n);
                dest = rest;
                let result = match one {
                    Dest::Full(out) => plan.solve_into(ws, input, &mut out[0]),
                    Dest::Joints { qdd, tau } => {
                        let r = plan.solve_into(ws, input, scratch);
                        qdd.copy_from_slice(&scratch.qdd);
                        tau.copy_from_slice(&scratch.tau);
                        r
                    }
                };
                if let Err(e) = result {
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

    /// The PUMA 560 and its inverse-dynamics plan under the `rnea` ordering.
    fn inverse_rnea() -> (Robot, DynamicsPlan) {
        let robot = robot();
        let plan = DynamicsGraph::new(&robot, &vec![Known::Qdd; robot.dof()])
            .unwrap()
            .plan(&Ordering::Rnea)
            .unwrap();
        (robot, plan)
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
        let (robot, plan) = inverse_rnea();
        let n = robot.dof();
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
    fn joint_batches_match_single_calls_and_check_lengths() {
        let robot = robot();
        let n = robot.dof();
        let data = states(n, 23);
        let inputs: Vec<Input> = data
            .iter()
            .map(|[q, qd, qdd, tau]| Input::new(q, qd, qdd, tau))
            .collect();
        // A compiled plan (lanes) and a QR plan (one state at a time).
        for ordering in [
            Ordering::Aba,
            Ordering::Generic(crate::OrderingMethod::Colamd),
        ] {
            let plan = DynamicsGraph::new(&robot, &vec![Known::Tau; n])
                .unwrap()
                .plan(&ordering)
                .unwrap();
            for threads in [1, 2, 5] {
                let mut ws = plan.new_batch_workspace(threads);
                let (mut qdd, mut tau) = (vec![0.0; 23 * n], vec![0.0; 23 * n]);
                solve_batch_joints_into(&plan, &mut ws, &inputs, &mut qdd, &mut tau).unwrap();
                for (k, input) in inputs.iter().enumerate() {
                    let single = plan.solve(input).unwrap();
                    for j in 0..n {
                        for (got, exp) in [
                            (qdd[k * n + j], single.qdd[j]),
                            (tau[k * n + j], single.tau[j]),
                        ] {
                            assert!(
                                (got - exp).abs() <= 1e-10 * exp.abs().max(1.0),
                                "{ordering:?}, {threads} threads, state {k}: {got} vs {exp}"
                            );
                        }
                    }
                }
                let err = solve_batch_joints_into(&plan, &mut ws, &inputs, &mut qdd[1..], &mut tau)
                    .unwrap_err();
                assert!(matches!(
                    err.1,
                    DynamicsError::Length {
                        what: "batch qdd",
                        ..
                    }
                ));
            }
        }
    }

    #[test]
    fn reports_the_lowest_failing_index() {
        let (robot, plan) = inverse_rnea();
        let n = robot.dof();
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
