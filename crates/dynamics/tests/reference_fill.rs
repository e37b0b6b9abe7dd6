//! The readable reference fill: eqs. (4)–(7) of Xie & Dellaert written as the paper writes them,
//! with whole 6×6 matrices (`Ad(T)`, `ad(V)`, `G`) from `fgdyn_spatial`, assembled into a dense
//! `A x = b`, and the fast fill (`DynamicsPlan::solve_into`'s values, which never form a 6×6
//! adjoint) tested against it factor by factor on every reference robot, inverse, forward and
//! hybrid. Per factor the two may differ by an overall sign (a factor's equation times −1 is
//! the same equation); everything else must agree to rounding.
//!
//! * (4) twist: `V_i = Ad(T_{i,p}) V_p + A_i q̇_i` (known q, q̇: computed, not a factor);
//! * (5) accel: `V̇_i − Ad(T_{i,p}) V̇_p − A_i q̈_i = ad(V_i) A_i q̇_i`;
//! * (6) wrench: `Σ_c Ad(T_{c,i})ᵀ F_c − F_i + G_i V̇_i = ad(V_i)ᵀ G_i V_i + G_i [0; g_i]`
//!   (`g_i` gravity in body `i`'s frame);
//! * (7) torque: `A_iᵀ F_i − τ_i = 0`.
//!
//! A known q̈ or τ moves its term to `b`.

use fgdyn_dynamics::{DynamicsGraph, FactorRole, Input, Known, Ordering, VarKind};
use fgdyn_elim::{FactorId, VarId};
use fgdyn_model::Robot;
use fgdyn_spatial::{ad, Mat6, Twist, Vec3};
use fgdyn_testdata::{Reference, ROBOTS};
use nalgebra::{DMatrix, DVector, Matrix3};

/// The paper's system for one state: `A` and `b` with the graph's rows (factor order) and
/// columns (its variables' offsets).
fn paper_system(
    g: &DynamicsGraph,
    known: &[Known],
    (q, qd, qdd, tau): (&[f64], &[f64], &[f64], &[f64]),
    gravity: Vec3,
) -> (DMatrix<f64>, DVector<f64>) {
    let robot: &Robot = g.robot();
    let n = robot.dof();
    let graph = g.graph();
    // Column of each (kind, index) variable; `None` for a known quantity.
    let col = |kind: VarKind, i: usize| {
        (0..graph.num_variables())
            .map(VarId)
            .find(|&v| g.var_info(v) == (kind, i))
            .map(|v| graph.var_offset(v))
    };
    // Eq. (4) and the frames: Ad(T_{i,p}), V_i, g_i.
    let mut x: Vec<Mat6> = Vec::with_capacity(n);
    let mut twist: Vec<Twist> = Vec::with_capacity(n);
    let mut world_r: Vec<Matrix3<f64>> = Vec::with_capacity(n);
    for (i, joint) in robot.joints.iter().enumerate() {
        let parent_t_body = robot.joint_transform(i, q[i]);
        let xi = parent_t_body.inverse().adjoint();
        let (v_p, r_p) = match joint.parent {
            None => (Twist::zeros(), Matrix3::identity()),
            Some(p) => (twist[p], world_r[p]),
        };
        twist.push(xi * v_p + joint.screw_axis * qd[i]);
        world_r.push(r_p * parent_t_body.rot);
        x.push(xi);
    }
    let rows: usize = (0..graph.num_factors())
        .map(|f| graph.factor_rows(FactorId(f)))
        .sum();
    let mut a = DMatrix::zeros(rows, graph.solution_len());
    let mut b = DVector::zeros(rows);
    let mut r0 = 0;
    for f in 0..graph.num_factors() {
        let f = FactorId(f);
        let nr = graph.factor_rows(f);
        let mut put =
            |c: Option<usize>, m: &DMatrix<f64>, b: &mut DVector<f64>, rhs: &DVector<f64>| {
                match c {
                    Some(c) => a.view_mut((r0, c), (m.nrows(), m.ncols())).copy_from(m),
                    // Known: its term −m x moves to the right-hand side as m x... given by `rhs`.
                    None => *b += rhs,
                }
            };
        let mut rhs = DVector::zeros(nr);
        match g.factor_role(f) {
            FactorRole::Accel(i) => {
                let s = robot.joints[i].screw_axis;
                put(
                    col(VarKind::TwistAccel, i),
                    &DMatrix::identity(6, 6),
                    &mut rhs,
                    &DVector::zeros(6),
                );
                if let Some(p) = robot.joints[i].parent {
                    let m = DMatrix::from_iterator(6, 6, (-x[i]).iter().copied());
                    put(
                        col(VarKind::TwistAccel, p),
                        &m,
                        &mut rhs,
                        &DVector::zeros(6),
                    );
                }
                let known_qdd = DVector::from_iterator(6, (s * qdd[i]).iter().copied());
                let m = DMatrix::from_iterator(6, 1, (-s).iter().copied());
                match known[i] {
                    Known::Qdd => rhs += known_qdd,
                    Known::Tau => put(col(VarKind::Qdd, i), &m, &mut rhs, &DVector::zeros(6)),
                }
                rhs += DVector::from_iterator(6, (ad(&twist[i]) * s * qd[i]).iter().copied());
            }
            FactorRole::Wrench(i) => {
                let gi = robot.bodies[i].inertia.matrix();
                put(
                    col(VarKind::Wrench, i),
                    &(-DMatrix::identity(6, 6)),
                    &mut rhs,
                    &DVector::zeros(6),
                );
                put(
                    col(VarKind::TwistAccel, i),
                    &DMatrix::from_iterator(6, 6, gi.iter().copied()),
                    &mut rhs,
                    &DVector::zeros(6),
                );
                for (c, joint) in robot.joints.iter().enumerate() {
                    if joint.parent == Some(i) {
                        let m = DMatrix::from_iterator(6, 6, x[c].transpose().iter().copied());
                        put(col(VarKind::Wrench, c), &m, &mut rhs, &DVector::zeros(6));
                    }
                }
                let g_i = world_r[i].transpose() * gravity;
                let gamma = Twist::new(0.0, 0.0, 0.0, g_i.x, g_i.y, g_i.z);
                let bias = ad(&twist[i]).transpose() * gi * twist[i] + gi * gamma;
                rhs += DVector::from_iterator(6, bias.iter().copied());
            }
            FactorRole::Torque(i) => {
                let s = robot.joints[i].screw_axis;
                put(
                    col(VarKind::Wrench, i),
                    &DMatrix::from_iterator(1, 6, s.iter().copied()),
                    &mut rhs,
                    &DVector::zeros(1),
                );
                match known[i] {
                    Known::Tau => rhs[0] += tau[i],
                    Known::Qdd => put(
                        col(VarKind::Tau, i),
                        &DMatrix::from_element(1, 1, -1.0),
                        &mut rhs,
                        &DVector::zeros(1),
                    ),
                }
            }
            other => panic!("a tree has no {other:?} factor"),
        }
        b.rows_mut(r0, nr).copy_from(&rhs);
        r0 += nr;
    }
    (a, b)
}

