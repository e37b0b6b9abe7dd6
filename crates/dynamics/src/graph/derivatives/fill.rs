//! The right-hand-side fill of the derivatives (the terms of [`super`]'s module docs), one
//! visit of each body per column pair.
//!
//! The columns of `q_j` and `q̇_j` are filled together ([`super::pair`]: lane 0 the `q_j`
//! column, lane 1 the `q̇_j` one): one walk of the subtree of joint `j` (its bodies listed once
//! per workspace, parents before children) carries both derivative twists, `∂V_i/∂q_j` and
//! `∂V_i/∂q̇_j`, down by `Ad(T_{i,p})` (4), and applies each body's linear maps to both at
//! once: `∂V ↦ ad(∂V) S_i` in (5) and `∂V ↦ ad(∂V)ᵀ G_i V_i + ad(V_i)ᵀ G_i ∂V` in (6), the latter
//! a dense 6×6 map built once per body and call ([`pair::velocity_map`]). The derivative of
//! gravity has no angular part and needs no transport of its own: `∂γ_i/∂q_j = Ad(T_{i,j})
//! ad(γ_j) A_j = ad(γ_i) ∂V_i/∂q̇_j = [0; g_i × ∂ω_i/∂q̇_j]` (`γ = [0; g]`, `Ad ad(x) y =
//! ad(Ad x) Ad y`), entering (6) as `G_i [0; a] = [h × a; m a]` (`h = m c`, [`OriginInertia`]).
//! Everything per body but not per column (`T_{p,i}`, `G_i V_i`, `S_i`, `Ad(T_{i,p}) V̇_p`, the
//! map) is computed once per call ([`DynamicsPlan::prepare_fill`]), and each pair is written
//! once into its strided block, the `q_j` and `q̇_j` columns adjacent ([`super::column`]).
//!
//! The floating base's columns (its 3 rotational q columns and 6 q̇ columns) are filled in one
//! pass over the bodies, each body carrying the 6 transported unit twists and the 3 gravity
//! derivatives.

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
use super::pair::Fused;
use super::pair::{
    self, ad_of_pair_mul, add_cross, cross, inv_act, map_mul, pair6, splat3, splat6, Mac, Pair,
    Pair6, Separate, Splat3, SplatMap6, SplatPose,
};
use super::{column, screw_axis, BaseState};
use crate::graph::{DynamicsPlan, Output, Workspace};
use crate::Known;
use fgdyn_elim::{FactorId, RhsWorkspace};
use fgdyn_model::floating::{self, ROOT_NV};
use fgdyn_spatial::{ad_mul, ad_transpose_mul, OriginInertia, Pose, Twist, Vec3, Wrench};

/// Where the right-hand-side fill writes: the right-hand sides themselves, or the recorder of
/// their structural pattern (which columns of which factor are ever written), one code for
/// both so that the pattern cannot disagree with the fill.
pub(super) trait RhsSink {
    /// Adds the 6-vector `v` to column `c` of a 6-row factor.
    fn add(&mut self, f: FactorId, c: usize, v: &Twist);
    /// Adds the pair 6-vector `v` (lanes: columns `c` and `c + 1`) to a 6-row factor.
    fn add_pair(&mut self, f: FactorId, c: usize, v: &Pair6);
    /// Sets entry `c` of a 1-row factor.
    fn set(&mut self, f: FactorId, c: usize, v: f64);
}

