//! Workspaces used with a plan that did not make them, on purpose: every misuse is an
//! `ElimError::ForeignWorkspace` (checked in release builds too, before anything is read or
//! written), never an out-of-bounds access or a panic; the workspace stays usable with its
//! own plan.

use fgdyn_elim::{
    ordering, BlockKind, ElimError, FactorId, FactorKind, Graph, OrderingMethod, Plan, PlanOptions,
    LANES,
};

/// A chain x0 – x1 – x2 (dims 2, 1, 2): factor k has dim(x_k) rows, a dense block on x_k (a
/// dense LU pivot under the natural ordering) and one on x_{k−1}.
fn chain() -> (Graph, Vec<FactorId>) {
    let mut g = Graph::new();
    let dims = [2, 1, 2];
    let x: Vec<_> = dims
        .iter()
        .enumerate()
        .map(|(k, &d)| g.add_variable(format!("x{k}"), d))
        .collect();
    let mut f = Vec::new();
    for (k, &d) in dims.iter().enumerate() {
        let mut blocks = vec![(x[k], BlockKind::Dense)];
        if k > 0 {
            blocks.push((x[k - 1], BlockKind::Dense));
        }
        f.push(g.add_factor(FactorKind::Hard, d, &blocks).unwrap());
    }
    (g, f)
}

/// Regular values: diagonally dominant pivots, every rhs 1.
fn values(g: &Graph, f: &[FactorId]) -> Vec<f64> {
    let mut v = g.new_values();
    for (k, &fk) in f.iter().enumerate() {
        let rows = g.rhs_range(fk).len();
        for (i, e) in v[g.block_range(fk, 0)].iter_mut().enumerate() {
            *e = if i % (rows + 1) == 0 { 4.0 } else { 0.5 };
        }
        if k > 0 {
            v[g.block_range(fk, 1)].fill(0.25);
        }
        v[g.rhs_range(fk)].fill(1.0);
    }
    v
}

fn plan(g: &Graph, options: PlanOptions) -> Plan {
    Plan::with_options(g, &ordering(g, &OrderingMethod::Natural).unwrap(), options).unwrap()
}

fn foreign(r: Result<(), ElimError>) {
    match r {
        Err(ElimError::ForeignWorkspace { what }) => assert_eq!(what, "workspace"),
        other => panic!("expected a foreign workspace error, got {other:?}"),
    }
}

#[test]
fn workspace_of_an_uncompiled_plan_with_the_same_arena_is_refused() {
    let (g, f) = chain();
    let compiled = plan(&g, PlanOptions::default());
    let general = plan(
        &g,
        PlanOptions {
            compiled: false,
            ..PlanOptions::default()
        },
    );
    assert!(compiled.is_compiled() && !general.is_compiled());
    // Same arena length: the old check (arena length only) let the compiled executor write
    // into the uncompiled plan's empty compiled arena.
    assert_eq!(compiled.arena_len(), general.arena_len());
    let v = values(&g, &f);
    let mut sol = vec![0.0; g.solution_len()];
    let mut ws = general.new_workspace();
    foreign(compiled.solve_into(&v, &mut ws, &mut sol));
    assert!(sol.iter().all(|&s| s == 0.0), "nothing written");
    // The other way round, and each workspace with its own plan.
    let mut cws = compiled.new_workspace();
    foreign(general.solve_into(&v, &mut cws, &mut sol));
    general.solve_into(&v, &mut ws, &mut sol).unwrap();
    let expected = sol.clone();
    compiled.solve_into(&v, &mut cws, &mut sol).unwrap();
    for (a, b) in sol.iter().zip(&expected) {
        assert!((a - b).abs() < 1e-12);
    }
}

