//! Derivatives with closures against central differences of our own solves (step `H`,
//! tolerance `TOL` relative to `max(1, |column|∞)`), under every ordering that plans:
//!
//! * rigid contacts (tests/reference/solo12_contacts.json: four point feet; g1_contacts.json:
//!   two 6d ankles; floating base, `q ⊕ dq` by `Robot::integrate`): forward dynamics with
//!   contacts (q̈ and the contact wrenches) and inverse dynamics with contacts (τ and the
//!   minimum-norm wrenches; solved without the consistency check of the given q̈, which a
//!   perturbed q breaks to first order); and the block identity `∂q̈/∂τ = M⁻¹ − M⁻¹Jᵀ(J M⁻¹
//!   Jᵀ)⁻¹ J M⁻¹` with Pinocchio's `M`, `J` from the reference file;
//! * the four-bar (tests/reference/models/fourbar.sdf): forward dynamics and the hybrid problem
//!   with the crank's q̈ given, along the independent coordinate (the crank), the dependent
//!   ones re-closed by [`DynamicsGraph::assemble`] at position and velocity level.

use crate::graph::get_vec6;
use crate::{
    Derivatives, DynamicsGraph, DynamicsPlan, Input, LoopProblem, Ordering, Output, TreeJoint,
};
use fgdyn_model::floating::{self, ROOT_NV};
use fgdyn_model::Robot;
use fgdyn_spatial::{Vec3, Wrench};
use fgdyn_testdata::{floats, reference_dir, reference_json};
use nalgebra::DMatrix;

/// Central-difference step.
const H: f64 = 1e-4;
/// Tolerance relative to `max(1, |column|∞)`.
const TOL: f64 = 1e-5;

/// One solve without the check that the given q̈ hold the contacts (see the module docs).
fn solve_unchecked(plan: &DynamicsPlan, input: &Input) -> Output {
    let mut ws = plan.new_workspace();
    let mut out = plan.new_output();
    plan.check_and_fill(&mut ws, input, &mut out).unwrap();
    plan.plan
        .solve_into(&ws.values, &mut ws.elim, &mut ws.solution)
        .unwrap();
    let (sol, g) = (&ws.solution, &plan.graph);
    let ov = if g.base.is_some() { ROOT_NV } else { 0 };
    for (i, &[_, _]) in plan.layout.joint_solution.iter().enumerate() {
        let [qdd, tau] = plan.layout.joint_solution[i];
        out.qdd[ov + i] = qdd.map_or(input.qdd[ov + i], |o| sol[o]);
        out.tau[ov + i] = tau.map_or(input.tau[ov + i], |o| sol[o]);
    }
    if let Some(b) = &plan.layout.base {
        let [accel, wrench] = b.solution;
        match accel {
            Some(o) => {
                out.qdd[..ROOT_NV].copy_from_slice(&floating::v_from_twist(&get_vec6(&sol[o..])))
            }
            None => out.qdd[..ROOT_NV].copy_from_slice(&input.qdd[..ROOT_NV]),
        }
        match wrench {
            Some(o) => {
                out.tau[..ROOT_NV].copy_from_slice(&floating::tau_from_wrench(&get_vec6(&sol[o..])))
            }
            None => out.tau[..ROOT_NV].copy_from_slice(&input.tau[..ROOT_NV]),
        }
    }
    for (k, l) in g.loops.iter().enumerate() {
        let o = g.graph.var_offset(l.wrench);
        out.loop_wrench[k] = match g.graph.var_dim(l.wrench) {
            3 => Wrench::new(0.0, 0.0, 0.0, sol[o], sol[o + 1], sol[o + 2]),
            _ => get_vec6(&sol[o..]),
        };
    }
    out
}