impl RhsSink for RhsWorkspace {
    // The block of a factor is row-major `rows × k`: `add` and `add_pair` check the column and
    // the block's length (`6 k`) once and write the six rows by offset (no check per row, no
    // division as in `chunks_exact`). Writes outside the block are dropped, as for every sink
    // (the pattern never has them).
    #[inline(always)]
    fn add(&mut self, f: FactorId, c: usize, v: &Twist) {
        let k = self.cols();
        let block = self.rhs_mut(f);
        // One check for the six rows (a 6-row block is `6 k` long).
        let Some(len) = k.checked_mul(6) else {
            return;
        };
        if c >= k || block.len() < len {
            return;
        }
        let base = block.as_mut_ptr();
        for (r, x) in v.as_slice().iter().enumerate() {
            // SAFETY: row r's entry c is r k + c < 5 k + k = 6 k ≤ block.len() (r < 6 and
            // c < k, both checked just above, 6 k without overflow): it lies in `block`, which
            // is borrowed mutably here.
            unsafe { *base.add(r * k + c) += x };
        }
    }
    #[inline(always)]
    fn add_pair(&mut self, f: FactorId, c: usize, v: &Pair6) {
        let k = self.cols();
        let block = self.rhs_mut(f);
        // One check for the six rows (a 6-row block is `6 k` long).
        let Some(len) = k.checked_mul(6) else {
            return;
        };
        if k < 2 || c > k - 2 || block.len() < len {
            return;
        }
        let base = block.as_mut_ptr();
        for (r, x) in v.iter().enumerate() {
            // SAFETY: row r's entries c, c + 1 are r k + c and r k + c + 1 ≤ 5 k + k − 1 < 6 k
            // ≤ block.len() (r < 6 and c + 2 ≤ k, both checked just above, 6 k without
            // overflow), so the two entries lie in `block`, which is borrowed mutably here.
            let e = unsafe { &mut *base.add(r * k + c).cast::<[f64; 2]>() };
            let [x0, x1] = x.lanes();
            e[0] += x0;
            e[1] += x1;
        }
    }
    #[inline(always)]
    fn set(&mut self, f: FactorId, c: usize, v: f64) {
        if let Some(e) = self.rhs_mut(f).get_mut(c) {
            *e = v;
        }
    }
}

/// The structural pattern: `written[f][c]` for graph factor `f` and column `c`.
pub(super) struct PatternSink {
    pub(super) written: Vec<Vec<bool>>,
}

impl PatternSink {
    fn mark(&mut self, f: FactorId, c: usize) {
        if let Some(w) = self.written.get_mut(f.0).and_then(|row| row.get_mut(c)) {
            *w = true;
        }
    }
}

impl RhsSink for PatternSink {
    fn add(&mut self, f: FactorId, c: usize, _: &Twist) {
        self.mark(f, c);
    }
    fn add_pair(&mut self, f: FactorId, c: usize, _: &Pair6) {
        self.mark(f, c);
        self.mark(f, c + 1);
    }
    fn set(&mut self, f: FactorId, c: usize, _: f64) {
        self.mark(f, c);
    }
}

/// Per-body scratch of the right-hand-side fill (the joint transforms `T_{p,i}(q_i)` are the
/// solve's, kept in its workspace: `Workspace::parent_T_body`).
#[derive(Clone, Debug)]
pub(super) struct FillScratch {
    /// `G_i V_i`.
    g_twist: Vec<Twist>,
    /// `a_i = Ad(T_{i,p}) V̇_p` (the base acceleration at a root).
    accel_in: Vec<Twist>,
    /// `S_i = A_i q̇_i`.
    joint_twist: Vec<Twist>,
    /// The constants of each body's visit, together ([`BodyPairs`]).
    body: Vec<BodyPairs>,
    /// `∂V_i/∂q_j` and `∂V_i/∂q̇_j` of the current joint `j` (lanes 0 and 1).
    dtwist: Vec<Pair6>,
    /// The subtree of joint `j` (`j` first, parents before children) is
    /// `subtree[subtree_start[j]..subtree_start[j + 1]]`.
    subtree: Vec<usize>,
    subtree_start: Vec<usize>,
    /// With a floating base: `∂V_i` of the root's 6 q̇ columns and `a_i` of its 3 rotational
    /// q columns (empty otherwise).
    root_dtwist: Vec<[Twist; ROOT_NV]>,
    root_dgravity: Vec<[Vec3; 3]>,
}

