//! Derivatives of the dynamics (`DynamicsPlan::derivatives_into`):
//! * against Pinocchio's analytical derivatives in tests/reference (`*_derivatives.json`:
//!   computeRNEADerivatives, computeABADerivatives), every ordering, every matrix to 1e-9 of its
//!   largest entry;
//! * hybrid dynamics (no reference exists) against central differences of our own solves and
//!   against the block formula from the inverse-dynamics Jacobians;
//! * no allocation per call.

use fgdyn_dynamics::{Derivatives, DynamicsGraph, DynamicsPlan, Input, Known, Ordering, TreeJoint};
use fgdyn_model::Robot;
use fgdyn_spatial::Vec3;
use fgdyn_testdata::{reference_dir, thread_allocations, CountingAllocator};
use nalgebra::DMatrix;
use serde_json::Value;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

use fgdyn_testdata::floats as vecf;

fn matf(v: &Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = v.as_array().unwrap().iter().map(vecf).collect();
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

/// Largest entry error relative to the largest entry of `expected`.
fn rel_err(got: &DMatrix<f64>, expected: &DMatrix<f64>) -> f64 {
    (got - expected).amax() / expected.amax().max(1e-300)
}

/// The reference `name` (tests/reference/`name`.json), its robot (with a free-flyer when
/// `floating`; joints in the reference's order) and its gravity.
fn load(name: &str, floating: bool) -> (Value, Robot, Vec3) {
    let dir = reference_dir();
    let text = std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap();
    let r: Value = serde_json::from_str(&text).unwrap();
    let mut robot = Robot::from_urdf_file(dir.join(r["urdf"].as_str().unwrap())).unwrap();
    if floating {
        robot = robot.with_floating_base();
    }
    let names: Vec<String> = (r["joint_names"].as_array().unwrap().iter())
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    let layout: Vec<String> = robot.joint_layout().into_iter().map(|s| s.name).collect();
    assert_eq!(layout, names);
    let g = vecf(&r["gravity"]);
    (r, robot, Vec3::new(g[0], g[1], g[2]))
}

/// Inverse and forward dynamics of the reference `name` under every ordering: the solved τ and
/// q̈ against Pinocchio's RNEA and ABA, the derivatives against computeRNEADerivatives /
/// computeABADerivatives, every matrix to 1e-9 of its largest entry.
fn check_reference(name: &str, floating: bool) {
    let (r, robot, gravity) = load(name, floating);
    let (joints, nv) = (robot.dof() + usize::from(floating), robot.nv());
    let zeros = vec![0.0; nv];
    let inverse = DynamicsGraph::new(&robot, &vec![Known::Qdd; joints]).unwrap();
    let forward = DynamicsGraph::new(&robot, &vec![Known::Tau; joints]).unwrap();
    for ordering in Ordering::all() {
        let (inv, fwd) = (
            inverse.plan(&ordering).unwrap(),
            forward.plan(&ordering).unwrap(),
        );
        let (mut wi, mut wf) = (
            inv.new_derivative_workspace(),
            fwd.new_derivative_workspace(),
        );
        let (mut out, mut d) = (inv.new_output(), Derivatives::new(nv));
        let mut worst = [0.0f64; 6];
        for case in r["cases"].as_array().unwrap() {
            let (q, v, a, tau) = (
                vecf(&case["q"]),
                vecf(&case["v"]),
                vecf(&case["a"]),
                vecf(&case["tau"]),
            );
            // Inverse dynamics (known q̈ = a) against RNEA's τ and ∂τ/∂(q, v, a), then forward
            // dynamics (known τ) against ABA's q̈ and ∂q̈/∂(q, v, τ).
            let problems = [
                (
                    &inv,
                    &mut wi,
                    &a,
                    &zeros,
                    "tau_rnea",
                    ["dtau_dq", "dtau_dv", "dtau_da"],
                ),
                (
                    &fwd,
                    &mut wf,
                    &zeros,
                    &tau,
                    "a_aba",
                    ["ddq_dq", "ddq_dv", "ddq_dtau"],
                ),
            ];
            for (p, (plan, ws, qdd, tau, solved_key, keys)) in problems.into_iter().enumerate() {
                let mut input = Input::new(&q, &v, qdd, tau);
                input.gravity = gravity;
                plan.derivatives_into(ws, &input, &mut out, &mut d).unwrap();
                let solved = if p == 0 { &out.tau } else { &out.qdd };
                let e = rel_err(
                    &DMatrix::from_row_slice(1, nv, solved),
                    &DMatrix::from_row_slice(1, nv, &vecf(&case[solved_key])),
                );
                assert!(
                    e <= 1e-9,
                    "{name} {} {solved_key}: {e:.2e}",
                    ordering.name()
                );
                let got = [&d.d_solved_d_q, &d.d_solved_d_qd, &d.d_solved_d_known];
                for (k, (got, key)) in got.into_iter().zip(keys).enumerate() {
                    let e = rel_err(got, &matf(&case[key]));
                    assert!(e <= 1e-9, "{name} {} {key}: {e:.2e}", ordering.name());
                    worst[3 * p + k] = worst[3 * p + k].max(e);
                }
            }
        }
        eprintln!(
            "{name} {:8} dtau/dq {:.1e} dtau/dv {:.1e} M {:.1e} | ddq/dq {:.1e} ddq/dv {:.1e} Minv {:.1e}",
            ordering.name(),
            worst[0],
            worst[1],
            worst[2],
            worst[3],
            worst[4],
            worst[5]
        );
    }
}

#[test]
fn ur5_against_pinocchio() {
    check_reference("ur5_derivatives", false);
}

#[test]
fn panda_against_pinocchio() {
    check_reference("panda_derivatives", false);
}

/// Hybrid derivatives from the inverse-dynamics Jacobians (D_q, D_v, M) by the block formula:
/// with K the joints of known q̈ and U those of known τ,
/// `dq̈_U = M_UU⁻¹ (dτ_U − D_q,U dq − D_v,U dq̇ − M_UK dq̈_K)`,
/// `dτ_K = D_q,K dq + D_v,K dq̇ + M_KK dq̈_K + M_KU dq̈_U`.
fn block_formula(known: &[Known], inv: &Derivatives) -> [DMatrix<f64>; 3] {
    let n = known.len();
    let kk: Vec<usize> = (0..n).filter(|&j| known[j] == Known::Qdd).collect();
    let uu: Vec<usize> = (0..n).filter(|&j| known[j] == Known::Tau).collect();
    let sub = |m: &DMatrix<f64>, r: &[usize], c: &[usize]| {
        DMatrix::from_fn(r.len(), c.len(), |i, j| m[(r[i], c[j])])
    };
    let (dq, dv, mm) = (&inv.d_solved_d_q, &inv.d_solved_d_qd, &inv.d_solved_d_known);
    let all: Vec<usize> = (0..n).collect();
    let muu_inv = sub(mm, &uu, &uu).try_inverse().unwrap();
    // Columns over (q, q̇, known) of q̈_U, then τ_K.
    let mut out = [
        DMatrix::zeros(n, n),
        DMatrix::zeros(n, n),
        DMatrix::zeros(n, n),
    ];
    // d(known) columns: τ_U (identity on U) or q̈_K.
    let mut e_tau_u = DMatrix::zeros(uu.len(), n);
    let mut e_qdd_k = DMatrix::zeros(kk.len(), n);
    for (a, &j) in uu.iter().enumerate() {
        e_tau_u[(a, j)] = 1.0;
    }
    for (a, &j) in kk.iter().enumerate() {
        e_qdd_k[(a, j)] = 1.0;
    }
    let cols = [
        (
            sub(dq, &uu, &all),
            sub(dq, &kk, &all),
            DMatrix::zeros(kk.len(), n),
            DMatrix::zeros(uu.len(), n),
        ),
        (
            sub(dv, &uu, &all),
            sub(dv, &kk, &all),
            DMatrix::zeros(kk.len(), n),
            DMatrix::zeros(uu.len(), n),
        ),
        (
            DMatrix::zeros(uu.len(), n),
            DMatrix::zeros(kk.len(), n),
            e_qdd_k,
            e_tau_u,
        ),
    ];
    for (w, (du, dk, dqdd_k, dtau_u)) in cols.into_iter().enumerate() {
        let dqdd_u = &muu_inv * (dtau_u - du - sub(mm, &uu, &kk) * &dqdd_k);
        let dtau_k = dk + sub(mm, &kk, &kk) * &dqdd_k + sub(mm, &kk, &uu) * &dqdd_u;
        for (a, &i) in uu.iter().enumerate() {
            out[w].set_row(i, &dqdd_u.row(a));
        }
        for (a, &i) in kk.iter().enumerate() {
            out[w].set_row(i, &dtau_k.row(a));
        }
    }
    out
}

/// A deterministic, non-special state `[q, q̇, q̈, τ]` of `robot`: entry i of the k-th vector
/// (k = 1..4) is `scales[k − 1] · wave((i · step + k) · freq)`, over the nv entries of q̇; a
/// floating base's q starts with the pose `base` (position, quaternion normalised here), then
/// the joints' entries.
fn wave_state(
    robot: &Robot,
    base: [f64; 7],
    (wave, step, freq): (fn(f64) -> f64, usize, f64),
    scales: [f64; 4],
) -> [Vec<f64>; 4] {
    let nv = robot.nv();
    let f = |k: usize| -> Vec<f64> {
        (0..nv)
            .map(|i| scales[k - 1] * wave((i * step + k) as f64 * freq))
            .collect()
    };
    let mut q = Vec::new();
    if robot.floating_base.is_some() {
        q.extend_from_slice(&base);
        let norm = q[3..7].iter().map(|x| x * x).sum::<f64>().sqrt();
        q[3..7].iter_mut().for_each(|x| *x /= norm);
    }
    q.extend(f(1).into_iter().take(robot.dof()));
    [q, f(2), f(3), f(4)]
}

fn check_hybrid(model: &str, known_qdd: &[usize]) {
    let robot = Robot::from_urdf_file(reference_dir().join("models").join(model)).unwrap();
    let n = robot.dof();
    let mut known = vec![Known::Tau; n];
    for &j in known_qdd {
        known[j] = Known::Qdd;
    }
    let hybrid = DynamicsGraph::new(&robot, &known).unwrap();
    let inverse = DynamicsGraph::new(&robot, &vec![Known::Qdd; n])
        .unwrap()
        .plan(&Ordering::Rnea)
        .unwrap();
    let state = wave_state(&robot, [0.0; 7], (f64::sin, 7, 0.37), [1.2, 0.9, 1.5, 3.0]);
    let [q, qd, qdd, tau] = &state;
    for ordering in Ordering::all() {
        let plan = hybrid.plan(&ordering).unwrap();
        let (out, d) = plan.derivatives(&Input::new(q, qd, qdd, tau)).unwrap();
        let fd = central(&robot, &plan, &known_per_dof(&robot, &known), &state);
        // The inverse Jacobians at the full state of the hybrid solve.
        let (_, di) = inverse
            .derivatives(&Input::new(q, qd, &out.qdd, &out.tau))
            .unwrap();
        let block = block_formula(&known, &di);
        for (w, got) in [&d.d_solved_d_q, &d.d_solved_d_qd, &d.d_solved_d_known]
            .into_iter()
            .enumerate()
        {
            let e_fd = rel_err(got, &fd[w]);
            let e_block = rel_err(got, &block[w]);
            assert!(
                e_fd <= 1e-5,
                "{model} {} matrix {w}: central differences {e_fd:.2e}",
                ordering.name()
            );
            assert!(
                e_block <= 1e-9,
                "{model} {} matrix {w}: block formula {e_block:.2e}",
                ordering.name()
            );
            eprintln!("{model} {:8} hybrid matrix {w}: central diff {e_fd:.1e}, block formula {e_block:.1e}", ordering.name());
        }
    }
}

#[test]
fn hybrid_ur5_against_central_differences_and_block_formula() {
    check_hybrid("ur5.urdf", &[0, 2, 3]);
}

#[test]
fn hybrid_panda_against_central_differences_and_block_formula() {
    check_hybrid("panda.urdf", &[1, 4, 5, 7]);
}

#[test]
fn hybrid_talos_against_central_differences_and_block_formula() {
    // A branching tree: the known-q̈ joints spread over both legs, the torso and both arms.
    check_hybrid("talos_reduced.urdf", &[0, 3, 7, 12, 13, 15, 18, 22, 27, 31]);
}

#[test]
fn forward_and_inverse_against_central_differences_on_talos() {
    let robot = Robot::from_urdf_file(reference_dir().join("models/talos_reduced.urdf")).unwrap();
    let n = robot.dof();
    let state = wave_state(&robot, [0.0; 7], (f64::cos, 5, 0.61), [1.0, 0.8, 1.1, 2.0]);
    let [q, qd, qdd, tau] = &state;
    for (known, ordering) in [
        (Known::Qdd, Ordering::Rnea),
        (Known::Tau, Ordering::Aba),
        (Known::Tau, Ordering::Crba),
    ] {
        let plan = DynamicsGraph::new(&robot, &vec![known; n])
            .unwrap()
            .plan(&ordering)
            .unwrap();
        let (_, d) = plan.derivatives(&Input::new(q, qd, qdd, tau)).unwrap();
        let fd = central(&robot, &plan, &vec![known; n], &state);
        for (w, got) in [&d.d_solved_d_q, &d.d_solved_d_qd, &d.d_solved_d_known]
            .into_iter()
            .enumerate()
        {
            let e = rel_err(got, &fd[w]);
            assert!(e <= 1e-5, "talos {} matrix {w}: {e:.2e}", ordering.name());
        }
    }
}

#[test]
fn derivatives_into_allocates_nothing() {
    let panda = Robot::from_urdf_file(reference_dir().join("models/panda.urdf")).unwrap();
    let solo = Robot::from_urdf_file(reference_dir().join("models/solo12.urdf"))
        .unwrap()
        .with_floating_base();
    // Panda (fixed base) and Solo-12 with a free-flyer, inverse and forward, a named ordering
    // (LU pivots) and a generic one (QR steps on a floating base).
    for (robot, ordering) in [
        (&panda, Ordering::Aba),
        (&solo, Ordering::Aba),
        (&solo, Ordering::Generic(fgdyn_elim::OrderingMethod::Colamd)),
    ] {
        let (n, nv) = (robot.dof(), robot.nv());
        let root = nv - n;
        let mut q: Vec<f64> = (0..robot.nq()).map(|i| 0.1 * i as f64).collect();
        if root > 0 {
            q[3..7].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
        }
        let v: Vec<f64> = (0..nv).map(|i| 0.1 * i as f64).collect();
        for known in [Known::Qdd, Known::Tau] {
            let plan = DynamicsGraph::new(robot, &vec![known; n + usize::from(root > 0)])
                .unwrap()
                .plan(&ordering)
                .unwrap();
            let mut dws = plan.new_derivative_workspace();
            let (mut out, mut d) = (plan.new_output(), Derivatives::new(nv));
            let input = Input::new(&q, &v, &v, &v);
            plan.derivatives_into(&mut dws, &input, &mut out, &mut d)
                .unwrap();
            let before = thread_allocations();
            for _ in 0..100 {
                plan.derivatives_into(&mut dws, &input, &mut out, &mut d)
                    .unwrap();
            }
            assert_eq!(
                thread_allocations(),
                before,
                "derivatives_into allocated ({} {})",
                robot.name,
                ordering.name()
            );
        }
    }
}

/// Closed loops between bodies (four-bar, five-bar; forward and hybrid, the five-bar also with
/// chosen independent coordinates) and rigid contacts (Solo-12 on four point feet, forward and
/// inverse dynamics with contacts): `derivatives_into` allocates nothing from the first call on
/// (the buffers are sized by `new_derivative_workspace`), under a named and a generic ordering.
#[test]
fn loop_and_contact_derivatives_allocate_nothing() {
    use fgdyn_dynamics::{LoopProblem, OrderingMethod};
    use TreeJoint::{Actuated, Free};
    let fourbar = Robot::from_file(reference_dir().join("models/fourbar.sdf")).unwrap();
    let fivebar = Robot::from_file(fgdyn_testdata::models_dir().join("fivebar.sdf")).unwrap();
    let solo = Robot::from_urdf_file(reference_dir().join("models/solo12.urdf"))
        .unwrap()
        .with_floating_base();
    let feet: Vec<_> = ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"]
        .iter()
        .map(|f| {
            (solo.contact(
                f,
                fgdyn_model::ContactKind::Point,
                fgdyn_model::ContactFrame::World,
            ))
            .unwrap()
        })
        .collect();
    let loop_graph = |robot: &Robot, joints: Vec<TreeJoint>| {
        let problem = LoopProblem {
            joints,
            ..LoopProblem::forward(robot)
        };
        DynamicsGraph::from_robot(robot, problem).unwrap()
    };
    // (name, graph, independent coordinates of the state, chosen ones, q of them, q̇ of them)
    let mut cases = vec![];
    for (name, robot, joints, ind, chosen) in [
        ("fourbar forward", &fourbar, vec![Free; 3], vec![0], None),
        (
            "fourbar hybrid",
            &fourbar,
            vec![Actuated, Free, Free],
            vec![0],
            None,
        ),
        ("fivebar forward", &fivebar, vec![Free; 4], vec![0, 1], None),
        (
            "fivebar hybrid",
            &fivebar,
            vec![Actuated, Free, Actuated, Free],
            vec![0, 1],
            None,
        ),
        (
            "fivebar cranks",
            &fivebar,
            vec![Free; 4],
            vec![0, 2],
            Some(vec![0, 2]),
        ),
    ] {
        let graph = loop_graph(robot, joints);
        let n = robot.dof();
        let (mut qv, mut qdv) = (vec![None; n], vec![None; n]);
        for (k, &j) in ind.iter().enumerate() {
            qv[j] = Some(0.05 + 0.03 * k as f64);
            qdv[j] = Some(0.4 - 0.7 * k as f64);
        }
        let (q, qd) = graph.assemble(&qv, &qdv).unwrap();
        cases.push((name, graph, chosen, q, qd, vec![0.2; n], vec![0.2; n]));
    }
    // The optimality-system path (min_norm.rs): the four-bar's inverse dynamics with all three
    // joints actuated (redundant, 2 surplus given q̈) or only the crank (jB, jD passive and
    // surplus), and the crank's q̈ with the loop joint's
    // θ̈ given (surplus), at accelerations consistent with the closure (a hybrid solve's).
    let hybrid = loop_graph(&fourbar, vec![Actuated, Free, Free]);
    let (q4, qd4) = hybrid
        .assemble(&[Some(0.3), None, None], &[Some(0.7), None, None])
        .unwrap();
    let h4 = (hybrid.plan(&Ordering::Aba).unwrap())
        .solve(&Input::new(&q4, &qd4, &[0.4, 0.0, 0.0], &[0.0; 3]))
        .unwrap();
    let mut qdd4 = h4.qdd.clone();
    qdd4.extend(h4.loop_qdd.iter());
    for (name, joints, lj) in [
        ("fourbar redundant inverse", vec![Actuated; 3], Free),
        (
            "fourbar inverse, jB and jD passive",
            vec![Actuated, TreeJoint::Passive, TreeJoint::Passive],
            Free,
        ),
        (
            "fourbar loop θ̈ given",
            vec![Actuated, Free, Free],
            TreeJoint::Passive,
        ),
    ] {
        let problem = LoopProblem {
            joints,
            ..LoopProblem::forward(&fourbar)
        }
        .with_loops(vec![lj]);
        let graph = DynamicsGraph::from_robot(&fourbar, problem).unwrap();
        let (q, qd, qdd) = (q4.clone(), qd4.clone(), qdd4.clone());
        cases.push((name, graph, None, q, qd, qdd, vec![0.2, 0.2, 0.2, 0.0]));
    }
    let mut q = vec![0.1; solo.nq()];
    q[3..7].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
    let n = solo.dof();
    let (nv, qd) = (solo.nv(), vec![0.2; solo.nv()]);
    let forward = DynamicsGraph::with_contacts(&solo, &feet, LoopProblem::forward(&solo)).unwrap();
    let tau = vec![0.3; nv];
    // The q̈ of inverse dynamics with contacts must hold them: the forward solve's.
    let qdd = (forward.plan(&Ordering::Aba).unwrap())
        .solve(&Input::new(&q, &qd, &tau, &tau))
        .unwrap()
        .qdd;
    let inverse = DynamicsGraph::with_contacts(
        &solo,
        &feet,
        LoopProblem::inverse(&vec![true; n]).with_root(TreeJoint::Passive),
    )
    .unwrap();
    cases.push((
        "solo12 contacts forward",
        forward,
        None,
        q.clone(),
        qd.clone(),
        tau.clone(),
        tau,
    ));
    cases.push((
        "solo12 contacts inverse",
        inverse,
        None,
        q,
        qd,
        qdd,
        vec![0.0; nv],
    ));
    for (name, graph, chosen, q, qd, qdd, tau) in &cases {
        for ordering in [Ordering::Aba, Ordering::Generic(OrderingMethod::Colamd)] {
            let plan = graph.plan(&ordering).unwrap();
            let mut dws = plan.new_derivative_workspace();
            dws.set_independent(chosen.clone());
            let (mut out, mut d) = (plan.new_output(), plan.new_derivatives());
            let input = Input::new(q, qd, qdd, tau);
            let before = thread_allocations();
            for _ in 0..50 {
                plan.derivatives_into(&mut dws, &input, &mut out, &mut d)
                    .unwrap();
            }
            assert_eq!(
                thread_allocations(),
                before,
                "{name} {}: derivatives_into allocated",
                ordering.name()
            );
            assert!(
                d.d_solved_d_known.amax() > 0.0,
                "{name}: derivatives written"
            );
        }
    }
}

/// Per entry of q̇ (the root joint's 6 first) what is known, from the per-joint `known`.
fn known_per_dof(robot: &Robot, known: &[Known]) -> Vec<Known> {
    let root = usize::from(robot.floating_base.is_some());
    let mut out = vec![known[0]; 6 * root];
    out.extend_from_slice(&known[root..]);
    out
}

/// The floating base (Solo-12 with a free-flyer) against Pinocchio's computeRNEADerivatives /
/// computeABADerivatives (tests/reference/solo12_ff_derivatives.json): 18 × 18 matrices, the
/// root's q columns in the tangent space (`q ⊕ dq`, the base moved by `[dv; dω]` in its own
/// frame), every ordering the graph offers (the named ones with LU pivots, the generic ones
/// with QR steps, replayed by `solve_rhs_into`), every matrix to 1e-9 of its largest entry.
#[test]
fn solo12_free_flyer_against_pinocchio() {
    check_reference("solo12_ff_derivatives", true);
}

/// The solved values (rows in `info` order, a floating base's 6 first) of one solve; `known`
/// per entry of q̇ ([`known_per_dof`]).
fn solved(plan: &DynamicsPlan, known: &[Known], s: &[Vec<f64>; 4]) -> Vec<f64> {
    let out = plan.solve(&Input::new(&s[0], &s[1], &s[2], &s[3])).unwrap();
    (0..known.len())
        .map(|i| match known[i] {
            Known::Qdd => out.tau[i],
            Known::Tau => out.qdd[i],
        })
        .collect()
}

/// Central differences of our own solves: ∂solved/∂(q, q̇, known), step 1e-5: the q columns
/// along `q ⊕ h e_j` (`Robot::integrate`, Pinocchio's convention; `q + h e_j` on a fixed base),
/// the q̇ and known columns entry by entry. Truncation ~1e-10; the rounding of a solve, ~1e-12
/// relative under orderings with QR steps, divided by the step dominates: hence the 1e-5
/// tolerance of the comparisons.
fn central(
    robot: &Robot,
    plan: &DynamicsPlan,
    known: &[Known],
    s: &[Vec<f64>; 4],
) -> [DMatrix<f64>; 3] {
    let nv = robot.nv();
    let h = 1e-5;
    let mut m = [
        DMatrix::zeros(nv, nv),
        DMatrix::zeros(nv, nv),
        DMatrix::zeros(nv, nv),
    ];
    for j in 0..nv {
        for (which, mat) in m.iter_mut().enumerate() {
            let at = |step: f64| {
                let mut t = s.clone();
                match which {
                    0 => {
                        let mut dq = vec![0.0; nv];
                        dq[j] = step;
                        t[0] = robot.integrate(&s[0], &dq).unwrap();
                    }
                    1 => t[1][j] += step,
                    _ if known[j] == Known::Qdd => t[2][j] += step,
                    _ => t[3][j] += step,
                }
                solved(plan, known, &t)
            };
            let (plus, minus) = (at(h), at(-h));
            for i in 0..nv {
                mat[(i, j)] = (plus[i] - minus[i]) / (2.0 * h);
            }
        }
    }
    m
}

/// Hybrid dynamics of a floating base (no reference exists), under every ordering, against
/// (a) central differences of our own solves along `q ⊕ dq` (1e-5 of the largest entry: the
/// rounding of a solve divided by the step) and (b) the block formula from the inverse-dynamics
/// Jacobians at the solved state (1e-9; those are checked against Pinocchio above). Two
/// splits: the root τ-given (free base) with some joints q̈-given, and the root q̈-given with
/// the rest τ-given but two joints.
#[test]
fn hybrid_free_flyer_against_central_differences_and_block_formula() {
    let robot = Robot::from_urdf_file(reference_dir().join("models/solo12.urdf"))
        .unwrap()
        .with_floating_base();
    let (n, nv) = (robot.dof(), robot.nv());
    // A base pose off every axis.
    let base = [0.3, -0.2, 0.5, 0.2, -0.4, 0.1, 0.85];
    let state = wave_state(&robot, base, (f64::sin, 7, 0.37), [1.2, 0.9, 1.5, 3.0]);
    let inverse = DynamicsGraph::new(&robot, &vec![Known::Qdd; n + 1])
        .unwrap()
        .plan(&Ordering::Rnea)
        .unwrap();
    let mut splits = Vec::new();
    let mut free = vec![Known::Tau; n + 1];
    for j in [1, 4, 5, 9, 12] {
        free[j] = Known::Qdd;
    }
    splits.push(free);
    let mut root_accel = vec![Known::Tau; n + 1];
    root_accel[0] = Known::Qdd;
    root_accel[3] = Known::Qdd;
    root_accel[8] = Known::Qdd;
    splits.push(root_accel);
    for known in &splits {
        let graph = DynamicsGraph::new(&robot, known).unwrap();
        let per_dof = known_per_dof(&robot, known);
        for ordering in Ordering::all() {
            let plan = graph.plan(&ordering).unwrap();
            let s = &state;
            let (out, d) = plan
                .derivatives(&Input::new(&s[0], &s[1], &s[2], &s[3]))
                .unwrap();
            let fd = central(&robot, &plan, &per_dof, s);
            let zeros = vec![0.0; nv];
            let (_, di) = inverse
                .derivatives(&Input::new(&s[0], &s[1], &out.qdd, &zeros))
                .unwrap();
            let block = block_formula(&per_dof, &di);
            for (w, got) in [&d.d_solved_d_q, &d.d_solved_d_qd, &d.d_solved_d_known]
                .into_iter()
                .enumerate()
            {
                let (e_fd, e_block) = (rel_err(got, &fd[w]), rel_err(got, &block[w]));
                let o = ordering.name();
                assert!(
                    e_fd <= 1e-5,
                    "solo12_ff {o} {known:?} matrix {w}: central differences {e_fd:.2e}"
                );
                assert!(
                    e_block <= 1e-9,
                    "solo12_ff {o} {known:?} matrix {w}: block formula {e_block:.2e}"
                );
                eprintln!("solo12_ff {o:8} root {:?} matrix {w}: central diff {e_fd:.1e}, block formula {e_block:.1e}", known[0]);
            }
        }
    }
}

/// G1 (29 joints, a free-flyer; no derivative reference exists): inverse and forward dynamics
/// against central differences of our own solves along `q ⊕ dq`, under a named ordering (LU)
/// and a generic one (QR steps), 1e-5 of the largest entry (the rounding of a solve over the
/// step 1e-5).
#[test]
fn g1_free_flyer_against_central_differences() {
    let robot = Robot::from_urdf_file(reference_dir().join("models/g1_29dof.urdf"))
        .unwrap()
        .with_floating_base();
    let (n, nv) = (robot.dof(), robot.nv());
    let base = [-0.1, 0.4, 0.8, -0.3, 0.1, 0.5, 0.8];
    let state = wave_state(&robot, base, (f64::cos, 5, 0.61), [0.5, 0.8, 1.1, 2.0]);
    for (known, ordering) in [
        (Known::Qdd, Ordering::Rnea),
        (Known::Tau, Ordering::Aba),
        (
            Known::Tau,
            Ordering::Generic(fgdyn_elim::OrderingMethod::NestedDissection),
        ),
    ] {
        let known = vec![known; n + 1];
        let plan = DynamicsGraph::new(&robot, &known)
            .unwrap()
            .plan(&ordering)
            .unwrap();
        let s = &state;
        let (_, d) = plan
            .derivatives(&Input::new(&s[0], &s[1], &s[2], &s[3]))
            .unwrap();
        let fd = central(&robot, &plan, &known_per_dof(&robot, &known), s);
        for (w, got) in [&d.d_solved_d_q, &d.d_solved_d_qd, &d.d_solved_d_known]
            .into_iter()
            .enumerate()
        {
            assert_eq!(got.shape(), (nv, nv));
            let e = rel_err(got, &fd[w]);
            assert!(e <= 1e-5, "g1 {} matrix {w}: {e:.2e}", ordering.name());
            eprintln!(
                "g1 {:8} {:?} matrix {w}: central diff {e:.1e}",
                ordering.name(),
                known[0]
            );
        }
    }
}

/// What the derivatives do not cover is a clear error, not wrong numbers: a loop problem with
/// neither q̈ nor τ given at a tree joint, or both without more given accelerations than the
/// mobility. Passive joints with surplus accelerations, contacts,
/// loops, redundant actuation and surplus given accelerations are covered
/// (`graph::derivatives::closure_tests` and `min_norm_tests` in the library's unit tests).
#[test]
fn unsupported_loop_problems_are_refused() {
    let fourbar = Robot::from_file(reference_dir().join("models/fourbar.sdf")).unwrap();
    let n = fourbar.dof();
    let z = vec![0.0; n];
    use TreeJoint::{Actuated, Driving, Free, Passive};
    let problem = |joints: Vec<TreeJoint>, loops| fgdyn_dynamics::LoopProblem {
        joints,
        loops,
        root: Free,
    };
    for (problem, why) in [
        (
            // Neither q̈ nor τ at jB (redundant: jA, jB drive).
            problem(vec![Actuated, Driving, Free], vec![Free]),
            "one of q̈, τ given per tree joint",
        ),
        (
            // Both at jA without surplus accelerations (the loop joint drives).
            problem(vec![Passive, Free, Free], vec![Driving]),
            "one of q̈, τ given per tree joint",
        ),
    ] {
        let plan = DynamicsGraph::from_robot(&fourbar, problem)
            .unwrap()
            .plan(&Ordering::Generic(fgdyn_dynamics::OrderingMethod::Colamd))
            .unwrap();
        let e = plan.derivatives(&Input::new(&z, &z, &z, &z)).unwrap_err();
        assert!(e.to_string().contains(why), "{e}");
    }
}

/// The replay reads every block as zero outside its columns and does not clear what it does
/// not need (`fgdyn_elim`'s multi-rhs invariant): whatever one call leaves in the workspace —
/// another state's values, or a call that fails (a q̇ of 1e200 squares past the largest double)
/// — must not change the next call. On Talos, inverse and forward, every ordering: after a call
/// at another state and a failing call, the Jacobians equal those of a fresh workspace, bit for
/// bit.
#[test]
fn earlier_calls_leave_nothing_behind() {
    let robot = Robot::from_urdf_file(reference_dir().join("models/talos_reduced.urdf")).unwrap();
    let n = robot.dof();
    let [q, qd, qdd, tau] = wave_state(&robot, [0.0; 7], (f64::sin, 3, 0.37), [1.0, 0.9, 1.3, 2.5]);
    let [q2, qd2, qdd2, tau2] =
        wave_state(&robot, [0.0; 7], (f64::cos, 7, 0.53), [0.7, 1.8, 0.6, 4.0]);
    let huge: Vec<f64> = qd.iter().map(|v| v * 1e200).collect();
    for known in [Known::Qdd, Known::Tau] {
        for ordering in Ordering::all() {
            let plan = DynamicsGraph::new(&robot, &vec![known; n])
                .unwrap()
                .plan(&ordering)
                .unwrap();
            let (mut out, mut d) = (plan.new_output(), Derivatives::new(n));
            let mut used = plan.new_derivative_workspace();
            let other = Input::new(&q2, &qd2, &qdd2, &tau2);
            plan.derivatives_into(&mut used, &other, &mut out, &mut d)
                .unwrap();
            let bad = Input::new(&q, &huge, &qdd, &tau);
            assert!(plan
                .derivatives_into(&mut used, &bad, &mut out, &mut d)
                .is_err());
            let good = Input::new(&q, &qd, &qdd, &tau);
            plan.derivatives_into(&mut used, &good, &mut out, &mut d)
                .unwrap();
            let mut fresh = plan.new_derivative_workspace();
            let mut d_fresh = Derivatives::new(n);
            plan.derivatives_into(&mut fresh, &good, &mut out, &mut d_fresh)
                .unwrap();
            assert_eq!(d, d_fresh, "{known:?} under {}", ordering.name());
        }
    }
}
