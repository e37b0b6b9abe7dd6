//! The factor graph: block variables, linear factors and the flat value arena.

use crate::ElimError;
use std::ops::Range;

/// Index of a variable in its [`Graph`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct VarId(pub usize);

/// Index of a factor in its [`Graph`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct FactorId(pub usize);

/// Factors of at most this many rows get their residual on the stack ([`Graph::residual_into`]).
const SHORT_ROWS: usize = 8;

/// Whether a factor's rows are exact constraints or least-squares residuals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FactorKind {
    /// `Σ A_k x_k = b` holds exactly. Never turned into a large-weight penalty.
    Hard,
    /// `‖Σ A_k x_k − b‖²` is minimised (subject to all hard rows). Weights are folded into
    /// the rows by the caller (rows multiplied by the square root of their weight).
    Soft,
}

/// Structure of one block `A_k`, known when the graph is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BlockKind {
    /// General `rows × dim` block, values supplied by the caller.
    Dense,
    /// The identity (square blocks only). Prefilled by [`Graph::new_values`].
    Identity,
    /// Minus the identity (square blocks only). Prefilled by [`Graph::new_values`].
    NegIdentity,
}

impl BlockKind {
    /// `Some(±1.0)` for the identity kinds.
    pub fn sign(self) -> Option<f64> {
        match self {
            BlockKind::Dense => None,
            BlockKind::Identity => Some(1.0),
            BlockKind::NegIdentity => Some(-1.0),
        }
    }
}

/// A graph's linear system `A x = b` as a dense row-major matrix (see [`Graph::dense`]):
/// rows `..hard_rows` hold exactly, the rest are least-squares rows.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseSystem {
    /// Number of rows (hard and soft).
    pub rows: usize,
    /// Number of columns (the flat solution's length).
    pub cols: usize,
    /// The first `hard_rows` rows are hard.
    pub hard_rows: usize,
    /// `rows × cols`, row-major.
    pub a: Vec<f64>,
    /// `rows`.
    pub b: Vec<f64>,
}

#[derive(Debug, Clone)]
pub(crate) struct Variable {
    pub(crate) name: String,
    pub(crate) dim: usize,
    pub(crate) offset: usize,
}

#[derive(Debug, Clone)]
pub(crate) struct Block {
    pub(crate) var: VarId,
    pub(crate) kind: BlockKind,
}

#[derive(Debug, Clone)]
pub(crate) struct Factor {
    pub(crate) kind: FactorKind,
    pub(crate) rows: usize,
    pub(crate) blocks: Vec<Block>,
    /// Offset of the factor's contiguous column-major `rows × (Σ dims + 1)` matrix
    /// `[A_1 | A_2 | … | b]` in the value arena.
    pub(crate) offset: usize,
    /// Rows that constrain the motion, and the multiplier they determine
    /// ([`Graph::mark_constraint`]).
    pub(crate) constraint: Option<VarId>,
}

impl Factor {
    pub(crate) fn cols(&self, g: &Graph) -> usize {
        self.blocks.iter().map(|b| g.vars[b.var.0].dim).sum()
    }
}

/// A linear factor graph: block variables and factors `Σ_k A_k x_k = b`.
///
/// The graph holds structure only. Numeric values live in a flat `Vec<f64>` (from
/// [`Graph::new_values`]) that the caller refills before every solve; factor `f` occupies a
/// contiguous column-major `rows × (Σ dims + 1)` matrix `[A_1 | … | A_n | b]`, so block `k` is
/// [`Graph::block_range`] (column-major `rows × dim`) and the right-hand side is
/// [`Graph::rhs_range`].
///
/// ```
/// use fgdyn_elim::{BlockKind, FactorKind, Graph};
/// let mut g = Graph::new();
/// let x = g.add_variable("x", 2);
/// let y = g.add_variable("y", 2);
/// // x = [1, 2]
/// let fx = g.add_factor(FactorKind::Hard, 2, &[(x, BlockKind::Identity)]).unwrap();
/// // y - A x = 0
/// let fy = g
///     .add_factor(FactorKind::Hard, 2, &[(y, BlockKind::Identity), (x, BlockKind::Dense)])
///     .unwrap();
/// let mut values = g.new_values();
/// values[g.rhs_range(fx)].copy_from_slice(&[1.0, 2.0]);
/// // A = [[2, 0], [0, 3]] stored column-major; the block holds -A.
/// values[g.block_range(fy, 1)].copy_from_slice(&[-2.0, 0.0, 0.0, -3.0]);
/// assert_eq!(g.values_len(), 6 + 10);
/// # let _ = values;
/// ```
#[derive(Debug, Clone, Default)]
pub struct Graph {
    pub(crate) vars: Vec<Variable>,
    pub(crate) factors: Vec<Factor>,
    values_len: usize,
    solution_len: usize,
}

