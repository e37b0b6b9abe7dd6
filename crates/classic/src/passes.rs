//! What every algorithm shares: the input and output checks, the joint-kind shortcuts
//! (`Sᵀ f`, `I S`), gravity as the base's acceleration and the kinematics pass of eq. (4).

use crate::{ClassicError, Data, Gravity};
use fgdyn_model::{JointMotion, QueryError, Robot};
use fgdyn_spatial::{ad_mul, ArticulatedInertia, Twist, Vec6, Wrench};

/// Joint-kind shortcuts of the algorithms (`Sᵀ f`, `I S` for axis-aligned joints).
pub(crate) trait MotionOps {
    fn dot(self, s: &Vec6, f: &Vec6) -> f64;
    fn inertia_column(self, i: &ArticulatedInertia, s: &Vec6) -> Vec6;
}

impl MotionOps for JointMotion {
    /// `Sᵀ f` for the joint's screw axis `S`.
    #[inline(always)]
    fn dot(self, s: &Vec6, f: &Vec6) -> f64 {
        match self {
            JointMotion::RevoluteAxis { k, sign } => sign * f[k],
            _ => s.dot(f),
        }
    }
    /// `I S` for the joint's screw axis `S`: a signed column of `I` for an axis-aligned joint.
    #[inline(always)]
    fn inertia_column(self, i: &ArticulatedInertia, s: &Vec6) -> Vec6 {
        match self {
            JointMotion::RevoluteAxis { k, sign } => Vec6::new(
                sign * i.aa[(0, k)],
                sign * i.aa[(1, k)],
                sign * i.aa[(2, k)],
                sign * i.al[(k, 0)],
                sign * i.al[(k, 1)],
                sign * i.al[(k, 2)],
            ),
            _ => i.mul_twist(s),
        }
    }
}

/// Every entry finite; no early exit, so the loop vectorises.
#[inline]
pub(crate) fn all_finite(v: &[f64]) -> bool {
    v.iter().fold(true, |ok, x| ok & x.is_finite())
}

/// [`Robot::check_vector`] with a fast path for the valid case.
#[inline]
pub(crate) fn check_vector(robot: &Robot, what: &str, v: &[f64]) -> Result<(), QueryError> {
    if v.len() == robot.dof() && fgdyn_model::all_in_range(v) {
        return Ok(());
    }
    robot.check_vector(what, v)
}

pub(crate) fn check_inputs(
    robot: &Robot,
    vectors: &[(&str, &[f64])],
    ext: Option<&[Wrench]>,
) -> Result<(), ClassicError> {
    check_fixed(robot)?;
    for (what, v) in vectors {
        check_vector(robot, what, v)?;
    }
    if let Some(e) = ext {
        if e.len() != robot.dof() {
            return Err(ClassicError::WrenchCount {
                got: e.len(),
                expected: robot.dof(),
            });
        }
    }
    Ok(())
}

/// The fixed-base algorithms refuse a floating-base robot.
#[inline]
pub(crate) fn check_fixed(robot: &Robot) -> Result<(), ClassicError> {
    match robot.floating_base {
        None => Ok(()),
        Some(_) => Err(ClassicError::FloatingBase {
            robot: robot.name.clone(),
        }),
    }
}

pub(crate) fn check_output(
    robot: &Robot,
    what: &'static str,
    v: &[f64],
) -> Result<(), ClassicError> {
    if all_finite(v) {
        return Ok(());
    }
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(j) => Err(ClassicError::Overflow {
            what,
            joint: robot.joints[j].name.clone(),
            value: v[j],
        }),
    }
}

/// The base's twist acceleration that stands in for gravity: `V̇_0 = [0; −g]`.
#[inline]
pub(crate) fn base_accel(gravity: &Gravity) -> Twist {
    Twist::new(0.0, 0.0, 0.0, -gravity.0.x, -gravity.0.y, -gravity.0.z)
}

/// Pass shared by every algorithm: `parent_T_body(q)` and the twists by eq. (4),
/// `V_i = Ad(T_{i,p}) V_p + A_i q̇_i`, and `c_i = ad(V_i) A_i q̇_i`. `base_twist`: the twist of a
/// floating base (`None`: the base is fixed, its twist zero).
pub(crate) fn kinematics_pass(
    robot: &Robot,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    base_twist: Option<&Twist>,
) {
    for (i, joint) in robot.joints.iter().enumerate() {
        let parent_T_body = robot.joint_transform(i, q[i]);
        let joint_twist = joint.screw_axis * qd[i];
        let twist = match joint.parent {
            None => match base_twist {
                None => joint_twist,
                Some(b) => parent_T_body.inv_act_twist(b) + joint_twist,
            },
            Some(p) => parent_T_body.inv_act_twist(&data.twist[p]) + joint_twist,
        };
        data.bias_accel[i] = ad_mul(&twist, &joint_twist);
        data.twist[i] = twist;
        data.parent_T_body[i] = parent_T_body;
    }
}

pub(crate) fn check_output_len(robot: &Robot, what: &str, len: usize) -> Result<(), ClassicError> {
    if len != robot.dof() {
        return Err(ClassicError::Input(QueryError::Length {
            what: format!("{what} (output)"),
            got: len,
            expected: robot.dof(),
        }));
    }
    Ok(())
}
