use fgdyn_dynamics::{derivatives_batch_into, DynamicsGraph, Input, Known, Ordering};
use std::time::Instant;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let robot = fgdyn_model::Robot::from_urdf_file(&a[1]).unwrap();
    let known = if a[2] == "inverse" {
        Known::Qdd
    } else {
        Known::Tau
    };
    let ord: Ordering = a[3].parse().unwrap();
    let count: usize = a.get(4).map_or(64, |s| s.parse().unwrap());
    let n = robot.dof();
    let plan = DynamicsGraph::new(&robot, &vec![known; n])
        .unwrap()
        .plan(&ord)
        .unwrap();
    let mut x = 0x12345u64;
    let mut r = move || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let st: Vec<[Vec<f64>; 4]> = (0..count)
        .map(|_| {
            let mut v = |s: f64| (0..n).map(|_| s * r()).collect::<Vec<f64>>();
            [v(3.0), v(2.0), v(5.0), v(20.0)]
        })
        .collect();
    let ins: Vec<Input> = st
        .iter()
        .map(|s| Input::new(&s[0], &s[1], &s[2], &s[3]))
        .collect();
    let mut outs = vec![plan.new_output(); count];
    let mut ds = vec![plan.new_derivatives(); count];
    let mut ws = plan.new_derivative_batch_workspace(1);
    let mut dws = plan.new_derivative_workspace();
    let mode = std::env::var("ZZ").unwrap_or_default();
    for round in 0..5 {
        let reps = 200_000 / count;
        let t = Instant::now();
        for _ in 0..reps {
            if mode == "single" {
                for k in 0..count {
                    plan.derivatives_into(&mut dws, &ins[k], &mut outs[k], &mut ds[k])
                        .unwrap();
                }
            } else {
                derivatives_batch_into(&plan, &mut ws, &ins, &mut outs, &mut ds).unwrap();
            }
        }
        let ns = t.elapsed().as_nanos() as f64 / (reps * count) as f64;
        println!("{mode} round {round}: {ns:.0} ns/state");
    }
}
