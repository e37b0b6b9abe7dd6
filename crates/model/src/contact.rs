//! Rigid contacts: a link frame held by the environment (issue 14, "Rigid contacts").
//!
//! A [`Contact`] holds the origin of a URDF link's frame (a [`ContactKind::Point`] contact: 3
//! constraint rows, the linear acceleration of that point) or the whole link frame (a
//! [`ContactKind::SixD`] contact: 6 rows, the frame's spatial acceleration), i.e.
//! `J q̈ + J̇ q̇ = 0`. The unknown of a contact is the wrench the environment applies **to** the
//! link; it is reported in the contact's [`ContactFrame`]: a point contact as its force (3
//! values), a 6d contact as `[moment; force]` (6 values), both in link axes about the link origin
//! ([`ContactFrame::Link`], the default) or in world axes about the world origin
//! ([`ContactFrame::World`]), as `external_wrenches` are read.
//!
//! Contacts are resolved against a robot ([`Robot::contact`]): the link must exist and move (a
//! link fixed to the world constrains nothing). The JSON form, shared by `fgdyn solve` (a case's
//! `"contacts"`, `--contacts FILE`) and the Python layer, is an array
//! `[{"link": "FL_FOOT", "type": "point" | "6d", "frame": "link" | "world"}]` (`frame` optional,
//! default `"link"`), read by [`Robot::contacts_from_json`] / [`Robot::contacts_from_str`].
//!
//! ```
//! let robot = fgdyn_model::Robot::from_urdf_file(concat!(env!("CARGO_MANIFEST_DIR"),
//!     "/../../tests/reference/models/solo12.urdf")).unwrap().with_floating_base();
//! let feet = robot.contacts_from_str(
//!     r#"[{"link": "FL_FOOT", "type": "point"}, {"link": "HR_FOOT", "type": "6d", "frame": "world"}]"#,
//!     "feet.json").unwrap();
//! assert_eq!(feet[0].rows(), 3);
//! assert_eq!(feet[1].kind, fgdyn_model::ContactKind::SixD);
//! let e = robot.contacts_from_str(r#"[{"link": "FL_FOOT", "type": "line"}]"#, "feet.json");
//! assert_eq!(e.unwrap_err().to_string(),
//!     r#"feet.json: contacts[0].type must be "point" or "6d", got "line""#);
//! ```

use crate::json::type_name;
use crate::{excerpt, Robot};
use fgdyn_spatial::Pose;
use serde_json::Value;

/// What a contact holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ContactKind {
    /// The link frame's origin: 3 rows (its linear acceleration); the unknown is a force.
    Point,
    /// The whole link frame: 6 rows (its spatial acceleration); the unknown is a wrench.
    SixD,
}

impl ContactKind {
    /// The JSON name: `"point"` or `"6d"`.
    pub fn name(self) -> &'static str {
        match self {
            ContactKind::Point => "point",
            ContactKind::SixD => "6d",
        }
    }

    /// The kind of a JSON name.
    pub fn from_name(name: &str) -> Option<ContactKind> {
        match name {
            "point" => Some(ContactKind::Point),
            "6d" => Some(ContactKind::SixD),
            _ => None,
        }
    }

    /// Constraint rows (and unknowns): 3 or 6.
    pub fn rows(self) -> usize {
        match self {
            ContactKind::Point => 3,
            ContactKind::SixD => 6,
        }
    }
}

/// Where a contact's wrench is reported.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ContactFrame {
    /// Link axes, about the link frame's origin (the default).
    Link,
    /// World axes, about the world origin (a force `f` at world point `p` is `[p × f; f]`).
    World,
}

impl ContactFrame {
    /// The JSON name: `"link"` or `"world"`.
    pub fn name(self) -> &'static str {
        match self {
            ContactFrame::Link => "link",
            ContactFrame::World => "world",
        }
    }

    /// The frame of a JSON name.
    pub fn from_name(name: &str) -> Option<ContactFrame> {
        match name {
            "link" => Some(ContactFrame::Link),
            "world" => Some(ContactFrame::World),
            _ => None,
        }
    }
}

