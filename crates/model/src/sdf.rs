//! SDFormat reader (versions 1.4 to 1.9, on roxmltree so that every error names the line and
//! element), producing the same [`RawModel`] as the URDF reader.
//!
//! **Model.** The first `<model>` directly under `<sdf>` or inside a `<world>` (file order), or
//! the one named by the caller; other models are ignored. Nested `<model>` and `<include>` inside
//! the model are not supported (an error). The model's `<pose>` places it in the world.
//!
//! **Frames.** Every pose is resolved to the world frame:
//! - link `<pose>`: relative to the model frame, or to the frame named by `relative_to` (1.7+) or
//!   by the older `frame` attribute (1.5–1.6; an empty value is the default);
//! - joint `<pose>`: relative to the joint's **child link** frame unless `relative_to`/`frame`
//!   names another; the joint frame is `world_T_child · child_T_joint`;
//! - `<frame name attached_to>` elements of the model (1.7+) can be named like links and joints;
//!   `__model__` and the model's name are the model frame, `world` is the world frame;
//! - `<pose>` holds `x y z roll pitch yaw` (URDF's roll-pitch-yaw convention), or
//!   `x y z qx qy qz qw` with `rotation_format="quat_xyzw"`; `degrees="true"` is honoured.
//!
//! **Joint axis** `<axis><xyz>`: in the joint frame (SDF 1.5+), in the model frame when
//! `<use_parent_model_frame>` is true (1.5–1.6; honoured in later versions too) or for SDF 1.4,
//! and in the frame named by `<xyz expressed_in="...">` (1.7+) when given. The default axis is
//! `0 0 1`. Limits come from `<axis><limit>` (`<lower>`, `<upper>`, `<effort>`, `<velocity>`);
//! missing bounds and SDF's "no limit" value −1 for effort and velocity become ±∞.
//!
//! **Joints to the RawModel.** The joint frame lies inside the child link, so the child link frame
//! is not the joint frame: each joint carries `parent_T_joint` (joint frame in the parent link
//! frame) and [`RawModel::joint_T_child`] (child link frame in the joint frame). The body of a
//! movable joint then uses the joint frame as its body frame (the screw axis stays `[axis; 0]`),
//! and the link frame keeps its true pose through `LinkFrame::body_T_link`. Types revolute,
//! continuous, prismatic and fixed are read; ball, universal, screw, gearbox, revolute2 (and
//! floating) are rejected as not supported yet.
//!
//! **Root.** A joint whose `<parent>` is `world` attaches the model to the world: a virtual link
//! named `world` (no inertia, at the world frame) becomes the root. Otherwise the model's one
//! link that is no joint's child is the root, fixed where the file puts it; if every link is some
//! joint's child (a model that is one closed loop), the model's `canonical_link` (1.8+) or its
//! first link is the root. Joints closing loops become [`crate::Robot::loop_joints`].
//!
//! **Inertia.** `<inertial>` with `<pose>` (in the link frame unless `relative_to` says
//! otherwise), `<mass>`, `<inertia>` (`<ixx>`..`<izz>`). SDFormat's defaults apply: a missing
//! `<mass>` is 1, missing diagonal moments are 1, and a link without `<inertial>` has mass 1 and
//! unit moments, as libsdformat and Gazebo read it.
//!
//! Ignored: `<visual>`, `<collision>`, `<sensor>`, `<plugin>`, `<dynamics>`, `<static>`,
//! `<self_collide>`, `<frame>` elements inside links and joints, and everything outside the model.

use crate::build::{check_mass, RawJoint, RawJointKind, RawLink, RawModel};
use crate::urdf::Ctx;
use crate::xml::{self, Lines};
use crate::{excerpt, JointKind, Limits, ModelError};
use fgdyn_spatial::{Inertia, Mat3, Pose, Vec3};
use roxmltree::Node;
use std::collections::HashMap;

/// The virtual root link of a model attached to the world.
pub(crate) const WORLD: &str = "world";
/// The model frame's reserved name (1.7+).
const MODEL_FRAME: &str = "__model__";

