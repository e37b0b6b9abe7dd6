//! Analytical derivatives of the solved values with respect to q, q̇ and the known values, from
//! the plan's own elimination.
//!
//! The unknowns `x = (V̇, F, q̈ or τ)` of one solve satisfy `A(q) x = b(q, q̇, known)` (eqs. 5–7),
//! so for any input `θ`, `A ∂x/∂θ = ∂b/∂θ − (∂A/∂θ) x`. The right-hand sides of all `3 nv` inputs
//! (`q_j`, `q̇_j`, the known `q̈_j` or `τ_j`) are written as one matrix `R` (`rows × 3 nv`, plus
//! up to three zero columns: `rhs_cols`) and solved
//! in one pass through the factorisation the solve just computed
//! ([`fgdyn_elim::Plan::solve_rhs_into`]): no new elimination, no per-column solve.
//!
//! Each factor is linearised once; with `T_{i,p}(q_i) = exp(−[A_i] q_i) T_{i,p}(0)`,
//! `∂Ad(T_{i,p})/∂q_i = −ad(A_i) Ad(T_{i,p})`, and with `S_i = A_i q̇_i`, `γ_i = [0; g_i]`,
//! `a_i = Ad(T_{i,p}) V̇_p` (the base acceleration at a root):
//!
//! * twists (4) in forward mode: `∂V_j/∂q_j = ad(V_j) A_j`, `∂V_j/∂q̇_j = A_j`,
//!   `∂γ_j/∂q_j = ad(γ_j) A_j`, and below joint `j` `∂V_i = Ad(T_{i,p}) ∂V_p` (same for `γ`);
//! * (5) of body `i`: `ad(∂V_i) S_i`, plus `ad(a_j) A_j` at `i = j` for `q_j` (the derivative of
//!   the `−Ad V̇_p` block times the solved `V̇_p`), plus `ad(V_j) A_j` at `i = j` for `q̇_j`, plus
//!   `A_j` for a known `q̈_j`;
//! * (6) of body `i`: `ad(∂V_i)ᵀ G_i V_i + ad(V_i)ᵀ G_i ∂V_i + G_i ∂γ_i`, and for `q_j` at the
//!   parent of `j` `Ad(T_{j,p})ᵀ ad(A_j)ᵀ F_j` (the derivative of the `Adᵀ` block times `F_j`);
//! * (7): `1` for a known `τ_j`.
//!
//! Columns of `q_j` and `q̇_j` are non-zero only on the subtree of joint `j`: the fill records
//! this pattern once per workspace (the same code writing through a `PatternSink`) and
//! [`fgdyn_elim::Plan::set_rhs_sparsity`] skips the structural zeros in every later call. The
//! matrix's columns are the q, q̇ pairs of the entries, then the known values (`column`), so
//! that the columns of a body's ancestors form few runs. The closure terms
//! (below) are not pruned by subtrees: their factors are marked in every q and q̇ column
//! (`closure_pattern`).
//!
//! **Floating base** ("link 0", [`fgdyn_model::floating`]). With `nv = 6 + n` every matrix is
//! `nv × nv`, the root joint's 6 entries first in Pinocchio's order (rows `τ_root = [f; m]` where
//! q̈_root is given, `q̈_root = [v̇; ω̇]` where τ_root is given). Its q columns are the tangent
//! `dq_root = [dv; dω]` of `q ⊕ dq` ([`fgdyn_model::Robot::integrate`], Pinocchio's
//! `integrate`): `T_{w,0} → T_{w,0} exp(ξ)`, `ξ = [dω; dv]` in the base frame, so the root is a
//! 6-DoF joint from the world with `T_{0,w} → exp(−ξ) T_{0,w}`. The base twist `V_0 = q̇_root`
//! and `V̇_0` are body quantities and do not move with the pose; the joint transforms below the
//! base are relative to it and do not either; only gravity in the base frame,
//! `γ_0 = [0; R_0ᵀ g]`, does:
//!
//! * root q columns (`dω_a`, a = 0..3, columns 3..6): `∂γ_0 = ad(γ_0) [e_a; 0] = [0; g_0 × e_a]`,
//!   `∂γ_i = Ad(T_{i,p}) ∂γ_p` for every body; the base's (6) gets `G_0 ∂γ_0`, every body's (6)
//!   `G_i ∂γ_i`. The `dv` columns 0..3 are zero (uniform gravity: translation changes nothing);
//! * root q̇ columns (`e` = the unit twist of entry c of `[v; ω]`): `∂V_0 = e`, `∂V_i = Ad(T_{i,p})
//!   ∂V_p`; (5) of every body `ad(∂V_i) S_i`, (6) of every body and of the base `ad(∂V_i)ᵀ G_i V_i +
//!   ad(V_i)ᵀ G_i ∂V_i`;
//! * root known columns: q̈_root given, `∂V̇_0 = e`: `+Ad(T_{c,0}) e` in the (5) of each child `c`
//!   of the base (on the right there), `−G_0 e` in the base's (6); τ_root given: `+e` (as the
//!   wrench `[m; f]` of `[f; m]`) in the base's (6);
//! * joint columns as for a fixed base, with `a_j = Ad(T_{j,0}) V̇_0` (given or solved) for a
//!   child of the base and the `Ad(T_{j,0})ᵀ ad(A_j)ᵀ F_j` term in the base's (6).
//!
//! External wrenches are held fixed in the body frames (a world-frame wrench converted at `q` is
//! not differentiated with respect to the pose).
//!
//! Scope: trees with a fixed or floating base, every known/unknown choice with exactly one of q̈,
//! τ given per joint (the root's 6 entries one choice), every ordering: substitution and LU
//! pivots (the named orderings, and every ordering of a fixed base) and the hard-row QR steps
//! of the generic orderings on a floating base are all replayed by `solve_rhs_into` (checked
//! against Pinocchio under all 8 orderings in `tests/derivatives.rs`).
//!
//! **Closures** ([`closures`]): rigid contacts (forward dynamics with contacts, and inverse
//! dynamics with contacts, the root's q̈ and τ both given, its rows then zero) and closed loops
//! between bodies add the linearisations of their factors to the same right-hand sides; the
//! loop wrenches' rows (contact wrenches included) are [`Derivatives::d_loop_wrench_d_q`] etc.
//! Rigid contacts leave every coordinate independent (they hold accelerations, not poses);
//! loops between bodies turn the partial derivatives into total ones along the independent
//! coordinates, the dependent ones following the closures ([`loop_total`]). Redundant actuation
//! (soft rows) and loop problems with more given accelerations than the mobility are solved
//! through the differentiated optimality system instead of the replay ([`min_norm`]).

