//! The output of a solve: every variable, for trees and closed loops.

use fgdyn_spatial::{Pose, Twist, Vec3, Wrench};

/// Every variable of a solve.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Output {
    /// Joint accelerations (known and solved).
    pub qdd: Vec<f64>,
    /// Joint torques (known and solved).
    pub tau: Vec<f64>,
    /// Body twists `V_i` (from eq. 4).
    pub twist: Vec<Twist>,
    /// Body twist accelerations `V̇_i`.
    pub twist_accel: Vec<Twist>,
    /// Joint wrenches `F_i`.
    pub wrench: Vec<Wrench>,
    /// Loop joint coordinates `θ_k` (from the tree state; 0 for fixed loop joints); empty for
    /// a tree, as every `loop_*` vector.
    pub loop_q: Vec<f64>,
    /// `θ̇_k`.
    pub loop_qd: Vec<f64>,
    /// `θ̈_k`.
    pub loop_qdd: Vec<f64>,
    /// Loop joint torques (0 when passive).
    pub loop_tau: Vec<f64>,
    /// `Floop[k]`: the wrench from the parent side onto the child side, about the loop joint
    /// frame `C`'s origin in `C`'s axes.
    pub loop_wrench: Vec<Wrench>,
    /// `world_T_C` of every loop joint frame.
    pub world_T_loop: Vec<Pose>,
}

impl Output {
    /// Makes the joint vectors `n` long and the loop vectors `loops` long (allocating only if
    /// the shape changes).
    pub(crate) fn reshape_loops(&mut self, n: usize, loops: usize) {
        self.qdd.resize(n, 0.0);
        self.tau.resize(n, 0.0);
        self.twist.resize(n, Twist::zeros());
        self.twist_accel.resize(n, Twist::zeros());
        self.wrench.resize(n, Wrench::zeros());
        self.loop_q.resize(loops, 0.0);
        self.loop_qd.resize(loops, 0.0);
        self.loop_qdd.resize(loops, 0.0);
        self.loop_tau.resize(loops, 0.0);
        self.loop_wrench.resize(loops, Wrench::zeros());
        self.world_T_loop.resize(loops, Pose::identity());
    }

    /// Buffers for a tree with `n` joints.
    pub fn new(n: usize) -> Output {
        Output::with_loops(n, 0)
    }

    /// Buffers for `n` tree joints and `loops` loop-closing joints.
    pub fn with_loops(n: usize, loops: usize) -> Output {
        let mut out = Output::default();
        out.reshape_loops(n, loops);
        out
    }

    /// `Floop[k]` about `C`'s origin in **world** axes: [moment; force] on the child side
    /// (the parent side receives the opposite).
    pub fn loop_wrench_world(&self, k: usize) -> Wrench {
        let r = self.world_T_loop[k].rot;
        let f = &self.loop_wrench[k];
        let m = r * Vec3::new(f[0], f[1], f[2]);
        let fl = r * Vec3::new(f[3], f[4], f[5]);
        Wrench::new(m.x, m.y, m.z, fl.x, fl.y, fl.z)
    }
}
