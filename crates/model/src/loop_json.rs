//! Loop descriptions: a URDF (a kinematic tree) plus a small JSON file naming the joints that
//! close kinematic loops, turned into [`crate::Robot::loop_joints`] exactly like the SDFormat
//! reader's (see [`crate::LoopJoint`]). Entry points: [`crate::Robot::with_loops_file`] and
//! [`crate::Robot::with_loops_str`].
//!
//! # The JSON form
//!
//! One object (the form of `tests/reference/models/fourbar_loop.json`):
//!
//! ```json
//! {"closure": {"name": "jC", "type": "revolute_y",
//!              "body1": "coupler", "point1": [2.0, 0, 0],
//!              "body2": "rocker",  "point2": [1.5, 0, 0]},
//!  "tree_joints": ["jA", "jB", "jD"],
//!  "actuated": ["jA"]}
//! ```
//!
//! | field | required | meaning |
//! |---|---|---|
//! | `closure` | one of the two | one loop-closing joint (an object, below) |
//! | `closures` | one of the two | several, a non-empty array of such objects (in this order in `loop_joints`) |
//! | `tree_joints` | no | the model's tree joints, as a check: every movable joint of the model must be listed, and every name must be a joint of the tree (fixed joints may be listed too) |
//! | `actuated` | no | movable tree joints that are actuated; every movable tree joint **not** listed becomes passive: its effort limit is set to 0 (a joint without limits gets limits `±∞`, effort 0, velocity `∞`). A listed joint whose effort limit is already 0 is an error |
//! | `mechanism`, `plane`, `lengths`, `masses`, `assembly_abs_angles_rad`, `description`, `comment` | no | documentation, ignored |
//!
//! Any other field is an error, so a misspelt `actuated` is not ignored without notice. Passive
//! means effort 0 as for the URDF and SDFormat readers' limits: this is what
//! `LoopProblem::inverse_from_limits` of `fgdyn-dynamics` reads.
//!
//! A closure object has exactly these fields:
//!
//! | field | meaning |
//! |---|---|
//! | `name` | the loop joint's name; it must differ from every joint of the model and every other closure |
//! | `type` | `revolute_x`, `revolute_y`, `revolute_z`, `prismatic_x`, `prismatic_y`, `prismatic_z` (the axis is the named axis of `body1`'s link frame), `revolute` or `prismatic` with `axis`, or `fixed` |
//! | `axis` | only with type `revolute` or `prismatic`: `[x, y, z]` in `body1`'s link frame, not zero (normalised) |
//! | `body1`, `point1` | the parent side: a link of the model and a point `[x, y, z]` in its link frame |
//! | `body2`, `point2` | the child side: a link of the model and a point `[x, y, z]` in its link frame |
//!
//! Either body may be the root link or a link fixed to it (the world), but not both, and the
//! two must not be parts of one rigid body. Numbers must be finite.
//!
//! # The loop joint it gives
//!
//! As the SDFormat reader builds a loop joint whose `<pose>` is in its child link (SDFormat's
//! default): the joint frame on the child side is at `point2` with `body2`'s link orientation
//! (`child_link_T_joint = (I, point2)`), and the model's configuration q = 0 is the assembled
//! one, where the joint coordinate θ is 0. There `point1` and `point2` must coincide (to 1e-6,
//! else an error giving the gap), and the parent side's frame is at `point1`, oriented like the
//! child side's (`parent_link_T_joint = (link1_R_link2, point1)` at q = 0). The axis, given in
//! `body1`'s link frame, is expressed in that joint frame. The loop joint has no limits. So
//! `fourbar_tree.urdf` + `fourbar_loop.json` give `fourbar.sdf`'s loop joint `jC`.
//!
//! `LoopSpec::point_closure` of `fgdyn-dynamics` builds the same closure with the other frame
//! orientation (`body1`'s at `point1`): both frames turned by one rotation about the joint
//! axis, which changes neither θ, θ̇, the constraint nor the loop wrench in world axes.
//!
//! Every error ([`ModelError::Json`] for text that is not JSON, [`ModelError::LoopDescription`]
//! otherwise) names the file, the closure or field, and the problem.

use crate::build::unit_axis;
use crate::{excerpt, JointKind, Limits, LinkFrame, LoopJoint, ModelError, RawJointKind, Robot};
use fgdyn_spatial::{screw_axis, Pose, Vec3, Vec6};
use serde_json::{Map, Value};
use std::collections::HashSet;

