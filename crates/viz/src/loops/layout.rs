//! Where a loop graph's columns go: the ring layout of one loop, the depth-first layout with
//! the loop columns after the tree for several, and the contact layout (each contact's column
//! right after the body it holds); the rows of `μ₀` and of the world boxes.

use crate::style::{Layout, CW};
use fgdyn_dynamics::DynamicsGraph;

/// Columns (x positions) of the tree bodies and the loops, and the direction (−1/+1) of every
/// body's parent.
pub(crate) struct LoopLayout {
    pub x: Vec<f64>,
    pub dir: Vec<f64>,
    pub loop_x: Vec<f64>,
}

fn path_from_root(g: &DynamicsGraph, b: Option<usize>) -> Vec<usize> {
    let mut v = Vec::new();
    let mut cur = b;
    while let Some(i) = cur {
        v.push(i);
        cur = g.robot().joints[i].parent;
    }
    v.reverse();
    v
}

pub(crate) fn layout(g: &DynamicsGraph) -> LoopLayout {
    let robot = g.robot();
    let n = robot.dof();
    let specs: Vec<_> = g.loop_specs().collect();
    let tree = Layout::from_robot(robot);
    if !specs.is_empty() && specs.iter().all(|s| s.is_world_fixed()) {
        return contact_layout(&tree, &specs, n);
    }
    if specs.len() != 1 {
        let last = tree.col.iter().copied().max().unwrap_or(0);
        return LoopLayout {
            x: tree.col.iter().map(|&c| c as f64 * CW).collect(),
            dir: vec![-1.0; n],
            loop_x: (0..specs.len())
                .map(|k| (last + 1 + k) as f64 * CW)
                .collect(),
        };
    }
    let (pa, pb) = (
        path_from_root(g, specs[0].parent),
        path_from_root(g, specs[0].child),
    );
    let common = pa.iter().zip(&pb).take_while(|(a, b)| a == b).count();
    let mut order: Vec<usize> = pa.clone();
    let loop_col = order.len() + 1;
    let right: Vec<usize> = pb[common..].iter().rev().copied().collect();
    order.extend(&right);
    // Bodies off the loop, in the tree's depth-first order.
    let mut rest: Vec<usize> = (0..n).filter(|i| !order.contains(i)).collect();
    rest.sort_by_key(|&i| tree.col[i]);
    order.extend(rest);
    let mut col = vec![0usize; n];
    for (k, &i) in order.iter().enumerate() {
        col[i] = if k + 1 >= loop_col { k + 2 } else { k + 1 };
    }
    let dir = (0..n)
        .map(|i| match robot.joints[i].parent {
            Some(p) if col[p] > col[i] => 1.0,
            Some(_) => -1.0,
            None if right.contains(&i) => 1.0,
            None => -1.0,
        })
        .collect();
    LoopLayout {
        x: col.iter().map(|&c| c as f64 * CW).collect(),
        dir,
        loop_x: vec![loop_col as f64 * CW],
    }
}

/// Rigid contacts (loops to the world): the tree's depth-first columns, each contact's column
/// right after the body it holds (its closure beside the body's V̇, its force beside the body's
/// wrench factor), the world below it.
fn contact_layout(tree: &Layout, specs: &[&fgdyn_dynamics::LoopSpec], n: usize) -> LoopLayout {
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| tree.col[i]);
    let (mut col, mut loop_col) = (vec![0usize; n], vec![usize::MAX; specs.len()]);
    let mut next = 1;
    for i in order {
        col[i] = next;
        next += 1;
        for (k, s) in specs.iter().enumerate() {
            if s.child.or(s.parent) == Some(i) {
                loop_col[k] = next;
                next += 1;
            }
        }
    }
    for c in loop_col.iter_mut().filter(|c| **c == usize::MAX) {
        *c = next;
        next += 1;
    }
    LoopLayout {
        x: col.iter().map(|&c| c as f64 * CW).collect(),
        dir: vec![-1.0; n],
        loop_x: loop_col.iter().map(|&c| c as f64 * CW).collect(),
    }
}

/// Where `μ₀` is drawn: above the base column (its factors' row is [`MU_FACTOR_ROW`]).
pub(crate) const MU_ROW: f64 = -0.9;
pub(crate) const MU_FACTOR_ROW: f64 = -0.45;
/// The row of the world (ground) box of a contact.
pub(crate) const GROUND_ROW: f64 = 3.0;
