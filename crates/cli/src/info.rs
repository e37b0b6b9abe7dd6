//! `fgdyn info`: joints, bodies, links and masses of a model.

use crate::output::{short, table, Align};
use fgdyn_model::Robot;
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
fn body_links(robot: &Robot, b: usize) -> Vec<&fgdyn_model::LinkFrame> {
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

/// The human `info` text.
pub fn info_text(robot: &Robot) -> String {
    use Align::*;
    let mut s = format!(
        "robot \"{}\" ({}), root link \"{}\"\n{} DoF, total mass {} kg (moving bodies {} kg)\n\njoints (the order of every vector):\n",
        robot.name,
        robot.source,
        robot.root_link,
        robot.dof(),
        short(robot.total_mass()),
        short(robot.moving_mass())
    );
    let rows: Vec<Vec<String>> = robot
        .joints
        .iter()
        .enumerate()
        .map(|(j, joint)| {
            let (lo, hi, eff, vel) = match &joint.limits {
                Some(l) => (
                    short(l.lower),
                    short(l.upper),
                    short(l.effort),
                    short(l.velocity),
                ),
                None => ("-".into(), "-".into(), "-".into(), "-".into()),
            };
            vec![
                j.to_string(),
                joint.name.clone(),
                joint.kind.name().to_string(),
                format!(
                    "{} {} {}",
                    short(joint.axis.x),
                    short(joint.axis.y),
                    short(joint.axis.z)
                ),
                joint.parent_link.clone(),
                joint.child_link.clone(),
                lo,
                hi,
                eff,
                vel,
            ]
        })
        .collect();
    s.push_str(&table(
        &[
            "#",
            "name",
            "type",
            "axis",
            "parent link",
            "child link",
            "lower",
            "upper",
            "effort",
            "velocity",
        ],
        &[
            Right, Left, Left, Left, Left, Left, Right, Right, Right, Right,
        ],
        &rows,
    ));
    s.push_str("\nbodies (body i is moved by joint i; links merged through fixed joints):\n");
    let rows: Vec<Vec<String>> = robot
        .bodies
        .iter()
        .enumerate()
        .map(|(b, body)| {
            let merged: Vec<String> = body_links(robot, b)
                .iter()
                .filter(|l| l.name != body.name)
                .map(|l| format!("{} ({} kg)", l.name, short(l.mass)))
                .collect();
            vec![
                b.to_string(),
                body.name.clone(),
                robot.joints[b].name.clone(),
                short(body.inertia.mass),
                if merged.is_empty() {
                    "-".into()
                } else {
                    merged.join(", ")
                },
            ]
        })
        .collect();
    s.push_str(&table(
        &["#", "body", "joint", "mass", "merged links"],
        &[Right, Left, Left, Right, Left],
        &rows,
    ));
    let world: Vec<String> = robot
        .links
        .iter()
        .filter(|l| l.body.is_none())
        .map(|l| format!("{} ({} kg)", l.name, short(l.mass)))
        .collect();
    s.push_str(&format!(
        "\nlinks fixed to the world: {}\n",
        world.join(", ")
    ));
    if !robot.fixed_joints.is_empty() {
        s.push_str("\nfixed joints:\n");
        let rows: Vec<Vec<String>> = robot
            .fixed_joints
            .iter()
            .map(|f| {
                let into = robot
                    .link(&f.child_link)
                    .ok()
                    .and_then(|l| l.body)
                    .map_or("world".to_string(), |b| {
                        format!("body {b} ({})", robot.bodies[b].name)
                    });
                vec![
                    f.name.clone(),
                    f.parent_link.clone(),
                    f.child_link.clone(),
                    into,
                ]
            })
            .collect();
        s.push_str(&table(
            &["name", "parent link", "child link", "merged into"],
            &[Left, Left, Left, Left],
            &rows,
        ));
    }
    s
}
