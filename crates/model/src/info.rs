//! The `fgdyn info --json` object of a robot (also `fgdyn.Robot.info()` in Python): joints,
//! bodies, links, masses and fixed joints. Shared by the command-line tool and the Python
//! package so both print the same thing; callers with a dynamics crate add the loop part.

use crate::Robot;
use serde_json::{json, Value};

fn limits_json(robot: &Robot, j: usize) -> Value {
    match &robot.joints[j].limits {
        None => Value::Null,
        Some(l) => json!({
            "lower": finite_or_null(l.lower),
            "upper": finite_or_null(l.upper),
            "effort": finite_or_null(l.effort),
            "velocity": finite_or_null(l.velocity),
        }),
    }
}

fn finite_or_null(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// Links of body `b` in `links` order (the body's own link first). One body: O(links); for
/// every body use [`links_by_body`] (one pass).
pub fn body_links(robot: &Robot, b: usize) -> Vec<&crate::LinkFrame> {
    let name = &robot.bodies[b].name;
    let mut v: Vec<_> = robot.links.iter().filter(|l| l.body == Some(b)).collect();
    v.sort_by_key(|l| &l.name != name);
    v
}

/// The links of every body (`[b]` = [`body_links`]`(robot, b)`), in one pass over the links:
/// O(links + bodies), where calling `body_links` per body was O(links × bodies) (20,000 links:
/// 21.8 s).
pub fn links_by_body(robot: &Robot) -> Vec<Vec<&crate::LinkFrame>> {
    let mut out: Vec<Vec<&crate::LinkFrame>> = vec![Vec::new(); robot.bodies.len()];
    for l in &robot.links {
        if let Some(v) = l.body.and_then(|b| out.get_mut(b)) {
            v.push(l);
        }
    }
    for (b, v) in out.iter_mut().enumerate() {
        let name = &robot.bodies[b].name;
        // Stable: the body's own link first, the others in `links` order.
        v.sort_by_key(|l| &l.name != name);
    }
    out
}

/// The body each fixed joint's child link was merged into (`None`: the world), by one name
/// index of the links (O(links + fixed joints), not a search per fixed joint).
pub fn fixed_joint_bodies(robot: &Robot) -> Vec<Option<usize>> {
    let mut by_name = std::collections::HashMap::with_capacity(robot.links.len());
    for l in &robot.links {
        // The first link of a name, as `Robot::link` finds it.
        by_name.entry(l.name.as_str()).or_insert(l.body);
    }
    robot
        .fixed_joints
        .iter()
        .map(|f| by_name.get(f.child_link.as_str()).copied().flatten())
        .collect()
}

/// The `info --json` object.
pub fn info_json(robot: &Robot) -> Value {
    let joints: Vec<Value> = robot
        .joints
        .iter()
        .enumerate()
        .map(|(j, joint)| {
            json!({
                "index": j,
                "name": joint.name,
                "type": joint.kind.name(),
                "axis": [joint.axis.x, joint.axis.y, joint.axis.z],
                "parent_link": joint.parent_link,
                "child_link": joint.child_link,
                "parent_joint": joint.parent.map(|p| robot.joints[p].name.clone()),
                "limits": limits_json(robot, j),
            })
        })
        .collect();
    let grouped = links_by_body(robot);
    let bodies: Vec<Value> = robot
        .bodies
        .iter()
        .zip(&grouped)
        .enumerate()
        .map(|(b, (body, links))| {
            json!({
                "index": b,
                "name": body.name,
                "joint": robot.joints[b].name,
                "mass": body.inertia.mass,
                "com": [body.inertia.com.x, body.inertia.com.y, body.inertia.com.z],
                "links": links.iter().map(|l| l.name.clone()).collect::<Vec<_>>(),
                "merged_links": links.iter().filter(|l| l.name != body.name)
                    .map(|l| l.name.clone()).collect::<Vec<_>>(),
            })
        })
        .collect();
    let links: Vec<Value> = robot
        .links
        .iter()
        .map(|l| {
            json!({
                "name": l.name,
                "mass": l.mass,
                "body": l.body.map(|b| robot.bodies[b].name.clone()),
                "body_index": l.body,
            })
        })
        .collect();
    let fixed: Vec<Value> = robot
        .fixed_joints
        .iter()
        .zip(fixed_joint_bodies(robot))
        .map(|(f, into)| {
            json!({
                "name": f.name,
                "parent_link": f.parent_link,
                "child_link": f.child_link,
                "merged_into": into.map(|b| robot.bodies[b].name.clone()),
            })
        })
        .collect();
    json!({
        "robot": robot.name,
        "source": robot.source,
        "root_link": robot.root_link,
        "dof": robot.dof(),
        "total_mass": robot.total_mass(),
        "moving_mass": robot.moving_mass(),
        "joints": joints,
        "bodies": bodies,
        "links": links,
        "fixed_joints": fixed,
    })
}

/// The type name of a loop-closing joint (`revolute`, `prismatic`, ..., `fixed`).
pub fn loop_type(kind: crate::RawJointKind) -> &'static str {
    match kind {
        crate::RawJointKind::Movable(k) => k.name(),
        crate::RawJointKind::Fixed => "fixed",
    }
}

/// The `loop_joints` array of `info --json` (models with loop-closing joints; the `index`
/// continues after the tree joints). The mobility needs the dynamics: callers add it.
pub fn loop_joints_json(robot: &Robot) -> Value {
    let loops: Vec<Value> = robot
        .loop_joints
        .iter()
        .enumerate()
        .map(|(k, l)| {
            json!({
                "index": robot.dof() + k,
                "name": l.name,
                "type": loop_type(l.kind),
                "axis": [l.axis.x, l.axis.y, l.axis.z],
                "parent_link": l.parent_link,
                "child_link": l.child_link,
            })
        })
        .collect();
    Value::Array(loops)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The one-pass grouping equals the per-body search, on a robot with merged links
    /// (Talos: fixed joints into moving bodies and into the world).
    #[test]
    fn grouping_in_one_pass_equals_per_body_search() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/reference/models/talos_reduced.urdf"
        );
        let robot = Robot::from_urdf_file(path).unwrap();
        assert!(!robot.fixed_joints.is_empty());
        let grouped = links_by_body(&robot);
        assert_eq!(grouped.len(), robot.bodies.len());
        let mut merged = 0;
        for (b, links) in grouped.iter().enumerate() {
            let want: Vec<&str> = body_links(&robot, b)
                .iter()
                .map(|l| l.name.as_str())
                .collect();
            let got: Vec<&str> = links.iter().map(|l| l.name.as_str()).collect();
            assert_eq!(got, want, "body {b}");
            assert_eq!(got[0], robot.bodies[b].name);
            merged += got.len() - 1;
        }
        assert!(merged > 0, "some link is merged into a moving body");
        // Every link is in at most one group, so the grouping is linear in links.
        let total: usize = grouped.iter().map(Vec::len).sum();
        assert_eq!(
            total,
            robot.links.iter().filter(|l| l.body.is_some()).count()
        );
        for (f, into) in robot.fixed_joints.iter().zip(fixed_joint_bodies(&robot)) {
            assert_eq!(into, robot.link(&f.child_link).unwrap().body, "{}", f.name);
        }
    }
}
