//! Input parsing, independent of the solution method: a JSON Lines case of `fgdyn solve`, or the
//! `--q/--qd/--qdd/--tau` flags of the human commands, becomes a [`Case`].
//!
//! Every error message names the field, the joint (index and name) or link, and the problem; the
//! caller adds the `line N: ` prefix.

use fgdyn_classic::{Gravity, Known};
use fgdyn_model::json::type_name;
use fgdyn_model::{excerpt, Contact, Robot, WrenchFrame};
use fgdyn_spatial::{Vec3, Wrench};
use serde_json::{Map, Value};

pub use crate::error::CaseError;

fn err<T>(msg: impl Into<String>) -> Result<T, CaseError> {
    Err(CaseError(msg.into()))
}

/// A wrench applied by the environment to a URDF link.
#[derive(Clone, Debug, PartialEq)]
pub struct ExtWrench {
    /// Any URDF link (also one merged into a body through fixed joints).
    pub link: String,
    /// `[mx, my, mz, fx, fy, fz]`: torque then force.
    pub wrench: Wrench,
    /// About the link origin in link axes, or about the world origin in world axes.
    pub frame: WrenchFrame,
}

/// One dynamics problem, every vector in the robot's joint order.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Per joint: which of q̈ and τ is given.
    pub known: Vec<Known>,
    /// Known accelerations (entries of joints with `Known::Tau` are 0 and ignored).
    pub qdd: Vec<f64>,
    /// Known torques (entries of joints with `Known::Qdd` are 0 and ignored).
    pub tau: Vec<f64>,
    /// Gravity of this case, `None` = the command's default.
    pub gravity: Option<Gravity>,
    /// External wrenches, in input order.
    pub ext_wrenches: Vec<ExtWrench>,
    /// Rigid contacts (the case's `"contacts"`, else `--contacts`); `None`: no contacts.
    pub contacts: Option<Vec<fgdyn_model::Contact>>,
}

/// Which problem a case is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Every q̈ given: τ by inverse dynamics.
    Inverse,
    /// Every τ given: q̈ by forward dynamics.
    Forward,
    /// A mix: hybrid dynamics.
    Hybrid,
}

impl Kind {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Inverse => "inverse",
            Kind::Forward => "forward",
            Kind::Hybrid => "hybrid",
        }
    }
}

impl Case {
    /// Inverse if every q̈ is known (also for a robot without joints), forward if every τ is,
    /// hybrid otherwise.
    pub fn kind(&self) -> Kind {
        if self.known.iter().all(|k| *k == Known::Qdd) {
            Kind::Inverse
        } else if self.known.iter().all(|k| *k == Known::Tau) {
            Kind::Forward
        } else {
            Kind::Hybrid
        }
    }

    /// Builds a case from per-joint optional values: q and qd must be complete, and each joint
    /// needs exactly one of qdd and tau.
    pub fn from_parts(
        robot: &Robot,
        q: Partial,
        qd: Partial,
        qdd: Partial,
        tau: Partial,
        gravity: Option<Gravity>,
        ext_wrenches: Vec<ExtWrench>,
    ) -> Result<Case, CaseError> {
        let q = complete(robot, "q", q)?;
        let qd = complete(robot, "qd", qd)?;
        let n = robot.dof();
        let (mut known, mut a, mut t) = (Vec::with_capacity(n), vec![0.0; n], vec![0.0; n]);
        for (j, joint) in robot.joints.iter().enumerate() {
            let name = &joint.name;
            match (qdd[j], tau[j]) {
                (Some(x), None) => {
                    known.push(Known::Qdd);
                    a[j] = x;
                }
                (None, Some(x)) => {
                    known.push(Known::Tau);
                    t[j] = x;
                }
                (Some(_), Some(_)) => {
                    return err(format!(
                        "joint {j} (\"{name}\"): both qdd and tau are given; give exactly one"
                    ))
                }
                (None, None) => {
                    return err(format!(
                        "joint {j} (\"{name}\"): neither qdd nor tau is given; give exactly one"
                    ))
                }
            }
        }
        Ok(Case {
            q,
            qd,
            known,
            qdd: a,
            tau: t,
            gravity,
            ext_wrenches,
            contacts: None,
        })
    }
}

