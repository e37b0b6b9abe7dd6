//! Symbolic elimination: the [`Plan`].
//!
//! Eliminating variable `x` (dimension `d`) gathers every remaining factor that touches it
//! (original factors and those produced by earlier steps), `r_h` hard and `r_s` soft rows in
//! total, and produces a conditional `x = c − Σ_k K_k s_k` on the separator `s` plus new
//! factors on the separator with `r − d` rows in total. The plan fixes, once, which pivot
//! method every step uses, where every intermediate matrix lives in the workspace arena and
//! which columns move where, so that [`Plan::solve_into`] runs with no allocation and no
//! look-ups.
//!
//! Pivot methods, in order of preference (see [`PivotMethod`]):
//! 1. **Substitution** — a gathered hard factor has an identity / negative identity block on
//!    `x`: it *is* the conditional (`x = ±(b − Σ A_s s)`), which is substituted into the other
//!    gathered factors. No factorisation; each other factor keeps its own rows and becomes a
//!    factor on its own variables plus the pivot's separator, so structure (and identity
//!    blocks on other variables) is preserved.
//! 2. **Dense LU** — a gathered hard factor has exactly `d` rows: LU with partial pivoting of
//!    its `x` block, then substitution into the stacked other rows. Falls back to QR at run
//!    time if the block is numerically singular (same output layout).
//! 3. **QR** — Householder QR of the stacked hard rows on the `x` columns (`r_h ≥ d`); soft
//!    rows receive `x` by substitution.
//! 4. **Null-space QR** — fewer hard rows than `d`: an LQ factorisation of the hard rows fixes
//!    `x` in their row space, the soft rows determine the rest by QR (constrained least
//!    squares); the remaining `r_s − (d − r_h)` soft rows go on as a soft factor.
//!
//! Unlike GTSAM, a separator factor with zero rows is not created, and produced factors keep
//! precise structure: a substituted factor only gains the pivot's separator, and the hard
//! rows left by a stacked step only involve the hard factors' variables. Consequently the
//! Bayes net need not be chordal (a conditional's parents may share no later factor), and a
//! clique's separator need not be contained in its parent clique; back-substitution follows
//! the Bayes net in reverse elimination order and is unaffected.
//!
//! Known limitation: the split between hard and soft directions is structural
//! (`min(r_h, d)` directions from the hard rows). If gathered hard rows are structurally
//! sufficient but numerically rank deficient on the frontal (e.g. rank-one blocks created by
//! substitution through a lower-dimensional variable) the step reports
//! [`ElimError::RankDeficient`] even when soft rows could determine the rest; another
//! ordering usually avoids it. Hard-only square systems are not affected: the gathered rows
//! are all rows touching the frontal, so their rank is full whenever the system is regular.

use crate::graph::{BlockKind, FactorId, FactorKind, Graph, VarId};
use crate::ordering::Ordering;
use crate::ElimError;
use std::collections::BTreeSet;

/// Options of [`Plan::with_options`] (mostly for tests and benchmarks).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlanOptions {
    /// Use identity blocks as substitution pivots (default true).
    pub substitution: bool,
    /// Use square hard factors as dense LU pivots (default true).
    pub dense_lu: bool,
    /// Run plans made only of substitution and dense-LU steps with the compiled executor
    /// (fixed-size block kernels, copy-on-write blocks; default true). Off, every solve uses
    /// the general executor — for tests that compare the two.
    pub compiled: bool,
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            substitution: true,
            dense_lu: true,
            compiled: true,
        }
    }
}

/// Where a factor of the plan comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FactorOrigin {
    /// A factor of the graph.
    Original(FactorId),
    /// Produced by step `k` (the elimination of `plan.ordering()[k]`).
    Step(usize),
}

/// A factor of the plan: original (indices `0 .. graph.num_factors()`, same numbering as
/// [`FactorId`]) or produced by an elimination step.
#[derive(Debug, Clone)]
pub struct FactorInfo {
    /// Hard or soft rows.
    pub kind: FactorKind,
    /// Number of rows.
    pub rows: usize,
    /// Variables, in column order (empty for a leftover factor).
    pub vars: Vec<VarId>,
    /// Structural kind of each block.
    pub block_kinds: Vec<BlockKind>,
    /// Where it comes from.
    pub origin: FactorOrigin,
    /// The plan factors this one was computed from (empty for an original factor): the source
    /// and the pivot of a substitution, every gathered factor of a stacked step. Kept instead
    /// of the variables of all original ancestors, which grow with the depth of the
    /// elimination (quadratic memory on long chains); [`Plan::factor_sources`] walks them.
    pub derived_from: Vec<usize>,
    /// The multiplier of a constraint ([`Graph::mark_constraint`]) or of a factor one was
    /// substituted into: its preferred dense-LU pivot, and a last resort for other variables.
    pub constraint: Option<VarId>,
    pub(crate) offset: usize,
    pub(crate) col_of: Vec<usize>,
    pub(crate) cols: usize,
    /// Arena slots of the magnitude of each block (in `vars` order): an upper bound on the
    /// absolute values of the original coefficients and products its entries were summed
    /// from, the scale against which pivots are judged (see [`crate::PIVOT_TOL`]).
    pub(crate) mag_off: usize,
}

