//! Plans made on first use of a key and kept with their buffers, for `fgdyn solve`'s graph
//! method where the known pattern (and the contacts) may change from case to case: the cases of
//! a floating-base model (`floating_cmd.rs`) and the cases with contacts (`contacts_cmd.rs`).

use fgdyn_dynamics::{DynamicsPlan, Input, Output, Workspace};

/// A plan and its per-call buffers.
struct Slot<K> {
    key: K,
    plan: DynamicsPlan,
    ws: Workspace,
    out: Output,
}

/// The plans of one command, by key (few: one per known pattern or contact list met).
pub struct PlanCache<K> {
    slots: Vec<Slot<K>>,
}

impl<K> Default for PlanCache<K> {
    fn default() -> Self {
        PlanCache { slots: Vec::new() }
    }
}

impl<K> PlanCache<K> {
    /// Solves `input` by the plan whose key `matches`, made by `make` (its key and plan) on
    /// first use; returns the solution (the slot's output, valid until the next solve).
    pub fn solve(
        &mut self,
        matches: impl Fn(&K) -> bool,
        make: impl FnOnce() -> Result<(K, DynamicsPlan), String>,
        input: &Input,
    ) -> Result<&Output, String> {
        let k = match self.slots.iter().position(|s| matches(&s.key)) {
            Some(k) => k,
            None => {
                let (key, plan) = make()?;
                let (ws, out) = (plan.new_workspace(), plan.new_output());
                self.slots.push(Slot { key, plan, ws, out });
                self.slots.len() - 1
            }
        };
        let s = &mut self.slots[k];
        (s.plan)
            .solve_into(&mut s.ws, input, &mut s.out)
            .map_err(|e| e.to_string())?;
        Ok(&s.out)
    }
}