use super::{elim_err, get_vec6, BaseFill, DynamicsPlan, FillJoint, Input, Output, Workspace};
use crate::DynamicsError;
use fgdyn_elim::RhsWorkspace;
use fgdyn_model::floating::{self, ROOT_NV};
use fgdyn_spatial::{Pose, Twist, Vec3};
use nalgebra::DMatrix;

#[cfg(test)]
mod closure_tests;
mod closures;
mod fill;
mod lanes;
mod loop_total;
mod min_norm;
#[cfg(test)]
mod min_norm_tests;
mod pair;
mod quad;

use fill::{Assign, FillScratch, PatternSink};
pub(crate) use lanes::DerivativeLanes;

/// The Jacobians of one solve: row `i` is the solved value of entry `i` of `q̇` in `info` order
/// (τ_i where q̈_i is known, q̈_i where τ_i is known), column `j` the input of entry `j`; `nv × nv`
/// (`nv = n`, or `6 + n` with a floating base: the root joint's 6 entries first, in Pinocchio's
/// order — rows `[f; m]` or `[v̇; ω̇]`, q columns the tangent `[dv; dω]` of `q ⊕ dq`, q̇ columns
/// `[v; ω]`, known columns `[v̇; ω̇]` or `[f; m]`; see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Derivatives {
    /// ∂solved/∂q (`nv × nv`, in the tangent space for a floating base).
    pub d_solved_d_q: DMatrix<f64>,
    /// ∂solved/∂q̇ (`nv × nv`).
    pub d_solved_d_qd: DMatrix<f64>,
    /// ∂solved/∂known (`nv × nv`; column `j` is q̈_j or τ_j, whichever is known): the joint-space
    /// inertia `M` for inverse dynamics, `M⁻¹` for forward dynamics.
    pub d_solved_d_known: DMatrix<f64>,
    /// The columns of `d_solved_d_q` and `d_solved_d_qd` that are independent coordinates
    /// (every one, `0..nv`, without loops between bodies; with them the others are zero
    /// columns: the dependent coordinates follow the closures, see the module docs).
    pub independent: Vec<usize>,
    /// ∂Floop/∂q of every loop (contacts included): `6 × loops` rows, loop `k`'s wrench
    /// `[m; f]` about `C_k` in `C_k`'s axes (as [`Output::loop_wrench`]); empty for a tree.
    pub d_loop_wrench_d_q: DMatrix<f64>,
    /// ∂Floop/∂q̇ (`6 × loops` rows).
    pub d_loop_wrench_d_qd: DMatrix<f64>,
    /// ∂Floop/∂known (`6 × loops` rows).
    pub d_loop_wrench_d_known: DMatrix<f64>,
}

