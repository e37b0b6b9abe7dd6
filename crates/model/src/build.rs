//! From a file-format-neutral description (links and joints as written) to a [`Robot`]:
//! validation, root finding, spanning tree and loop-closing joints (when loops are allowed),
//! Pinocchio's depth-first joint order, fixed-joint merging.

use crate::{
    Body, FixedJoint, Joint, JointKind, JointMotion, Limits, LinkFrame, LoopJoint, ModelError,
    Robot,
};
use fgdyn_spatial::{screw_axis, Inertia, Mat3, Pose, Vec3, Vec6};
use std::collections::{HashMap, VecDeque};

/// A link as written in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct RawLink {
    /// Name.
    pub name: String,
    /// Line in the file (for messages).
    pub line: u32,
    /// Inertia in the link frame, if the link has an inertial.
    pub inertia: Option<Inertia>,
}

/// Joint kinds as written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RawJointKind {
    /// A movable joint.
    Movable(JointKind),
    /// A fixed joint.
    Fixed,
}

/// A joint as written in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct RawJoint {
    /// Name.
    pub name: String,
    /// Line in the file.
    pub line: u32,
    /// Kind.
    pub kind: RawJointKind,
    /// Parent link name.
    pub parent: String,
    /// Child link name.
    pub child: String,
    /// Pose of the joint frame in the parent link frame at q = 0. The child link frame is the
    /// joint frame (URDF) unless [`RawModel::joint_T_child`] lists this joint (SDF).
    pub parent_T_joint: Pose,
    /// Axis in the joint frame (not yet normalised).
    pub axis: Vec3,
    /// Limits.
    pub limits: Option<Limits>,
}

/// A robot as written in a file, before it is checked and ordered.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct RawModel {
    /// Robot name.
    pub name: String,
    /// The file (for messages).
    pub file: String,
    /// Links in file order.
    pub links: Vec<RawLink>,
    /// Joints in file order.
    pub joints: Vec<RawJoint>,
    /// The root link (fixed to the world). `None`: the one link without a parent joint (URDF).
    pub root: Option<String>,
    /// Pose of the root link frame in the world frame (identity for URDF, whose root link frame
    /// is the world frame).
    pub world_T_root: Pose,
    /// Pose of the child link frame in the joint frame at q = 0, by joint name, for joints whose
    /// child link frame is not the joint frame (SDF: a joint's frame is offset inside its child
    /// link). Joints not listed have `joint_T_child = identity` (URDF).
    pub joint_T_child: HashMap<String, Pose>,
    /// The name of a URDF `floating` joint from a `world` link: the built robot has a floating
    /// base ([`Robot::with_floating_base_named`]) whose root joint has this name.
    pub floating_base: Option<String>,
    /// Closed loops allowed (SDF): instead of rejecting a link with two parent joints, `build`
    /// picks a breadth-first spanning tree from the root and returns the other joints as
    /// [`Robot::loop_joints`]. `false` (URDF): the joints must form a tree.
    pub allow_loops: bool,
}

impl RawModel {
    fn err(&self, line: u32, element: String, problem: impl Into<String>) -> ModelError {
        ModelError::invalid(&self.file, line, element, problem)
    }

