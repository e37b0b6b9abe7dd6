//! URDF reader (on roxmltree, so that every error can name the line and element).
//!
//! Read: `<link>` with `<inertial>` (`<origin xyz rpy>`, `<mass>`, `<inertia>`), `<joint>` of type
//! revolute, continuous, prismatic or fixed with `<origin>`, `<axis>`, `<parent>`, `<child>`,
//! `<limit>`. Ignored: `<visual>`, `<collision>`, meshes, `<transmission>`, `<gazebo>`,
//! `<material>`, `<dynamics>`, `<mimic>`, `<safety_controller>`, `<calibration>`.

use crate::build::{check_mass, RawJoint, RawJointKind, RawLink, RawModel};
use crate::xml::{self, Lines};
use crate::{excerpt, JointKind, Limits, ModelError};
use fgdyn_spatial::{Inertia, Mat3, Pose, Vec3};
use roxmltree::Node;

pub(crate) struct Ctx<'a> {
    pub file: &'a str,
    pub lines: Lines,
}

impl Ctx<'_> {
    pub fn line(&self, n: Node) -> u32 {
        self.lines.line(n)
    }
    pub fn err(&self, n: Node, element: &str, problem: impl Into<String>) -> ModelError {
        ModelError::invalid(self.file, self.line(n), element, problem)
    }
    /// A required attribute.
    pub fn attr<'n>(
        &self,
        n: Node<'n, '_>,
        element: &str,
        name: &str,
    ) -> Result<&'n str, ModelError> {
        n.attribute(name).ok_or_else(|| {
            self.err(
                n,
                element,
                format!("<{}> has no \"{name}\" attribute", n.tag_name().name()),
            )
        })
    }
    /// A finite number.
    pub fn number(
        &self,
        n: Node,
        element: &str,
        what: &str,
        text: &str,
    ) -> Result<f64, ModelError> {
        let v: f64 = text.trim().parse().map_err(|_| {
            let text = excerpt(text);
            self.err(n, element, format!("{what}: \"{text}\" is not a number"))
        })?;
        if !v.is_finite() {
            let text = excerpt(text);
            return Err(self.err(n, element, format!("{what}: {text} is not finite")));
        }
        Ok(v)
    }
    /// An optional numeric attribute.
    pub fn num_attr(&self, n: Node, element: &str, name: &str) -> Result<Option<f64>, ModelError> {
        match n.attribute(name) {
            None => Ok(None),
            Some(t) => {
                let what = format!("<{} {name}>", n.tag_name().name());
                self.number(n, element, &what, t).map(Some)
            }
        }
    }
    /// Three numbers separated by white space.
    pub fn vec3(&self, n: Node, element: &str, what: &str, text: &str) -> Result<Vec3, ModelError> {
        let parts: Vec<&str> = text.split_whitespace().collect();
        if parts.len() != 3 {
            return Err(self.err(
                n,
                element,
                format!(
                    "{what}: \"{}\" must hold 3 numbers, it holds {}",
                    excerpt(text),
                    parts.len()
                ),
            ));
        }
        let mut v = Vec3::zeros();
        for (k, p) in parts.iter().enumerate() {
            v[k] = self.number(n, element, what, p)?;
        }
        Ok(v)
    }
}

fn child<'a, 'i>(n: Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
    n.children()
        .find(|c| c.is_element() && c.tag_name().name() == tag)
}

fn origin(ctx: &Ctx, n: Node, element: &str) -> Result<Pose, ModelError> {
    let Some(o) = child(n, "origin") else {
        return Ok(Pose::identity());
    };
    let xyz = match o.attribute("xyz") {
        Some(t) => ctx.vec3(o, element, "<origin xyz>", t)?,
        None => Vec3::zeros(),
    };
    let rpy = match o.attribute("rpy") {
        Some(t) => ctx.vec3(o, element, "<origin rpy>", t)?,
        None => Vec3::zeros(),
    };
    Ok(Pose::from_xyz_rpy(xyz, rpy))
}

fn inertial(ctx: &Ctx, link: Node, name: &str) -> Result<Option<Inertia>, ModelError> {
    let Some(n) = child(link, "inertial") else {
        return Ok(None);
    };
    let element = format!("link \"{name}\" <inertial>");
    let link_T_com = origin(ctx, n, &element)?;
    let mass_node = child(n, "mass").ok_or_else(|| ctx.err(n, &element, "has no <mass>"))?;
    let mass = ctx.number(
        mass_node,
        &element,
        "<mass value>",
        ctx.attr(mass_node, &element, "value")?,
    )?;
    let inertia = match child(n, "inertia") {
        None => Mat3::zeros(),
        Some(i) => {
            let get = |k: &str| -> Result<f64, ModelError> {
                Ok(ctx.num_attr(i, &element, k)?.unwrap_or(0.0))
            };
            let (ixx, ixy, ixz) = (get("ixx")?, get("ixy")?, get("ixz")?);
            let (iyy, iyz, izz) = (get("iyy")?, get("iyz")?, get("izz")?);
            Mat3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz)
        }
    };
    check_mass(ctx.file, ctx.line(n), &element, mass)?;
    Ok(Some(Inertia::from_inertial_frame(
        mass,
        &link_T_com,
        &inertia,
    )))
}