/// One optional value per joint, in joint order.
pub type Partial = Vec<Option<f64>>;

fn complete(robot: &Robot, what: &str, v: Partial) -> Result<Vec<f64>, CaseError> {
    v.iter()
        .enumerate()
        .map(|(j, x)| {
            x.ok_or_else(|| {
                CaseError(format!(
                    "{what}: no value for joint {j} (\"{}\"); {what} is required for every joint",
                    robot.joints[j].name
                ))
            })
        })
        .collect()
}

fn joint_list(robot: &Robot) -> String {
    robot.joint_names().join(", ")
}

fn finite(what: impl FnOnce() -> String, x: f64) -> Result<f64, CaseError> {
    if x.is_finite() {
        Ok(x)
    } else {
        err(format!("{} is not a finite number: {x}", what()))
    }
}

// ---------------------------------------------------------------------------------------------
// JSON Lines cases
// ---------------------------------------------------------------------------------------------

/// The fields a case may have.
pub const CASE_FIELDS: [&str; 6] = ["q", "qd", "qdd", "tau", "gravity", "external_wrenches"];
const WRENCH_FIELDS: [&str; 3] = ["link", "wrench", "frame"];

/// A short rendering of a JSON value for messages.
fn show(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 40 {
        let cut: String = s.chars().take(40).collect();
        format!("{cut}...")
    } else {
        s
    }
}

fn json_number(what: impl Fn() -> String, v: &Value) -> Result<f64, CaseError> {
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) => finite(what, x),
            None => err(format!("{} is not representable as a number: {n}", what())),
        },
        Value::String(s)
            if matches!(
                s.to_ascii_lowercase().as_str(),
                "nan" | "inf" | "+inf" | "-inf" | "infinity" | "+infinity" | "-infinity"
            ) =>
        {
            err(format!(
                "{} is {} (a string), not a finite number: NaN and infinities are not allowed",
                what(),
                show(v)
            ))
        }
        other => err(format!(
            "{} is not a number: {} ({})",
            what(),
            show(other),
            type_name(other)
        )),
    }
}

/// A joint vector from JSON: an array in joint order or an object keyed by joint name.
/// `nullable`: a `null` entry (or a joint missing from the object) means "not given".
fn json_vector(robot: &Robot, what: &str, v: &Value, nullable: bool) -> Result<Partial, CaseError> {
    let n = robot.dof();
    let entry = |j: usize, x: &Value| -> Result<Option<f64>, CaseError> {
        let name = &robot.joints[j].name;
        if x.is_null() {
            if nullable {
                return Ok(None);
            }
            return err(format!(
                "{what}[{j}] (\"{name}\") is null; {what} is required for every joint"
            ));
        }
        json_number(|| format!("{what}[{j}] (\"{name}\")"), x).map(Some)
    };
    match v {
        Value::Array(items) => {
            if items.len() != n {
                return err(format!(
                    "{what} has {} entries but the robot has {n} joints ({})",
                    items.len(),
                    joint_list(robot)
                ));
            }
            items.iter().enumerate().map(|(j, x)| entry(j, x)).collect()
        }
        Value::Object(map) => {
            let mut out = vec![None; n];
            for (name, x) in map {
                let j = robot.joint_index(name).map_err(|e| {
                    CaseError(format!("{what}: {e} (joints: {})", joint_list(robot)))
                })?;
                out[j] = entry(j, x)?;
            }
            Ok(out)
        }
        other => err(format!(
            "{what} must be an array of {n} numbers or an object keyed by joint name, got {}",
            type_name(other)
        )),
    }
}

fn json_gravity(v: &Value) -> Result<Option<Gravity>, CaseError> {
    match v {
        Value::Null => Ok(None),
        Value::Array(items) if items.len() == 3 => {
            let mut g = [0.0; 3];
            for (k, x) in items.iter().enumerate() {
                g[k] = json_number(|| format!("gravity[{k}]"), x)?;
            }
            Ok(Some(Gravity(Vec3::new(g[0], g[1], g[2]))))
        }
        Value::Array(items) => err(format!(
            "gravity must have 3 entries [gx, gy, gz], got {}",
            items.len()
        )),
        other => err(format!(
            "gravity must be an array [gx, gy, gz], got {}",
            type_name(other)
        )),
    }
}