impl Derivatives {
    /// Zero matrices for `n` entries of q̇ ([`fgdyn_model::Robot::nv`]).
    pub fn new(n: usize) -> Derivatives {
        Derivatives {
            d_solved_d_q: DMatrix::zeros(n, n),
            d_solved_d_qd: DMatrix::zeros(n, n),
            d_solved_d_known: DMatrix::zeros(n, n),
            independent: (0..n).collect(),
            d_loop_wrench_d_q: DMatrix::zeros(0, n),
            d_loop_wrench_d_qd: DMatrix::zeros(0, n),
            d_loop_wrench_d_known: DMatrix::zeros(0, n),
        }
    }
}

/// Buffers of [`DynamicsPlan::derivatives_into`] (made by
/// [`DynamicsPlan::new_derivative_workspace`]): the solve's workspace, which keeps its
/// eliminated factors, and the `3 nv` right-hand sides.
#[derive(Clone, Debug)]
pub struct DerivativeWorkspace {
    ws: Workspace,
    rhs: RhsWorkspace,
    sc: FillScratch,
    closures: closures::ClosureWorkspace,
    /// The fill assigns its pattern (`DynamicsPlan::fill_assigns`, and no entry written twice
    /// when the pattern was recorded).
    assigns: bool,
    /// The plan's structural answers, once: `check_derivative_problem` passed, `needs_kkt`,
    /// `mirrored_known`, and whether a closure constrains q (`closures::constrains_q`).
    problem_ok: bool,
    kkt: bool,
    mirrored: Option<bool>,
    q_closures: bool,
}

/// The floating base's state in the fill: its layout, `V_0`, `V̇_0` and `γ_0`.
type BaseState<'a> = (&'a BaseFill, Twist, Twist, Twist);

/// The known columns `j` of row `i` the replay computes, of `nv`: all, or with
/// [`DynamicsPlan::mirrored_known`] `Some(true)` `j ≤ i`, `Some(false)` `j ≥ i`.
fn known_cols(mirrored: Option<bool>, i: usize, nv: usize) -> std::ops::Range<usize> {
    match mirrored {
        None => 0..nv,
        Some(true) => 0..i + 1,
        Some(false) => i..nv,
    }
}

/// The q and q̇ columns of the solution rows `rows[..]` (a multiple of four; their rows of the
/// `nv × nv` column-major matrices start at `ov`) from the solution `x` (`k` columns per row, the
/// q, q̇ pairs first: `column`), four rows at a time, so that each column gets four adjacent
/// entries.
fn read_pair_columns4(
    x: &[f64],
    k: usize,
    nv: usize,
    ov: usize,
    rows: &[[usize; 3]],
    dq: &mut [f64],
    dqd: &mut [f64],
) {
    for (g, quad) in rows.chunks_exact(4).enumerate() {
        let src: [&[f64]; 4] = std::array::from_fn(|t| &x[quad[t][2] * k..][..2 * nv]);
        let row = ov + 4 * g;
        for c in 0..nv {
            let (q, qd) = (&mut dq[c * nv + row..][..4], &mut dqd[c * nv + row..][..4]);
            for t in 0..4 {
                q[t] = src[t][2 * c];
                qd[t] = src[t][2 * c + 1];
            }
        }
    }
}

