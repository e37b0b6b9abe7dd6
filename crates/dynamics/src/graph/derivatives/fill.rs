//! The right-hand-side fill of the derivatives (the terms of [`super`]'s module docs): each body
//! visited once per pair of joints whose subtrees hold it, two joints' columns in four lanes.
//!
//! The columns of `q_j` and `q̇_j` are filled together ([`super::pair`]: lane 0 the `q_j`
//! column, lane 1 the `q̇_j` one): a walk of the subtree of joint `j` (its bodies listed once
//! per workspace, parents before children) carries both derivative twists, `∂V_i/∂q_j` and
//! `∂V_i/∂q̇_j`, down by `Ad(T_{i,p})` (4), and applies each body's linear maps to both at
//! once: `∂V ↦ ad(∂V) S_i` in (5) and `∂V ↦ ad(∂V)ᵀ G_i V_i + ad(V_i)ᵀ G_i ∂V` in (6), the latter
//! a dense 6×6 map built once per body and call ([`pair::velocity_map`]). The derivative of
//! gravity has no angular part and needs no transport of its own: `∂γ_i/∂q_j = Ad(T_{i,j})
//! ad(γ_j) A_j = ad(γ_i) ∂V_i/∂q̇_j = [0; g_i × ∂ω_i/∂q̇_j]` (`γ = [0; g]`, `Ad ad(x) y =
//! ad(Ad x) Ad y`), entering (6) as `G_i [0; a] = [h × a; m a]` (`h = m c`, [`fgdyn_spatial::OriginInertia`]).
//! Everything per body but not per column (`T_{p,i}`, `G_i V_i`, `S_i`, `Ad(T_{i,p}) V̇_p`, the
//! map) is computed once per call ([`DynamicsPlan::prepare_fill`]), and each pair is written
//! once into its strided block, the `q_j` and `q̇_j` columns adjacent ([`super::column`]).
//!
//! **Four lanes** ([`super::quad`]): the joints are grouped once per workspace into pairs
//! `(j, j + 1)` where body `j + 1` is a child of `j` (a chain in the bodies' depth-first order:
//! their four columns `column(0, j) .. column(1, j + 1)` are adjacent), the rest alone. A pair's
//! walk visits body `j` with `j`'s two lanes, the subtree of `j + 1` (in both subtrees) with all
//! four, and the rest of `j`'s subtree (its other children's) with `j`'s two lanes again; a
//! chain's bodies are visited about half as often as with one walk per joint.
//!
//! The floating base's columns (its 3 rotational q columns and 6 q̇ columns) are filled in one
//! pass over the bodies, each body carrying the 6 transported unit twists and the 3 gravity
//! derivatives ([`root`]).

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
use super::pair::Fused;
use super::pair::{
    self, ad_of_lanes_mul, add_cross, cross, inv_act, load3, map_mul, pair6, splat3, splat6, Lane,
    Lanes6, Mac, Mem4, Pair, Pair6, Separate, Splat3, Splat6, SplatMap6, SplatPose,
};
use super::quad::Wide;
use super::{column, screw_axis, BaseState};
use crate::graph::{DynamicsPlan, FillJoint, Output, Workspace};
use crate::Known;
use fgdyn_elim::{FactorId, RhsWorkspace};
use fgdyn_model::floating::ROOT_NV;
use fgdyn_spatial::{ad_mul, ad_transpose_mul, Pose, Twist, Vec3};
use std::ops::Range;

mod root;

/// Where the right-hand-side fill writes: the right-hand sides themselves, or the recorder of
/// their structural pattern (which columns of which factor are ever written), one code for
/// both so that the pattern cannot disagree with the fill.
pub(super) trait RhsSink {
    /// Adds the 6-vector `v` to column `c` of a 6-row factor.
    fn add(&mut self, f: FactorId, c: usize, v: &Twist);
    /// Adds the 6-vector of lanes `v` (lane `e`: column `c + e`, `e < L::WIDTH`) to a 6-row
    /// factor.
    fn add_lanes<L: Lane, K: Mac<L>>(&mut self, k: K, f: FactorId, c: usize, v: &Lanes6<L>);
    /// Sets entry `c` of a 1-row factor.
    fn set(&mut self, f: FactorId, c: usize, v: f64);
}