    /// Checks the tree and builds the [`Robot`].
    pub fn build(self) -> Result<Robot, ModelError> {
        self.check_magnitudes()?;
        let mut link_index: HashMap<&str, usize> = HashMap::new();
        for (k, l) in self.links.iter().enumerate() {
            if link_index.insert(l.name.as_str(), k).is_some() {
                return Err(self.err(
                    l.line,
                    format!("link \"{}\"", l.name),
                    "a second link has this name",
                ));
            }
        }
        let mut seen_joint: HashMap<&str, usize> = HashMap::new();
        // parent joint of every link
        let mut parent_joint: Vec<Option<usize>> = vec![None; self.links.len()];
        for (k, j) in self.joints.iter().enumerate() {
            let element = format!("joint \"{}\"", j.name);
            if seen_joint.insert(j.name.as_str(), k).is_some() {
                return Err(self.err(j.line, element, "a second joint has this name"));
            }
            let Some(&p) = link_index.get(j.parent.as_str()) else {
                return Err(self.err(
                    j.line,
                    element,
                    format!("parent link \"{}\" does not exist", j.parent),
                ));
            };
            let Some(&c) = link_index.get(j.child.as_str()) else {
                return Err(self.err(
                    j.line,
                    element,
                    format!("child link \"{}\" does not exist", j.child),
                ));
            };
            if p == c {
                return Err(self.err(j.line, element, "parent and child are the same link"));
            }
            if let Some(other) = parent_joint[c].filter(|_| !self.allow_loops) {
                return Err(self.err(
                    j.line,
                    element,
                    format!(
                        "link \"{}\" already has parent joint \"{}\": a link with two parents \
                         closes a loop, which a URDF tree cannot express",
                        j.child, self.joints[other].name
                    ),
                ));
            }
            parent_joint[c].get_or_insert(k);
            if let RawJointKind::Movable(_) = j.kind {
                if unit_axis(&j.axis).is_none() {
                    return Err(self.err(j.line, element, "<axis> is zero"));
                }
            }
        }
        let roots: Vec<usize> = (0..self.links.len())
            .filter(|&k| parent_joint[k].is_none())
            .collect();
        let given_root = match &self.root {
            None => None,
            Some(r) => Some(*link_index.get(r.as_str()).ok_or_else(|| {
                self.err(
                    0,
                    format!("robot \"{}\"", self.name),
                    format!("root link \"{r}\" does not exist"),
                )
            })?),
        };
        let root = match (given_root, roots.as_slice()) {
            (Some(r), _) => r,
            (None, [r]) => *r,
            (None, []) => {
                let l = &self.links.first().ok_or_else(|| {
                    self.err(0, format!("robot \"{}\"", self.name), "has no links")
                })?;
                return Err(self.err(
                    l.line,
                    format!("robot \"{}\"", self.name),
                    "no root link: every link has a parent joint, so the joints form a cycle",
                ));
            }
            (None, [a, b, ..]) => {
                return Err(self.err(
                    self.links[*b].line,
                    format!("link \"{}\"", self.links[*b].name),
                    format!(
                        "two root links (links without a parent joint): \"{}\" and \"{}\"",
                        self.links[*a].name, self.links[*b].name
                    ),
                ));
            }
        };
        // child joints of every link, sorted by joint name (urdfdom's std::map order).
        let mut child_joints: Vec<Vec<usize>> = vec![Vec::new(); self.links.len()];
        for (k, j) in self.joints.iter().enumerate() {
            child_joints[link_index[j.parent.as_str()]].push(k);
        }
        for c in &mut child_joints {
            c.sort_by(|a, b| self.joints[*a].name.cmp(&self.joints[*b].name));
        }
        // With loops: a breadth-first spanning tree from the root (child joints by name, the
        // first joint to reach a link wins); every other joint closes a loop.
        let mut loop_joint_ids: Vec<usize> = Vec::new();
        if self.allow_loops {
            let mut reached = vec![false; self.links.len()];
            let mut tree = vec![false; self.joints.len()];
            reached[root] = true;
            let mut queue = VecDeque::from([root]);
            while let Some(l) = queue.pop_front() {
                for &k in &child_joints[l] {
                    let c = link_index[self.joints[k].child.as_str()];
                    if !reached[c] {
                        reached[c] = true;
                        tree[k] = true;
                        queue.push_back(c);
                    }
                }
            }
            if let Some(k) = reached.iter().position(|r| !r) {
                let l = &self.links[k];
                return Err(self.err(
                    l.line,
                    format!("link \"{}\"", l.name),
                    format!(
                        "not connected to the root link \"{}\" (no chain of parent-to-child \
                         joints leads to it; a second floating part is not supported)",
                        self.links[root].name
                    ),
                ));
            }
            for c in &mut child_joints {
                c.retain(|k| tree[*k]);
            }
            loop_joint_ids = (0..self.joints.len()).filter(|k| !tree[*k]).collect();
        }
        let child_offset = |k: usize| -> Pose {
            self.joint_T_child
                .get(self.joints[k].name.as_str())
                .copied()
                .unwrap_or_else(Pose::identity)
        };

        // Depth-first traversal. For each link: its body and pose in the body frame.
        let mut frames: Vec<Option<(Option<usize>, Pose)>> = vec![None; self.links.len()];
        let mut joints: Vec<Joint> = Vec::new();
        let mut bodies: Vec<Body> = Vec::new();
        let mut base_children = Vec::new();
        let mut fixed_joints = Vec::new();
        frames[root] = Some((None, self.world_T_root));
        // explicit stack of joints to visit (reverse order so the first child pops first)
        let mut stack: Vec<usize> = child_joints[root].iter().rev().copied().collect();
        while let Some(k) = stack.pop() {
            let j = &self.joints[k];
            let p = link_index[j.parent.as_str()];
            let c = link_index[j.child.as_str()];
            let (parent_body, body_T_parent) = frames[p].expect("parent visited first");
            let body_T_joint = body_T_parent.compose(&j.parent_T_joint);
            match j.kind {
                RawJointKind::Fixed => {
                    frames[c] = Some((parent_body, body_T_joint.compose(&child_offset(k))));
                    fixed_joints.push((
                        k,
                        FixedJoint {
                            name: j.name.clone(),
                            parent_link: j.parent.clone(),
                            child_link: j.child.clone(),
                        },
                    ));
                }
                RawJointKind::Movable(kind) => {
                    let i = joints.len();
                    let axis = unit_axis(&j.axis).unwrap_or_else(Vec3::z); // checked above
                    joints.push(Joint {
                        name: j.name.clone(),
                        kind,
                        axis,
                        screw_axis: screw_axis(kind.is_revolute(), &axis),
                        motion: JointMotion::of(&screw_axis(kind.is_revolute(), &axis)),
                        parent: parent_body,
                        parent_T_joint: body_T_joint,
                        parent_link: j.parent.clone(),
                        child_link: j.child.clone(),
                        limits: j.limits,
                    });
                    bodies.push(Body {
                        name: j.child.clone(),
                        inertia: Inertia::zero(),
                        children: Vec::new(),
                    });
                    match parent_body {
                        Some(pb) => bodies[pb].children.push(i),
                        None => base_children.push(i),
                    }
                    frames[c] = Some((Some(i), child_offset(k)));
                }
            }
            stack.extend(child_joints[c].iter().rev().copied());
        }
        if let Some(k) = frames.iter().position(|f| f.is_none()) {
            let l = &self.links[k];
            return Err(self.err(
                l.line,
                format!("link \"{}\"", l.name),
                format!(
                    "not connected to the root link \"{}\": its joints form a cycle",
                    self.links[root].name
                ),
            ));
        }
        // Merge inertias into bodies (and the root's, in the root link frame). The inertia of a
        // link that is part of a moving body must be physical (`check_inertia`); that of a link
        // fixed to the world enters no equation of the fixed-base dynamics and is not judged
        // (TIAGo's antennas and Romeo's root "body" in example-robot-data are not positive
        // semi-definite; Pinocchio loads them too).
        let mut links = Vec::with_capacity(self.links.len());
        let mut root_inertia = Inertia::zero();
        for (k, l) in self.links.iter().enumerate() {
            let (body, body_T_link) = frames[k].expect("all visited");
            if let (None, Some(inertia)) = (body, &l.inertia) {
                let root_T_link = self.world_T_root.inv_compose(&body_T_link);
                root_inertia = root_inertia.add(&inertia.transformed(&root_T_link));
            }
            if let (Some(b), Some(inertia)) = (body, &l.inertia) {
                check_inertia(
                    &self.file,
                    l.line,
                    &format!("link \"{}\" <inertial>", l.name),
                    inertia.mass,
                    &inertia.inertia_com,
                )?;
                let merged = bodies[b].inertia.add(&inertia.transformed(&body_T_link));
                if !merged.matrix().iter().all(|x| x.is_finite()) {
                    return Err(self.err(
                        l.line,
                        format!("link \"{}\" <inertial>", l.name),
                        format!(
                            "merged into body \"{}\", the inertia is not finite (numbers too large)",
                            bodies[b].name
                        ),
                    ));
                }
                bodies[b].inertia = merged;
            }
            links.push(LinkFrame {
                name: l.name.clone(),
                body,
                body_T_link,
                mass: l.inertia.map_or(0.0, |i| i.mass),
            });
        }
        if !links.iter().map(|l| l.mass).sum::<f64>().is_finite() {
            return Err(self.err(
                0,
                format!("robot \"{}\"", self.name),
                "the total mass of the links is not finite (masses too large)",
            ));
        }
        fixed_joints.sort_by_key(|(k, _)| *k);
        let loop_joints = loop_joint_ids
            .into_iter()
            .map(|k| {
                let j = &self.joints[k];
                let p = link_index[j.parent.as_str()];
                let c = link_index[j.child.as_str()];
                let (parent, body_T_p) = frames[p].expect("all visited");
                let (child, body_T_c) = frames[c].expect("all visited");
                let child_link_T_joint = child_offset(k).inverse();
                let (axis, screw) = match j.kind {
                    RawJointKind::Movable(kind) => {
                        let a = unit_axis(&j.axis).unwrap_or_else(Vec3::z); // checked above
                        (a, screw_axis(kind.is_revolute(), &a))
                    }
                    RawJointKind::Fixed => (Vec3::zeros(), Vec6::zeros()),
                };
                LoopJoint {
                    name: j.name.clone(),
                    kind: j.kind,
                    axis,
                    screw_axis: screw,
                    parent_link: j.parent.clone(),
                    child_link: j.child.clone(),
                    parent_link_T_joint: j.parent_T_joint,
                    child_link_T_joint,
                    parent,
                    parent_body_T_joint: body_T_p.compose(&j.parent_T_joint),
                    child,
                    child_body_T_joint: body_T_c.compose(&child_link_T_joint),
                    limits: j.limits,
                }
            })
            .collect();
        let robot = Robot {
            name: self.name.clone(),
            source: self.file.clone(),
            root_link: self.links[root].name.clone(),
            joints,
            bodies,
            base_children,
            links,
            fixed_joints: fixed_joints.into_iter().map(|(_, f)| f).collect(),
            loop_joints,
            root_inertia,
            floating_base: None,
        };
        Ok(match &self.floating_base {
            Some(name) => robot.with_floating_base_named(name),
            None => robot,
        })
    }
}

