//! `derivatives_batch_into` (the value solves of eight states at a time on the lane executor,
//! then each state's derivatives from its lane) gives what `derivatives_into` gives each state
//! alone — the output and every Jacobian to 1e-9 of its largest entry (the lane fill's sin/cos
//! and fused multiply-adds differ in rounding) — and the same first error, on every reference
//! robot (fixed base, and Solo-12 with a free-flyer), for inverse, forward and hybrid dynamics,
//! named and generic orderings, batches of any size on one and two threads; a reused
//! workspace on one thread allocates nothing.

mod common;
use common::states::{inputs, states};
use fgdyn_dynamics::{
    derivatives_batch_into, Derivatives, DynamicsGraph, DynamicsPlan, Input, Known, Ordering,
    OrderingMethod, Output,
};
use fgdyn_model::Robot;
use fgdyn_testdata::{reference_dir, thread_allocations, CountingAllocator};
use nalgebra::DMatrix;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Largest difference of `got` from `want` relative to `want`'s largest entry.
fn rel(got: &[f64], want: &[f64]) -> f64 {
    let scale = want.iter().fold(1e-300f64, |m, x| m.max(x.abs()));
    got.iter()
        .zip(want)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs() / scale))
}

fn matrices(d: &Derivatives) -> [&DMatrix<f64>; 3] {
    [&d.d_solved_d_q, &d.d_solved_d_qd, &d.d_solved_d_known]
}

/// The batch on 1 and 2 threads (its workspace used for another batch first) against one
/// `derivatives_into` per state: every result to 1e-9 (of each vector's and matrix's largest
/// entry), the same first error. Returns the largest difference.
fn check(what: &str, plan: &DynamicsPlan, inputs: &[Input]) -> f64 {
    let mut dws = plan.new_derivative_workspace();
    let expected: Vec<Result<(Output, Derivatives), String>> = inputs
        .iter()
        .map(|i| {
            let (mut o, mut d) = (plan.new_output(), plan.new_derivatives());
            plan.derivatives_into(&mut dws, i, &mut o, &mut d)
                .map(|()| (o, d))
                .map_err(|e| e.to_string())
        })
        .collect();
    let first_err = expected
        .iter()
        .enumerate()
        .find_map(|(k, r)| r.as_ref().err().map(|e| (k, e.clone())));
    let mut worst = 0.0f64;
    for threads in [1, 2] {
        let mut ws = plan.new_derivative_batch_workspace(threads);
        let mut outs = vec![Output::default(); inputs.len()];
        let mut ds = vec![Derivatives::new(0); inputs.len()];
        // First the states in reverse (other states in every lane), so that what the second
        // batch reads from the reused buffers is its own.
        let reversed: Vec<Input> = inputs.iter().rev().copied().collect();
        let _ = derivatives_batch_into(plan, &mut ws, &reversed, &mut outs, &mut ds);
        let got = derivatives_batch_into(plan, &mut ws, inputs, &mut outs, &mut ds);
        assert_eq!(
            got.map_err(|(k, e)| (k, e.to_string())),
            first_err.clone().map_or(Ok(()), Err),
            "{what}, {threads} threads: first error"
        );
        for (k, e) in expected.iter().enumerate() {
            let Ok((o, d)) = e else { continue };
            for (name, g, w) in [("qdd", &outs[k].qdd, &o.qdd), ("tau", &outs[k].tau, &o.tau)] {
                let err = rel(g, w);
                assert!(
                    err < 1e-9,
                    "{what}, {threads} threads, state {k}: {name} {err:e}"
                );
            }
            for (name, (g, w)) in ["d/dq", "d/dqd", "d/dknown"]
                .into_iter()
                .zip(matrices(&ds[k]).into_iter().zip(matrices(d)))
            {
                let err = rel(g.as_slice(), w.as_slice());
                assert!(
                    err < 1e-9,
                    "{what}, {threads} threads, state {k}: {name} {err:e}"
                );
                worst = worst.max(err);
            }
            assert_eq!(ds[k].independent, d.independent, "{what}: state {k}");
        }
    }
    worst
}

/// (name, known per joint entry, orderings): inverse, forward, hybrid.
fn problems(robot: &Robot) -> Vec<(&'static str, Vec<Known>, Vec<Ordering>)> {
    let entries = robot.dof() + usize::from(robot.floating_base.is_some());
    let hybrid = (0..entries)
        .map(|i| if i % 3 == 1 { Known::Tau } else { Known::Qdd })
        .collect();
    let named = vec![Ordering::Rnea, Ordering::Aba, Ordering::Crba];
    vec![
        (
            "inverse",
            vec![Known::Qdd; entries],
            vec![
                Ordering::Rnea,
                Ordering::Crba,
                Ordering::Generic(OrderingMethod::Colamd),
            ],
        ),
        ("forward", vec![Known::Tau; entries], named.clone()),
        ("hybrid", hybrid, named),
    ]
}

