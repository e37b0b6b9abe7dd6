//! Searching the space of elimination orderings (the paper's section IV.D: Table III shows a
//! custom order at 561 flops against minimum degree's 1629 for one hybrid problem).
//!
//! The cost model is [`fgdyn_elim::Plan::flops`] itself, computed incrementally on the
//! structure of the graph ([`Structure`]): eliminating a variable gathers the live factors on
//! it, picks the pivot exactly as `Plan` does (a substitution pivot with the smallest
//! separator, else a square dense-LU pivot), charges the same multiply-adds and produces the
//! same factors. A step that would need QR (no identity block and no square factor on the
//! frontal) makes the ordering invalid: every ordering the search returns runs on the
//! compiled executor and can be generated ([`crate::generate`]).
//!
//! * Small graphs (≤ [`EXHAUSTIVE_VARS`] variables): depth-first branch and bound over all
//!   orderings, cheapest step first, a prefix pruned as soon as its flops reach the best
//!   complete ordering's; finishing within the budget proves the result optimal.
//! * Larger graphs: local search over elimination sequences seeded with every named ordering:
//!   moves take one variable to another position, improvements (and equal-cost moves, to
//!   drift across plateaus) are kept, until the budget runs out.

use fgdyn_dynamics::{DynamicsGraph, Ordering};
use fgdyn_elim::{BlockKind, FactorId, VarId};
use std::time::{Duration, Instant};

/// Graphs with at most this many variables are searched exhaustively.
pub const EXHAUSTIVE_VARS: usize = 12;

/// What the search minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Objective {
    /// Multiply-adds of the plan.
    Flops,
    /// Measured time of a solve with the compiled executor (the best candidates by flops and
    /// every named ordering are timed).
    Time,
}

/// Search options.
#[derive(Clone, Copy, Debug)]
pub struct SearchOptions {
    /// The objective.
    pub objective: Objective,
    /// Wall-clock budget of the search (the timing of `Objective::Time` comes on top).
    pub budget: Duration,
    /// Seed of the local search's moves.
    pub seed: u64,
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions {
            objective: Objective::Flops,
            budget: Duration::from_secs(5),
            seed: 1,
        }
    }
}

/// Progress reports: the fraction of the budget (or of the search tree) done and the best
/// flops so far.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// In [0, 1].
    pub fraction: f64,
    /// The best flops found so far.
    pub best_flops: u64,
}

/// One ordering's statistics.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Variable names in elimination order.
    pub ordering: Vec<String>,
    /// Multiply-adds ([`fgdyn_elim::Plan::flops`]).
    pub flops: u64,
    /// Bayes tree width (variables).
    pub width: usize,
    /// Fill-in.
    pub fill_in: usize,
    /// Measured nanoseconds per solve (`Objective::Time` only).
    pub nanos: Option<f64>,
}

/// The search's result.
#[derive(Clone, Debug)]
pub struct SearchResult {
    /// The best ordering found.
    pub best: Candidate,
    /// Every named ordering (`rnea`, `crba`, `aba`, `natural`, `colamd`, `amd`, `nd`, `md`)
    /// with its statistics, or the error planning it.
    pub named: Vec<(String, Result<Candidate, String>)>,
    /// Exhaustive search that finished: the best is optimal under the model.
    pub proved_optimal: bool,
    /// Orderings (or branch-and-bound nodes) evaluated.
    pub evaluated: u64,
    /// Seconds spent.
    pub seconds: f64,
}

/// A factor's structure.
#[derive(Clone, Debug)]
struct SFactor {
    rows: usize,
    /// (variable, identity sign if the block is ±I).
    vars: Vec<(usize, Option<f64>)>,
    index: usize,
}

/// The structure of a graph for the incremental cost model.
#[derive(Clone, Debug)]
pub struct Structure {
    dims: Vec<usize>,
    factors: Vec<SFactor>,
    next_index: usize,
}