impl FillScratch {
    /// Buffers for `parents` (`parents[i]` the parent body of body `i`, smaller than `i`), and
    /// the floating base's columns if `floating`.
    pub(super) fn new(parents: &[Option<usize>], floating: bool) -> FillScratch {
        let n = parents.len();
        let mut subtree = Vec::new();
        let mut subtree_start = Vec::with_capacity(n + 1);
        let mut inside = vec![false; n];
        for j in 0..n {
            subtree_start.push(subtree.len());
            for i in j..n {
                inside[i] = i == j || parents[i].is_some_and(|p| p >= j && inside[p]);
                if inside[i] {
                    subtree.push(i);
                }
            }
        }
        subtree_start.push(subtree.len());
        let nr = if floating { n } else { 0 };
        FillScratch {
            g_twist: vec![Twist::zeros(); n],
            accel_in: vec![Twist::zeros(); n],
            joint_twist: vec![Twist::zeros(); n],
            body: vec![
                BodyPairs {
                    pose: SplatPose::new(&Pose::identity()),
                    joint_twist: [Pair::splat(0.0); 6],
                    velocity_map: [[Pair::splat(0.0); 6]; 6],
                    gravity: [Pair::splat(0.0); 3],
                    h: [Pair::splat(0.0); 3],
                    mass: Pair::splat(0.0),
                };
                n
            ],
            dtwist: vec![[Pair::new(0.0, 0.0); 6]; n],
            subtree,
            subtree_start,
            root_dtwist: vec![[Twist::zeros(); ROOT_NV]; nr],
            root_dgravity: vec![[Vec3::zeros(); 3]; nr],
        }
    }
}

/// What a visit of body `i` reads that does not depend on the column, each entry in both
/// lanes, contiguous per body (one bounds check, one cache line run).
#[derive(Clone, Copy, Debug)]
struct BodyPairs {
    /// `T_{p,i}` ([`pair::SplatPose`]).
    pose: SplatPose,
    /// `S_i`.
    joint_twist: Pair6,
    /// The map `∂V ↦ ad(∂V)ᵀ G_i V_i + ad(V_i)ᵀ G_i ∂V` ([`pair::velocity_map`]).
    velocity_map: SplatMap6,
    /// Gravity in the body frame `g_i`.
    gravity: Splat3,
    /// `h = m c` and `m` of `G_i` ([`OriginInertia`]).
    h: Splat3,
    mass: Pair,
}

