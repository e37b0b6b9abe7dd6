//! Derivative batches through the lanes: [`LANES`] states filled and solved at once by the
//! lane executor (`super::super::lanes`), then, state by state, the solved lane loaded into
//! one scalar [`DerivativeWorkspace`] ([`fgdyn_elim::Plan::load_lane`]: the values, the
//! compiled executor's storage and the solution of that lane; the joint transforms and the
//! gravity in each body's frame from the lane fill) and the derivatives computed from it as
//! after a scalar solve ([`DynamicsPlan::derivatives_of_solve`]: the right-hand sides' fill and
//! the replay of that state's factorisation). The value solve is shared by eight states; the
//! right-hand sides and their replay stay per state.
//!
//! A state the lanes do not solve (see [`DynamicsPlan::solve_lane_group`]) takes
//! [`DynamicsPlan::derivatives_into`], so results and errors are those of the single call, to
//! rounding (the lane fill's sin/cos and fused multiply-adds).

use super::{Derivatives, DerivativeWorkspace};
use crate::graph::{elim_err, DynamicsPlan, Input, LaneSolver, Output};
use crate::DynamicsError;
use fgdyn_elim::LANES;
use fgdyn_spatial::{Mat3, Vec3};

/// Per-thread buffers of a derivative batch: the lane solver (when the plan has a lane
/// executor and its derivatives replay its factorisation; its fill keeps the joint
/// transforms) and the derivative workspace each state is computed in.
#[derive(Clone, Debug)]
pub(crate) struct DerivativeLanes {
    lanes: Option<Box<LaneSolver>>,
    dws: DerivativeWorkspace,
}

impl DynamicsPlan {
    /// Buffers for [`Self::derivatives_lanes_chunk`].
    pub(crate) fn new_derivative_lanes(&self) -> DerivativeLanes {
        let dws = self.new_derivative_workspace();
        // The lane solver takes trees only; the problems solved through the KKT system
        // (`min_norm.rs`) and those the derivatives refuse take the single call.
        let lanes = if dws.problem_ok && !dws.kkt {
            self.new_lane_solver_with_poses().map(Box::new)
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
            let solved = match s.lanes.as_deref_mut() {
                Some(l) => self.solve_lane_group(l, ins),
                None => 0,
            };
            for (j, (input, (out, d))) in ins.iter().zip(outs.iter_mut().zip(ds)).enumerate() {
                let result = match s.lanes.as_deref() {
                    Some(l) if solved & (1 << j) != 0 => {
                        self.graph.shape_output(out);
                        self.read_lane(l, j, input, out);
                        self.load_lane_state(l, j, &mut s.dws)
                            .and_then(|()| self.derivatives_of_solve(&mut s.dws, input, out, d))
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

    /// Makes `dws`'s solve workspace hold lane `j` of `l`'s last solve: the elimination's
    /// values, storage and solution ([`fgdyn_elim::Plan::load_lane`]), each joint's
    /// `T_{p,i}(q_i)` and the gravity in each body's frame (what the scalar fill leaves there).
    fn load_lane_state(
        &self,
        l: &LaneSolver,
        j: usize,
        dws: &mut DerivativeWorkspace,
    ) -> Result<(), DynamicsError> {
        let ws = &mut dws.ws;
        self.plan
            .load_lane(&l.elim, j, &mut ws.elim, &mut ws.values, &mut ws.solution)
            .map_err(|e| elim_err(&self.graph, "derivatives", e))?;
        for (t, p) in ws.parent_T_body.iter_mut().zip(l.pose.chunks_exact(12)) {
            t.rot = Mat3::from_fn(|row, col| p[3 * row + col][j]);
            t.trans = Vec3::new(p[9][j], p[10][j], p[11][j]);
        }
        for (g, lg) in ws.gravity_body.iter_mut().zip(l.gravity.chunks_exact(3)) {
            *g = Vec3::new(lg[0][j], lg[1][j], lg[2][j]);
        }
        Ok(())
    }
}
