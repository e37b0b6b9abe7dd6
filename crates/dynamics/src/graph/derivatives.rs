//! Analytical derivatives of the solved values with respect to q, q̇ and the known values, from
//! the plan's own elimination.
//!
//! The unknowns `x = (V̇, F, q̈ or τ)` of one solve satisfy `A(q) x = b(q, q̇, known)` (eqs. 5–7),
//! so for any input `θ`, `A ∂x/∂θ = ∂b/∂θ − (∂A/∂θ) x`. The right-hand sides of all `3n` inputs
//! (`q_j`, `q̇_j`, the known `q̈_j` or `τ_j`) are written as one matrix `R` (`13n × 3n`) and solved
//! in one pass through the factorisation the solve just computed
//! ([`fgdyn_elim::Plan::solve_rhs_into`]): no new elimination, no per-column solve.
//!
//! Each factor is linearised once; with `T_{i,p}(q_i) = exp(−[A_i] q_i) T_{i,p}(0)`,
//! `∂Ad(T_{i,p})/∂q_i = −ad(A_i) Ad(T_{i,p})`, and with `S_i = A_i q̇_i`, `γ_i = [0; g_i]`,
//! `a_i = Ad(T_{i,p}) V̇_p` (the base acceleration at a root):
//!
//! * twists (4) in forward mode: `∂V_j/∂q_j = ad(V_j) A_j`, `∂V_j/∂q̇_j = A_j`,
//!   `∂γ_j/∂q_j = ad(γ_j) A_j`, and below joint `j` `∂V_i = Ad(T_{i,p}) ∂V_p` (same for `γ`);
//! * (5) of body `i`: `ad(∂V_i) S_i`, plus `ad(a_j) A_j` at `i = j` for `q_j` (the derivative of
//!   the `−Ad V̇_p` block times the solved `V̇_p`), plus `ad(V_j) A_j` at `i = j` for `q̇_j`, plus
//!   `A_j` for a known `q̈_j`;
//! * (6) of body `i`: `ad(∂V_i)ᵀ G_i V_i + ad(V_i)ᵀ G_i ∂V_i + G_i ∂γ_i`, and for `q_j` at the
//!   parent of `j` `Ad(T_{j,p})ᵀ ad(A_j)ᵀ F_j` (the derivative of the `Adᵀ` block times `F_j`);
//! * (7): `1` for a known `τ_j`.
//!
//! Columns of `q_j` and `q̇_j` are non-zero only on the subtree of joint `j`.
//!
//! Scope: fixed-base trees, every known/unknown choice and every ordering whose steps are
//! substitutions or LU pivots (all named and generic orderings of these graphs). Closed loops
//! (derivatives along the independent coordinates) and free-flyer bases (q ⊕ dq in the tangent
//! space) add their own factors' linearisations to the same right-hand-side matrix.

use super::{elim_err, DynamicsPlan, Input, Output, Workspace};
use crate::{DynamicsError, Known};
use fgdyn_elim::RhsWorkspace;
use fgdyn_spatial::{ad_mul, ad_transpose_mul, Pose, Twist, Vec3};
use nalgebra::DMatrix;

/// The Jacobians of one solve: row `i` is the solved value of joint `i` (τ_i where q̈_i is
/// known, q̈_i where τ_i is known), column `j` the input of joint `j`.
#[derive(Clone, Debug, PartialEq)]
pub struct Derivatives {
    /// ∂solved/∂q (`n × n`).
    pub d_solved_d_q: DMatrix<f64>,
    /// ∂solved/∂q̇ (`n × n`).
    pub d_solved_d_qd: DMatrix<f64>,
    /// ∂solved/∂known (`n × n`; column `j` is q̈_j or τ_j, whichever is known): the joint-space
    /// inertia `M` for inverse dynamics, `M⁻¹` for forward dynamics.
    pub d_solved_d_known: DMatrix<f64>,
}

impl Derivatives {
    /// Zero matrices for `n` joints.
    pub fn new(n: usize) -> Derivatives {
        Derivatives {
            d_solved_d_q: DMatrix::zeros(n, n),
            d_solved_d_qd: DMatrix::zeros(n, n),
            d_solved_d_known: DMatrix::zeros(n, n),
        }
    }
}

/// Buffers of [`DynamicsPlan::derivatives_into`] (made by
/// [`DynamicsPlan::new_derivative_workspace`]): the solve's workspace, which keeps its
/// eliminated factors, and the `3n` right-hand sides.
#[derive(Clone, Debug)]
pub struct DerivativeWorkspace {
    ws: Workspace,
    rhs: RhsWorkspace,
    parent_T_body: Vec<Pose>,
    g_twist: Vec<Twist>,
    accel_in: Vec<Twist>,
    dtwist: Vec<Twist>,
    dgravity: Vec<Twist>,
    in_subtree: Vec<bool>,
}

