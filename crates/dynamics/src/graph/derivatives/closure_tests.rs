//! Derivatives with closures against central differences of our own solves (step `H`,
//! tolerance `TOL` relative to `max(1, |column|∞)`), under every ordering that plans:
//!
//! * rigid contacts (tests/reference/solo12_contacts.json: four point feet; g1_contacts.json:
//!   two 6d ankles; floating base, `q ⊕ dq` by `Robot::integrate`): forward dynamics with
//!   contacts (q̈ and the contact wrenches) and inverse dynamics with contacts (τ and the
//!   minimum-norm wrenches; solved without the consistency check of the given q̈, which a
//!   perturbed q breaks to first order); and the block identity `∂q̈/∂τ = M⁻¹ − M⁻¹Jᵀ(J M⁻¹
//!   Jᵀ)⁻¹ J M⁻¹` with Pinocchio's `M`, `J` from the reference file;
//! * the four-bar (tests/reference/models/fourbar.sdf, mobility 1) and the five-bar
//!   (models/fivebar.sdf, mobility 2): forward dynamics and a hybrid problem (cranks' q̈ given),
//!   along the independent coordinates (the default rule's, and the five-bar's two cranks
//!   chosen by `set_independent`), the dependent ones re-closed by
//!   [`DynamicsGraph::assemble`] at position and velocity level; the known columns directly.
//!
//! Measured (H = 1e-4): contacts ≤ 2.5e-6 (g1 forward, natural ordering; the τ and q̇ columns
//! are linear or quadratic, so that is the solves' rounding over 2H), the block identity
//! ≤ 7.5e-13; loops ≤ 4.8e-7 (q columns, the O(H²) truncation), ≤ 1e-10 otherwise.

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
pub(super) const H: f64 = 1e-4;
/// Tolerance relative to `max(1, |column|∞)`.
pub(super) const TOL: f64 = 1e-5;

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
    for (i, &[qdd, tau]) in plan.layout.joint_solution.iter().enumerate() {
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
pub(super) fn solved(plan: &DynamicsPlan, out: &Output) -> Vec<f64> {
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
pub(super) fn stacked(d: &Derivatives, what: usize) -> DMatrix<f64> {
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
pub(super) fn col_err(got: &DMatrix<f64>, c: usize, up: &[f64], dn: &[f64]) -> f64 {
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
                let w = check_columns(&robot, &input, &d, &solve, false);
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
                let w = check_columns(&robot, &input, &d, &solve, true);
                worst[4..]
                    .iter_mut()
                    .zip(w)
                    .for_each(|(a, b)| *a = a.max(b));
                assert!(d.d_solved_d_q.rows(0, ROOT_NV).amax() == 0.0, "root rows");
            }
            let worst_text = worst.map(|e| format!("{e:.1e}"));
            eprintln!(
                "{name} {}: [forward with contacts: q, qd, tau, dqdd/dtau vs M, J; inverse with \
                 contacts: q, qd, qdd] {worst_text:?}",
                ordering.name()
            );
            assert!(
                worst.iter().all(|&e| e < TOL),
                "{name} {}: {worst:?}",
                ordering.name()
            );
        }
    }
}

/// A consistent state with the independent coordinates `ind` at `q_ind`, `qd_ind`, the others
/// closed by [`DynamicsGraph::assemble`]; `q` given whole keeps the positions.
pub(super) fn closed(
    g: &DynamicsGraph,
    ind: &[usize],
    q: Result<&[f64], &[f64]>,
    qd_ind: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let n = g.robot().dof();
    let pick = |vals: &[f64]| -> Vec<Option<f64>> {
        let mut v = vec![None; n];
        for (k, &j) in ind.iter().enumerate() {
            v[j] = Some(vals[k]);
        }
        v
    };
    let qv = match q {
        Ok(all) => all.iter().map(|&x| Some(x)).collect(),
        Err(q_ind) => pick(q_ind),
    };
    g.assemble(&qv, &pick(qd_ind)).unwrap()
}

