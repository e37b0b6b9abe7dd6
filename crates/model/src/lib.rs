//! Robot models: links, joints and frames of a fixed-base kinematic tree, read from URDF or
//! SDFormat ([`Robot::from_file`] picks the reader by extension or root element).
//!
//! A [`Robot`] is immutable once built. Its dynamics live on **bodies**: every movable joint `j`
//! moves exactly one body, and body `i = j` (same index) is the child link of that joint with every
//! link hanging from it through fixed joints merged into it (as Pinocchio does). Every URDF link
//! stays queryable as a [`LinkFrame`]: the body it belongs to and its fixed pose on that body.
//!
//! Joints are numbered depth-first from the root, visiting a link's child joints in order of joint
//! name — Pinocchio's (urdfdom's) order, so vectors `q, qd, qdd, tau` line up with Pinocchio's.
//! A joint's parent index is always smaller than its own, so a loop over `0..n` is a forward
//! (base-to-tip) pass and the reverse loop a backward pass.
//!
//! Joint `j` places its child body relative to its parent body by
//! `parent_T_child(q) = parent_T_joint · exp([A_j] q_j)`, with the screw axis `A_j`
//! ([`Joint::screw_axis`]) in the child frame: `[axis; 0]` for revolute joints, `[0; axis]` for
//! prismatic joints (the axis passes through the child frame's origin, as in URDF).
//!
//! **Body frame = joint frame.** The body frame of body `j` is joint `j`'s frame (at q = 0). In
//! URDF that is the child link's frame. In SDFormat a joint's frame sits at the joint's `<pose>`
//! inside its child link, so there the child link frame is offset from its body frame: the
//! link's [`LinkFrame::body_T_link`] holds that offset, and link poses, inertias and external
//! wrenches go through it. Use [`Robot::link`] / [`Robot::link_poses`] for link frames, not the
//! body frames.
//!
//! **Closed loops.** An SDFormat model whose joints close loops is split into a spanning tree
//! (breadth-first from the root, see [`RawModel::allow_loops`]) and the remaining
//! [`Robot::loop_joints`]; the dynamics of the tree ignore the loop joints. URDF cannot express
//! loops: a URDF spanning tree plus a small JSON loop description
//! ([`Robot::with_loops_file`], the form is in [`loop_json`]) gives the same loop joints.
//!
//! **Rigid contacts.** [`Robot::contact`] resolves a [`Contact`] (a point or 6d contact on a
//! link, reported in the link's or the world's frame); [`contact`] documents it and its JSON form
//! (`[{"link": .., "type": "point"|"6d", "frame": "link"|"world"}]`), read by
//! [`Robot::contacts_from_json`].
//!
//! ```
//! let robot = fgdyn_model::Robot::from_urdf_str(r#"
//!   <robot name="pendulum">
//!     <link name="base"/>
//!     <link name="arm"><inertial><mass value="1"/><origin xyz="0 0 -1"/>
//!       <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
//!     <joint name="hinge" type="continuous"><parent link="base"/><child link="arm"/>
//!       <axis xyz="0 1 0"/></joint>
//!   </robot>"#, "pendulum.urdf").unwrap();
//! assert_eq!(robot.dof(), 1);
//! assert_eq!(robot.joints[0].name, "hinge");
//! ```
#![allow(non_snake_case)]

mod build;
pub mod contact;
mod error;
mod range;
pub use range::{all_in_range, in_range, MAX_INPUT};
pub mod floating;
pub mod info;
pub mod json;
mod known;
pub mod loop_json;
mod sdf;
mod urdf;
mod xml;

pub use build::{RawJoint, RawJointKind, RawLink, RawModel};
pub use contact::{Contact, ContactError, ContactFrame, ContactKind};
pub use error::{excerpt, ModelError, QueryError, EXCERPT_CHARS};
use fgdyn_spatial::{screw_exp, Inertia, Pose, Vec3, Vec6, Wrench};
pub use floating::{FloatingBase, JointSlot, ROOT_JOINT};
pub use {known::Known, loop_json::ASSEMBLY_GAP_TOL, xml::MAX_XML_DEPTH};

