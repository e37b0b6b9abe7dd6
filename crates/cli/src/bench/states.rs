//! The benchmark's states: seeded like the classic benchmark and Pinocchio's harness, made
//! consistent with loops and contacts when the problem needs it.
use super::*;
use fgdyn_testdata::states::{JointStates, Lcg};

/// Random states, flattened: state `k` of a vector is `[k * n..(k + 1) * n]`.
pub struct States {
    pub n: usize,
    /// Entries of q and of q̇, q̈, τ per state (`n`, or `7 + n` and `6 + n` with a floating
    /// base, the root's first: a random position in [−1, 1]³ and unit quaternion, a random
    /// twist and acceleration, τ_root = 0: a free body).
    pub nq: usize,
    pub nv: usize,
    pub count: usize,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    pub tau: Vec<f64>,
}

impl States {
    /// `count` states drawn like the classic benchmark (and Pinocchio's harness).
    pub fn new(robot: &Robot, count: usize) -> States {
        let n = robot.dof();
        let (nq, nv) = (robot.nq(), robot.nv());
        let mut rng = Lcg(42);
        let mut s = JointStates::default();
        for _ in 0..count {
            if robot.floating_base.is_some() {
                let quat: Vec<f64> = (0..4).map(|_| rng.uniform() + 0.01).collect();
                let norm = quat.iter().map(|x| x * x).sum::<f64>().sqrt();
                s.q.extend((0..3).map(|_| rng.uniform()));
                s.q.extend(quat.iter().map(|x| x / norm));
                s.qd.extend((0..6).map(|_| rng.uniform()));
                s.qdd.extend((0..6).map(|_| 5.0 * rng.uniform()));
                s.tau.extend([0.0; 6]);
            }
            for joint in &robot.joints {
                s.push_joint(&mut rng, joint.limits.map(|l| (l.lower, l.upper)));
            }
        }
        let JointStates { q, qd, qdd, tau } = s;
        States {
            n,
            nq,
            nv,
            count,
            q,
            qd,
            qdd,
            tau,
        }
    }

    /// Makes every state consistent with the loops of `graph`: the first `mobility` tree
    /// joints keep their q and q̇ (scaled towards 0 until the mechanism assembles), the others
    /// follow from the closures ([`DynamicsGraph::assemble`]); q̈ is then the forward dynamics
    /// of the state's τ (loop joints passive), so that it satisfies the closures too.
    pub fn assemble(&mut self, graph: &DynamicsGraph) -> Result<(), CliError> {
        let n = self.n;
        let robot = graph.robot();
        let forward = DynamicsGraph::from_robot(robot, fgdyn_dynamics::LoopProblem::forward(robot))
            .and_then(|g| g.plan(&Ordering::Generic(fgdyn_dynamics::OrderingMethod::Colamd)))
            .map_err(CliError::from)?;
        let m = (graph.mobility().max(0) as usize).min(n);
        for k in 0..self.count {
            let r = self.range(k);
            let mut last = None;
            for scale in [1.0, 0.5, 0.25, 0.1, 0.0] {
                let partial = |v: &[f64]| -> Vec<Option<f64>> {
                    (0..n).map(|j| (j < m).then_some(scale * v[j])).collect()
                };
                match graph.assemble(&partial(&self.q[r.clone()]), &partial(&self.qd[r.clone()])) {
                    Ok((q, qd)) => {
                        self.q[r.clone()].copy_from_slice(&q);
                        self.qd[r.clone()].copy_from_slice(&qd);
                        last = None;
                        break;
                    }
                    Err(e) => last = Some(e),
                }
            }
            if let Some(e) = last {
                return Err(CliError::Other(format!("state {k}: {e}")));
            }
            let input = Input::new(
                &self.q[r.clone()],
                &self.qd[r.clone()],
                &[],
                &self.tau[r.clone()],
            );
            let zeros = vec![0.0; n];
            let input = Input {
                qdd: &zeros,
                ..input
            };
            let out = forward
                .solve(&input)
                .map_err(|e| CliError::Other(format!("state {k}: {e}")))?;
            self.qdd[r].copy_from_slice(&out.qdd);
        }
        Ok(())
    }

    /// Makes every state's q̈ hold `contacts` (the forward dynamics with contacts of its τ,
    /// the floating root's τ 0), so that inverse dynamics with contacts gets consistent q̈.
    pub fn hold_contacts(&mut self, robot: &Robot, contacts: &[Contact]) -> Result<(), CliError> {
        let root = usize::from(robot.floating_base.is_some());
        let known = vec![Known::Tau; robot.dof() + root];
        let plan = crate::problem::contact_graph(robot, &known, contacts)
            .and_then(|g| g.plan(&Ordering::Aba))
            .map_err(CliError::from)?;
        let (mut ws, mut out) = (plan.new_workspace(), plan.new_output());
        for k in 0..self.count {
            let (r, rq) = (self.range(k), self.range_q(k));
            let input = Input::new(
                &self.q[rq],
                &self.qd[r.clone()],
                &self.qdd[r.clone()],
                &self.tau[r.clone()],
            );
            plan.solve_into(&mut ws, &input, &mut out)
                .map_err(|e| CliError::Other(format!("state {k} with contacts: {e}")))?;
            self.qdd[r].copy_from_slice(&out.qdd);
        }
        Ok(())
    }

    /// State `k`'s entries of q̇, q̈, τ.
    pub(super) fn range(&self, k: usize) -> std::ops::Range<usize> {
        let k = k % self.count;
        k * self.nv..(k + 1) * self.nv
    }

    /// State `k`'s entries of q.
    pub(super) fn range_q(&self, k: usize) -> std::ops::Range<usize> {
        let k = k % self.count;
        k * self.nq..(k + 1) * self.nq
    }

    /// The graph inputs of every state.
    pub fn inputs(&self) -> Vec<Input<'_>> {
        (0..self.count)
            .map(|k| {
                let r = self.range(k);
                Input::new(
                    &self.q[self.range_q(k)],
                    &self.qd[r.clone()],
                    &self.qdd[r.clone()],
                    &self.tau[r],
                )
            })
            .collect()
    }
}
