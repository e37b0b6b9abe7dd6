//! Closed-loop dynamics (graph/loops.rs) against Pinocchio's constrained dynamics in
//! tests/reference/fourbar.json, for the URDF spanning tree + loop JSON and for the SDF
//! file whose loop joint jC closes the loop; identities; orderings; actuation errors.

mod common;

use fgdyn_dynamics::{
    DynamicsGraph, DynamicsPlan, Input, LoopProblem, LoopSpec, OrderingMethod, Output, PlaneMode,
    TreeJoint,
};
use fgdyn_model::{JointKind, Robot};
use fgdyn_spatial::Vec3;
use fgdyn_testdata::reference_dir;
use serde_json::Value;

use fgdyn_testdata::floats as vecf;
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

use common::METHODS;

fn plans(robot: &Robot, loops: &[LoopSpec], problem: LoopProblem) -> Vec<DynamicsPlan> {
    let g = DynamicsGraph::with_loops(robot, loops, problem).unwrap();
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
fn lambda(out: &Output) -> [f64; 2] {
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
        let mut first: Option<Output> = None;
        for p in &plans {
            let out = p.solve(&Input::new(&q, &v, &[0.0; 3], &tau)).unwrap();
            ea = ea.max(max_abs_diff(&out.qdd, &vecf(&f["a"])));
            el = el.max(max_abs_diff(&lambda(&out), &vecf(&f["lam"])));
            ec = ec.max(closure_residual(case, &out.qdd));
            assert!(out.loop_tau[0] == 0.0);
            // the out-of-plane loop wrench components are zero
            let w = out.loop_wrench_world(0);
            assert!(w[0].abs() < 1e-12 && w[2].abs() < 1e-12 && w[4].abs() < 1e-12);
            if let Some(o) = &first {
                eo = eo.max(max_abs_diff(&o.qdd, &out.qdd));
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
    let fwd = DynamicsGraph::with_loops(&robot, &loops, LoopProblem::forward(&robot))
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
            et = et.max((out.tau[0] - vecf(&inv["tau_actuated"])[0]).abs());
            assert_eq!(&out.tau[1..], &[0.0, 0.0]);
            el = el.max(max_abs_diff(&lambda(&out), &vecf(&inv["lam"])));
            if let Some(t) = first {
                eo = eo.max((t - out.tau[0]).abs());
            } else {
                first = Some(out.tau[0]);
            }
        }
        // inverse(forward(τ)) = τ with τ on jA only, and forward(inverse(a)) = a.
        let tau = [vecf(&case["forward"]["tau"])[0], 0.0, 0.0];
        let fo = fwd.solve(&Input::new(&q, &v, &[0.0; 3], &tau)).unwrap();
        ec = ec.max(closure_residual(case, &fo.qdd));
        let back = plans[0]
            .solve(&Input::new(&q, &v, &fo.qdd, &[0.0; 3]))
            .unwrap();
        eid = eid.max((back.tau[0] - tau[0]).abs());
        let io = plans[0].solve(&Input::new(&q, &v, &a, &[0.0; 3])).unwrap();
        let fa = fwd.solve(&Input::new(&q, &v, &[0.0; 3], &io.tau)).unwrap();
        eid = eid.max(max_abs_diff(&fa.qdd, &a));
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

/// Redundant actuation: the minimum-norm torques. Reference: with `b = M a + h`,
/// `τ = B τ_S` and `b = B τ_S + Jᵀ λ`; minimise `‖τ_S‖`.
#[test]
fn fourbar_redundant_min_norm() {
    let r = reference();
    for form in ["urdf", "sdf"] {
        let (robot, loops) = fourbar(form);
        // All three actuated (the URDF's effort limits are all 1000).
        let all = LoopProblem::inverse_from_limits(&fourbar("urdf").0);
        let two = LoopProblem::inverse_named(&robot, &["jA", "jD"]).unwrap();
        let (mut e3, mut e2) = (0.0f64, 0.0f64);
        for (problem, err) in [(all, &mut e3), (two, &mut e2)] {
            let g = DynamicsGraph::with_loops(&robot, &loops, problem.clone()).unwrap();
            assert!(g.is_min_norm());
            let plans: Vec<_> = METHODS.iter().map(|m| g.plan(m)).collect();
            for case in r["cases"].as_array().unwrap() {
                let (q, v) = (vecf(&case["q"]), vecf(&case["v"]));
                let a = vecf(&case["inverse"]["a"]);
                let (m, h, j) = (matf(&case["M"]), vecf(&case["h"]), matf(&case["J"]));
                let b: Vec<f64> = (0..3)
                    .map(|i| (0..3).map(|k| m[i][k] * a[k]).sum::<f64>() + h[i])
                    .collect();
                let jt = |l: [f64; 2]| -> Vec<f64> {
                    (0..3).map(|i| j[0][i] * l[0] + j[1][i] * l[1]).collect()
                };
                let want: Vec<f64> = if problem.joints.iter().all(|j| *j == TreeJoint::Actuated) {
                    // τ = b − Jᵀλ, λ = (J Jᵀ)⁻¹ J b.
                    let jj = |p: usize, s: usize| (0..3).map(|i| j[p][i] * j[s][i]).sum::<f64>();
                    let jb = [jj_b(&j[0], &b), jj_b(&j[1], &b)];
                    let (a11, a12, a22) = (jj(0, 0), jj(0, 1), jj(1, 1));
                    let det = a11 * a22 - a12 * a12;
                    let l = [
                        (a22 * jb[0] - a12 * jb[1]) / det,
                        (a11 * jb[1] - a12 * jb[0]) / det,
                    ];
                    b.iter().zip(jt(l)).map(|(x, y)| x - y).collect()
                } else {
                    // jB passive: c·λ = b_1 with c = J[:,1]; λ = λ0 + t d.
                    let c = [j[0][1], j[1][1]];
                    let cc = c[0] * c[0] + c[1] * c[1];
                    let l0 = [c[0] * b[1] / cc, c[1] * b[1] / cc];
                    let d = [-c[1], c[0]];
                    let r0 = b.iter().zip(jt(l0)).map(|(x, y)| x - y).collect::<Vec<_>>();
                    let u = jt(d);
                    let t = (r0[0] * u[0] + r0[2] * u[2]) / (u[0] * u[0] + u[2] * u[2]);
                    vec![r0[0] - t * u[0], 0.0, r0[2] - t * u[2]]
                };
                for p in &plans {
                    let p = p.as_ref().unwrap();
                    let out = p.solve(&Input::new(&q, &v, &a, &[0.0; 3])).unwrap();
                    *err = err.max(max_abs_diff(&out.tau, &want));
                }
            }
        }
        eprintln!("fourbar {form} min-norm: 3 actuators {e3:.1e}, jA+jD {e2:.1e}");
        assert!(e3 <= 1e-9 && e2 <= 1e-9, "{e3} {e2}");
    }
}

fn jj_b(row: &[f64], b: &[f64]) -> f64 {
    row.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[test]
fn fourbar_under_actuated_is_an_error() {
    let (robot, loops) = fourbar("sdf");
    let e =
        DynamicsGraph::with_loops(&robot, &loops, LoopProblem::inverse(&[false; 3])).unwrap_err();
    assert!(
        matches!(
            e,
            fgdyn_dynamics::DynamicsError::UnderActuated {
                unknown: 0,
                needed: 1,
                ..
            }
        ),
        "{e}"
    );
    eprintln!("{e}");
}

#[test]
fn fourbar_plane_override_and_spatial() {
    let r = reference();
    let case = &r["cases"][0];
    let (q, v, tau) = (
        vecf(&case["q"]),
        vecf(&case["v"]),
        vecf(&case["forward"]["tau"]),
    );
    let (robot, loops) = fourbar("urdf");
    let input = Input::new(&q, &v, &[0.0; 3], &tau);
    let given: Vec<LoopSpec> = loops
        .iter()
        .map(|l| {
            l.clone()
                .with_plane(PlaneMode::Normal(Vec3::new(0.0, -2.0, 0.0)))
        })
        .collect();
    let g = DynamicsGraph::with_loops(&robot, &given, LoopProblem::forward(&robot)).unwrap();
    assert_eq!(g.closure_rows(0), 3);
    let out = g
        .plan(&OrderingMethod::Colamd)
        .unwrap()
        .solve(&input)
        .unwrap();
    assert!(max_abs_diff(&out.qdd, &vecf(&case["forward"]["a"])) < 1e-9);
    // The full 6-row closure of a planar loop is rank deficient: an error, never NaNs.
    let spatial: Vec<LoopSpec> = loops
        .iter()
        .map(|l| l.clone().with_plane(PlaneMode::Spatial))
        .collect();
    let g = DynamicsGraph::with_loops(&robot, &spatial, LoopProblem::forward(&robot)).unwrap();
    assert_eq!(g.closure_rows(0), 6);
    assert_eq!(g.loop_plane(0), None);
    for m in METHODS {
        let res = g.plan(&m).and_then(|p| p.solve(&input));
        let e = res
            .expect_err("spatial closure of a planar loop must fail")
            .to_string();
        eprintln!("spatial {}: {e}", m.name());
        if !e.contains("planning") {
            assert!(e.contains("\"jC\" has the full 6-row"), "{e}");
            assert!(e.contains("loop is planar"), "{e}");
        }
    }
}

/// GTDynamics' four_bar_linkage_pure.sdf: a square (side 2) in the y-z plane, joints about +x,
/// link l1 (vertical, z from 0 to 2) is the ground (the model's root), l2 the top crank from
/// A = (0,0,2) to B = (0,−2,2), l3 the coupler down to C = (0,−2,0), l4 the bottom crank back
/// to D = (0,0,0); jA..: tree j1 (A), j2 (B), j3 (C), loop joint j4 (D, l4 → l1 = world).
/// Masses 1 at the link midpoints, I_xx = 1 about the centre of mass.
///
/// A parallelogram: both cranks turn by φ = q1 about +x, the coupler translates.
/// Heights: z_com(l2) = 2 − sin φ, z_com(l3) = 1 − 2 sin φ, z_com(l4) = −sin φ, so
/// V = g (3 − 4 sin φ) and at φ = 0: ∂V/∂q1 = −4 g = −39.24. With only j1 actuated, the
/// static torque is τ1 = ∂V/∂q1 = −39.24 N·m. Kinetic energy: each crank ½ (1 + 1²) φ̇², the
/// coupler ½ · 1 · (2 φ̇)² → M_eff = 2 + 2 + 4 = 8, so released from rest (τ = 0) at q = 0:
/// q̈1 = 4 g / 8 = 4.905, q̈2 = −q̈1 (l3 does not rotate), q̈3 = q̈1.
#[test]
fn gtdynamics_four_bar_static_and_release() {
    let path = reference_dir().join("models/gtdynamics/four_bar_linkage_pure.sdf");
    let robot = Robot::from_file(path).unwrap();
    assert_eq!(robot.joint_names(), ["j1", "j2", "j3"]);
    assert_eq!(robot.loop_joints.len(), 1);
    assert_eq!(robot.loop_joints[0].name, "j4");
    let z = [0.0; 3];
    let g = 9.81;
    let inv =
        DynamicsGraph::from_robot(&robot, LoopProblem::inverse_named(&robot, &["j1"]).unwrap())
            .unwrap();
    let n = inv.loop_plane(0).unwrap();
    assert!(n.cross(&Vec3::x()).norm() < 1e-9, "{n}");
    let fwd = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
    let (mut es, mut er) = (0.0f64, 0.0f64);
    for m in METHODS {
        let out = inv
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&z, &z, &z, &z))
            .unwrap();
        es = es.max(max_abs_diff(&out.tau, &[-4.0 * g, 0.0, 0.0]));
        let out = fwd
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&z, &z, &z, &z))
            .unwrap();
        let a = 4.0 * g / 8.0;
        er = er.max(max_abs_diff(&out.qdd, &[a, -a, a]));
        er = er.max((out.loop_qdd[0].abs() - a).abs());
        // holding torque → no motion
        let out = fwd
            .plan(&m)
            .unwrap()
            .solve(&Input::new(&z, &z, &z, &[-4.0 * g, 0.0, 0.0]))
            .unwrap();
        er = er.max(max_abs_diff(&out.qdd, &z));
    }
    eprintln!("gtdynamics four bar: static torque {es:.1e}, release {er:.1e}");
    assert!(es < 1e-9 && er < 1e-9, "{es} {er}");
}