/// The kind of a movable joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, with limits.
    Revolute,
    /// Rotation about the axis, unlimited.
    Continuous,
    /// Translation along the axis.
    Prismatic,
}

impl Joint {
    /// The joint's motion subspace, classified from its screw axis.
    #[inline]
    pub fn motion(&self) -> JointMotion {
        self.motion
    }
}

impl JointKind {
    /// `true` for revolute and continuous joints.
    pub fn is_revolute(self) -> bool {
        !matches!(self, JointKind::Prismatic)
    }
    /// The URDF name.
    pub fn name(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
        }
    }
}

/// URDF `<limit>`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Lower position limit.
    pub lower: f64,
    /// Upper position limit.
    pub upper: f64,
    /// Maximum effort (0 means unactuated where the loop solvers care).
    pub effort: f64,
    /// Maximum velocity.
    pub velocity: f64,
}

/// The motion subspace of a joint, classified from its screw axis so that `parent_T_child(q)`
/// is computed without the general screw exponential (Pinocchio's RX/RY/RZ/prismatic joints).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointMotion {
    /// Revolute about `sign · e_k` through the origin: a plane rotation by `sign · q`.
    RevoluteAxis {
        /// The axis index (0 = x, 1 = y, 2 = z).
        k: usize,
        /// ±1.
        sign: f64,
    },
    /// Revolute about a unit axis through the origin.
    Revolute(Vec3),
    /// Prismatic along a unit axis.
    Prismatic(Vec3),
    /// Anything else: the general screw exponential.
    Screw,
}

impl JointMotion {
    /// Classifies a screw axis `[ω; v]`.
    pub fn of(s: &Vec6) -> JointMotion {
        let w = Vec3::new(s[0], s[1], s[2]);
        let v = Vec3::new(s[3], s[4], s[5]);
        if w.norm_squared() < 1e-24 {
            return JointMotion::Prismatic(v);
        }
        if v != Vec3::zeros() {
            return JointMotion::Screw;
        }
        let nonzero = (0..3).filter(|&k| w[k] != 0.0).count();
        match (0..3).find(|&k| w[k] != 0.0) {
            Some(k) if nonzero == 1 && w[k].abs() == 1.0 => {
                JointMotion::RevoluteAxis { k, sign: w[k] }
            }
            _ => JointMotion::Revolute(w),
        }
    }
}

/// `parent_T_joint · Rot(e_k, θ)` for the axis `k` with `(k + 1, k + 2) = (K1, K2)` (mod 3):
/// column K1 of the rotation becomes `c a + s b`, column K2 `c b − s a`.
#[inline(always)]
fn rotate_about<const K1: usize, const K2: usize>(pj: &Pose, theta: f64) -> Pose {
    let (s, c) = fgdyn_spatial::sincos::sin_cos(theta);
    let mut rot = pj.rot;
    for r in 0..3 {
        let (a, b) = (pj.rot[(r, K1)], pj.rot[(r, K2)]);
        rot[(r, K1)] = c * a + s * b;
        rot[(r, K2)] = c * b - s * a;
    }
    Pose::new(rot, pj.trans)
}

/// A movable joint; joint `j` moves body `j`.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// URDF name.
    pub name: String,
    /// Revolute, continuous or prismatic.
    pub kind: JointKind,
    /// Unit axis in the child frame.
    pub axis: Vec3,
    /// Screw axis `A_j` in the child (body) frame, [angular; linear].
    pub screw_axis: Vec6,
    /// Parent body, `None` for the fixed base.
    pub parent: Option<usize>,
    /// Pose of the joint frame (= child body frame at q = 0) in the parent body frame
    /// (for the base: in the root link frame, which is the world frame).
    pub parent_T_joint: Pose,
    /// URDF parent link name.
    pub parent_link: String,
    /// Child link name (the body's name).
    pub child_link: String,
    /// URDF limits, if given.
    pub limits: Option<Limits>,
    /// The motion subspace, classified once ([`Joint::motion`]).
    pub(crate) motion: JointMotion,
}