/// The largest magnitude of a mass (kg), an inertia entry (kg m²) or an offset (m) a model may
/// hold: beyond it, products of a few such numbers in the equations of motion overflow double
/// precision (1e308), and which formulation overflows first depends on which exact zeros it
/// multiplies, so the classical algorithms and the factor graph would not even agree on
/// whether there is an answer. 1e100 is far beyond anything physical (the observable
/// universe holds about 1e53 kg).
pub const MAX_MAGNITUDE: f64 = 1e100;

impl RawModel {
    /// Refuses masses, inertia entries and offsets above [`MAX_MAGNITUDE`], naming the element.
    fn check_magnitudes(&self) -> Result<(), ModelError> {
        let over = |what: &str, v: f64| {
            (v.abs() > MAX_MAGNITUDE).then(|| {
                format!(
                    "{what} {v:e} is beyond {MAX_MAGNITUDE:e}: products of such numbers in the \
                     equations of motion overflow double precision"
                )
            })
        };
        for l in &self.links {
            let Some(i) = &l.inertia else { continue };
            let problem = over("the mass", i.mass)
                .or_else(|| over("an inertia entry", i.inertia_com.amax()))
                .or_else(|| over("the centre-of-mass offset", i.com.amax()));
            if let Some(p) = problem {
                return Err(self.err(l.line, format!("link \"{}\" <inertial>", l.name), p));
            }
        }
        for j in &self.joints {
            if let Some(p) = over("the joint offset", j.parent_T_joint.trans.amax()) {
                return Err(self.err(j.line, format!("joint \"{}\" <origin>", j.name), p));
            }
        }
        Ok(())
    }
}