fn child<'a, 'i>(n: Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
    n.children()
        .find(|c| c.is_element() && c.tag_name().name() == tag)
}

fn children<'a, 'i: 'a>(n: Node<'a, 'i>, tag: &'a str) -> impl Iterator<Item = Node<'a, 'i>> + 'a {
    n.children()
        .filter(move |c| c.is_element() && c.tag_name().name() == tag)
}

fn unsupported(ctx: &Ctx, n: Node, element: &str, problem: impl Into<String>) -> ModelError {
    ModelError::Unsupported {
        file: ctx.file.to_string(),
        line: ctx.line(n),
        element: element.to_string(),
        problem: problem.into(),
    }
}

/// Text of an element, trimmed ("" when empty).
fn text<'a>(n: Node<'a, '_>) -> &'a str {
    n.text().unwrap_or("").trim()
}

/// A `<pose>` as written: the pose and the frame it is relative to (`None`: the default).
struct RawPose {
    pose: Pose,
    relative_to: Option<String>,
}

fn rot_from_quat_xyzw(x: f64, y: f64, z: f64, w: f64) -> Option<Mat3> {
    let n = (x * x + y * y + z * z + w * w).sqrt();
    if n.is_nan() || n <= 1e-12 || !n.is_finite() {
        return None;
    }
    Some(fgdyn_spatial::rot_from_unit_quat(
        x / n,
        y / n,
        z / n,
        w / n,
    ))
}

fn flag(ctx: &Ctx, n: Node, element: &str, what: &str, t: &str) -> Result<bool, ModelError> {
    match t.trim() {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        other => Err(ctx.err(
            n,
            element,
            format!(
                "{what}: \"{}\" is not a boolean (true, false, 1 or 0)",
                excerpt(other)
            ),
        )),
    }
}

/// Reads the `<pose>` child of `n` (identity relative to the default frame when absent).
fn pose(ctx: &Ctx, n: Node, element: &str) -> Result<RawPose, ModelError> {
    let Some(p) = child(n, "pose") else {
        return Ok(RawPose {
            pose: Pose::identity(),
            relative_to: None,
        });
    };
    let element = format!("{element} <pose>");
    let relative_to = p
        .attribute("relative_to")
        .or_else(|| p.attribute("frame"))
        .map(str::trim)
        .filter(|r| !r.is_empty())
        .map(str::to_string);
    let degrees = match p.attribute("degrees") {
        None => false,
        Some(t) => flag(ctx, p, &element, "<pose degrees>", t)?,
    };
    let quat = match p.attribute("rotation_format").map(str::trim) {
        None | Some("euler_rpy") => false,
        Some("quat_xyzw") => true,
        Some(other) => {
            return Err(ctx.err(
                p,
                &element,
                format!(
                    "unknown rotation_format \"{}\" (expected euler_rpy or quat_xyzw)",
                    excerpt(other)
                ),
            ))
        }
    };
    let t = text(p);
    let parts: Vec<&str> = t.split_whitespace().collect();
    if parts.is_empty() {
        return Ok(RawPose {
            pose: Pose::identity(),
            relative_to,
        });
    }
    let expected = if quat { 7 } else { 6 };
    if parts.len() != expected {
        return Err(ctx.err(
            p,
            &element,
            format!(
                "\"{}\" must hold {expected} numbers ({}), it holds {}",
                excerpt(t),
                if quat {
                    "x y z qx qy qz qw"
                } else {
                    "x y z roll pitch yaw"
                },
                parts.len()
            ),
        ));
    }
    let mut v = Vec::with_capacity(expected);
    for part in &parts {
        v.push(ctx.number(p, &element, "<pose>", part)?);
    }
    let xyz = Vec3::new(v[0], v[1], v[2]);
    let pose = if quat {
        let rot = rot_from_quat_xyzw(v[3], v[4], v[5], v[6]).ok_or_else(|| {
            ctx.err(
                p,
                &element,
                format!("\"{}\": the quaternion is zero", excerpt(t)),
            )
        })?;
        Pose::new(rot, xyz)
    } else {
        let s = if degrees {
            std::f64::consts::PI / 180.0
        } else {
            1.0
        };
        Pose::from_xyz_rpy(xyz, Vec3::new(v[3], v[4], v[5]) * s)
    };
    Ok(RawPose { pose, relative_to })
}