impl FactorInfo {
    fn col(&self, v: VarId) -> Option<(usize, BlockKind)> {
        self.vars
            .iter()
            .position(|&w| w == v)
            .map(|k| (self.col_of[k], self.block_kinds[k]))
    }
}

/// How a step determines its frontal variable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PivotMethod {
    /// Read from the hard factor `factor` with a `sign · I` block on the frontal, then
    /// substituted into the other gathered factors.
    Substitution {
        /// Plan factor index of the pivot.
        factor: usize,
        /// `+1` for an identity block, `−1` for a negative identity.
        sign: f64,
    },
    /// LU with partial pivoting of the square block of hard factor `factor`.
    DenseLu {
        /// Plan factor index of the pivot.
        factor: usize,
    },
    /// Householder QR of the stacked hard rows.
    Qr,
    /// Null-space method: hard rows (fewer than the dimension) then QR of the soft rows.
    NullSpaceQr,
}

impl PivotMethod {
    /// Short name for printing.
    pub fn name(&self) -> &'static str {
        match self {
            PivotMethod::Substitution { .. } => "substitution",
            PivotMethod::DenseLu { .. } => "dense-lu",
            PivotMethod::Qr => "qr",
            PivotMethod::NullSpaceQr => "null-space-qr",
        }
    }
}

/// A Gaussian conditional `frontal = c − Σ_k K_k parents_k`, stored in gain form.
#[derive(Debug, Clone)]
pub struct Conditional {
    /// The eliminated variable.
    pub frontal: VarId,
    /// Its separator (parents), in the conditional's column order: sorted by elimination
    /// position, except that for stacked steps with soft rows the variables of the hard
    /// factors come first.
    pub parents: Vec<VarId>,
    pub(crate) offset: usize,
    pub(crate) dim: usize,
    pub(crate) frontal_offset: usize,
    /// Solution index of every scalar parent column.
    pub(crate) parent_cols: Vec<usize>,
}

/// One elimination step, as executed by the numeric phase.
#[derive(Debug, Clone)]
pub struct Step {
    /// The variable eliminated.
    pub variable: VarId,
    /// Plan factors gathered (indices into [`Plan::factors`]).
    pub gathered: Vec<usize>,
    /// Hard rows gathered.
    pub hard_rows: usize,
    /// Soft rows gathered.
    pub soft_rows: usize,
    /// The pivot method.
    pub method: PivotMethod,
    /// Plan factors produced (on the separator, or leftovers with no variable).
    pub produced: Vec<usize>,
    /// Multiply-adds of this step, back-substitution included.
    pub flops: u64,
    pub(crate) num: NumStep,
}

#[derive(Debug, Clone)]
pub(crate) struct Target {
    pub(crate) src: usize,
    pub(crate) dst: usize,
    /// `Some(sign)` if the target's block on the frontal is `sign · I`.
    pub(crate) ax: Option<f64>,
    pub(crate) xcol: usize,
    pub(crate) copies: Vec<(usize, usize)>,
    pub(crate) updates: Vec<(usize, usize)>,
    /// Per block of the destination: (its magnitude slot, the source's slot of the same
    /// variable, the index of the variable among the conditional's parents).
    pub(crate) mags: Vec<(usize, Option<usize>, Option<usize>)>,
}

/// One gathered factor copied into the stacked matrix of a dense step.
#[derive(Debug, Clone)]
pub(crate) struct AsmEntry {
    /// Plan factor.
    pub(crate) factor: usize,
    /// Its first row in the stacked matrix.
    pub(crate) row: usize,
    /// Scalar column pairs (source column, stacked column).
    pub(crate) pairs: Vec<(usize, usize)>,
}

#[derive(Debug, Clone)]
pub(crate) struct DenseStep {
    pub(crate) r_h: usize,
    pub(crate) r_s: usize,
    pub(crate) ncols: usize,
    /// Scalar width of the hard separator (stacked columns `d .. d + m_h`).
    pub(crate) m_h: usize,
    pub(crate) asm: Vec<AsmEntry>,
    pub(crate) out_hard: Option<usize>,
    pub(crate) out_soft: Option<usize>,
    /// Magnitude slots of the frontal's blocks in the hard and in the soft gathered factors.
    pub(crate) x_mags_hard: Vec<usize>,
    pub(crate) x_mags_soft: Vec<usize>,
    /// Per block of the produced factors: its magnitude slot and the slots of the gathered
    /// blocks on the same variable (the rows are orthogonal combinations of those).
    pub(crate) out_mags: Vec<(usize, Vec<usize>)>,
}

#[derive(Debug, Clone)]
pub(crate) enum NumStep {
    Subst {
        sign: f64,
        pivot: usize,
        /// Dense LU pivot: the column of the frontal's block in the pivot factor.
        lu: Option<usize>,
        gcopy: Vec<(usize, usize)>,
        targets: Vec<Target>,
        /// Magnitude slot of the pivot's block on the frontal (the rank test of an LU pivot).
        x_mag: usize,
        /// (first column, columns) of each parent's gain block in the conditional.
        gain_blocks: Vec<(usize, usize)>,
    },
    Dense(Box<DenseStep>),
}