/// A loop joint to the root link of a model given a floating base closes to the base, which
/// moves: a loop spec's side on no body is the world, so it would pin the base to the world and
/// answer silently for another mechanism. The graph refuses it, naming the joint and the link.
#[test]
fn a_loop_to_the_root_link_of_a_floating_base_is_refused() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/fivebar_gtdynamics.sdf"
    );
    let fixed = Robot::from_file(path).unwrap();
    let on_root: Vec<String> = (fixed.loop_joints.iter())
        .filter(|j| j.parent.is_none() || j.child.is_none())
        .map(|j| j.name.clone())
        .collect();
    assert!(
        !on_root.is_empty(),
        "the model closes a loop to its root link"
    );
    assert!(DynamicsGraph::from_robot(&fixed, LoopProblem::forward(&fixed)).is_ok());
    let floating = fixed.with_floating_base();
    let err = DynamicsGraph::from_robot(&floating, LoopProblem::forward(&floating))
        .unwrap_err()
        .to_string();
    assert!(err.contains(&on_root[0]), "{err}");
    assert!(err.contains("floating base"), "{err}");
}

/// `LoopSpec::point_closure` onto the root link of a floating base is refused too (the root
/// link is on no body, which would mean the world: the base pinned); between two other links
/// it is built as before.
#[test]
fn a_point_closure_to_the_root_link_of_a_floating_base_is_refused() {
    let models = reference_dir().join("models");
    let robot = Robot::from_file(models.join("fourbar_tree.urdf"))
        .unwrap()
        .with_floating_base();
    let text = std::fs::read_to_string(models.join("fourbar_loop.json")).unwrap();
    let json: Value = serde_json::from_str(&text).unwrap();
    let c = &json["closure"];
    let root = robot
        .links
        .iter()
        .find(|l| l.body.is_none())
        .expect("a root link")
        .name
        .clone();
    let err = LoopSpec::point_closure(
        &robot,
        "to_root",
        (c["body1"].as_str().unwrap(), Vec3::zeros()),
        (root.as_str(), Vec3::zeros()),
        None,
        Vec3::zeros(),
        &vec![0.0; robot.dof()],
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains(&root) && err.contains("floating base"),
        "{err}"
    );
    let fixed = Robot::from_file(models.join("fourbar_tree.urdf")).unwrap();
    assert!(loop_from_json_ok(&fixed, &json) && loop_from_json_ok(&robot, &json));
}