impl RhsSink for RhsWorkspace {
    #[inline(always)]
    fn add(&mut self, f: FactorId, c: usize, v: &Twist) {
        write6::<false>(self, f, c, v);
    }
    #[inline(always)]
    fn add_lanes<L: Lane, K: Mac<L>>(&mut self, m: K, f: FactorId, c: usize, v: &Lanes6<L>) {
        write_lanes::<false, L, K>(self, m, f, c, v);
    }
    #[inline(always)]
    fn set(&mut self, f: FactorId, c: usize, v: f64) {
        if let Some(e) = self.rhs_mut(f).get_mut(c) {
            *e = v;
        }
    }
}

/// The right-hand sides of a fill that writes every entry of its pattern exactly once
/// ([`DynamicsPlan::fill_assigns`]): each `add` assigns, after
/// [`RhsWorkspace::clear_rhs_gained`] instead of a clearing of the whole pattern.
pub(super) struct Assign<'a>(pub(super) &'a mut RhsWorkspace);

impl RhsSink for Assign<'_> {
    #[inline(always)]
    fn add(&mut self, f: FactorId, c: usize, v: &Twist) {
        write6::<true>(self.0, f, c, v);
    }
    #[inline(always)]
    fn add_lanes<L: Lane, K: Mac<L>>(&mut self, m: K, f: FactorId, c: usize, v: &Lanes6<L>) {
        write_lanes::<true, L, K>(self.0, m, f, c, v);
    }
    #[inline(always)]
    fn set(&mut self, f: FactorId, c: usize, v: f64) {
        self.0.set(f, c, v);
    }
}

// The block of a factor is row-major `rows × k`: the writes check the columns and the block's
// length (`6 k`) once and write the six rows by offset (no check per row, no division as in
// `chunks_exact`). Writes outside the block are dropped, as for every sink (the pattern never
// has them). `ASSIGN`: `=`, else `+=`.

/// Column `c` of a 6-row factor, from `v`.
#[inline(always)]
fn write6<const ASSIGN: bool>(rws: &mut RhsWorkspace, f: FactorId, c: usize, v: &Twist) {
    let k = rws.cols();
    let block = rws.rhs_mut(f);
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
        unsafe {
            let e = base.add(r * k + c);
            *e = if ASSIGN { *x } else { *e + x };
        }
    }
}

/// Columns `c .. c + L::WIDTH` of a 6-row factor, from the lanes of `v`.
#[inline(always)]
fn write_lanes<const ASSIGN: bool, L: Lane, K: Mac<L>>(
    rws: &mut RhsWorkspace,
    m: K,
    f: FactorId,
    c: usize,
    v: &Lanes6<L>,
) {
    let k = rws.cols();
    let block = rws.rhs_mut(f);
    // One check for the six rows (a 6-row block is `6 k` long).
    let Some(len) = k.checked_mul(6) else {
        return;
    };
    if k < L::WIDTH || c > k - L::WIDTH || block.len() < len {
        return;
    }
    let base = block.as_mut_ptr();
    for (r, x) in v.iter().enumerate() {
        // SAFETY: row r's entries c .. c + W (W = L::WIDTH) are r k + c .. r k + c + W − 1
        // ≤ 5 k + k − 1 < 6 k ≤ block.len() (r < 6 and c + W ≤ k, both checked just above,
        // 6 k without overflow), so they lie in `block`, which is borrowed mutably here.
        unsafe {
            if ASSIGN {
                m.store_to(base.add(r * k + c), *x)
            } else {
                m.add_to(base.add(r * k + c), *x)
            }
        };
    }
}

/// The structural pattern: `written[f][c]` for graph factor `f` and column `c`.
pub(super) struct PatternSink {
    pub(super) written: Vec<Vec<bool>>,
    /// Whether some entry was written more than once (a fill that adds to it cannot assign).
    pub(super) rewritten: bool,
}

impl PatternSink {
    /// No entry written yet, `factors × cols`.
    pub(super) fn new(factors: usize, cols: usize) -> Self {
        PatternSink {
            written: vec![vec![false; cols]; factors],
            rewritten: false,
        }
    }

    fn mark(&mut self, f: FactorId, c: usize) {
        if let Some(w) = self.written.get_mut(f.0).and_then(|row| row.get_mut(c)) {
            self.rewritten |= *w;
            *w = true;
        }
    }
}

impl RhsSink for PatternSink {
    fn add(&mut self, f: FactorId, c: usize, _: &Twist) {
        self.mark(f, c);
    }
    fn add_lanes<L: Lane, K: Mac<L>>(&mut self, _: K, f: FactorId, c: usize, _: &Lanes6<L>) {
        for e in 0..L::WIDTH {
            self.mark(f, c + e);
        }
    }
    fn set(&mut self, f: FactorId, c: usize, _: f64) {
        self.mark(f, c);
    }
}