/// The solved values in the rows of [`Derivatives`]: per entry of q̇ the solved one of q̈, τ
/// (0 where both are given), then the loop wrenches.
fn solved(plan: &DynamicsPlan, out: &Output) -> Vec<f64> {
    let g = &plan.graph;
    let ov = if g.base.is_some() { ROOT_NV } else { 0 };
    let mut v = Vec::new();
    if g.base.is_some() {
        let r = g.problem.root;
        for c in 0..ROOT_NV {
            v.push(match (r.qdd_known(), r.tau_known()) {
                (true, false) => out.tau[c],
                (false, true) => out.qdd[c],
                _ => 0.0,
            });
        }
    }
    for (i, j) in g.problem.joints.iter().enumerate() {
        v.push(if j.qdd_known() {
            out.tau[ov + i]
        } else {
            out.qdd[ov + i]
        });
    }
    for w in &out.loop_wrench {
        v.extend(w.iter());
    }
    v
}

/// `[d_solved; d_loop_wrench]` of one input kind (0 q, 1 q̇, 2 known).
fn stacked(d: &Derivatives, what: usize) -> DMatrix<f64> {
    let (a, b) = match what {
        0 => (&d.d_solved_d_q, &d.d_loop_wrench_d_q),
        1 => (&d.d_solved_d_qd, &d.d_loop_wrench_d_qd),
        _ => (&d.d_solved_d_known, &d.d_loop_wrench_d_known),
    };
    let mut m = DMatrix::zeros(a.nrows() + b.nrows(), a.ncols());
    m.view_mut((0, 0), a.shape()).copy_from(a);
    m.view_mut((a.nrows(), 0), b.shape()).copy_from(b);
    m
}

/// The largest error of `got` against a central difference `(up − dn) / 2H`, relative to
/// `max(1, |column|∞)`.
fn col_err(got: &DMatrix<f64>, c: usize, up: &[f64], dn: &[f64]) -> f64 {
    let fd: Vec<f64> = up
        .iter()
        .zip(dn)
        .map(|(u, d)| (u - d) / (2.0 * H))
        .collect();
    let scale = fd.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    (0..got.nrows())
        .map(|r| (got[(r, c)] - fd[r]).abs() / scale)
        .fold(0.0, f64::max)
}

fn contacts_setup(name: &str) -> (serde_json::Value, Robot, Vec<fgdyn_model::Contact>, Vec3) {
    let r = reference_json(name);
    let robot = Robot::from_urdf_file(reference_dir().join(r["urdf"].as_str().unwrap()))
        .unwrap()
        .with_floating_base();
    let form: serde_json::Value = (r["contacts"].as_array().unwrap().iter())
        .map(|c| serde_json::json!({"link": c["link"], "type": c["type"]}))
        .collect();
    let contacts = robot.contacts_from_json(&form).unwrap();
    let gravity = Vec3::from_column_slice(&floats(&r["gravity"]));
    (r, robot, contacts, gravity)
}

/// Every column of `d` (q ⊕ dq, q̇, known) against central differences of `solve`.
fn check_columns(
    plan: &DynamicsPlan,
    robot: &Robot,
    input: &Input,
    d: &Derivatives,
    solve: &dyn Fn(&Input) -> Vec<f64>,
    known_qdd: bool,
) -> [f64; 3] {
    let nv = robot.nv();
    let mut worst = [0.0f64; 3];
    let (q, qd, qdd, tau) = (input.q, input.qd, input.qdd, input.tau);
    for c in 0..nv {
        let mut dq = vec![0.0; nv];
        dq[c] = H;
        let qp = robot.integrate(q, &dq).unwrap();
        dq[c] = -H;
        let qm = robot.integrate(q, &dq).unwrap();
        let at = |qq: &[f64], v: &[f64], a: &[f64], t: &[f64]| {
            let mut i = Input::new(qq, v, a, t);
            i.gravity = input.gravity;
            solve(&i)
        };
        worst[0] = worst[0].max(col_err(
            &stacked(d, 0),
            c,
            &at(&qp, qd, qdd, tau),
            &at(&qm, qd, qdd, tau),
        ));
        let (mut vp, mut vm) = (qd.to_vec(), qd.to_vec());
        vp[c] += H;
        vm[c] -= H;
        worst[1] = worst[1].max(col_err(
            &stacked(d, 1),
            c,
            &at(q, &vp, qdd, tau),
            &at(q, &vm, qdd, tau),
        ));
        let (mut kp, mut km) = if known_qdd {
            (qdd.to_vec(), qdd.to_vec())
        } else {
            (tau.to_vec(), tau.to_vec())
        };
        kp[c] += H;
        km[c] -= H;
        let (up, dn) = if known_qdd {
            (at(q, qd, &kp, tau), at(q, qd, &km, tau))
        } else {
            (at(q, qd, qdd, &kp), at(q, qd, qdd, &km))
        };
        worst[2] = worst[2].max(col_err(&stacked(d, 2), c, &up, &dn));
    }
    let _ = plan;
    worst
}