/// How far apart (m) `point1` and `point2` may be at q = 0.
pub const ASSEMBLY_GAP_TOL: f64 = 1e-6;

/// Fields of the top-level object that are read.
const FIELDS: [&str; 4] = ["closure", "closures", "tree_joints", "actuated"];
/// Fields of the top-level object that are documentation only.
const DOC_FIELDS: [&str; 7] = [
    "mechanism",
    "plane",
    "lengths",
    "masses",
    "assembly_abs_angles_rad",
    "description",
    "comment",
];
/// Fields of a closure object.
const CLOSURE_FIELDS: [&str; 7] = ["name", "type", "axis", "body1", "point1", "body2", "point2"];
/// The typed joint kinds.
const TYPES: &str = "revolute_x, revolute_y, revolute_z, prismatic_x, prismatic_y, prismatic_z, \
                     fixed, or revolute/prismatic with \"axis\"";

/// Errors of one file.
struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn err(&self, element: impl Into<String>, problem: impl Into<String>) -> ModelError {
        ModelError::LoopDescription {
            file: self.file.to_string(),
            element: element.into(),
            problem: problem.into(),
        }
    }

    /// A required string field of `obj`.
    fn string<'v>(
        &self,
        obj: &'v Map<String, Value>,
        element: &str,
        field: &str,
    ) -> Result<&'v str, ModelError> {
        match obj.get(field) {
            None | Some(Value::Null) => Err(self.err(element, format!("has no \"{field}\""))),
            Some(Value::String(s)) => Ok(s),
            Some(other) => Err(self.err(
                element,
                format!("\"{field}\" must be a string, got {}", shown(other)),
            )),
        }
    }

    /// A required `[x, y, z]` field of `obj`.
    fn vec3(
        &self,
        obj: &Map<String, Value>,
        element: &str,
        field: &str,
    ) -> Result<Vec3, ModelError> {
        let v = match obj.get(field) {
            None | Some(Value::Null) => {
                return Err(self.err(element, format!("has no \"{field}\" ([x, y, z])")))
            }
            Some(v) => v,
        };
        let Value::Array(items) = v else {
            return Err(self.err(
                element,
                format!("\"{field}\" must be an array [x, y, z], got {}", shown(v)),
            ));
        };
        if items.len() != 3 {
            return Err(self.err(
                element,
                format!(
                    "\"{field}\" must hold 3 numbers [x, y, z], it holds {}",
                    items.len()
                ),
            ));
        }
        let mut out = [0.0; 3];
        for (k, x) in items.iter().enumerate() {
            out[k] = match x.as_f64() {
                Some(f) if f.is_finite() => f,
                Some(f) => {
                    return Err(self.err(element, format!("{field}[{k}] is not finite: {f}")))
                }
                None => {
                    return Err(self.err(
                        element,
                        format!("{field}[{k}] must be a number, got {}", shown(x)),
                    ))
                }
            };
        }
        Ok(Vec3::new(out[0], out[1], out[2]))
    }

    /// An optional array of distinct names.
    fn names<'v>(
        &self,
        obj: &'v Map<String, Value>,
        field: &str,
    ) -> Result<Option<Vec<&'v str>>, ModelError> {
        let v = match obj.get(field) {
            None | Some(Value::Null) => return Ok(None),
            Some(v) => v,
        };
        let Value::Array(items) = v else {
            return Err(self.err(
                format!("\"{field}\""),
                format!("must be an array of joint names, got {}", shown(v)),
            ));
        };
        let mut out: Vec<&str> = Vec::with_capacity(items.len());
        for (k, x) in items.iter().enumerate() {
            let Value::String(s) = x else {
                return Err(self.err(
                    format!("\"{field}\"[{k}]"),
                    format!("must be a joint name (a string), got {}", shown(x)),
                ));
            };
            if out.contains(&s.as_str()) {
                return Err(self.err(
                    format!("\"{field}\"[{k}]"),
                    format!("joint \"{s}\" is listed twice"),
                ));
            }
            out.push(s);
        }
        Ok(Some(out))
    }
}

/// A JSON value for messages, shortened.
fn shown(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 40 {
        format!("{}...", s.chars().take(40).collect::<String>())
    } else {
        s
    }
}