/// One walk of the fill: joint `j` alone (two lanes), or with its child `j + 1` (four lanes on
/// the subtree of `j + 1`).
#[derive(Clone, Debug)]
struct Walk {
    j: usize,
    /// `j + 1` if it is paired with `j`.
    child: Option<usize>,
    /// The bodies below `j + 1` (its subtree without itself), parents before children, with
    /// their parents: `walk[quad]`.
    quad: Range<usize>,
    /// The bodies of `j`'s subtree outside `j + 1`'s, `j` itself excluded, with their parents:
    /// `walk[pair]`.
    pair: Range<usize>,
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
    /// The constants of each body's visit, together ([`BodyConsts`]).
    body: Vec<BodyConsts>,
    /// `∂V_i/∂q_j` and `∂V_i/∂q̇_j` of the current joint `j` (lanes 0 and 1), on the bodies
    /// visited with two lanes.
    dtwist: Vec<Pair6>,
    /// The four lanes of `∂V_i` (joints `j`, `j + 1`) on the bodies visited with four.
    dtwist4: Vec<[Mem4; 6]>,
    /// The walks, every joint in one ([`Walk`]), and their `(body, parent)` lists.
    walks: Vec<Walk>,
    walk: Vec<(usize, usize)>,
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
        // subtree[j][i]: body i lies in the subtree of joint j (i ≥ j).
        let subtree = |j: usize| {
            let mut inside = vec![false; n];
            for i in j..n {
                inside[i] = i == j || parents[i].is_some_and(|p| p >= j && inside[p]);
            }
            inside
        };
        let mut walks = Vec::new();
        let mut walk = Vec::new();
        let mut j = 0;
        while j < n {
            let child = (j + 1 < n && parents[j + 1] == Some(j)).then_some(j + 1);
            let (in_j, in_c) = (subtree(j), child.map(subtree));
            let below = |i: usize| in_c.as_ref().is_some_and(|s| s[i]);
            let listed = |walk: &mut Vec<(usize, usize)>, keep: &dyn Fn(usize) -> bool| {
                let start = walk.len();
                for (i, parent) in parents.iter().enumerate().skip(j + 1) {
                    if let (true, Some(p)) = (keep(i), *parent) {
                        walk.push((i, p));
                    }
                }
                start..walk.len()
            };
            let quad = listed(&mut walk, &|i| below(i) && Some(i) != child);
            let pair = listed(&mut walk, &|i| in_j[i] && !below(i));
            walks.push(Walk {
                j,
                child,
                quad,
                pair,
            });
            j += if child.is_some() { 2 } else { 1 };
        }
        let nr = if floating { n } else { 0 };
        FillScratch {
            g_twist: vec![Twist::zeros(); n],
            accel_in: vec![Twist::zeros(); n],
            joint_twist: vec![Twist::zeros(); n],
            body: vec![
                BodyConsts {
                    pose: SplatPose::new(&Pose::identity()),
                    joint_twist: [Mem4::splat(0.0); 6],
                    velocity_map: [[Mem4::splat(0.0); 6]; 6],
                    gravity: [Mem4::splat(0.0); 3],
                    h: [Mem4::splat(0.0); 3],
                    mass: Mem4::splat(0.0),
                };
                n
            ],
            dtwist: vec![[Pair::new(0.0, 0.0); 6]; n],
            dtwist4: vec![[Mem4::splat(0.0); 6]; n],
            walks,
            walk,
            root_dtwist: vec![[Twist::zeros(); ROOT_NV]; nr],
            root_dgravity: vec![[Vec3::zeros(); 3]; nr],
        }
    }
}

/// What a visit of body `i` reads that does not depend on the column, each entry in all
/// lanes, contiguous per body (one bounds check, one cache line run).
#[derive(Clone, Copy, Debug)]
struct BodyConsts {
    /// `T_{p,i}` ([`pair::SplatPose`]).
    pose: SplatPose,
    /// `S_i`.
    joint_twist: Splat6,
    /// The map `∂V ↦ ad(∂V)ᵀ G_i V_i + ad(V_i)ᵀ G_i ∂V` ([`pair::velocity_map`]).
    velocity_map: SplatMap6,
    /// Gravity in the body frame `g_i`.
    gravity: Splat3,
    /// `h = m c` and `m` of `G_i` ([`fgdyn_spatial::OriginInertia`]).
    h: Splat3,
    mass: Mem4,
}

