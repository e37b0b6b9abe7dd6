//! Elimination orderings on whole block variables.
//!
//! * `natural` — variables in the order they were added.
//! * `colamd` — faer's COLAMD on the factor × variable block incidence matrix (the pattern of
//!   the block Jacobian, so it minimises fill of its QR factor `R`).
//! * `amd` — faer's AMD on the block-variable adjacency (the pattern of `AᵀA`).
//! * `nd` — nested dissection by METIS (`METIS_NodeND`) on the block-variable adjacency,
//!   vertices weighted by their dimension. Graphs with at most 3 variables or no edges use the
//!   natural order.
//! * `md` — exact minimum degree, implemented here: repeatedly eliminate the variable whose
//!   current neighbours in the elimination graph have the smallest total dimension (ties by
//!   lowest index), then connect its neighbours into a clique.
//! * `custom` — a user list of names.

use crate::faer_orderings;
use crate::graph::{Graph, VarId};
use crate::ElimError;
use std::str::FromStr;

/// An elimination order: `0[k]` is eliminated k-th.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ordering(pub Vec<VarId>);

impl Ordering {
    /// The variables in elimination order.
    pub fn as_slice(&self) -> &[VarId] {
        &self.0
    }
    /// Number of variables.
    pub fn len(&self) -> usize {
        self.0.len()
    }
    /// Whether there are no variables.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    /// Checks this is a permutation of `graph`'s variables.
    pub fn check(&self, graph: &Graph) -> Result<(), ElimError> {
        let n = graph.num_variables();
        let mut seen = vec![false; n];
        let mut dup = Vec::new();
        for &v in &self.0 {
            if v.0 >= n {
                return Err(ElimError::UnknownVariable(v.0));
            }
            if seen[v.0] {
                dup.push(graph.var_name(v).to_string());
            }
            seen[v.0] = true;
        }
        if !dup.is_empty() {
            return Err(ElimError::InvalidOrdering {
                reason: "duplicate variables".into(),
                variables: dup,
            });
        }
        let missing: Vec<String> = (0..n)
            .filter(|&i| !seen[i])
            .map(|i| graph.var_name(VarId(i)).to_string())
            .collect();
        if !missing.is_empty() {
            return Err(ElimError::InvalidOrdering {
                reason: "missing variables".into(),
                variables: missing,
            });
        }
        Ok(())
    }
}

/// How to compute an [`Ordering`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OrderingMethod {
    /// Order of creation.
    Natural,
    /// faer COLAMD on the factor × variable incidence.
    Colamd,
    /// faer AMD on the variable adjacency.
    Amd,
    /// METIS nested dissection.
    NestedDissection,
    /// Exact minimum degree (ours).
    MinDegree,
    /// A user list of variable names (all variables, each once).
    Custom(Vec<String>),
}

impl FromStr for OrderingMethod {
    type Err = ElimError;
    /// `natural`, `colamd`, `amd`, `nd`, `md`; `custom` gives an empty name list, and
    /// `custom:a,b,c` a list.
    fn from_str(s: &str) -> Result<Self, ElimError> {
        Ok(match s {
            "natural" => Self::Natural,
            "colamd" => Self::Colamd,
            "amd" => Self::Amd,
            "nd" => Self::NestedDissection,
            "md" => Self::MinDegree,
            "custom" => Self::Custom(Vec::new()),
            _ => {
                if let Some(list) = s.strip_prefix("custom:") {
                    Self::Custom(
                        list.split(',')
                            .filter(|t| !t.is_empty())
                            .map(|t| t.trim().to_string())
                            .collect(),
                    )
                } else {
                    return Err(ElimError::OrderingFailed {
                        method: s.to_string(),
                        reason: "unknown method (natural, colamd, amd, nd, md, custom)".into(),
                    });
                }
            }
        })
    }
}

impl OrderingMethod {
    /// Short name, the inverse of `FromStr`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Natural => "natural",
            Self::Colamd => "colamd",
            Self::Amd => "amd",
            Self::NestedDissection => "nd",
            Self::MinDegree => "md",
            Self::Custom(_) => "custom",
        }
    }
}

