//! The lane executor's entry points on a [`Plan`]: its buffers and [`Plan::solve_lanes`]
//! (the program and its kernels are in `fast/lanes.rs`, which knows nothing of plans).

use crate::fast::lanes::{lu_scratch_len, run_portable, LaneWorkspace};
#[cfg(target_arch = "x86_64")]
use crate::fast::lanes::{run_avx2, run_avx512};
use crate::plan::Plan;
use crate::simd::{split_lanes, LaneBuf, Level, LANES};
use crate::{ElimError, Workspace};

impl Plan {
    /// Buffers for [`Plan::solve_lanes`], with every value zero; `None` if this plan does not
    /// run on the compiled executor (see [`Plan::is_compiled`]) or has leftover rows (the lane
    /// executor handles square systems only).
    pub fn new_lane_workspace(&self) -> Option<LaneWorkspace> {
        let fast = self.fast.as_ref()?;
        if !fast.leftovers.is_empty() {
            return None;
        }
        let max_lu = lu_scratch_len(fast);
        Some(LaneWorkspace {
            plan_id: self.id,
            values: LaneBuf::zeros(self.values_len),
            arena: LaneBuf::zeros(fast.arena_len),
            solution: LaneBuf::zeros(self.solution_len),
            scratch: vec![0.0; max_lu],
        })
    }

    /// Solves [`LANES`](crate::LANES) value sets at once: the lanes of `ws.values_mut()` in, the lanes of
    /// `ws.solution()` out. Returns the mask of lanes solved (bit `j` for lane `j`); a lane
    /// whose bit is clear (ill-conditioned LU pivot, non-finite values) must be solved with
    /// [`Plan::solve_into`], which falls back to QR or reports the error. Allocates nothing.
    ///
    /// `ws` must come from this plan's [`Plan::new_lane_workspace`] (or a clone's): any other
    /// is an [`ElimError::ForeignWorkspace`] error (checked in every build, before anything is
    /// read or written: the lane program addresses the buffers with unchecked offsets).
    pub fn solve_lanes(&self, ws: &mut LaneWorkspace) -> Result<u32, ElimError> {
        let foreign = Err(ElimError::ForeignWorkspace {
            what: "lane_workspace",
        });
        let Some(fast) = self.fast.as_ref() else {
            return foreign;
        };
        if ws.plan_id != self.id
            || ws.values.len() != self.values_len
            || ws.arena.len() != fast.arena_len
            || ws.solution.len() != self.solution_len
            || ws.scratch.len() != lu_scratch_len(fast)
            || !fast.leftovers.is_empty()
        {
            return foreign;
        }
        Ok(match crate::simd::level() {
            // SAFETY (both): `level` checked that the CPU supports the features the copy is
            // compiled for.
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { run_avx512(fast, ws) },
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { run_avx2(fast, ws) },
            _ => run_portable(fast, ws),
        })
    }

    /// Writes every lane of the last [`Plan::solve_lanes`] with `lws` into the buffers of one
    /// scalar solve, `targets[j]` for lane `j`, as if [`Plan::solve_into`] had solved that
    /// value set on the compiled executor: its values into `values`, its solution into
    /// `solution` and the compiled executor's storage into `ws`. With
    /// [`Workspace::set_keep_factors`] on, [`Plan::solve_rhs_into`]`(values, ws, ..)` then
    /// replays that state's factorisation: the many right-hand sides of each state of a lane
    /// batch (the lane executor's storage has the scalar executor's layout, every scalar a
    /// lane; the same operations, so the same blocks to rounding). Only the lanes whose bits
    /// the last `solve_lanes` returned hold a solve. One pass over the interleaved buffers,
    /// four entries of four lanes at a time (a 4 × 4 transpose in AVX registers where the CPU
    /// has them). Allocates nothing.
    ///
    /// Errors: [`ElimError::ForeignWorkspace`] for workspaces of another plan (or a plan
    /// without a lane executor), [`ElimError::SizeMismatch`] for buffers of other lengths.
    pub fn load_lanes(
        &self,
        lws: &LaneWorkspace,
        targets: [LaneTarget<'_>; LANES],
    ) -> Result<(), ElimError> {
        let foreign = Err(ElimError::ForeignWorkspace {
            what: "lane_workspace",
        });
        let Some(fast) = self.fast.as_ref() else {
            return foreign;
        };
        if lws.plan_id != self.id || lws.arena.len() != fast.arena_len {
            return foreign;
        }
        for t in &targets {
            self.check_workspace(t.ws)?;
            for (what, expected, got) in [
                ("values", self.values_len, t.values.len()),
                ("solution", self.solution_len, t.solution.len()),
            ] {
                if got != expected {
                    return Err(ElimError::SizeMismatch {
                        what,
                        expected,
                        got,
                    });
                }
            }
        }
        let mut targets = targets;
        // The lengths were checked: each target buffer is as long as its interleaved source.
        split_lanes(&lws.values, targets.each_mut().map(|t| &mut t.values[..]));
        split_lanes(
            &lws.solution,
            targets.each_mut().map(|t| &mut t.solution[..]),
        );
        split_lanes(
            &lws.arena,
            targets.each_mut().map(|t| &mut t.ws.fast_arena[..]),
        );
        for w in targets.map(|t| t.ws) {
            w.lu_fallbacks = 0;
            w.soft_residual_sq = 0.0;
            // As `solve_into` after a successful compiled run.
            w.factored = w.keep_factors;
            w.compiled = w.keep_factors;
        }
        Ok(())
    }
}

/// The buffers of one scalar solve that a lane of a lane solve is written into
/// ([`Plan::load_lanes`]): the workspace (the compiled executor's storage), the values and the
/// solution.
#[derive(Debug)]
pub struct LaneTarget<'a> {
    /// A workspace of the plan ([`Plan::new_workspace`]).
    pub ws: &'a mut Workspace,
    /// The values (as [`crate::Graph::new_values`]).
    pub values: &'a mut [f64],
    /// The solution ([`crate::Graph::solution_len`] entries).
    pub solution: &'a mut [f64],
}