/// Joint kind and axis (in body1's link frame, unit) from `type` and `axis`.
fn kind_and_axis(
    ctx: &Ctx,
    obj: &Map<String, Value>,
    element: &str,
) -> Result<(RawJointKind, Vec3), ModelError> {
    let ty = ctx.string(obj, element, "type")?;
    let given_axis = !matches!(obj.get("axis"), None | Some(Value::Null));
    let (kind, unit) = match ty {
        "fixed" => (RawJointKind::Fixed, None),
        "revolute" => (RawJointKind::Movable(JointKind::Revolute), None),
        "prismatic" => (RawJointKind::Movable(JointKind::Prismatic), None),
        t => {
            let (kind, axis) = match t.split_once('_') {
                Some(("revolute", a)) => (JointKind::Revolute, a),
                Some(("prismatic", a)) => (JointKind::Prismatic, a),
                _ => (JointKind::Revolute, ""),
            };
            let unit = match axis {
                "x" => Vec3::x(),
                "y" => Vec3::y(),
                "z" => Vec3::z(),
                _ => {
                    return Err(ctx.err(
                        element,
                        format!("unknown type \"{}\" (expected {TYPES})", excerpt(t)),
                    ))
                }
            };
            (RawJointKind::Movable(kind), Some(unit))
        }
    };
    match (kind, unit, given_axis) {
        (RawJointKind::Fixed, _, false) => Ok((kind, Vec3::zeros())),
        (RawJointKind::Fixed, _, true) => {
            Err(ctx.err(element, "\"axis\" is given, but a fixed joint has no axis"))
        }
        (_, Some(unit), false) => Ok((kind, unit)),
        (_, Some(_), true) => Err(ctx.err(
            element,
            format!(
                "\"axis\" goes with type \"revolute\" or \"prismatic\"; type \"{ty}\" already \
                 names the axis"
            ),
        )),
        (_, None, false) => Err(ctx.err(
            element,
            format!("type \"{ty}\" needs \"axis\": [x, y, z] (or use {ty}_x, {ty}_y or {ty}_z)"),
        )),
        (_, None, true) => {
            let a = ctx.vec3(obj, element, "axis")?;
            let unit = unit_axis(&a).ok_or_else(|| {
                ctx.err(
                    element,
                    format!("\"axis\" [{}, {}, {}] is zero", a.x, a.y, a.z),
                )
            })?;
            Ok((kind, unit))
        }
    }
}

/// A link of the robot by name, for `field` of closure `element`.
fn link<'r>(
    ctx: &Ctx,
    robot: &'r Robot,
    element: &str,
    field: &str,
    name: &str,
) -> Result<&'r LinkFrame, ModelError> {
    robot.link(name).map_err(|_| {
        let names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        ctx.err(
            element,
            format!(
                "{field}: robot \"{}\" has no link named \"{name}\" (links: {}; the root link, \
                 fixed to the world, is \"{}\")",
                robot.name,
                names.join(", "),
                robot.root_link
            ),
        )
    })
}

