//! Helpers shared by the closed-loop tests.
#![allow(dead_code, non_snake_case)]

pub mod states;

use fgdyn_dynamics::{DynamicsGraph, OrderingMethod, Output};

/// The generic orderings every loop test runs under.
pub const METHODS: [OrderingMethod; 5] = [
    OrderingMethod::Colamd,
    OrderingMethod::MinDegree,
    OrderingMethod::NestedDissection,
    OrderingMethod::Natural,
    OrderingMethod::Amd,
];
use fgdyn_spatial::{ad_mul, Twist};

/// The largest residual of eq. (5) around every loop, all 6 rows, from a solve's outputs:
/// `Ad(C_T_b) V̇_b − Ad(C_T_a) V̇_a − A θ̈ − ad(V_C) A θ̇` (a world side: V = V̇ = 0, a fixed
/// base at rest).
pub fn closure_accel_residual(graph: &DynamicsGraph, q: &[f64], out: &Output) -> f64 {
    let robot = graph.robot();
    let world_T_body = robot.forward_kinematics(q).unwrap();
    let mut worst = 0.0f64;
    for (k, s) in graph.loop_specs().enumerate() {
        let w_T_C = out.world_T_loop[k];
        let c_T = |b: Option<usize>| match b {
            Some(b) => w_T_C.inv_compose(&world_T_body[b]),
            None => w_T_C.inverse(),
        };
        let tw = |b: Option<usize>, v: &[Twist]| b.map_or(Twist::zeros(), |b| v[b]);
        let (a, b) = (s.parent, s.child);
        let v_c = c_T(b).act_twist(&tw(b, &out.twist));
        let r = c_T(b).act_twist(&tw(b, &out.twist_accel))
            - c_T(a).act_twist(&tw(a, &out.twist_accel))
            - s.screw_axis * out.loop_qdd[k]
            - ad_mul(&v_c, &(s.screw_axis * out.loop_qd[k]));
        worst = worst.max(r.amax());
    }
    worst
}