#[test]
fn workspace_of_another_plan_of_the_same_graph_is_refused_and_clones_share_it() {
    let (g, f) = chain();
    let a = plan(&g, PlanOptions::default());
    let b = plan(&g, PlanOptions::default());
    let v = values(&g, &f);
    let mut sol = vec![0.0; g.solution_len()];
    let mut ws = a.new_workspace();
    // Identical structure and sizes, but another symbolic elimination: refused (a workspace
    // states which plan it belongs to, not just its sizes).
    foreign(b.solve_into(&v, &mut ws, &mut sol));
    assert!(b.conditional_gain(&ws, 0).is_none());
    // A clone is the same plan.
    let c = a.clone();
    c.solve_into(&v, &mut ws, &mut sol).unwrap();
    a.solve_into(&v, &mut ws, &mut sol).unwrap();
    assert!(a.conditional_gain(&ws, 0).is_some());
    assert!(a.conditional_gain(&ws, 99).is_none());
}

#[test]
fn lu_fallback_without_the_fallback_workspace_is_an_error_not_a_panic() {
    let (g, f) = chain();
    let lu = plan(&g, PlanOptions::default());
    // A plan without dense LU pivots (hence without a QR fallback) of the same graph.
    let qr = plan(
        &g,
        PlanOptions {
            dense_lu: false,
            ..PlanOptions::default()
        },
    );
    let mut v = values(&g, &f);
    // A pivot block that fails the LU pivot test (rank one), so that the LU plan needs its
    // fallback; the system is then singular, which the fallback reports with its own
    // workspace.
    v[g.block_range(f[0], 0)].copy_from_slice(&[1.0, 2.0, 2.0, 4.0]);
    let mut sol = vec![0.0; g.solution_len()];
    let mut ws = qr.new_workspace();
    foreign(lu.solve_into(&v, &mut ws, &mut sol));
    let mut own = lu.new_workspace();
    assert!(matches!(
        lu.solve_into(&v, &mut own, &mut sol),
        Err(ElimError::RankDeficient { .. })
    ));
}

#[test]
fn buffers_of_other_lengths_are_errors() {
    let (g, f) = chain();
    let p = plan(&g, PlanOptions::default());
    let v = values(&g, &f);
    let mut ws = p.new_workspace();
    let mut sol = vec![0.0; g.solution_len()];
    let short = &v[..v.len() - 1];
    assert!(matches!(
        p.solve_into(short, &mut ws, &mut sol),
        Err(ElimError::SizeMismatch { what: "values", .. })
    ));
    let mut long = vec![0.0; g.solution_len() + 1];
    assert!(matches!(
        p.solve_into(&v, &mut ws, &mut long),
        Err(ElimError::SizeMismatch {
            what: "solution",
            ..
        })
    ));
    p.solve_into(&v, &mut ws, &mut sol).unwrap();
}

#[test]
fn lane_workspace_of_another_plan_is_refused() {
    let (g, f) = chain();
    let a = plan(&g, PlanOptions::default());
    let b = plan(&g, PlanOptions::default());
    let mut ws = a.new_lane_workspace().expect("compiled, no leftovers");
    let v = values(&g, &f);
    for (l, x) in ws.values_mut().iter_mut().zip(&v) {
        *l = [*x; LANES];
    }
    match b.solve_lanes(&mut ws) {
        Err(ElimError::ForeignWorkspace { what }) => assert_eq!(what, "lane_workspace"),
        other => panic!("{other:?}"),
    }
    // An uncompiled plan has no lane program: also an error.
    let general = plan(
        &g,
        PlanOptions {
            compiled: false,
            ..PlanOptions::default()
        },
    );
    assert!(general.new_lane_workspace().is_none());
    assert!(matches!(
        general.solve_lanes(&mut ws),
        Err(ElimError::ForeignWorkspace { .. })
    ));
    // Its own plan (and a clone) solve every lane.
    assert_eq!(a.solve_lanes(&mut ws).unwrap(), (1 << LANES) - 1);
    assert_eq!(a.clone().solve_lanes(&mut ws).unwrap(), (1 << LANES) - 1);
    let expected = a.solve(&v).unwrap();
    for (l, e) in ws.solution().iter().zip(&expected) {
        assert!(l.iter().all(|x| (x - e).abs() < 1e-12));
    }
}