/// A rigid contact resolved on a robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Contact {
    /// The URDF link whose frame is held.
    pub link: String,
    /// The body the link belongs to: an index into [`Robot::bodies`], or `robot.dof()` for the
    /// floating base (the root link and the links fixed to it; the convention of the `ext`
    /// slices of the free-flyer algorithms).
    pub body: usize,
    /// Pose of the link frame in that body's frame.
    pub body_T_link: Pose,
    /// Point or 6d.
    pub kind: ContactKind,
    /// Where the contact wrench is reported.
    pub frame: ContactFrame,
}

impl Contact {
    /// Constraint rows: 3 (point) or 6 (6d).
    pub fn rows(&self) -> usize {
        self.kind.rows()
    }

    /// `true` when the link is on the floating base.
    pub fn on_base(&self, robot: &Robot) -> bool {
        self.body == robot.dof()
    }

    /// The contact wrench as reported (`"contact_wrenches"`), from the wrench `[m; f]` the
    /// environment applies about the link origin in link axes: point = the force (3), 6d =
    /// `[moment; force]` (6); in link axes about the link origin ([`ContactFrame::Link`]) or in
    /// world axes about the world origin ([`ContactFrame::World`], `m_w = R m + p × R f`).
    pub fn report(&self, world_T_link: &Pose, link_wrench: &fgdyn_spatial::Wrench) -> Vec<f64> {
        let w = match self.frame {
            ContactFrame::Link => *link_wrench,
            ContactFrame::World => world_T_link.act_wrench(link_wrench),
        };
        match self.kind {
            ContactKind::Point => w.as_slice()[3..].to_vec(),
            ContactKind::SixD => w.as_slice().to_vec(),
        }
    }
}

/// A contact could not be resolved or read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ContactError {
    /// No link of that name.
    #[error("robot \"{}\" has no link named \"{}\" (links: {})", excerpt(.robot), excerpt(.name), .links)]
    UnknownLink {
        /// The robot.
        robot: String,
        /// The name asked for.
        name: String,
        /// The robot's link names, comma-separated.
        links: String,
    },
    /// The link does not move: it is the root link (or fixed to it) of a fixed-base robot.
    #[error("link \"{}\" is fixed to the world (no moving body): a contact on it constrains nothing; put contacts on links that move", excerpt(.link))]
    FixedToWorld {
        /// The link.
        link: String,
    },
    /// An entry of the JSON form is wrong: `contacts[3].type must be ...`.
    #[error("contacts[{index}]{}{}{problem}", if .field.is_empty() { "" } else { "." }, .field)]
    Entry {
        /// The entry (0-based).
        index: usize,
        /// The field (`link`, `type`, `frame`), or empty for the entry as a whole.
        field: &'static str,
        /// What is wrong, starting with its separator (`: ...` or ` must be ...`).
        problem: String,
    },
    /// The JSON form as a whole is wrong (not an array, not JSON).
    #[error("{0}")]
    Form(String),
    /// A contacts file: its name, then the problem.
    #[error("{file}: {source}")]
    File {
        /// The file.
        file: String,
        /// The problem.
        source: Box<ContactError>,
    },
}

/// The fields of a contact entry.
pub const CONTACT_FIELDS: [&str; 3] = ["link", "type", "frame"];

/// A short rendering of a JSON value for messages.
fn show(v: &Value) -> String {
    match v {
        Value::String(s) => format!("\"{}\"", excerpt(s)),
        other => excerpt(&other.to_string()).into_owned(),
    }
}

/// The link names for a message, comma-separated, cut after about 1000 characters.
fn link_list(links: &[&str]) -> String {
    let mut out = String::new();
    for (k, l) in links.iter().enumerate() {
        if out.len() > 1000 {
            out += &format!(", ... ({} more)", links.len() - k);
            break;
        }
        if k > 0 {
            out += ", ";
        }
        out += &excerpt(l);
    }
    out
}

