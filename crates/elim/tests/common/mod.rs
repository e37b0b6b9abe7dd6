#![allow(dead_code)]
//! Test helpers: dense assembly of a graph and random block graphs.

use fgdyn_elim::{BlockKind, FactorId, FactorKind, Graph, VarId};
use nalgebra::{DMatrix, DVector};

/// Dense `(A_hard, b_hard, A_soft, b_soft)` of the graph with the given values.
pub fn dense(
    g: &Graph,
    values: &[f64],
) -> (DMatrix<f64>, DVector<f64>, DMatrix<f64>, DVector<f64>) {
    let sys = g.dense(values).unwrap();
    let (h, n) = (sys.hard_rows, sys.cols);
    let a = DMatrix::from_row_slice(sys.rows, n, &sys.a);
    let b = DVector::from_column_slice(&sys.b);
    (
        a.rows(0, h).into_owned(),
        b.rows(0, h).into_owned(),
        a.rows(h, sys.rows - h).into_owned(),
        b.rows(h, sys.rows - h).into_owned(),
    )
}

/// Relative error `‖x − y‖ / max(1, ‖y‖)`.
pub fn rel_err(x: &[f64], y: &DVector<f64>) -> f64 {
    let d = DVector::from_column_slice(x) - y;
    d.norm() / y.norm().max(1.0)
}

/// Tiny deterministic generator (xorshift) for values.
pub struct Rng(pub u64);
impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }
    /// Uniform in [-1, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// Structure of a random square hard system.
#[derive(Debug, Clone)]
pub struct Spec {
    pub dims: Vec<usize>,
    /// For every variable: its other variables in its own factor.
    pub links: Vec<Vec<usize>>,
    /// Own-block kind selector: 0 identity, 1 negative identity, 2 dense.
    pub own_kind: Vec<u8>,
    /// Merge the own factor of variable i with that of i+1 (when both unmerged).
    pub merge: Vec<bool>,
}

/// Builds the random square graph: every variable has an "own" hard factor with `dim` rows;
/// some consecutive own factors are merged into one stacked factor (forcing QR steps).
pub fn build(spec: &Spec) -> Graph {
    build_mixed(spec, &[])
}

/// Like [`build`], but the own factor of the group starting at variable `i` is soft when
/// `soft[i]`, and every variable gets a soft identity regulariser: a well-posed equality
/// constrained least-squares problem.
pub fn build_mixed(spec: &Spec, soft: &[bool]) -> Graph {
    let mixed = !soft.is_empty();
    let mut g = Graph::new();
    let n = spec.dims.len();
    let vars: Vec<VarId> = (0..n)
        .map(|i| g.add_variable(format!("v{i}"), spec.dims[i]))
        .collect();
    let mut i = 0;
    while i < n {
        let merged = i + 1 < n && spec.merge[i];
        let group: Vec<usize> = if merged { vec![i, i + 1] } else { vec![i] };
        let rows: usize = group.iter().map(|&v| spec.dims[v]).sum();
        let mut blocks: Vec<(VarId, BlockKind)> = Vec::new();
        for &v in &group {
            let kind = if merged {
                BlockKind::Dense
            } else {
                match spec.own_kind[v] {
                    0 => BlockKind::Identity,
                    1 => BlockKind::NegIdentity,
                    _ => BlockKind::Dense,
                }
            };
            blocks.push((vars[v], kind));
        }
        for &v in &group {
            for &l in &spec.links[v] {
                if !blocks.iter().any(|(w, _)| w.0 == l) {
                    blocks.push((vars[l], BlockKind::Dense));
                }
            }
        }
        let kind = if mixed && soft[i] {
            FactorKind::Soft
        } else {
            FactorKind::Hard
        };
        g.add_factor(kind, rows, &blocks).unwrap();
        i += group.len();
    }
    if mixed {
        for &v in &vars {
            g.add_factor(
                FactorKind::Soft,
                spec.dims[v.0],
                &[(v, BlockKind::Identity)],
            )
            .unwrap();
        }
    }
    g
}

