//! Rigid contacts in `fgdyn solve` (CONTRACT.md, "Contacts"): a case's `"contacts"` array, or
//! `--contacts FILE` for every case without its own, solved by `--method classic`
//! (`fgdyn_classic::hybrid_contacts`: every joint q̈-known: inverse dynamics, minimum-norm
//! wrenches, the root unactuated; every joint τ-known: forward dynamics; a mix: hybrid
//! dynamics), fixed base or free-flyer. The JSON form and its checks are
//! `fgdyn_model::contact`'s. The graph method refuses contacts for now.

use fgdyn_model::{Contact, Robot};
use serde_json::{Map, Value};
use std::path::Path;
use std::sync::OnceLock;

/// The contacts of `--contacts FILE`, resolved on the robot of the `solve` command.
static GLOBAL: OnceLock<Vec<Contact>> = OnceLock::new();

/// The case field.
pub const FIELD: &str = "contacts";

/// The refusal of the graph method.
pub const GRAPH_UNSUPPORTED: &str =
    "contacts: the graph method does not support contacts yet, use --method classic";

/// Reads `--contacts FILE` and resolves it on `robot` for every later case; an error names the
/// file, the entry and the field. Models with loop-closing joints are refused.
pub fn load_global(robot: &Robot, file: Option<&Path>) -> Result<(), String> {
    let Some(file) = file else {
        return Ok(());
    };
    let name = file.display().to_string();
    if !robot.loop_joints.is_empty() {
        return Err(format!(
            "--contacts {name}: contacts on models with loop-closing joints are not supported yet"
        ));
    }
    let text = std::fs::read_to_string(file)
        .map_err(|e| format!("{name}: cannot read the contacts file: {e}"))?;
    let contacts = robot
        .contacts_from_str(&text, &name)
        .map_err(|e| e.to_string())?;
    let _ = GLOBAL.set(contacts);
    Ok(())
}

/// The contacts of one case: its own `"contacts"` (an empty array: none), else those of
/// `--contacts`. `None` when there are none.
pub fn case_contacts(
    robot: &Robot,
    obj: &Map<String, Value>,
) -> Result<Option<Vec<Contact>>, String> {
    let contacts = match obj.get(FIELD) {
        None | Some(Value::Null) => GLOBAL.get().cloned().unwrap_or_default(),
        Some(v) => robot.contacts_from_json(v).map_err(|e| e.to_string())?,
    };
    Ok((!contacts.is_empty()).then_some(contacts))
}
