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

/// Links of body `b` in `links` order (the body's own link first).
pub fn body_links(robot: &Robot, b: usize) -> Vec<&crate::LinkFrame> {
    let name = &robot.bodies[b].name;
    let mut v: Vec<_> = robot.links.iter().filter(|l| l.body == Some(b)).collect();
    v.sort_by_key(|l| &l.name != name);
    v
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
    let bodies: Vec<Value> = robot
        .bodies
        .iter()
        .enumerate()
        .map(|(b, body)| {
            let links = body_links(robot, b);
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
        .map(|f| {
            json!({
                "name": f.name,
                "parent_link": f.parent_link,
                "child_link": f.child_link,
                "merged_into": robot.link(&f.child_link).ok()
                    .and_then(|l| l.body).map(|b| robot.bodies[b].name.clone()),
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
