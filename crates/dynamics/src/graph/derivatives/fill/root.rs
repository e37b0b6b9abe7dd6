//! The floating base's columns of the right-hand-side fill ([`super`]): its 3 rotational q
//! columns and 6 q̇ columns in one pass over the bodies, each body carrying the 6 transported
//! unit twists and the 3 gravity derivatives, and its known columns.

use super::{FillScratch, RhsSink};
use crate::graph::derivatives::{column, BaseState};
use crate::graph::{DynamicsPlan, Output};
use fgdyn_elim::FactorId;
use fgdyn_model::floating::{self, ROOT_NV};
use fgdyn_spatial::{ad_mul, ad_transpose_mul, OriginInertia, Pose, Twist, Vec3, Wrench};

/// `G [0; a] = [h × a; m a]`: the inertia times a linear acceleration (`G_i ∂γ_i` in (6)).
#[inline(always)]
fn inertia_linear(gi: &OriginInertia, a: &Vec3) -> Wrench {
    let m = gi.h.cross(a);
    Wrench::new(m.x, m.y, m.z, gi.mass * a.x, gi.mass * a.y, gi.mass * a.z)
}

/// `ad(∂V)ᵀ G V + ad(V)ᵀ G ∂V`: the velocity terms of the derivative of (6), from `gv = G V`.
#[inline(always)]
fn wrench_velocity_term(gi: &OriginInertia, v: &Twist, gv: &Wrench, dv: &Twist) -> Wrench {
    ad_transpose_mul(dv, gv) + ad_transpose_mul(v, &gi.mul_twist(dv))
}

/// `Ad(T_{i,p}) [0; a] = [0; Rᵀ a]` for `t = T_{p,i} = (R, p)`: the transport of a linear part.
#[inline(always)]
fn transport_linear(t: &Pose, a: &Vec3) -> Vec3 {
    t.rot.tr_mul(a)
}

impl DynamicsPlan {
    /// The floating base's columns (module docs of [`crate::graph::derivatives`]): its rotational q columns
    /// `dω_a` (`∂γ_0 = [0; g_0 × e_a]`, `∂γ_i = Ad(T_{i,p}) ∂γ_p`, `G_i ∂γ_i` in every (6)), its
    /// q̇ columns (`∂V_0 = e_c`, `∂V_i = Ad(T_{i,p}) ∂V_p`, the velocity terms of (5) and (6))
    /// and its known columns, all bodies visited once.
    pub(super) fn fill_root_rhs<S: RhsSink>(
        &self,
        sc: &mut FillScratch,
        parent_T_body: &[Pose],
        out: &Output,
        (b, v0, _, gamma0): &BaseState,
        bf: FactorId,
        rws: &mut S,
    ) {
        let g = &self.graph;
        let robot = &g.robot;
        let nv = robot.nv();
        let units: [Twist; ROOT_NV] = std::array::from_fn(|c| {
            let mut unit = [0.0; ROOT_NV];
            unit[c] = 1.0;
            floating::twist_from_v(&unit)
        });
        // dγ_0 = ad(γ_0) [e_a; 0] = [0; g_0 × e_a].
        let g0 = Vec3::new(gamma0[3], gamma0[4], gamma0[5]);
        let dg0: [Vec3; 3] = std::array::from_fn(|a| g0.cross(&Vec3::ith(a, 1.0)));
        for (a, dg) in dg0.iter().enumerate() {
            rws.add(
                bf,
                column(0, ROOT_NV / 2 + a, nv),
                &inertia_linear(&b.inertia, dg),
            );
        }
        let gv0 = b.inertia.mul_twist(v0);
        for (c, e) in units.iter().enumerate() {
            rws.add(
                bf,
                column(1, c, nv),
                &wrench_velocity_term(&b.inertia, v0, &gv0, e),
            );
            // The root's known column c: q̈_root (V̇_0 = e: + Ad(T_{c,0}) e in the (5) of the
            // base's children, − G_0 e in the base's (6)) or τ_root (F_0 = e).
            let col = column(2, c, nv);
            if b.qdd_known {
                for &ch in &robot.base_children {
                    let a = parent_T_body[ch].inv_act_twist(e);
                    rws.add(g.accel_factor[ch], col, &a);
                }
                rws.add(bf, col, &(-b.inertia.mul_twist(e)));
            } else {
                let mut unit = [0.0; ROOT_NV];
                unit[c] = 1.0;
                rws.add(bf, col, &floating::wrench_from_tau(&unit));
            }
        }
        for (i, f) in self.layout.fill.iter().enumerate() {
            let t = &parent_T_body[i];
            let (dv_p, dg_p) = match f.parent {
                Some(p) => (&sc.root_dtwist[p], &sc.root_dgravity[p]),
                None => (&units, &dg0),
            };
            let dv: [Twist; ROOT_NV] = std::array::from_fn(|c| t.inv_act_twist(&dv_p[c]));
            let dg: [Vec3; 3] = std::array::from_fn(|a| transport_linear(t, &dg_p[a]));
            let (v, gv, s) = (&out.twist[i], &sc.g_twist[i], &sc.joint_twist[i]);
            for (a, dga) in dg.iter().enumerate() {
                let col = column(0, ROOT_NV / 2 + a, nv);
                rws.add(g.wrench_factor[i], col, &inertia_linear(&f.inertia, dga));
            }
            for (c, dvc) in dv.iter().enumerate() {
                let col = column(1, c, nv);
                rws.add(g.accel_factor[i], col, &ad_mul(dvc, s));
                let r6 = wrench_velocity_term(&f.inertia, v, gv, dvc);
                rws.add(g.wrench_factor[i], col, &r6);
            }
            sc.root_dtwist[i] = dv;
            sc.root_dgravity[i] = dg;
        }
    }
}