#[test]
fn contacts_against_central_differences_every_ordering() {
    for name in ["solo12_contacts", "g1_contacts"] {
        let (r, robot, contacts, gravity) = contacts_setup(name);
        let (n, nv) = (robot.dof(), robot.nv());
        let forward =
            DynamicsGraph::with_contacts(&robot, &contacts, LoopProblem::forward(&robot)).unwrap();
        let inverse = DynamicsGraph::with_contacts(
            &robot,
            &contacts,
            LoopProblem::inverse(&vec![true; n]).with_root(TreeJoint::Passive),
        )
        .unwrap();
        let cases = r["cases"].as_array().unwrap();
        for ordering in Ordering::all() {
            let (fwd, inv) = (
                forward.plan(&ordering).unwrap(),
                inverse.plan(&ordering).unwrap(),
            );
            let mut worst = [0.0f64; 7];
            for case in cases.iter().take(3) {
                let (q, v) = (floats(&case["q"]), floats(&case["v"]));
                let zeros = vec![0.0; nv];
                let mut tau = vec![0.0; ROOT_NV];
                tau.extend(floats(&case["forward"]["tau"]));
                let mut input = Input::new(&q, &v, &zeros, &tau);
                input.gravity = gravity;
                let (_, d) = fwd.derivatives(&input).unwrap();
                let solve = |i: &Input| solved(&fwd, &fwd.solve(i).unwrap());
                let w = check_columns(&fwd, &robot, &input, &d, &solve, false);
                worst[..3]
                    .iter_mut()
                    .zip(w)
                    .for_each(|(a, b)| *a = a.max(b));
                // ∂q̈/∂τ = M⁻¹ − M⁻¹Jᵀ(J M⁻¹ Jᵀ)⁻¹ J M⁻¹ (Pinocchio's M and J).
                let mat = |v: &serde_json::Value| {
                    let rows: Vec<Vec<f64>> = v.as_array().unwrap().iter().map(floats).collect();
                    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
                };
                let (m, j) = (mat(&case["M"]), mat(&case["J"]));
                let mi = m.try_inverse().unwrap();
                let jmj = (&j * &mi * j.transpose()).try_inverse().unwrap();
                let want = &mi - &mi * j.transpose() * jmj * &j * &mi;
                let e = (&d.d_solved_d_known - &want).amax() / want.amax();
                worst[3] = worst[3].max(e);
                // Inverse dynamics with contacts at the reference's consistent q̈.
                let a = floats(&case["inverse"]["a"]);
                let mut input = Input::new(&q, &v, &a, &zeros);
                input.gravity = gravity;
                let (_, d) = inv.derivatives(&input).unwrap();
                let solve = |i: &Input| solved(&inv, &solve_unchecked(&inv, i));
                let w = check_columns(&inv, &robot, &input, &d, &solve, true);
                worst[4..]
                    .iter_mut()
                    .zip(w)
                    .for_each(|(a, b)| *a = a.max(b));
                assert!(d.d_solved_d_q.rows(0, ROOT_NV).amax() == 0.0, "root rows");
            }
            eprintln!(
                "{name} {}: forward with contacts q {:.1e} qd {:.1e} tau {:.1e}, \
                 dqdd/dtau vs M, J {:.1e}; inverse with contacts q {:.1e} qd {:.1e} qdd {:.1e}",
                ordering.name(),
                worst[0],
                worst[1],
                worst[2],
                worst[3],
                worst[4],
                worst[5],
                worst[6]
            );
            assert!(
                worst.iter().all(|&e| e < TOL),
                "{name} {}: {worst:?}",
                ordering.name()
            );
        }
    }
}