/// The visit of body `i` by the column pairs of one or two joints (`d = ∂V_i`; lanes 0, 1 the
/// `q_j`, `q̇_j` columns, lanes 2, 3 those of `j + 1` with four lanes): its (5) and (6) terms
/// added to the columns `cq ..` of its factors `(af, wf)`; `r5_j` the extra (5) term at the
/// joint's own body.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn visit_body<L: Lane, K: Mac<L>, S: RhsSink>(
    k: K,
    rws: &mut S,
    b: &BodyConsts,
    d: &Lanes6<L>,
    r5_j: Option<&Lanes6<L>>,
    (af, wf, cq): (FactorId, FactorId, usize),
) {
    // ∂γ_i/∂q_j = Ad(T_{i,j}) ad(γ_j) A_j = ad(γ_i) ∂V_i/∂q̇_j = [0; g_i × ∂ω_i/∂q̇_j], in
    // the q lanes (from ∂ω_i of the q̇ lanes; those zero: q̇_j moves no gravity).
    let w_qd = [d[0].high_to_low(), d[1].high_to_low(), d[2].high_to_low()];
    let dg = cross(k, &load3(k, &b.gravity), &w_qd);
    // (5): ad(∂V_i) S_i (+ r5_j at i = j).
    let mut r5 = ad_of_lanes_mul(k, d, &b.joint_twist);
    if let Some(r5_j) = r5_j {
        for (x, y) in r5.iter_mut().zip(r5_j.iter()) {
            *x = x.add(*y);
        }
    }
    rws.add_lanes(k, af, cq, &r5);
    // (6): ad(∂V_i)ᵀ G_i V_i + ad(V_i)ᵀ G_i ∂V_i, + G_i ∂γ_i = [h × ∂γ; m ∂γ] for q_j.
    let r6 = map_mul(k, &b.velocity_map, d);
    let (m6, f6) = ([r6[0], r6[1], r6[2]], [r6[3], r6[4], r6[5]]);
    let m6 = add_cross(k, &m6, &load3(k, &b.h), &dg);
    let mass: L = k.load(&b.mass);
    let f6 = [
        k.mul_add(mass, dg[0], f6[0]),
        k.mul_add(mass, dg[1], f6[1]),
        k.mul_add(mass, dg[2], f6[2]),
    ];
    rws.add_lanes(k, wf, cq, &[m6[0], m6[1], m6[2], f6[0], f6[1], f6[2]]);
}

