//! `solve_batch` on compiled plans runs LANES states at a time through the lane executor: it
//! must give the single solve's results (to 1e-10 relative: the copies differ in where they
//! fuse multiply-adds; Talos' CRBA ordering amplifies the rounding to ~3e-11) and
//! errors, on every reference
//! robot, for inverse, forward and hybrid dynamics, for any batch size, and Pinocchio's values.

mod common;
use common::states::{inputs, State};
use fgdyn_dynamics::{
    solve_batch, solve_batch_joints_into, DynamicsGraph, DynamicsPlan, Input, Known, Ordering,
    Output,
};
use fgdyn_model::Robot;
use fgdyn_spatial::{Twist, Vec3, Wrench};
use fgdyn_testdata::{assert_close, Reference};

const ROBOTS: [&str; 4] = ["puma560_std", "ur5", "panda", "talos_reduced"];

fn robot(name: &str) -> (Reference, Robot) {
    let r = Reference::load(name);
    let robot = Robot::from_urdf_file(r.urdf_path()).unwrap();
    (r, robot)
}

use fgdyn_testdata::states::Lcg;

fn states(n: usize, count: usize, seed: u64) -> Vec<State> {
    let mut r = Lcg(seed);
    (0..count)
        .map(|k| {
            let gravity = Vec3::new(r.uniform(), r.uniform(), -9.81 + r.uniform());
            // Some states with a moving base and external wrenches (the other lanes of their
            // group have none).
            let base = if k % 3 == 1 {
                Twist::from_column_slice(&r.values(6, 2.0))
            } else {
                Twist::zeros()
            };
            let ext = (k % 4 == 2).then(|| {
                (0..n)
                    .map(|_| Wrench::from_column_slice(&r.values(6, 5.0)))
                    .collect()
            });
            (
                r.values(n, 3.0),
                r.values(n, 2.0),
                r.values(n, 5.0),
                r.values(n, 20.0),
                gravity,
                base,
                ext,
            )
        })
        .collect()
}

/// Batch (1 and 2 threads) against one `solve_into` per state, to 1e-10 relative
/// ([`check_batch_tol`]).
fn check_batch(what: &str, plan: &DynamicsPlan, inputs: &[Input]) {
    check_batch_tol(what, plan, inputs, 1e-10);
}

fn problems(robot: &Robot, hybrid_seed: u64) -> Vec<(String, Vec<Known>, Vec<Ordering>)> {
    let n = robot.dof();
    let mut r = Lcg(hybrid_seed);
    let mixed: Vec<Known> = (0..n)
        .map(|j| {
            if j == 0 || r.uniform() < 0.0 {
                Known::Qdd
            } else {
                Known::Tau
            }
        })
        .collect();
    vec![
        ("inverse".into(), vec![Known::Qdd; n], vec![Ordering::Rnea]),
        (
            "forward".into(),
            vec![Known::Tau; n],
            vec![Ordering::Aba, Ordering::Crba],
        ),
        (
            "hybrid".into(),
            mixed,
            vec![Ordering::Rnea, Ordering::Aba, Ordering::Crba],
        ),
    ]
}

#[test]
fn lanes_equal_single_solves_on_every_robot() {
    for name in ROBOTS {
        let (_, robot) = robot(name);
        let n = robot.dof();
        let data = states(n, 21, 7);
        let ins = inputs(&data);
        for (problem, known, orderings) in problems(&robot, 3) {
            let graph = DynamicsGraph::new(&robot, &known).unwrap();
            for ordering in orderings {
                let plan = graph.plan(&ordering).unwrap();
                let what = format!("{name} {problem} {}", ordering.name());
                if problem != "hybrid" {
                    assert!(plan.plan().is_compiled(), "{what}: lanes not exercised");
                }
                // One short group; one full group; full + short groups, on 1 thread and
                // (11, 21) with lane groups on the worker thread too.
                for count in [1, 5, 8, 11, 21] {
                    check_batch(&format!("{what}, {count} states"), &plan, &ins[..count]);
                }
            }
        }
    }
}