impl Structure {
    /// The structure of a dynamics graph.
    pub fn new(g: &DynamicsGraph) -> Structure {
        let graph = g.graph();
        let factors = (0..graph.num_factors())
            .map(|f| SFactor {
                rows: graph.factor_rows(FactorId(f)),
                vars: graph
                    .factor_blocks(FactorId(f))
                    .map(|(v, k)| (v.0, BlockKind::sign(k)))
                    .collect(),
                index: f,
            })
            .collect();
        Structure {
            dims: (0..graph.num_variables())
                .map(|v| graph.var_dim(VarId(v)))
                .collect(),
            factors,
            next_index: graph.num_factors(),
        }
    }

    /// Eliminates `x`: the step's flops, or `None` if it would need QR (or has no factor).
    pub fn eliminate(&mut self, x: usize) -> Option<u64> {
        let d = self.dims[x];
        let (gathered, rest): (Vec<SFactor>, Vec<SFactor>) = std::mem::take(&mut self.factors)
            .into_iter()
            .partition(|f| f.vars.iter().any(|&(v, _)| v == x));
        self.factors = rest;
        let r_h: usize = gathered.iter().map(|f| f.rows).sum();
        if gathered.is_empty() || r_h < d {
            return None;
        }
        let sep_dim = |f: &SFactor| -> usize {
            f.vars
                .iter()
                .filter(|&&(v, _)| v != x)
                .map(|&(v, _)| self.dims[v])
                .sum()
        };
        let sign_on = |f: &SFactor| f.vars.iter().find(|&&(v, _)| v == x).and_then(|&(_, s)| s);
        let subst = gathered
            .iter()
            .enumerate()
            .filter(|(_, f)| sign_on(f).is_some())
            .min_by_key(|(_, f)| (sep_dim(f), f.index))
            .map(|(i, _)| i);
        let (p, lu) = match subst {
            Some(i) => (i, false),
            None => match gathered
                .iter()
                .enumerate()
                .filter(|(_, f)| f.rows == d)
                .min_by_key(|(_, f)| (sep_dim(f), f.index))
            {
                Some((i, _)) => (i, true),
                None => return None,
            },
        };
        let parents: Vec<usize> = gathered[p]
            .vars
            .iter()
            .map(|&(v, _)| v)
            .filter(|&v| v != x)
            .collect();
        let m: usize = parents.iter().map(|&v| self.dims[v]).sum();
        let mut flops: u64 = 0;
        for (i, t) in gathered.iter().enumerate() {
            if i == p {
                continue;
            }
            let ax = sign_on(t);
            flops += (t.rows * (m + 1) * if ax.is_some() { 1 } else { d }) as u64;
            let mut vars: Vec<(usize, Option<f64>)> = t
                .vars
                .iter()
                .copied()
                .filter(|&(v, _)| v != x && !parents.contains(&v))
                .collect();
            vars.extend(parents.iter().map(|&v| (v, None)));
            self.factors.push(SFactor {
                rows: t.rows,
                vars,
                index: self.next_index,
            });
            self.next_index += 1;
        }
        if lu {
            let (du, nb) = (d as u64, (m + 1) as u64);
            flops += du * du * du / 3 + du * du * nb;
        }
        flops += (d * m) as u64;
        Some(flops)
    }
}

/// Flops of a whole ordering under the model, `None` if invalid.
pub fn ordering_flops(s: &Structure, order: &[usize]) -> Option<u64> {
    let mut s = s.clone();
    let mut total = 0;
    for &x in order {
        total += s.eliminate(x)?;
    }
    Some(total)
}

/// Plans `order` and reads its statistics (the truth the model is checked against).
pub fn candidate(g: &DynamicsGraph, order: &[usize]) -> Result<Candidate, String> {
    let names: Vec<String> = order
        .iter()
        .map(|&v| g.graph().var_name(VarId(v)).to_string())
        .collect();
    let plan = g
        .plan(&Ordering::Custom(names.clone()))
        .map_err(|e| e.to_string())?;
    Ok(Candidate {
        ordering: names,
        flops: plan.plan().flops(),
        width: plan.plan().bayes_tree().width(),
        fill_in: plan.plan().fill_in(),
        nanos: None,
    })
}