/// A clique of the [`BayesTree`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Clique {
    /// Frontal variables, in elimination order.
    pub frontals: Vec<VarId>,
    /// Separator (parents of the clique's conditionals not among its frontals).
    pub separator: Vec<VarId>,
    /// Parent clique.
    pub parent: Option<usize>,
    /// Child cliques.
    pub children: Vec<usize>,
}

/// The Bayes tree built from the Bayes net: processing conditionals in reverse elimination
/// order, a conditional `x | S` joins the clique `C` of its first-eliminated parent when
/// `S = frontals(C) ∪ separator(C)`, and otherwise starts a new child clique of `C` with
/// separator `S`; a conditional without parents starts a new root.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BayesTree {
    /// All cliques; roots first in creation order.
    pub cliques: Vec<Clique>,
    /// Root cliques (one per connected component).
    pub roots: Vec<usize>,
    /// Clique of every variable (indexed by `VarId.0`).
    pub clique_of: Vec<usize>,
    width: usize,
    scalar_width: usize,
}

impl BayesTree {
    /// Largest clique size in variables (frontals + separator).
    pub fn width(&self) -> usize {
        self.width
    }
    /// Largest clique size in scalars.
    pub fn scalar_width(&self) -> usize {
        self.scalar_width
    }
}

/// The result of symbolic elimination: Bayes net structure, Bayes tree, statistics and the
/// exact operations of the numeric solve.
///
/// ```
/// use fgdyn_elim::{ordering, BlockKind, FactorKind, Graph, OrderingMethod, Plan};
/// // Chain x1 - x2 - x3 of scalars: x1 = 1, x2 - x1 = 1, x3 - x2 = 1.
/// let mut g = Graph::new();
/// let x: Vec<_> = (1..=3).map(|i| g.add_variable(format!("x{i}"), 1)).collect();
/// let f0 = g.add_factor(FactorKind::Hard, 1, &[(x[0], BlockKind::Identity)]).unwrap();
/// let f1 = g.add_factor(FactorKind::Hard, 1, &[(x[1], BlockKind::Identity), (x[0], BlockKind::NegIdentity)]).unwrap();
/// let f2 = g.add_factor(FactorKind::Hard, 1, &[(x[2], BlockKind::Identity), (x[1], BlockKind::NegIdentity)]).unwrap();
/// let mut values = g.new_values();
/// for f in [f0, f1, f2] {
///     values[g.rhs_range(f)][0] = 1.0;
/// }
/// let order = ordering(&g, &OrderingMethod::Natural).unwrap();
/// let plan = Plan::new(&g, &order).unwrap();
/// // x1 is read from its identity factor f0 (substitution pivot), so it has no parents; it is
/// // substituted into f1, which then gives x2 the same way.
/// assert!(plan.conditionals()[0].parents.is_empty());
/// assert!(plan.steps().iter().all(|s| s.method.name() == "substitution"));
/// let sol = plan.solve(&values).unwrap();
/// assert_eq!(sol, vec![1.0, 2.0, 3.0]);
/// ```
#[derive(Debug, Clone)]
pub struct Plan {
    /// Unique per symbolic elimination ([`Plan::new`], [`Plan::with_options`]; clones share
    /// it): workspaces carry the id of the plan that made them, and [`Plan::solve_into`]
    /// refuses any other.
    pub(crate) id: u64,
    pub(crate) ordering: Ordering,
    pub(crate) var_names: Vec<String>,
    pub(crate) var_dims: Vec<usize>,
    pub(crate) values_len: usize,
    pub(crate) solution_len: usize,
    pub(crate) factors: Vec<FactorInfo>,
    pub(crate) steps: Vec<Step>,
    pub(crate) conditionals: Vec<Conditional>,
    pub(crate) leftovers: Vec<usize>,
    pub(crate) arena_len: usize,
    pub(crate) scratch_off: usize,
    pub(crate) v_off: usize,
    pub(crate) beta_off: usize,
    fill_in: usize,
    flops: u64,
    bayes_tree: BayesTree,
    pub(crate) consistency_tol: f64,
    /// The same elimination without dense LU pivots (QR instead), run when an LU pivot turns
    /// out numerically singular: the system may still be regular.
    pub(crate) fallback: Option<Box<Plan>>,
    /// The compiled executor, when every step is a substitution or dense-LU pivot.
    pub(crate) fast: Option<crate::fast::FastProgram>,
}

fn underdetermined(names: Vec<String>, reason: String) -> ElimError {
    ElimError::Underdetermined {
        variables: names,
        reason,
    }
}

struct Builder<'a> {
    g: &'a Graph,
    pos: Vec<usize>,
    factors: Vec<FactorInfo>,
    live: Vec<Vec<usize>>,
    consumed: Vec<bool>,
    arena_len: usize,
    leftovers: Vec<usize>,
}