/// One closure object to a [`LoopJoint`] (see the module docs), with `world_T_body` at q = 0.
fn closure(
    ctx: &Ctx,
    robot: &Robot,
    world_T_body: &[Pose],
    v: &Value,
    element: &str,
) -> Result<LoopJoint, ModelError> {
    let Value::Object(obj) = v else {
        return Err(ctx.err(
            element,
            format!(
                "must be an object with {}, got {}",
                CLOSURE_FIELDS.join(", "),
                shown(v)
            ),
        ));
    };
    let name = ctx.string(obj, element, "name")?;
    let element = format!("{element} \"{name}\"");
    let element = element.as_str();
    if let Some(key) = obj.keys().find(|k| !CLOSURE_FIELDS.contains(&k.as_str())) {
        return Err(ctx.err(
            element,
            format!(
                "unknown field \"{key}\" (a closure has {})",
                CLOSURE_FIELDS.join(", ")
            ),
        ));
    }
    let (kind, axis) = kind_and_axis(ctx, obj, element)?;
    let body1 = ctx.string(obj, element, "body1")?;
    let point1 = ctx.vec3(obj, element, "point1")?;
    let body2 = ctx.string(obj, element, "body2")?;
    let point2 = ctx.vec3(obj, element, "point2")?;
    let l1 = link(ctx, robot, element, "body1", body1)?;
    let l2 = link(ctx, robot, element, "body2", body2)?;
    if l1.body == l2.body {
        let what = match l1.body {
            None => "are both fixed to the world".to_string(),
            Some(b) => format!("are parts of one rigid body \"{}\"", robot.bodies[b].name),
        };
        return Err(ctx.err(
            element,
            format!(
                "body1 \"{body1}\" and body2 \"{body2}\" {what}: the closure would constrain \
                 nothing"
            ),
        ));
    }
    // World poses of the two link frames at q = 0, the assembled configuration.
    let world_T_link = |l: &LinkFrame| robot.link_pose(l, world_T_body);
    let (w_T_l1, w_T_l2) = (world_T_link(l1), world_T_link(l2));
    let p1 = w_T_l1.transform_point(&point1);
    let p2 = w_T_l2.transform_point(&point2);
    let gap = (p1 - p2).norm();
    if gap.is_nan() || gap > ASSEMBLY_GAP_TOL {
        return Err(ctx.err(
            element,
            format!(
                "point1 on \"{body1}\" and point2 on \"{body2}\" are {gap:.3e} apart at q = 0 \
                 (world [{:.6}, {:.6}, {:.6}] and [{:.6}, {:.6}, {:.6}]); q = 0 must be the \
                 assembled configuration, where they coincide to {ASSEMBLY_GAP_TOL:e}",
                p1.x, p1.y, p1.z, p2.x, p2.y, p2.z
            ),
        ));
    }
    // The joint frame has body2's orientation (SDFormat: a joint's pose is in its child link);
    // θ = 0 at q = 0: the parent-side frame has the same world orientation there.
    let link1_R_link2 = w_T_l1.rot.transpose() * w_T_l2.rot;
    let child_link_T_joint = Pose::from_translation(point2);
    let parent_link_T_joint = Pose::new(link1_R_link2, point1);
    // The axis, given in body1's link frame, in the joint frame.
    let axis = link1_R_link2.transpose() * axis;
    let screw = match kind {
        RawJointKind::Movable(k) => screw_axis(k.is_revolute(), &axis),
        RawJointKind::Fixed => Vec6::zeros(),
    };
    Ok(LoopJoint {
        name: name.to_string(),
        kind,
        axis,
        screw_axis: screw,
        parent_link: l1.name.clone(),
        child_link: l2.name.clone(),
        parent_link_T_joint,
        child_link_T_joint,
        parent: l1.body,
        parent_body_T_joint: l1.body_T_link.compose(&parent_link_T_joint),
        child: l2.body,
        child_body_T_joint: l2.body_T_link.compose(&child_link_T_joint),
        limits: None,
    })
}