/// Computes an elimination ordering of `graph`'s variables.
pub fn ordering(graph: &Graph, method: &OrderingMethod) -> Result<Ordering, ElimError> {
    graph.validate()?;
    let n = graph.num_variables();
    let perm: Vec<usize> = match method {
        OrderingMethod::Natural => (0..n).collect(),
        OrderingMethod::Amd => {
            let adj = graph.adjacency();
            let mut col_ptr = Vec::with_capacity(n + 1);
            let mut row_idx = Vec::new();
            col_ptr.push(0);
            for (j, l) in adj.iter().enumerate() {
                row_idx.extend(l.iter().copied().filter(|&i| i < j));
                row_idx.push(j);
                col_ptr.push(row_idx.len());
            }
            faer_orderings::amd_order(n, &col_ptr, &row_idx).ok_or_else(|| {
                ElimError::OrderingFailed {
                    method: "amd".into(),
                    reason: "faer amd failed".into(),
                }
            })?
        }
        OrderingMethod::Colamd => {
            let vf = graph.var_factors();
            let mut col_ptr = Vec::with_capacity(n + 1);
            let mut row_idx = Vec::new();
            col_ptr.push(0);
            for l in &vf {
                row_idx.extend_from_slice(l);
                col_ptr.push(row_idx.len());
            }
            faer_orderings::colamd_order(graph.num_factors(), n, &col_ptr, &row_idx).ok_or_else(
                || ElimError::OrderingFailed {
                    method: "colamd".into(),
                    reason: "faer colamd failed".into(),
                },
            )?
        }
        OrderingMethod::NestedDissection => nested_dissection(graph)?,
        OrderingMethod::MinDegree => min_degree(graph),
        OrderingMethod::Custom(names) => {
            let mut p = Vec::with_capacity(names.len());
            let unknown: Vec<String> = names
                .iter()
                .filter(|s| graph.var(s).is_none())
                .cloned()
                .collect();
            if !unknown.is_empty() {
                return Err(ElimError::InvalidOrdering {
                    reason: "unknown variables".into(),
                    variables: unknown,
                });
            }
            for s in names {
                p.push(graph.var(s).map(|v| v.0).unwrap_or(0));
            }
            p
        }
    };
    let ord = Ordering(perm.into_iter().map(VarId).collect());
    ord.check(graph)?;
    Ok(ord)
}

/// Exact minimum degree with degrees weighted by variable dimension.
fn min_degree(graph: &Graph) -> Vec<usize> {
    let adj = graph.adjacency();
    let dims: Vec<usize> = (0..adj.len()).map(|i| graph.var_dim(VarId(i))).collect();
    min_degree_of(adj, &dims).0
}

/// Exact minimum degree on adjacency lists `adj` with vertex weights `dims`: repeatedly
/// eliminates the live vertex of least weighted degree (the smallest index among equals),
/// joining its neighbours into a clique. The degrees live in an ordered set and only the
/// eliminated vertex's neighbours are updated, so a step costs the size of the clique it
/// touches, not a scan of every vertex (that scan was quadratic in the variables: 3.5 s to
/// plan a 10,000-link chain). Also returns the number of degree evaluations (the test of
/// linear work on chains).
fn min_degree_of(mut adj: Vec<Vec<usize>>, dims: &[usize]) -> (Vec<usize>, usize) {
    let n = adj.len();
    let mut evaluations = 0usize;
    let mut degree = |l: &[usize]| -> usize {
        evaluations += 1;
        l.iter().map(|&u| dims[u]).sum()
    };
    let mut deg: Vec<usize> = adj.iter().map(|l| degree(l)).collect();
    let mut queue: std::collections::BTreeSet<(usize, usize)> =
        deg.iter().enumerate().map(|(v, &d)| (d, v)).collect();
    let mut order = Vec::with_capacity(n);
    while let Some((_, best)) = queue.pop_first() {
        order.push(best);
        for u in eliminate_vertex(&mut adj, best) {
            let d = degree(&adj[u]);
            if d != deg[u] {
                queue.remove(&(deg[u], u));
                queue.insert((d, u));
                deg[u] = d;
            }
        }
    }
    (order, evaluations)
}

/// Eliminates vertex `v` of the graph `adj`: its neighbours, which it returns, become a
/// clique (each list stays sorted, without `v`).
fn eliminate_vertex(adj: &mut [Vec<usize>], v: usize) -> Vec<usize> {
    let nb = std::mem::take(&mut adj[v]);
    for &u in &nb {
        let l = &mut adj[u];
        l.retain(|&w| w != v);
        l.extend(nb.iter().copied().filter(|&w| w != u));
        l.sort_unstable();
        l.dedup();
    }
    nb
}