/// Whether `fourbar_loop.json`'s closure builds on `robot` (between two moving links).
fn loop_from_json_ok(robot: &Robot, json: &Value) -> bool {
    let c = &json["closure"];
    let p = |v: &Value| {
        let x = vecf(v);
        Vec3::new(x[0], x[1], x[2])
    };
    LoopSpec::point_closure(
        robot,
        "closure",
        (c["body1"].as_str().unwrap(), p(&c["point1"])),
        (c["body2"].as_str().unwrap(), p(&c["point2"])),
        Some(JointKind::Revolute),
        Vec3::y(),
        &vec![0.0; robot.dof()],
    )
    .is_ok()
}

/// With a floating base and loops, `Input::qdd` and `Input::tau` may carry the loop joints'
/// entries after the root's 6 and the tree joints' (`ROOT_NV + n + nl`, the layout `fill_loops`
/// reads), as without a floating base (`n + nl`); the same solve as without them.
#[test]
fn a_floating_base_with_loops_takes_the_loop_joints_entries() {
    let path = reference_dir().join("models/fourbar.sdf");
    let robot = Robot::from_file(path).unwrap().with_floating_base();
    let g = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
    let plan = g.plan(&fgdyn_dynamics::Ordering::Aba).unwrap();
    let (nq, nv) = (robot.nq(), robot.nv());
    let mut q = vec![0.0; nq];
    q[6] = 1.0;
    let qd = vec![0.1; nv];
    let tau: Vec<f64> = (0..nv).map(|j| 0.3 * j as f64 - 1.0).collect();
    let short = plan
        .solve(&Input::new(&q, &qd, &vec![0.0; nv], &tau))
        .unwrap();
    let mut tau_loops = tau.clone();
    tau_loops.push(0.0);
    let long = plan
        .solve(&Input::new(&q, &qd, &vec![0.0; nv + 1], &tau_loops))
        .unwrap();
    assert_eq!(short.qdd, long.qdd);
    assert_eq!(short.loop_wrench, long.loop_wrench);
}