/// Random values: own blocks well conditioned (dense ones = 2·I + noise), links small.
pub fn fill(g: &Graph, rng: &mut Rng) -> Vec<f64> {
    let mut v = g.new_values();
    for f in 0..g.num_factors() {
        let fid = FactorId(f);
        let r = g.factor_rows(fid);
        let blocks: Vec<_> = g.factor_blocks(fid).collect();
        // Own variables are those at the start whose dims sum to rows.
        let mut own_cols = 0;
        let mut row_off = 0;
        for (bi, (var, kind)) in blocks.iter().enumerate() {
            let dim = g.var_dim(*var);
            let own = own_cols < r;
            let range = g.block_range(fid, bi);
            if *kind == BlockKind::Dense {
                for j in 0..dim {
                    for i in 0..r {
                        let diag = own && i == row_off + j;
                        let s = if own { 0.3 } else { 0.4 };
                        v[range.start + i + j * r] =
                            s * rng.uniform() + if diag { 2.0 } else { 0.0 };
                    }
                }
            }
            if own {
                own_cols += dim;
                row_off += dim;
            }
        }
        for x in &mut v[g.rhs_range(fid)] {
            *x = rng.uniform() * 3.0;
        }
    }
    v
}

/// Twist-like recursions of a chain of `n` links, as the dynamics graphs write them:
/// variables `V0 … V{n-1}` (dimension 6) then `q0 … q{n-1}` (1), factors `V0 = b` and
/// `V_i − A V_{i−1} − s q_i = b`. Returns `(V, q)`.
pub fn twist_chain(g: &mut Graph, n: usize) -> (Vec<VarId>, Vec<VarId>) {
    let v: Vec<VarId> = (0..n).map(|i| g.add_variable(format!("V{i}"), 6)).collect();
    let q: Vec<VarId> = (0..n).map(|i| g.add_variable(format!("q{i}"), 1)).collect();
    g.add_factor(FactorKind::Hard, 6, &[(v[0], BlockKind::Identity)])
        .unwrap();
    for i in 1..n {
        g.add_factor(
            FactorKind::Hard,
            6,
            &[
                (v[i], BlockKind::Identity),
                (v[i - 1], BlockKind::Dense),
                (q[i], BlockKind::Dense),
            ],
        )
        .unwrap();
    }
    (v, q)
}

/// The KKT system of min ‖S x − d‖² s.t. H x = e: `[SᵀS Hᵀ; H 0] [x; λ] = [Sᵀd; e]`.
pub fn kkt_system(
    h: &DMatrix<f64>,
    e: &DVector<f64>,
    s: &DMatrix<f64>,
    d: &DVector<f64>,
) -> (DMatrix<f64>, DVector<f64>) {
    let (n, m) = (h.ncols(), h.nrows());
    let mut k = DMatrix::zeros(n + m, n + m);
    k.view_mut((0, 0), (n, n)).copy_from(&(s.transpose() * s));
    k.view_mut((0, n), (n, m)).copy_from(&h.transpose());
    k.view_mut((n, 0), (m, n)).copy_from(h);
    let mut r = DVector::zeros(n + m);
    r.rows_mut(0, n).copy_from(&(s.transpose() * d));
    r.rows_mut(n, m).copy_from(e);
    (k, r)
}

/// The links of variable `i` of `n` to the variables `picks` (taken modulo `n`), itself and
/// repeats dropped, sorted: the "mesh" topology of the random graphs.
pub fn other_links(i: usize, n: usize, picks: [usize; 2]) -> Vec<usize> {
    let mut l: Vec<usize> = picks.iter().map(|&p| p % n).filter(|&j| j != i).collect();
    l.sort_unstable();
    l.dedup();
    l
}
