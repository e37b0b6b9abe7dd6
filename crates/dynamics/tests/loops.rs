//! Closed-loop dynamics (loops.rs) against Pinocchio's constrained dynamics in
//! ../shared/reference/fourbar.json, for the URDF spanning tree + loop JSON and for the SDF
//! file whose loop joint jC closes the loop; identities; orderings; actuation errors.

use fgdyn_dynamics::{
    Input, LoopDynamicsGraph, LoopDynamicsPlan, LoopOutput, LoopProblem, LoopSpec, OrderingMethod,
};
use fgdyn_model::{JointKind, Robot};
use fgdyn_spatial::Vec3;
use fgdyn_testdata::reference_dir;
use serde_json::Value;

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}
fn matf(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vecf).collect()
}

fn reference() -> Value {
    let text = std::fs::read_to_string(reference_dir().join("fourbar.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// The loop joint of `fourbar_loop.json`'s `closure` (body1 = parent side).
fn loop_from_json(robot: &Robot, json: &Value) -> LoopSpec {
    let c = &json["closure"];
    let p = |v: &Value| {
        let x = vecf(v);
        Vec3::new(x[0], x[1], x[2])
    };
    let (kind, axis) = match c["type"].as_str().unwrap() {
        "revolute_x" => (Some(JointKind::Revolute), Vec3::x()),
        "revolute_y" => (Some(JointKind::Revolute), Vec3::y()),
        "revolute_z" => (Some(JointKind::Revolute), Vec3::z()),
        "fixed" => (None, Vec3::zeros()),
        t => panic!("closure type {t}"),
    };
    LoopSpec::point_closure(
        robot,
        c["name"].as_str().unwrap(),
        (c["body1"].as_str().unwrap(), p(&c["point1"])),
        (c["body2"].as_str().unwrap(), p(&c["point2"])),
        kind,
        axis,
        &vec![0.0; robot.dof()],
    )
    .unwrap()
}

/// (robot, loops) for "urdf" (tree + JSON) or "sdf".
fn fourbar(form: &str) -> (Robot, Vec<LoopSpec>) {
    let models = reference_dir().join("models");
    match form {
        "urdf" => {
            let robot = Robot::from_file(models.join("fourbar_tree.urdf")).unwrap();
            let text = std::fs::read_to_string(models.join("fourbar_loop.json")).unwrap();
            let json: Value = serde_json::from_str(&text).unwrap();
            let l = loop_from_json(&robot, &json);
            (robot, vec![l])
        }
        "sdf" => {
            let robot = Robot::from_file(models.join("fourbar.sdf")).unwrap();
            assert_eq!(robot.loop_joints.len(), 1);
            assert_eq!(robot.loop_joints[0].name, "jC");
            let l = robot
                .loop_joints
                .iter()
                .map(LoopSpec::from_loop_joint)
                .collect();
            (robot, l)
        }
        _ => unreachable!(),
    }
}

const METHODS: [OrderingMethod; 5] = [
    OrderingMethod::Colamd,
    OrderingMethod::MinDegree,
    OrderingMethod::NestedDissection,
    OrderingMethod::Natural,
    OrderingMethod::Amd,
];

fn plans(robot: &Robot, loops: &[LoopSpec], problem: LoopProblem) -> Vec<LoopDynamicsPlan> {
    let g = LoopDynamicsGraph::new(robot, loops, problem).unwrap();
    assert_eq!(g.mobility(), 1);
    assert_eq!(g.closure_rows(0), 3);
    let n = g.loop_plane(0).unwrap();
    assert!(n.cross(&Vec3::y()).norm() < 1e-12, "plane normal {n}");
    METHODS.iter().map(|m| g.plan(m).unwrap()).collect()
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Pinocchio's λ from our loop wrench: λ is the force on body1 (coupler, our parent side) at
/// point1 in world x and z; `Floop` is the wrench on the child side (rocker), so λ = −f_world.
fn lambda(out: &LoopOutput) -> [f64; 2] {
    let w = out.loop_wrench_world(0);
    [-w[3], -w[5]]
}

/// J q̈ + J̇ q̇ with the reference J, J̇ q̇.
fn closure_residual(case: &Value, qdd: &[f64]) -> f64 {
    let j = matf(&case["J"]);
    let jdv = vecf(&case["jdot_v"]);
    (0..2)
        .map(|r| (j[r].iter().zip(qdd).map(|(a, b)| a * b).sum::<f64>() + jdv[r]).abs())
        .fold(0.0, f64::max)
}

/// The state in our robot's joint order (matches Pinocchio's for both forms; checked).
fn check_names(robot: &Robot, r: &Value) {
    let names: Vec<&str> = r["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(robot.joint_names(), names);
}

fn forward_case(form: &str) {
    let r = reference();
    let (robot, loops) = fourbar(form);
    check_names(&robot, &r);
    let plans = plans(&robot, &loops, LoopProblem::forward(&robot));
    let (mut ea, mut el, mut ec, mut eo) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for case in r["cases"].as_array().unwrap() {
        let (q, v) = (vecf(&case["q"]), vecf(&case["v"]));
        let f = &case["forward"];
        let tau = vecf(&f["tau"]);
        let mut first: Option<LoopOutput> = None;
        for p in &plans {
            let out = p.solve(&Input::new(&q, &v, &[0.0; 3], &tau)).unwrap();
            ea = ea.max(max_abs_diff(&out.tree.qdd, &vecf(&f["a"])));
            el = el.max(max_abs_diff(&lambda(&out), &vecf(&f["lam"])));
            ec = ec.max(closure_residual(case, &out.tree.qdd));
            assert!(out.loop_tau[0] == 0.0);
            // the out-of-plane loop wrench components are zero
            let w = out.loop_wrench_world(0);
            assert!(w[0].abs() < 1e-12 && w[2].abs() < 1e-12 && w[4].abs() < 1e-12);
            if let Some(o) = &first {
                eo = eo.max(max_abs_diff(&o.tree.qdd, &out.tree.qdd));
                eo = eo.max(max_abs_diff(
                    o.loop_wrench[0].as_slice(),
                    out.loop_wrench[0].as_slice(),
                ));
            } else {
                first = Some(out);
            }
        }
    }
    eprintln!(
        "fourbar {form} forward: a {ea:.1e}, lambda {el:.1e}, closure {ec:.1e}, orderings {eo:.1e}"
    );
    assert!(ea <= 1e-9 && el <= 1e-9, "a {ea}, lambda {el}");
    assert!(ec <= 1e-10, "closure {ec}");
    assert!(eo <= 1e-10, "orderings {eo}");
}

fn inverse_case(form: &str) {
    let r = reference();
    let (robot, loops) = fourbar(form);
    let plans = plans(
        &robot,
        &loops,
        LoopProblem::inverse_named(&robot, &["jA"]).unwrap(),
    );
    let (mut et, mut el, mut ec, mut eo, mut eid) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let fwd = LoopDynamicsGraph::new(&robot, &loops, LoopProblem::forward(&robot))
        .unwrap()
        .plan(&OrderingMethod::Colamd)
        .unwrap();
    for case in r["cases"].as_array().unwrap() {
        let (q, v) = (vecf(&case["q"]), vecf(&case["v"]));
        let inv = &case["inverse"];
        assert_eq!(vecf(&inv["actuated_idx"]), vec![0.0]);
        let a = vecf(&inv["a"]);
        ec = ec.max(closure_residual(case, &a));
        let mut first: Option<f64> = None;
        for p in &plans {
            let out = p.solve(&Input::new(&q, &v, &a, &[0.0; 3])).unwrap();
            et = et.max((out.tree.tau[0] - vecf(&inv["tau_actuated"])[0]).abs());
            assert_eq!(&out.tree.tau[1..], &[0.0, 0.0]);
            el = el.max(max_abs_diff(&lambda(&out), &vecf(&inv["lam"])));
            if let Some(t) = first {
                eo = eo.max((t - out.tree.tau[0]).abs());
            } else {
                first = Some(out.tree.tau[0]);
            }
        }
        // inverse(forward(τ)) = τ with τ on jA only, and forward(inverse(a)) = a.
        let tau = [vecf(&case["forward"]["tau"])[0], 0.0, 0.0];
        let fo = fwd.solve(&Input::new(&q, &v, &[0.0; 3], &tau)).unwrap();
        ec = ec.max(closure_residual(case, &fo.tree.qdd));
        let back = plans[0]
            .solve(&Input::new(&q, &v, &fo.tree.qdd, &[0.0; 3]))
            .unwrap();
        eid = eid.max((back.tree.tau[0] - tau[0]).abs());
        let io = plans[0].solve(&Input::new(&q, &v, &a, &[0.0; 3])).unwrap();
        let fa = fwd
            .solve(&Input::new(&q, &v, &[0.0; 3], &io.tree.tau))
            .unwrap();
        eid = eid.max(max_abs_diff(&fa.tree.qdd, &a));
        eid = eid.max(max_abs_diff(
            fa.loop_wrench[0].as_slice(),
            io.loop_wrench[0].as_slice(),
        ));
    }
    eprintln!(
        "fourbar {form} inverse: tau {et:.1e}, lambda {el:.1e}, orderings {eo:.1e}, \
         identities {eid:.1e}, closure {ec:.1e}"
    );
    assert!(et <= 1e-9 && el <= 1e-9, "tau {et}, lambda {el}");
    assert!(eo <= 1e-10 && eid <= 1e-9 && ec <= 1e-10);
}

#[test]
fn fourbar_urdf_forward() {
    forward_case("urdf");
}
#[test]
fn fourbar_sdf_forward() {
    forward_case("sdf");
}
#[test]
fn fourbar_urdf_inverse() {
    inverse_case("urdf");
}
#[test]
fn fourbar_sdf_inverse() {
    inverse_case("sdf");
}