// ---------------------------------------------------------------------------------------------
// Assembly and closure violation on a floating base (the root pose q[0..7] is part of q)
// ---------------------------------------------------------------------------------------------

/// A free trunk with a spatial 3R arm (j1 about z, j2 about y, j3 about x) and a point closure
/// `tip` from the world onto the arm's last link, and a state closed by construction (not by
/// our assembly): tree `q`, `q̇`, a root pose and angular velocity drawn; the world point is where
/// the tip point is, and the root's linear velocity the one that keeps the tip point still
/// (`[Ad(C_T_0) V_0 + Ad(C_T_b) V_b(V_0 = 0)]_lin = 0`, solved for `v_0`).
#[allow(non_snake_case)]
fn floating_arm_to_world() -> (Robot, LoopSpec, Vec<f64>, Vec<f64>) {
    use fgdyn_model::floating::{pose_from_q, v_from_twist};
    use fgdyn_spatial::{Pose, Twist, Vec6};
    const URDF: &str = r#"<robot name="arm_on_trunk">
      <link name="trunk"><inertial><mass value="4.0"/>
        <inertia ixx="0.12" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.25"/></inertial></link>
      <link name="l1"><inertial><origin xyz="0 0 0.2"/><mass value="1.5"/>
        <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.004"/></inertial></link>
      <link name="l2"><inertial><origin xyz="0.25 0 0"/><mass value="1.0"/>
        <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
      <link name="l3"><inertial><origin xyz="0.15 0 0"/><mass value="0.6"/>
        <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.006"/></inertial></link>
      <joint name="j1" type="continuous"><parent link="trunk"/><child link="l1"/>
        <origin xyz="0.1 0 0.15"/><axis xyz="0 0 1"/></joint>
      <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
        <origin xyz="0 0 0.4" rpy="0.1 0 0"/><axis xyz="0 1 0"/></joint>
      <joint name="j3" type="continuous"><parent link="l2"/><child link="l3"/>
        <origin xyz="0.5 0 0"/><axis xyz="1 0 0"/></joint>
    </robot>"#;
    let robot = Robot::from_urdf_str(URDF, "arm_on_trunk.urdf")
        .unwrap()
        .with_floating_base();
    let (qt, qdt) = ([0.4, 0.3, -0.35], [0.7, -0.5, 0.9]);
    let root = [0.3, -0.2, 0.8, 0.1, -0.3, 0.2, 0.0];
    let norm = root[3..].iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut q: Vec<f64> = root[..3].to_vec();
    q.extend(root[3..].iter().map(|x| x / norm));
    q.extend(qt);
    let world_T_base = pose_from_q("q", &q[..7]).unwrap();
    let fk = robot.forward_kinematics(&qt).unwrap();
    let b_T_C = Pose::from_translation(Vec3::new(0.3, 0.02, -0.01));
    let base_T_C = fk[2].compose(&b_T_C);
    let w_T_C = world_T_base.compose(&base_T_C);
    let spec = LoopSpec {
        name: "tip".into(),
        parent: None,
        parent_T_joint: Pose::from_xyz_rpy(w_T_C.trans, Vec3::new(0.2, -0.1, 0.4)),
        child: Some(2),
        child_T_joint: b_T_C,
        screw_axis: Vec6::zeros(),
        plane: PlaneMode::Point,
    };
    // Body twists with the base at rest (eq. 4), then v_0 from the tip's zero point velocity.
    let mut tw: Vec<Twist> = Vec::new();
    for (i, joint) in robot.joints.iter().enumerate() {
        let parent = joint.parent.map_or(Twist::zeros(), |p| tw[p]);
        let t = robot.joint_transform(i, qt[i]).inverse().act_twist(&parent);
        tw.push(t + joint.screw_axis * qdt[i]);
    }
    let lin = |t: &Twist| Vec3::new(t[3], t[4], t[5]);
    let c_T_0 = base_T_C.inverse();
    let w0 = Vec3::new(0.4, -0.6, 0.25);
    let from_joints = lin(&b_T_C.inverse().act_twist(&tw[2]));
    let from_w0 = lin(&c_T_0.act_twist(&Twist::new(w0.x, w0.y, w0.z, 0.0, 0.0, 0.0)));
    let v0 = c_T_0.rot.tr_mul(&(-from_joints - from_w0));
    let mut qd = v_from_twist(&Twist::new(w0.x, w0.y, w0.z, v0.x, v0.y, v0.z)).to_vec();
    qd.extend(qdt);
    (robot, spec, q, qd)
}