impl DerivativeWorkspace {
    /// Multiply-adds of the multi-right-hand-side pass of one call (`3n` columns).
    pub fn rhs_flops(&self) -> u64 {
        self.rhs.flops()
    }
}

/// Adds the 6-vector `v` to column `c` of a row-major `6 × k` block.
#[inline(always)]
fn add_col(block: &mut [f64], k: usize, c: usize, v: &Twist) {
    for r in 0..6 {
        block[r * k + c] += v[r];
    }
}

impl DynamicsPlan {
    /// Buffers for [`DynamicsPlan::derivatives_into`].
    pub fn new_derivative_workspace(&self) -> DerivativeWorkspace {
        let n = self.graph.robot.dof();
        let mut ws = self.new_workspace();
        ws.elim.set_keep_factors(true);
        DerivativeWorkspace {
            ws,
            rhs: self.plan.new_rhs_workspace(3 * n),
            parent_T_body: vec![Pose::identity(); n],
            g_twist: vec![Twist::zeros(); n],
            accel_in: vec![Twist::zeros(); n],
            dtwist: vec![Twist::zeros(); n],
            dgravity: vec![Twist::zeros(); n],
            in_subtree: vec![false; n],
        }
    }

    /// Solves one state like [`DynamicsPlan::solve_into`] and writes the Jacobians of the
    /// solved values with respect to q, q̇ and the known values into `d`. Allocates nothing.
    ///
    /// ```
    /// use fgdyn_dynamics::{Derivatives, DynamicsGraph, Input, Known, Ordering, Output};
    /// let robot = fgdyn_model::Robot::from_urdf_file(
    ///     concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/rrr.urdf")).unwrap();
    /// let inverse = DynamicsGraph::new(&robot, &[Known::Qdd; 3]).unwrap().plan(&Ordering::Rnea).unwrap();
    /// let forward = DynamicsGraph::new(&robot, &[Known::Tau; 3]).unwrap().plan(&Ordering::Aba).unwrap();
    /// let (q, qd, qdd) = ([0.1, 0.2, 0.3], [0.5, -0.5, 1.0], [1.0, 2.0, 3.0]);
    /// let (mut dws, mut out, mut d) = (inverse.new_derivative_workspace(), Output::new(3), Derivatives::new(3));
    /// inverse.derivatives_into(&mut dws, &Input::new(&q, &qd, &qdd, &[0.0; 3]), &mut out, &mut d).unwrap();
    /// let m = d.d_solved_d_known.clone(); // ∂τ/∂q̈ = M
    /// let (_, fd) = forward.derivatives(&Input::new(&q, &qd, &[0.0; 3], &out.tau)).unwrap();
    /// // ∂q̈/∂τ = M⁻¹
    /// assert!((m * fd.d_solved_d_known - nalgebra::DMatrix::identity(3, 3)).amax() < 1e-9);
    /// ```
    pub fn derivatives_into(
        &self,
        dws: &mut DerivativeWorkspace,
        input: &Input,
        out: &mut Output,
        d: &mut Derivatives,
    ) -> Result<(), DynamicsError> {
        if !self.graph.is_tree_problem() {
            return Err(DynamicsError::Unsupported(format!(
                "derivatives of {} on robot \"{}\": only tree problems (no loops, one of q̈, τ \
                 given per joint) have analytical derivatives yet",
                self.graph.problem_name(),
                self.graph.robot.name
            )));
        }
        self.solve_into(&mut dws.ws, input, out)?;
        let g = &self.graph;
        let robot = &g.robot;
        let n = robot.dof();
        let k = 3 * n;
        if d.d_solved_d_q.shape() != (n, n)
            || d.d_solved_d_qd.shape() != (n, n)
            || d.d_solved_d_known.shape() != (n, n)
        {
            *d = Derivatives::new(n);
        }
        // Per body: the joint transform, G V, a = Ad V̇_p and γ = [0; g_i].
        for (i, f) in self.layout.fill.iter().enumerate() {
            let t = robot.joint_transform(i, input.q[i]);
            let vdot_parent = match f.parent {
                Some(p) => out.twist_accel[p],
                None => input.base_accel,
            };
            dws.accel_in[i] = t.inv_act_twist(&vdot_parent);
            dws.g_twist[i] = f.inertia.mul_twist(&out.twist[i]);
            dws.parent_T_body[i] = t;
        }
        let rws = &mut dws.rhs;
        rws.clear_rhs();
        for j in 0..n {
            let fj = &self.layout.fill[j];
            let axis = Twist::new(
                fj.axis_ang.x,
                fj.axis_ang.y,
                fj.axis_ang.z,
                fj.axis_lin.x,
                fj.axis_lin.y,
                fj.axis_lin.z,
            );
            let gamma_j = gravity_twist(&dws.ws.gravity_body[j]);
            // Columns j (q_j) and n + j (q̇_j), body by body over the subtree of j.
            for pass in 0..2 {
                let col = pass * n + j;
                for i in j..n {
                    let f = &self.layout.fill[i];
                    let inside = i == j || f.parent.is_some_and(|p| p >= j && dws.in_subtree[p]);
                    dws.in_subtree[i] = inside;
                    if !inside {
                        continue;
                    }
                    let v = &out.twist[i];
                    let (dv, dgamma) = if i == j {
                        if pass == 0 {
                            (ad_mul(v, &axis), ad_mul(&gamma_j, &axis))
                        } else {
                            (axis, Twist::zeros())
                        }
                    } else {
                        let t = &dws.parent_T_body[i];
                        let p = f.parent.expect("below j");
                        (
                            t.inv_act_twist(&dws.dtwist[p]),
                            t.inv_act_twist(&dws.dgravity[p]),
                        )
                    };
                    dws.dtwist[i] = dv;
                    dws.dgravity[i] = dgamma;
                    let s = Twist::new(
                        f.axis_ang.x,
                        f.axis_ang.y,
                        f.axis_ang.z,
                        f.axis_lin.x,
                        f.axis_lin.y,
                        f.axis_lin.z,
                    ) * input.qd[i];
                    // (5)
                    let mut r5 = ad_mul(&dv, &s);
                    if i == j {
                        r5 += if pass == 0 {
                            ad_mul(&dws.accel_in[j], &axis)
                        } else {
                            ad_mul(v, &axis)
                        };
                    }
                    add_col(rws.rhs_mut(g.accel_factor[i]), k, col, &r5);
                    // (6)
                    let mut r6 = ad_transpose_mul(&dv, &dws.g_twist[i])
                        + ad_transpose_mul(v, &f.inertia.mul_twist(&dv));
                    if pass == 0 {
                        r6 += f.inertia.mul_twist(&dgamma);
                    }
                    add_col(rws.rhs_mut(g.wrench_factor[i]), k, col, &r6);
                }
                if pass == 0 {
                    if let Some(p) = fj.parent {
                        let w = dws.parent_T_body[j]
                            .act_wrench(&ad_transpose_mul(&axis, &out.wrench[j]));
                        add_col(rws.rhs_mut(g.wrench_factor[p]), k, col, &w);
                    }
                }
            }
            // Column 2n + j: the known value of joint j.
            let col = 2 * n + j;
            match g.known[j] {
                Known::Qdd => add_col(rws.rhs_mut(g.accel_factor[j]), k, col, &axis),
                Known::Tau => rws.rhs_mut(g.torque_factor[j])[col] = 1.0,
            }
        }
        self.plan
            .solve_rhs_into(&dws.ws.elim, rws)
            .map_err(|e| elim_err(g, "derivatives", e))?;
        let x = rws.solution();
        for (i, &[_, _, s]) in self.layout.solution.iter().enumerate() {
            let row = &x[s * k..(s + 1) * k];
            for j in 0..n {
                d.d_solved_d_q[(i, j)] = row[j];
                d.d_solved_d_qd[(i, j)] = row[n + j];
                d.d_solved_d_known[(i, j)] = row[2 * n + j];
            }
        }
        for m in [&d.d_solved_d_q, &d.d_solved_d_qd, &d.d_solved_d_known] {
            if let Some(k) = m.iter().position(|v| !v.is_finite()) {
                // Column-major: entry k is row k % n.
                return Err(DynamicsError::Overflow {
                    what: "a derivative",
                    joint: robot.joints[k % n].name.clone(),
                    value: m[k],
                });
            }
        }
        Ok(())
    }

    /// Solves one state and returns it with its derivatives (allocating the buffers). See
    /// [`DynamicsPlan::derivatives_into`].
    pub fn derivatives(&self, input: &Input) -> Result<(Output, Derivatives), DynamicsError> {
        let n = self.graph.robot.dof();
        let mut dws = self.new_derivative_workspace();
        let (mut out, mut d) = (Output::new(n), Derivatives::new(n));
        self.derivatives_into(&mut dws, input, &mut out, &mut d)?;
        Ok((out, d))
    }
}

/// `γ = [0; g]`: gravity as a twist acceleration.
#[inline(always)]
fn gravity_twist(g: &Vec3) -> Twist {
    Twist::new(0.0, 0.0, 0.0, g.x, g.y, g.z)
}