/// Joints off the coordinate axes (the lane fill's Rodrigues and prismatic forms, which the
/// reference robots exercise little or not at all): lanes equal single solves.
#[test]
fn lanes_equal_single_solves_on_skewed_axes() {
    let link = |name: &str, m: f64| {
        format!(
            r#"<link name="{name}"><inertial><origin xyz="0.1 -0.05 0.2" rpy="0.3 0.1 -0.2"/>
            <mass value="{m}"/><inertia ixx="0.3" ixy="0.01" ixz="-0.02" iyy="0.25" iyz="0.03"
            izz="0.2"/></inertial></link>"#
        )
    };
    let joint = |name: &str, kind: &str, parent: &str, child: &str, axis: &str| {
        format!(
            r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
            <origin xyz="0.1 0.2 0.3" rpy="0.4 -0.3 0.7"/><axis xyz="{axis}"/>
            <limit lower="-2" upper="2" effort="10" velocity="3"/></joint>"#
        )
    };
    let urdf = format!(
        r#"<robot name="skewed">{}{}{}{}{}{}{}{}{}</robot>"#,
        link("base", 1.0),
        link("a", 2.0),
        link("b", 1.5),
        link("c", 1.0),
        link("d", 0.5),
        joint("ja", "revolute", "base", "a", "0.48 0.6 0.64"),
        joint("jb", "prismatic", "a", "b", "0.6 0 -0.8"),
        joint("jc", "continuous", "b", "c", "0 0 1"),
        joint("jd", "prismatic", "b", "d", "1 0 0"),
    );
    let robot = Robot::from_urdf_str(&urdf, "skewed.urdf").unwrap();
    let n = robot.dof();
    assert_eq!(n, 4);
    let data = states(n, 17, 21);
    let ins = inputs(&data);
    for (problem, known, orderings) in problems(&robot, 9) {
        let graph = DynamicsGraph::new(&robot, &known).unwrap();
        for ordering in orderings {
            let plan = graph.plan(&ordering).unwrap();
            let what = format!("skewed {problem} {}", ordering.name());
            check_batch(&format!("{what}, 17 states"), &plan, &ins);
        }
    }
}

#[test]
fn failing_states_get_the_single_solve_error() {
    for name in ROBOTS {
        let (_, robot) = robot(name);
        let n = robot.dof();
        let mut data = states(n, 21, 11);
        data[5].0[n - 1] = f64::NAN; // invalid input
        data[6].3[0] = f64::INFINITY; // non-finite known τ (read only in forward dynamics)
        data[9].1 = vec![1e200; n]; // overflows inside the lane program
        data[13].2 = vec![1.0; n + 1]; // wrong length
                                       // In the worker's chunk of a 2-thread batch (states 16..21).
        data[18].0[0] = f64::INFINITY;
        data[20].1 = vec![1e200; n];
        let ins = inputs(&data);
        // Failures only in the worker's chunk: states 0..5 and 14..21 (the caller solves the
        // first 8, all valid; the worker the last 4, with 18 and 20 at 9 and 11).
        let worker_fails: Vec<Input> = ins[..5].iter().chain(&ins[14..]).copied().collect();
        for (problem, known, orderings) in problems(&robot, 5) {
            let graph = DynamicsGraph::new(&robot, &known).unwrap();
            for ordering in orderings {
                let plan = graph.plan(&ordering).unwrap();
                let what = format!("{name} {problem} {}", ordering.name());
                check_batch(&what, &plan, &ins);
                check_batch(&format!("{what}, worker failures"), &plan, &worker_fails);
                let mut outputs = vec![Output::default(); worker_fails.len()];
                let (k, _) = solve_batch(&plan, &worker_fails, &mut outputs, 2).unwrap_err();
                assert_eq!(k, 9, "{what}, worker failures");
                let mut outputs = vec![Output::default(); ins.len()];
                let (k, _) = solve_batch(&plan, &ins, &mut outputs, 1).unwrap_err();
                assert_eq!(k, 5, "{what}");
            }
        }
    }
}

