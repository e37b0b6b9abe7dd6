//! Pivot methods: substitution is used when an identity block exists and agrees with QR;
//! the dense LU pivot falls back to QR when singular.

mod common;

use common::{dense, rel_err, Rng};
use fgdyn_elim::{
    ordering, BlockKind, FactorKind, Graph, OrderingMethod, PivotMethod, Plan, PlanOptions, VarId,
};

/// A small "dynamics-like" chain: twist-like recursions V_i = Ad_i V_{i-1} + s_i q_i.
fn chain(n: usize) -> (Graph, Vec<VarId>) {
    let mut g = Graph::new();
    let (v, q) = common::twist_chain(&mut g, n);
    for &qi in &q {
        g.add_factor(FactorKind::Hard, 1, &[(qi, BlockKind::NegIdentity)])
            .unwrap();
    }
    (g, v)
}

fn random_values(g: &Graph, rng: &mut Rng) -> Vec<f64> {
    let mut vals = g.new_values();
    for f in 0..g.num_factors() {
        let fid = fgdyn_elim::FactorId(f);
        for (k, (_, kind)) in g.factor_blocks(fid).enumerate() {
            if kind == BlockKind::Dense {
                for x in &mut vals[g.block_range(fid, k)] {
                    *x = rng.uniform();
                }
            }
        }
        for x in &mut vals[g.rhs_range(fid)] {
            *x = rng.uniform();
        }
    }
    vals
}

#[test]
fn substitution_is_used_and_matches_qr() {
    let (g, _) = chain(5);
    let mut rng = Rng(42);
    let vals = random_values(&g, &mut rng);
    for m in ["natural", "colamd", "amd", "nd", "md"] {
        let ord = ordering(&g, &m.parse().unwrap()).unwrap();
        let plan = Plan::new(&g, &ord).unwrap();
        let n_subst = plan
            .steps()
            .iter()
            .filter(|s| matches!(s.method, PivotMethod::Substitution { .. }))
            .count();
        assert!(n_subst > 0, "{m}");
        assert!(plan.is_compiled(), "{m}: substitution plans run compiled");
        let qr = Plan::with_options(
            &g,
            &ord,
            PlanOptions {
                substitution: false,
                dense_lu: false,
                compiled: false,
            },
        )
        .unwrap();
        assert!(qr.steps().iter().all(|s| s.method == PivotMethod::Qr));
        let a = plan.solve(&vals).unwrap();
        let b = qr.solve(&vals).unwrap();
        let (ah, bh, _, _) = dense(&g, &vals);
        let expected = ah.lu().solve(&bh).unwrap();
        assert!(rel_err(&a, &expected) < 1e-12, "{m}");
        assert!(rel_err(&b, &expected) < 1e-12, "{m}");
        let diff: f64 = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(diff < 1e-12, "{m}: {diff}");
        // The substitution plan does fewer multiply-adds.
        assert!(plan.flops() < qr.flops(), "{m}");
    }
    // Natural order on this chain: every step is a substitution.
    let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
    assert!(plan
        .steps()
        .iter()
        .all(|s| matches!(s.method, PivotMethod::Substitution { .. })));
    assert!(plan.describe().contains("substitution"));
}