/// A named frame of the model and how its pose is given.
struct FrameDef {
    /// The pose relative to `relative_to`.
    pose: Pose,
    /// The frame the pose is relative to.
    relative_to: String,
    /// The `<pose>` element's owner, for messages.
    element: String,
    /// Line of the owner.
    line: u32,
}

/// Resolves named frames to world poses.
struct Frames<'a> {
    model_name: &'a str,
    world_T_model: Pose,
    defs: HashMap<String, FrameDef>,
    file: &'a str,
}

impl Frames<'_> {
    fn known(&self, name: &str) -> bool {
        name == WORLD
            || name == MODEL_FRAME
            || name == self.model_name
            || self.defs.contains_key(name)
    }

    /// World pose of frame `name`; `element`/`line` name the reference in messages.
    fn resolve(&self, name: &str, element: &str, line: u32) -> Result<Pose, ModelError> {
        let mut chain: Vec<&str> = Vec::new();
        let mut poses: Vec<Pose> = Vec::new();
        let (mut current, mut element, mut line) = (name, element.to_string(), line);
        let base = loop {
            if current == WORLD {
                break Pose::identity();
            }
            if current == MODEL_FRAME || current == self.model_name {
                break self.world_T_model;
            }
            let Some(def) = self.defs.get(current) else {
                return Err(ModelError::invalid(
                    self.file,
                    line,
                    element,
                    format!(
                        "frame \"{current}\" is not a link, joint or frame of model \"{}\"",
                        self.model_name
                    ),
                ));
            };
            if chain.contains(&current) {
                chain.push(current);
                return Err(ModelError::invalid(
                    self.file,
                    def.line,
                    def.element.clone(),
                    format!(
                        "the poses' relative_to frames form a cycle: {}",
                        chain.join(" -> ")
                    ),
                ));
            }
            chain.push(current);
            poses.push(def.pose);
            current = def.relative_to.as_str();
            element = format!("{} <pose>", def.element);
            line = def.line;
        };
        Ok(poses.iter().rev().fold(base, |acc, p| acc.compose(p)))
    }
}

struct JointSrc<'a, 'i> {
    node: Node<'a, 'i>,
    name: String,
    element: String,
    kind: RawJointKind,
    parent: String,
    child: String,
    pose: RawPose,
}

/// Which models the file holds: `(model, name)` in file order.
fn models<'a, 'i>(root: Node<'a, 'i>) -> Vec<Node<'a, 'i>> {
    let mut out = Vec::new();
    for n in root.children().filter(|c| c.is_element()) {
        match n.tag_name().name() {
            "model" => out.push(n),
            "world" => out.extend(children(n, "model")),
            _ => {}
        }
    }
    out
}

fn number_child(ctx: &Ctx, n: Node, element: &str, tag: &str) -> Result<Option<f64>, ModelError> {
    match child(n, tag) {
        None => Ok(None),
        Some(c) => ctx
            .number(c, element, &format!("<{tag}>"), text(c))
            .map(Some),
    }
}

fn joint_kind(ctx: &Ctx, n: Node, element: &str) -> Result<RawJointKind, ModelError> {
    let ty = ctx.attr(n, element, "type")?;
    Ok(match ty.trim() {
        "revolute" => RawJointKind::Movable(JointKind::Revolute),
        "continuous" => RawJointKind::Movable(JointKind::Continuous),
        "prismatic" => RawJointKind::Movable(JointKind::Prismatic),
        "fixed" => RawJointKind::Fixed,
        t @ ("ball" | "universal" | "screw" | "gearbox" | "revolute2" | "floating" | "planar") => {
            return Err(unsupported(
                ctx,
                n,
                element,
                format!(
                    "joint type \"{t}\" (fgdyn reads revolute, continuous, prismatic and fixed \
                     joints)"
                ),
            ))
        }
        other => {
            return Err(ctx.err(
                n,
                element,
                format!(
                    "unknown joint type \"{}\" (expected revolute, continuous, prismatic, \
                     fixed, ball, universal, screw, gearbox or revolute2)",
                    excerpt(other)
                ),
            ))
        }
    })
}

