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
//! Layout of the module (one layer each, none imports a later one):
//! * `options.rs`: [`PlanOptions`];
//! * `build.rs`: the ordering walked into steps (gathering, the pivot choice, the conditional
//!   of each step, fill-in, scratch sizes) — [`Plan::with_options`] is this and the two below;
//! * `pivots.rs`: one function per [`PivotMethod`], each writing the numeric operations of
//!   its step (substitution, dense LU, QR, null-space QR);
//! * `bayes_tree.rs`: the [`BayesTree`] from the Bayes net;
//! * `lower.rs`: the plan lowered to the compiled executor's program (`crate::fast`, which
//!   knows nothing of plans).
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

mod bayes_tree;
mod build;
mod lower;
mod options;
mod pivots;

pub use options::PlanOptions;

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
    pub(crate) fill_in: usize,
    pub(crate) flops: u64,
    pub(crate) bayes_tree: BayesTree,
    pub(crate) consistency_tol: f64,
    /// The same elimination without dense LU pivots (QR instead), run when an LU pivot turns
    /// out numerically singular: the system may still be regular.
    pub(crate) fallback: Option<Box<Plan>>,
    /// The compiled executor, when every step is a substitution or dense-LU pivot.
    pub(crate) fast: Option<crate::fast::FastProgram>,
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
        let mut plan = build::eliminate(graph, ordering, options)?;
        if options.compiled {
            plan.fast = lower::lower(&plan);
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
