//! Consistent states of closed loops (assembly): tree positions and velocities that close every
//! loop, from a partial state, and the closure residuals.

use super::rows::row;
use crate::{DynamicsError, DynamicsGraph};
use fgdyn_model::floating::{self, ROOT_NQ, ROOT_NV};
use fgdyn_spatial::{Pose, Twist, Vec3};

// ---------------------------------------------------------------------------------------------
// Consistent states (assembly)
// ---------------------------------------------------------------------------------------------

/// Largest closure violation (position or velocity) that counts as closed.
pub const ASSEMBLY_TOL: f64 = 1e-9;

/// Solves the square or overdetermined system `a x = b` (`a` row-major, `rows × cols`) by
/// Gaussian elimination with partial pivoting (on the normal equations if `rows > cols`).
/// `None` if `rows < cols` or the matrix is (numerically) rank deficient.
fn dense_solve(a: &[f64], b: &[f64], rows: usize, cols: usize) -> Option<Vec<f64>> {
    if rows < cols {
        return None;
    }
    let n = cols;
    let (mut m, mut r) = if rows == cols {
        (a.to_vec(), b.to_vec())
    } else {
        let mut m = vec![0.0; n * n];
        let mut r = vec![0.0; n];
        for i in 0..n {
            for j in 0..n {
                m[i * n + j] = (0..rows).map(|k| a[k * n + i] * a[k * n + j]).sum();
            }
            r[i] = (0..rows).map(|k| a[k * n + i] * b[k]).sum();
        }
        (m, r)
    };
    let scale = m.iter().fold(0.0f64, |s, x| s.max(x.abs())).max(1e-300);
    for c in 0..n {
        let p = (c..n).max_by(|&x, &y| m[x * n + c].abs().total_cmp(&m[y * n + c].abs()))?;
        if m[p * n + c].abs() <= 1e-12 * scale {
            return None;
        }
        for j in 0..n {
            m.swap(c * n + j, p * n + j);
        }
        r.swap(c, p);
        for i in c + 1..n {
            let f = m[i * n + c] / m[c * n + c];
            if f != 0.0 {
                for j in c..n {
                    m[i * n + j] -= f * m[c * n + j];
                }
                r[i] -= f * r[c];
            }
        }
    }
    let mut x = vec![0.0; n];
    for c in (0..n).rev() {
        let s: f64 = (c + 1..n).map(|j| m[c * n + j] * x[j]).sum();
        x[c] = (r[c] - s) / m[c * n + c];
    }
    Some(x)
}

impl DynamicsGraph {
    fn loop_frames(&self, k: usize, world_T_body: &[Pose]) -> (Pose, Pose) {
        let s = &self.loops[k].spec;
        let pose_of = |b: Option<usize>| b.map_or(Pose::identity(), |b| world_T_body[b]);
        let w_T_P = pose_of(s.parent).compose(&s.parent_T_joint);
        let w_T_C = pose_of(s.child).compose(&s.child_T_joint);
        (w_T_P, w_T_C)
    }

    /// The loop joint coordinate `θ_k` at tree positions `q` (as in [`crate::Output::loop_q`]).
    fn loop_theta(&self, k: usize, world_T_body: &[Pose]) -> f64 {
        let s = &self.loops[k].spec;
        if !s.movable() {
            return 0.0;
        }
        let (w_T_P, w_T_C) = self.loop_frames(k, world_T_body);
        super::joint_coordinate(&s.screw_axis, &w_T_P.inv_compose(&w_T_C))
    }