/// The right-hand sides' column count for `nv` inputs: the `3 nv` columns of [`column`],
/// rounded up to a multiple of four, so that the replay's runs (widened to whole groups of
/// four columns, [`fgdyn_elim::Plan::set_rhs_sparsity`]) end in a whole four-column register;
/// the extra columns are in no pattern (zero) and not read.
pub(super) fn rhs_cols(nv: usize) -> usize {
    (3 * nv).next_multiple_of(4)
}

/// The column of input `entry` (of q̇, in `info` order, `nv` entries) of one kind (`0` q, `1`
/// q̇, `2` the known value) in the right-hand-side matrix: the q and q̇ columns of one entry side
/// by side (`2 entry`, `2 entry + 1`: the fill writes them as pairs), the known values after
/// them (`2 nv + entry`). So the columns of a chain of consecutive entries — a body's
/// ancestors, a joint's subtree — form one run of q, q̇ pairs and one of known values (the
/// known columns enter only at the factors of their own joint).
#[inline(always)]
fn column(kind: usize, entry: usize, nv: usize) -> usize {
    if kind < 2 {
        2 * entry + kind
    } else {
        2 * nv + entry
    }
}

impl DerivativeWorkspace {
    /// Multiply-adds of the multi-right-hand-side pass of one call (`3 nv` columns, structural
    /// zeros skipped).
    pub fn rhs_flops(&self) -> u64 {
        self.rhs.flops()
    }
}

impl DynamicsPlan {
    /// Zero [`Derivatives`] shaped for this plan (`nv × nv`, and the loop wrenches' `6 × loops`
    /// rows), so that [`DynamicsPlan::derivatives_into`] allocates nothing from its first call.
    pub fn new_derivatives(&self) -> Derivatives {
        let nv = self.graph.robot.nv();
        let rows = 6 * self.graph.loops.len();
        Derivatives {
            d_loop_wrench_d_q: DMatrix::zeros(rows, nv),
            d_loop_wrench_d_qd: DMatrix::zeros(rows, nv),
            d_loop_wrench_d_known: DMatrix::zeros(rows, nv),
            ..Derivatives::new(nv)
        }
    }

    /// Buffers for [`DynamicsPlan::derivatives_into`].
    ///
    /// The structural pattern of the right-hand sides (the columns of `q_j` and `q̇_j` live on
    /// the subtree of joint `j`, a known value's on one factor) is recorded here once, by the
    /// fill itself, and handed to [`fgdyn_elim::Plan::set_rhs_sparsity`], so that every call
    /// skips the structural zeros.
    pub fn new_derivative_workspace(&self) -> DerivativeWorkspace {
        let (n, nv) = (self.graph.robot.dof(), self.graph.robot.nv());
        let parents: Vec<Option<usize>> = self.layout.fill.iter().map(|f| f.parent).collect();
        let mut ws = self.new_workspace();
        ws.elim.set_keep_factors(true);
        // Each fill keeps the joint transforms here, for the right-hand sides.
        ws.parent_T_body = vec![Pose::identity(); n];
        let mut dws = DerivativeWorkspace {
            ws,
            rhs: self.plan.new_rhs_workspace(rhs_cols(nv)),
            sc: FillScratch::new(&parents, self.graph.base.is_some()),
            closures: closures::ClosureWorkspace::default(),
            assigns: false,
            problem_ok: self.check_derivative_problem().is_ok(),
            kkt: self.needs_kkt(),
            mirrored: self.mirrored_known(),
            q_closures: self.graph.loops.iter().any(closures::constrains_q),
        };
        // The closure buffers, sized once here (a call allocates nothing).
        self.shape_closure_workspace(&mut dws);
        // The pattern: the fill at rest (its writes depend on the structure only).
        let out = self.new_output();
        let base = self
            .layout
            .base
            .as_ref()
            .map(|b| (b, Twist::zeros(), Twist::zeros(), Twist::zeros()));
        let mut pattern = PatternSink::new(self.graph.graph.num_factors(), rhs_cols(nv));
        // The minimum-norm problems solve their own dense system (`min_norm.rs`), which reads
        // every column of the right-hand sides: no pattern for them.
        if dws.problem_ok && !dws.kkt {
            self.fill_rhs(&mut dws.sc, &dws.ws, &out, base.as_ref(), &mut pattern);
            // The structural argument of `fill_assigns`, checked on the fill itself: an entry
            // written twice keeps the fill adding.
            dws.assigns = self.fill_assigns() && !pattern.rewritten;
            self.closure_pattern(&mut pattern.written);
            // Same plan, same graph: the shapes agree.
            let _ = self.plan.set_rhs_sparsity(&mut dws.rhs, &pattern.written);
            let _ = self
                .plan
                .set_rhs_solution_columns(&mut dws.rhs, &self.derivative_entries_read());
        }
        dws
    }