/// The named orderings, in the order of [`SearchResult::named`].
pub fn named_orderings() -> Vec<Ordering> {
    Ordering::all()
}

struct Bnb<'a> {
    start: Instant,
    budget: Duration,
    best: u64,
    best_order: Vec<usize>,
    nodes: u64,
    timed_out: bool,
    progress: &'a mut dyn FnMut(Progress),
    /// Fraction of the tree finished (sum over finished subtrees of 1 / Π branching).
    done: f64,
}

impl Bnb<'_> {
    fn dfs(
        &mut self,
        s: &Structure,
        order: &mut Vec<usize>,
        left: &mut Vec<usize>,
        cost: u64,
        weight: f64,
    ) {
        self.nodes += 1;
        if self.nodes.is_multiple_of(4096) {
            if self.start.elapsed() > self.budget {
                self.timed_out = true;
            }
            (self.progress)(Progress {
                fraction: self.done.min(1.0),
                best_flops: self.best,
            });
        }
        if self.timed_out {
            return;
        }
        if left.is_empty() {
            if cost < self.best {
                self.best = cost;
                self.best_order = order.clone();
            }
            self.done += weight;
            return;
        }
        // Children, cheapest step first.
        let mut kids: Vec<(u64, usize, Structure)> = Vec::with_capacity(left.len());
        for (i, &x) in left.iter().enumerate() {
            let mut t = s.clone();
            if let Some(f) = t.eliminate(x) {
                kids.push((cost + f, i, t));
            }
        }
        kids.sort_by_key(|k| k.0);
        let w = weight / left.len().max(1) as f64;
        self.done += w * (left.len() - kids.len()) as f64;
        for (c, i, t) in kids {
            if c >= self.best {
                self.done += w;
                continue;
            }
            let x = left.remove(i);
            order.push(x);
            self.dfs(&t, order, left, c, w);
            order.pop();
            left.insert(i, x);
            if self.timed_out {
                return;
            }
        }
    }
}

/// A small deterministic generator for the local search's moves.
struct Rng(u64);
impl Rng {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 33) as usize) % n
    }
}