    /// Position closure residual of loop `k` (its closure rows `S`) at `world_T_body` and loop
    /// joint coordinate `theta`: the rotation vector (small-angle `vee`) and translation of
    /// `exp([A] θ)⁻¹ P_T_C`, which is the identity when the loop is closed.
    fn position_residual(&self, k: usize, world_T_body: &[Pose], theta: f64) -> Vec<f64> {
        let l = &self.loops[k];
        let (w_T_P, w_T_C) = self.loop_frames(k, world_T_body);
        let p_T_c = w_T_P.inv_compose(&w_T_C);
        let err = if l.spec.movable() {
            fgdyn_spatial::screw_exp(&l.spec.screw_axis, theta)
                .inverse()
                .compose(&p_T_c)
        } else {
            p_T_c
        };
        let r = &err.rot;
        let e = row(
            Vec3::new(
                r[(2, 1)] - r[(1, 2)],
                r[(0, 2)] - r[(2, 0)],
                r[(1, 0)] - r[(0, 1)],
            ) * 0.5,
            err.trans,
        );
        l.rows.sel.iter().map(|s| s.dot(&e)).collect()
    }

    /// Velocity closure residual of loop `k`: `S (V_C − Ad(C_T_a) V_a − A θ̇)` in `C`.
    fn velocity_residual(
        &self,
        k: usize,
        world_T_body: &[Pose],
        twist: &[Twist],
        theta_d: f64,
    ) -> Vec<f64> {
        let l = &self.loops[k];
        let s = &l.spec;
        let (w_T_P, w_T_C) = self.loop_frames(k, world_T_body);
        let c_T_p = w_T_C.inv_compose(&w_T_P);
        let c_T_a = c_T_p.compose(&s.parent_T_joint.inverse());
        let c_T_b = s.child_T_joint.inverse();
        let twist_of = |b: Option<usize>| b.map_or(Twist::zeros(), |b| twist[b]);
        let rel = c_T_b.act_twist(&twist_of(s.child))
            - c_T_a.act_twist(&twist_of(s.parent))
            - s.screw_axis * theta_d;
        l.rows.sel.iter().map(|r| r.dot(&rel)).collect()
    }

    /// Body twists (eq. 4) of the tree at `q`, `qd` with the base twist `v0` (zero for a fixed
    /// base).
    fn body_twists(&self, q: &[f64], qd: &[f64], v0: &Twist) -> Vec<Twist> {
        let robot = &self.robot;
        let mut twist = vec![Twist::zeros(); robot.dof()];
        for i in 0..robot.dof() {
            let joint = &robot.joints[i];
            let jt = joint.screw_axis * qd[i];
            twist[i] = match joint.parent {
                None => robot.joint_transform(i, q[i]).inverse().act_twist(v0) + jt,
                Some(p) => {
                    robot
                        .joint_transform(i, q[i])
                        .inverse()
                        .act_twist(&twist[p])
                        + jt
                }
            };
        }
        twist
    }

    /// World poses of the tree bodies at tree positions `q`: `world_T_base ·` forward
    /// kinematics (which is relative to the base).
    fn world_poses(&self, world_T_base: &Pose, q: &[f64]) -> Result<Vec<Pose>, DynamicsError> {
        let mut w = self
            .robot
            .forward_kinematics(q)
            .map_err(DynamicsError::from)?;
        if self.robot.floating_base.is_some() {
            w.iter_mut().for_each(|p| *p = world_T_base.compose(p));
        }
        Ok(w)
    }

    /// How the positions `q` given to [`DynamicsGraph::closure_violation`] and
    /// [`DynamicsGraph::assemble`] are laid out: `Ok(true)` with a floating base's root pose
    /// first (`q` of [`Robot::nq`](fgdyn_model::Robot::nq) = 7 + n entries), `Ok(false)` the
    /// tree joints' only (`n` entries). Tree positions alone on a floating base are an error
    /// ([`DynamicsError::Loop`] naming it) if a loop joint has a world side: its closure depends
    /// on the root pose.
    fn with_root(&self, len: usize) -> Result<bool, DynamicsError> {
        let n = self.robot.dof();
        let floating = self.robot.floating_base.is_some();
        if floating && len == n + ROOT_NQ {
            return Ok(true);
        }
        if len != n {
            return Err(DynamicsError::Length {
                what: "q",
                got: len,
                expected: if floating { n + ROOT_NQ } else { n },
            });
        }
        if floating {
            let world = self
                .loops
                .iter()
                .find(|l| l.spec.parent.is_none() || l.spec.child.is_none());
            if let Some(l) = world {
                return Err(DynamicsError::Loop {
                    name: l.spec.name.clone(),
                    why: format!(
                        "a loop to the world on a floating base depends on the root pose: give                          q with the root's 7 entries [x, y, z, qx, qy, qz, qw] first ({}                          entries, not the {n} of the tree joints)",
                        n + ROOT_NQ
                    ),
                });
            }
        }
        Ok(false)
    }

