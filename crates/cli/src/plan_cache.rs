//! Plans made on first use of a key and kept with their buffers, for `fgdyn solve`'s graph
//! method where the known pattern (and the contacts) may change from case to case: the cases of
//! a floating-base model (`floating_cmd.rs`, with `--derivatives` the derivative buffers too)
//! and the cases with contacts (`contacts_cmd.rs`).

use crate::error::LineError;
use fgdyn_dynamics::{DerivativeWorkspace, Derivatives, DynamicsPlan, Output, Workspace};

/// A plan and its per-call buffers.
pub struct Slot<K> {
    key: K,
    pub plan: DynamicsPlan,
    pub ws: Workspace,
    pub out: Output,
    /// With `--derivatives`: their buffers and result (`nv × nv`).
    pub derivatives: Option<(DerivativeWorkspace, Derivatives)>,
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
    /// The slot whose key `matches`, made by `make` (its key and plan) on first use, with
    /// derivative buffers of `nv` entries when `derivatives` is `Some(nv)`.
    pub fn slot(
        &mut self,
        matches: impl Fn(&K) -> bool,
        make: impl FnOnce() -> Result<(K, DynamicsPlan), LineError>,
        derivatives: Option<usize>,
    ) -> Result<&mut Slot<K>, LineError> {
        let k = match self.slots.iter().position(|s| matches(&s.key)) {
            Some(k) => k,
            None => {
                let (key, plan) = make()?;
                let (ws, out) = (plan.new_workspace(), plan.new_output());
                let derivatives =
                    derivatives.map(|nv| (plan.new_derivative_workspace(), Derivatives::new(nv)));
                self.slots.push(Slot {
                    key,
                    plan,
                    ws,
                    out,
                    derivatives,
                });
                self.slots.len() - 1
            }
        };
        Ok(&mut self.slots[k])
    }
}