/// The floating arm's graph with its world loop.
fn floating_arm_graph() -> (DynamicsGraph, LoopSpec, Vec<f64>, Vec<f64>) {
    let (robot, spec, q, qd) = floating_arm_to_world();
    let specs = std::slice::from_ref(&spec);
    let g = DynamicsGraph::with_loops(&robot, specs, LoopProblem::forward(&robot)).unwrap();
    (g, spec, q, qd)
}

/// A loop to the world on a floating base: `closure_violation` reads the root pose `q[0..7]`
/// (0 at the state closed by construction, the root's displacement when the base moves by 0.1
/// along the world frame `P`'s x axis: the residual's translation is in `P`), and
/// tree positions alone are an error naming the loop joint (they used to be read as a base at
/// the world origin: a silently wrong violation).
#[test]
fn floating_world_loop_closure_violation_reads_the_root_pose() {
    let (g, spec, q, _) = floating_arm_graph();
    let closed = g.closure_violation(&q).unwrap();
    assert!(closed[0] < 1e-12, "closed state: violation {closed:?}");
    let mut moved = q.clone();
    for (k, x) in moved[..3].iter_mut().enumerate() {
        *x += 0.1 * spec.parent_T_joint.rot[(k, 0)];
    }
    let v = g.closure_violation(&moved).unwrap()[0];
    assert!(
        (v - 0.1).abs() < 1e-12,
        "root moved by 0.1 along P's x: {v}"
    );
    let err = g.closure_violation(&q[7..]).unwrap_err().to_string();
    assert!(
        err.contains("\"tip\"") && err.contains("root pose"),
        "{err}"
    );
    let err = g.closure_violation(&q[1..]).unwrap_err().to_string();
    assert!(err.contains("9 entries given, the robot has 10"), "{err}");
}