/// A rigid body of the dynamics: the child link of a movable joint plus every link merged into it.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// Name of the joint's child link. For URDF its frame is the body frame; for SDFormat the
    /// body frame is the joint frame and the link sits at its [`LinkFrame::body_T_link`].
    pub name: String,
    /// Spatial inertia in the body frame (merged over fixed joints).
    pub inertia: Inertia,
    /// Child bodies (joint indices whose parent is this body), in joint order.
    pub children: Vec<usize>,
}

/// Every URDF link, movable or merged: where its frame sits.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkFrame {
    /// URDF name.
    pub name: String,
    /// The body it is part of, `None` if it is fixed to the world (the root and links fixed to it).
    pub body: Option<usize>,
    /// Pose of the link frame in the body frame (or in the world when `body` is `None`).
    pub body_T_link: Pose,
    /// Mass of this link alone (before merging).
    pub mass: f64,
}

/// A fixed URDF joint, kept for `info`.
#[derive(Clone, Debug, PartialEq)]
pub struct FixedJoint {
    /// URDF name.
    pub name: String,
    /// Parent link.
    pub parent_link: String,
    /// Child link.
    pub child_link: String,
}

/// A joint that closes a kinematic loop (SDFormat, or a loop description added to a URDF with
/// [`Robot::with_loops_file`]): not part of the spanning tree, so it does
/// not move a body and has no entry in `q`. It constrains its two links: with `θ` its own joint
/// coordinate, the loop is closed when
/// `world_T_parent_body · parent_body_T_joint · exp([A] θ) = world_T_child_body · child_body_T_joint`
/// (for a fixed loop joint, with θ = 0), `A` = [`LoopJoint::screw_axis`]. At the configuration
/// the file was written in (q = 0 for the tree joints) the loop is closed with θ = 0.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopJoint {
    /// Name in the file.
    pub name: String,
    /// Movable kind, or fixed.
    pub kind: RawJointKind,
    /// Unit axis in the joint frame (zero for a fixed joint).
    pub axis: Vec3,
    /// Screw axis in the joint frame: `[axis; 0]` (revolute) or `[0; axis]` (prismatic); zero for
    /// a fixed joint.
    pub screw_axis: Vec6,
    /// Parent link name.
    pub parent_link: String,
    /// Child link name.
    pub child_link: String,
    /// Pose of the joint frame in the parent link frame.
    pub parent_link_T_joint: Pose,
    /// Pose of the joint frame in the child link frame (at θ = 0).
    pub child_link_T_joint: Pose,
    /// The body the parent link belongs to, `None` if it is fixed to the world.
    pub parent: Option<usize>,
    /// Pose of the joint frame in the parent body frame (or in the world when `parent` is `None`).
    pub parent_body_T_joint: Pose,
    /// The body the child link belongs to, `None` if it is fixed to the world.
    pub child: Option<usize>,
    /// Pose of the joint frame in the child body frame (or in the world when `child` is `None`).
    pub child_body_T_joint: Pose,
    /// Limits, if given.
    pub limits: Option<Limits>,
}

/// An immutable robot: a fixed base, or a floating base ([`Robot::with_floating_base`], see
/// [`floating`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    /// Robot name.
    pub name: String,
    /// The file it came from (for messages).
    pub source: String,
    /// Root link (fixed to the world). For URDF its frame is the world frame. For SDFormat the
    /// world frame is the model's world (or the model frame for a model without `<pose>`); the
    /// root is the virtual link `"world"` when joints attach the model to the world, else the
    /// model's one link without a parent joint (or its canonical link), fixed where the file puts
    /// it.
    pub root_link: String,
    /// Movable joints in Pinocchio's depth-first order.
    pub joints: Vec<Joint>,
    /// Bodies, `bodies[i]` moved by `joints[i]`.
    pub bodies: Vec<Body>,
    /// Bodies attached directly to the base (joints with `parent == None`).
    pub base_children: Vec<usize>,
    /// Every URDF link frame, in file order.
    pub links: Vec<LinkFrame>,
    /// Fixed joints, in file order.
    pub fixed_joints: Vec<FixedJoint>,
    /// Joints that close kinematic loops, in file order (for URDF: empty, unless added from a
    /// loop description by [`Robot::with_loops_file`] / [`Robot::with_loops_str`]).
    pub loop_joints: Vec<LoopJoint>,
    /// Inertia of the root link and every link fixed to it, in the root link frame. It moves
    /// only with a floating base.
    pub root_inertia: Inertia,
    /// The free-flyer root joint and the base body it moves; `None` for a fixed base. See
    /// [`floating`] for the representation and the conventions.
    pub floating_base: Option<FloatingBase>,
}