pub(crate) fn json_wrench(robot: &Robot, k: usize, v: &Value) -> Result<ExtWrench, CaseError> {
    let what = format!("external_wrenches[{k}]");
    let Value::Object(map) = v else {
        return err(format!(
            "{what} must be an object {{\"link\": NAME, \"wrench\": [mx,my,mz,fx,fy,fz], \"frame\": \"link\"|\"world\"}}, got {}",
            type_name(v)
        ));
    };
    for key in map.keys() {
        if !WRENCH_FIELDS.contains(&key.as_str()) {
            return err(format!(
                "{what}: unknown field \"{}\" (expected link, wrench, frame)",
                excerpt(key)
            ));
        }
    }
    let link = match map.get("link") {
        Some(Value::String(s)) => s.clone(),
        None | Some(Value::Null) => return err(format!("{what}: missing field \"link\"")),
        Some(other) => {
            return err(format!(
                "{what}.link must be a link name (a string), got {}",
                type_name(other)
            ))
        }
    };
    robot.link(&link).map_err(|e| {
        let links: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        CaseError(format!("{what}: {e} (links: {})", links.join(", ")))
    })?;
    let wrench = match map.get("wrench") {
        None | Some(Value::Null) => return err(format!("{what}: missing field \"wrench\"")),
        Some(Value::Array(items)) if items.len() == 6 => {
            let mut w = Wrench::zeros();
            for (i, x) in items.iter().enumerate() {
                w[i] = json_number(|| format!("{what}.wrench[{i}]"), x)?;
            }
            w
        }
        Some(Value::Array(items)) => {
            return err(format!(
                "{what}.wrench must have 6 entries [mx, my, mz, fx, fy, fz], got {}",
                items.len()
            ))
        }
        Some(other) => {
            return err(format!(
                "{what}.wrench must be an array [mx, my, mz, fx, fy, fz], got {}",
                type_name(other)
            ))
        }
    };
    let frame = match map.get("frame") {
        None | Some(Value::Null) => WrenchFrame::Link,
        Some(Value::String(s)) if s == "link" => WrenchFrame::Link,
        Some(Value::String(s)) if s == "world" => WrenchFrame::World,
        Some(other) => {
            return err(format!(
                "{what}.frame must be \"link\" or \"world\", got {}",
                show(other)
            ))
        }
    };
    Ok(ExtWrench {
        link,
        wrench,
        frame,
    })
}

/// Parses one JSON Lines case (the line without its newline).
/// `contacts`: those of a case without its own `"contacts"` (`solve --contacts FILE`).
pub fn parse_json_case(robot: &Robot, line: &str, contacts: &[Contact]) -> Result<Case, CaseError> {
    let value: Value = fgdyn_model::json::parse_strict(line).map_err(|e| {
        if e.is_data() {
            return CaseError(e.to_string()); // a field given twice
        }
        let hint = if ["NaN", "Infinity", "inf"].iter().any(|t| line.contains(t)) {
            " (NaN and infinities are not JSON numbers; every value must be finite)"
        } else {
            ""
        };
        CaseError(format!("not valid JSON: {e}{hint}"))
    })?;
    let Value::Object(obj) = value else {
        return err(format!(
            "a case must be a JSON object {{\"q\": .., \"qd\": .., \"qdd\"|\"tau\": ..}}, got {}",
            type_name(&value)
        ));
    };
    parse_case_object(robot, &obj, contacts)
}

