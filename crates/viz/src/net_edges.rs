//! The pass rule of Bayes-net edges, one place for trees, loops and the step pictures: an edge
//! `parent → frontal` is of the forward pass between motion variables (V̇, q̈), of the backward
//! pass otherwise (paper Fig. 5d's colours).

use crate::scene::Edge;
use crate::style;
use crate::Pass;
use fgdyn_dynamics::{DynamicsGraph, VarKind};
use fgdyn_elim::VarId;

/// The pass of one Bayes-net edge `parent → frontal` (see [`Pass`]).
pub(crate) fn edge_pass(g: &DynamicsGraph, parent: VarId, frontal: VarId) -> Pass {
    pass_of(g.var_info(parent).0, g.var_info(frontal).0)
}

/// The pass of an edge between variables of these kinds: forward between motion variables
/// (V̇, q̈), backward otherwise.
pub(crate) fn pass_of(parent: VarKind, frontal: VarKind) -> Pass {
    if style::is_motion(parent) && style::is_motion(frontal) {
        Pass::Forward
    } else {
        Pass::Backward
    }
}

/// The Bayes-net edge `parent → frontal` between the scene nodes `vars` of the variables.
pub(crate) fn edge(g: &DynamicsGraph, vars: &[usize], parent: VarId, frontal: VarId) -> Edge {
    pass_edge(
        vars[parent.0],
        vars[frontal.0],
        edge_pass(g, parent, frontal),
    )
}

/// A Bayes-net edge between scene nodes, coloured by its pass.
pub(crate) fn pass_edge(from: usize, to: usize, pass: Pass) -> Edge {
    Edge {
        from,
        to,
        directed: true,
        color: match pass {
            Pass::Forward => style::FORWARD,
            Pass::Backward => style::BACKWARD,
        },
        class: match pass {
            Pass::Forward => "forward",
            Pass::Backward => "backward",
        },
        dashed: false,
    }
}