#[test]
fn the_fast_fill_is_the_papers_equations() {
    let mut checked = 0;
    for name in ROBOTS {
        let r = Reference::load(name);
        let robot = Robot::from_urdf_file(r.urdf_path()).unwrap();
        let n = robot.dof();
        let gravity = Vec3::from(r.gravity);
        let hybrid: Vec<Known> = (0..n)
            .map(|j| if j % 2 == 0 { Known::Qdd } else { Known::Tau })
            .collect();
        for known in [vec![Known::Qdd; n], vec![Known::Tau; n], hybrid] {
            let g = DynamicsGraph::new(&robot, &known).unwrap();
            let plan = g
                .plan(&Ordering::Generic(fgdyn_dynamics::OrderingMethod::Natural))
                .unwrap();
            let mut ws = plan.new_workspace();
            let mut out = plan.new_output();
            for case in r.cases.iter().take(3) {
                let mut input = Input::new(&case.q, &case.v, &case.a, &case.tau);
                input.gravity = gravity;
                plan.solve_into(&mut ws, &input, &mut out).unwrap();
                let fast = g.graph().dense(ws.values()).unwrap();
                let state = (&case.q[..], &case.v[..], &case.a[..], &case.tau[..]);
                let (a, b) = paper_system(&g, &known, state, gravity);
                assert_eq!((fast.rows, fast.cols), a.shape());
                let mut r0 = 0;
                for f in 0..g.graph().num_factors() {
                    let nr = g.graph().factor_rows(FactorId(f));
                    let cols = fast.cols;
                    let at = |i: usize, c: usize| fast.a[i * cols + c];
                    // The factor's sign: that of its largest reference entry.
                    let (mut sign, mut big) = (1.0, 0.0f64);
                    for i in r0..r0 + nr {
                        for (c, &x) in a.row(i).iter().enumerate() {
                            if x.abs() > big {
                                (big, sign) = (x.abs(), (at(i, c) / x).signum());
                            }
                        }
                    }
                    let scale = big.max(b.rows(r0, nr).amax()).max(1.0);
                    for i in r0..r0 + nr {
                        for (c, &x) in a.row(i).iter().enumerate() {
                            let y = at(i, c);
                            assert!(
                                (y - sign * x).abs() <= 1e-12 * scale,
                                "{name} {:?} row {} col {c}: fast {y}, paper {x}",
                                g.factor_role(FactorId(f)),
                                i - r0
                            );
                        }
                        assert!(
                            (fast.b[i] - sign * b[i]).abs() <= 1e-12 * scale,
                            "{name} {:?} row {}: fast b {}, paper {}",
                            g.factor_role(FactorId(f)),
                            i - r0,
                            fast.b[i],
                            b[i]
                        );
                    }
                    r0 += nr;
                }
                checked += 1;
            }
        }
    }
    assert!(checked >= 3 * ROBOTS.len());
}