/// Nested dissection by METIS.
fn nested_dissection(graph: &Graph) -> Result<Vec<usize>, ElimError> {
    let n = graph.num_variables();
    let adj = graph.adjacency();
    let nedges: usize = adj.iter().map(Vec::len).sum();
    if n <= 3 || nedges == 0 {
        return Ok((0..n).collect());
    }
    let fail = |reason: String| ElimError::OrderingFailed {
        method: "nd".into(),
        reason,
    };
    let to_idx = |x: usize| -> Result<metis_sys::idx_t, ElimError> {
        metis_sys::idx_t::try_from(x).map_err(|_| fail("graph too large for METIS".into()))
    };
    let mut xadj = Vec::with_capacity(n + 1);
    let mut adjncy = Vec::with_capacity(nedges);
    xadj.push(0);
    for l in &adj {
        for &u in l {
            adjncy.push(to_idx(u)?);
        }
        xadj.push(to_idx(adjncy.len())?);
    }
    let mut vwgt = Vec::with_capacity(n);
    for i in 0..n {
        vwgt.push(to_idx(graph.var_dim(VarId(i)))?);
    }
    let mut nvtxs = to_idx(n)?;
    let mut options = [0 as metis_sys::idx_t; metis_sys::METIS_NOPTIONS as usize];
    let mut perm = vec![0 as metis_sys::idx_t; n];
    let mut iperm = vec![0 as metis_sys::idx_t; n];
    // SAFETY: every pointer refers to a live buffer of the length METIS expects: xadj n+1,
    // adjncy xadj[n], vwgt/perm/iperm n, options METIS_NOPTIONS. METIS only reads the graph
    // and writes perm/iperm.
    let rc = unsafe {
        metis_sys::METIS_SetDefaultOptions(options.as_mut_ptr());
        metis_sys::METIS_NodeND(
            &mut nvtxs,
            xadj.as_mut_ptr(),
            adjncy.as_mut_ptr(),
            vwgt.as_mut_ptr(),
            options.as_mut_ptr(),
            perm.as_mut_ptr(),
            iperm.as_mut_ptr(),
        )
    };
    if rc != metis_sys::rstatus_et_METIS_OK {
        return Err(fail(format!("METIS_NodeND returned {rc}")));
    }
    // METIS: row k of the permuted matrix is row perm[k] of the original, so perm is the
    // elimination order.
    perm.into_iter()
        .map(|p| usize::try_from(p).map_err(|_| fail("negative index from METIS".into())))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The former exact minimum degree (a scan of every live vertex per step): the reference
    /// of the ordered-set version, and its count of degree evaluations.
    fn min_degree_scan(mut adj: Vec<Vec<usize>>, dims: &[usize]) -> (Vec<usize>, usize) {
        let n = adj.len();
        let mut eliminated = vec![false; n];
        let (mut order, mut evaluations) = (Vec::with_capacity(n), 0);
        for _ in 0..n {
            let (mut best, mut best_deg) = (usize::MAX, usize::MAX);
            for v in 0..n {
                if eliminated[v] {
                    continue;
                }
                evaluations += 1;
                let deg: usize = adj[v].iter().map(|&u| dims[u]).sum();
                if deg < best_deg {
                    (best_deg, best) = (deg, v);
                }
            }
            eliminated[best] = true;
            order.push(best);
            eliminate_vertex(&mut adj, best);
        }
        (order, evaluations)
    }

    /// Adjacency of a dynamics-like chain: per link a 6-dim and two 1-dim variables, linked
    /// to the previous link's 6-dim variable; and of a binary tree of the same shape.
    fn adjacency(links: usize, tree: bool) -> (Vec<Vec<usize>>, Vec<usize>) {
        let n = 3 * links;
        let mut adj = vec![Vec::new(); n];
        let mut edge = |a: usize, b: usize| {
            adj[a].push(b);
            adj[b].push(a);
        };
        for k in 0..links {
            edge(3 * k, 3 * k + 1);
            edge(3 * k, 3 * k + 2);
            edge(3 * k + 1, 3 * k + 2);
            if k > 0 {
                let parent = if tree { (k - 1) / 2 } else { k - 1 };
                edge(3 * parent, 3 * k);
                edge(3 * parent, 3 * k + 1);
            }
        }
        for l in &mut adj {
            l.sort_unstable();
            l.dedup();
        }
        let dims = (0..n).map(|v| if v % 3 == 0 { 6 } else { 1 }).collect();
        (adj, dims)
    }

    #[test]
    fn min_degree_equals_the_scan_and_is_linear_on_chains_and_trees() {
        for tree in [false, true] {
            for links in [1, 2, 7, 50, 300] {
                let (adj, dims) = adjacency(links, tree);
                let (fast, _) = min_degree_of(adj.clone(), &dims);
                let (scan, _) = min_degree_scan(adj, &dims);
                assert_eq!(fast, scan, "tree {tree} links {links}");
            }
            // Work: the scan evaluates n(n+1)/2 degrees; the ordered set a bounded number per
            // variable (its initial degree and one per neighbour update).
            let links = 3000;
            let (adj, dims) = adjacency(links, tree);
            let n = adj.len();
            let (order, evaluations) = min_degree_of(adj, &dims);
            assert_eq!(order.len(), n);
            assert!(
                evaluations <= 8 * n,
                "tree {tree}: {evaluations} evaluations for {n}"
            );
        }
    }
}