    /// The largest position closure violation of every loop at positions `q` (with each
    /// loop joint's `θ_k` read from the tree state). `q` has one entry per tree joint, or on a
    /// floating base [`Robot::nq`](fgdyn_model::Robot::nq) = 7 + n with the root pose
    /// `[x, y, z, qx, qy, qz, qw]` first (Pinocchio's order); a loop to the world on a floating
    /// base needs the latter (its closure moves with the base: [`DynamicsError::Loop`] naming
    /// it otherwise), loops between two bodies do not depend on the root pose.
    pub fn closure_violation(&self, q: &[f64]) -> Result<Vec<f64>, DynamicsError> {
        let (world_T_base, q) = match self.with_root(q.len())? {
            true => self.robot.split_q(q).map_err(DynamicsError::from)?,
            false => (Pose::identity(), q),
        };
        let w = self.world_poses(&world_T_base, q)?;
        Ok((0..self.loops.len())
            .map(|k| {
                let th = self.loop_theta(k, &w);
                self.position_residual(k, &w, th)
                    .iter()
                    .fold(0.0f64, |m, x| m.max(x.abs()))
            })
            .collect())
    }

    /// A consistent state from a partial one: `q[j]`/`qd[j]` = `None` are unknown (dependent)
    /// tree coordinates, solved from the closures with the given ones fixed: Gauss-Newton (step
    /// limited to 0.5) on the position closure, with the unknown `q` and the loop joint
    /// coordinates as unknowns, then a linear solve of the velocity closure. The position solve
    /// follows the branch of the model's configuration at `q = 0` (assembled, as in SDFormat):
    /// the given `q` are moved from 0 to their values in steps of at most 0.1 with a Newton
    /// solve at each (continuation); if that fails, Newton starts from 0 for the unknown `q`.
    /// The closure rows are those of the dynamics (3 of a planar loop, 6 of a spatial one).
    ///
    /// Errors ([`DynamicsError::Loop`] naming the loop joint with the largest violation): the given
    /// values violate a closure by more than [`ASSEMBLY_TOL`], Newton does not converge (no
    /// assembly near the start), or the unknowns are not determined by the closures (more
    /// unknowns than independent closure rows).
    ///
    /// **Floating base.** `q`, `qd` have one entry per tree joint, or [`Robot::nq`] = 7 + n and
    /// [`Robot::nv`] = 6 + n with the root's first (Pinocchio's order: `q_root = [x, y, z, qx,
    /// qy, qz, qw]`, `q̇_root = [v; ω]` in the base frame). The root pose and twist are then
    /// given (every root entry `Some`; they are not solved): the tree coordinates are solved
    /// with the base there, and the result has the same layout. A loop to the world on a
    /// floating base needs the root's entries ([`DynamicsError::Loop`] naming it otherwise);
    /// loops between two bodies do not depend on the root pose and twist.
    ///
    /// [`Robot::nq`]: fgdyn_model::Robot::nq
    /// [`Robot::nv`]: fgdyn_model::Robot::nv
    pub fn assemble(
        &self,
        q: &[Option<f64>],
        qd: &[Option<f64>],
    ) -> Result<(Vec<f64>, Vec<f64>), DynamicsError> {
        let n = self.robot.dof();
        let with_root = self.with_root(q.len())?;
        let (oq, ov) = if with_root {
            (ROOT_NQ, ROOT_NV)
        } else {
            (0, 0)
        };
        if qd.len() != n + ov {
            return Err(DynamicsError::Length {
                what: "qd",
                got: qd.len(),
                expected: n + ov,
            });
        }
        // The root's pose and twist (given), then the tree's entries only.
        let (root_q, root_qd) = (&q[..oq], &qd[..ov]);
        let root_given = |v: &[Option<f64>], what: &str| -> Result<Vec<f64>, DynamicsError> {
            v.iter()
                .enumerate()
                .map(|(k, x)| {
                    x.ok_or_else(|| {
                        DynamicsError::Unsupported(format!(
                            "assemble: {what}[{k}] of the floating base's root joint is omitted: \
                             the root pose and twist must be given (they are not solved)"
                        ))
                    })
                })
                .collect()
        };
        let (root_q, root_qd) = (root_given(root_q, "q")?, root_given(root_qd, "qd")?);
        let (world_T_base, v0) = match with_root {
            true => (
                floating::pose_from_q("q", &root_q).map_err(DynamicsError::from)?,
                floating::twist_from_v(&root_qd),
            ),
            false => (Pose::identity(), Twist::zeros()),
        };
        let (q, qd) = (&q[oq..], &qd[ov..]);
        let nl = self.loops.len();
        let rows: usize = self.loops.iter().map(|l| l.rows.sel.len()).sum();
        let unknown_q: Vec<usize> = (0..n).filter(|&j| q[j].is_none()).collect();
        let movable: Vec<usize> = (0..nl).filter(|&k| self.loops[k].spec.movable()).collect();
        let cols = unknown_q.len() + movable.len();
        let names = |idx: &[usize]| -> String {
            idx.iter()
                .map(|&j| self.robot.joints[j].name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let loop_err = |k: usize, why: String| DynamicsError::Loop {
            name: self.loops[k].spec.name.clone(),
            why,
        };
        // Unknowns x = [q_unknown; θ_movable].
        let mut qv: Vec<f64> = q.iter().map(|x| x.unwrap_or(0.0)).collect();
        let w0 = self.world_poses(&world_T_base, &qv)?;
        let mut theta: Vec<f64> = (0..nl).map(|k| self.loop_theta(k, &w0)).collect();
        let residual = |qv: &[f64], theta: &[f64]| -> Result<Vec<f64>, DynamicsError> {
            let w = self.world_poses(&world_T_base, qv)?;
            let mut r = Vec::with_capacity(rows);
            for (k, &th) in theta.iter().enumerate() {
                r.extend(self.position_residual(k, &w, th));
            }
            Ok(r)
        };
        let per_loop = |r: &[f64]| -> Vec<f64> {
            let mut out = Vec::with_capacity(nl);
            let mut o = 0;
            for l in &self.loops {
                let m = r[o..o + l.rows.sel.len()]
                    .iter()
                    .fold(0.0f64, |m, x| m.max(x.abs()));
                out.push(m);
                o += l.rows.sel.len();
            }
            out
        };
        let worst = |v: &[f64]| -> (usize, f64) {
            v.iter().enumerate().fold(
                (0, 0.0f64),
                |(bk, bm), (k, &m)| if m > bm { (k, m) } else { (bk, bm) },
            )
        };
        #[derive(PartialEq)]
        enum Newton {
            Converged,
            Failed,
            Singular,
        }
        // Gauss-Newton on the unknown q and θ, from (qv, theta); step limited to 0.5.
        let newton =
            |qv: &mut [f64], theta: &mut [f64]| -> Result<(Newton, Vec<f64>), DynamicsError> {
                let h = 1e-7;
                let mut r = residual(qv, theta)?;
                let mut converged = false;
                for _ in 0..100 {
                    let norm = r.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                    if norm < 1e-14 {
                        converged = true;
                        break;
                    }
                    // Central-difference Jacobian, row-major rows × cols.
                    let mut jac = vec![0.0; rows * cols];
                    for c in 0..cols {
                        let (mut qp, mut tp) = (qv.to_vec(), theta.to_vec());
                        let (mut qm, mut tm) = (qv.to_vec(), theta.to_vec());
                        if c < unknown_q.len() {
                            qp[unknown_q[c]] += h;
                            qm[unknown_q[c]] -= h;
                        } else {
                            tp[movable[c - unknown_q.len()]] += h;
                            tm[movable[c - unknown_q.len()]] -= h;
                        }
                        let (rp, rm) = (residual(&qp, &tp)?, residual(&qm, &tm)?);
                        for i in 0..rows {
                            jac[i * cols + c] = (rp[i] - rm[i]) / (2.0 * h);
                        }
                    }
                    let neg: Vec<f64> = r.iter().map(|x| -x).collect();
                    let Some(mut dx) = dense_solve(&jac, &neg, rows, cols) else {
                        return Ok((Newton::Singular, r));
                    };
                    let step = dx.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                    if step > 0.5 {
                        dx.iter_mut().for_each(|x| *x *= 0.5 / step);
                    }
                    for (c, d) in dx.iter().enumerate() {
                        if c < unknown_q.len() {
                            qv[unknown_q[c]] += d;
                        } else {
                            theta[movable[c - unknown_q.len()]] += d;
                        }
                    }
                    let r_new = residual(qv, theta)?;
                    if step < 1e-15 {
                        converged = r_new.iter().all(|x| x.abs() <= ASSEMBLY_TOL);
                        r = r_new;
                        break;
                    }
                    r = r_new;
                }
                converged = converged || r.iter().all(|x| x.abs() <= 1e-12);
                Ok((
                    if converged {
                        Newton::Converged
                    } else {
                        Newton::Failed
                    },
                    r,
                ))
            };
        let r;
        if cols > 0 && nl > 0 {
            // Continuation: move the given q from 0 (the model's assembled configuration) to
            // their values in steps of at most 0.1, Newton at each step, so that the assembly
            // stays on the branch of q = 0; if that fails, Newton straight from the start.
            let target = qv.clone();
            let theta0 = theta.clone();
            let reach = target.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let steps = ((reach / 0.1).ceil() as usize).clamp(1, 1000);
            let mut status = Newton::Failed;
            let mut rr = Vec::new();
            if steps > 1 && !unknown_q.is_empty() {
                qv.iter_mut().for_each(|x| *x = 0.0);
                let w = self.world_poses(&world_T_base, &qv)?;
                theta = (0..nl).map(|k| self.loop_theta(k, &w)).collect();
                for step in 1..=steps {
                    let s = step as f64 / steps as f64;
                    for j in 0..n {
                        if q[j].is_some() {
                            qv[j] = target[j] * s;
                        }
                    }
                    (status, rr) = newton(&mut qv, &mut theta)?;
                    if status != Newton::Converged {
                        break;
                    }
                }
            }
            if status != Newton::Converged {
                qv.copy_from_slice(&target);
                theta.copy_from_slice(&theta0);
                (status, rr) = newton(&mut qv, &mut theta)?;
            }
            r = rr;
            if status == Newton::Singular && !unknown_q.is_empty() {
                let (k, _) = worst(&per_loop(&r));
                return Err(loop_err(
                    k,
                    format!(
                        "cannot assemble the state: the omitted q ({}) are not determined by \
                         the loop closures ({rows} closure rows, {cols} unknowns with the loop \
                         joint coordinates; singular closure Jacobian)",
                        names(&unknown_q)
                    ),
                ));
            }
            let converged = status == Newton::Converged;
            let (k, m) = worst(&per_loop(&r));
            if (!converged || m > ASSEMBLY_TOL) && unknown_q.is_empty() {
                return Err(loop_err(
                    k,
                    format!("the given q violate the loop closure by {m:.3e} (> {ASSEMBLY_TOL:e})"),
                ));
            }
            if !converged || m > ASSEMBLY_TOL {
                return Err(loop_err(
                    k,
                    format!(
                        "cannot assemble the state: Newton on the omitted q ({}) ends with a \
                         closure violation of {m:.3e} (> {ASSEMBLY_TOL:e}); the given q admit no \
                         assembly near the start",
                        names(&unknown_q)
                    ),
                ));
            }
        } else {
            let w = self.world_poses(&world_T_base, &qv)?;
            let (k, m) = worst(
                &(0..nl)
                    .map(|k| {
                        self.position_residual(k, &w, theta[k])
                            .iter()
                            .fold(0.0f64, |m, x| m.max(x.abs()))
                    })
                    .collect::<Vec<_>>(),
            );
            if m > ASSEMBLY_TOL {
                return Err(loop_err(
                    k,
                    format!("the given q violate the loop closure by {m:.3e} (> {ASSEMBLY_TOL:e})"),
                ));
            }
        }
        // Velocity: linear in [qd_unknown; θ̇_movable].
        let w = self.world_poses(&world_T_base, &qv)?;
        let unknown_qd: Vec<usize> = (0..n).filter(|&j| qd[j].is_none()).collect();
        let vcols = unknown_qd.len() + movable.len();
        let vres = |qdv: &[f64], thd: &[f64], v0: &Twist| -> Vec<f64> {
            let tw = self.body_twists(&qv, qdv, v0);
            let mut r = Vec::with_capacity(rows);
            for (k, &th) in thd.iter().enumerate() {
                r.extend(self.velocity_residual(k, &w, &tw, th));
            }
            r
        };
        let mut qdv: Vec<f64> = qd.iter().map(|x| x.unwrap_or(0.0)).collect();
        let mut thd = vec![0.0; nl];
        let b = vres(&qdv, &thd, &v0);
        if vcols > 0 && nl > 0 {
            let mut jac = vec![0.0; rows * vcols];
            for c in 0..vcols {
                let (mut qe, mut te) = (vec![0.0; n], vec![0.0; nl]);
                if c < unknown_qd.len() {
                    qe[unknown_qd[c]] = 1.0;
                } else {
                    te[movable[c - unknown_qd.len()]] = 1.0;
                }
                // A column of the linear map: the base twist does not enter it.
                let col = vres(&qe, &te, &Twist::zeros());
                for i in 0..rows {
                    jac[i * vcols + c] = col[i];
                }
            }
            let neg: Vec<f64> = b.iter().map(|x| -x).collect();
            let Some(x) = dense_solve(&jac, &neg, rows, vcols) else {
                let (k, _) = worst(&per_loop(&b));
                return Err(loop_err(
                    k,
                    format!(
                        "cannot assemble the state: the omitted qd ({}) are not determined by \
                         the loop closures (singular closure Jacobian)",
                        names(&unknown_qd)
                    ),
                ));
            };
            for (c, d) in x.iter().enumerate() {
                if c < unknown_qd.len() {
                    qdv[unknown_qd[c]] = *d;
                } else {
                    thd[movable[c - unknown_qd.len()]] = *d;
                }
            }
        }
        let (k, m) = worst(&per_loop(&vres(&qdv, &thd, &v0)));
        if m > ASSEMBLY_TOL {
            return Err(loop_err(
                k,
                format!("the given qd violate the loop closure by {m:.3e} (> {ASSEMBLY_TOL:e})"),
            ));
        }
        Ok(match with_root {
            true => (
                root_q.into_iter().chain(qv).collect(),
                root_qd.into_iter().chain(qdv).collect(),
            ),
            false => (qv, qdv),
        })
    }
}