impl Robot {
    /// Resolves a contact on link `link`: its body and its pose there. Errors: an unknown link
    /// (named, with the robot's links), a link fixed to the world (a fixed-base robot's root
    /// link or a link fixed to it: no moving body). With a floating base every link moves; a
    /// link of the base gets `body = dof()`.
    pub fn contact(
        &self,
        link: &str,
        kind: ContactKind,
        frame: ContactFrame,
    ) -> Result<Contact, ContactError> {
        let Ok(l) = self.link(link) else {
            let links: Vec<&str> = self.links.iter().map(|l| l.name.as_str()).collect();
            return Err(ContactError::UnknownLink {
                robot: self.name.clone(),
                name: link.to_string(),
                links: link_list(&links),
            });
        };
        let body = match (l.body, &self.floating_base) {
            (Some(b), _) => b,
            (None, Some(_)) => self.dof(),
            (None, None) => {
                return Err(ContactError::FixedToWorld {
                    link: link.to_string(),
                })
            }
        };
        Ok(Contact {
            link: link.to_string(),
            body,
            body_T_link: l.body_T_link,
            kind,
            frame,
        })
    }

    /// Contacts from their JSON form, an array of
    /// `{"link": NAME, "type": "point" | "6d", "frame": "link" | "world"}` (`frame` optional,
    /// default `"link"`; `null` counts as absent). Errors name the entry and the field
    /// (`contacts[1].link: robot "solo12" has no link named "FL_FOT" (links: ...)`).
    pub fn contacts_from_json(&self, value: &Value) -> Result<Vec<Contact>, ContactError> {
        let Value::Array(items) = value else {
            return Err(ContactError::Form(format!(
                "contacts must be an array of {{\"link\": NAME, \"type\": \"point\"|\"6d\", \
                 \"frame\": \"link\"|\"world\"}}, got {}",
                type_name(value)
            )));
        };
        items
            .iter()
            .enumerate()
            .map(|(index, item)| self.contact_entry(index, item))
            .collect()
    }

    /// Contacts from JSON text (a `--contacts FILE`; `file` names it in messages, which start
    /// with `file: `). Keys given twice are refused ([`crate::json::parse_strict`]).
    pub fn contacts_from_str(&self, text: &str, file: &str) -> Result<Vec<Contact>, ContactError> {
        let in_file = |source: ContactError| ContactError::File {
            file: file.to_string(),
            source: Box::new(source),
        };
        let value = crate::json::parse_strict(text)
            .map_err(|e| in_file(ContactError::Form(format!("malformed JSON: {e}"))))?;
        self.contacts_from_json(&value).map_err(in_file)
    }