    /// Whether the fill writes every entry of its pattern exactly once, so that it assigns
    /// instead of adding and only what a replay leaves outside the pattern is cleared
    /// ([`fgdyn_elim::RhsWorkspace::clear_rhs_gained`]): trees with a fixed base, where the
    /// argument below holds (the root's fill and the closures' terms keep adding, after the
    /// clearing of the whole pattern). On such a tree each
    /// (joint, subtree body) pair is visited once (`walks_visit_every_subtree_body_once…`) and
    /// writes its own columns of that body's (5) and (6); the `Adᵀ` term of joint `j` is the
    /// only write to the `q_j` column of its parent's (6) (the parent is not in `j`'s subtree),
    /// and the known column of `j` is written once. The workspace checks the "once" on the fill
    /// itself when it records the pattern (`PatternSink::rewritten`: an entry written twice keeps
    /// the fill adding), and debug builds poison the pattern before each fill (NaN), so that a
    /// missed entry shows in every derivative test.
    pub(super) fn fill_assigns(&self) -> bool {
        self.fixed_base_tree()
    }

    /// A tree with a fixed base, no loops and no KKT step (`needs_kkt`): where the fill assigns
    /// (`fill_assigns`) and the known block is symmetric (`mirrored_known`).
    fn fixed_base_tree(&self) -> bool {
        let g = &self.graph;
        g.base.is_none() && g.loops.is_empty() && !self.needs_kkt()
    }

    /// Whether the Jacobian with respect to the known values is symmetric — the inertia `M`
    /// of a tree's inverse dynamics (every q̈ given), `M⁻¹` of its forward dynamics (every τ
    /// given), a fixed base and no loops — and so computed on one triangle and mirrored:
    /// `Some(true)` the entries `(i, j)` with `j ≤ i` (inverse dynamics: a wrench `F_i` then
    /// carries the known columns of its ancestors only, not those of its subtree),
    /// `Some(false)` those with `j ≥ i` (forward: `V̇_i` carries those of its subtree and
    /// later joints only), `None` not symmetric (every entry computed).
    fn mirrored_known(&self) -> Option<bool> {
        let joints = &self.graph.problem.joints;
        if !self.fixed_base_tree() {
            return None;
        }
        if joints.iter().all(|j| j.qdd_known() && !j.tau_known()) {
            Some(true)
        } else if joints.iter().all(|j| j.tau_known() && !j.qdd_known()) {
            Some(false)
        } else {
            None
        }
    }

    /// The entries of the multi-right-hand-side solution that
    /// [`DynamicsPlan::derivatives_into`] reads (per scalar of the flat solution, its columns;
    /// none for a row not read): every column of the rows of `derivative_rows_read`, except
    /// the known columns of the mirrored triangle ([`DynamicsPlan::mirrored_known`]).
    fn derivative_entries_read(&self) -> Vec<Vec<bool>> {
        let nv = self.graph.robot.nv();
        let mut read: Vec<Vec<bool>> = self
            .derivative_rows_read()
            .into_iter()
            .map(|r| {
                if r {
                    vec![true; rhs_cols(nv)]
                } else {
                    Vec::new()
                }
            })
            .collect();
        if let Some(m) = self.mirrored_known() {
            for (i, &[_, _, s]) in self.layout.solution.iter().enumerate() {
                let cols = known_cols(Some(m), i, nv);
                for j in 0..nv {
                    read[s][column(2, j, nv)] = cols.contains(&j);
                }
            }
        }
        read
    }

