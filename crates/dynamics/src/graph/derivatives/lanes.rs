//! Derivative batches through the lanes: [`LANES`] states filled and solved at once by the
//! lane executor (`graph/lanes.rs`), the lanes split into one scalar solve workspace each
//! ([`fgdyn_elim::Plan::load_lanes`]: the values, the compiled executor's storage and the
//! solution of each lane; the joint transforms and the gravity in each body's frame from the
//! lane fill), then, state by state, the derivatives computed from its workspace as after a
//! scalar solve ([`DynamicsPlan::derivatives_of_solve`]: the right-hand sides' fill and the
//! replay of that state's factorisation). The value solve is shared by eight states; the
//! right-hand sides and their replay stay per state.
//!
//! A group of at most four states (a batch's last), and a state the lanes do not solve (see
//! [`DynamicsPlan::solve_lane_group`]), take
//! [`DynamicsPlan::derivatives_into`], so results and errors are those of the single call, to
//! rounding (the lane fill's sin/cos and fused multiply-adds).

use super::{DerivativeWorkspace, Derivatives};
use crate::graph::{elim_err, DynamicsPlan, Input, LaneSolver, Output, Workspace};
use crate::DynamicsError;
use fgdyn_elim::{LaneTarget, LANES};
use fgdyn_spatial::{Mat3, Vec3};

/// Per-thread buffers of a derivative batch: the lane solver (when the plan has a lane
/// executor and its derivatives replay its factorisation; its fill keeps the joint
/// transforms), one solve workspace per lane that the lanes are split into, and the
/// derivative workspace each state is computed in (its solve workspace swapped with the
/// state's for the call: the right-hand sides and their replay buffers stay one, hot in cache).
#[derive(Clone, Debug)]
pub(crate) struct DerivativeLanes {
    lanes: Option<Box<(LaneSolver, [Workspace; LANES])>>,
    dws: DerivativeWorkspace,
}

impl DynamicsPlan {
    /// Buffers for [`Self::derivatives_lanes_chunk`].
    pub(crate) fn new_derivative_lanes(&self) -> DerivativeLanes {
        let dws = self.new_derivative_workspace();
        // The lane solver takes trees only; the problems solved through the KKT system
        // (`min_norm.rs`) and those the derivatives refuse take the single call.
        let lanes = if dws.problem_ok && !dws.kkt {
            self.new_lane_solver_with_poses()
                .map(|l| Box::new((l, std::array::from_fn(|_| dws.ws.clone()))))
        } else {
            None
        };
        DerivativeLanes { lanes, dws }
    }

    /// The solves and derivatives of `inputs[k]` into `outs[k]`, `ds[k]` (equal lengths),
    /// [`LANES`] states at a time; every state is attempted and the first error is returned
    /// with index `offset + k`.
    pub(crate) fn derivatives_lanes_chunk(
        &self,
        s: &mut DerivativeLanes,
        inputs: &[Input],
        outs: &mut [Output],
        ds: &mut [Derivatives],
        offset: usize,
    ) -> Result<(), (usize, DynamicsError)> {
        let mut first = None;
        let groups = inputs
            .chunks(LANES)
            .zip(outs.chunks_mut(LANES).zip(ds.chunks_mut(LANES)));
        for (c, (ins, (outs, ds))) in groups.enumerate() {
            let mut solved = 0;
            // A group of at most half the lanes takes the single calls: the lane solve and
            // the split cost the same for 2 states as for 8 (measured: 2 states 1.3–1.5× the
            // single calls' time, 4 about 1.05×, 5 about 1.0×, 8 0.8–0.95×).
            let group = s.lanes.as_deref_mut().filter(|_| 2 * ins.len() > LANES);
            if let Some(l) = group {
                solved = self.solve_lane_group(&mut l.0, ins);
                if solved != 0 && self.split_lanes(l).is_err() {
                    // Not reached with the workspaces made for this plan; every state is then
                    // solved alone.
                    solved = 0;
                }
            }
            for (j, (input, (out, d))) in ins.iter().zip(outs.iter_mut().zip(ds)).enumerate() {
                let result = match s.lanes.as_deref_mut() {
                    Some((l, states)) if solved & (1 << j) != 0 => {
                        self.graph.shape_output(out);
                        self.read_lane(l, j, input, out);
                        // The state's solve in the derivative workspace for the call.
                        std::mem::swap(&mut s.dws.ws, &mut states[j]);
                        let r = self.derivatives_of_solve(&mut s.dws, input, out, d);
                        std::mem::swap(&mut s.dws.ws, &mut states[j]);
                        r
                    }
                    _ => self.derivatives_into(&mut s.dws, input, out, d),
                };
                if let Err(e) = result {
                    first.get_or_insert((offset + c * LANES + j, e));
                }
            }
        }
        first.map_or(Ok(()), Err)
    }

    /// Writes lane `j` of the last lane solve into `states[j]`, for every lane: the
    /// elimination's values, storage and solution ([`fgdyn_elim::Plan::load_lanes`]), each
    /// joint's `T_{p,i}(q_i)` and the gravity in each body's frame (what the scalar fill
    /// leaves in its workspace).
    fn split_lanes(
        &self,
        (l, states): &mut (LaneSolver, [Workspace; LANES]),
    ) -> Result<(), DynamicsError> {
        let targets = states.each_mut().map(|w| LaneTarget {
            ws: &mut w.elim,
            values: &mut w.values,
            solution: &mut w.solution,
        });
        self.plan
            .load_lanes(&l.elim, targets)
            .map_err(|e| elim_err(&self.graph, "derivatives", e))?;
        for (j, w) in states.iter_mut().enumerate() {
            for (t, p) in w.parent_T_body.iter_mut().zip(l.pose.chunks_exact(12)) {
                t.rot = Mat3::from_fn(|row, col| p[3 * row + col][j]);
                t.trans = Vec3::new(p[9][j], p[10][j], p[11][j]);
            }
            for (g, lg) in w.gravity_body.iter_mut().zip(l.gravity.chunks_exact(3)) {
                *g = Vec3::new(lg[0][j], lg[1][j], lg[2][j]);
            }
        }
        Ok(())
    }
}
