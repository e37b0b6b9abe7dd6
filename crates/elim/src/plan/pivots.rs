//! One function per [`PivotMethod`]: each writes the numeric operations of its step
//! ([`NumStep`]), pushes the factors it produces and counts its flops (back-substitution
//! apart, counted by the caller).
//!
//! Substitution and dense LU read the conditional from the pivot factor alone (its parents
//! are exactly the pivot's other variables) and substitute it into every other gathered
//! factor, which keeps its own identity and structure ([`by_pivot`]); QR and the null-space
//! method stack every gathered row ([`stacked`]).

use super::build::{Builder, Gathered};
use super::{AsmEntry, DenseStep, FactorInfo, FactorOrigin, NumStep, Target};
use crate::graph::{BlockKind, FactorKind, VarId};
use std::collections::BTreeSet;

/// What a pivot function hands back to the step: the conditional's parents (in its column
/// order), the numeric step, the factors produced and the step's flops so far.
pub(super) struct Eliminated {
    pub(super) parents: Vec<VarId>,
    pub(super) num: NumStep,
    pub(super) produced: Vec<usize>,
    pub(super) flops: u64,
}

/// The step a pivot function writes: step `k` eliminates `x` from the factors `g`.
pub(super) struct At<'a> {
    pub(super) k: usize,
    pub(super) x: VarId,
    pub(super) g: &'a Gathered,
}

/// Scratch sizes of the numeric phase, the maxima over all steps: the stacked matrix (or the
/// LU pivot with its right-hand blocks), the null-space method's `V` and `β`.
#[derive(Default)]
pub(super) struct Scratch {
    pub(super) stacked: usize,
    pub(super) v: usize,
    pub(super) beta: usize,
}

/// Arena slot of the magnitude of `f`'s block on `v`.
fn mag_slot(f: &FactorInfo, v: VarId) -> Option<usize> {
    f.vars.iter().position(|&w| w == v).map(|i| f.mag_off + i)
}

/// [`PivotMethod::Substitution`](super::PivotMethod::Substitution): the pivot `p` has a
/// `sign · I` block on `x`, so `x = sign (b − Σ A_s s)` is copied from its blocks.
pub(super) fn substitution(b: &mut Builder, at: &At, p: usize, sign: f64) -> Eliminated {
    by_pivot(b, at, p, sign, None)
}

/// [`PivotMethod::DenseLu`](super::PivotMethod::DenseLu): the pivot `p` has exactly `dim(x)`
/// rows; its `x` block is factorised (LU with partial pivoting) and solves the other blocks.
pub(super) fn dense_lu(b: &mut Builder, at: &At, p: usize, scratch: &mut Scratch) -> Eliminated {
    let xcol = b.factors[p].col(at.x).expect("pivot has x").0;
    let mut e = by_pivot(b, at, p, 1.0, Some(xcol));
    let d = b.dim(at.x);
    let m: usize = e.parents.iter().map(|&v| b.dim(v)).sum();
    let (du, nb) = (d as u64, (m + 1) as u64);
    e.flops += du * du * du / 3 + du * du * nb;
    scratch.stacked = scratch.stacked.max(d * (d + m + 1));
    e
}

/// The conditional read from pivot `p` (copied with `sign`, or solved by its `x` block at
/// column `lu`), substituted into every other gathered factor.
fn by_pivot(b: &mut Builder, at: &At, p: usize, sign: f64, lu: Option<usize>) -> Eliminated {
    let (k, x, gathered) = (at.k, at.x, &at.g.all);
    let d = b.dim(x);
    let pf = b.factors[p].clone();
    let mut parents: Vec<VarId> = pf.vars.iter().copied().filter(|&v| v != x).collect();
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
    let x_mag = mag_slot(&pf, x).expect("pivot has x");
    let gain_blocks: Vec<(usize, usize)> = parents
        .iter()
        .zip(&gcol)
        .map(|(&v, &c)| (c, b.dim(v)))
        .collect();
    let mut produced = Vec::new();
    let mut flops: u64 = 0;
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
                    mag_slot(&tf, v),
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
    Eliminated {
        parents,
        num: NumStep::Subst {
            sign,
            pivot: p,
            lu,
            gcopy,
            targets,
            x_mag,
            gain_blocks,
        },
        produced,
        flops,
    }
}

/// Multiply-adds of Householder QR factorising `fact` columns of a `rows × cols` matrix.
fn qr_flops(rows: u64, fact: u64, cols: u64) -> u64 {
    (0..fact).map(|j| 2 * (rows - j) * (cols - j)).sum::<u64>()
}

