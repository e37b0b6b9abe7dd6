//! Symbolic elimination: the ordering walked into [`Step`]s. Each step gathers the live
//! factors of its variable, chooses the pivot method ([`choose_pivot`]), lets the method's
//! function in `pivots.rs` write the numeric operations and produced factors, and records
//! the conditional; the plan's statistics (fill-in, flops, Bayes tree) follow.

use super::bayes_tree::build_bayes_tree;
use super::pivots::{self, At, Eliminated, Scratch};
use super::{Conditional, FactorInfo, FactorOrigin, PivotMethod, Plan, PlanOptions, Step};
use crate::graph::{BlockKind, FactorId, FactorKind, Graph, VarId};
use crate::ordering::Ordering;
use crate::ElimError;

pub(super) fn underdetermined(names: Vec<String>, reason: String) -> ElimError {
    ElimError::Underdetermined {
        variables: names,
        reason,
    }
}

/// The plan's factors while the ordering is walked: the graph's, then those each step
/// produces; `live[v]` the factors on variable `v`, `consumed[f]` once a step gathered `f`.
pub(super) struct Builder<'a> {
    pub(super) g: &'a Graph,
    pub(super) pos: Vec<usize>,
    pub(super) factors: Vec<FactorInfo>,
    pub(super) live: Vec<Vec<usize>>,
    pub(super) consumed: Vec<bool>,
    pub(super) arena_len: usize,
    pub(super) leftovers: Vec<usize>,
}

impl Builder<'_> {
    pub(super) fn dim(&self, v: VarId) -> usize {
        self.g.vars[v.0].dim
    }

    pub(super) fn alloc(&mut self, n: usize) -> usize {
        let o = self.arena_len;
        self.arena_len += n;
        o
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn push_factor(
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

    pub(super) fn sort_by_pos(&self, v: &mut [VarId]) {
        v.sort_by_key(|x| self.pos[x.0]);
    }

    pub(super) fn sep_dim(&self, f: usize, x: VarId) -> usize {
        self.factors[f]
            .vars
            .iter()
            .filter(|&&v| v != x)
            .map(|&v| self.dim(v))
            .sum()
    }
}
/// The live factors gathered to eliminate one variable, split by kind (ascending indices).
pub(super) struct Gathered {
    pub(super) all: Vec<usize>,
    pub(super) hard: Vec<usize>,
    pub(super) soft: Vec<usize>,
    /// Hard and soft rows gathered.
    pub(super) r_h: usize,
    pub(super) r_s: usize,
}

impl Builder<'_> {
    /// The live factors on `x`; an error when they cannot determine it (fewer rows than
    /// `dim(x)`, structurally).
    fn gather(&self, x: VarId) -> Result<Gathered, ElimError> {
        let d = self.dim(x);
        let mut all: Vec<usize> = self.live[x.0]
            .iter()
            .copied()
            .filter(|&f| !self.consumed[f])
            .collect();
        all.sort_unstable();
        all.dedup();
        let name = || vec![self.g.vars[x.0].name.clone()];
        if all.is_empty() {
            return Err(underdetermined(
                name(),
                "no remaining factor when eliminated".into(),
            ));
        }
        let of_kind = |kind| -> Vec<usize> {
            all.iter()
                .copied()
                .filter(|&f| self.factors[f].kind == kind)
                .collect()
        };
        let (hard, soft) = (of_kind(FactorKind::Hard), of_kind(FactorKind::Soft));
        let rows = |fs: &[usize]| -> usize { fs.iter().map(|&f| self.factors[f].rows).sum() };
        let (r_h, r_s) = (rows(&hard), rows(&soft));
        if r_h + r_s < d {
            return Err(underdetermined(
                name(),
                format!("{r_h} hard + {r_s} soft rows for dimension {d}"),
            ));
        }
        Ok(Gathered {
            all,
            hard,
            soft,
            r_h,
            r_s,
        })
    }

    /// The pivot method of eliminating `x` from `g`, in order of preference: substitution
    /// (a `±I` block on `x`, fewest separator columns first), dense LU (a square hard factor:
    /// the constraint of `x` first, then ordinary factors by separator, constraints of other
    /// variables last), QR of the stacked hard rows, and the null-space method when the hard
    /// rows are fewer than `dim(x)`.
    fn choose_pivot(&self, x: VarId, g: &Gathered, options: PlanOptions) -> PivotMethod {
        let d = self.dim(x);
        if g.r_h < d {
            return PivotMethod::NullSpaceQr;
        }
        let subst = g
            .hard
            .iter()
            .filter(|_| options.substitution)
            .filter_map(|&f| {
                self.factors[f]
                    .col(x)
                    .and_then(|(_, bk)| bk.sign())
                    .map(|s| (self.sep_dim(f, x), f, s))
            })
            .min_by(|a, c| (a.0, a.1).cmp(&(c.0, c.1)));
        if let Some((_, factor, sign)) = subst {
            return PivotMethod::Substitution { factor, sign };
        }
        let lu = g
            .hard
            .iter()
            .filter(|&&f| options.dense_lu && self.factors[f].rows == d)
            .map(|&f| {
                let rank = match self.factors[f].constraint {
                    Some(m) if m == x => 0,
                    None => 1,
                    Some(_) => 2,
                };
                (rank, self.sep_dim(f, x), f)
            })
            .min();
        match lu {
            Some((_, _, factor)) => PivotMethod::DenseLu { factor },
            None => PivotMethod::Qr,
        }
    }
}

/// Symbolic elimination of `graph` in `ordering`: the [`Plan`] without its compiled program
/// and QR fallback (added by [`Plan::with_options`]).
pub(super) fn eliminate(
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
    let mut scratch = Scratch::default();
    for (k, &x) in ordering.0.iter().enumerate() {
        let d = b.dim(x);
        let gathered = b.gather(x)?;
        let method = b.choose_pivot(x, &gathered, options);
        for &f in &gathered.all {
            b.consumed[f] = true;
        }
        let Eliminated {
            parents,
            num,
            produced,
            mut flops,
        } = {
            let at = At { k, x, g: &gathered };
            match method {
                PivotMethod::Substitution { factor, sign } => {
                    pivots::substitution(&mut b, &at, factor, sign)
                }
                PivotMethod::DenseLu { factor } => {
                    pivots::dense_lu(&mut b, &at, factor, &mut scratch)
                }
                PivotMethod::Qr => pivots::qr(&mut b, &at, &mut scratch),
                PivotMethod::NullSpaceQr => pivots::null_space_qr(&mut b, &at, &mut scratch),
            }
        };
        // Back-substitution x = c − K s.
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
            gathered: gathered.all,
            hard_rows: gathered.r_h,
            soft_rows: gathered.r_s,
            method,
            produced,
            flops,
            num,
        });
    }
    let scratch_off = b.alloc(scratch.stacked);
    let v_off = b.alloc(scratch.v);
    let beta_off = b.alloc(scratch.beta);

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
    Ok(Plan {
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
    })
}
