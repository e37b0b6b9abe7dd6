//! A counting global allocator proves that repeated solves with one plan allocate nothing.

mod common;

use fgdyn_elim::{ordering, BlockKind, FactorId, FactorKind, Graph, OrderingMethod, Plan};
use fgdyn_testdata::{assert_counting, thread_allocations, CountingAllocator};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn ten_thousand_solves_allocate_nothing() {
    assert_counting();
    // Mixed graph exercising every pivot method: substitution chain, dense LU, QR, and
    // soft rows through the null-space method.
    let mut g = Graph::new();
    let (v, q) = common::twist_chain(&mut g, 4);
    let t = g.add_variable("tau", 2);
    g.add_factor(FactorKind::Hard, 1, &[(q[0], BlockKind::Dense)])
        .unwrap();
    g.add_factor(
        FactorKind::Hard,
        2,
        &[(q[1], BlockKind::Dense), (q[2], BlockKind::Dense)],
    )
    .unwrap();
    g.add_factor(
        FactorKind::Hard,
        1,
        &[(t, BlockKind::Dense), (q[3], BlockKind::Dense)],
    )
    .unwrap();
    g.add_factor(FactorKind::Soft, 2, &[(t, BlockKind::Identity)])
        .unwrap();
    g.add_factor(
        FactorKind::Soft,
        1,
        &[(q[3], BlockKind::Dense), (v[3], BlockKind::Dense)],
    )
    .unwrap();
    let mut values = g.new_values();
    let mut seed = 1u64;
    let mut refill = |values: &mut Vec<f64>, k: u64| {
        for f in 0..g.num_factors() {
            let fid = FactorId(f);
            for (b, (_, kind)) in g.factor_blocks(fid).enumerate() {
                if kind == BlockKind::Dense {
                    for e in &mut values[g.block_range(fid, b)] {
                        seed = seed
                            .wrapping_mul(6364136223846793005)
                            .wrapping_add(1442695040888963407 + k);
                        *e = ((seed >> 11) as f64 / (1u64 << 53) as f64) + 0.5;
                    }
                }
            }
            for e in &mut values[g.rhs_range(fid)] {
                *e = 1.0;
            }
        }
    };
    refill(&mut values, 0);
    for m in ["natural", "colamd", "amd", "nd", "md"] {
        let plan = Plan::new(
            &g,
            &ordering(&g, &m.parse::<OrderingMethod>().unwrap()).unwrap(),
        )
        .unwrap();
        let mut ws = plan.new_workspace();
        let mut sol = vec![0.0; g.solution_len()];
        plan.solve_into(&values, &mut ws, &mut sol).unwrap();
        let before = thread_allocations();
        let mut acc = 0.0;
        for k in 0..10_000 {
            values[0] = 1.0 + (k % 7) as f64 * 1e-3;
            plan.solve_into(&values, &mut ws, &mut sol).unwrap();
            acc += sol[0];
        }
        let after = thread_allocations();
        assert_eq!(after - before, 0, "{m}: allocations during solves");
        assert!(acc.is_finite());
        let methods: Vec<&str> = plan.steps().iter().map(|s| s.method.name()).collect();
        if m == "natural" {
            assert!(methods.contains(&"substitution"), "{methods:?}");
        }
    }
    refill(&mut values, 1);
}