/// The start of joint `j`'s lanes at its own body, from `V_j` and `a_j`: `∂V_j/∂q_j = ad(V_j)
/// A_j`, `∂V_j/∂q̇_j = A_j`, and the extra (5) terms there, `ad(a_j) A_j` (q_j) and `ad(V_j) A_j`
/// (q̇_j). A function, not a closure, so that it is compiled with its caller's features.
#[inline(always)]
fn joint_start(fj: &FillJoint, twist: &Twist, accel_in: &Twist) -> (Pair6, Pair6) {
    let axis = screw_axis(fj);
    let w_q = ad_mul(twist, &axis);
    (pair6(&w_q, &axis), pair6(&ad_mul(accel_in, &axis), &w_q))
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
            // Field by field, in place (no copy of a whole `BodyConsts`).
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
            b.mass = Mem4::splat(f.inertia.mass);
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

    #[inline(always)]
    fn fill_rhs_body<K: Wide, S: RhsSink>(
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
        // Body i's factors, the first column of joint j's lanes.
        let at =
            |i: usize, j: usize| (g.accel_factor[i], g.wrench_factor[i], column(0, ov + j, nv));
        for w in &sc.walks {
            let j = w.j;
            let (Some(bj), Some(walk_quad), Some(walk_pair)) = (
                sc.body.get(j),
                sc.walk.get(w.quad.clone()),
                sc.walk.get(w.pair.clone()),
            ) else {
                continue;
            };
            let (d_j, r5_j) = joint_start(&fill[j], &out.twist[j], &sc.accel_in[j]);
            sc.dtwist[j] = d_j;
            visit_body::<Pair, _, _>(k, rws, bj, &d_j, Some(&r5_j), at(j, j));
            if let Some((c, bc)) = w.child.and_then(|c| Some((c, sc.body.get(c)?))) {
                // Body c = j + 1: joint j's lanes transported from j, joint c's started here;
                // then c's subtree with four lanes (4).
                let (d_c, r5_c) = joint_start(&fill[c], &out.twist[c], &sc.accel_in[c]);
                let from_j = inv_act(k, &bc.pose, &d_j);
                let zero = Pair::splat(0.0);
                let d: Lanes6<K::Quad> = std::array::from_fn(|r| k.join(from_j[r], d_c[r]));
                let r5: Lanes6<K::Quad> = std::array::from_fn(|r| k.join(zero, r5_c[r]));
                for (m, x) in sc.dtwist4[c].iter_mut().zip(d) {
                    k.store(m, x);
                }
                visit_body(k, rws, bc, &d, Some(&r5), at(c, j));
                for &(i, p) in walk_quad {
                    let (Some(b), Some(dp)) = (sc.body.get(i), sc.dtwist4.get(p)) else {
                        continue;
                    };
                    let dp: Lanes6<K::Quad> = std::array::from_fn(|r| k.load(&dp[r]));
                    let d = inv_act(k, &b.pose, &dp);
                    for (m, x) in sc.dtwist4[i].iter_mut().zip(d) {
                        k.store(m, x);
                    }
                    visit_body(k, rws, b, &d, None, at(i, j));
                }
            }
            // The rest of j's subtree, two lanes (4).
            for &(i, p) in walk_pair {
                let (Some(b), Some(dp)) = (sc.body.get(i), sc.dtwist.get(p)) else {
                    continue;
                };
                let d = inv_act(k, &b.pose, dp);
                sc.dtwist[i] = d;
                visit_body::<Pair, _, _>(k, rws, b, &d, None, at(i, j));
            }
        }
        for (j, fj) in fill.iter().enumerate() {
            let axis = screw_axis(fj);
            let cq = column(0, ov + j, nv);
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
}

#[cfg(test)]
mod tests {
    use super::FillScratch;
    use std::collections::BTreeSet;

    /// Every (joint j, body i in j's subtree) visited exactly once by the walks, each body's
    /// parent carrying the same lanes before it (j's lanes: j, then j's pair-lane bodies; both
    /// joints' lanes: j + 1, then the quad bodies), on chains, a Y, and a wide tree.
    #[test]
    fn walks_visit_every_subtree_body_once_parents_first() {
        let trees: [Vec<Option<usize>>; 4] = [
            vec![None, Some(0), Some(1), Some(2), Some(3)],
            // 0 with children 1 (and 2 below it) and 3 (and 4): 0's pair walk has a rest.
            vec![None, Some(0), Some(1), Some(0), Some(3)],
            // Two roots, a branch at 1 into 2 and 4, a branch at 5.
            vec![
                None,
                Some(0),
                Some(1),
                Some(2),
                Some(1),
                None,
                Some(5),
                Some(5),
                Some(7),
            ],
            vec![None, None, Some(1), Some(1), Some(3), Some(2)],
        ];
        for parents in &trees {
            let n = parents.len();
            let in_subtree = |j: usize, mut i: usize| loop {
                if i == j {
                    return true;
                }
                match parents[i] {
                    Some(p) => i = p,
                    None => return false,
                }
            };
            let want: BTreeSet<(usize, usize)> = (0..n)
                .flat_map(|j| {
                    (0..n)
                        .filter(move |&i| in_subtree(j, i))
                        .map(move |i| (j, i))
                })
                .collect();
            let sc = FillScratch::new(parents, false);
            let mut got = Vec::new();
            for w in &sc.walks {
                let j = w.j;
                got.push((j, j));
                let mut seen_pair = vec![j];
                if let Some(c) = w.child {
                    assert_eq!((c, parents[c]), (j + 1, Some(j)), "{parents:?}");
                    got.extend([(j, c), (c, c)]);
                    let mut seen = vec![c];
                    for &(i, p) in &sc.walk[w.quad.clone()] {
                        assert!(seen.contains(&p), "{parents:?}: quad body {i} before {p}");
                        assert_eq!(parents[i], Some(p));
                        seen.push(i);
                        got.extend([(j, i), (c, i)]);
                    }
                } else {
                    assert!(w.quad.is_empty());
                }
                for &(i, p) in &sc.walk[w.pair.clone()] {
                    assert!(seen_pair.contains(&p), "{parents:?}: body {i} before {p}");
                    assert_eq!(parents[i], Some(p));
                    seen_pair.push(i);
                    got.push((j, i));
                }
            }
            let unique: BTreeSet<_> = got.iter().copied().collect();
            assert_eq!(unique.len(), got.len(), "{parents:?}: a visit twice");
            assert_eq!(unique, want, "{parents:?}");
        }
    }
}