    /// The rows of the multi-right-hand-side solution that [`DynamicsPlan::derivatives_into`]
    /// reads (per scalar of the flat solution): the solved q̈ or τ of every joint, the root's
    /// six, the loop wrenches. Back-substitution computes no other (`set_rhs_solution_rows`).
    fn derivative_rows_read(&self) -> Vec<bool> {
        let g = &self.graph;
        let mut read = vec![false; g.graph.solution_len()];
        for &[_, _, s] in &self.layout.solution {
            read[s] = true;
        }
        if let Some(b) = &self.layout.base {
            if let Some(s) = b.solution[0].or(b.solution[1]) {
                read[s..s + ROOT_NV].fill(true);
            }
        }
        for l in &g.loops {
            let o = g.graph.var_offset(l.wrench);
            read[o..o + g.graph.var_dim(l.wrench)].fill(true);
        }
        read
    }

    /// Solves one state like [`DynamicsPlan::solve_into`] and writes the Jacobians of the
    /// solved values with respect to q, q̇ and the known values into `d`. Allocates nothing.
    ///
    /// ```
    /// use fgdyn_dynamics::{Derivatives, DynamicsGraph, Input, Known, Ordering, Output};
    /// let robot = fgdyn_model::Robot::from_urdf_file(
    ///     concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/rrr.urdf")).unwrap();
    /// let inverse = DynamicsGraph::new(&robot, &[Known::Qdd; 3]).unwrap().plan(&Ordering::Rnea).unwrap();
    /// let forward = DynamicsGraph::new(&robot, &[Known::Tau; 3]).unwrap().plan(&Ordering::Aba).unwrap();
    /// let (q, qd, qdd) = ([0.1, 0.2, 0.3], [0.5, -0.5, 1.0], [1.0, 2.0, 3.0]);
    /// let (mut dws, mut out, mut d) = (inverse.new_derivative_workspace(), Output::new(3), Derivatives::new(3));
    /// inverse.derivatives_into(&mut dws, &Input::new(&q, &qd, &qdd, &[0.0; 3]), &mut out, &mut d).unwrap();
    /// let m = d.d_solved_d_known.clone(); // ∂τ/∂q̈ = M
    /// let (_, fd) = forward.derivatives(&Input::new(&q, &qd, &[0.0; 3], &out.tau)).unwrap();
    /// // ∂q̈/∂τ = M⁻¹
    /// assert!((m * fd.d_solved_d_known - nalgebra::DMatrix::identity(3, 3)).amax() < 1e-9);
    /// ```
    pub fn derivatives_into(
        &self,
        dws: &mut DerivativeWorkspace,
        input: &Input,
        out: &mut Output,
        d: &mut Derivatives,
    ) -> Result<(), DynamicsError> {
        if !dws.problem_ok {
            self.check_derivative_problem()?;
        }
        // Rejects a workspace of another plan (whose structural answers are not ours).
        self.solve_into(&mut dws.ws, input, out)?;
        self.derivatives_of_solve(dws, input, out, d)
    }