fn inertial(
    ctx: &Ctx,
    frames: &Frames,
    link: Node,
    name: &str,
    world_T_link: &Pose,
) -> Result<Inertia, ModelError> {
    let Some(n) = child(link, "inertial") else {
        // SDFormat's default inertial: mass 1, unit moments at the link origin.
        return Ok(Inertia::from_inertial_frame(
            1.0,
            &Pose::identity(),
            &Mat3::identity(),
        ));
    };
    let element = format!("link \"{name}\" <inertial>");
    let p = pose(ctx, n, &element)?;
    let link_T_com = match &p.relative_to {
        None => p.pose,
        Some(r) if r == name => p.pose,
        Some(r) => {
            let line = child(n, "pose").map_or(ctx.line(n), |c| ctx.line(c));
            let world_T_frame = frames.resolve(r, &format!("{element} <pose>"), line)?;
            world_T_link.inv_compose(&world_T_frame.compose(&p.pose))
        }
    };
    let mass = number_child(ctx, n, &element, "mass")?.unwrap_or(1.0);
    let inertia = match child(n, "inertia") {
        None => Mat3::identity(),
        Some(i) => {
            let element = format!("{element} <inertia>");
            let get = |k: &str, default: f64| -> Result<f64, ModelError> {
                Ok(number_child(ctx, i, &element, k)?.unwrap_or(default))
            };
            let (ixx, ixy, ixz) = (get("ixx", 1.0)?, get("ixy", 0.0)?, get("ixz", 0.0)?);
            let (iyy, iyz, izz) = (get("iyy", 1.0)?, get("iyz", 0.0)?, get("izz", 1.0)?);
            Mat3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz)
        }
    };
    check_mass(ctx.file, ctx.line(n), &element, mass)?;
    Ok(Inertia::from_inertial_frame(mass, &link_T_com, &inertia))
}

/// The joint axis in the joint frame and the limits.
#[allow(clippy::too_many_arguments)]
fn axis(
    ctx: &Ctx,
    frames: &Frames,
    minor: u32,
    j: &JointSrc,
    world_T_joint: &Pose,
) -> Result<(Vec3, Option<Limits>), ModelError> {
    let element = &j.element;
    let Some(a) = child(j.node, "axis") else {
        return Ok((Vec3::z(), None));
    };
    if child(j.node, "axis2").is_some() {
        return Err(unsupported(
            ctx,
            j.node,
            element,
            "a second axis <axis2> on a one-axis joint",
        ));
    }
    let xyz_node = child(a, "xyz");
    let xyz = match xyz_node {
        None => Vec3::z(),
        Some(x) => ctx.vec3(x, element, "<axis><xyz>", text(x))?,
    };
    let use_parent_model_frame = match child(a, "use_parent_model_frame") {
        None => false,
        Some(u) => flag(ctx, u, element, "<use_parent_model_frame>", text(u))?,
    };
    let expressed_in = xyz_node
        .and_then(|x| x.attribute("expressed_in"))
        .map(str::trim)
        .filter(|e| !e.is_empty());
    let world_R_expressed = match expressed_in {
        Some(frame) => {
            let line = ctx.line(xyz_node.expect("has the attribute"));
            Some(
                frames
                    .resolve(frame, &format!("{element} <axis><xyz expressed_in>"), line)?
                    .rot,
            )
        }
        None if minor < 5 || use_parent_model_frame => Some(frames.world_T_model.rot),
        None => None,
    };
    let axis = match world_R_expressed {
        None => xyz,
        Some(r) => world_T_joint.rot.transpose() * (r * xyz),
    };
    let limits = match child(a, "limit") {
        None => None,
        Some(l) => {
            let element = format!("{element} <axis><limit>");
            let get = |k: &str| number_child(ctx, l, &element, k);
            let unlimited = |v: Option<f64>| match v {
                Some(x) if x >= 0.0 => x,
                _ => f64::INFINITY,
            };
            Some(Limits {
                lower: get("lower")?.unwrap_or(f64::NEG_INFINITY),
                upper: get("upper")?.unwrap_or(f64::INFINITY),
                effort: unlimited(get("effort")?),
                velocity: unlimited(get("velocity")?),
            })
        }
    };
    Ok((axis, limits))
}

