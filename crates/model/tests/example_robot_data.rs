//! Every URDF of the example-robot-data package (pip) that Pinocchio loads, loaded by fgdyn:
//! the same DoF, joint names and order, and masses (every body, the moving total, the mass
//! fixed to the world) as Pinocchio's, which are tests/reference/example_robot_data.json
//! (written by tools/erd_reference.py with pin).
//!
//! The URDFs come from `pip install example-robot-data` into a venv under target/
//! (tools/example_robot_data.sh; tools/test.sh runs it and passes the folder in
//! `FGDYN_EXAMPLE_ROBOT_DATA`). Without pip the test is skipped with a loud message, except
//! under CI (`CI` set), where it fails.

use fgdyn_model::Robot;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The robots/ folder of example-robot-data, installing it if needed; `Err` says why not.
fn robots_dir() -> Result<PathBuf, String> {
    if let Some(d) = std::env::var_os("FGDYN_EXAMPLE_ROBOT_DATA") {
        return Ok(PathBuf::from(d));
    }
    let out = std::process::Command::new("bash")
        .arg(repo().join("tools/example_robot_data.sh"))
        .output()
        .map_err(|e| format!("cannot run bash: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "tools/example_robot_data.sh failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()))
}

/// Files fgdyn refuses although Pinocchio loads them: a link of a moving body has an inertia
/// that is not positive semi-definite beyond the tolerance (checked with numpy's eigvalsh on
/// the file's numbers: LHipPitch_link −2.72e-3 against a largest eigenvalue of 5.40e-2,
/// RHipPitch_link −2.82e-3 / 5.43e-2). The link named in the message.
const REFUSED: [(&str, &str); 1] = [(
    "romeo_description/urdf/romeo_laas_small.urdf",
    "link \"LHipPitch_link\" <inertial>: inertia is not positive semi-definite",
)];

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn every_example_robot_data_urdf_loads_like_pinocchio() {
    let dir = match robots_dir() {
        Ok(d) => d,
        Err(why) if std::env::var_os("CI").is_none() => {
            eprintln!(
                "\n!!!!!!!!\n!!! SKIPPED every_example_robot_data_urdf_loads_like_pinocchio: \
                 example-robot-data is not available ({why})\n!!!!!!!!\n"
            );
            return;
        }
        Err(why) => panic!("example-robot-data is needed under CI: {why}"),
    };
    let reference = repo().join("tests/reference/example_robot_data.json");
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&reference).unwrap()).unwrap();
    let models = doc["models"].as_array().unwrap();
    let mut problems = Vec::new();
    let mut compared = 0;
    for m in models {
        let file = m["file"].as_str().unwrap();
        let Some(nv) = m["nv"].as_u64() else {
            continue; // Pinocchio does not load it either
        };
        let refused = REFUSED.iter().find(|(f, _)| *f == file);
        let robot = match (Robot::from_urdf_file(dir.join(file)), refused) {
            (Err(e), Some((_, why))) if e.to_string().contains(why) => {
                compared += 1;
                continue;
            }
            (Ok(_), Some(_)) => {
                problems.push(format!("{file}: loads, but its inertia is not physical"));
                continue;
            }
            (Ok(r), None) => r,
            (Err(e), _) => {
                problems.push(format!("{file}: refused: {e}"));
                continue;
            }
        };
        compared += 1;
        let joints: Vec<&str> = m["joints"]
            .as_array()
            .unwrap()
            .iter()
            .map(|j| j.as_str().unwrap())
            .collect();
        if robot.dof() as u64 != nv || robot.joint_names() != joints {
            problems.push(format!(
                "{file}: joints {:?}, Pinocchio's {joints:?}",
                robot.joint_names()
            ));
            continue;
        }
        for (j, want) in m["body_masses"].as_array().unwrap().iter().enumerate() {
            let (got, want) = (robot.bodies[j].inertia.mass, want.as_f64().unwrap());
            if !close(got, want) {
                problems.push(format!("{file}: body {j} mass {got}, Pinocchio's {want}"));
            }
        }
        let moving = m["moving_mass"].as_f64().unwrap();
        if !close(robot.moving_mass(), moving) {
            problems.push(format!(
                "{file}: moving mass {}, Pinocchio's {moving}",
                robot.moving_mass()
            ));
        }
        // Pinocchio merges the links fixed to the world into its universe body.
        let fixed = robot.total_mass() - robot.moving_mass();
        let universe = m["universe_mass"].as_f64().unwrap();
        if !close(fixed, universe) {
            problems.push(format!(
                "{file}: mass fixed to the world {fixed}, Pinocchio's {universe}"
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    let loaded = models.iter().filter(|m| m["nv"].is_u64()).count();
    assert_eq!(compared, loaded);
    assert!(loaded >= 68, "{loaded}");
    eprintln!(
        "{} example-robot-data URDFs agree with Pinocchio, {} refused for their inertia",
        compared - REFUSED.len(),
        REFUSED.len()
    );
}