/// The text of a file and its name for messages.
fn read(path: &std::path::Path) -> Result<(String, String), ModelError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
        file: file.clone(),
        source,
    })?;
    Ok((text, file))
}

/// Where an external wrench is expressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WrenchFrame {
    /// About the link frame's origin, in the link's axes.
    Link,
    /// About the world origin, in world axes.
    World,
}

impl Robot {
    /// Reads a URDF file.
    pub fn from_urdf_file(path: impl AsRef<std::path::Path>) -> Result<Robot, ModelError> {
        let (text, file) = read(path.as_ref())?;
        Self::from_urdf_str(&text, &file)
    }

    /// Reads URDF text; `file` names it in error messages.
    pub fn from_urdf_str(text: &str, file: &str) -> Result<Robot, ModelError> {
        urdf::parse(text, file)?.build()
    }

    /// Reads an SDFormat file (`.sdf` or `.world`): its first model (see [`Robot::from_sdf_str`]).
    pub fn from_sdf_file(path: impl AsRef<std::path::Path>) -> Result<Robot, ModelError> {
        let (text, file) = read(path.as_ref())?;
        Self::from_sdf_str(&text, &file)
    }

    /// Reads SDFormat text (versions 1.4 to 1.9; later versions are read with 1.9 semantics);
    /// `file` names it in error messages. The model is the first `<model>` directly under `<sdf>`
    /// or inside the first `<world>` that has one; other models are ignored (use
    /// [`Robot::from_sdf_str_model`] to pick one by name).
    ///
    /// Read: links (`<pose>` in the model frame or `relative_to`/`frame`, `<inertial>`), joints
    /// of type revolute, continuous, prismatic and fixed (`<pose>` in the child link frame unless
    /// `relative_to` says otherwise; `<axis><xyz>` in the joint frame, or the model frame with
    /// `<use_parent_model_frame>` or in SDF 1.4, or `expressed_in`; `<axis><limit>`), model-level
    /// `<frame>`s and the model `<pose>`. Other joint types, nested models and `<include>` are
    /// "not supported yet" errors. SDFormat defaults apply: a link without `<inertial>` has mass
    /// 1 and unit moments; the default axis is z. Each movable joint's body frame is its joint
    /// frame (see the crate docs); loops give [`Robot::loop_joints`].
    pub fn from_sdf_str(text: &str, file: &str) -> Result<Robot, ModelError> {
        sdf::parse(text, file, None)?.build()
    }

    /// Reads the model named `model` from SDFormat text.
    pub fn from_sdf_str_model(text: &str, file: &str, model: &str) -> Result<Robot, ModelError> {
        sdf::parse(text, file, Some(model))?.build()
    }

    /// Reads the model named `model` from an SDFormat file.
    pub fn from_sdf_file_model(
        path: impl AsRef<std::path::Path>,
        model: &str,
    ) -> Result<Robot, ModelError> {
        let (text, file) = read(path.as_ref())?;
        Self::from_sdf_str_model(&text, &file, model)
    }

