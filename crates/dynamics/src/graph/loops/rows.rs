//! The closure rows of a loop (`S`, in the loop joint frame `C`) and their complement `S⊥` (the
//! planar wrench factor): all 6 (spatial), the 3 of a planar loop (detected from the joint
//! axes, or a given normal), or the 3 translational rows of a point closure.

use super::{LoopSpec, PlaneMode};
use crate::DynamicsError;
use fgdyn_model::Robot;
use fgdyn_spatial::{Mat3, Pose, Vec3, Vec6};

/// The closure rows of one loop: `S` (rows × 6, in `C`) and its complement `S⊥` (the planar
/// wrench factor), from the loop's [`PlaneMode`].
#[derive(Clone, Debug)]
pub(crate) struct ClosureRows {
    pub(crate) sel: Vec<Vec6>,
    pub(crate) perp: Vec<Vec6>,
    /// Plane normal in world axes, if planar.
    pub(crate) normal: Option<Vec3>,
    /// For a loop given the full 6-row closure although its axes make it planar: the normal
    /// (for the error message of the rank-deficient solve).
    pub(crate) planar_but_spatial: Option<Vec3>,
}

/// Joint axes (world, at q = 0) of the loop through loop joint `spec`: the tree joints on the
/// two paths to the common ancestor, plus the loop joint itself. (revolute?, axis)
fn loop_axes(robot: &Robot, spec: &LoopSpec, world_T_body: &[Pose]) -> Vec<(bool, Vec3)> {
    let path = |mut b: Option<usize>| {
        let mut v = Vec::new();
        while let Some(i) = b {
            v.push(i);
            b = robot.joints[i].parent;
        }
        v
    };
    let (pa, pb) = (path(spec.parent), path(spec.child));
    let mut out = Vec::new();
    for &i in pa
        .iter()
        .filter(|i| !pb.contains(i))
        .chain(pb.iter().filter(|i| !pa.contains(i)))
    {
        let j = &robot.joints[i];
        out.push((j.kind.is_revolute(), world_T_body[i].rot * j.axis));
    }
    if spec.movable() {
        let w_R_a = spec
            .parent
            .map_or(Mat3::identity(), |a| world_T_body[a].rot);
        let s = spec.screw_axis;
        let (w, v) = (Vec3::new(s[0], s[1], s[2]), Vec3::new(s[3], s[4], s[5]));
        let rot = w_R_a * spec.parent_T_joint.rot;
        if w.norm() > 1e-12 {
            out.push((true, rot * w));
        } else {
            out.push((false, rot * v));
        }
    }
    out
}

/// How far (sine of the angle) a loop's joint axes may be from a user-given plane normal
/// ([`PlaneMode::Normal`]); detection ([`PlaneMode::Auto`]) asks for 1e-9.
pub const PLANE_OVERRIDE_TOL: f64 = 1e-6;

/// The plane normal (world) of a planar loop, if all revolute axes are parallel and all
/// prismatic axes perpendicular to them.
fn detect_plane(axes: &[(bool, Vec3)]) -> Option<Vec3> {
    let n = axes.iter().find(|(r, _)| *r)?.1.normalize();
    let ok = axes.iter().all(|(r, a)| {
        let a = a.normalize();
        if *r {
            a.cross(&n).norm() < 1e-9
        } else {
            a.dot(&n).abs() < 1e-9
        }
    });
    ok.then_some(n)
}

fn unit_perp(n: &Vec3) -> (Vec3, Vec3) {
    let t = if n.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let e1 = n.cross(&t).normalize();
    let e2 = n.cross(&e1);
    (e1, e2)
}

pub(crate) fn row(ang: Vec3, lin: Vec3) -> Vec6 {
    Vec6::new(ang.x, ang.y, ang.z, lin.x, lin.y, lin.z)
}

