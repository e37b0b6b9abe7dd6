//! Owned batch states and their `Input`s, shared by the lane and batch tests.

use fgdyn_dynamics::Input;
use fgdyn_model::Robot;
use fgdyn_spatial::{Twist, Vec3, Wrench};
use fgdyn_testdata::states::Lcg;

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

/// Random states: with a floating base a unit quaternion in q and no base acceleration (the
/// root's q̈ is in q̈); external wrenches on some states, a moving fixed base on others.
pub fn states(robot: &Robot, count: usize, seed: u64) -> Vec<State> {
    let (n, nv) = (robot.dof(), robot.nv());
    let floating = robot.floating_base.is_some();
    let mut r = Lcg(seed);
    (0..count)
        .map(|k| {
            let mut q = Vec::new();
            if floating {
                q = r.values(3, 0.5);
                let quat = r.values(4, 1.0);
                let norm = quat.iter().map(|x| x * x).sum::<f64>().sqrt();
                q.extend(quat.iter().map(|x| x / norm));
            }
            q.extend(r.values(n, 3.0));
            let gravity = Vec3::new(r.uniform(), r.uniform(), -9.81 + r.uniform());
            let base = if !floating && k % 3 == 1 {
                Twist::from_column_slice(&r.values(6, 2.0))
            } else {
                Twist::zeros()
            };
            let bodies = n + usize::from(floating);
            let ext = (k % 4 == 2).then(|| {
                (0..bodies)
                    .map(|_| Wrench::from_column_slice(&r.values(6, 5.0)))
                    .collect()
            });
            (
                q,
                r.values(nv, 2.0),
                r.values(nv, 5.0),
                r.values(nv, 20.0),
                gravity,
                base,
                ext,
            )
        })
        .collect()
}
