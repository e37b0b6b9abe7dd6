//! The planar and the spatial formulation of planar loops agree.
//!
//! On a planar loop the spatial closure (all 6 rows) is rank deficient: 3 of its rows hold
//! identically and the 3 matching components of the loop wrench are not determined. So the
//! spatial formulation cannot be eliminated (an error, tested in graph/loops.rs) — but it still has
//! a solution set, and everything the dynamics determines must be the same in both
//! formulations. Here the spatial system is written out densely ([`Graph::dense`], the very
//! values the solver would eliminate) and analysed by SVD (nalgebra), independently of our
//! elimination code:
//! 1. its rank deficiency is exactly 3 per planar loop;
//! 2. the planar solution (eliminated with colamd, md, nd, natural) satisfies every spatial
//!    row — it is one of the spatial solutions;
//! 3. every null vector of the spatial matrix is zero on all q̈, θ̈, τ and V̇ and on the
//!    in-plane components of the loop wrench, so these are unique in the spatial
//!    formulation, and its minimum-norm solution equals the planar one on them.
use fgdyn_dynamics::{DynamicsGraph, Input, LoopProblem, LoopSpec, OrderingMethod, PlaneMode};
use fgdyn_elim::Graph;
use fgdyn_model::Robot;
use fgdyn_spatial::Vec3;
use fgdyn_testdata::reference_dir;
use nalgebra::{DMatrix, DVector};

const METHODS: [OrderingMethod; 4] = [
    OrderingMethod::Colamd,
    OrderingMethod::MinDegree,
    OrderingMethod::NestedDissection,
    OrderingMethod::Natural,
];

/// Flat-solution columns that the dynamics must determine: every variable but the tree and
/// loop wrenches (`F[i]`, `Floop[k]`).
fn determined_columns(g: &Graph) -> Vec<usize> {
    (0..g.num_variables())
        .map(fgdyn_elim::VarId)
        .filter(|&v| !g.var_name(v).starts_with('F'))
        .flat_map(|v| {
            let o = g.var_offset(v);
            o..o + g.var_dim(v)
        })
        .collect()
}

/// Checks one model, problem and state; returns the largest difference planar − spatial.
fn check(robot: &Robot, problem: LoopProblem, input: &Input) -> f64 {
    let loops: Vec<LoopSpec> = robot
        .loop_joints
        .iter()
        .map(LoopSpec::from_loop_joint)
        .collect();
    let planar = DynamicsGraph::with_loops(robot, &loops, problem.clone()).unwrap();
    let spatial_loops: Vec<LoopSpec> = loops
        .iter()
        .map(|l| l.clone().with_plane(PlaneMode::Spatial))
        .collect();
    let spatial = DynamicsGraph::with_loops(robot, &spatial_loops, problem).unwrap();
    assert!(
        !planar.is_min_norm(),
        "no soft rows: a square planar system"
    );
    // Same variables in the same order: only the closure rows and the planar factor differ.
    let (pg, sg) = (planar.graph(), spatial.graph());
    assert_eq!(pg.solution_len(), sg.solution_len());
    for v in 0..pg.num_variables() {
        let v = fgdyn_elim::VarId(v);
        assert_eq!(pg.var_name(v), sg.var_name(v));
    }
    let (values, kin) = spatial.values(input).unwrap();
    let sys = sg.dense(&values).unwrap();
    // Hard rows only: Grübler's count is blind to the redundant rows, so the spatial graph of
    // an exactly actuated inverse problem may carry the soft τ rows of redundant actuation;
    // they cannot move what the hard rows determine (checked below: τ is determined).
    let rows = sys.hard_rows;
    let a = DMatrix::from_row_slice(rows, sys.cols, &sys.a[..rows * sys.cols]);
    let b = DVector::from_column_slice(&sys.b[..rows]);
    // Null space and pseudo-inverse from the symmetric eigenproblem of AᵀA (nalgebra's SVD
    // loses accuracy on these rank-deficient matrices; AᵀA squares the condition number,
    // ~1e5 here, which leaves ~1e-11).
    let ata = a.transpose() * &a;
    let eig = ata.symmetric_eigen();
    let lmax = eig.eigenvalues.amax();
    let tol = 1e-12 * lmax;
    let null: Vec<usize> = (0..sys.cols)
        .filter(|&k| eig.eigenvalues[k].abs() <= tol)
        .collect();
    // 1. rank deficiency (columns the hard rows leave free): 3 per planar loop.
    assert_eq!(
        null.len(),
        3 * robot.loop_joints.len(),
        "rank deficiency of a {}x{} system",
        rows,
        sys.cols
    );
    let det = determined_columns(sg);
    // In-plane rows of the loop wrench (in the loop frame C): moment about n, forces ⊥ n.
    let mut in_plane = Vec::new();
    for k in 0..robot.loop_joints.len() {
        let n_w = planar.loop_plane(k).expect("a planar loop");
        let n_c = kin.world_T_loop[k].rot.transpose() * n_w;
        let e1 = n_c.cross(&if n_c.x.abs() < 0.9 {
            Vec3::x()
        } else {
            Vec3::y()
        });
        let e1 = e1.normalize();
        let e2 = n_c.cross(&e1);
        let o = sg.var_offset(spatial.loop_vars(k).0);
        let z = Vec3::zeros();
        for (ang, lin) in [(n_c, z), (z, e1), (z, e2)] {
            let mut r = DVector::zeros(sys.cols);
            for c in 0..3 {
                r[o + c] = ang[c];
                r[o + 3 + c] = lin[c];
            }
            in_plane.push(r);
        }
    }
    // 3. null vectors vanish on the determined quantities.
    let mut null_worst = 0.0f64;
    for &k in &null {
        let nv = eig.eigenvectors.column(k);
        for &c in &det {
            null_worst = null_worst.max(nv[c].abs());
        }
        for r in &in_plane {
            null_worst = null_worst.max(r.dot(&nv).abs());
        }
    }
    assert!(
        null_worst < 1e-9,
        "null space touches determined values: {null_worst:.2e}"
    );
    // The minimum-norm spatial solution: Σ over the non-null eigenvectors v of v vᵀAᵀr / λ,
    // with two steps of iterative refinement (r = b, then the residuals).
    let pinv = |r: &DVector<f64>| {
        let atr = a.transpose() * r;
        let mut x = DVector::zeros(sys.cols);
        for k in (0..sys.cols).filter(|k| !null.contains(k)) {
            let v = eig.eigenvectors.column(k);
            x += v * (v.dot(&atr) / eig.eigenvalues[k]);
        }
        x
    };
    let mut x_s = pinv(&b);
    for _ in 0..2 {
        let r = &b - &a * &x_s;
        x_s += pinv(&r);
    }
    let scale = b.amax().max(1.0);
    let res_s = &a * &x_s - &b;
    assert!(
        res_s.amax() < 1e-9 * scale,
        "consistent spatial system: residual {:.2e} at row {}",
        res_s.amax(),
        res_s.iamax()
    );
    let mut worst = 0.0f64;
    for m in METHODS {
        let plan = planar.plan(&m).unwrap();
        let mut ws = plan.new_workspace();
        let mut out = plan.new_output();
        plan.solve_into(&mut ws, input, &mut out).unwrap();
        let x_p = DVector::from_column_slice(ws.solution());
        // 2. the planar solution solves the spatial system.
        let res = (&a * &x_p - &b).amax();
        assert!(
            res < 1e-9 * scale,
            "{}: spatial residual {res:.2e}",
            m.name()
        );
        for &c in &det {
            worst = worst.max((x_p[c] - x_s[c]).abs());
        }
        for r in &in_plane {
            worst = worst.max((r.dot(&x_p) - r.dot(&x_s)).abs());
        }
    }
    worst
}