/// Checks the loop specs against the robot and chooses every loop's closure rows.
pub(crate) fn closure_rows(
    robot: &Robot,
    loops: &[LoopSpec],
) -> Result<Vec<ClosureRows>, DynamicsError> {
    let n = robot.dof();
    for l in loops {
        for b in [l.parent, l.child].into_iter().flatten() {
            if b >= n {
                return Err(DynamicsError::Loop {
                    name: l.name.clone(),
                    why: format!("body index {b} out of range"),
                });
            }
        }
        if l.parent == l.child {
            return Err(DynamicsError::Loop {
                name: l.name.clone(),
                why: "both sides on the same body".into(),
            });
        }
    }
    let zeros = vec![0.0; n];
    let world_T_body0 = robot
        .forward_kinematics(&zeros)
        .map_err(DynamicsError::from)?;
    // Closure rows.
    let mut rows_info = Vec::new();
    for l in loops {
        if l.plane == PlaneMode::Point {
            let z = Vec3::zeros();
            let e = |k: usize| Vec3::ith(k, 1.0);
            // Its wrench variable is the force alone (3): no planar wrench factor.
            rows_info.push(ClosureRows {
                sel: (0..3).map(|k| row(z, e(k))).collect(),
                perp: Vec::new(),
                normal: None,
                planar_but_spatial: None,
            });
            continue;
        }
        // With a floating base a loop to the world runs through its 6 DoF: never planar.
        let to_world = l.parent.is_none() || l.child.is_none();
        let detected = match robot.floating_base.is_some() && to_world {
            true => None,
            false => detect_plane(&loop_axes(robot, l, &world_T_body0)),
        };
        let normal = match l.plane {
            PlaneMode::Spatial | PlaneMode::Point => None,
            PlaneMode::Normal(nw) => {
                if nw.norm() < 1e-12 {
                    return Err(DynamicsError::Loop {
                        name: l.name.clone(),
                        why: "zero plane normal".into(),
                    });
                }
                let nw = nw.normalize();
                // The normal must be the loop's plane: revolute axes along it, prismatic
                // ones across it, to PLANE_OVERRIDE_TOL (looser than detection's 1e-9, for
                // files rounded to a few digits) — otherwise the planar rows are wrong.
                let off = (loop_axes(robot, l, &world_T_body0).iter())
                    .map(|(rev, a)| {
                        let a = a.normalize();
                        if *rev {
                            a.cross(&nw).norm()
                        } else {
                            a.dot(&nw).abs()
                        }
                    })
                    .fold(0.0f64, f64::max);
                if off > PLANE_OVERRIDE_TOL {
                    return Err(DynamicsError::Loop {
                        name: l.name.clone(),
                        why: format!(
                            "the given plane normal [{:.6}, {:.6}, {:.6}] is not the plane of \
                             the loop: a joint axis is {off:.3e} (sine of the angle) off \
                             (> {PLANE_OVERRIDE_TOL:.0e}); revolute axes must be along the \
                             normal, prismatic ones across it",
                            nw.x, nw.y, nw.z
                        ),
                    });
                }
                Some(nw)
            }
            PlaneMode::Auto => detected,
        };
        let (sel, perp) = match normal {
            None => {
                let sel: Vec<Vec6> = (0..6).map(|k| Vec6::ith(k, 1.0)).collect();
                (sel, Vec::new())
            }
            Some(nw) => {
                // Normal in C (constant for a planar mechanism; taken at q = 0).
                let w_R_b = l.child.map_or(Mat3::identity(), |b| world_T_body0[b].rot);
                let nc = (w_R_b * l.child_T_joint.rot).transpose() * nw;
                let (e1, e2) = unit_perp(&nc);
                let z = Vec3::zeros();
                (
                    vec![row(nc, z), row(z, e1), row(z, e2)],
                    vec![row(e1, z), row(e2, z), row(z, nc)],
                )
            }
        };
        let hint = if l.plane == PlaneMode::Spatial {
            detected
        } else {
            None
        };
        rows_info.push(ClosureRows {
            sel,
            perp,
            normal,
            planar_but_spatial: hint,
        });
    }
    Ok(rows_info)
}
