//! The lane executor's entry points on a [`Plan`]: its buffers and [`Plan::solve_lanes`]
//! (the program and its kernels are in `fast/lanes.rs`, which knows nothing of plans).

use crate::fast::lanes::{lu_scratch_len, run_portable, LaneWorkspace};
#[cfg(target_arch = "x86_64")]
use crate::fast::lanes::{run_avx2, run_avx512};
use crate::plan::Plan;
use crate::simd::{LaneBuf, Level};
use crate::ElimError;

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
}
