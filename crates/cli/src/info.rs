//! `fgdyn info`: joints, bodies, links and masses of a model.

use crate::output::{short, table, Align};
pub use fgdyn_model::info::info_json;
use fgdyn_model::info::{fixed_joint_bodies, links_by_body};
use fgdyn_model::Robot;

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
    let grouped = links_by_body(robot);
    let rows: Vec<Vec<String>> = robot
        .bodies
        .iter()
        .zip(&grouped)
        .enumerate()
        .map(|(b, (body, links))| {
            let merged: Vec<String> = links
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
            .zip(fixed_joint_bodies(robot))
            .map(|(f, into)| {
                let into = into.map_or("world".to_string(), |b| {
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