impl Builder<'_> {
    fn dim(&self, v: VarId) -> usize {
        self.g.vars[v.0].dim
    }

    fn alloc(&mut self, n: usize) -> usize {
        let o = self.arena_len;
        self.arena_len += n;
        o
    }

    #[allow(clippy::too_many_arguments)]
    fn push_factor(
        &mut self,
        kind: FactorKind,
        rows: usize,
        vars: Vec<VarId>,
        block_kinds: Vec<BlockKind>,
        origin: FactorOrigin,
        derived_from: Vec<usize>,
        offset: Option<usize>,
    ) -> usize {
        let mut col_of = Vec::with_capacity(vars.len());
        let mut cols = 0;
        for &v in &vars {
            col_of.push(cols);
            cols += self.dim(v);
        }
        let offset = offset.unwrap_or_else(|| self.alloc(rows * (cols + 1)));
        let mag_off = self.alloc(vars.len());
        let idx = self.factors.len();
        for &v in &vars {
            self.live[v.0].push(idx);
        }
        if vars.is_empty() {
            self.leftovers.push(idx);
        }
        self.factors.push(FactorInfo {
            kind,
            rows,
            vars,
            block_kinds,
            origin,
            derived_from,
            constraint: None,
            offset,
            col_of,
            cols,
            mag_off,
        });
        self.consumed.push(false);
        idx
    }

    fn sort_by_pos(&self, v: &mut [VarId]) {
        v.sort_by_key(|x| self.pos[x.0]);
    }

    fn sep_dim(&self, f: usize, x: VarId) -> usize {
        self.factors[f]
            .vars
            .iter()
            .filter(|&&v| v != x)
            .map(|&v| self.dim(v))
            .sum()
    }
}

impl Plan {
    /// Symbolic elimination of `graph` in `ordering` with default [`PlanOptions`].
    ///
    /// Errors: invalid ordering, [`ElimError::Underdetermined`] when a variable has no factor or
    /// structurally fewer rows than its dimension when it is eliminated.
    ///
    /// ```
    /// use fgdyn_elim::{ordering, BlockKind, FactorKind, Graph, OrderingMethod, Plan, PivotMethod};
    /// let mut g = Graph::new();
    /// let x = g.add_variable("x", 3);
    /// g.add_factor(FactorKind::Hard, 3, &[(x, BlockKind::NegIdentity)]).unwrap();
    /// let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Amd).unwrap()).unwrap();
    /// assert!(matches!(plan.steps()[0].method, PivotMethod::Substitution { sign, .. } if sign == -1.0));
    /// assert_eq!(plan.fill_in(), 0);
    /// ```
    pub fn new(graph: &Graph, ordering: &Ordering) -> Result<Plan, ElimError> {
        Self::with_options(graph, ordering, PlanOptions::default())
    }