/// A loop to the world on a floating base: `assemble` takes the root pose and twist as given
/// and solves the omitted tree coordinates with the base there: it recovers the state closed by
/// construction (`q_j2`, `q_j3`, `q̇_j2`, `q̇_j3` omitted) and keeps the root entries; tree
/// entries alone and an omitted root entry are errors.
#[test]
fn floating_world_loop_assemble_takes_the_root_pose_as_given() {
    let (g, _, q, qd) = floating_arm_graph();
    let mut pq: Vec<Option<f64>> = q.iter().map(|&x| Some(x)).collect();
    let mut pqd: Vec<Option<f64>> = qd.iter().map(|&x| Some(x)).collect();
    for j in [8, 9] {
        pq[j] = None;
    }
    for j in [7, 8] {
        pqd[j] = None;
    }
    let (qa, qda) = g.assemble(&pq, &pqd).unwrap();
    assert_eq!((qa.len(), qda.len()), (10, 9));
    assert_eq!(&qa[..8], &q[..8]);
    assert_eq!(&qda[..7], &qd[..7]);
    let (eq, eqd) = (max_abs_diff(&qa, &q), max_abs_diff(&qda, &qd));
    assert!(
        eq < 1e-9 && eqd < 1e-9,
        "q error {eq:.3e}, qd error {eqd:.3e}"
    );
    let err = g.assemble(&pq[7..], &pqd[6..]).unwrap_err().to_string();
    assert!(
        err.contains("\"tip\"") && err.contains("root pose"),
        "{err}"
    );
    let mut no_root = pq.clone();
    no_root[2] = None;
    let err = g.assemble(&no_root, &pqd).unwrap_err().to_string();
    assert!(
        err.contains("q[2] of the floating base's root joint"),
        "{err}"
    );
    let err = g.assemble(&pq, &pqd[6..]).unwrap_err().to_string();
    assert!(
        err.contains("qd: 3 entries given, the robot has 9"),
        "{err}"
    );
}