#[test]
fn dense_lu_pivot_and_singular_fallback() {
    // x (2-dim), y (1-dim). f1: B x + [1; 1] y = b1 (2 rows), f2: [0 1] x = b2, f3: y = b3.
    let mut g = Graph::new();
    let x = g.add_variable("x", 2);
    let y = g.add_variable("y", 1);
    let f1 = g
        .add_factor(
            FactorKind::Hard,
            2,
            &[(x, BlockKind::Dense), (y, BlockKind::Dense)],
        )
        .unwrap();
    let f2 = g
        .add_factor(FactorKind::Hard, 1, &[(x, BlockKind::Dense)])
        .unwrap();
    let f3 = g
        .add_factor(FactorKind::Hard, 1, &[(y, BlockKind::Dense)])
        .unwrap();
    let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
    assert_eq!(plan.steps()[0].method, PivotMethod::DenseLu { factor: 0 });
    let mut ws = plan.new_workspace();
    let mut sol = vec![0.0; g.solution_len()];
    let mut v = g.new_values();
    v[g.block_range(f1, 1)].copy_from_slice(&[1.0, 1.0]);
    v[g.rhs_range(f1)].copy_from_slice(&[3.0, 1.0]);
    v[g.block_range(f2, 0)].copy_from_slice(&[0.0, 1.0]);
    v[g.rhs_range(f2)][0] = 0.0;
    v[g.block_range(f3, 0)][0] = 2.0;
    v[g.rhs_range(f3)][0] = 2.0;
    // Nonsingular B = [[2, 1], [0, 3]] (column-major [2, 0, 1, 3]): LU, no fallback.
    v[g.block_range(f1, 0)].copy_from_slice(&[2.0, 0.0, 1.0, 3.0]);
    plan.solve_into(&v, &mut ws, &mut sol).unwrap();
    assert_eq!(ws.lu_fallbacks(), 0);
    // Rows: 2x0 + x1 + y = 3, 3x1 + y = 1, x1 = 0, 2y = 2 (overdetermined, consistent).
    assert!((sol[0] - 1.0).abs() < 1e-12 && sol[1].abs() < 1e-12 && (sol[2] - 1.0).abs() < 1e-12);
    // Singular B = [[1, 0], [0, 0]]: falls back to QR with f2 completing the rank.
    v[g.block_range(f1, 0)].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
    // 1·x0 + y = 3, y = 1, x1 = 4, 2y = 2  → x = (2, 4), y = 1.
    v[g.rhs_range(f2)][0] = 4.0;
    plan.solve_into(&v, &mut ws, &mut sol).unwrap();
    assert_eq!(ws.lu_fallbacks(), 1);
    assert!((sol[0] - 2.0).abs() < 1e-12, "{sol:?}");
    assert!((sol[1] - 4.0).abs() < 1e-12 && (sol[2] - 1.0).abs() < 1e-12);
}

/// Householder QR on entries past √f64::MAX ≈ 1.3e154: the squares overflow, and the textbook
/// norm (√Σ x² = ∞) gave `R = ∞` and gains of 0, i.e. a "solution" x = 0 (a fuzz case: a
/// 1e300 kg m² inertia). The scaled norm and LAPACK-style reflectors solve it exactly as at
/// scale 1, and a rank-deficient system of such entries is still refused.
#[test]
fn stacked_qr_on_entries_near_the_top_of_the_double_range() {
    // One 3-row hard factor on x (2-dim): a stacked (QR) step. s·[[1, 0], [0, 1], [1, 1]] x = s·b.
    let mut g = Graph::new();
    let x = g.add_variable("x", 2);
    let f = g
        .add_factor(FactorKind::Hard, 3, &[(x, BlockKind::Dense)])
        .unwrap();
    let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
    assert!(matches!(plan.steps()[0].method, PivotMethod::Qr));
    for s in [1.0, 1e150, 1e300] {
        let mut v = g.new_values();
        // Column-major 3×2.
        v[g.block_range(f, 0)].copy_from_slice(&[s, 0.0, s, 0.0, s, s]);
        v[g.rhs_range(f)].copy_from_slice(&[s, 2.0 * s, 3.0 * s]);
        let sol = plan.solve(&v).unwrap();
        assert!(
            (sol[0] - 1.0).abs() < 1e-14 && (sol[1] - 2.0).abs() < 1e-14,
            "scale {s:e}: {sol:?}"
        );
        // Rank one: both columns equal.
        v[g.block_range(f, 0)].copy_from_slice(&[s, s, s, s, s, s]);
        v[g.rhs_range(f)].copy_from_slice(&[s, s, s]);
        assert!(plan.solve(&v).is_err(), "scale {s:e}: rank one solved");
    }
}