/// [`PivotMethod::Qr`](super::PivotMethod::Qr): Householder QR of the stacked hard rows on
/// the `x` columns (`r_h ≥ dim(x)`); the soft rows receive `x` by substitution.
pub(super) fn qr(b: &mut Builder, at: &At, scratch: &mut Scratch) -> Eliminated {
    let (x, g) = (at.x, at.g);
    let (mut e, ncols) = stacked(b, at, scratch);
    let m = ncols - b.dim(x) - 1;
    let (du, rhu, rsu, nb) = (b.dim(x) as u64, g.r_h as u64, g.r_s as u64, (m + 1) as u64);
    e.flops += qr_flops(rhu, du, ncols as u64) + du * du * nb / 2 + rsu * du * nb;
    e
}

/// [`PivotMethod::NullSpaceQr`](super::PivotMethod::NullSpaceQr): fewer hard rows than
/// `dim(x)`: an LQ factorisation of the hard rows fixes `x` in their row space, QR of the
/// soft rows the rest; the remaining soft rows go on as a soft factor.
pub(super) fn null_space_qr(b: &mut Builder, at: &At, scratch: &mut Scratch) -> Eliminated {
    let (d, g) = (b.dim(at.x), at.g);
    let (mut e, ncols) = stacked(b, at, scratch);
    let m = ncols - d - 1;
    scratch.v = scratch.v.max(d * d);
    scratch.beta = scratch.beta.max(d);
    let (du, rhu, rsu, nb) = (d as u64, g.r_h as u64, g.r_s as u64, (m + 1) as u64);
    let ny = du - rhu;
    e.flops += 2 * rhu * du * (rhu + rsu)
        + rhu * rhu * nb / 2
        + rsu * rhu * nb
        + qr_flops(rsu, ny, ny + nb)
        + ny * ny * nb / 2
        + 2 * rhu * du * nb;
    e
}

/// Every gathered row stacked (hard first) into one matrix of columns
/// `[x | hard separator | soft-only separator | b]`, and the factors left: hard output rows
/// only involve the hard factors' variables, the soft ones also everything `x` depends on.
/// Returns the step (no flops yet) and the stacked matrix's column count.
fn stacked(b: &mut Builder, at: &At, scratch: &mut Scratch) -> (Eliminated, usize) {
    let (k, x, g) = (at.k, at.x, at.g);
    let d = b.dim(x);
    let (r_h, r_s) = (g.r_h, g.r_s);
    let collect = |b: &Builder, fs: &[usize]| -> BTreeSet<VarId> {
        fs.iter()
            .flat_map(|&f| b.factors[f].vars.iter().copied())
            .filter(|&v| v != x)
            .collect()
    };
    let hard_set = collect(b, &g.hard);
    let mut hard_sep: Vec<VarId> = hard_set.iter().copied().collect();
    b.sort_by_pos(&mut hard_sep);
    let mut soft_only: Vec<VarId> = collect(b, &g.soft)
        .into_iter()
        .filter(|v| !hard_set.contains(v))
        .collect();
    b.sort_by_pos(&mut soft_only);
    let m_h: usize = hard_sep.iter().map(|&v| b.dim(v)).sum();
    let sep: Vec<VarId> = hard_sep.iter().chain(soft_only.iter()).copied().collect();
    let mut mcol = Vec::with_capacity(sep.len());
    let mut m = 0;
    for &v in &sep {
        mcol.push(d + m);
        m += b.dim(v);
    }
    let ncols = d + m + 1;
    let mut asm = Vec::with_capacity(g.all.len());
    let mut row = 0;
    for &f in g.hard.iter().chain(&g.soft) {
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
    let mut produced = Vec::new();
    let mut mk = |b: &mut Builder, kind, rows, vars: &[VarId]| {
        (rows > 0).then(|| {
            let f = b.push_factor(
                kind,
                rows,
                vars.to_vec(),
                vec![BlockKind::Dense; vars.len()],
                FactorOrigin::Step(k),
                g.all.clone(),
                None,
            );
            produced.push(f);
            f
        })
    };
    let out_hard = mk(b, FactorKind::Hard, hard_out, &hard_sep);
    let out_soft = mk(b, FactorKind::Soft, soft_out, &sep);
    let slots = |b: &Builder, fs: &[usize], v: VarId| -> Vec<usize> {
        fs.iter()
            .filter_map(|&f| mag_slot(&b.factors[f], v))
            .collect()
    };
    let x_mags_hard = slots(b, &g.hard, x);
    let x_mags_soft = slots(b, &g.soft, x);
    let mut out_mags = Vec::new();
    for out in [out_hard, out_soft].into_iter().flatten() {
        for (i, &v) in b.factors[out].vars.iter().enumerate() {
            out_mags.push((b.factors[out].mag_off + i, slots(b, &g.all, v)));
        }
    }
    scratch.stacked = scratch.stacked.max((r_h + r_s) * ncols);
    // With enough hard rows x depends on the hard separator only.
    let parents = if r_h >= d { hard_sep } else { sep };
    let num = NumStep::Dense(Box::new(DenseStep {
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
    }));
    (
        Eliminated {
            parents,
            num,
            produced,
            flops: 0,
        },
        ncols,
    )
}