    /// The derivatives of the state `input` that `dws.ws` holds solved, with its output
    /// `out` ([`DynamicsPlan::derivatives_into`] after its solve; a lane batch's states after
    /// their lanes were split into solve workspaces, `lanes.rs`). The derivative problem was
    /// checked.
    pub(super) fn derivatives_of_solve(
        &self,
        dws: &mut DerivativeWorkspace,
        input: &Input,
        out: &Output,
        d: &mut Derivatives,
    ) -> Result<(), DynamicsError> {
        let g = &self.graph;
        let (kkt, mirrored, q_closures) = (dws.kkt, dws.mirrored, dws.q_closures);
        let robot = &g.robot;
        let nv = robot.nv();
        let ov = if g.base.is_some() { ROOT_NV } else { 0 };
        let k = rhs_cols(nv);
        if d.d_solved_d_q.shape() != (nv, nv)
            || d.d_solved_d_qd.shape() != (nv, nv)
            || d.d_solved_d_known.shape() != (nv, nv)
        {
            *d = Derivatives::new(nv);
        }
        // The floating base: V_0 = q̇_root, V̇_0 (given or solved), γ_0 = [0; R_0ᵀ g].
        let base = match &self.layout.base {
            None => None,
            Some(b) => {
                let (world_T_base, _) = robot.split_q(input.q)?;
                let vdot = match b.solution[0] {
                    Some(o) => get_vec6(&dws.ws.solution[o..]),
                    None => floating::twist_from_v(&input.qdd[..ROOT_NV]),
                };
                let v = floating::twist_from_v(&input.qd[..ROOT_NV]);
                let gamma = gravity_twist(&world_T_base.rot.tr_mul(&input.gravity));
                Some((b, v, vdot, gamma))
            }
        };
        let vdot_root = base.as_ref().map_or(input.base_accel, |b| b.2);
        // Per body: the joint transform (the solve's), G V, S = A q̇ and a = Ad V̇_p.
        let sc = &mut dws.sc;
        self.prepare_fill(sc, &dws.ws, &input.qd[ov..], out, &vdot_root);
        let rws = &mut dws.rhs;
        if dws.assigns {
            rws.clear_rhs_gained();
            self.fill_rhs(sc, &dws.ws, out, base.as_ref(), &mut Assign(rws));
        } else {
            rws.clear_rhs();
            self.fill_rhs(sc, &dws.ws, out, base.as_ref(), rws);
        }
        if !g.loops.is_empty() {
            self.add_closure_rhs(dws, input, out)?;
        }
        let x = if kkt {
            // Redundant actuation, surplus given accelerations: min_norm.rs.
            self.solve_rhs_kkt(dws, d)?
        } else {
            let rws = &mut dws.rhs;
            self.plan
                .solve_rhs_into(&dws.ws.values, &dws.ws.elim, rws)
                .map_err(|e| elim_err(g, "derivatives", e))?;
            rws.solution()
        };
        self.read_loop_rows(x, d);
        // A symmetric known block is computed on one triangle (`mirrored_known`): row `i`
        // holds the known columns `known_cols(i)`, each written to its transpose too.
        // Column-major `nv × nv`: entry (row, c) at `c·nv + row`.
        let (dq, dqd, dk) = (
            d.d_solved_d_q.as_mut_slice(),
            d.d_solved_d_qd.as_mut_slice(),
            d.d_solved_d_known.as_mut_slice(),
        );
        // The q and q̇ columns four rows at a time (four adjacent entries of each column).
        let rows = &self.layout.solution;
        let quads = rows.len() / 4 * 4;
        read_pair_columns4(x, k, nv, ov, &rows[..quads], dq, dqd);
        let mut put_row = |row: usize, s: usize, known: std::ops::Range<usize>, pairs: bool| {
            let src = &x[s * k..(s + 1) * k];
            let (pair_src, known_src) = src.split_at(2 * nv);
            if pairs {
                for (c, qqd) in pair_src.chunks_exact(2).enumerate() {
                    dq[c * nv + row] = qqd[0];
                    dqd[c * nv + row] = qqd[1];
                }
            }
            for c in known {
                // Mirrored: the entry and its transpose (the same value when every entry is
                // computed: the diagonal, or written again by its own row).
                dk[c * nv + row] = known_src[c];
                if mirrored.is_some() {
                    dk[row * nv + c] = known_src[c];
                }
            }
        };
        for (i, &[_, _, s]) in rows.iter().enumerate() {
            put_row(ov + i, s, known_cols(mirrored, ov + i, nv), i >= quads);
        }
        if let Some((b, ..)) = &base {
            // q̈_root = [v̇; ω̇] of V̇_0 (root τ given) or τ_root = [f; m] of F_0 (root q̈ given).
            let [accel, wrench] = b.solution;
            if let Some(s) = accel.or(wrench) {
                for r in 0..ROOT_NV {
                    put_row(r, s + (r + ROOT_NV / 2) % ROOT_NV, 0..nv, true);
                }
            }
        }
        if kkt {
            self.zero_passive_rows(d);
        }
        if q_closures {
            self.total_loop_derivatives(&mut dws.closures, d)?;
        } else {
            // Every coordinate (no allocation: `Derivatives::new(nv)` holds nv of them).
            d.independent.clear();
            d.independent.extend(0..nv);
        }
        for m in [&d.d_solved_d_q, &d.d_solved_d_qd, &d.d_solved_d_known] {
            // One branch-free pass over the contiguous storage; the search only on failure.
            let entries = m.as_slice();
            if all_finite(entries) {
                continue;
            }
            if let Some(e) = entries.iter().position(|v| !v.is_finite()) {
                // No non-finite value stays in the replay's blocks for the next call.
                dws.rhs.reset();
                // Column-major: entry e is row e % nv.
                return Err(DynamicsError::Overflow {
                    what: "a derivative",
                    joint: g.layout_name(e % nv).to_string(),
                    value: entries[e],
                });
            }
        }
        Ok(())
    }