fn with_gravity(mut i: Input<'_>, gravity: Vec3) -> Input<'_> {
    i.gravity = gravity;
    i
}

/// Pinocchio's RNEA τ (known q̈) or ABA q̈ (known τ) of every case of `r` (its gravity) through
/// the lanes of `robot` under each `(ordering, known)` of `runs`, on `threads` threads.
fn check_rnea_aba(
    name: &str,
    r: &Reference,
    robot: &Robot,
    runs: &[(Ordering, Known)],
    threads: usize,
) {
    let gravity = Vec3::from(r.gravity);
    let joints = robot.dof() + usize::from(robot.floating_base.is_some());
    let zeros = vec![0.0; robot.nv()];
    for (ordering, known) in runs {
        let plan = DynamicsGraph::new(robot, &vec![*known; joints])
            .unwrap()
            .plan(ordering)
            .unwrap();
        let ins: Vec<Input> = r
            .cases
            .iter()
            .map(|c| match known {
                Known::Qdd => with_gravity(Input::new(&c.q, &c.v, &c.a, &zeros), gravity),
                Known::Tau => with_gravity(Input::new(&c.q, &c.v, &zeros, &c.tau), gravity),
            })
            .collect();
        assert!(ins.len() > 1, "a lane group");
        let mut outputs = vec![Output::default(); ins.len()];
        solve_batch(&plan, &ins, &mut outputs, threads).unwrap();
        for (c, out) in r.cases.iter().zip(&outputs) {
            let what = format!("{name} {}", ordering.name());
            match known {
                Known::Qdd => assert_close(&format!("{what} tau"), &out.tau, &c.tau_rnea),
                Known::Tau => assert_close(&format!("{what} qdd"), &out.qdd, &c.a_aba),
            };
        }
    }
}

#[test]
fn lanes_match_pinocchio() {
    for name in ROBOTS {
        let (r, robot) = robot(name);
        let n = robot.dof();
        let gravity = Vec3::from(r.gravity);
        let runs = [
            (Ordering::Rnea, Known::Qdd),
            (Ordering::Aba, Known::Tau),
            (Ordering::Crba, Known::Tau),
        ];
        check_rnea_aba(name, &r, &robot, &runs, 1);
        // Hybrid: the reference's split (the same in every case).
        let hy = &r.cases[0].hybrid;
        let mut known = vec![Known::Tau; n];
        for &j in &hy.acc_known_idx {
            known[j] = Known::Qdd;
        }
        for ordering in [Ordering::Rnea, Ordering::Aba, Ordering::Crba] {
            let plan = DynamicsGraph::new(&robot, &known)
                .unwrap()
                .plan(&ordering)
                .unwrap();
            let ins: Vec<Input> = r
                .cases
                .iter()
                .map(|c| {
                    with_gravity(
                        Input::new(&c.q, &c.v, &c.hybrid.a_full, &c.hybrid.tau_full),
                        gravity,
                    )
                })
                .collect();
            let mut outputs = vec![Output::default(); ins.len()];
            solve_batch(&plan, &ins, &mut outputs, 2).unwrap();
            for (c, out) in r.cases.iter().zip(&outputs) {
                let what = format!("{name} hybrid {}", ordering.name());
                assert_close(&format!("{what} qdd"), &out.qdd, &c.hybrid.a_full);
                assert_close(&format!("{what} tau"), &out.tau, &c.hybrid.tau_full);
            }
        }
    }
}

/// Random floating-base states of `robot` (solo12 with a free-flyer): the root's position and
/// unit quaternion `[x y z qx qy qz qw]` then the joints; q̇, q̈, τ of `nv`; external wrenches
/// (the base's last) on some states; gravity varied.
fn floating_states(robot: &Robot, count: usize, seed: u64) -> Vec<State> {
    let (n, nv) = (robot.dof(), robot.nv());
    let mut r = Lcg(seed);
    (0..count)
        .map(|k| {
            let mut q = r.values(3, 0.5);
            let quat = r.values(4, 1.0);
            let norm = quat.iter().map(|x| x * x).sum::<f64>().sqrt();
            q.extend(quat.iter().map(|x| x / norm));
            q.extend(r.values(n, 3.0));
            let gravity = Vec3::new(r.uniform(), r.uniform(), -9.81 + r.uniform());
            let ext = (k % 3 == 2).then(|| {
                (0..n + 1)
                    .map(|_| Wrench::from_column_slice(&r.values(6, 5.0)))
                    .collect()
            });
            (
                q,
                r.values(nv, 2.0),
                r.values(nv, 5.0),
                r.values(nv, 20.0),
                gravity,
                Twist::zeros(),
                ext,
            )
        })
        .collect()
}

/// Lanes against one `solve_into` per state to `tol` relative (every output vector), and the
/// same first error, for full outputs and q̈/τ only, on 1 and 2 threads; returns the largest
/// relative difference.
fn check_batch_tol(what: &str, plan: &DynamicsPlan, inputs: &[Input], tol: f64) -> f64 {
    let mut ws = plan.new_workspace();
    let expected: Vec<Result<Output, String>> = inputs
        .iter()
        .map(|i| {
            let mut o = Output::default();
            plan.solve_into(&mut ws, i, &mut o)
                .map(|()| o)
                .map_err(|e| e.to_string())
        })
        .collect();
    let first_err = expected
        .iter()
        .enumerate()
        .find_map(|(k, r)| r.as_ref().err().map(|e| (k, e.clone())));
    let mut worst = 0.0f64;
    let mut cmp = |what: &str, got: &[f64], exp: &[f64]| {
        assert_eq!(got.len(), exp.len(), "{what}");
        for (k, (g, e)) in got.iter().zip(exp).enumerate() {
            let d = (g - e).abs() / e.abs().max(1.0);
            assert!(d <= tol, "{what}[{k}]: lanes {g}, scalar {e}");
            worst = worst.max(d);
        }
    };
    let nv = plan.dynamics_graph().robot().nv();
    for threads in [1, 2] {
        let mut outputs = vec![Output::default(); inputs.len()];
        let result = solve_batch(plan, inputs, &mut outputs, threads);
        assert_eq!(
            result.map_err(|(k, e)| (k, e.to_string())),
            first_err.clone().map_or(Ok(()), Err),
            "{what}, {threads} threads"
        );
        let flat = |v: &Vec<Twist>| v.iter().flat_map(|t| t.iter().copied()).collect::<Vec<_>>();
        for (k, (got, exp)) in outputs.iter().zip(&expected).enumerate() {
            if let Ok(exp) = exp {
                let w = format!("{what}, {threads} threads, state {k}");
                cmp(&format!("{w} qdd"), &got.qdd, &exp.qdd);
                cmp(&format!("{w} tau"), &got.tau, &exp.tau);
                cmp(&format!("{w} twist"), &flat(&got.twist), &flat(&exp.twist));
                let (ga, ea) = (flat(&got.twist_accel), flat(&exp.twist_accel));
                cmp(&format!("{w} twist_accel"), &ga, &ea);
                cmp(
                    &format!("{w} wrench"),
                    &flat(&got.wrench),
                    &flat(&exp.wrench),
                );
            }
        }
        let mut bws = plan.new_batch_workspace(threads);
        let (mut qdd, mut tau) = (vec![0.0; inputs.len() * nv], vec![0.0; inputs.len() * nv]);
        let result = solve_batch_joints_into(plan, &mut bws, inputs, &mut qdd, &mut tau);
        assert_eq!(
            result.map_err(|(k, e)| (k, e.to_string())),
            first_err.clone().map_or(Ok(()), Err),
            "{what}, {threads} threads, joints only"
        );
        for (k, exp) in expected.iter().enumerate() {
            if let Ok(exp) = exp {
                let at = k * nv..(k + 1) * nv;
                let w = format!("{what}, {threads} threads, joints only, state {k}");
                cmp(&format!("{w} qdd"), &qdd[at.clone()], &exp.qdd);
                cmp(&format!("{w} tau"), &tau[at], &exp.tau);
            }
        }
    }
    worst
}

/// The floating base on lanes (solo12 with a free-flyer, tests/reference/solo12_ff.json):
/// inverse (root q̈ given, τ_root solved), forward (root τ given), the root q̈-known with the
/// joints τ-known, and the reference's hybrid split; lanes equal single solves to 1e-12 and
/// Pinocchio's values; states that fail (a quaternion that is not unit, a non-finite root
/// entry, a base acceleration, wrong lengths) get the single solve's error.
#[test]
fn floating_base_lanes_equal_single_solves() {
    let r = Reference::load("solo12_ff");
    let robot = Robot::from_urdf_file(r.urdf_path())
        .unwrap()
        .with_floating_base();
    let (n, nv) = (robot.dof(), robot.nv());
    let mut root_accel = vec![Known::Tau; n + 1];
    root_accel[0] = Known::Qdd;
    let mut hybrid = vec![Known::Tau; n + 1];
    for &k in &r.cases[0].hybrid.acc_known_idx {
        hybrid[k - 5] = Known::Qdd;
    }
    let problems = [
        ("inverse", vec![Known::Qdd; n + 1], vec![Ordering::Rnea]),
        (
            "forward",
            vec![Known::Tau; n + 1],
            vec![Ordering::Aba, Ordering::Crba],
        ),
        (
            "root-accel",
            root_accel,
            vec![Ordering::Rnea, Ordering::Aba],
        ),
        ("hybrid", hybrid, vec![Ordering::Rnea, Ordering::Aba]),
    ];
    let data = floating_states(&robot, 21, 17);
    let ins = inputs(&data);
    let mut bad = floating_states(&robot, 21, 23);
    bad[3].0[3] = 0.9; // a quaternion that is not unit
    bad[6].1[2] = f64::NAN; // a non-finite root velocity
    bad[9].2[0] = f64::INFINITY; // a non-finite root q̈ (read where the root q̈ is given)
    bad[10].3[4] = f64::NAN; // a non-finite root τ (read where the root τ is given)
    bad[12].5 = Twist::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0); // V̇_0 with a floating base
    bad[15].1 = vec![0.0; nv - 1]; // wrong length
    bad[19].1 = vec![1e200; nv]; // overflows inside the lane program
    let bad_ins = inputs(&bad);
    for (problem, known, orderings) in problems {
        let graph = DynamicsGraph::new(&robot, &known).unwrap();
        for ordering in orderings {
            let plan = graph.plan(&ordering).unwrap();
            let what = format!("solo12_ff {problem} {}", ordering.name());
            assert!(plan.plan().is_compiled(), "{what}: lanes not exercised");
            let mut worst = 0.0f64;
            for count in [1, 5, 8, 11, 21] {
                let w = format!("{what}, {count} states");
                worst = worst.max(check_batch_tol(&w, &plan, &ins[..count], 1e-12));
            }
            check_batch_tol(&format!("{what}, failing states"), &plan, &bad_ins, 1e-12);
            eprintln!("{what}: lanes vs scalar max relative difference {worst:.1e}");
        }
    }
    // Pinocchio's values through the lanes.
    let runs = [(Ordering::Rnea, Known::Qdd), (Ordering::Aba, Known::Tau)];
    check_rnea_aba("solo12_ff", &r, &robot, &runs, 2);
}
