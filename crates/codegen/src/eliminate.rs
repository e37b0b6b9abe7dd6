//! The elimination program of a [`Plan`] on symbolic values: every step's conditional, the
//! substitution of it into the other gathered factors, then back-substitution in reverse
//! elimination order — the same block operations as `fgdyn_elim`'s executors, unrolled.

use crate::expr::{Tape, E};
use crate::stacked::stacked;
use crate::sym::{check_pivot, eliminate_below, pivot_row, Conditional, PivotCheck, SymFactor};
use crate::CodegenError;
use fgdyn_elim::{FactorId, FactorKind, Graph, PivotMethod, Plan, VarId};
use std::collections::BTreeSet;

/// The outcome: every variable's solution and the run-time pivot tests.
pub struct Eliminated {
    /// Solution of every variable (indexed by `VarId.0`).
    pub solution: Vec<Vec<E>>,
    /// Pivot tests that are not decided at generation time.
    pub checks: Vec<PivotCheck>,
}

/// `[K | c] = A_x⁻¹ [A_v… | b]` by Gaussian elimination with the pivot rows chosen at generation
/// time from the sample state (partial pivoting on the sample values); the pivots are tested
/// at run time against the same relative tolerance as `fgdyn_elim`'s LU.
fn lu_solve(
    t: &mut Tape,
    d: usize,
    ax: &[E],
    rest: &mut [Vec<E>],
    name: &str,
    checks: &mut Vec<PivotCheck>,
) -> Result<(), CodegenError> {
    // Scale: every coefficient of the pivot rows (A_x and the separator blocks, not b).
    let (mut scale_const, mut scale) = (0.0f64, Vec::new());
    let ncoef = rest.len() - 1;
    for e in ax.iter().chain(rest[..ncoef].iter().flatten()) {
        match e {
            E::C(c) => scale_const = scale_const.max(c.abs()),
            n => scale.push(*n),
        }
    }
    // Row-major working copy of A_x; each rest block is d × cols column-major.
    let mut a: Vec<Vec<E>> = (0..d)
        .map(|r| (0..d).map(|c| ax[c * d + r]).collect())
        .collect();
    let mut perm: Vec<usize> = (0..d).collect();
    for k in 0..d {
        let p = pivot_row(t, &a, k, d);
        a.swap(k, p);
        perm.swap(k, p);
        check_pivot(a[k][k], (scale_const, &scale), name, checks)?;
        eliminate_below(t, &mut a, k, true);
    }
    // Solve each right-hand column: permute, forward (unit L), backward (U, inverse diagonal).
    for blk in rest.iter_mut() {
        let cols = blk.len() / d;
        for c in 0..cols {
            let col: Vec<E> = (0..d).map(|r| blk[c * d + perm[r]]).collect();
            let mut y = col;
            for i in 0..d {
                for k in 0..i {
                    let x = t.mul(a[i][k], y[k]);
                    y[i] = t.sub(y[i], x);
                }
            }
            for i in (0..d).rev() {
                for k in i + 1..d {
                    let x = t.mul(a[i][k], y[k]);
                    y[i] = t.sub(y[i], x);
                }
                y[i] = t.mul(y[i], a[i][i]);
            }
            blk[c * d..c * d + d].copy_from_slice(&y);
        }
    }
    Ok(())
}

/// `out −= B X` with `B` `r × d`, `X` `d × m`, `out` `r × m` (column-major).
fn sub_product(t: &mut Tape, out: &mut [E], b: &[E], x: &[E], r: usize, d: usize) {
    let m = x.len() / d;
    for j in 0..m {
        for i in 0..r {
            let mut acc = out[j * r + i];
            for k in 0..d {
                let p = t.mul(b[k * r + i], x[j * d + k]);
                acc = t.sub(acc, p);
            }
            out[j * r + i] = acc;
        }
    }
}

/// A square block (`d × d`, column-major) whose entries `(c, r)` and `(r, c)` are the same
/// function of the state ([`Tape::same_function`]) takes the upper one for both, so the lower
/// triangle's arithmetic is dead code: the articulated inertias of ABA and the composite
/// inertias of CRBA are symmetric, and an elimination does not know it.
fn symmetrize(t: &mut Tape, b: &mut [E], d: usize) {
    let scale = t.magnitude(b);
    for c in 0..d {
        for r in 0..c {
            let (up, low) = (b[c * d + r], b[r * d + c]);
            if up != low && t.same_function(up, low, scale) {
                b[r * d + c] = up;
            }
        }
    }
}

