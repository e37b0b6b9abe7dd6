//! The stacked steps of a closed mechanism's plan on symbolic values: `fgdyn_elim`'s
//! [`PivotMethod::Qr`] (`r_h ≥ d` hard rows gathered) and [`PivotMethod::NullSpaceQr`]
//! (`r_h < d`: the minimum-norm torques of redundant actuation, whose soft rows `τ_j = 0`
//! reach the loop wrenches by substitution), by Gaussian elimination instead of the
//! executor's Householder QR / LQ, with generation-time pivots tested at run time.
//!
//! The gathered rows, hard `H x + H_s s = h` and soft `S x + S_s s ≈ b` (`s` the separator),
//! are one constrained least-squares problem in `x` for every `s`:
//!
//! ```text
//! (i)   min_x ‖S x + S_s s − b‖²   subject to   H x + H_s s = h.
//! ```
//!
//! 1. Gaussian elimination of the `x` columns on the hard rows (pivots among the hard rows, and
//!    among the `x` columns too when `r_h < d`), the soft rows taking the pivot rows' multiples
//!    like every other row: the substitution of the pivoted `x_B` into them, exact under the
//!    hard rows. With `r_h ≥ d` that is all (the soft rows "receive `x` by substitution", as
//!    in the plan): rows `d..r_h` are the produced hard factor on the hard separator, the soft
//!    rows (now without `x`) the produced soft factor on the separator.
//! 2. With `r_h < d` the reduced soft rows `S' x_N + S'_s s ≈ b'` (`x_N`, `d − r_h` columns)
//!    determine the rest by their normal equations
//!
//!    ```text
//!    (ii)  S'ᵀ S' x_N + S'ᵀ S'_s s = S'ᵀ b',
//!    ```
//!
//!    which complete the reduced hard rows to a square upper block-triangular system in `x`,
//!    eliminated on (row pivots among the normal rows) and back-substituted into the
//!    conditional `x = c − K s`.
//! 3. The produced soft factor is the reduced soft rows with `x_N = c_N − K_N s` substituted,
//!
//!    ```text
//!    (iii) (S'_s − S' K_N) s ≈ b' − S' c_N,
//!    ```
//!
//!    the residual of (i) at its minimiser as a function of `s`: its squared norm is the
//!    objective left for the separator, exactly as the plan's `r_s − (d − r_h)` rotated rows
//!    (this keeps `r_s` rows of rank `r_s − (d − r_h)`, and none when the plan keeps none).
//!
//! The solution of (i) is unique when the plan's step is regular, so it is the plan's to
//! rounding; the normal equations square the condition number of `S'` (small for the
//! torque rows of a mechanism: Jacobian transposes), which the compiled tests bound at 1e-12.

use crate::expr::{Tape, E};
use crate::sym::{check_pivot, eliminate_below, pivot_row, Conditional, PivotCheck, SymFactor};
use crate::CodegenError;
use fgdyn_elim::{Plan, VarId};
use std::collections::BTreeSet;

/// A stacked step's conditional and its produced factors.
pub(crate) struct Stacked {
    /// `x = c − Σ K_v s_v`.
    pub(crate) conditional: Conditional,
    /// Hard rows left (`r_h > d`), on the hard factors' separator variables.
    pub(crate) hard: Option<SymFactor>,
    /// Soft rows left, on the whole separator.
    pub(crate) soft: Option<SymFactor>,
}

/// The constant part and the symbolic entries of the coefficients of `rows` (columns
/// `cols`): the scale of the run-time pivot tests.
fn scale_of(rows: &[Vec<E>], cols: std::ops::Range<usize>) -> (f64, Vec<E>) {
    let (mut scale_const, mut scale) = (0.0f64, Vec::new());
    for e in rows.iter().flat_map(|r| r[cols.clone()].iter()) {
        match e {
            E::C(c) => scale_const = scale_const.max(c.abs()),
            n => scale.push(*n),
        }
    }
    (scale_const, scale)
}