    /// Reads a URDF or SDFormat file: by extension (`.urdf`; `.sdf`, `.world`), otherwise by the
    /// root element (`<robot>` or `<sdf>`).
    pub fn from_file(path: impl AsRef<std::path::Path>) -> Result<Robot, ModelError> {
        let path = path.as_ref();
        let (text, file) = read(path)?;
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("urdf") => Self::from_urdf_str(&text, &file),
            Some("sdf" | "world") => Self::from_sdf_str(&text, &file),
            _ => Self::from_str_any(&text, &file),
        }
    }

    /// Reads URDF or SDFormat text, chosen by the root element (`<robot>` or `<sdf>`).
    pub fn from_str_any(text: &str, file: &str) -> Result<Robot, ModelError> {
        let doc = xml::parse(text, file)?;
        let root = doc.root_element();
        match root.tag_name().name() {
            "robot" => Self::from_urdf_str(text, file),
            "sdf" => Self::from_sdf_str(text, file),
            other => Err(ModelError::invalid(
                file,
                xml::Lines::new(text).line(root),
                format!("<{other}>"),
                "the root element must be <robot> (URDF) or <sdf> (SDFormat)",
            )),
        }
    }

    /// Adds the loop-closing joints of a loop description file (JSON, e.g. a URDF spanning
    /// tree's `fourbar_loop.json`) to the robot; see [`Robot::with_loops_str`].
    pub fn with_loops_file(self, path: impl AsRef<std::path::Path>) -> Result<Robot, ModelError> {
        let (text, file) = read(path.as_ref())?;
        self.with_loops_str(&text, &file)
    }

    /// Adds the loop-closing joints of a loop description (JSON text; `file` names it in error
    /// messages) to the robot, after any it already has, as [`LoopJoint`]s built like the
    /// SDFormat reader's. The model's configuration q = 0 must be assembled (each closure's two
    /// points coincide there, to [`ASSEMBLY_GAP_TOL`]). With `actuated`, every movable joint not
    /// listed becomes passive (effort limit 0). Errors name the file, the closure or field and
    /// the problem.
    ///
    /// The form: `closure` (one object) or `closures` (an array), each with `name`, `type`
    /// (`revolute_x|y|z`, `prismatic_x|y|z`, `fixed`, or `revolute`/`prismatic` with `axis`;
    /// axes in `body1`'s link frame), `body1` + `point1` (the parent side, a point in its link
    /// frame) and `body2` + `point2`; optional `tree_joints` (checked against the model) and
    /// `actuated`. As in SDFormat, the loop joint frame is at `point2` with `body2`'s link
    /// orientation on the child side; on the parent side (at `point1`) it is oriented so that the
    /// joint coordinate is 0 at q = 0.
    ///
    /// ```
    /// // A planar 2R arm (joints about y, links 1 m along x) whose tip is pinned to the world
    /// // at x = 2: a closed loop with mobility 0.
    /// let arm = fgdyn_model::Robot::from_urdf_str(r#"
    ///   <robot name="pinned">
    ///     <link name="base"/>
    ///     <link name="l1"><inertial><mass value="1"/>
    ///       <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
    ///     <link name="l2"><inertial><mass value="1"/>
    ///       <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
    ///     <joint name="j1" type="continuous"><parent link="base"/><child link="l1"/>
    ///       <axis xyz="0 1 0"/></joint>
    ///     <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
    ///       <origin xyz="1 0 0"/><axis xyz="0 1 0"/></joint>
    ///   </robot>"#, "pinned.urdf").unwrap();
    /// let robot = arm.with_loops_str(r#"
    ///   {"closure": {"name": "pin", "type": "revolute_y",
    ///                "body1": "base", "point1": [2, 0, 0], "body2": "l2", "point2": [1, 0, 0]},
    ///    "tree_joints": ["j1", "j2"], "actuated": ["j1"]}"#, "pinned_loop.json").unwrap();
    /// let pin = &robot.loop_joints[0];
    /// assert_eq!((pin.parent, pin.child), (None, Some(1)));
    /// assert_eq!(robot.joints[1].limits.unwrap().effort, 0.0); // j2 is passive
    ///
    /// // The points must coincide at q = 0.
    /// let err = robot.clone().with_loops_str(r#"{"closure": {"name": "bad", "type": "fixed",
    ///   "body1": "base", "point1": [3, 0, 0], "body2": "l2", "point2": [1, 0, 0]}}"#, "bad.json");
    /// assert!(err.unwrap_err().to_string().starts_with("bad.json: closure \"bad\": "));
    /// ```
    pub fn with_loops_str(self, text: &str, file: &str) -> Result<Robot, ModelError> {
        loop_json::apply(self, text, file)
    }

    /// Number of 1-DoF movable joints (the root joint of a floating base not included: see
    /// [`Robot::nq`], [`Robot::nv`]).
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Gives the root link a free-flyer joint named [`ROOT_JOINT`]: the root link and every link
    /// fixed to it become the moving base body ([`floating`] documents the representation and
    /// the conventions). The base frame is the root link frame: poses that were relative to the
    /// world (base children's `parent_T_joint`, links fixed to the root, loop-joint frames on
    /// the root side) are re-expressed in it. A robot that has a floating base already is
    /// returned as it is.
    ///
    /// ```
    /// let robot = fgdyn_model::Robot::from_urdf_file(concat!(env!("CARGO_MANIFEST_DIR"),
    ///     "/../../tests/reference/models/solo12.urdf")).unwrap().with_floating_base();
    /// assert_eq!((robot.nq(), robot.nv()), (19, 18));
    /// let root = &robot.joint_layout()[0];
    /// assert_eq!((root.name.as_str(), root.nq, root.nv), ("root_joint", 7, 6));
    /// ```
    pub fn with_floating_base(self) -> Robot {
        self.with_floating_base_named(ROOT_JOINT)
    }

    /// [`Robot::with_floating_base`] with the root joint named `name` (a URDF `floating` joint
    /// keeps its name).
    pub fn with_floating_base_named(mut self, name: &str) -> Robot {
        if self.floating_base.is_some() {
            return self;
        }
        let root_T_world = self
            .links
            .iter()
            .find(|l| l.name == self.root_link)
            .map_or_else(Pose::identity, |l| l.body_T_link.inverse());
        for l in self.links.iter_mut().filter(|l| l.body.is_none()) {
            l.body_T_link = root_T_world.compose(&l.body_T_link);
        }
        for j in self.joints.iter_mut().filter(|j| j.parent.is_none()) {
            j.parent_T_joint = root_T_world.compose(&j.parent_T_joint);
        }
        for lj in &mut self.loop_joints {
            if lj.parent.is_none() {
                lj.parent_body_T_joint = root_T_world.compose(&lj.parent_body_T_joint);
            }
            if lj.child.is_none() {
                lj.child_body_T_joint = root_T_world.compose(&lj.child_body_T_joint);
            }
        }
        self.floating_base = Some(FloatingBase {
            joint_name: name.to_string(),
            body: Body {
                name: self.root_link.clone(),
                inertia: self.root_inertia,
                children: self.base_children.clone(),
            },
        });
        self
    }

    /// Entries of `q`: `7 + dof()` with a floating base, else `dof()`.
    pub fn nq(&self) -> usize {
        self.joints.len()
            + if self.floating_base.is_some() {
                floating::ROOT_NQ
            } else {
                0
            }
    }

    /// Entries of `q̇`, `q̈`, `τ`: `6 + dof()` with a floating base, else `dof()`.
    pub fn nv(&self) -> usize {
        self.joints.len()
            + if self.floating_base.is_some() {
                floating::ROOT_NV
            } else {
                0
            }
    }

    /// One value per entry of `q̇`, `q̈`, `τ` from one per joint in `info` order (with a floating
    /// base the root joint's first, its value for its 6 entries).
    pub fn per_velocity_entry<T: Clone>(&self, per_joint: &[T]) -> Vec<T> {
        match (&self.floating_base, per_joint.split_first()) {
            (Some(_), Some((root, joints))) => {
                let mut out = vec![root.clone(); floating::ROOT_NV];
                out.extend_from_slice(joints);
                out
            }
            _ => per_joint.to_vec(),
        }
    }

    /// Every joint's entries in the generalized vectors, in order (the root joint first).
    pub fn joint_layout(&self) -> Vec<JointSlot> {
        let (oq, ov) = match self.floating_base {
            Some(_) => (floating::ROOT_NQ, floating::ROOT_NV),
            None => (0, 0),
        };
        let root = self.floating_base.iter().map(|f| JointSlot {
            name: f.joint_name.clone(),
            nq: oq,
            nv: ov,
            idx_q: 0,
            idx_v: 0,
        });
        root.chain(self.joints.iter().enumerate().map(|(j, joint)| JointSlot {
            name: joint.name.clone(),
            nq: 1,
            nv: 1,
            idx_q: oq + j,
            idx_v: ov + j,
        }))
        .collect()
    }

    /// `q ⊕ dq` (Pinocchio's `integrate`): `dq` has [`Robot::nv`] entries; the joints add,
    /// the root joint of a floating base moves by [`floating::integrate_root`] (the base's body
    /// twist `[dv; dω]`). Derivatives with respect to q of a floating base are taken along it.
    pub fn integrate(&self, q: &[f64], dq: &[f64]) -> Result<Vec<f64>, QueryError> {
        self.split_q(q)?;
        if dq.len() != self.nv() {
            return Err(QueryError::Entries {
                what: "dq".into(),
                got: dq.len(),
                expected: self.nv(),
            });
        }
        let mut out = q.to_vec();
        let (oq, ov) = match self.floating_base {
            Some(_) => {
                let root =
                    floating::integrate_root(&q[..floating::ROOT_NQ], &dq[..floating::ROOT_NV])?;
                out[..floating::ROOT_NQ].copy_from_slice(&root);
                (floating::ROOT_NQ, floating::ROOT_NV)
            }
            None => (0, 0),
        };
        for (x, d) in out[oq..].iter_mut().zip(&dq[ov..]) {
            *x += d;
        }
        Ok(out)
    }

    /// Splits a configuration of [`Robot::nq`] entries into `world_T_base` (the identity for a
    /// fixed base) and the joint positions, checking lengths, finiteness and the quaternion.
    pub fn split_q<'a>(&self, q: &'a [f64]) -> Result<(Pose, &'a [f64]), QueryError> {
        if q.len() != self.nq() {
            return Err(QueryError::Entries {
                what: "q".into(),
                got: q.len(),
                expected: self.nq(),
            });
        }
        let (base, joints) = match self.floating_base {
            Some(_) => {
                let (root, joints) = q.split_at(floating::ROOT_NQ);
                (floating::pose_from_q("q", root)?, joints)
            }
            None => (Pose::identity(), q),
        };
        self.check_vector("q", joints)?;
        Ok((base, joints))
    }

    /// Total mass of the moving bodies (links fixed to the world excluded; with a floating base
    /// every link moves).
    pub fn moving_mass(&self) -> f64 {
        let base = self
            .floating_base
            .as_ref()
            .map_or(0.0, |f| f.body.inertia.mass);
        base + self.bodies.iter().map(|b| b.inertia.mass).sum::<f64>()
    }

    /// Total mass of all links, including those fixed to the world.
    pub fn total_mass(&self) -> f64 {
        self.links.iter().map(|l| l.mass).sum()
    }

    /// Index of a movable joint by name.
    pub fn joint_index(&self, name: &str) -> Result<usize, QueryError> {
        self.joints
            .iter()
            .position(|j| j.name == name)
            .ok_or_else(|| QueryError::UnknownJoint {
                robot: self.name.clone(),
                name: name.to_string(),
            })
    }

    /// Index of a body by the name of its link.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// A link frame by name.
    pub fn link(&self, name: &str) -> Result<&LinkFrame, QueryError> {
        self.links
            .iter()
            .find(|l| l.name == name)
            .ok_or_else(|| QueryError::UnknownLink {
                robot: self.name.clone(),
                name: name.to_string(),
            })
    }

    /// Joint names in order.
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// Checks that a vector has one entry per joint, each [`in_range`].
    pub fn check_vector(&self, what: &str, v: &[f64]) -> Result<(), QueryError> {
        if v.len() != self.dof() {
            return Err(QueryError::Length {
                what: what.to_string(),
                got: v.len(),
                expected: self.dof(),
            });
        }
        for (j, x) in v.iter().enumerate() {
            if !in_range(*x) {
                return Err(QueryError::bad_value(
                    format!("{what}[{}] ({})", j, self.joints[j].name),
                    *x,
                ));
            }
        }
        Ok(())
    }

    /// `parent_T_child(q_j) = parent_T_joint · exp([A_j] q_j)` of joint `j`.
    #[inline]
    pub fn joint_transform(&self, j: usize, q: f64) -> Pose {
        let joint = &self.joints[j];
        let pj = &joint.parent_T_joint;
        match joint.motion() {
            JointMotion::RevoluteAxis { k: 0, sign } => rotate_about::<1, 2>(pj, sign * q),
            JointMotion::RevoluteAxis { k: 1, sign } => rotate_about::<2, 0>(pj, sign * q),
            JointMotion::RevoluteAxis { sign, .. } => rotate_about::<0, 1>(pj, sign * q),
            JointMotion::Revolute(axis) => {
                Pose::new(pj.rot * fgdyn_spatial::rot_about_axis(&axis, q), pj.trans)
            }
            JointMotion::Prismatic(axis) => Pose::new(pj.rot, pj.rot * (axis * q) + pj.trans),
            JointMotion::Screw => self.joint_transform_general(j, q),
        }
    }

    /// [`Robot::joint_transform`] by the general screw exponential (the reference for the
    /// specialised forms).
    pub fn joint_transform_general(&self, j: usize, q: f64) -> Pose {
        let joint = &self.joints[j];
        joint
            .parent_T_joint
            .compose(&screw_exp(&joint.screw_axis, q))
    }

    /// Forward kinematics: world pose of every body, `world_T_body[i]`.
    pub fn forward_kinematics_into(&self, q: &[f64], world_T_body: &mut [Pose]) {
        for j in 0..self.joints.len() {
            let parent_T_child = self.joint_transform(j, q[j]);
            world_T_body[j] = match self.joints[j].parent {
                None => parent_T_child,
                Some(p) => world_T_body[p].compose(&parent_T_child),
            };
        }
    }

    /// Forward kinematics: world pose of every body.
    pub fn forward_kinematics(&self, q: &[f64]) -> Result<Vec<Pose>, QueryError> {
        self.check_vector("q", q)?;
        let mut out = vec![Pose::identity(); self.dof()];
        self.forward_kinematics_into(q, &mut out);
        Ok(out)
    }

    /// World pose of a link frame given the body poses.
    pub fn link_pose(&self, link: &LinkFrame, world_T_body: &[Pose]) -> Pose {
        match link.body {
            None => link.body_T_link,
            Some(b) => world_T_body[b].compose(&link.body_T_link),
        }
    }

    /// World pose of every URDF link frame at `q` ([`Robot::nq`] entries: with a floating
    /// base the root's 7 first), in `links` order.
    pub fn link_poses(&self, q: &[f64]) -> Result<Vec<(String, Pose)>, QueryError> {
        let (world_T_base, q) = self.split_q(q)?;
        let bodies = self.forward_kinematics(q)?;
        Ok(self
            .links
            .iter()
            .map(|l| {
                let pose = world_T_base.compose(&self.link_pose(l, &bodies));
                (l.name.clone(), pose)
            })
            .collect())
    }

    /// Converts an external wrench applied by the environment to link `link` into the wrench on
    /// its body, about the body frame origin in body axes. `None` when the link is fixed to the
    /// world (the wrench then has no effect on the dynamics). With a floating base a link fixed
    /// to the base gives body `dof()` (the base, as the free-flyer algorithms' `ext` slices),
    /// and `world_T_body` (read for [`WrenchFrame::World`]) then holds `dof() + 1` world poses,
    /// the base's last.
    pub fn external_wrench_on_body(
        &self,
        link: &str,
        frame: WrenchFrame,
        wrench: &Wrench,
        world_T_body: &[Pose],
    ) -> Result<Option<(usize, Wrench)>, QueryError> {
        let l = self.link(link)?;
        let b = match (l.body, &self.floating_base) {
            (Some(b), _) => b,
            (None, Some(_)) => self.dof(),
            (None, None) => return Ok(None),
        };
        let in_body = match frame {
            // F_body = Ad(link_T_body)ᵀ F_link, i.e. the link wrench moved to the body frame.
            WrenchFrame::Link => l.body_T_link.act_wrench(wrench),
            // F_body = Ad(world_T_body)ᵀ F_world.
            WrenchFrame::World => world_T_body[b].transpose_act_wrench(wrench),
        };
        Ok(Some((b, in_body)))
    }

    /// The subtree of body `i` (itself and all descendants), in joint order.
    pub fn subtree(&self, i: usize) -> Vec<usize> {
        let mut out = vec![i];
        let mut k = 0;
        while k < out.len() {
            out.extend(self.bodies[out[k]].children.iter().copied());
            k += 1;
        }
        out.sort_unstable();
        out
    }
}