fn gtd(name: &str) -> Robot {
    Robot::from_file(reference_dir().join("models/gtdynamics").join(name)).unwrap()
}

#[test]
fn planar_and_spatial_formulations_agree() {
    let mut worst = 0.0f64;
    // Pinocchio's four-bar (consistent states from its reference cases).
    let text = std::fs::read_to_string(reference_dir().join("fourbar.json")).unwrap();
    let r: serde_json::Value = serde_json::from_str(&text).unwrap();
    let fourbar = Robot::from_file(reference_dir().join("models/fourbar.sdf")).unwrap();
    let vec = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let inverse = LoopProblem::inverse_named(&fourbar, &["jA"]).unwrap();
    for case in r["cases"].as_array().unwrap().iter().take(4) {
        let (q, v, tau, a) = (
            vec(&case["q"]),
            vec(&case["v"]),
            vec(&case["forward"]["tau"]),
            vec(&case["inverse"]["a"]),
        );
        let fwd = LoopProblem::forward(&fourbar);
        worst = worst.max(check(&fourbar, fwd, &Input::new(&q, &v, &[0.0; 3], &tau)));
        let z = [0.0; 3];
        worst = worst.max(check(
            &fourbar,
            inverse.clone(),
            &Input::new(&q, &v, &a, &z),
        ));
    }
    // GTDynamics' four-bar and jumping robot, assembled at q = 0, with torques and, for
    // the inverse problems, accelerations (any q̈ of the given joints: the others follow).
    let four = gtd("four_bar_linkage_pure.sdf");
    let z3 = [0.0; 3];
    worst = worst.max(check(
        &four,
        LoopProblem::forward(&four),
        &Input::new(&z3, &z3, &z3, &[1.5, -0.5, 0.25]),
    ));
    let jump = gtd("jumping_robot.sdf");
    let z5 = [0.0; 5];
    worst = worst.max(check(
        &jump,
        LoopProblem::forward(&jump),
        &Input::new(&z5, &z5, &z5, &[3.0, -2.0, 1.5, 0.5, -1.0]),
    ));
    // Exactly actuated inverse dynamics, with accelerations consistent with the closure
    // (forward dynamics of torques that vanish at the passive joints).
    let tau_e = [3.0, -2.0, 0.0, 0.5, 0.0];
    let f = DynamicsGraph::from_robot(&jump, LoopProblem::forward(&jump)).unwrap();
    let a_e = (f.plan(&OrderingMethod::Colamd).unwrap())
        .solve(&Input::new(&z5, &z5, &z5, &tau_e))
        .unwrap()
        .qdd;
    let exact = LoopProblem::inverse(&[true, true, false, true, false]);
    worst = worst.max(check(&jump, exact, &Input::new(&z5, &z5, &a_e, &z5)));
    eprintln!("planar vs spatial formulation: max difference {worst:.2e}");
    assert!(worst < 1e-9, "{worst}");
}