/// The visit of body `i` by the column pair of joint `j` (`d = ∂V_i`, lane 0 `q_j`, lane 1
/// `q̇_j`): its (5) and (6) terms added to the columns `cq, cq + 1` of its factors `(af, wf)`;
/// `r5_j` the extra (5) term at `i = j`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn visit_body<K: Mac, S: RhsSink>(
    k: K,
    rws: &mut S,
    b: &BodyPairs,
    d: &Pair6,
    r5_j: Option<&Pair6>,
    (af, wf, cq): (FactorId, FactorId, usize),
) {
    // ∂γ_i/∂q_j = Ad(T_{i,j}) ad(γ_j) A_j = ad(γ_i) ∂V_i/∂q̇_j = [0; g_i × ∂ω_i/∂q̇_j], in
    // lane 0 (from ∂ω_i of lane 1; lane 1 zero: q̇_j moves no gravity).
    let w_qd = [d[0].high_to_low(), d[1].high_to_low(), d[2].high_to_low()];
    let dg = cross(k, &b.gravity, &w_qd);
    // (5): ad(∂V_i) S_i (+ r5_j at i = j).
    let mut r5 = ad_of_pair_mul(k, d, &b.joint_twist);
    if let Some(r5_j) = r5_j {
        for (x, y) in r5.iter_mut().zip(r5_j.iter()) {
            *x = x.add(*y);
        }
    }
    rws.add_pair(af, cq, &r5);
    // (6): ad(∂V_i)ᵀ G_i V_i + ad(V_i)ᵀ G_i ∂V_i, + G_i ∂γ_i = [h × ∂γ; m ∂γ] for q_j.
    let r6 = map_mul(k, &b.velocity_map, d);
    let (m6, f6) = ([r6[0], r6[1], r6[2]], [r6[3], r6[4], r6[5]]);
    let m6 = add_cross(k, &m6, &b.h, &dg);
    let f6 = [
        k.mul_add(b.mass, dg[0], f6[0]),
        k.mul_add(b.mass, dg[1], f6[1]),
        k.mul_add(b.mass, dg[2], f6[2]),
    ];
    rws.add_pair(wf, cq, &[m6[0], m6[1], m6[2], f6[0], f6[1], f6[2]]);
}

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
    /// The per-body values of the fill that do not depend on the column: `T_{p,i}(q_i)`, `g_i`,
    /// `h_i`, `m_i` in both lanes, `G_i V_i`, `S_i = A_i q̇_i` and `a_i = Ad(T_{i,p}) V̇_p`
    /// (`vdot_root` at a root), from the solve's joint transforms and body-frame gravity in
    /// `ws` and its twists and accelerations in `out`.
    pub(super) fn prepare_fill(
        &self,
        sc: &mut FillScratch,
        ws: &Workspace,
        qd: &[f64],
        out: &Output,
        vdot_root: &Twist,
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX (detected just above).
            unsafe { self.prepare_fill_avx(sc, ws, qd, out, vdot_root) };
            return;
        }
        self.prepare_fill_body(sc, ws, qd, out, vdot_root);
    }

    /// [`DynamicsPlan::prepare_fill`] compiled for AVX: the same operations in the
    /// three-operand encoding (no register copies of SSE2's two-operand form), same results.
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn prepare_fill_avx(
        &self,
        sc: &mut FillScratch,
        ws: &Workspace,
        qd: &[f64],
        out: &Output,
        vdot_root: &Twist,
    ) {
        self.prepare_fill_body(sc, ws, qd, out, vdot_root);
    }

    #[inline(always)]
    fn prepare_fill_body(
        &self,
        sc: &mut FillScratch,
        ws: &Workspace,
        qd: &[f64],
        out: &Output,
        vdot_root: &Twist,
    ) {
        for (i, f) in self.layout.fill.iter().enumerate() {
            let (Some(t), Some(g), Some(&qdi)) =
                (ws.parent_T_body.get(i), ws.gravity_body.get(i), qd.get(i))
            else {
                continue;
            };
            let vdot_parent = match f.parent {
                Some(p) => &out.twist_accel[p],
                None => vdot_root,
            };
            sc.accel_in[i] = t.inv_act_twist(vdot_parent);
            sc.g_twist[i] = f.inertia.mul_twist(&out.twist[i]);
            sc.joint_twist[i] = screw_axis(f) * qdi;
            // Field by field, in place (no copy of a whole `BodyPairs`).
            let b = &mut sc.body[i];
            b.pose = SplatPose::new(t);
            b.joint_twist = splat6(&sc.joint_twist[i]);
            b.velocity_map = pair::splat_map(&pair::velocity_map(
                &f.inertia,
                &out.twist[i],
                &sc.g_twist[i],
            ));
            b.gravity = splat3(g);
            b.h = splat3(&f.inertia.h);
            b.mass = Pair::splat(f.inertia.mass);
        }
    }

    /// Writes the `3 nv` right-hand sides `∂b/∂θ − (∂A/∂θ) x` of every tree factor into `sink`
    /// (module docs of [`super`]), from the solve's twists and wrenches in `out` and the
    /// per-body values in `sc` ([`DynamicsPlan::prepare_fill`]); from the solve's workspace `ws`
    /// gravity in the body frames `g_i` and the joint transforms `T_{p,i}`.
    pub(super) fn fill_rhs<S: RhsSink>(
        &self,
        sc: &mut FillScratch,
        ws: &Workspace,
        out: &Output,
        base: Option<&BaseState>,
        rws: &mut S,
    ) {
        #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
        if let Some(k) = Fused::detect() {
            // SAFETY: the CPU has AVX and FMA (`Fused::detect`).
            unsafe { self.fill_rhs_fma(k, sc, ws, out, base, rws) };
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX (detected just above).
            unsafe { self.fill_rhs_avx(sc, ws, out, base, rws) };
            return;
        }
        self.fill_rhs_body(Separate, sc, ws, out, base, rws);
    }

    /// [`DynamicsPlan::fill_rhs`] compiled for AVX and FMA, the products of the pair maps
    /// added with one rounding ([`Fused`]).
    ///
    /// # Safety
    /// The CPU must support AVX and FMA.
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    #[target_feature(enable = "avx,fma")]
    unsafe fn fill_rhs_fma<S: RhsSink>(
        &self,
        k: Fused,
        sc: &mut FillScratch,
        ws: &Workspace,
        out: &Output,
        base: Option<&BaseState>,
        rws: &mut S,
    ) {
        self.fill_rhs_body(k, sc, ws, out, base, rws);
    }

    /// [`DynamicsPlan::fill_rhs`] compiled for AVX (as [`DynamicsPlan::prepare_fill_avx`]).
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn fill_rhs_avx<S: RhsSink>(
        &self,
        sc: &mut FillScratch,
        ws: &Workspace,
        out: &Output,
        base: Option<&BaseState>,
        rws: &mut S,
    ) {
        self.fill_rhs_body(Separate, sc, ws, out, base, rws);
    }

    #[inline(always)]
    fn fill_rhs_body<K: Mac, S: RhsSink>(
        &self,
        k: K,
        sc: &mut FillScratch,
        ws: &Workspace,
        out: &Output,
        base: Option<&BaseState>,
        rws: &mut S,
    ) {
        let g = &self.graph;
        let nv = g.robot.nv();
        let fill = &self.layout.fill;
        let parent_T_body = &ws.parent_T_body[..];
        let ov = if g.base.is_some() { ROOT_NV } else { 0 };
        let base_factor = g.base.as_ref().map(|b| b.factor);
        for (j, fj) in fill.iter().enumerate() {
            let axis = screw_axis(fj);
            // The columns of q_j and q̇_j (adjacent).
            let cq = column(0, ov + j, nv);
            // At body j: ∂V_j/∂q_j = ad(V_j) A_j, ∂V_j/∂q̇_j = A_j, ∂γ_j/∂q_j = [0; g_j × A_ω].
            let w_q = ad_mul(&out.twist[j], &axis);
            let start = pair6(&w_q, &axis);
            // (5) at i = j: ad(a_j) A_j (q_j) and ad(V_j) A_j (q̇_j).
            let r5_j = pair6(&ad_mul(&sc.accel_in[j], &axis), &w_q);
            let range = sc.subtree_start[j]..sc.subtree_start[j + 1];
            // The subtree lists j first: its visit is peeled off (no `i == j` test per body).
            let Some((&first, rest)) = sc.subtree.get(range).and_then(|l| l.split_first()) else {
                continue;
            };
            debug_assert_eq!(first, j);
            let at = |i: usize| (g.accel_factor[i], g.wrench_factor[i], cq);
            sc.dtwist[j] = start;
            visit_body(k, rws, &sc.body[j], &start, Some(&r5_j), at(j));
            for &i in rest {
                // (4) below joint j: ∂V_i = Ad(T_{i,p}) ∂V_p (every body but j has its parent
                // in the subtree).
                let (Some(p), Some(b)) = (fill[i].parent, sc.body.get(i)) else {
                    continue;
                };
                let d = inv_act(k, &b.pose, &sc.dtwist[p]);
                sc.dtwist[i] = d;
                visit_body(k, rws, b, &d, None, at(i));
            }
            // ∂Ad(T_{j,p})ᵀ/∂q_j F_j in the (6) of the parent (or of the floating base).
            let parent_factor = match fj.parent {
                Some(p) => Some(g.wrench_factor[p]),
                None => base_factor,
            };
            if let Some(pf) = parent_factor {
                let w = parent_T_body[j].act_wrench(&ad_transpose_mul(&axis, &out.wrench[j]));
                rws.add(pf, cq, &w);
            }
            // The column of the known value of joint j: A_j in (5) or 1 in (7).
            let col = column(2, ov + j, nv);
            match g.known[j] {
                Known::Qdd => rws.add(g.accel_factor[j], col, &axis),
                Known::Tau => rws.set(g.torque_factor[j], col, 1.0),
            }
        }
        if let (Some(b), Some(bf)) = (base, base_factor) {
            self.fill_root_rhs(sc, parent_T_body, out, b, bf, rws);
        }
    }

    /// The floating base's columns (module docs of [`super`]): its rotational q columns
    /// `dω_a` (`∂γ_0 = [0; g_0 × e_a]`, `∂γ_i = Ad(T_{i,p}) ∂γ_p`, `G_i ∂γ_i` in every (6)), its
    /// q̇ columns (`∂V_0 = e_c`, `∂V_i = Ad(T_{i,p}) ∂V_p`, the velocity terms of (5) and (6))
    /// and its known columns, all bodies visited once.
    fn fill_root_rhs<S: RhsSink>(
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