/// Searches the orderings of `g` (see the module docs). `progress` is called now and then.
pub fn search(
    g: &DynamicsGraph,
    opts: &SearchOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<SearchResult, String> {
    let start = Instant::now();
    let s = Structure::new(g);
    let nvars = g.graph().num_variables();
    let mut named = Vec::new();
    let mut seeds: Vec<Vec<usize>> = Vec::new();
    for o in named_orderings() {
        let r = g.ordering(&o).map_err(|e| e.to_string()).and_then(|ord| {
            let order: Vec<usize> = ord.0.iter().map(|v| v.0).collect();
            let c = candidate(g, &order)?;
            if ordering_flops(&s, &order).is_some() {
                seeds.push(order);
            }
            Ok(c)
        });
        named.push((o.name().to_string(), r));
    }
    let mut best: Option<(u64, Vec<usize>)> = seeds
        .iter()
        .filter_map(|o| ordering_flops(&s, o).map(|f| (f, o.clone())))
        .min_by_key(|c| c.0);
    let mut evaluated = 0u64;
    let mut proved = false;
    let mut pool: Vec<(u64, Vec<usize>)> = Vec::new();
    if nvars <= EXHAUSTIVE_VARS {
        let mut bnb = Bnb {
            start,
            budget: opts.budget,
            best: best.as_ref().map(|b| b.0 + 1).unwrap_or(u64::MAX),
            best_order: Vec::new(),
            nodes: 0,
            timed_out: false,
            progress,
            done: 0.0,
        };
        let mut left: Vec<usize> = (0..nvars).collect();
        bnb.dfs(&s, &mut Vec::new(), &mut left, 0, 1.0);
        evaluated = bnb.nodes;
        proved = !bnb.timed_out;
        if !bnb.best_order.is_empty() && best.as_ref().is_none_or(|b| bnb.best < b.0) {
            best = Some((bnb.best, bnb.best_order.clone()));
        }
        (bnb.progress)(Progress {
            fraction: 1.0,
            best_flops: best.as_ref().map(|b| b.0).unwrap_or(0),
        });
    } else {
        let mut rng = Rng(opts.seed);
        let mut round = 0usize;
        while !seeds.is_empty() && start.elapsed() < opts.budget {
            // Restart from each seed in turn, then from the best so far.
            let mut cur = if round % (seeds.len() + 1) < seeds.len() {
                seeds[round % (seeds.len() + 1)].clone()
            } else {
                best.as_ref().expect("a valid seed").1.clone()
            };
            round += 1;
            let mut cur_f = ordering_flops(&s, &cur).expect("valid");
            let mut stale = 0;
            while stale < 40 * nvars && start.elapsed() < opts.budget {
                let (i, j) = (rng.below(nvars), rng.below(nvars));
                if i == j {
                    continue;
                }
                let mut cand = cur.clone();
                let x = cand.remove(i);
                cand.insert(j, x);
                evaluated += 1;
                match ordering_flops(&s, &cand) {
                    Some(f) if f <= cur_f => {
                        stale = if f < cur_f { 0 } else { stale + 1 };
                        cur = cand;
                        cur_f = f;
                        if best.as_ref().is_none_or(|b| f < b.0) {
                            best = Some((f, cur.clone()));
                        }
                    }
                    _ => stale += 1,
                }
                if evaluated.is_multiple_of(256) {
                    progress(Progress {
                        fraction: (start.elapsed().as_secs_f64() / opts.budget.as_secs_f64())
                            .min(1.0),
                        best_flops: best.as_ref().map(|b| b.0).unwrap_or(0),
                    });
                }
            }
            pool.push((cur_f, cur));
        }
        progress(Progress {
            fraction: 1.0,
            best_flops: best.as_ref().map(|b| b.0).unwrap_or(0),
        });
    }
    let (_, order) = best.ok_or("no ordering of substitution and dense-LU steps found")?;
    let mut best_c = candidate(g, &order)?;
    if opts.objective == Objective::Time {
        pool.push((best_c.flops, order));
        pool.extend(seeds.iter().map(|o| (0, o.clone())));
        pool.sort();
        pool.dedup_by(|a, b| a.1 == b.1);
        let mut fastest: Option<Candidate> = None;
        for (_, o) in pool.iter().take(16) {
            let mut c = candidate(g, o)?;
            c.nanos = Some(time_plan(g, &c.ordering)?);
            if fastest.as_ref().is_none_or(|f| c.nanos < f.nanos) {
                fastest = Some(c);
            }
        }
        best_c = fastest.expect("at least the best");
    }
    Ok(SearchResult {
        best: best_c,
        named,
        proved_optimal: proved,
        evaluated,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Nanoseconds per `solve_into` of the compiled executor (median of 7 batches).
fn time_plan(g: &DynamicsGraph, names: &[String]) -> Result<f64, String> {
    let plan = g
        .plan(&Ordering::Custom(names.to_vec()))
        .map_err(|e| e.to_string())?;
    let n = g.robot().dof();
    let mut ws = plan.new_workspace();
    let mut out = fgdyn_dynamics::Output::new(n);
    let q: Vec<f64> = (0..n).map(|j| 0.1 + 0.05 * j as f64).collect();
    let v: Vec<f64> = (0..n).map(|j| 0.3 - 0.02 * j as f64).collect();
    let input = fgdyn_dynamics::Input::new(&q, &v, &v, &v);
    let mut reps = 1usize;
    loop {
        let t = Instant::now();
        for _ in 0..reps {
            plan.solve_into(&mut ws, &input, &mut out)
                .map_err(|e| e.to_string())?;
        }
        if t.elapsed() > Duration::from_millis(5) {
            break;
        }
        reps *= 2;
    }
    let mut samples: Vec<f64> = (0..7)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..reps {
                let _ = plan.solve_into(&mut ws, std::hint::black_box(&input), &mut out);
            }
            t.elapsed().as_nanos() as f64 / reps as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    Ok(samples[3])
}
