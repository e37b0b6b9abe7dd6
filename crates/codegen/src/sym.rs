//! The shared pieces of the symbolic elimination steps (`eliminate.rs`, `stacked.rs`): a
//! factor with symbolic blocks, a conditional, Gaussian elimination below a pivot with its
//! row chosen when the code is generated, and the pivot tests the generated code runs.

use crate::expr::{Tape, E};
use crate::CodegenError;
use fgdyn_elim::{VarId, LU_PIVOT_TOL};

/// A factor `Σ_v A_v x_v = b` with symbolic blocks (column-major `rows × dim`).
#[derive(Clone, Debug)]
pub(crate) struct SymFactor {
    pub(crate) rows: usize,
    pub(crate) blocks: Vec<(VarId, Vec<E>)>,
    pub(crate) rhs: Vec<E>,
}

impl SymFactor {
    pub(crate) fn block(&self, v: VarId) -> Option<&[E]> {
        self.blocks
            .iter()
            .find(|(w, _)| *w == v)
            .map(|(_, b)| b.as_slice())
    }
}

/// A conditional `x = c − Σ_v K_v s_v`: frontal, gains per parent, `c`.
pub(crate) type Conditional = (VarId, Vec<(VarId, Vec<E>)>, Vec<E>);

/// A run-time pivot test: `|pivot| > LU_PIVOT_TOL · max(scale_const, |scale_k|)`.
#[derive(Clone, Debug)]
pub struct PivotCheck {
    /// The pivot.
    pub pivot: E,
    /// The constant part of the scale.
    pub scale_const: f64,
    /// The symbolic coefficients of the scale.
    pub scale: Vec<E>,
    /// The variable eliminated (for messages).
    pub variable: String,
}

/// One step of Gaussian elimination on the rows below `k`, pivot `a[k][k]`: row_i −= l_i row_k
/// with `l_i = a[i][k] / a[k][k]`, kept in `a[i][k]` (`keep_l`, LU) or zeroed; the pivot is
/// stored inverted.
pub(crate) fn eliminate_below(t: &mut Tape, a: &mut [Vec<E>], k: usize, keep_l: bool) {
    let inv = t.recip(a[k][k]);
    let (upper, lower) = a.split_at_mut(k + 1);
    let row_k = &upper[k];
    for row_i in lower.iter_mut() {
        let l = t.mul(row_i[k], inv);
        row_i[k] = if keep_l { l } else { E::C(0.0) };
        for (aic, &akc) in row_i[k + 1..].iter_mut().zip(&row_k[k + 1..]) {
            let x = t.mul(l, akc);
            *aic = t.sub(*aic, x);
        }
    }
    a[k][k] = inv;
}

/// The pivot row of column `k`: the largest sample magnitude among rows `k..rows`.
pub(crate) fn pivot_row(t: &Tape, a: &[Vec<E>], k: usize, rows: usize) -> usize {
    (k..rows)
        .max_by(|&i, &j| {
            (t.value(a[i][k]).abs())
                .partial_cmp(&t.value(a[j][k]).abs())
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .unwrap_or(k)
}

/// The pivot `piv` of variable `name`, scaled by `(scale_const, scale)`: a [`PivotCheck`] for
/// the run time, or an error when it is a constant at or below the tolerance of the constant
/// part of its scale, which fails the run-time test at every state (e.g. a tiny inertia entry).
pub(crate) fn check_pivot(
    piv: E,
    (scale_const, scale): (f64, &[E]),
    name: &str,
    checks: &mut Vec<PivotCheck>,
) -> Result<(), CodegenError> {
    match piv {
        E::C(c) if scale.is_empty() || c.abs() <= LU_PIVOT_TOL * scale_const => {
            if c.abs().partial_cmp(&(LU_PIVOT_TOL * scale_const))
                != Some(std::cmp::Ordering::Greater)
            {
                return Err(CodegenError::Singular(name.to_string()));
            }
        }
        _ => checks.push(PivotCheck {
            pivot: piv,
            scale_const,
            scale: scale.to_vec(),
            variable: name.to_string(),
        }),
    }
    Ok(())
}
