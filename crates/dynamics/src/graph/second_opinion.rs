//! The second opinion on a solve the elimination refused or answered poorly: one rule for the
//! verdict, whatever the ordering.
//!
//! The elimination judges each pivot against the magnitudes of the blocks it came from
//! (`fgdyn_elim`'s rank test). That is rank-revealing for the scales of ordinary robots, but a
//! block's magnitude is its largest entry: a link of 1e300 kg m² about an axis no joint turns,
//! or a link of 1e9 kg next to one of 1 kg, makes every other entry of its block look
//! negligible, and an ordering that meets that block early refuses a well-posed problem that
//! another ordering (and the classical algorithms) solve. The fill-in of such an ordering can
//! also leave an answer whose residual is far above rounding.
//!
//! So when a solve is refused as rank deficient (or non-finite in the elimination), or its
//! backward error stays above [`ACCEPT_BACKWARD_ERROR`] after refinement (and, for a generic
//! or custom ordering, the named ordering's elimination refused it too), the system
//! `A x = b` of eqs. (5)–(7) filled for that state is judged once more, by a method that does
//! not depend on the ordering or on the scales of the blocks:
//! 1. **equilibration** (Ruiz): rows and columns scaled by powers of two, so that no scaling
//!    rounds, until every row and column has largest entry ≈ 1: `S = D_r A D_c`;
//! 2. **the verdict**: the singular values of `S`; the system is solvable when
//!    `κ₂(S) = σ_max / σ_min ≤ MAX_CONDITION` (`κ ε ≤ 1e-6`: at least six significant digits
//!    survive). Above it the refusal stands;
//! 3. **the answer**: `S y = D_r b` by LU with partial pivoting and two steps of refinement, all
//!    in the equilibrated scaling (where no product overflows), then `x = D_c y`.
//!
//! This costs a dense factorisation of the whole system (its unknowns squared in memory, cubed
//! in time) and is taken only on the refusal path and on extreme inputs or models, never on an
//! ordinary solve. Square systems of hard factors only (trees, fixed-base loops, forward
//! dynamics with contacts) and at most [`MAX_UNKNOWNS`] unknowns; others keep the
//! elimination's verdict.

use fgdyn_elim::Graph;
use fgdyn_model::Robot;
use fgdyn_spatial::Inertia;
use nalgebra::{DMatrix, DVector};

/// Models whose scales span more than this ([`wide_range`]) have every solve checked: its
/// backward error measured, refined, and judged again when it stays above
/// [`ACCEPT_BACKWARD_ERROR`].
pub const WIDE_RANGE: f64 = 1e10;

/// Whether `robot`'s scales span more than [`WIDE_RANGE`]: the largest over the smallest
/// non-zero body mass, body rotational inertia (its largest entry), centre-of-mass offset or
/// joint offset (each kind apart; the root's inertia counted with a floating base). Ordinary
/// robots span a few orders (the reference robots at most 1e6); lever arms or inertias of 1e10
/// next to 1e-5 make the graph's system so ill-conditioned that an ordering's fill can miss
/// the equations of the light bodies, so their every solve is checked.
pub fn wide_range(robot: &Robot) -> bool {
    let root = robot.floating_base.as_ref().map(|_| &robot.root_inertia);
    let inertias: Vec<&Inertia> = robot
        .bodies
        .iter()
        .map(|b| &b.inertia)
        .chain(root)
        .collect();
    let spans = |xs: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = xs
            .filter(|x| *x > 0.0)
            .fold((f64::INFINITY, 0.0f64), |(l, h), x| (l.min(x), h.max(x)));
        hi > WIDE_RANGE * lo || !hi.is_finite()
    };
    spans(&mut inertias.iter().map(|i| i.mass.abs()))
        || spans(&mut inertias.iter().map(|i| i.inertia_com.amax()))
        || spans(&mut inertias.iter().map(|i| i.com.norm()))
        || spans(&mut robot.joints.iter().map(|j| j.parent_T_joint.trans.norm()))
}

/// Largest system judged again (unknowns): a dense SVD of 600 unknowns takes a fraction of a
/// second.
pub const MAX_UNKNOWNS: usize = 600;
/// The largest condition of the equilibrated system that gets an answer: `1e-6 / ε`
/// (≈ 4.5e9), where `κ ε` reaches 1e-6.
pub const MAX_CONDITION: f64 = 1e-6 / f64::EPSILON;
/// A checked solve ([`super::refines`], [`super::DynamicsPlan::checks_every_solve`]) whose
/// factorwise backward error stays above this after refinement is judged again.
pub const ACCEPT_BACKWARD_ERROR: f64 = 1e-10;
/// Ruiz equilibration sweeps.
const SWEEPS: usize = 12;

