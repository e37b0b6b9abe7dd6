//! Many right-hand sides (`Plan::solve_rhs_into`) on random square systems, every ordering
//! method: the dense replay and the column-sparse one (`Plan::set_rhs_sparsity`, a random
//! pattern per factor) both agree with a dense LU solve of each column, and the sparse one
//! counts fewer multiply-adds; each replayed from the general executor's arena and, for
//! compiled plans, from the compiled executor's storage.

mod common;

use common::{build, dense, fill, other_links, Rng, Spec};
use fgdyn_elim::{ordering, FactorId, LaneTarget, OrderingMethod, Plan, PlanOptions, RhsWorkspace};

fn spec(rng: &mut Rng) -> Spec {
    let n = 2 + rng.below(7);
    let dims = (0..n).map(|_| [1usize, 1, 2, 3, 6][rng.below(5)]).collect();
    let topo = rng.below(3);
    let links = (0..n)
        .map(|i| match topo {
            0 => (i > 0).then(|| i - 1).into_iter().collect(),
            1 => (i > 0).then(|| rng.below(i)).into_iter().collect(),
            _ => other_links(i, n, [rng.below(n), rng.below(n)]),
        })
        .collect();
    Spec {
        dims,
        links,
        own_kind: (0..n).map(|_| rng.below(3) as u8).collect(),
        merge: (0..n).map(|_| rng.below(4) == 0).collect(),
    }
}

/// Clears `rws` and writes `scale · rhs` into the graph factors' blocks: with a pattern, its
/// entries only (as the callers of a sparse workspace write them), the others keeping what the
/// last solve left there. Every entry of the pattern is assigned, so that `gained_only` may
/// clear what a solve leaves outside it only (`clear_rhs_gained`).
fn write_rhs(
    rws: &mut RhsWorkspace,
    rhs: &[Vec<f64>],
    pattern: Option<&[Vec<bool>]>,
    scale: f64,
    gained_only: bool,
) {
    let k = rws.cols();
    if gained_only {
        rws.clear_rhs_gained();
    } else {
        rws.clear_rhs();
    }
    for (f, r) in rhs.iter().enumerate() {
        let block = rws.rhs_mut(FactorId(f));
        for (i, (x, &y)) in block.iter_mut().zip(r).enumerate() {
            if pattern.is_none_or(|p| p[f][i % k]) {
                *x = y * scale;
            }
        }
    }
}

