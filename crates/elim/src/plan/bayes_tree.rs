//! The [`BayesTree`] of a plan, from its Bayes net (rule in [`BayesTree`]'s documentation).

use super::{BayesTree, Clique, Conditional};
use crate::graph::{Graph, VarId};

pub(super) fn build_bayes_tree(graph: &Graph, conds: &[Conditional], pos: &[usize]) -> BayesTree {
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