#[test]
fn constraint_factors_pivot_their_multiplier_only() {
    // A body-like x (2-dim) with its balance fb: G x + Jᵀ l = b (2 rows, on x and l), and a
    // constraint fc: J x = 0 (2 rows, on x only: the smaller separator) whose multiplier is
    // l (2-dim). Unmarked, dense LU pivots x on fc (fewest separator columns); marked, x is
    // pivoted on its balance and l on the constraint. Both solve the same system.
    let build = |marked: bool| {
        let mut g = Graph::new();
        let x = g.add_variable("x", 2);
        let l = g.add_variable("l", 2);
        let fb = g
            .add_factor(
                FactorKind::Hard,
                2,
                &[(x, BlockKind::Dense), (l, BlockKind::Dense)],
            )
            .unwrap();
        let fc = g
            .add_factor(FactorKind::Hard, 2, &[(x, BlockKind::Dense)])
            .unwrap();
        if marked {
            g.mark_constraint(fc, l);
        }
        assert_eq!(g.constraint_multiplier(fc), marked.then_some(l));
        let mut v = g.new_values();
        // G = [[2, 0], [0, 1]], Jᵀ = [[1, 0], [1, 1]], b = [1, 2]; J = [[1, 1], [0, 1]].
        v[g.block_range(fb, 0)].copy_from_slice(&[2.0, 0.0, 0.0, 1.0]);
        v[g.block_range(fb, 1)].copy_from_slice(&[1.0, 1.0, 0.0, 1.0]);
        v[g.rhs_range(fb)].copy_from_slice(&[1.0, 2.0]);
        v[g.block_range(fc, 0)].copy_from_slice(&[1.0, 0.0, 1.0, 1.0]);
        (g, v, fb, fc)
    };
    let mut solutions = Vec::new();
    for marked in [false, true] {
        let (g, v, fb, fc) = build(marked);
        let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
        let x_pivot = if marked { fb.0 } else { fc.0 };
        assert_eq!(
            plan.steps()[0].method,
            PivotMethod::DenseLu { factor: x_pivot },
            "marked {marked}"
        );
        assert!(plan.is_compiled());
        let sol = plan.solve(&v).unwrap();
        let (a, b, _, _) = dense(&g, &v);
        let residual = (&a * nalgebra::DVector::from_column_slice(&sol) - b).amax();
        assert!(residual < 1e-12, "marked {marked}: residual {residual:e}");
        solutions.push(sol);
    }
    let first = nalgebra::DVector::from_column_slice(&solutions[0]);
    assert!(rel_err(&solutions[1], &first) < 1e-12);
}

#[test]
fn fixed_size_lu_pivots_and_their_fallback() {
    // x, y of dimension d ∈ {3, 6} (the compiled executor's fixed-size LU): f1: A x + B y = b1,
    // f2: C x + D y = b2 (d rows each). Eliminating x first pivots on f1 (dense
    // LU, the first of two square candidates): with A regular the compiled LU solves it; with
    // A singular (its last column a copy of the first) the pivot test fails and the QR
    // fallback, pivoting across f1 and f2, still solves the system exactly.
    for d in [3usize, 6] {
        for singular in [false, true] {
            let mut g = Graph::new();
            let x = g.add_variable("x", d);
            let y = g.add_variable("y", d);
            let both = [(x, BlockKind::Dense), (y, BlockKind::Dense)];
            let f1 = g.add_factor(FactorKind::Hard, d, &both).unwrap();
            let f2 = g.add_factor(FactorKind::Hard, d, &both).unwrap();
            let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
            assert_eq!(plan.steps()[0].method, PivotMethod::DenseLu { factor: 0 });
            assert!(plan.is_compiled());
            let mut rng = Rng(7 + d as u64);
            let mut v = g.new_values();
            for f in [f1, f2] {
                for k in 0..g.factor_blocks(f).count() {
                    for e in &mut v[g.block_range(f, k)] {
                        *e = rng.uniform();
                    }
                }
                for e in &mut v[g.rhs_range(f)] {
                    *e = rng.uniform();
                }
            }
            for i in 0..d {
                // Diagonally dominant C and B: the system is regular either way.
                v[g.block_range(f2, 0)][i + i * d] += 4.0;
                v[g.block_range(f1, 1)][i + i * d] += 4.0;
            }
            if singular {
                let a = g.block_range(f1, 0);
                let first: Vec<f64> = v[a.start..a.start + d].to_vec();
                v[a.start + (d - 1) * d..a.start + d * d].copy_from_slice(&first);
            }
            let mut ws = plan.new_workspace();
            let mut sol = vec![0.0; g.solution_len()];
            plan.solve_into(&v, &mut ws, &mut sol).unwrap();
            assert_eq!(ws.lu_fallbacks(), usize::from(singular), "d {d}");
            let (a, b, _, _) = dense(&g, &v);
            let want = a.clone().lu().solve(&b).unwrap();
            let e = rel_err(&sol, &want);
            assert!(e < 1e-12, "d {d} singular {singular}: error {e:e}");
        }
    }
}