/// The outcome of [`second_opinion`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Opinion {
    /// Solvable: the solution was written.
    Solved,
    /// Not solvable in double precision: `κ₂` of the equilibrated system (∞ when singular).
    Refused { condition: f64 },
    /// Not a square hard system of at most [`MAX_UNKNOWNS`] unknowns, or non-finite values:
    /// the elimination's verdict stands.
    Abstains,
}

/// The nearest power of two to `x > 0` (scalings by it are exact).
fn pow2(x: f64) -> f64 {
    x.log2().round().exp2()
}

/// Judges `graph`'s system filled with `values` (see the module docs) and, when it is
/// solvable, writes its solution to `solution`.
pub(crate) fn second_opinion(graph: &Graph, values: &[f64], solution: &mut [f64]) -> Opinion {
    let Ok(sys) = graph.dense(values) else {
        return Opinion::Abstains;
    };
    let (m, n) = (sys.rows, sys.cols);
    if m != n || sys.hard_rows != m || n == 0 || n > MAX_UNKNOWNS || solution.len() != n {
        return Opinion::Abstains;
    }
    if !sys.a.iter().chain(&sys.b).all(|x| x.is_finite()) {
        return Opinion::Abstains;
    }
    let a = DMatrix::from_row_slice(n, n, &sys.a);
    let b = DVector::from_column_slice(&sys.b);
    // 1. Ruiz equilibration by powers of two.
    let (mut r, mut c) = (vec![1.0f64; n], vec![1.0f64; n]);
    for _ in 0..SWEEPS {
        for (i, ri) in r.iter_mut().enumerate() {
            let big = (0..n).fold(0.0f64, |s, j| s.max((a[(i, j)] * *ri * c[j]).abs()));
            if big == 0.0 {
                return Opinion::Refused {
                    condition: f64::INFINITY,
                };
            }
            *ri /= pow2(big.sqrt());
        }
        for (j, cj) in c.iter_mut().enumerate() {
            let big = (0..n).fold(0.0f64, |s, i| s.max((a[(i, j)] * r[i] * *cj).abs()));
            if big == 0.0 {
                return Opinion::Refused {
                    condition: f64::INFINITY,
                };
            }
            *cj /= pow2(big.sqrt());
        }
    }
    let s = DMatrix::from_fn(n, n, |i, j| r[i] * a[(i, j)] * c[j]);
    if !s.iter().all(|x| x.is_finite()) {
        return Opinion::Abstains;
    }
    // 2. The verdict: κ₂ of the equilibrated system.
    let sv = s.clone().singular_values();
    let (hi, lo) = sv
        .iter()
        .fold((0.0f64, f64::INFINITY), |(h, l), &x| (h.max(x), l.min(x)));
    let condition = if lo > 0.0 { hi / lo } else { f64::INFINITY };
    if condition.is_nan() || condition > MAX_CONDITION {
        return Opinion::Refused { condition };
    }
    // 3. The answer, refined in the equilibrated scaling (where no product overflows).
    let lu = s.clone().lu();
    let rb = DVector::from_fn(n, |i, _| r[i] * b[i]);
    let mut y = DVector::zeros(n);
    let mut residual = rb.clone();
    for _ in 0..3 {
        let Some(dy) = lu.solve(&residual) else {
            return Opinion::Refused {
                condition: f64::INFINITY,
            };
        };
        y += dy;
        residual = &rb - &s * &y;
    }
    let x = DVector::from_fn(n, |j, _| c[j] * y[j]);
    if !x.iter().all(|v| v.is_finite()) {
        return Opinion::Abstains;
    }
    solution.copy_from_slice(x.as_slice());
    Opinion::Solved
}

#[cfg(test)]
mod tests {
    use super::pow2;

    #[test]
    fn scalings_are_powers_of_two() {
        for x in [1e-300, 3.0, 1e300, 0.7] {
            let p = pow2(x);
            assert_eq!(p.log2().fract(), 0.0);
            assert!(p / x < 2.0 && x / p < 2.0, "{x} → {p}");
        }
    }
}
