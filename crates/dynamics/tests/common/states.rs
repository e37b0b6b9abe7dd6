//! Owned batch states and their `Input`s, shared by the lane and batch tests.

use fgdyn_dynamics::Input;
use fgdyn_spatial::{Twist, Vec3, Wrench};

/// Owned inputs: (q, q̇, q̈, τ, gravity, base acceleration, external wrenches).
pub type State = (
    Vec<f64>,
    Vec<f64>,
    Vec<f64>,
    Vec<f64>,
    Vec3,
    Twist,
    Option<Vec<Wrench>>,
);

/// The `Input` of every state.
pub fn inputs(states: &[State]) -> Vec<Input<'_>> {
    states
        .iter()
        .map(|(q, qd, qdd, tau, g, base, ext)| {
            let mut i = Input::new(q, qd, qdd, tau);
            i.gravity = *g;
            i.base_accel = *base;
            i.ext = ext.as_deref();
            i
        })
        .collect()
}