/// Relative tolerance of the inertia test of [`check_inertia`]: about the rounding of numbers
/// written with 6 significant digits, as URDF exporters write them.
pub const INERTIA_TOL: f64 = 1e-6;

/// Checks a link's mass (the readers, for every `<inertial>`; finiteness is their number test).
pub(crate) fn check_mass(
    file: &str,
    line: u32,
    element: &str,
    mass: f64,
) -> Result<(), ModelError> {
    if mass < 0.0 {
        return Err(ModelError::invalid(
            file,
            line,
            element,
            format!("negative mass {mass}"),
        ));
    }
    Ok(())
}

/// Checks the rotational inertia of a link that is part of a moving body (see
/// [`RawModel::build`]); `element` names it in messages.
///
/// The rotational inertia `I` about the centre of mass (its symmetric part) must be positive
/// semi-definite up to a tolerance relative to its scale and to the mass `m`: an eigenvalue
/// below `−INERTIA_TOL · s`, `s = max(|λ|max, m · 1 m²)`, is refused. So an inertia that is
/// zero but for rounding noise (all zeros but an `ixz` of 2.4e-35) passes, and one that is
/// wrong beyond the precision of its numbers does not. Not checked (as in Pinocchio): the
/// triangle inequalities of the principal moments, and a nonzero inertia of a massless link;
/// both give well-defined dynamics.
pub(crate) fn check_inertia(
    file: &str,
    line: u32,
    element: &str,
    mass: f64,
    inertia: &Mat3,
) -> Result<(), ModelError> {
    // Normalised by the largest entry so that huge (finite) values cannot overflow to inf/NaN,
    // which would make the eigenvalue test pass silently.
    let norm = inertia.amax().max(f64::MIN_POSITIVE);
    let sym = (inertia / norm + inertia.transpose() / norm) * 0.5;
    let eig = sym.symmetric_eigenvalues();
    // In units of `norm`; `mass / norm` may be +inf (an inertia negligible next to the mass).
    let scale = eig.iter().fold(mass / norm, |m, e| m.max(e.abs()));
    if let Some(e) = eig
        .iter()
        .find(|e| e.is_nan() || **e < -INERTIA_TOL * scale)
    {
        return Err(ModelError::invalid(
            file,
            line,
            element,
            format!(
                "inertia is not positive semi-definite: eigenvalue {:.6e} kg m^2, beyond the \
                 tolerance {:.1e} kg m^2 (the largest eigenvalue {:.6e}, the mass {mass} kg)",
                e * norm,
                INERTIA_TOL * scale * norm,
                eig.max() * norm,
            ),
        ));
    }
    Ok(())
}

/// `v / |v|` computed without overflow or underflow (scaled by its largest entry first);
/// `None` when `v` is zero (norm below 1e-12) or not finite.
pub(crate) fn unit_axis(v: &Vec3) -> Option<Vec3> {
    let amax = v.amax();
    if !amax.is_finite() || amax == 0.0 {
        return None;
    }
    let scaled = v / amax;
    let n = scaled.norm();
    if amax * n < 1e-12 {
        return None;
    }
    Some(scaled / n)
}