/// Every column along the independent coordinates `ind` (and every known column) against
/// central differences of solves at re-closed states, for the problems `problems` (tree joints'
/// choice; the known values `known(state)` per tree joint, the q̈ where given, else τ).
fn check_loop_model(
    name: &str,
    robot: &Robot,
    problems: &[(&str, Vec<TreeJoint>)],
    (ind, chosen): (&[usize], bool),
    states: &[(Vec<f64>, Vec<f64>, Vec<f64>)],
) {
    let n = robot.dof();
    for (what, joints) in problems {
        let problem = LoopProblem {
            joints: joints.clone(),
            ..LoopProblem::forward(robot)
        };
        let graph = DynamicsGraph::from_robot(robot, problem).unwrap();
        let mut planned = 0;
        for ordering in Ordering::all() {
            let Ok(plan) = graph.plan(&ordering) else {
                continue;
            };
            planned += 1;
            let mut worst = [0.0f64; 3];
            for (q_ind, qd_ind, known) in states {
                let (q, qd) = closed(&graph, ind, Err(q_ind), qd_ind);
                let (mut qdd, mut tau) = (vec![0.0; n], vec![0.0; n]);
                for j in 0..n {
                    match joints[j].qdd_known() {
                        true => qdd[j] = known[j],
                        false => tau[j] = known[j],
                    }
                }
                let input = Input::new(&q, &qd, &qdd, &tau);
                let mut dws = plan.new_derivative_workspace();
                if chosen {
                    dws.set_independent(Some(ind.to_vec()));
                }
                let (mut out, mut d) = (plan.new_output(), Derivatives::new(n));
                plan.derivatives_into(&mut dws, &input, &mut out, &mut d)
                    .unwrap();
                assert_eq!(d.independent, ind, "{name} {what}: independent coordinates");
                for c in (0..n).filter(|c| !ind.contains(c)) {
                    let zero = d.d_solved_d_q.column(c).amax() + d.d_solved_d_qd.column(c).amax();
                    assert_eq!(zero, 0.0, "{name} {what}: dependent column {c}");
                }
                let solve = |q: &[f64], qd: &[f64], qdd: &[f64], tau: &[f64]| {
                    solved(&plan, &plan.solve(&Input::new(q, qd, qdd, tau)).unwrap())
                };
                for (k, &c) in ind.iter().enumerate() {
                    let shifted = |v: &[f64], s: f64| {
                        let mut v = v.to_vec();
                        v[k] += s;
                        v
                    };
                    let (qp, qdp) = closed(&graph, ind, Err(&shifted(q_ind, H)), qd_ind);
                    let (qm, qdm) = closed(&graph, ind, Err(&shifted(q_ind, -H)), qd_ind);
                    worst[0] = worst[0].max(col_err(
                        &stacked(&d, 0),
                        c,
                        &solve(&qp, &qdp, &qdd, &tau),
                        &solve(&qm, &qdm, &qdd, &tau),
                    ));
                    let (_, vp) = closed(&graph, ind, Ok(&q), &shifted(qd_ind, H));
                    let (_, vm) = closed(&graph, ind, Ok(&q), &shifted(qd_ind, -H));
                    worst[1] = worst[1].max(col_err(
                        &stacked(&d, 1),
                        c,
                        &solve(&q, &vp, &qdd, &tau),
                        &solve(&q, &vm, &qdd, &tau),
                    ));
                }
                // Known columns: every given value is a free input (partial derivatives).
                for c in 0..n {
                    let (mut ap, mut am, mut tp, mut tm) =
                        (qdd.clone(), qdd.clone(), tau.clone(), tau.clone());
                    if joints[c].qdd_known() {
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
                "{name} {what} {}: q {:.1e} qd {:.1e} known {:.1e}",
                ordering.name(),
                worst[0],
                worst[1],
                worst[2]
            );
            assert!(
                worst.iter().all(|&e| e < TOL),
                "{name} {what} {}: {worst:?}",
                ordering.name()
            );
        }
        assert!(planned >= 4, "{name} {what}: {planned} orderings plan");
    }
}

/// The four-bar (planar, mobility 1): forward dynamics and the hybrid problem with the crank's
/// q̈ given; the crank (joint 0) is the independent coordinate.
#[test]
fn fourbar_along_the_crank_every_ordering() {
    let robot = Robot::from_file(reference_dir().join("models/fourbar.sdf")).unwrap();
    use TreeJoint::{Actuated, Free};
    let states = [
        (vec![0.3], vec![0.7], vec![0.4, 0.12, -0.2]),
        (vec![-0.5], vec![-1.2], vec![1.5, 0.45, -0.2]),
        (vec![1.0], vec![2.0], vec![-0.8, -0.24, -0.2]),
    ];
    let problems = [
        ("forward", vec![Free; 3]),
        ("hybrid", vec![Actuated, Free, Free]),
    ];
    check_loop_model("fourbar", &robot, &problems, (&[0], false), &states);
}

/// The five-bar (models/fivebar.sdf: planar, two cranks, mobility 2): joints jA and jB (0, 1)
/// are independent by the rule (the last joints become dependent first); forward dynamics and
/// the hybrid problem with the two cranks' q̈ given.
#[test]
fn fivebar_along_two_coordinates_every_ordering() {
    let robot = Robot::from_file(fgdyn_testdata::models_dir().join("fivebar.sdf")).unwrap();
    use TreeJoint::{Actuated, Free};
    let states = [
        (vec![0.05, 0.1], vec![0.5, -0.3], vec![0.3, -0.1, 0.2, 0.05]),
        (
            vec![-0.1, 0.04],
            vec![-0.8, 0.6],
            vec![-0.4, 0.2, 0.1, -0.3],
        ),
    ];
    let problems = [
        ("forward", vec![Free; 4]),
        ("hybrid", vec![Actuated, Free, Actuated, Free]),
    ];
    check_loop_model("fivebar", &robot, &problems, (&[0, 1], false), &states);
    // The two cranks jA, jE (0, 2) chosen as the independent coordinates.
    check_loop_model(
        "fivebar cranks",
        &robot,
        &problems,
        (&[0, 2], true),
        &states,
    );
}

/// A chosen set that does not leave the rest to close the loops is an error: on the four-bar
/// two coordinates (mobility 1), and on the five-bar jA with jB out of range.
#[test]
fn chosen_independent_coordinates_are_checked() {
    let robot = Robot::from_file(reference_dir().join("models/fourbar.sdf")).unwrap();
    let graph = DynamicsGraph::from_robot(&robot, LoopProblem::forward(&robot)).unwrap();
    let plan = graph
        .plan(&Ordering::Generic(crate::OrderingMethod::Colamd))
        .unwrap();
    let (q, qd) = closed(&graph, &[0], Err(&[0.3]), &[0.7]);
    let input = Input::new(&q, &qd, &[0.0; 3], &[0.1; 3]);
    let mut dws = plan.new_derivative_workspace();
    let (mut out, mut d) = (plan.new_output(), Derivatives::new(3));
    for (bad, why) in [
        (vec![0, 1], "not a set of independent coordinates"),
        (vec![7], "out of range"),
    ] {
        dws.set_independent(Some(bad));
        let e = plan
            .derivatives_into(&mut dws, &input, &mut out, &mut d)
            .unwrap_err();
        assert!(e.to_string().contains(why), "{e}");
    }
    // The rocker (joint 2) alone is a valid choice.
    dws.set_independent(Some(vec![2]));
    plan.derivatives_into(&mut dws, &input, &mut out, &mut d)
        .unwrap();
    assert_eq!(d.independent, [2]);
}