fn load(name: &str, floating: bool) -> Robot {
    let robot = Robot::from_urdf_file(reference_dir().join("models").join(name)).unwrap();
    if floating {
        robot.with_floating_base()
    } else {
        robot
    }
}

const ROBOTS: [(&str, bool); 5] = [
    ("puma560_std.urdf", false),
    ("ur5.urdf", false),
    ("panda.urdf", false),
    ("talos_reduced.urdf", false),
    ("solo12.urdf", true),
];

#[test]
fn batches_equal_single_calls_on_every_robot() {
    let mut worst = 0.0f64;
    for (name, floating) in ROBOTS {
        let robot = load(name, floating);
        let data = states(&robot, 21, 3);
        let ins = inputs(&data);
        for (problem, known, orderings) in problems(&robot) {
            let graph = DynamicsGraph::new(&robot, &known).unwrap();
            for ordering in orderings {
                let Ok(plan) = graph.plan(&ordering) else {
                    continue;
                };
                let what = format!("{name} {problem} {}", ordering.name());
                worst = worst.max(check(&what, &plan, &ins));
                // A batch of one state, and a short group.
                check(&format!("{what}, one state"), &plan, &ins[..1]);
                check(&format!("{what}, three states"), &plan, &ins[4..7]);
            }
        }
    }
    eprintln!("largest relative difference, batch vs single calls: {worst:e}");
}

#[test]
fn failing_states_get_the_single_call_error() {
    for (name, floating) in ROBOTS {
        let robot = load(name, floating);
        let (n, nv) = (robot.dof(), robot.nv());
        let mut data = states(&robot, 21, 11);
        data[5].0[robot.nq() - 1] = f64::NAN; // invalid input
        data[9].1 = vec![1e200; nv]; // overflows
        data[13].2 = vec![1.0; nv + 1]; // wrong length
        data[15].1[nv - 1] = 2e6; // extreme: refined by the single solve, not on the lanes
        data[18].0[robot.nq() - n] = f64::INFINITY; // in the worker's chunk of two threads
        let ins = inputs(&data);
        for (problem, known, orderings) in problems(&robot) {
            let graph = DynamicsGraph::new(&robot, &known).unwrap();
            for ordering in orderings.into_iter().take(2) {
                let Ok(plan) = graph.plan(&ordering) else {
                    continue;
                };
                check(
                    &format!("{name} {problem} {}", ordering.name()),
                    &plan,
                    &ins,
                );
            }
        }
    }
}

#[test]
fn lengths_and_foreign_workspaces_are_errors() {
    let robot = load("ur5.urdf", false);
    let graph = DynamicsGraph::new(&robot, &[Known::Tau; 6]).unwrap();
    let (plan, other) = (
        graph.plan(&Ordering::Aba).unwrap(),
        graph.plan(&Ordering::Aba).unwrap(),
    );
    let data = states(&robot, 9, 1);
    let ins = inputs(&data);
    let mut outs = vec![plan.new_output(); 9];
    let mut ds = vec![plan.new_derivatives(); 9];
    let mut ws = plan.new_derivative_batch_workspace(1);
    assert!(derivatives_batch_into(&plan, &mut ws, &ins, &mut outs[1..], &mut ds).is_err());
    assert!(derivatives_batch_into(&plan, &mut ws, &ins, &mut outs, &mut ds[1..]).is_err());
    let mut foreign = other.new_derivative_batch_workspace(1);
    let (k, e) = derivatives_batch_into(&plan, &mut foreign, &ins, &mut outs, &mut ds).unwrap_err();
    assert_eq!(k, 0);
    assert!(e.to_string().contains("derivative_batch_workspace"), "{e}");
    derivatives_batch_into(&plan, &mut ws, &[], &mut [], &mut []).unwrap();
}

/// With a reused workspace on one thread, a batch allocates nothing (lanes and the states
/// that take the single call alike).
#[test]
fn batches_on_one_thread_allocate_nothing() {
    fgdyn_testdata::assert_counting();
    for (name, floating) in [("panda.urdf", false), ("solo12.urdf", true)] {
        let robot = load(name, floating);
        let mut data = states(&robot, 19, 5);
        data[3].1[0] = 2e6; // the single call's path
        let ins = inputs(&data);
        for (problem, known, orderings) in problems(&robot) {
            let plan = DynamicsGraph::new(&robot, &known)
                .unwrap()
                .plan(&orderings[0])
                .unwrap();
            let mut ws = plan.new_derivative_batch_workspace(1);
            let mut outs = vec![plan.new_output(); ins.len()];
            let mut ds = vec![plan.new_derivatives(); ins.len()];
            derivatives_batch_into(&plan, &mut ws, &ins, &mut outs, &mut ds).unwrap();
            let before = thread_allocations();
            for _ in 0..3 {
                derivatives_batch_into(&plan, &mut ws, &ins, &mut outs, &mut ds).unwrap();
            }
            assert_eq!(
                thread_allocations(),
                before,
                "{name} {problem}: allocations"
            );
        }
    }
}