/// Reads the loop description `text` (named `file` in messages) and adds its loop joints to
/// `robot` (after any it already has), applying `actuated`.
pub(crate) fn apply(mut robot: Robot, text: &str, file: &str) -> Result<Robot, ModelError> {
    let ctx = Ctx { file };
    // A UTF-8 byte-order mark is not JSON; editors write one.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let value: Value = crate::json::parse_strict(text).map_err(|e| {
        if e.is_data() {
            ctx.err("the loop description", e.to_string()) // a key given twice
        } else {
            ModelError::Json {
                file: file.to_string(),
                message: e.to_string(),
            }
        }
    })?;
    let Value::Object(top) = value else {
        return Err(ctx.err(
            "the loop description",
            format!("must be a JSON object, got {}", shown(&value)),
        ));
    };
    if let Some(key) = top
        .keys()
        .find(|k| !FIELDS.contains(&k.as_str()) && !DOC_FIELDS.contains(&k.as_str()))
    {
        return Err(ctx.err(
            format!("field \"{key}\""),
            format!(
                "unknown (expected {}; documentation fields {} are ignored)",
                FIELDS.join(", "),
                DOC_FIELDS.join(", ")
            ),
        ));
    }
    let present = |k: &str| !matches!(top.get(k), None | Some(Value::Null));
    let items: Vec<(String, &Value)> = match (present("closure"), present("closures")) {
        (true, true) => {
            return Err(ctx.err(
                "the loop description",
                "has both \"closure\" and \"closures\"; give one",
            ))
        }
        (false, false) => {
            return Err(ctx.err(
                "the loop description",
                "has no \"closure\" (one object) or \"closures\" (an array of objects)",
            ))
        }
        (true, false) => vec![("closure".to_string(), &top["closure"])],
        (false, true) => match &top["closures"] {
            Value::Array(a) if a.is_empty() => {
                return Err(ctx.err("\"closures\"", "is empty: give at least one closure"))
            }
            Value::Array(a) => a
                .iter()
                .enumerate()
                .map(|(k, v)| (format!("closures[{k}]"), v))
                .collect(),
            other => {
                return Err(ctx.err(
                    "\"closures\"",
                    format!("must be an array of closure objects, got {}", shown(other)),
                ))
            }
        },
    };

    let world_T_body = robot
        .forward_kinematics(&vec![0.0; robot.dof()])
        .map_err(|e| ctx.err("the model", e.to_string()))?;
    let mut taken: HashSet<String> = robot
        .joints
        .iter()
        .map(|j| j.name.clone())
        .chain(robot.fixed_joints.iter().map(|j| j.name.clone()))
        .chain(robot.loop_joints.iter().map(|j| j.name.clone()))
        .collect();
    let mut added = Vec::with_capacity(items.len());
    for (element, v) in &items {
        let lj = closure(&ctx, &robot, &world_T_body, v, element)?;
        if !taken.insert(lj.name.clone()) {
            return Err(ctx.err(
                format!("{element} \"{}\"", lj.name),
                format!(
                    "the name is taken: robot \"{}\" (or an earlier closure) already has a joint \
                     named \"{}\"",
                    robot.name, lj.name
                ),
            ));
        }
        added.push(lj);
    }

    let is_loop_joint = |name: &str| {
        robot.loop_joints.iter().any(|l| l.name == name) || added.iter().any(|l| l.name == name)
    };
    if let Some(tree) = ctx.names(&top, "tree_joints")? {
        let movable = robot.joint_names();
        for name in &tree {
            let fixed = robot.fixed_joints.iter().any(|f| f.name == *name);
            if movable.contains(name) || fixed {
                continue;
            }
            let why = if is_loop_joint(name) {
                "is a loop-closing joint, not a joint of the tree".to_string()
            } else {
                format!("is not a joint of robot \"{}\"", robot.name)
            };
            return Err(ctx.err(
                "\"tree_joints\"",
                format!("\"{name}\" {why} (the tree joints: {})", movable.join(", ")),
            ));
        }
        let missing: Vec<&str> = movable
            .iter()
            .copied()
            .filter(|m| !tree.contains(m))
            .collect();
        if !missing.is_empty() {
            return Err(ctx.err(
                "\"tree_joints\"",
                format!(
                    "does not list the model's joint{} {} (the tree joints: {})",
                    if missing.len() == 1 { "" } else { "s" },
                    missing.join(", "),
                    movable.join(", ")
                ),
            ));
        }
    }
    if let Some(actuated) = ctx.names(&top, "actuated")? {
        for name in &actuated {
            let Ok(j) = robot.joint_index(name) else {
                let why = if is_loop_joint(name) {
                    "is a loop-closing joint, and loop joints are passive"
                } else if robot.fixed_joints.iter().any(|f| f.name == *name) {
                    "is a fixed joint"
                } else {
                    "is not a joint of the model"
                };
                return Err(ctx.err(
                    "\"actuated\"",
                    format!(
                        "\"{name}\" {why} (the movable tree joints: {})",
                        robot.joint_names().join(", ")
                    ),
                ));
            };
            if robot.joints[j].limits.is_some_and(|l| l.effort == 0.0) {
                return Err(ctx.err(
                    "\"actuated\"",
                    format!(
                        "joint \"{name}\" is listed, but its effort limit in the model is 0 \
                         (which makes it passive)"
                    ),
                ));
            }
        }
        for joint in &mut robot.joints {
            if actuated.contains(&joint.name.as_str()) {
                continue;
            }
            let limits = joint.limits.get_or_insert(Limits {
                lower: f64::NEG_INFINITY,
                upper: f64::INFINITY,
                effort: 0.0,
                velocity: f64::INFINITY,
            });
            limits.effort = 0.0;
        }
    }
    robot.loop_joints.extend(added);
    Ok(robot)
}
