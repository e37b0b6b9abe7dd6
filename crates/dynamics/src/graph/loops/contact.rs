//! Rigid contacts as loops: a contact is a fixed loop joint from the world onto the contact
//! link's body ([`LoopSpec::contact`]); with every acceleration given its closure rows are left
//! out of the graph and the given motion is checked after the solve.

use super::{LoopSpec, PlaneMode};
use crate::{DynamicsError, DynamicsGraph, Output};
use fgdyn_model::Robot;
use fgdyn_spatial::{Pose, Vec3, Vec6};

/// How far a contact's acceleration may be from 0 when every q̈ is given (relative, see
/// `DynamicsGraph::with_contacts`; the value of `fgdyn_classic::CONTACT_ACCEL_TOL`).
pub const CONTACT_ACCEL_TOL: f64 = 1e-8;

impl LoopSpec {
    /// A rigid contact of `robot` as a fixed loop joint from the world (parent side) onto the
    /// contact link's body (child side, `C` = the link frame): 6d = the link frame's spatial
    /// acceleration held (6 rows, `Floop` the wrench [moment; force] the world applies about the
    /// link origin in link axes), point = its origin's classical acceleration held
    /// ([`PlaneMode::Point`], `Floop` a force). A contact on the floating base body itself is
    /// not supported yet.
    pub fn contact(
        robot: &Robot,
        contact: &fgdyn_model::Contact,
    ) -> Result<LoopSpec, DynamicsError> {
        if contact.body >= robot.dof() {
            let why = match robot.floating_base {
                Some(_) => "a contact on the floating base body itself is not supported yet",
                None => "the link is fixed to the world",
            };
            return Err(DynamicsError::Unsupported(format!(
                "contact at link \"{}\": {why}",
                contact.link
            )));
        }
        Ok(LoopSpec {
            name: format!("contact {}", contact.link),
            parent: None,
            parent_T_joint: Pose::identity(),
            child: Some(contact.body),
            child_T_joint: contact.body_T_link,
            screw_axis: Vec6::zeros(),
            plane: match contact.kind {
                fgdyn_model::ContactKind::Point => PlaneMode::Point,
                fgdyn_model::ContactKind::SixD => PlaneMode::Spatial,
            },
        })
    }

    /// Whether it holds a body to the world without a joint coordinate (a rigid contact).
    pub fn is_world_fixed(&self) -> bool {
        !self.movable() && (self.parent.is_none() || self.child.is_none())
    }
}

impl DynamicsGraph {
    /// With every acceleration given, a world-fixed loop's (a contact's) closure rows are left
    /// out of the graph; this checks after the solve that the given motion holds it: its
    /// acceleration at `C` (classical for a point) vanishes to [`CONTACT_ACCEL_TOL`] relative
    /// to `max(1, |Ad(C_T_b) V̇_b|∞, |ω × v|∞)`, else an error naming it (never a silent
    /// answer for an impossible motion).
    pub(crate) fn check_dropped_closures(&self, out: &Output) -> Result<(), DynamicsError> {
        for l in self.loops.iter().filter(|l| l.closure.is_none()) {
            let s = &l.spec;
            let (b, sign, b_T_C) = match (s.child, s.parent) {
                (Some(b), _) => (b, 1.0, s.child_T_joint),
                (None, Some(a)) => (a, -1.0, s.parent_T_joint),
                (None, None) => continue,
            };
            let C_T_b = b_T_C.inverse();
            let a = C_T_b.act_twist(&out.twist_accel[b]) * sign;
            let v = C_T_b.act_twist(&out.twist[b]);
            let mut r = a;
            let mut scale = 1f64.max(a.amax());
            if s.plane == PlaneMode::Point {
                let c = Vec3::new(v[0], v[1], v[2]).cross(&Vec3::new(v[3], v[4], v[5])) * sign;
                r += Vec6::new(0.0, 0.0, 0.0, c.x, c.y, c.z);
                scale = scale.max(c.amax());
            }
            let residual = (l.rows.sel.iter())
                .map(|row| row.dot(&r).abs())
                .fold(0.0f64, f64::max);
            if residual > CONTACT_ACCEL_TOL * scale || !residual.is_finite() {
                return Err(DynamicsError::Loop {
                    name: s.name.clone(),
                    why: format!(
                        "the given qdd is not consistent with it: its acceleration is \
                         {residual:.3e}, not 0 (give a qdd that holds it)"
                    ),
                });
            }
        }
        Ok(())
    }
}