    /// Solves one state and returns it with its derivatives (allocating the buffers). See
    /// [`DynamicsPlan::derivatives_into`].
    pub fn derivatives(&self, input: &Input) -> Result<(Output, Derivatives), DynamicsError> {
        let mut dws = self.new_derivative_workspace();
        let (mut out, mut d) = (self.new_output(), Derivatives::new(self.graph.robot.nv()));
        self.derivatives_into(&mut dws, input, &mut out, &mut d)?;
        Ok((out, d))
    }
}

/// Whether every entry of `v` is finite: `x · 0` is `0` for a finite `x` and NaN otherwise, summed
/// in four independent lanes (vectorised; no branch per entry).
#[inline]
fn all_finite(v: &[f64]) -> bool {
    let mut acc = [0.0; 4];
    let chunks = v.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for (a, x) in acc.iter_mut().zip(c) {
            *a += x * 0.0;
        }
    }
    for x in rest {
        acc[0] += x * 0.0;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) == 0.0
}

/// The screw axis `A_i = [A_ω; A_v]` of joint `i`.
#[inline(always)]
fn screw_axis(f: &FillJoint) -> Twist {
    Twist::new(
        f.axis_ang.x,
        f.axis_ang.y,
        f.axis_ang.z,
        f.axis_lin.x,
        f.axis_lin.y,
        f.axis_lin.z,
    )
}

/// `γ = [0; g]`: gravity as a twist acceleration.
#[inline(always)]
fn gravity_twist(g: &Vec3) -> Twist {
    Twist::new(0.0, 0.0, 0.0, g.x, g.y, g.z)
}

#[cfg(test)]
mod assign_tests {
    use crate::{DynamicsGraph, Known, Ordering};
    use fgdyn_model::Robot;
    use fgdyn_testdata::reference_dir;

    /// The fill assigns — the structural rule `fill_assigns` and, recorded with the pattern,
    /// no entry written twice — on fixed-base trees (UR5, Panda and the branching Talos;
    /// inverse, forward and hybrid; every named ordering), and keeps adding on a floating base.
    #[test]
    fn the_fill_assigns_on_fixed_base_trees_and_adds_on_a_floating_base() {
        let models = reference_dir().join("models");
        for (name, floating) in [
            ("ur5.urdf", false),
            ("panda.urdf", false),
            ("talos_reduced.urdf", false),
            ("solo12.urdf", true),
        ] {
            let mut robot = Robot::from_urdf_file(models.join(name)).unwrap();
            if floating {
                robot = robot.with_floating_base();
            }
            let entries = robot.dof() + usize::from(floating);
            let hybrid: Vec<Known> = (0..entries)
                .map(|i| if i % 2 == 0 { Known::Qdd } else { Known::Tau })
                .collect();
            for known in [vec![Known::Qdd; entries], vec![Known::Tau; entries], hybrid] {
                let mut planned = 0;
                for ordering in [Ordering::Rnea, Ordering::Aba, Ordering::Crba] {
                    let Ok(plan) = DynamicsGraph::new(&robot, &known).unwrap().plan(&ordering)
                    else {
                        continue;
                    };
                    let dws = plan.new_derivative_workspace();
                    assert_eq!(dws.assigns, !floating, "{name} {}", ordering.name());
                    planned += 1;
                }
                assert!(planned > 0, "{name}: no ordering planned");
            }
        }
    }
}