    fn contact_entry(&self, index: usize, item: &Value) -> Result<Contact, ContactError> {
        let entry = |field: &'static str, problem: String| ContactError::Entry {
            index,
            field,
            problem,
        };
        let Value::Object(map) = item else {
            return Err(entry(
                "",
                format!(
                    " must be an object {{\"link\": NAME, \"type\": \"point\"|\"6d\"}}, got {}",
                    type_name(item)
                ),
            ));
        };
        if let Some(key) = map.keys().find(|k| !CONTACT_FIELDS.contains(&k.as_str())) {
            return Err(entry(
                "",
                format!(
                    ": unknown field \"{}\" (expected link, type, frame)",
                    excerpt(key)
                ),
            ));
        }
        let link = match map.get("link") {
            Some(Value::String(s)) => s.as_str(),
            None | Some(Value::Null) => return Err(entry("", ": missing field \"link\"".into())),
            Some(other) => {
                return Err(entry(
                    "link",
                    format!(" must be a link name (a string), got {}", type_name(other)),
                ))
            }
        };
        let kind = match map.get("type") {
            None | Some(Value::Null) => {
                return Err(entry(
                    "",
                    ": missing field \"type\" (\"point\" or \"6d\")".into(),
                ))
            }
            Some(v) => v.as_str().and_then(ContactKind::from_name).ok_or_else(|| {
                entry(
                    "type",
                    format!(" must be \"point\" or \"6d\", got {}", show(v)),
                )
            })?,
        };
        let frame = match map.get("frame") {
            None | Some(Value::Null) => ContactFrame::Link,
            Some(v) => v
                .as_str()
                .and_then(ContactFrame::from_name)
                .ok_or_else(|| {
                    entry(
                        "frame",
                        format!(" must be \"link\" or \"world\", got {}", show(v)),
                    )
                })?,
        };
        self.contact(link, kind, frame)
            .map_err(|e| entry("link", format!(": {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot(floating: bool) -> Robot {
        let r = Robot::from_urdf_file(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/reference/models/solo12.urdf"
        ))
        .unwrap();
        if floating {
            r.with_floating_base()
        } else {
            r
        }
    }

    #[test]
    fn resolves_links_and_bodies() {
        let r = robot(true);
        let c = r
            .contact("FL_FOOT", ContactKind::Point, ContactFrame::Link)
            .unwrap();
        let l = r.link("FL_FOOT").unwrap();
        assert_eq!((Some(c.body), c.body_T_link), (l.body, l.body_T_link));
        // The root link is the base: body dof().
        let c = r
            .contact(&r.root_link, ContactKind::SixD, ContactFrame::World)
            .unwrap();
        assert!(c.on_base(&r) && c.rows() == 6);
        // Fixed base: the root link does not move.
        let fixed = robot(false);
        let e = fixed
            .contact(&fixed.root_link, ContactKind::Point, ContactFrame::Link)
            .unwrap_err();
        assert!(e.to_string().contains("fixed to the world"), "{e}");
        // Messages quote bounded prefixes.
        let long = "x".repeat(1 << 20);
        let e = r
            .contact(&long, ContactKind::Point, ContactFrame::Link)
            .unwrap_err();
        assert!(e.to_string().len() < 2000, "{}", e.to_string().len());
        let e = r
            .contact("FL_FOT", ContactKind::Point, ContactFrame::Link)
            .unwrap_err();
        assert!(
            e.to_string().contains("no link named \"FL_FOT\"") && e.to_string().contains("FL_FOOT"),
            "{e}"
        );
    }

    #[test]
    fn json_form_and_its_errors() {
        let r = robot(true);
        let v: Value = serde_json::from_str(
            r#"[{"link": "FL_FOOT", "type": "point"}, {"link": "FR_FOOT", "type": "6d", "frame": "world"},
                {"link": "HL_FOOT", "type": "point", "frame": null}]"#,
        )
        .unwrap();
        let c = r.contacts_from_json(&v).unwrap();
        assert_eq!(c.len(), 3);
        assert_eq!(
            (c[0].kind, c[0].frame, c[1].kind, c[1].frame, c[2].frame),
            (
                ContactKind::Point,
                ContactFrame::Link,
                ContactKind::SixD,
                ContactFrame::World,
                ContactFrame::Link
            )
        );
        for (text, want) in [
            (r#"{"link": "FL_FOOT"}"#, "contacts must be an array"),
            (r#"[1]"#, "contacts[0] must be an object"),
            (
                r#"[{"link": "FL_FOOT", "type": "point", "force": 1}]"#,
                "contacts[0]: unknown field \"force\"",
            ),
            (
                r#"[{"type": "point"}]"#,
                "contacts[0]: missing field \"link\"",
            ),
            (
                r#"[{"link": "FL_FOOT"}]"#,
                "contacts[0]: missing field \"type\"",
            ),
            (
                r#"[{"link": 3, "type": "point"}]"#,
                "contacts[0].link must be a link name",
            ),
            (
                r#"[{"link": "FL_FOOT", "type": "point"}, {"link": "FL_FOOT", "type": "3d"}]"#,
                "contacts[1].type must be \"point\" or \"6d\", got \"3d\"",
            ),
            (
                r#"[{"link": "FL_FOOT", "type": "point", "frame": "body"}]"#,
                "contacts[0].frame must be \"link\" or \"world\", got \"body\"",
            ),
            (
                r#"[{"link": "nope", "type": "6d"}]"#,
                "contacts[0].link: robot \"solo\" has no link named \"nope\"",
            ),
        ] {
            let e = r.contacts_from_str(text, "c.json").unwrap_err().to_string();
            assert!(e.starts_with(&format!("c.json: {want}")), "{text}: {e}");
        }
        let e = r
            .contacts_from_str(
                r#"[{"link": "FL_FOOT", "type": "point", "type": "6d"}]"#,
                "c.json",
            )
            .unwrap_err();
        assert!(e.to_string().contains("given twice"), "{e}");
        let fixed = robot(false);
        let e = fixed
            .contacts_from_json(&serde_json::json!([{"link": fixed.root_link, "type": "point"}]))
            .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("contacts[0].link: link \"base_link\" is fixed to the world"),
            "{e}"
        );
    }
}
