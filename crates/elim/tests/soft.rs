//! Soft rows: constrained least squares through the graph (null-space method) against closed
//! forms and a KKT solve.

mod common;

use common::{dense, rel_err, Rng};
use fgdyn_elim::{
    ordering, BlockKind, FactorKind, Graph, OrderingMethod, PivotMethod, Plan, VarId,
};
use nalgebra::{DMatrix, DVector};

#[test]
fn minimum_norm_solution() {
    // min ‖x‖² s.t. A x = b, A 3×6: x = Aᵀ(AAᵀ)⁻¹ b.
    let mut rng = Rng(7);
    let mut g = Graph::new();
    let x = g.add_variable("x", 6);
    let c = g
        .add_factor(FactorKind::Hard, 3, &[(x, BlockKind::Dense)])
        .unwrap();
    g.add_factor(FactorKind::Soft, 6, &[(x, BlockKind::Identity)])
        .unwrap();
    let mut v = g.new_values();
    for e in &mut v[g.block_range(c, 0)] {
        *e = rng.uniform();
    }
    for e in &mut v[g.rhs_range(c)] {
        *e = rng.uniform();
    }
    let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
    assert_eq!(plan.steps()[0].method, PivotMethod::NullSpaceQr);
    let sol = plan.solve(&v).unwrap();
    let (a, b, _, _) = dense(&g, &v);
    let expected = a.transpose() * (&a * a.transpose()).try_inverse().unwrap() * b;
    assert!(rel_err(&sol, &expected) < 1e-12);
}

/// KKT solve of min ‖S x − d‖² s.t. H x = e.
fn kkt(h: &DMatrix<f64>, e: &DVector<f64>, s: &DMatrix<f64>, d: &DVector<f64>) -> DVector<f64> {
    let (k, r) = common::kkt_system(h, e, s, d);
    k.lu().solve(&r).unwrap().rows(0, h.ncols()).into_owned()
}

#[test]
fn equality_constrained_least_squares_matches_kkt() {
    // Chain of block variables with hard couplings (too few to determine everything) and soft
    // objectives on every variable, like a minimum-torque problem.
    let mut rng = Rng(99);
    let mut g = Graph::new();
    let dims = [6usize, 2, 6, 1, 3];
    let x: Vec<VarId> = dims
        .iter()
        .enumerate()
        .map(|(i, &d)| g.add_variable(format!("x{i}"), d))
        .collect();
    // Hard: x0 fixed partially (4 rows), couplings x_i, x_{i+1} with dim(x_{i+1}) - 1 rows.
    g.add_factor(FactorKind::Hard, 4, &[(x[0], BlockKind::Dense)])
        .unwrap();
    for i in 0..4 {
        let rows = dims[i + 1].max(2) - 1;
        g.add_factor(
            FactorKind::Hard,
            rows,
            &[(x[i], BlockKind::Dense), (x[i + 1], BlockKind::Dense)],
        )
        .unwrap();
    }
    for i in 0..5 {
        g.add_factor(FactorKind::Soft, dims[i], &[(x[i], BlockKind::Identity)])
            .unwrap();
        if i + 1 < 5 {
            g.add_factor(
                FactorKind::Soft,
                2,
                &[(x[i], BlockKind::Dense), (x[i + 1], BlockKind::Dense)],
            )
            .unwrap();
        }
    }
    let fill = |rng: &mut Rng| {
        let mut v = g.new_values();
        for f in 0..g.num_factors() {
            let fid = fgdyn_elim::FactorId(f);
            for (k, (_, kind)) in g.factor_blocks(fid).enumerate() {
                if kind == BlockKind::Dense {
                    for e in &mut v[g.block_range(fid, k)] {
                        *e = rng.uniform();
                    }
                }
            }
            for e in &mut v[g.rhs_range(fid)] {
                *e = rng.uniform();
            }
        }
        v
    };
    for m in ["natural", "colamd", "amd", "nd", "md"] {
        let ord = ordering(&g, &m.parse().unwrap()).unwrap();
        let plan = Plan::new(&g, &ord).unwrap();
        let mut ws = plan.new_workspace();
        let mut sol = vec![0.0; g.solution_len()];
        for _ in 0..3 {
            let v = fill(&mut rng);
            plan.solve_into(&v, &mut ws, &mut sol).unwrap();
            let (h, e, s, d) = dense(&g, &v);
            let expected = kkt(&h, &e, &s, &d);
            let err = rel_err(&sol, &expected);
            assert!(err < 1e-9, "{m}: {err}\n{}", plan.describe());
            // Reported soft residual equals the objective at the optimum.
            let obj = (&s * &expected - &d).norm_squared();
            assert!(
                (ws.soft_residual_sq() - obj).abs() < 1e-9 * (1.0 + obj),
                "{m}"
            );
        }
    }
}

#[test]
fn soft_rank_deficiency_is_reported() {
    // x (2-dim), one hard row and one soft row that is parallel to it: the remaining direction
    // is undetermined.
    let mut g = Graph::new();
    let x = g.add_variable("x", 2);
    let h = g
        .add_factor(FactorKind::Hard, 1, &[(x, BlockKind::Dense)])
        .unwrap();
    let s = g
        .add_factor(FactorKind::Soft, 1, &[(x, BlockKind::Dense)])
        .unwrap();
    let mut v = g.new_values();
    v[g.block_range(h, 0)].copy_from_slice(&[1.0, 1.0]);
    v[g.block_range(s, 0)].copy_from_slice(&[2.0, 2.0]);
    let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
    assert!(matches!(
        plan.solve(&v),
        Err(fgdyn_elim::ElimError::RankDeficient { .. })
    ));
    v[g.block_range(s, 0)].copy_from_slice(&[2.0, -2.0]);
    assert!(plan.solve(&v).is_ok());
}