fn parse_case_object(
    robot: &Robot,
    obj: &Map<String, Value>,
    default_contacts: &[Contact],
) -> Result<Case, CaseError> {
    for key in obj.keys() {
        if !CASE_FIELDS.contains(&key.as_str()) && key != crate::contacts_cmd::FIELD {
            return err(format!(
                "unknown field \"{}\" (expected {}, {})",
                excerpt(key),
                CASE_FIELDS.join(", "),
                crate::contacts_cmd::FIELD
            ));
        }
    }
    let none = vec![None; robot.dof()];
    let required = |what: &str| -> Result<Partial, CaseError> {
        match obj.get(what) {
            None | Some(Value::Null) => err(format!(
                "missing field \"{what}\" ({what} is required for every joint)"
            )),
            Some(v) => json_vector(robot, what, v, false),
        }
    };
    let optional = |what: &str| -> Result<Partial, CaseError> {
        match obj.get(what) {
            None | Some(Value::Null) => Ok(none.clone()),
            Some(v) => json_vector(robot, what, v, true),
        }
    };
    let q = required("q")?;
    let qd = required("qd")?;
    let qdd = optional("qdd")?;
    let tau = optional("tau")?;
    let gravity = match obj.get("gravity") {
        None => None,
        Some(v) => json_gravity(v)?,
    };
    let ext = match obj.get("external_wrenches") {
        None | Some(Value::Null) => Vec::new(),
        Some(Value::Array(items)) => items
            .iter()
            .enumerate()
            .map(|(k, w)| json_wrench(robot, k, w))
            .collect::<Result<_, _>>()?,
        Some(other) => {
            return err(format!(
                "external_wrenches must be an array, got {}",
                type_name(other)
            ))
        }
    };
    let contacts = crate::contacts_cmd::case_contacts(robot, obj, default_contacts)
        .map_err(|e| CaseError(e.to_string()))?;
    let mut case = Case::from_parts(robot, q, qd, qdd, tau, gravity, ext)?;
    case.contacts = contacts;
    Ok(case)
}

// ---------------------------------------------------------------------------------------------
// Command-line vectors
// ---------------------------------------------------------------------------------------------

fn cli_number(what: impl Fn() -> String, text: &str) -> Result<f64, CaseError> {
    let t = text.trim();
    match t.parse::<f64>() {
        Ok(x) => finite(what, x),
        Err(_) => err(format!("{} is not a number: \"{t}\"", what())),
    }
}

/// A joint vector flag: `0.1,0.2,..` (one value per joint in `info` order) or
/// `name=value,name=value` (any subset; the caller decides what must be complete).
pub fn parse_cli_vector(robot: &Robot, flag: &str, text: &str) -> Result<Partial, CaseError> {
    let n = robot.dof();
    let items: Vec<&str> = text.split(',').map(str::trim).collect();
    if text.trim().is_empty() {
        return err(format!("{flag}: no values given"));
    }
    let named = items.iter().filter(|s| s.contains('=')).count();
    if named == 0 {
        if items.len() != n {
            return err(format!(
                "{flag} has {} values but the robot has {n} joints ({}); give one value per joint in this order, or name=value pairs",
                items.len(),
                joint_list(robot)
            ));
        }
        return items
            .iter()
            .enumerate()
            .map(|(j, s)| {
                cli_number(|| format!("{flag}[{j}] (\"{}\")", robot.joints[j].name), s).map(Some)
            })
            .collect();
    }
    if named != items.len() {
        return err(format!(
            "{flag}: mixes plain values and name=value pairs in \"{text}\"; use one form"
        ));
    }
    let mut out = vec![None; n];
    for item in items {
        let (name, value) = item.split_once('=').unwrap_or((item, ""));
        let name = name.trim();
        let j = robot
            .joint_index(name)
            .map_err(|e| CaseError(format!("{flag}: {e} (joints: {})", joint_list(robot))))?;
        if out[j].is_some() {
            return err(format!("{flag}: joint \"{name}\" is given twice"));
        }
        out[j] = Some(cli_number(|| format!("{flag} {name}"), value)?);
    }
    Ok(out)
}

