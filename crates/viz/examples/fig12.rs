//! Paper Fig. 12 for our five-bar linkage: prints the factor graph of models/fivebar.sdf
//! (forward dynamics, planar loop) as SVG. `cargo run --release -p fgdyn-viz --example fig12`
//! (an optional argument names another SDF model with loop joints).

use fgdyn_dynamics::{DynamicsGraph, LoopProblem};
use fgdyn_model::Robot;

fn main() {
    let path = std::env::args().nth(1).unwrap_or_else(|| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/fivebar.sdf").to_string()
    });
    let robot = Robot::from_file(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let graph = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot))
        .unwrap_or_else(|e| panic!("{path}: {e}"));
    print!(
        "{}",
        fgdyn_viz::factor_graph_svg(&graph, Default::default())
    );
}