impl Graph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a variable of dimension `dim`. Names should be unique and `dim ≥ 1`; violations are
    /// reported by [`Graph::validate`] (called by orderings and [`crate::Plan::new`]).
    pub fn add_variable(&mut self, name: impl Into<String>, dim: usize) -> VarId {
        let id = VarId(self.vars.len());
        self.vars.push(Variable {
            name: name.into(),
            dim,
            offset: self.solution_len,
        });
        self.solution_len += dim;
        id
    }

    /// Adds a factor of `rows` equations `Σ_k A_k x_k = b` over the given variables.
    ///
    /// Errors on `rows == 0`, no blocks, unknown or repeated variables and identity blocks that
    /// are not square (`rows != dim`).
    pub fn add_factor(
        &mut self,
        kind: FactorKind,
        rows: usize,
        blocks: &[(VarId, BlockKind)],
    ) -> Result<FactorId, ElimError> {
        if rows == 0 {
            return Err(ElimError::InvalidFactor("factor with zero rows".into()));
        }
        if blocks.is_empty() {
            return Err(ElimError::InvalidFactor("factor without variables".into()));
        }
        let mut cols = 0;
        for (i, &(v, bk)) in blocks.iter().enumerate() {
            let var = self.vars.get(v.0).ok_or(ElimError::UnknownVariable(v.0))?;
            if blocks[..i].iter().any(|&(w, _)| w == v) {
                return Err(ElimError::InvalidFactor(format!(
                    "variable {:?} appears twice in one factor",
                    var.name
                )));
            }
            if bk != BlockKind::Dense && var.dim != rows {
                return Err(ElimError::InvalidFactor(format!(
                    "identity block on {:?} (dim {}) in a factor with {} rows",
                    var.name, var.dim, rows
                )));
            }
            cols += var.dim;
        }
        let id = FactorId(self.factors.len());
        self.factors.push(Factor {
            kind,
            rows,
            blocks: blocks
                .iter()
                .map(|&(var, kind)| Block { var, kind })
                .collect(),
            offset: self.values_len,
            constraint: None,
        });
        self.values_len += rows * (cols + 1);
        Ok(id)
    }

    /// Checks variable names are unique and dimensions positive.
    pub fn validate(&self) -> Result<(), ElimError> {
        let mut names: Vec<(&str, usize)> = self
            .vars
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.as_str(), i))
            .collect();
        names.sort_unstable();
        for w in names.windows(2) {
            if w[0].0 == w[1].0 {
                return Err(ElimError::InvalidVariable {
                    name: w[0].0.to_string(),
                    reason: "duplicate name".into(),
                });
            }
        }
        if let Some(v) = self.vars.iter().find(|v| v.dim == 0) {
            return Err(ElimError::InvalidVariable {
                name: v.name.clone(),
                reason: "dimension 0".into(),
            });
        }
        Ok(())
    }

    /// Number of variables.
    pub fn num_variables(&self) -> usize {
        self.vars.len()
    }
    /// Number of factors.
    pub fn num_factors(&self) -> usize {
        self.factors.len()
    }
    /// Length of the value arena.
    pub fn values_len(&self) -> usize {
        self.values_len
    }
    /// Length of the flat solution vector (sum of variable dimensions).
    pub fn solution_len(&self) -> usize {
        self.solution_len
    }
    /// A zeroed value arena with the identity blocks prefilled.
    pub fn new_values(&self) -> Vec<f64> {
        let mut v = vec![0.0; self.values_len];
        self.prefill_identities(&mut v);
        v
    }
    /// Writes the identity / negative identity blocks into `values` (no allocation).
    pub fn prefill_identities(&self, values: &mut [f64]) {
        for (fi, f) in self.factors.iter().enumerate() {
            for (k, b) in f.blocks.iter().enumerate() {
                if let Some(s) = b.kind.sign() {
                    let r = self.block_range(FactorId(fi), k);
                    let blk = &mut values[r];
                    blk.fill(0.0);
                    for i in 0..f.rows {
                        blk[i * f.rows + i] = s;
                    }
                }
            }
        }
    }
    /// Range of block `k` (in the order given to [`Graph::add_factor`]) of factor `f` in the
    /// value arena: a column-major `rows × dim` matrix. Panics on an invalid `f` or `k`.
    pub fn block_range(&self, f: FactorId, k: usize) -> Range<usize> {
        let fac = &self.factors[f.0];
        let before: usize = fac.blocks[..k].iter().map(|b| self.vars[b.var.0].dim).sum();
        let start = fac.offset + fac.rows * before;
        start..start + fac.rows * self.vars[fac.blocks[k].var.0].dim
    }
    /// Range of the right-hand side `b` of factor `f` in the value arena.
    pub fn rhs_range(&self, f: FactorId) -> Range<usize> {
        let fac = &self.factors[f.0];
        let start = fac.offset + fac.rows * fac.cols(self);
        start..start + fac.rows
    }
    /// The variable called `name`.
    pub fn var(&self, name: &str) -> Option<VarId> {
        self.vars.iter().position(|v| v.name == name).map(VarId)
    }
    /// The name of `v`. Panics on an invalid id.
    pub fn var_name(&self, v: VarId) -> &str {
        &self.vars[v.0].name
    }
    /// The dimension of `v`. Panics on an invalid id.
    pub fn var_dim(&self, v: VarId) -> usize {
        self.vars[v.0].dim
    }
    /// Offset of `v` in the flat solution vector. Panics on an invalid id.
    pub fn var_offset(&self, v: VarId) -> usize {
        self.vars[v.0].offset
    }
    /// Marks factor `f` as a constraint on the motion (a loop closure, a rigid contact) whose
    /// multiplier is `multiplier` (the loop or contact wrench). This only steers the choice of
    /// dense-LU pivots; the solution does not change. For `multiplier` such a factor (or one it
    /// was substituted into) is the preferred pivot: once the motion it constrains is
    /// eliminated, its block on the multiplier is a Delassus block `J M⁻¹ Jᵀ`. For any other
    /// variable it is a pivot only when no other square hard factor touches the frontal: a
    /// body's acceleration is pivoted on its wrench balance (an articulated inertia), not on
    /// the constraint rows, whose block on it can be arbitrarily ill-conditioned.
    pub fn mark_constraint(&mut self, f: FactorId, multiplier: VarId) {
        self.factors[f.0].constraint = Some(multiplier);
    }
    /// The multiplier of factor `f` if it is marked a constraint ([`Graph::mark_constraint`]).
    pub fn constraint_multiplier(&self, f: FactorId) -> Option<VarId> {
        self.factors[f.0].constraint
    }
    /// Kind of factor `f`.
    pub fn factor_kind(&self, f: FactorId) -> FactorKind {
        self.factors[f.0].kind
    }
    /// Number of rows of factor `f`.
    pub fn factor_rows(&self, f: FactorId) -> usize {
        self.factors[f.0].rows
    }
    /// Variables and block kinds of factor `f`, in the order given.
    pub fn factor_blocks(&self, f: FactorId) -> impl Iterator<Item = (VarId, BlockKind)> + '_ {
        self.factors[f.0].blocks.iter().map(|b| (b.var, b.kind))
    }
    /// The whole linear system for `values`, written out densely: hard rows first, then soft
    /// rows, each group in factor order; columns in the order of the flat solution (see
    /// [`Graph::var_offset`]). For inspection, small graphs and checks by other solvers —
    /// never used by [`crate::Plan`].
    pub fn dense(&self, values: &[f64]) -> Result<DenseSystem, ElimError> {
        if values.len() != self.values_len {
            return Err(ElimError::SizeMismatch {
                what: "values",
                expected: self.values_len,
                got: values.len(),
            });
        }
        let cols = self.solution_len;
        let hard_rows: usize = (self.factors.iter())
            .filter(|f| f.kind == FactorKind::Hard)
            .map(|f| f.rows)
            .sum();
        let rows: usize = self.factors.iter().map(|f| f.rows).sum();
        let mut sys = DenseSystem {
            rows,
            cols,
            hard_rows,
            a: vec![0.0; rows * cols],
            b: vec![0.0; rows],
        };
        let mut next = [0, hard_rows];
        for (fi, f) in self.factors.iter().enumerate() {
            let group = (f.kind == FactorKind::Soft) as usize;
            let r0 = next[group];
            next[group] += f.rows;
            for (k, blk) in f.blocks.iter().enumerate() {
                let vals = &values[self.block_range(FactorId(fi), k)];
                let off = self.vars[blk.var.0].offset;
                for j in 0..self.vars[blk.var.0].dim {
                    for i in 0..f.rows {
                        sys.a[(r0 + i) * cols + off + j] += vals[i + j * f.rows];
                    }
                }
            }
            sys.b[r0..r0 + f.rows].copy_from_slice(&values[self.rhs_range(FactorId(fi))]);
        }
        Ok(sys)
    }
    /// The residual of `solution` as a right-hand side, for a step of iterative refinement:
    /// `residual` becomes `values` with every factor's right-hand side `b` replaced by
    /// `b − A x`, so that solving it gives the correction `δ` (`x + δ` solves the system).
    /// Returns the factorwise backward error of `x` on the hard factors (Oettli–Prager per
    /// factor), `max_f ‖b − A x‖∞ / ‖|A| |x| + |b|‖∞` over the rows of each factor (0 for a
    /// factor whose terms are all 0): the relative change of each factor's coefficients that `x`
    /// solves exactly. Per factor, not per row: a factor's rows are one vector equation (a
    /// spatial one, eqs. 5–6), and a row whose terms are all zero but for rounding would make
    /// a per-row measure 1. A stable elimination keeps it near the rounding unit when the
    /// factors' scales are alike; when they differ by many orders only refinement does (see
    /// `fgdyn_dynamics`' extreme inputs).
    pub fn residual_into(
        &self,
        values: &[f64],
        solution: &[f64],
        residual: &mut [f64],
    ) -> Result<f64, ElimError> {
        self.residual_pass(values, solution, residual, true)
    }

    /// The factorwise backward error of [`Self::residual_into`] alone: `residual` is scratch
    /// whose right-hand-side entries receive `b − A x` (its other entries are left as they
    /// are, so no copy of the coefficients is made).
    pub fn backward_error(
        &self,
        values: &[f64],
        solution: &[f64],
        residual: &mut [f64],
    ) -> Result<f64, ElimError> {
        self.residual_pass(values, solution, residual, false)
    }

    fn residual_pass(
        &self,
        values: &[f64],
        solution: &[f64],
        residual: &mut [f64],
        whole: bool,
    ) -> Result<f64, ElimError> {
        for (what, expected, got) in [
            ("values", self.values_len, values.len()),
            ("solution", self.solution_len, solution.len()),
            ("residual", self.values_len, residual.len()),
        ] {
            if got != expected {
                return Err(ElimError::SizeMismatch {
                    what,
                    expected,
                    got,
                });
            }
        }
        if whole {
            residual.copy_from_slice(values);
        }
        let mut omega = 0.0f64;
        for (fi, f) in self.factors.iter().enumerate() {
            let rhs = self.rhs_range(FactorId(fi));
            if !whole {
                residual[rhs.clone()].copy_from_slice(&values[rhs.clone()]);
            }
            // `r_i = b_i − Σ A_ij x_j`, `m_i = |b_i| + Σ |A_ij x_j|`; the factor's blocks are
            // consecutive column-major `rows × dim` arrays from `f.offset`.
            let out = &mut residual[rhs];
            let (r_max, m_max) = if f.rows <= SHORT_ROWS {
                self.factor_residual_short(f, values, solution, out)
            } else {
                self.factor_residual_rows(f, values, solution, out)
            };
            if f.kind == FactorKind::Hard {
                if m_max > 0.0 {
                    omega = omega.max(r_max / m_max);
                } else if r_max != 0.0 {
                    omega = f64::INFINITY;
                }
            }
        }
        Ok(omega)
    }
    /// One factor's part of [`Self::residual_into`] for at most [`SHORT_ROWS`] rows: column by
    /// column into per-row accumulators on the stack (`out` holds `b` on entry, `b − A x` on
    /// return). Returns `(max |r_i|, max m_i)`.
    fn factor_residual_short(
        &self,
        f: &Factor,
        values: &[f64],
        solution: &[f64],
        out: &mut [f64],
    ) -> (f64, f64) {
        let rows = f.rows;
        let mut r = [0.0f64; SHORT_ROWS];
        let mut m = [0.0f64; SHORT_ROWS];
        for i in 0..rows {
            r[i] = out[i];
            m[i] = out[i].abs();
        }
        let mut at = f.offset;
        for blk in &f.blocks {
            let var = &self.vars[blk.var.0];
            for xj in &solution[var.offset..var.offset + var.dim] {
                let col = &values[at..at + rows];
                for i in 0..rows {
                    let t = col[i] * xj;
                    r[i] -= t;
                    m[i] += t.abs();
                }
                at += rows;
            }
        }
        out.copy_from_slice(&r[..rows]);
        let amax = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        (amax(&r[..rows]), amax(&m[..rows]))
    }

    /// [`Self::factor_residual_short`] for factors of more rows: row by row, no buffer.
    fn factor_residual_rows(
        &self,
        f: &Factor,
        values: &[f64],
        solution: &[f64],
        out: &mut [f64],
    ) -> (f64, f64) {
        let (mut r_max, mut m_max) = (0.0f64, 0.0f64);
        for (i, out_i) in out.iter_mut().enumerate() {
            let (mut r, mut m) = (*out_i, out_i.abs());
            let mut at = f.offset + i;
            for blk in &f.blocks {
                let var = &self.vars[blk.var.0];
                for xj in &solution[var.offset..var.offset + var.dim] {
                    let t = values[at] * xj;
                    r -= t;
                    m += t.abs();
                    at += f.rows;
                }
            }
            *out_i = r;
            r_max = r_max.max(r.abs());
            m_max = m_max.max(m);
        }
        (r_max, m_max)
    }
    /// For each variable, the factors touching it (sorted).
    pub(crate) fn var_factors(&self) -> Vec<Vec<usize>> {
        let mut vf = vec![Vec::new(); self.vars.len()];
        for (fi, f) in self.factors.iter().enumerate() {
            for b in &f.blocks {
                vf[b.var.0].push(fi);
            }
        }
        vf
    }
    /// Sorted neighbour lists of the variable adjacency graph (variables sharing a factor).
    pub(crate) fn adjacency(&self) -> Vec<Vec<usize>> {
        let mut adj = vec![Vec::new(); self.vars.len()];
        for f in &self.factors {
            for a in &f.blocks {
                for b in &f.blocks {
                    if a.var != b.var {
                        adj[a.var.0].push(b.var.0);
                    }
                }
            }
        }
        for l in &mut adj {
            l.sort_unstable();
            l.dedup();
        }
        adj
    }
}