/// `--gravity X,Y,Z`.
pub fn parse_cli_gravity(text: &str) -> Result<Gravity, CaseError> {
    let items: Vec<&str> = text.split(',').collect();
    if items.len() != 3 {
        return err(format!(
            "--gravity needs 3 comma-separated values X,Y,Z, got \"{text}\""
        ));
    }
    let mut g = [0.0; 3];
    for (k, s) in items.iter().enumerate() {
        g[k] = cli_number(|| format!("--gravity[{k}]"), s)?;
    }
    Ok(Gravity(Vec3::new(g[0], g[1], g[2])))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> Robot {
        Robot::from_urdf_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/planar_rr.urdf"
        ))
        .unwrap()
    }

    #[test]
    fn kinds() {
        let r = robot();
        let c = parse_json_case(&r, r#"{"q":[0,0],"qd":[0,0],"qdd":[1,2]}"#, &[]).unwrap();
        assert_eq!(c.kind(), Kind::Inverse);
        let c = parse_json_case(
            &r,
            r#"{"q":[0,0],"qd":[0,0],"tau":{"joint2":1,"joint1":2}}"#,
            &[],
        )
        .unwrap();
        assert_eq!(c.kind(), Kind::Forward);
        assert_eq!(c.tau, vec![2.0, 1.0]);
        let c = parse_json_case(
            &r,
            r#"{"q":[0,0],"qd":[0,0],"qdd":[1,null],"tau":[null,3]}"#,
            &[],
        )
        .unwrap();
        assert_eq!(c.kind(), Kind::Hybrid);
        assert_eq!(c.known, vec![Known::Qdd, Known::Tau]);
    }

    #[test]
    fn fields_given_twice_are_refused() {
        // serde_json keeps the last value: a second "qdd" turned a case into another one.
        let r = robot();
        for (text, field) in [
            (r#"{"q":[0,0],"q":[1,1],"qd":[0,0],"qdd":[1,2]}"#, "q"),
            (
                r#"{"q":[0,0],"qd":[0,0],"qdd":[1,2],"qdd":[1,null],"tau":[null,3]}"#,
                "qdd",
            ),
            (
                r#"{"q":[0,0],"qd":[0,0],"tau":{"joint1":1,"joint1":2,"joint2":0}}"#,
                "joint1",
            ),
        ] {
            let e = parse_json_case(&r, text, &[]).unwrap_err().0;
            assert!(
                e.starts_with(&format!(
                    "field \"{field}\" is given twice at line 1 column"
                )),
                "{e}"
            );
        }
    }

    #[test]
    fn messages_quote_a_bounded_prefix() {
        let r = robot();
        let key = "k".repeat(10 << 20);
        for text in [
            format!(r#"{{"q":[0,0],"qd":[0,0],"qdd":[1,2],"{key}":1}}"#),
            format!(r#"{{"q":[0,0],"qd":[0,0],"qdd":{{"{key}":1}}}}"#),
            format!(r#"{{"q":[0,0],"qd":[0,0],"qdd":[1,2],"{key}":1,"{key}":2}}"#),
            format!(
                r#"{{"q":[0,0],"qd":[0,0],"qdd":[1,2],"external_wrenches":[{{"link":"{key}","wrench":[0,0,0,0,0,0]}}]}}"#
            ),
            format!(r#"{{"q":[0,0],"qd":[0,0],"qdd":[1,2],"external_wrenches":[{{"{key}":1}}]}}"#),
        ] {
            let e = parse_json_case(&r, &text, &[]).unwrap_err().0;
            assert!(e.len() < 500 && e.contains("bytes)"), "{:.300}", e);
        }
    }

    #[test]
    fn cli_vectors() {
        let r = robot();
        assert_eq!(
            parse_cli_vector(&r, "--q", "0.1, -2").unwrap(),
            vec![Some(0.1), Some(-2.0)]
        );
        assert_eq!(
            parse_cli_vector(&r, "--tau", "joint2=1.5").unwrap(),
            vec![None, Some(1.5)]
        );
        for bad in [
            "1",
            "1,2,3",
            "joint1=1,2",
            "joint9=1",
            "joint1=x",
            "nan,1",
            "joint1=1,joint1=2",
            "",
        ] {
            assert!(parse_cli_vector(&r, "--q", bad).is_err(), "{bad}");
        }
        assert!(parse_cli_gravity("0,0,-9.81").is_ok());
        assert!(parse_cli_gravity("0,-9.81").is_err());
    }
}