fn joint(ctx: &Ctx, n: Node) -> Result<RawJoint, ModelError> {
    let name = ctx.attr(n, "<joint>", "name")?.to_string();
    let element = format!("joint \"{name}\"");
    let ty = ctx.attr(n, &element, "type")?;
    let kind = match ty {
        "revolute" => RawJointKind::Movable(JointKind::Revolute),
        "continuous" => RawJointKind::Movable(JointKind::Continuous),
        "prismatic" => RawJointKind::Movable(JointKind::Prismatic),
        "fixed" => RawJointKind::Fixed,
        "planar" => {
            return Err(ModelError::Unsupported {
                file: ctx.file.to_string(),
                line: ctx.line(n),
                element,
                problem: format!("joint type \"{ty}\" (fgdyn handles fixed-base trees of revolute, continuous, prismatic and fixed joints)"),
            })
        }
        other => {
            return Err(ctx.err(
                n,
                &element,
                format!("unknown joint type \"{}\" (expected revolute, continuous, prismatic, fixed, floating or planar)", excerpt(other)),
            ))
        }
    };
    let link_of = |tag: &str| -> Result<String, ModelError> {
        let c = child(n, tag).ok_or_else(|| ctx.err(n, &element, format!("has no <{tag}>")))?;
        Ok(ctx.attr(c, &element, "link")?.to_string())
    };
    let parent = link_of("parent")?;
    let child_link = link_of("child")?;
    let parent_T_joint = origin(ctx, n, &element)?;
    let axis = match child(n, "axis") {
        Some(a) => ctx.vec3(a, &element, "<axis xyz>", ctx.attr(a, &element, "xyz")?)?,
        None => Vec3::x(), // URDF's default axis
    };
    let limits = match child(n, "limit") {
        None => None,
        Some(l) => Some(Limits {
            lower: ctx.num_attr(l, &element, "lower")?.unwrap_or(0.0),
            upper: ctx.num_attr(l, &element, "upper")?.unwrap_or(0.0),
            effort: ctx.num_attr(l, &element, "effort")?.unwrap_or(0.0),
            velocity: ctx.num_attr(l, &element, "velocity")?.unwrap_or(0.0),
        }),
    };
    if matches!(
        kind,
        RawJointKind::Movable(JointKind::Revolute | JointKind::Prismatic)
    ) && limits.is_none()
    {
        return Err(ctx.err(n, &element, format!("a {ty} joint needs a <limit> element")));
    }
    Ok(RawJoint {
        name,
        line: ctx.line(n),
        kind,
        parent,
        child: child_link,
        parent_T_joint,
        axis,
        limits,
    })
}

pub(crate) fn parse(text: &str, file: &str) -> Result<RawModel, ModelError> {
    let doc = xml::parse(text, file)?;
    let ctx = Ctx {
        file,
        lines: Lines::new(text),
    };
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(ctx.err(
            root,
            &format!("<{}>", root.tag_name().name()),
            "the root element of a URDF file must be <robot>",
        ));
    }
    let mut model = RawModel {
        name: root.attribute("name").unwrap_or("robot").to_string(),
        file: file.to_string(),
        ..Default::default()
    };
    let mut floating = Vec::new();
    for n in root.children().filter(|c| c.is_element()) {
        match n.tag_name().name() {
            "link" => {
                let name = ctx.attr(n, "<link>", "name")?.to_string();
                let inertia = inertial(&ctx, n, &name)?;
                model.links.push(RawLink {
                    line: ctx.line(n),
                    name,
                    inertia,
                });
            }
            "joint" if n.attribute("type") == Some("floating") => {
                floating.push(n);
            }
            "joint" => model.joints.push(joint(&ctx, n)?),
            _ => {}
        }
    }
    if model.links.is_empty() {
        return Err(ctx.err(root, &format!("robot \"{}\"", model.name), "has no links"));
    }
    for n in floating {
        floating_joint(&ctx, n, &mut model)?;
    }
    Ok(model)
}

/// A `floating` joint from a `world` link means a floating base (see [`crate::floating`]): the
/// `world` link (which must have no inertia and no other joint) and the joint are dropped, the
/// child link becomes the root and the robot gets a free-flyer root joint of this name.
fn floating_joint(ctx: &Ctx, n: Node, model: &mut RawModel) -> Result<(), ModelError> {
    let name = ctx.attr(n, "<joint>", "name")?.to_string();
    let element = format!("joint \"{name}\"");
    let unsupported = |problem: String| ModelError::Unsupported {
        file: ctx.file.to_string(),
        line: ctx.line(n),
        element: element.clone(),
        problem,
    };
    let link_of = |tag: &str| -> Result<String, ModelError> {
        let c = child(n, tag).ok_or_else(|| ctx.err(n, &element, format!("has no <{tag}>")))?;
        Ok(ctx.attr(c, &element, "link")?.to_string())
    };
    let (parent, child_link) = (link_of("parent")?, link_of("child")?);
    if model.floating_base.is_some() {
        return Err(unsupported(
            "a second floating joint (fgdyn handles one floating base)".into(),
        ));
    }
    let world = model.links.iter().position(|l| l.name == parent);
    let alone = !model
        .joints
        .iter()
        .any(|j| j.parent == parent || j.child == parent);
    match world {
        Some(w) if parent == "world" && alone && model.links[w].inertia.is_none() => {
            if origin(ctx, n, &element)? != Pose::identity() {
                return Err(unsupported(
                    "a floating joint with an <origin> (the base frame is the child link frame)"
                        .into(),
                ));
            }
            if !model.links.iter().any(|l| l.name == child_link) {
                return Err(ctx.err(
                    n,
                    &element,
                    format!("child link \"{child_link}\" does not exist"),
                ));
            }
            model.links.remove(w);
            model.root = Some(child_link);
            model.floating_base = Some(name);
            Ok(())
        }
        _ => Err(unsupported(format!(
            "joint type \"floating\" from link \"{parent}\": a floating joint is read only \
             from a link named \"world\" without inertia or other joints (the floating base)"
        ))),
    }
}