fn fourbar() -> Robot {
    Robot::from_file(reference_dir().join("models/fourbar.sdf")).unwrap()
}

/// A consistent state of the four-bar with crank angle `q0` and rate `qd0`.
fn closed(g: &DynamicsGraph, q0: f64, qd0: f64) -> (Vec<f64>, Vec<f64>) {
    g.assemble(&[Some(q0), None, None], &[Some(qd0), None, None])
        .unwrap()
}

#[test]
fn fourbar_along_the_crank_every_ordering() {
    let robot = fourbar();
    let forward = LoopProblem::forward(&robot);
    let hybrid = LoopProblem {
        joints: vec![TreeJoint::Actuated, TreeJoint::Free, TreeJoint::Free],
        ..forward.clone()
    };
    for (what, problem) in [("forward", forward), ("hybrid", hybrid)] {
        let graph = DynamicsGraph::from_robot(&robot, problem).unwrap();
        let mut planned = 0;
        for ordering in Ordering::all() {
            let Ok(plan) = graph.plan(&ordering) else {
                continue;
            };
            planned += 1;
            let mut worst = [0.0f64; 3];
            for &(q0, qd0, known) in &[(0.3, 0.7, 0.4), (-0.5, -1.2, 1.5), (1.0, 2.0, -0.8)] {
                let (q, qd) = closed(&graph, q0, qd0);
                let k = [known, 0.3 * known, -0.2];
                let (qdd, tau) = match what {
                    "forward" => ([0.0; 3], k),
                    _ => ([known, 0.0, 0.0], [0.0, 0.3 * known, -0.2]),
                };
                let input = Input::new(&q, &qd, &qdd, &tau);
                let (_, d) = plan.derivatives(&input).unwrap();
                assert_eq!(d.independent, vec![0], "{what}: the crank is independent");
                let dep =
                    d.d_solved_d_q.columns(1, 2).amax() + d.d_solved_d_qd.columns(1, 2).amax();
                assert_eq!(dep, 0.0, "{what}: dependent columns are zero");
                let solve = |q: &[f64], qd: &[f64], qdd: &[f64], tau: &[f64]| {
                    solved(&plan, &plan.solve(&Input::new(q, qd, qdd, tau)).unwrap())
                };
                let (qp, qdp) = closed(&graph, q0 + H, qd0);
                let (qm, qdm) = closed(&graph, q0 - H, qd0);
                worst[0] = worst[0].max(col_err(
                    &stacked(&d, 0),
                    0,
                    &solve(&qp, &qdp, &qdd, &tau),
                    &solve(&qm, &qdm, &qdd, &tau),
                ));
                let vel = |v0: f64| {
                    graph
                        .assemble(
                            &q.iter().map(|&x| Some(x)).collect::<Vec<_>>(),
                            &[Some(v0), None, None],
                        )
                        .unwrap()
                        .1
                };
                worst[1] = worst[1].max(col_err(
                    &stacked(&d, 1),
                    0,
                    &solve(&q, &vel(qd0 + H), &qdd, &tau),
                    &solve(&q, &vel(qd0 - H), &qdd, &tau),
                ));
                // Known columns: every given value is a free input (partial derivatives).
                for c in 0..3 {
                    let given_qdd = what == "hybrid" && c == 0;
                    let (mut ap, mut am, mut tp, mut tm) = (qdd, qdd, tau, tau);
                    if given_qdd {
                        ap[c] += H;
                        am[c] -= H;
                    } else {
                        tp[c] += H;
                        tm[c] -= H;
                    }
                    worst[2] = worst[2].max(col_err(
                        &stacked(&d, 2),
                        c,
                        &solve(&q, &qd, &ap, &tp),
                        &solve(&q, &qd, &am, &tm),
                    ));
                }
            }
            eprintln!(
                "fourbar {what} {}: q {:.1e} qd {:.1e} known {:.1e}",
                ordering.name(),
                worst[0],
                worst[1],
                worst[2]
            );
            assert!(
                worst.iter().all(|&e| e < TOL),
                "fourbar {what} {}: {worst:?}",
                ordering.name()
            );
        }
        assert!(planned >= 4, "{what}: {planned} orderings plan");
    }
}