    /// Symbolic elimination with explicit options.
    pub fn with_options(
        graph: &Graph,
        ordering: &Ordering,
        options: PlanOptions,
    ) -> Result<Plan, ElimError> {
        graph.validate()?;
        ordering.check(graph)?;
        let n = graph.num_variables();
        let mut pos = vec![0; n];
        for (k, v) in ordering.0.iter().enumerate() {
            pos[v.0] = k;
        }
        let vf = graph.var_factors();
        let lonely: Vec<String> = (0..n)
            .filter(|&i| vf[i].is_empty())
            .map(|i| graph.vars[i].name.clone())
            .collect();
        if !lonely.is_empty() {
            return Err(underdetermined(lonely, "no factor".into()));
        }
        let mut b = Builder {
            g: graph,
            pos,
            factors: Vec::new(),
            live: vec![Vec::new(); n],
            consumed: Vec::new(),
            arena_len: graph.values_len(),
            leftovers: Vec::new(),
        };
        for (fi, f) in graph.factors.iter().enumerate() {
            let vars: Vec<VarId> = f.blocks.iter().map(|bl| bl.var).collect();
            b.push_factor(
                f.kind,
                f.rows,
                vars,
                f.blocks.iter().map(|bl| bl.kind).collect(),
                FactorOrigin::Original(FactorId(fi)),
                Vec::new(),
                Some(f.offset),
            );
            b.factors[fi].constraint = f.constraint;
        }
        let mut steps = Vec::with_capacity(n);
        let mut conditionals = Vec::with_capacity(n);
        let mut scratch = 0usize;
        let mut vscratch = 0usize;
        let mut bscratch = 0usize;
        for (k, &x) in ordering.0.iter().enumerate() {
            let d = b.dim(x);
            let mut gathered: Vec<usize> = b.live[x.0]
                .iter()
                .copied()
                .filter(|&f| !b.consumed[f])
                .collect();
            gathered.sort_unstable();
            gathered.dedup();
            let name = || vec![graph.vars[x.0].name.clone()];
            if gathered.is_empty() {
                return Err(underdetermined(
                    name(),
                    "no remaining factor when eliminated".into(),
                ));
            }
            let hard: Vec<usize> = gathered
                .iter()
                .copied()
                .filter(|&f| b.factors[f].kind == FactorKind::Hard)
                .collect();
            let soft: Vec<usize> = gathered
                .iter()
                .copied()
                .filter(|&f| b.factors[f].kind == FactorKind::Soft)
                .collect();
            let r_h: usize = hard.iter().map(|&f| b.factors[f].rows).sum();
            let r_s: usize = soft.iter().map(|&f| b.factors[f].rows).sum();
            if r_h + r_s < d {
                return Err(underdetermined(
                    name(),
                    format!("{r_h} hard + {r_s} soft rows for dimension {d}"),
                ));
            }
            let method = if r_h >= d {
                let subst = if options.substitution {
                    hard.iter()
                        .filter_map(|&f| {
                            b.factors[f]
                                .col(x)
                                .and_then(|(_, bk)| bk.sign())
                                .map(|s| (b.sep_dim(f, x), f, s))
                        })
                        .min_by(|a, c| (a.0, a.1).cmp(&(c.0, c.1)))
                } else {
                    None
                };
                if let Some((_, f, sign)) = subst {
                    PivotMethod::Substitution { factor: f, sign }
                } else if let Some((_, f)) = hard
                    .iter()
                    .filter(|&&f| options.dense_lu && b.factors[f].rows == d)
                    .map(|&f| {
                        // The constraint for its multiplier first, then the others by
                        // separator, constraints for other variables last.
                        let rank = match b.factors[f].constraint {
                            Some(m) if m == x => 0,
                            None => 1,
                            Some(_) => 2,
                        };
                        (rank, b.sep_dim(f, x), f)
                    })
                    .min()
                    .map(|(_, s, f)| (s, f))
                {
                    PivotMethod::DenseLu { factor: f }
                } else {
                    PivotMethod::Qr
                }
            } else {
                PivotMethod::NullSpaceQr
            };
            for &f in &gathered {
                b.consumed[f] = true;
            }
            let mut produced = Vec::new();
            let mut flops: u64 = 0;
            let (parents, num) = match method {
                PivotMethod::Substitution { factor: p, .. }
                | PivotMethod::DenseLu { factor: p } => {
                    // Both read the conditional from the pivot factor alone (its parents are
                    // exactly the pivot's other variables) and substitute it into every other
                    // gathered factor, which keeps its own identity and structure. Substitution
                    // copies ±(pivot's blocks); dense LU solves them by the pivot's x-block.
                    let (sign, lu) = match method {
                        PivotMethod::Substitution { sign, .. } => (sign, None),
                        _ => (1.0, Some(b.factors[p].col(x).expect("pivot has x").0)),
                    };
                    let pf = b.factors[p].clone();
                    let mut parents: Vec<VarId> =
                        pf.vars.iter().copied().filter(|&v| v != x).collect();
                    b.sort_by_pos(&mut parents);
                    let mut gcol = Vec::with_capacity(parents.len());
                    let mut m = 0;
                    for &v in &parents {
                        gcol.push(m);
                        m += b.dim(v);
                    }
                    let mut gcopy = Vec::with_capacity(m + 1);
                    for (i, &v) in parents.iter().enumerate() {
                        let (c, _) = pf.col(v).expect("parent in pivot");
                        for j in 0..b.dim(v) {
                            gcopy.push((c + j, gcol[i] + j));
                        }
                    }
                    gcopy.push((pf.cols, m));
                    let mag_of = |f: &FactorInfo, v: VarId| {
                        f.vars.iter().position(|&w| w == v).map(|i| f.mag_off + i)
                    };
                    let x_mag = mag_of(&pf, x).expect("pivot has x");
                    let gain_blocks: Vec<(usize, usize)> = parents
                        .iter()
                        .zip(&gcol)
                        .map(|(&v, &c)| (c, b.dim(v)))
                        .collect();
                    let mut targets = Vec::new();
                    for &t in gathered.iter().filter(|&&f| f != p) {
                        let tf = b.factors[t].clone();
                        let (xcol, xkind) = tf.col(x).expect("gathered factor has x");
                        let mut vars: Vec<VarId> = tf
                            .vars
                            .iter()
                            .copied()
                            .filter(|&v| v != x)
                            .chain(parents.iter().copied())
                            .collect::<BTreeSet<_>>()
                            .into_iter()
                            .collect();
                        b.sort_by_pos(&mut vars);
                        let kinds: Vec<BlockKind> = vars
                            .iter()
                            .map(|&v| {
                                if parents.contains(&v) {
                                    BlockKind::Dense
                                } else {
                                    tf.col(v).map(|c| c.1).unwrap_or(BlockKind::Dense)
                                }
                            })
                            .collect();
                        let dst = b.push_factor(
                            tf.kind,
                            tf.rows,
                            vars,
                            kinds,
                            FactorOrigin::Step(k),
                            vec![t, p],
                            None,
                        );
                        b.factors[dst].constraint = tf.constraint;
                        produced.push(dst);
                        let df = &b.factors[dst];
                        let mut copies = Vec::new();
                        for &v in tf.vars.iter().filter(|&&v| v != x) {
                            let (sc, _) = tf.col(v).expect("own var");
                            let (dc, _) = df.col(v).expect("kept var");
                            for j in 0..b.dim(v) {
                                copies.push((sc + j, dc + j));
                            }
                        }
                        copies.push((tf.cols, df.cols));
                        let mut updates = Vec::new();
                        for (i, &v) in parents.iter().enumerate() {
                            let (dc, _) = df.col(v).expect("parent var");
                            for j in 0..b.dim(v) {
                                updates.push((gcol[i] + j, dc + j));
                            }
                        }
                        updates.push((m, df.cols));
                        let ax = xkind.sign();
                        flops += (tf.rows * (m + 1) * if ax.is_some() { 1 } else { d }) as u64;
                        let mags = df
                            .vars
                            .iter()
                            .enumerate()
                            .map(|(i, &v)| {
                                (
                                    df.mag_off + i,
                                    mag_of(&tf, v),
                                    parents.iter().position(|&p| p == v),
                                )
                            })
                            .collect();
                        targets.push(Target {
                            src: t,
                            dst,
                            ax,
                            xcol,
                            copies,
                            updates,
                            mags,
                        });
                    }
                    if lu.is_some() {
                        let du = d as u64;
                        let nb = (m + 1) as u64;
                        flops += du * du * du / 3 + du * du * nb;
                        scratch = scratch.max(d * (d + m + 1));
                    }
                    (
                        parents,
                        NumStep::Subst {
                            sign,
                            pivot: p,
                            lu,
                            gcopy,
                            targets,
                            x_mag,
                            gain_blocks,
                        },
                    )
                }
                _ => {
                    // Hard output rows only involve the hard factors' variables; the soft
                    // ones also involve everything x depends on. Columns of the stacked
                    // matrix: [x | hard separator | soft-only separator | b].
                    let collect = |fs: &[usize]| -> BTreeSet<VarId> {
                        fs.iter()
                            .flat_map(|&f| b.factors[f].vars.iter().copied())
                            .filter(|&v| v != x)
                            .collect()
                    };
                    let hard_set = collect(&hard);
                    let mut hard_sep: Vec<VarId> = hard_set.iter().copied().collect();
                    b.sort_by_pos(&mut hard_sep);
                    let mut soft_only: Vec<VarId> = collect(&soft)
                        .into_iter()
                        .filter(|v| !hard_set.contains(v))
                        .collect();
                    b.sort_by_pos(&mut soft_only);
                    let m_h: usize = hard_sep.iter().map(|&v| b.dim(v)).sum();
                    let sep: Vec<VarId> =
                        hard_sep.iter().chain(soft_only.iter()).copied().collect();
                    let mut mcol = Vec::with_capacity(sep.len());
                    let mut m = 0;
                    for &v in &sep {
                        mcol.push(d + m);
                        m += b.dim(v);
                    }
                    let ncols = d + m + 1;
                    let r = r_h + r_s;
                    let mut order: Vec<usize> = Vec::with_capacity(gathered.len());
                    order.extend(hard.iter().copied());
                    order.extend(soft.iter().copied());
                    let mut asm = Vec::with_capacity(order.len());
                    let mut row = 0;
                    for &f in &order {
                        let ff = &b.factors[f];
                        let mut pairs = Vec::new();
                        for (vi, &v) in ff.vars.iter().enumerate() {
                            let dst = if v == x {
                                0
                            } else {
                                mcol[sep.iter().position(|&s| s == v).expect("sep var")]
                            };
                            for j in 0..b.dim(v) {
                                pairs.push((ff.col_of[vi] + j, dst + j));
                            }
                        }
                        pairs.push((ff.cols, ncols - 1));
                        asm.push(AsmEntry {
                            factor: f,
                            row,
                            pairs,
                        });
                        row += ff.rows;
                    }
                    let (hard_out, soft_out) = if r_h >= d {
                        (r_h - d, r_s)
                    } else {
                        (0, r_s - (d - r_h))
                    };
                    let mut mk = |b: &mut Builder, kind, rows, vars: &[VarId]| {
                        (rows > 0).then(|| {
                            let f = b.push_factor(
                                kind,
                                rows,
                                vars.to_vec(),
                                vec![BlockKind::Dense; vars.len()],
                                FactorOrigin::Step(k),
                                gathered.clone(),
                                None,
                            );
                            produced.push(f);
                            f
                        })
                    };
                    let out_hard = mk(&mut b, FactorKind::Hard, hard_out, &hard_sep);
                    let out_soft = mk(&mut b, FactorKind::Soft, soft_out, &sep);
                    let slot = |b: &Builder, f: usize, v: VarId| {
                        let fi = &b.factors[f];
                        fi.vars.iter().position(|&w| w == v).map(|i| fi.mag_off + i)
                    };
                    let x_mags_hard: Vec<usize> =
                        hard.iter().filter_map(|&f| slot(&b, f, x)).collect();
                    let x_mags_soft: Vec<usize> =
                        soft.iter().filter_map(|&f| slot(&b, f, x)).collect();
                    let mut out_mags = Vec::new();
                    for out in [out_hard, out_soft].into_iter().flatten() {
                        for (i, &v) in b.factors[out].vars.iter().enumerate() {
                            let srcs = gathered.iter().filter_map(|&f| slot(&b, f, v)).collect();
                            out_mags.push((b.factors[out].mag_off + i, srcs));
                        }
                    }
                    scratch = scratch.max(r * ncols);
                    let nb = (m + 1) as u64;
                    let (du, rhu, rsu) = (d as u64, r_h as u64, r_s as u64);
                    let qr_flops = |rows: u64, fact: u64, cols: u64| -> u64 {
                        (0..fact).map(|j| 2 * (rows - j) * (cols - j)).sum::<u64>()
                    };
                    flops += match method {
                        PivotMethod::Qr => {
                            qr_flops(rhu, du, ncols as u64) + du * du * nb / 2 + rsu * du * nb
                        }
                        _ => {
                            vscratch = vscratch.max(d * d);
                            bscratch = bscratch.max(d);
                            let ny = du - rhu;
                            2 * rhu * du * (rhu + rsu)
                                + rhu * rhu * nb / 2
                                + rsu * rhu * nb
                                + qr_flops(rsu, ny, ny + nb)
                                + ny * ny * nb / 2
                                + 2 * rhu * du * nb
                        }
                    };
                    // With enough hard rows x depends on the hard separator only.
                    let parents = if r_h >= d { hard_sep } else { sep };
                    (
                        parents,
                        NumStep::Dense(Box::new(DenseStep {
                            r_h,
                            r_s,
                            ncols,
                            m_h,
                            asm,
                            out_hard,
                            out_soft,
                            x_mags_hard,
                            x_mags_soft,
                            out_mags,
                        })),
                    )
                }
            };
            let m: usize = parents.iter().map(|&v| b.dim(v)).sum();
            flops += (d * m) as u64;
            let offset = b.alloc(d * (m + 1));
            let mut parent_cols = Vec::with_capacity(m);
            for &v in &parents {
                let o = graph.vars[v.0].offset;
                parent_cols.extend(o..o + b.dim(v));
            }
            conditionals.push(Conditional {
                frontal: x,
                parents,
                offset,
                dim: d,
                frontal_offset: graph.vars[x.0].offset,
                parent_cols,
            });
            steps.push(Step {
                variable: x,
                gathered,
                hard_rows: r_h,
                soft_rows: r_s,
                method,
                produced,
                flops,
                num,
            });
        }
        let scratch_off = b.alloc(scratch);
        let v_off = b.alloc(vscratch);
        let beta_off = b.alloc(bscratch);

        let adj = graph.adjacency();
        let fill_in = conditionals
            .iter()
            .map(|c| {
                c.parents
                    .iter()
                    .filter(|p| adj[c.frontal.0].binary_search(&p.0).is_err())
                    .count()
            })
            .sum();
        let flops = steps.iter().map(|s| s.flops).sum();
        let bayes_tree = build_bayes_tree(graph, &conditionals, &b.pos);
        static NEXT_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let mut plan = Plan {
            id: NEXT_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            ordering: ordering.clone(),
            var_names: graph.vars.iter().map(|v| v.name.clone()).collect(),
            var_dims: graph.vars.iter().map(|v| v.dim).collect(),
            values_len: graph.values_len(),
            solution_len: graph.solution_len(),
            factors: b.factors,
            steps,
            conditionals,
            leftovers: b.leftovers,
            arena_len: b.arena_len,
            scratch_off,
            v_off,
            beta_off,
            fill_in,
            flops,
            bayes_tree,
            consistency_tol: 1e-9,
            fallback: None,
            fast: None,
        };
        if options.compiled {
            plan.fast = crate::fast::FastProgram::lower(&plan);
        }
        if options.dense_lu
            && plan
                .steps
                .iter()
                .any(|s| matches!(s.method, PivotMethod::DenseLu { .. }))
        {
            let qr = PlanOptions {
                dense_lu: false,
                ..options
            };
            plan.fallback = Some(Box::new(Plan::with_options(graph, ordering, qr)?));
        }
        Ok(plan)
    }