/// Runs the elimination of `plan` on the symbolic value arena `values` of `graph`.
///
/// `closed_loops` (a closed mechanism's plan): the stacked steps (the plan's QR and null-space
/// QR steps, the latter from the minimum-norm torques of redundant actuation) are generated
/// ([`stacked`]; for trees they stay an error: the plan executor's
/// Householder QR is what `solve_into` runs there, and a tree's stacked steps come from generic
/// orderings only), and the plan may leave residual rows (hard rows on no variable, e.g. the
/// closure rows of inverse dynamics that only restate the given q̈), which are not generated:
/// the given values are not checked against them. Otherwise such a plan is an error.
pub fn eliminate(
    t: &mut Tape,
    graph: &Graph,
    plan: &Plan,
    values: &[E],
    closed_loops: bool,
) -> Result<Eliminated, CodegenError> {
    let mut factors: Vec<Option<SymFactor>> = vec![None; plan.factors().len()];
    for (f, slot) in factors.iter_mut().enumerate().take(graph.num_factors()) {
        let id = FactorId(f);
        let blocks = graph
            .factor_blocks(id)
            .enumerate()
            .map(|(k, (v, _))| (v, values[graph.block_range(id, k)].to_vec()))
            .collect();
        *slot = Some(SymFactor {
            rows: graph.factor_rows(id),
            blocks,
            rhs: values[graph.rhs_range(id)].to_vec(),
        });
    }
    if !plan.leftovers().is_empty() && !closed_loops {
        return Err(CodegenError::Unsupported(
            "the plan leaves residual rows (an over-determined system): not generated".into(),
        ));
    }
    let mut checks = Vec::new();
    // Conditionals x = c − Σ K_v s_v, in elimination order.
    let mut conditionals: Vec<Conditional> = Vec::new();
    for step in plan.steps() {
        let x = step.variable;
        let d = plan.var_dim(x);
        let name = plan.var_name(x).to_string();
        let (p, sign) = match step.method {
            PivotMethod::Substitution { factor, sign } => (factor, Some(sign)),
            PivotMethod::DenseLu { factor } => (factor, None),
            PivotMethod::Qr | PivotMethod::NullSpaceQr if closed_loops => {
                let gathered: Vec<(SymFactor, bool)> = (step.gathered.iter())
                    .map(|&f| {
                        let soft = plan.factors()[f].kind == FactorKind::Soft;
                        (factors[f].take().expect("gathered factor is live"), soft)
                    })
                    .collect();
                let mut st = stacked(t, (x, d), &gathered, plan, &name, &mut checks)?;
                for &dst in &step.produced {
                    let info = &plan.factors()[dst];
                    let out = match info.kind {
                        FactorKind::Hard => st.hard.take(),
                        FactorKind::Soft => st.soft.take(),
                    };
                    let theirs: BTreeSet<VarId> = info.vars.iter().copied().collect();
                    // Soft rows may be more than the plan's (rank-deficient, see `stacked`).
                    let fits = |f: &SymFactor| {
                        f.blocks.iter().map(|(v, _)| *v).collect::<BTreeSet<_>>() == theirs
                            && (f.rows == info.rows
                                || (info.kind == FactorKind::Soft && f.rows > info.rows))
                    };
                    match out {
                        Some(f) if fits(&f) => factors[dst] = Some(f),
                        _ => {
                            return Err(CodegenError::Internal(format!(
                                "stacked step eliminating {name}: produced factor unlike the \
                                 plan's"
                            )))
                        }
                    }
                }
                conditionals.push(st.conditional);
                continue;
            }
            m => {
                return Err(CodegenError::Unsupported(format!(
                    "eliminating {name} needs a {} step: code is generated for plans of \
                     substitution and dense-LU steps only (the paper's orderings, most others)",
                    m.name()
                )))
            }
        };
        let pf = factors[p].take().expect("pivot factor is live");
        let ax = pf.block(x).expect("pivot has the frontal").to_vec();
        let mut parents: Vec<(VarId, Vec<E>)> =
            pf.blocks.iter().filter(|(v, _)| *v != x).cloned().collect();
        let mut c = pf.rhs.clone();
        match sign {
            Some(s) => {
                for e in parents.iter_mut().flat_map(|(_, b)| b.iter_mut()) {
                    *e = t.mul(*e, E::C(s));
                }
                for e in c.iter_mut() {
                    *e = t.mul(*e, E::C(s));
                }
            }
            None => {
                let mut rest: Vec<Vec<E>> = parents.iter().map(|(_, b)| b.clone()).collect();
                rest.push(c);
                lu_solve(t, d, &ax, &mut rest, &name, &mut checks)?;
                c = rest.pop().expect("rhs");
                for ((_, b), r) in parents.iter_mut().zip(rest) {
                    *b = r;
                }
            }
        }
        let targets = step.gathered.iter().copied().filter(|&f| f != p);
        for (tgt, &dst) in targets.zip(&step.produced) {
            let tf = factors[tgt].take().expect("gathered factor is live");
            let r = tf.rows;
            let bx = tf
                .block(x)
                .expect("gathered factor has the frontal")
                .to_vec();
            let mut blocks: Vec<(VarId, Vec<E>)> =
                tf.blocks.iter().filter(|(v, _)| *v != x).cloned().collect();
            for (v, k) in &parents {
                let pos = match blocks.iter().position(|(w, _)| w == v) {
                    Some(i) => i,
                    None => {
                        blocks.push((*v, vec![E::C(0.0); r * plan.var_dim(*v)]));
                        blocks.len() - 1
                    }
                };
                sub_product(t, &mut blocks[pos].1, &bx, k, r, d);
            }
            let mut rhs = tf.rhs.clone();
            sub_product(t, &mut rhs, &bx, &c, r, d);
            let ours: BTreeSet<VarId> = blocks.iter().map(|(v, _)| *v).collect();
            let theirs: BTreeSet<VarId> = plan.factors()[dst].vars.iter().copied().collect();
            if ours != theirs {
                return Err(CodegenError::Internal(format!(
                    "step eliminating {name}: produced factor on other variables than the plan's"
                )));
            }
            for (v, b) in blocks.iter_mut() {
                if plan.var_dim(*v) == r {
                    symmetrize(t, b, r);
                }
            }
            factors[dst] = Some(SymFactor {
                rows: r,
                blocks,
                rhs,
            });
        }
        conditionals.push((x, parents, c));
    }
    // Back-substitution in reverse elimination order.
    let mut solution: Vec<Vec<E>> = vec![Vec::new(); graph.num_variables()];
    for (x, parents, c) in conditionals.iter().rev() {
        let d = c.len();
        let mut sol = c.clone();
        for (v, k) in parents {
            let s = solution[v.0].clone();
            sub_product(t, &mut sol, k, &s, d, s.len());
        }
        solution[x.0] = sol;
    }
    Ok(Eliminated { solution, checks })
}