#[test]
fn sparse_and_dense_replays_match_dense_lu() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut checked, mut sparser, mut compiled, mut fewer, mut narrower) = (0, 0, 0, 0, 0);
    for _ in 0..120 {
        let g = build(&spec(&mut rng));
        let values = fill(&g, &mut rng);
        let (a, _, _, _) = dense(&g, &values);
        let sv = a.clone().singular_values();
        if sv.max() / sv.min() > 1e8 {
            continue;
        }
        let k = 1 + rng.below(9);
        let nf = g.num_factors();
        // A random pattern (about a third of the columns of each factor), and values on it.
        let pattern: Vec<Vec<bool>> = (0..nf)
            .map(|_| (0..k).map(|_| rng.below(3) == 0).collect())
            .collect();
        let rhs: Vec<Vec<f64>> = (0..nf)
            .map(|f| {
                let rows = g.factor_rows(FactorId(f));
                (0..rows * k)
                    .map(|i| {
                        if pattern[f][i % k] {
                            rng.uniform()
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect();
        // The truth: column c of A⁻¹ R by dense LU.
        let lu = a.clone().lu();
        let expected: Vec<_> = (0..k)
            .map(|c| {
                let mut v = values.clone();
                for (f, r) in rhs.iter().enumerate() {
                    let range = g.rhs_range(FactorId(f));
                    for (i, x) in v[range].iter_mut().enumerate() {
                        *x = r[i * k + c];
                    }
                }
                lu.solve(&dense(&g, &v).1).expect("nonsingular")
            })
            .collect();
        for m in [
            OrderingMethod::Natural,
            OrderingMethod::Colamd,
            OrderingMethod::Amd,
            OrderingMethod::NestedDissection,
            OrderingMethod::MinDegree,
        ]
        .into_iter()
        .flat_map(|m| [(m.clone(), true), (m, false)])
        {
            let (m, exec) = m;
            let options = PlanOptions {
                compiled: exec,
                ..PlanOptions::default()
            };
            let plan = Plan::with_options(&g, &ordering(&g, &m).unwrap(), options).unwrap();
            compiled += usize::from(plan.is_compiled());
            let mut ws = plan.new_workspace();
            ws.set_keep_factors(true);
            let mut sol = vec![0.0; g.solution_len()];
            plan.solve_into(&values, &mut ws, &mut sol).unwrap();
            let mut dense_rws = plan.new_rhs_workspace(k);
            let mut sparse_rws = plan.new_rhs_workspace(k);
            plan.set_rhs_sparsity(&mut sparse_rws, &pattern).unwrap();
            let mut overwrite_rws = sparse_rws.clone();
            // Twice: the second solve must not see the first one's values. The sparse
            // workspaces get the pattern's entries only (as their callers write them): the
            // others hold what the first solve left there, which the replay must never read;
            // the third clears only what a solve leaves outside the pattern.
            for round in 0..2 {
                for (sparse, gained, rws) in [
                    (false, false, &mut dense_rws),
                    (true, false, &mut sparse_rws),
                    (true, true, &mut overwrite_rws),
                ] {
                    write_rhs(
                        rws,
                        &rhs,
                        sparse.then_some(&pattern[..]),
                        1.0 + round as f64,
                        gained,
                    );
                    plan.solve_rhs_into(&values, &ws, rws).unwrap();
                    let x = rws.solution();
                    for (c, e) in expected.iter().enumerate() {
                        for (s, &want) in e.iter().enumerate() {
                            let got = x[s * k + c];
                            let want = want * (1.0 + round as f64);
                            assert!(
                                (got - want).abs() <= 1e-9 * (1.0 + e.amax()),
                                "{m:?} column {c} row {s}: {got} vs {want}\n{}",
                                plan.describe()
                            );
                        }
                    }
                }
            }
            assert!(sparse_rws.flops() <= dense_rws.flops());
            sparser += usize::from(sparse_rws.flops() < dense_rws.flops());
            // Reading a few rows only: those rows are the same; the others are computed only
            // where a read row depends on them, else they stay zero.
            let read: Vec<bool> = (0..g.solution_len()).map(|_| rng.below(3) == 0).collect();
            let all_rows = sparse_rws.flops();
            plan.set_rhs_solution_rows(&mut sparse_rws, &read).unwrap();
            fewer += usize::from(sparse_rws.flops() < all_rows);
            assert!(plan
                .set_rhs_solution_rows(&mut sparse_rws, &read[1..])
                .is_err());
            write_rhs(&mut sparse_rws, &rhs, Some(&pattern[..]), 1.0, false);
            plan.solve_rhs_into(&values, &ws, &mut sparse_rws).unwrap();
            let x = sparse_rws.solution();
            for (c, e) in expected.iter().enumerate() {
                for (s, &want) in e.iter().enumerate() {
                    let got = x[s * k + c];
                    assert!(
                        (got - want).abs() <= 1e-9 * (1.0 + e.amax()) || !read[s] && got == 0.0,
                        "{m:?}, rows read: column {c} row {s}: {got} vs {want}"
                    );
                }
            }
            // Reading some columns of some rows (on the sparse and on the dense workspace):
            // those entries are the same, in every round, whatever the unread columns hold;
            // declared before or after the pattern.
            let read_cols: Vec<Vec<bool>> = (0..g.solution_len())
                .map(|_| match rng.below(3) {
                    0 => Vec::new(),
                    _ => (0..k).map(|_| rng.below(2) == 0).collect(),
                })
                .collect();
            let all_cols = dense_rws.flops();
            plan.set_rhs_solution_columns(&mut dense_rws, &read_cols)
                .unwrap();
            narrower += usize::from(dense_rws.flops() < all_cols);
            let mut cols_rws = plan.new_rhs_workspace(k);
            plan.set_rhs_solution_columns(&mut cols_rws, &read_cols)
                .unwrap();
            plan.set_rhs_sparsity(&mut cols_rws, &pattern).unwrap();
            assert!(cols_rws.flops() <= dense_rws.flops());
            for round in 0..3 {
                for (sparse, rws) in [(false, &mut dense_rws), (true, &mut cols_rws)] {
                    write_rhs(
                        rws,
                        &rhs,
                        sparse.then_some(&pattern[..]),
                        1.0 + round as f64,
                        round == 1,
                    );
                    plan.solve_rhs_into(&values, &ws, rws).unwrap();
                    let x = rws.solution();
                    for (c, e) in expected.iter().enumerate() {
                        for (s, &want) in e.iter().enumerate() {
                            if read_cols[s].get(c) != Some(&true) {
                                continue;
                            }
                            let (got, want) = (x[s * k + c], want * (1.0 + round as f64));
                            assert!(
                                (got - want).abs() <= 1e-9 * (1.0 + e.amax()),
                                "{m:?}, entries read (sparse {sparse}, round {round}): column \
                                 {c} row {s}: {got} vs {want}"
                            );
                        }
                    }
                }
            }
            let short_row = vec![vec![true; k + 1]; g.solution_len()];
            assert!(plan
                .set_rhs_solution_columns(&mut cols_rws, &short_row)
                .is_err());
            checked += 1;
        }
    }
    assert!(checked > 600, "only {checked} plans checked");
    assert!(
        fewer * 4 > checked,
        "reading fewer rows saved work in {fewer} of {checked} plans"
    );
    assert!(
        narrower * 4 > checked,
        "reading fewer columns saved work in {narrower} of {checked} plans"
    );
    assert!(compiled > 100, "only {compiled} compiled plans");
    assert!(
        sparser * 2 > checked,
        "the pattern saved work in {sparser} of {checked} plans"
    );
}

#[test]
fn pattern_of_the_wrong_shape_is_an_error() {
    let mut rng = Rng(7);
    let g = build(&spec(&mut rng));
    let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
    let mut rws = plan.new_rhs_workspace(3);
    let short = vec![vec![true; 3]; g.num_factors().saturating_sub(1)];
    assert!(plan.set_rhs_sparsity(&mut rws, &short).is_err());
    let narrow = vec![vec![true; 2]; g.num_factors()];
    assert!(plan.set_rhs_sparsity(&mut rws, &narrow).is_err());
}

/// The replay of each lane of a lane solve (`Plan::load_lanes`) equals the replay of a scalar
/// solve of the same values, on random compiled plans of several ordering methods and a
/// sparse pattern: the lane executor leaves the scalar executor's blocks, lane by lane.
#[test]
fn replays_of_lane_solves_match_scalar_replays() {
    let lanes = fgdyn_elim::LANES;
    let mut rng = Rng(0x51ed_270b_2702_7183);
    let (mut lanes_checked, mut worst) = (0, 0.0f64);
    for _ in 0..60 {
        let g = build(&spec(&mut rng));
        let k = 1 + rng.below(9);
        let nf = g.num_factors();
        let pattern: Vec<Vec<bool>> = (0..nf)
            .map(|_| (0..k).map(|_| rng.below(2) == 0).collect())
            .collect();
        let rhs: Vec<Vec<f64>> = (0..nf)
            .map(|f| {
                let rows = g.factor_rows(FactorId(f));
                (0..rows * k).map(|_| rng.uniform()).collect()
            })
            .collect();
        let sets: Vec<Vec<f64>> = (0..lanes).map(|_| fill(&g, &mut rng)).collect();
        for m in [
            OrderingMethod::Natural,
            OrderingMethod::Amd,
            OrderingMethod::MinDegree,
        ] {
            let plan = Plan::new(&g, &ordering(&g, &m).unwrap()).unwrap();
            let Some(mut lws) = plan.new_lane_workspace() else {
                continue;
            };
            for (l, v) in lws.values_mut().iter_mut().enumerate() {
                for (j, set) in sets.iter().enumerate() {
                    v[j] = set[l];
                }
            }
            let solved = plan.solve_lanes(&mut lws).unwrap();
            let mut ws = plan.new_workspace();
            ws.set_keep_factors(true);
            let mut lane_ws: Vec<_> = (0..lanes).map(|_| plan.new_workspace()).collect();
            let mut lane_values = vec![g.new_values(); lanes];
            let mut lane_sol = vec![vec![0.0; g.solution_len()]; lanes];
            let targets = {
                let mut it = lane_ws
                    .iter_mut()
                    .zip(lane_values.iter_mut().zip(lane_sol.iter_mut()));
                std::array::from_fn(|_| {
                    let (ws, (values, solution)) = it.next().unwrap();
                    ws.set_keep_factors(true);
                    LaneTarget {
                        ws,
                        values,
                        solution,
                    }
                })
            };
            plan.load_lanes(&lws, targets).unwrap();
            let mut rws = plan.new_rhs_workspace(k);
            plan.set_rhs_sparsity(&mut rws, &pattern).unwrap();
            let mut lane_rws = rws.clone();
            let mut sol = vec![0.0; g.solution_len()];
            for (j, set) in sets.iter().enumerate() {
                if solved & (1 << j) == 0 || plan.solve_into(set, &mut ws, &mut sol).is_err() {
                    continue;
                }
                assert_eq!(&lane_values[j], set);
                for (rws, values, w) in [
                    (&mut rws, set, &ws),
                    (&mut lane_rws, &lane_values[j], &lane_ws[j]),
                ] {
                    write_rhs(rws, &rhs, Some(&pattern[..]), 1.0, false);
                    plan.solve_rhs_into(values, w, rws).unwrap();
                }
                let scale = 1.0 + rws.solution().iter().fold(0.0f64, |m, x| m.max(x.abs()));
                for (a, b) in rws.solution().iter().zip(lane_rws.solution()) {
                    worst = worst.max((a - b).abs() / scale);
                }
                for (a, b) in sol.iter().zip(&lane_sol[j]) {
                    worst = worst.max((a - b).abs() / (1.0 + a.abs()));
                }
                lanes_checked += 1;
            }
        }
    }
    assert!(lanes_checked > 300, "only {lanes_checked} lanes checked");
    assert!(
        worst < 1e-9,
        "lane replay differs from the scalar one by {worst:e}"
    );
}

/// `Plan::load_lanes` refuses workspaces of another plan and buffers of other lengths.
#[test]
fn load_lanes_checks_its_buffers() {
    let mut rng = Rng(11);
    let g = build(&spec(&mut rng));
    let plan = Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
    let other = Plan::new(&g, &ordering(&g, &OrderingMethod::Natural).unwrap()).unwrap();
    let lws = plan.new_lane_workspace().expect("a compiled plan");
    let lanes = fgdyn_elim::LANES;
    let mut ws: Vec<_> = (0..lanes).map(|_| plan.new_workspace()).collect();
    let mut foreign = other.new_workspace();
    let mut values = vec![g.new_values(); lanes];
    let mut sol = vec![vec![0.0; g.solution_len()]; lanes];
    // (short values in target 0, a workspace of another plan in target 3, the other plan)
    for case in 0..4 {
        let mut wrefs: Vec<&mut fgdyn_elim::Workspace> = ws.iter_mut().collect();
        if case == 2 {
            wrefs[3] = &mut foreign;
        }
        let targets: Vec<LaneTarget> = wrefs
            .into_iter()
            .zip(values.iter_mut().zip(sol.iter_mut()))
            .enumerate()
            .map(|(j, (ws, (v, solution)))| LaneTarget {
                ws,
                values: if case == 1 && j == 0 { &mut v[1..] } else { v },
                solution,
            })
            .collect();
        let targets: [LaneTarget; fgdyn_elim::LANES] = targets.try_into().unwrap();
        let r = if case == 3 {
            other.load_lanes(&lws, targets)
        } else {
            plan.load_lanes(&lws, targets)
        };
        assert_eq!(r.is_ok(), case == 0, "case {case}");
    }
}