    /// Whether solves run the compiled executor (every step a substitution or dense-LU
    /// pivot); otherwise the general one.
    pub fn is_compiled(&self) -> bool {
        self.fast.is_some()
    }

    /// The elimination ordering.
    pub fn ordering(&self) -> &Ordering {
        &self.ordering
    }
    /// The Bayes net: one conditional per variable, in elimination order.
    pub fn conditionals(&self) -> &[Conditional] {
        &self.conditionals
    }
    /// The elimination steps, in order (step `k` eliminates `ordering()[k]`).
    pub fn steps(&self) -> &[Step] {
        &self.steps
    }
    /// All factors: the graph's (same indices as [`FactorId`]) then the produced ones.
    pub fn factors(&self) -> &[FactorInfo] {
        &self.factors
    }
    /// Variables of all original factors plan factor `f` was derived from (sorted), e.g. to
    /// name the equations a leftover row comes from. Walks [`FactorInfo::derived_from`]: time
    /// linear in the factor's ancestry (meant for error reports, not for hot loops).
    pub fn factor_sources(&self, f: usize) -> Vec<VarId> {
        let mut seen = vec![false; self.factors.len()];
        let mut stack = vec![f];
        let mut vars = BTreeSet::new();
        while let Some(g) = stack.pop() {
            if std::mem::replace(&mut seen[g], true) {
                continue;
            }
            let fi = &self.factors[g];
            if matches!(fi.origin, FactorOrigin::Original(_)) {
                vars.extend(fi.vars.iter().copied());
            }
            stack.extend(fi.derived_from.iter().copied().filter(|&h| !seen[h]));
        }
        vars.into_iter().collect()
    }
    /// Produced factors with no variable left (their rows are residuals).
    pub fn leftovers(&self) -> &[usize] {
        &self.leftovers
    }
    /// Number of (frontal, parent) pairs of the Bayes net whose variables share no factor of
    /// the graph.
    pub fn fill_in(&self) -> usize {
        self.fill_in
    }
    /// Multiply-adds of one numeric solve (factorisation, substitutions, back-substitution).
    pub fn flops(&self) -> u64 {
        self.flops
    }
    /// The Bayes tree.
    pub fn bayes_tree(&self) -> &BayesTree {
        &self.bayes_tree
    }
    /// Length of the numeric arena of a [`crate::Workspace`].
    pub fn arena_len(&self) -> usize {
        self.arena_len
    }
    /// Relative tolerance of the consistency check of leftover hard rows (default `1e-9`,
    /// scaled by `(1 + max|values|)(1 + max|solution|)`).
    pub fn set_consistency_tol(&mut self, tol: f64) {
        self.consistency_tol = tol;
        if let Some(f) = &mut self.fallback {
            f.set_consistency_tol(tol);
        }
    }
    /// Dimension of variable `v`.
    pub fn var_dim(&self, v: VarId) -> usize {
        self.var_dims[v.0]
    }
    /// Name of variable `v`.
    pub fn var_name(&self, v: VarId) -> &str {
        &self.var_names[v.0]
    }