/// The stacked step eliminating `x` (dimension `d`) from `gathered` (each factor with whether
/// it is soft), see the module docs. Pivot rows (and, with fewer hard rows than `d`, pivot
/// columns) are chosen from the sample state at generation time and tested at run time with
/// the relative tolerance of `fgdyn_elim`'s LU.
pub(crate) fn stacked(
    t: &mut Tape,
    (x, d): (VarId, usize),
    gathered: &[(SymFactor, bool)],
    plan: &Plan,
    name: &str,
    checks: &mut Vec<PivotCheck>,
) -> Result<Stacked, CodegenError> {
    let vars_of = |soft: bool| -> BTreeSet<VarId> {
        (gathered.iter().filter(|(_, s)| *s == soft))
            .flat_map(|(f, _)| f.blocks.iter().map(|(v, _)| *v))
            .filter(|&v| v != x)
            .collect()
    };
    let hard_vars = vars_of(false);
    let mut sep: Vec<VarId> = hard_vars.union(&vars_of(true)).copied().collect();
    sep.sort_by_key(|v| plan.ordering().0.iter().position(|w| w == v));
    let mut col_of = Vec::with_capacity(sep.len());
    let mut ncols = d;
    for &v in &sep {
        col_of.push(ncols);
        ncols += plan.var_dim(v);
    }
    let rhs_col = ncols;
    // Row-major stacked matrix [x | separator | b], hard rows first.
    let mut a: Vec<Vec<E>> = Vec::new();
    for soft in [false, true] {
        for (f, _) in gathered.iter().filter(|(_, s)| *s == soft) {
            for r in 0..f.rows {
                let mut row = vec![E::C(0.0); ncols + 1];
                for (v, b) in &f.blocks {
                    let (c0, dim) = match sep.iter().position(|w| w == v) {
                        Some(i) => (col_of[i], plan.var_dim(*v)),
                        None => (0, d),
                    };
                    for j in 0..dim {
                        row[c0 + j] = b[j * f.rows + r];
                    }
                }
                row[rhs_col] = f.rhs[r];
                a.push(row);
            }
        }
    }
    let rh: usize = (gathered.iter().filter(|(_, s)| !*s))
        .map(|(f, _)| f.rows)
        .sum();
    let rs = a.len() - rh;
    if rh + rs < d {
        return Err(CodegenError::Internal(format!(
            "stacked step eliminating {name}: {} rows for dimension {d}",
            rh + rs
        )));
    }
    // 1. The hard pivots (full pivoting over the x columns when r_h < d); perm[pos] is the x
    // entry in column pos.
    let mut perm: Vec<usize> = (0..d).collect();
    let hard_scale = scale_of(&a[..rh], 0..ncols);
    for k in 0..rh.min(d) {
        let (mut pr, mut pc) = (pivot_row(t, &a, k, rh), k);
        if rh < d {
            let mut best = -1.0;
            for j in k..d {
                for (i, row) in a.iter().enumerate().take(rh).skip(k) {
                    let m = t.value(row[j]).abs();
                    if m > best {
                        (best, pr, pc) = (m, i, j);
                    }
                }
            }
        }
        a.swap(k, pr);
        if pc != k {
            a.iter_mut().for_each(|row| row.swap(k, pc));
            perm.swap(k, pc);
        }
        check_pivot(a[k][k], (hard_scale.0, &hard_scale.1), name, checks)?;
        eliminate_below(t, &mut a, k, false);
    }
    // 2. The normal equations (ii) of the reduced soft rows complete the square system.
    let mut square: Vec<Vec<E>> = a[..rh.min(d)].to_vec();
    if rh < d {
        let soft = &a[rh..];
        let column = |c: usize| -> Vec<E> { soft.iter().map(|row| row[c]).collect() };
        for i in rh..d {
            let si = column(i);
            let mut row = vec![E::C(0.0); ncols + 1];
            for (c, e) in row.iter_mut().enumerate().skip(rh) {
                *e = t.dot(&si, &column(c));
            }
            square.push(row);
        }
        let normal_scale = scale_of(&square[rh..], rh..ncols);
        for k in rh..d {
            let p = pivot_row(t, &square, k, d);
            square.swap(k, p);
            check_pivot(
                square[k][k],
                (normal_scale.0, &normal_scale.1),
                name,
                checks,
            )?;
            eliminate_below(t, &mut square, k, false);
        }
    }
    // Back substitution in the upper triangle (its diagonal stored inverted), column by
    // column, into x's own order.
    let solve_col = |t: &mut Tape, c: usize| -> Vec<E> {
        let mut y: Vec<E> = (0..d).map(|i| square[i][c]).collect();
        for i in (0..d).rev() {
            for k in i + 1..d {
                let z = t.mul(square[i][k], y[k]);
                y[i] = t.sub(y[i], z);
            }
            y[i] = t.mul(y[i], square[i][i]);
        }
        y
    };
    let unpermute = |y: &[E]| -> Vec<E> {
        let mut out = vec![E::C(0.0); d];
        for (pos, &e) in y.iter().enumerate() {
            out[perm[pos]] = e;
        }
        out
    };
    // Gains per separator column (permuted order, for (iii)) and per variable.
    let sep_cols: Vec<Vec<E>> = (d..ncols).map(|c| solve_col(t, c)).collect();
    let c_perm = solve_col(t, rhs_col);
    let mut gains: Vec<(VarId, Vec<E>)> = Vec::with_capacity(sep.len());
    for (i, &v) in sep.iter().enumerate() {
        let mut blk = Vec::with_capacity(d * plan.var_dim(v));
        for j in 0..plan.var_dim(v) {
            blk.extend(unpermute(&sep_cols[col_of[i] + j - d]));
        }
        gains.push((v, blk));
    }
    let conditional = (x, gains, unpermute(&c_perm));
    // The produced factors: rows `rows` of `m` on `vars` (column-major blocks).
    let factor = |m: &[Vec<E>], vars: &[VarId]| SymFactor {
        rows: m.len(),
        blocks: (vars.iter())
            .map(|&v| {
                let i = sep
                    .iter()
                    .position(|&w| w == v)
                    .expect("separator variable");
                let (dim, r) = (plan.var_dim(v), m.len());
                let mut b = vec![E::C(0.0); r * dim];
                for j in 0..dim {
                    for (row, mr) in m.iter().enumerate() {
                        b[j * r + row] = mr[col_of[i] + j];
                    }
                }
                (v, b)
            })
            .collect(),
        rhs: m.iter().map(|row| row[rhs_col]).collect(),
    };
    let hard_sep: Vec<VarId> = sep
        .iter()
        .copied()
        .filter(|v| hard_vars.contains(v))
        .collect();
    let hard = (rh > d).then(|| factor(&a[d..rh], &hard_sep));
    let soft = match (rs, rh < d) {
        (0, _) => None,
        (_, false) => Some(factor(&a[rh..], &sep)),
        // (iii): the reduced soft rows with x_N substituted.
        (_, true) => {
            let mut rows: Vec<Vec<E>> = a[rh..].to_vec();
            for row in rows.iter_mut() {
                for c in d..=ncols {
                    let col = if c == rhs_col {
                        &c_perm
                    } else {
                        &sep_cols[c - d]
                    };
                    let mut acc = row[c];
                    for pos in rh..d {
                        let p = t.mul(row[pos], col[pos]);
                        acc = t.sub(acc, p);
                    }
                    row[c] = acc;
                }
                for e in row[..d].iter_mut() {
                    *e = E::C(0.0);
                }
            }
            Some(factor(&rows, &sep))
        }
    };
    Ok(Stacked {
        conditional,
        hard,
        soft,
    })
}
