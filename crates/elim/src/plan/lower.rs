//! The plan lowered to the compiled executor's program ([`FastProgram`], `crate::fast`): the
//! steps of a plan made only of substitution and dense-LU pivots become a flat list of
//! fixed-size block operations on block locations (copy on write), with each LU pivot's
//! magnitude terms ([`MagTerm`]) and the back-substitution.

use super::{FactorOrigin, NumStep, Plan};
use crate::fast::{
    AxpyOp, Back, FastProgram, GemmOp, History, Loc, MagTerm, Op, ReplayLocs, Shape, ARENA, NONE,
};
use crate::graph::{BlockKind, FactorKind, VarId};

struct Lower {
    arena: usize,
}

impl Lower {
    fn alloc(&mut self, n: usize) -> Loc {
        let o = self.arena;
        self.arena += n;
        o as u32 | ARENA
    }
}

/// Lowers `plan`, or `None` if it has stacked (QR) steps or blocks too large for the
/// compiled kernels.
pub(super) fn lower(plan: &Plan) -> Option<FastProgram> {
    if plan.values_len >= ARENA as usize
        || plan.arena_len >= ARENA as usize
        || plan.var_dims.iter().any(|&d| d > 6)
    {
        return None;
    }
    let mut var_offset = vec![0usize; plan.var_dims.len()];
    for c in &plan.conditionals {
        var_offset[c.frontal.0] = c.frontal_offset;
    }
    let nf = plan.factors.len();
    // Per plan factor: location of each block (in `vars` order) and of the rhs.
    let mut blocks: Vec<Vec<Loc>> = vec![Vec::new(); nf];
    // Magnitude history of every block (as `blocks`).
    let mut mags: Vec<Vec<History>> = vec![Vec::new(); nf];
    let mut rhs: Vec<Loc> = vec![NONE; nf];
    let mut low = Lower { arena: 0 };
    let mut mag_terms = Vec::new();
    for (f, fi) in plan.factors.iter().enumerate() {
        if matches!(fi.origin, FactorOrigin::Original(_)) {
            blocks[f] = fi
                .col_of
                .iter()
                .map(|&c| (fi.offset + c * fi.rows) as Loc)
                .collect();
            rhs[f] = (fi.offset + fi.cols * fi.rows) as Loc;
            for (i, &c) in fi.col_of.iter().enumerate() {
                // Its largest entry (±I: 1).
                let len = match fi.block_kinds[i].sign() {
                    Some(_) => 0,
                    None => fi.rows * plan.var_dims[fi.vars[i].0],
                };
                if len > u16::MAX as usize {
                    return None;
                }
                let term = MagTerm {
                    scale: 1.0,
                    a: (fi.offset + c * fi.rows) as Loc,
                    b: NONE,
                    a_len: len as u16,
                    b_len: 0,
                };
                mags[f].push(History::default().with(term));
            }
        }
    }

    let mut ops = Vec::new();
    let mut lu_cols = Vec::new();
    let mut back = Vec::with_capacity(plan.steps.len());
    let mut terms = Vec::new();
    let mut scratch = 0usize;
    let mut replay = ReplayLocs::new();
    for (k, step) in plan.steps.iter().enumerate() {
        let NumStep::Subst {
            sign,
            pivot,
            lu,
            targets,
            ..
        } = &step.num
        else {
            return None;
        };
        let cond = &plan.conditionals[k];
        let d = cond.dim;
        let block_of = |f: usize, v: VarId, blocks: &Vec<Vec<Loc>>| -> Option<Loc> {
            plan.factors[f]
                .vars
                .iter()
                .position(|&w| w == v)
                .map(|i| blocks[f][i])
        };
        // The conditional x = σ (c − Σ K_v v).
        replay.piv.push(match lu {
            None => NONE,
            Some(_) => block_of(*pivot, cond.frontal, &blocks)?,
        });
        let (csign, c_loc, k_locs): (f64, Loc, Vec<Loc>) = match lu {
            None => (
                *sign,
                rhs[*pivot],
                cond.parents
                    .iter()
                    .map(|&v| block_of(*pivot, v, &blocks).expect("parent in pivot"))
                    .collect(),
            ),
            Some(_) => {
                if d > 6 {
                    return None;
                }
                let m: usize = cond.parents.iter().map(|&v| plan.var_dims[v.0]).sum();
                let g = low.alloc(d * (m + 1));
                let first = lu_cols.len();
                let mut kl = Vec::new();
                let mut col = 0;
                for &v in &cond.parents {
                    let dv = plan.var_dims[v.0];
                    lu_cols.push((block_of(*pivot, v, &blocks)?, dv as u16));
                    kl.push(g + (col * d) as u32);
                    col += dv;
                }
                lu_cols.push((rhs[*pivot], 1));
                scratch = scratch.max(d * (d + m + 1));
                let xi = plan.factors[*pivot]
                    .vars
                    .iter()
                    .position(|&w| w == cond.frontal)?;
                let m0 = mag_terms.len();
                let mut h = &mags[*pivot][xi];
                while let Some(node) = &h.0 {
                    mag_terms.push(node.0);
                    h = &node.1;
                }
                ops.push(Op::Lu {
                    d: d as u16,
                    ncols: (m + 1) as u16,
                    a: block_of(*pivot, cond.frontal, &blocks)?,
                    cols: (first as u32, lu_cols.len() as u32),
                    g,
                    mags: (m0 as u32, u16::try_from(mag_terms.len() - m0).ok()?),
                });
                (1.0, g + (m * d) as u32, kl)
            }
        };
        // Substitute into every target: dst_v = src_v − A_Tx (σ K_v), dst_b = src_b − A_Tx (σ c).
        for t in targets {
            let src = &plan.factors[t.src];
            let dst = &plan.factors[t.dst];
            let r = src.rows;
            let x_loc = block_of(t.src, cond.frontal, &blocks)?;
            replay.tx.push(x_loc);
            let (x_blk, x_len) =
                match src.block_kinds[src.vars.iter().position(|&w| w == cond.frontal)?] {
                    BlockKind::Dense => (x_loc, (r * d) as u16),
                    _ => (NONE, 0),
                };
            let x_kind = src.block_kinds[src.vars.iter().position(|&w| w == cond.frontal)?];
            let mut update = |low: &mut Lower, c_old: Loc, b: Loc, n: usize| -> Loc {
                let c_new = if c_old != NONE && c_old & ARENA != 0 {
                    c_old
                } else {
                    low.alloc(r * n)
                };
                match x_kind {
                    BlockKind::Dense => ops.push(Op::Gemm(GemmOp {
                        shape: Shape::of(r, d, n),
                        m: r as u8,
                        k: d as u8,
                        n: n as u8,
                        alpha: -csign,
                        a: x_loc,
                        b,
                        c_old,
                        c_new,
                    })),
                    _ => ops.push(Op::Axpy(AxpyOp {
                        len: (r * n) as u16,
                        alpha: -csign * x_kind.sign().unwrap_or(1.0),
                        b,
                        c_old,
                        c_new,
                    })),
                }
                c_new
            };
            if r > 255 || d > 255 {
                return None;
            }
            let mut new_blocks = Vec::with_capacity(dst.vars.len());
            let mut new_mags = Vec::with_capacity(dst.vars.len());
            for &v in &dst.vars {
                let i = src.vars.iter().position(|&w| w == v);
                let old = i.map_or(NONE, |i| blocks[t.src][i]);
                let old_mag = i.map(|i| mags[t.src][i].clone()).unwrap_or_default();
                let (loc, mag) = match cond.parents.iter().position(|&p| p == v) {
                    Some(pi) => {
                        let loc = update(&mut low, old, k_locs[pi], plan.var_dims[v.0]);
                        let term = MagTerm {
                            scale: csign.abs(),
                            a: x_blk,
                            b: k_locs[pi],
                            a_len: x_len,
                            b_len: (d * plan.var_dims[v.0]) as u16,
                        };
                        (loc, old_mag.with(term))
                    }
                    None => (old, old_mag),
                };
                new_blocks.push(loc);
                new_mags.push(mag);
            }
            let old_rhs = rhs[t.src];
            rhs[t.dst] = update(&mut low, old_rhs, c_loc, 1);
            blocks[t.dst] = new_blocks;
            mags[t.dst] = new_mags;
        }
        // The replay's gains: scalar parent column j of `K` (the conditional's `σ` apart).
        for (pi, &v) in cond.parents.iter().enumerate() {
            for o in 0..plan.var_dims[v.0] {
                replay.gain.push(k_locs[pi] + (o * d) as u32);
            }
        }
        replay.sign.push(csign);
        replay.tx_off.push(replay.tx.len());
        replay.gain_off.push(replay.gain.len());
        let first = terms.len();
        for (pi, &v) in cond.parents.iter().enumerate() {
            terms.push((
                k_locs[pi],
                var_offset[v.0] as u32,
                plan.var_dims[v.0] as u16,
            ));
        }
        back.push(Back {
            d: d as u16,
            x: cond.frontal_offset as u32,
            sign: csign,
            c: c_loc,
            terms: first..terms.len(),
        });
    }
    let leftovers = plan
        .leftovers
        .iter()
        .map(|&f| {
            (
                rhs[f],
                plan.factors[f].rows as u16,
                plan.factors[f].kind == FactorKind::Hard,
            )
        })
        .collect();
    let scratch_loc = low.alloc(scratch);
    Some(FastProgram {
        ops,
        lu_cols,
        back,
        terms,
        leftovers,
        mag_terms,
        scratch: scratch_loc,
        replay,
        arena_len: low.arena,
        values_len: plan.values_len,
        solution_len: plan.solution_len,
    })
}