    /// Human-readable listing of the algorithm: one line per step.
    pub fn describe(&self) -> String {
        use std::fmt::Write;
        let names = |vs: &[VarId]| {
            vs.iter()
                .map(|v| self.var_names[v.0].as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let fname = |f: usize| match self.factors[f].origin {
            FactorOrigin::Original(id) => format!("f{}", id.0),
            FactorOrigin::Step(_) => format!("g{f}"),
        };
        let mut s = String::new();
        for (k, st) in self.steps.iter().enumerate() {
            let c = &self.conditionals[k];
            let gathered: Vec<String> = st.gathered.iter().map(|&f| fname(f)).collect();
            let produced: Vec<String> = st
                .produced
                .iter()
                .map(|&f| {
                    let fi = &self.factors[f];
                    format!(
                        "{}[{} {:?} rows on ({})]",
                        fname(f),
                        fi.rows,
                        fi.kind,
                        names(&fi.vars)
                    )
                })
                .collect();
            let _ = writeln!(
                s,
                "step {k}: eliminate {} gathering [{}] ({} hard + {} soft rows) by {} -> p({} | {}); new factors [{}]; {} flops",
                self.var_names[st.variable.0],
                gathered.join(", "),
                st.hard_rows,
                st.soft_rows,
                st.method.name(),
                self.var_names[c.frontal.0],
                names(&c.parents),
                produced.join(", "),
                st.flops
            );
        }
        s
    }
}

fn build_bayes_tree(graph: &Graph, conds: &[Conditional], pos: &[usize]) -> BayesTree {
    let n = graph.num_variables();
    let mut cliques: Vec<Clique> = Vec::new();
    let mut roots = Vec::new();
    let mut clique_of = vec![usize::MAX; n];
    for c in conds.iter().rev() {
        let x = c.frontal;
        let first = c.parents.iter().min_by_key(|v| pos[v.0]).copied();
        let ci = match first {
            None => {
                cliques.push(Clique {
                    frontals: vec![x],
                    separator: Vec::new(),
                    parent: None,
                    children: Vec::new(),
                });
                roots.push(cliques.len() - 1);
                cliques.len() - 1
            }
            Some(p) => {
                let pc = clique_of[p.0];
                let cl = &cliques[pc];
                let mut all: Vec<VarId> = cl
                    .frontals
                    .iter()
                    .chain(cl.separator.iter())
                    .copied()
                    .collect();
                all.sort();
                let mut ps = c.parents.clone();
                ps.sort();
                if all == ps {
                    cliques[pc].frontals.insert(0, x);
                    pc
                } else {
                    cliques.push(Clique {
                        frontals: vec![x],
                        separator: c.parents.clone(),
                        parent: Some(pc),
                        children: Vec::new(),
                    });
                    let ni = cliques.len() - 1;
                    cliques[pc].children.push(ni);
                    ni
                }
            }
        };
        clique_of[x.0] = ci;
    }
    let width = cliques
        .iter()
        .map(|c| c.frontals.len() + c.separator.len())
        .max()
        .unwrap_or(0);
    let scalar_width = cliques
        .iter()
        .map(|c| {
            c.frontals
                .iter()
                .chain(c.separator.iter())
                .map(|&v| graph.var_dim(v))
                .sum::<usize>()
        })
        .max()
        .unwrap_or(0);
    BayesTree {
        cliques,
        roots,
        clique_of,
        width,
        scalar_width,
    }
}