/// Parses SDFormat text into a [`RawModel`]; `model_name` picks a model by name.
pub(crate) fn parse(
    text_in: &str,
    file: &str,
    model_name: Option<&str>,
) -> Result<RawModel, ModelError> {
    let doc = xml::parse(text_in, file)?;
    let ctx = Ctx {
        file,
        lines: Lines::new(text_in),
    };
    let root = doc.root_element();
    if root.tag_name().name() != "sdf" {
        return Err(ctx.err(
            root,
            &format!("<{}>", root.tag_name().name()),
            "the root element of an SDFormat file must be <sdf>",
        ));
    }
    let version = ctx.attr(root, "<sdf>", "version")?.trim();
    let minor = match version.split_once('.') {
        Some(("1", m)) => m.parse::<u32>().ok(),
        _ => None,
    };
    let minor = match minor {
        Some(m) if m >= 4 => m,
        Some(_) => {
            return Err(unsupported(
                &ctx,
                root,
                "<sdf>",
                format!("SDFormat version {version} (fgdyn reads 1.4 to 1.9)"),
            ))
        }
        None => {
            return Err(ctx.err(
                root,
                "<sdf>",
                format!("version \"{version}\" is not an SDFormat version like 1.6"),
            ))
        }
    };

    let all = models(root);
    let model = match model_name {
        Some(want) => all
            .iter()
            .copied()
            .find(|m| m.attribute("name") == Some(want))
            .ok_or_else(|| {
                let names: Vec<String> = all
                    .iter()
                    .map(|m| format!("\"{}\"", m.attribute("name").unwrap_or("")))
                    .collect();
                ctx.err(
                    root,
                    "<sdf>",
                    format!(
                        "no <model name=\"{want}\"> (the file has {})",
                        if names.is_empty() {
                            "no models".to_string()
                        } else {
                            names.join(", ")
                        }
                    ),
                )
            })?,
        None => match all.first() {
            Some(m) => *m,
            None => {
                let include = root
                    .descendants()
                    .find(|n| n.is_element() && n.tag_name().name() == "include");
                return Err(match include {
                    Some(i) => unsupported(
                        &ctx,
                        i,
                        "<include>",
                        "the file has no <model> of its own, and <include> is not read",
                    ),
                    None => ctx.err(root, "<sdf>", "has no <model> (directly or inside <world>)"),
                });
            }
        },
    };
    let name = ctx.attr(model, "<model>", "name")?.to_string();
    let model_el = format!("model \"{name}\"");
    for tag in ["model", "include"] {
        if let Some(n) = child(model, tag) {
            return Err(unsupported(
                &ctx,
                n,
                &model_el,
                format!("a nested <{tag}> inside a model"),
            ));
        }
    }
    let model_pose = pose(&ctx, model, &model_el)?;
    if let Some(r) = model_pose.relative_to.as_deref().filter(|r| *r != WORLD) {
        return Err(unsupported(
            &ctx,
            child(model, "pose").unwrap_or(model),
            &format!("{model_el} <pose>"),
            format!("a model pose relative to \"{r}\" (only the world frame)"),
        ));
    }

    let mut frames = Frames {
        model_name: &name,
        world_T_model: model_pose.pose,
        defs: HashMap::new(),
        file,
    };
    let reserved = |n: Node, element: &str, nm: &str| -> Result<(), ModelError> {
        if nm == WORLD || nm == MODEL_FRAME || (nm.starts_with("__") && nm.ends_with("__")) {
            return Err(ctx.err(n, element, format!("the name \"{nm}\" is reserved")));
        }
        Ok(())
    };

    // Links and explicit frames first, so that joint poses can refer to them.
    let mut link_nodes: Vec<(String, Node)> = Vec::new();
    for n in children(model, "link") {
        let nm = ctx.attr(n, "<link>", "name")?.to_string();
        let element = format!("link \"{nm}\"");
        reserved(n, &element, &nm)?;
        let p = pose(&ctx, n, &element)?;
        if frames.defs.contains_key(&nm) {
            return Err(ctx.err(n, &element, "a second link has this name"));
        }
        frames.defs.insert(
            nm.clone(),
            FrameDef {
                pose: p.pose,
                relative_to: p.relative_to.unwrap_or_else(|| MODEL_FRAME.to_string()),
                element,
                line: ctx.line(n),
            },
        );
        link_nodes.push((nm, n));
    }
    if link_nodes.is_empty() {
        return Err(ctx.err(model, &model_el, "has no links"));
    }
    let is_link = |nm: &str| link_nodes.iter().any(|(l, _)| l == nm);

    let mut joint_srcs: Vec<JointSrc> = Vec::new();
    for n in children(model, "joint") {
        let nm = ctx.attr(n, "<joint>", "name")?.to_string();
        let element = format!("joint \"{nm}\"");
        reserved(n, &element, &nm)?;
        let kind = joint_kind(&ctx, n, &element)?;
        let link_of = |tag: &str| -> Result<String, ModelError> {
            let c = child(n, tag).ok_or_else(|| ctx.err(n, &element, format!("has no <{tag}>")))?;
            let t = text(c);
            if t.is_empty() {
                return Err(ctx.err(c, &element, format!("<{tag}> names no link")));
            }
            Ok(t.to_string())
        };
        let parent = link_of("parent")?;
        let child_link = link_of("child")?;
        if child_link == WORLD {
            return Err(unsupported(
                &ctx,
                n,
                &element,
                "a joint whose child is the world (make the world the parent)",
            ));
        }
        for (what, l) in [("parent", &parent), ("child", &child_link)] {
            let world_parent = what == "parent" && l == WORLD;
            if !(is_link(l) || world_parent) {
                return Err(ctx.err(
                    n,
                    &element,
                    format!("{what} link \"{l}\" does not exist in model \"{name}\""),
                ));
            }
        }
        let p = pose(&ctx, n, &element)?;
        joint_srcs.push(JointSrc {
            node: n,
            name: nm,
            element,
            kind,
            parent,
            child: child_link,
            pose: p,
        });
    }
    for j in &joint_srcs {
        // A joint's frame can be named by other poses; a link of the same name wins.
        frames.defs.entry(j.name.clone()).or_insert(FrameDef {
            pose: j.pose.pose,
            relative_to: j
                .pose
                .relative_to
                .clone()
                .unwrap_or_else(|| j.child.clone()),
            element: j.element.clone(),
            line: ctx.line(j.node),
        });
    }
    for n in children(model, "frame") {
        let nm = ctx.attr(n, "<frame>", "name")?.to_string();
        let element = format!("frame \"{nm}\"");
        reserved(n, &element, &nm)?;
        let p = pose(&ctx, n, &element)?;
        let attached_to = n
            .attribute("attached_to")
            .map(str::trim)
            .filter(|a| !a.is_empty());
        if let Some(a) = attached_to {
            if !frames.known(a) && !children(model, "frame").any(|f| f.attribute("name") == Some(a))
            {
                return Err(ctx.err(
                    n,
                    &element,
                    format!(
                        "attached_to \"{a}\" is not a link, joint or frame of model \"{name}\""
                    ),
                ));
            }
        }
        if frames.defs.contains_key(&nm) {
            return Err(ctx.err(n, &element, "a link or joint already has this name"));
        }
        frames.defs.insert(
            nm,
            FrameDef {
                pose: p.pose,
                relative_to: p
                    .relative_to
                    .or(attached_to.map(str::to_string))
                    .unwrap_or_else(|| MODEL_FRAME.to_string()),
                element,
                line: ctx.line(n),
            },
        );
    }

    // World poses of the links.
    let mut world_T_link: HashMap<&str, Pose> = HashMap::new();
    for (nm, n) in &link_nodes {
        let line = child(*n, "pose").map_or(ctx.line(*n), |c| ctx.line(c));
        let x = frames.resolve(nm, &format!("link \"{nm}\" <pose>"), line)?;
        world_T_link.insert(nm.as_str(), x);
    }
    world_T_link.insert(WORLD, Pose::identity());

    let mut raw = RawModel {
        name: name.clone(),
        file: file.to_string(),
        allow_loops: true,
        ..Default::default()
    };
    let attached = joint_srcs.iter().any(|j| j.parent == WORLD);
    if attached {
        raw.links.push(RawLink {
            name: WORLD.to_string(),
            line: ctx.line(model),
            inertia: None,
        });
    }
    for (nm, n) in &link_nodes {
        let inertia = inertial(&ctx, &frames, *n, nm, &world_T_link[nm.as_str()])?;
        raw.links.push(RawLink {
            name: nm.clone(),
            line: ctx.line(*n),
            inertia: Some(inertia),
        });
    }

    for j in &joint_srcs {
        let world_T_child = world_T_link[j.child.as_str()];
        let world_T_parent = world_T_link[j.parent.as_str()];
        let child_T_joint = match &j.pose.relative_to {
            None => j.pose.pose,
            Some(r) if *r == j.child => j.pose.pose,
            Some(r) => {
                // resolve the frame it is relative to (not the joint's own name, which a link
                // of the same name would shadow)
                let line = child(j.node, "pose").map_or(ctx.line(j.node), |c| ctx.line(c));
                let world_T_rel = frames.resolve(r, &format!("{} <pose>", j.element), line)?;
                world_T_child.inv_compose(&world_T_rel.compose(&j.pose.pose))
            }
        };
        let world_T_joint = world_T_child.compose(&child_T_joint);
        let (axis, limits) = match j.kind {
            RawJointKind::Movable(_) => axis(&ctx, &frames, minor, j, &world_T_joint)?,
            RawJointKind::Fixed => (Vec3::z(), None),
        };
        raw.joint_T_child
            .insert(j.name.clone(), child_T_joint.inverse());
        raw.joints.push(RawJoint {
            name: j.name.clone(),
            line: ctx.line(j.node),
            kind: j.kind,
            parent: j.parent.clone(),
            child: j.child.clone(),
            parent_T_joint: world_T_parent.inv_compose(&world_T_joint),
            axis,
            limits,
        });
    }

    // The root.
    if attached {
        raw.root = Some(WORLD.to_string());
    } else {
        let orphans: Vec<&(String, Node)> = link_nodes
            .iter()
            .filter(|(l, _)| !joint_srcs.iter().any(|j| j.child == *l))
            .collect();
        let root = match orphans.as_slice() {
            [(l, _)] => l.clone(),
            [] => match model.attribute("canonical_link").map(str::trim) {
                Some(c) if !c.is_empty() => {
                    if !is_link(c) {
                        return Err(ctx.err(
                            model,
                            &model_el,
                            format!("canonical_link \"{c}\" is not a link of the model"),
                        ));
                    }
                    c.to_string()
                }
                _ => link_nodes[0].0.clone(),
            },
            [(a, _), (b, bn), ..] => {
                return Err(ctx.err(
                    *bn,
                    &format!("link \"{b}\""),
                    format!(
                        "two root links (no joint has them as child, and no joint attaches the \
                         model to the world): \"{a}\" and \"{b}\""
                    ),
                ))
            }
        };
        raw.world_T_root = world_T_link[root.as_str()];
        raw.root = Some(root);
    }
    Ok(raw)
}