/// A loop between two bodies on a floating base does not depend on the root pose and twist:
/// `assemble` and `closure_violation` close the fourbar (its ground the floating base) to
/// Pinocchio's states (the crank's q, q̇ given) with tree entries only, and with the root's
/// entries first for a drawn root pose and twist, which are kept.
#[test]
fn floating_bodies_loop_assembles_with_or_without_the_root() {
    let r = reference();
    let path = reference_dir().join("models/fourbar.sdf");
    let robot = Robot::from_file(path).unwrap().with_floating_base();
    let g = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
    let norm = (0.3f64 * 0.3 + 0.5 * 0.5 + 0.1 * 0.1 + 0.8 * 0.8).sqrt();
    let root_q = [
        1.0,
        -2.0,
        0.5,
        0.3 / norm,
        -0.5 / norm,
        0.1 / norm,
        0.8 / norm,
    ];
    let root_qd = [0.4, -0.2, 0.9, 1.1, -0.7, 0.3];
    let (mut eq, mut eqd, mut ev) = (0.0f64, 0.0f64, 0.0f64);
    for case in r["cases"].as_array().unwrap() {
        let (q, v) = (vecf(&case["q"]), vecf(&case["v"]));
        let crank = |x: &[f64]| -> Vec<Option<f64>> { vec![Some(x[0]), None, None] };
        let (qa, qda) = g.assemble(&crank(&q), &crank(&v)).unwrap();
        eq = eq.max(max_abs_diff(&qa, &q));
        eqd = eqd.max(max_abs_diff(&qda, &v));
        ev = ev.max(g.closure_violation(&q).unwrap()[0]);
        let with_root = |root: &[f64], x: &[f64]| -> Vec<Option<f64>> {
            root.iter().map(|&r| Some(r)).chain(crank(x)).collect()
        };
        let (qf, qdf) = g
            .assemble(&with_root(&root_q, &q), &with_root(&root_qd, &v))
            .unwrap();
        assert_eq!((&qf[..7], &qdf[..6]), (&root_q[..], &root_qd[..]));
        eq = eq.max(max_abs_diff(&qf[7..], &q));
        eqd = eqd.max(max_abs_diff(&qdf[6..], &v));
        let full: Vec<f64> = root_q.iter().chain(&q).copied().collect();
        ev = ev.max(g.closure_violation(&full).unwrap()[0]);
    }
    assert!(
        eq < 1e-9 && eqd < 1e-9,
        "q error {eq:.3e}, qd error {eqd:.3e}"
    );
    assert!(
        ev < 1e-9,
        "closure violation of Pinocchio's states {ev:.3e}"
    );
}
