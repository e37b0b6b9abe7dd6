//! Errors of the model readers (URDF, SDFormat, loop descriptions): every one names the file,
//! the element and the problem.
//!
//! Messages never echo a whole input: a quoted value is cut to [`excerpt`]'s bounded prefix,
//! and every element and problem text is cut when displayed (a 1 MB attribute or name gives a
//! message of a few hundred bytes, not of 1 MB).

use std::borrow::Cow;

/// The most characters of an input value [`excerpt`] quotes.
pub const EXCERPT_CHARS: usize = 60;
/// The most characters of an element name shown in a message.
const ELEMENT_CHARS: usize = 200;
/// The most characters of a problem text shown in a message.
const PROBLEM_CHARS: usize = 2000;

/// An input value for a message: whole when it has at most [`EXCERPT_CHARS`] characters, else
/// its first [`EXCERPT_CHARS`] characters and `... (N bytes)`.
///
/// ```
/// assert_eq!(fgdyn_model::excerpt("1.5"), "1.5");
/// let long = "9".repeat(1 << 20);
/// assert_eq!(fgdyn_model::excerpt(&long), format!("{}... (1048576 bytes)", &long[..60]));
/// ```
pub fn excerpt(text: &str) -> Cow<'_, str> {
    cut(text, EXCERPT_CHARS)
}

/// `text`, or its first `max` characters and `... (N bytes)`.
fn cut(text: &str, max: usize) -> Cow<'_, str> {
    match text.char_indices().nth(max) {
        None => Cow::Borrowed(text),
        Some((end, _)) => Cow::Owned(format!("{}... ({} bytes)", &text[..end], text.len())),
    }
}

/// A robot file could not be turned into a [`crate::Robot`].
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{file}: cannot read the file: {source}")]
    Io {
        /// The file.
        file: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not well-formed XML.
    #[error("{file}: malformed XML: {}", cut(.message, PROBLEM_CHARS))]
    Xml {
        /// The file.
        file: String,
        /// What the XML parser said (with line and column).
        message: String,
    },
    /// An element is present but wrong.
    #[error("{file}:{line}: {}: {}", cut(.element, ELEMENT_CHARS), cut(.problem, PROBLEM_CHARS))]
    Invalid {
        /// The file.
        file: String,
        /// 1-based line of the element (0 when not known).
        line: u32,
        /// The element, e.g. `joint "elbow"` or `link "l1" <inertial>`.
        element: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A loop description (JSON, [`crate::Robot::with_loops_str`]) is not valid JSON.
    #[error("{file}: malformed JSON: {}", cut(.message, PROBLEM_CHARS))]
    Json {
        /// The file.
        file: String,
        /// What the JSON parser said (with line and column).
        message: String,
    },
    /// A loop description is valid JSON but wrong, or does not fit the model.
    #[error("{file}: {}: {}", cut(.element, ELEMENT_CHARS), cut(.problem, PROBLEM_CHARS))]
    LoopDescription {
        /// The file.
        file: String,
        /// The closure or field, e.g. `closure "jC"` or `"actuated"`.
        element: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A valid construct we do not support yet (floating and planar joints).
    #[error(
        "{file}:{line}: {}: not supported yet: {}",
        cut(.element, ELEMENT_CHARS),
        cut(.problem, PROBLEM_CHARS)
    )]
    Unsupported {
        /// The file.
        file: String,
        /// 1-based line.
        line: u32,
        /// The element.
        element: String,
        /// What is not supported.
        problem: String,
    },
}

impl ModelError {
    pub(crate) fn invalid(
        file: &str,
        line: u32,
        element: impl Into<String>,
        problem: impl Into<String>,
    ) -> Self {
        ModelError::Invalid {
            file: file.to_string(),
            line,
            element: element.into(),
            problem: problem.into(),
        }
    }
}

/// A query on a loaded robot failed (unknown name, wrong vector length, ...).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QueryError {
    /// No link of that name.
    #[error("robot \"{}\" has no link named \"{}\"", excerpt(.robot), excerpt(.name))]
    UnknownLink {
        /// The robot.
        robot: String,
        /// The name asked for.
        name: String,
    },
    /// No joint of that name.
    #[error("robot \"{}\" has no joint named \"{}\"", excerpt(.robot), excerpt(.name))]
    UnknownJoint {
        /// The robot.
        robot: String,
        /// The name asked for.
        name: String,
    },
    /// A vector has the wrong length.
    #[error("{what} has {got} entries but the robot has {expected} joints")]
    Length {
        /// Which vector.
        what: String,
        /// Its length.
        got: usize,
        /// The number of joints.
        expected: usize,
    },
    /// A generalized vector (q with nq entries, or q̇, q̈, τ with nv) has the wrong length.
    #[error("{what} has {got} entries, expected {expected}")]
    Entries {
        /// Which vector.
        what: String,
        /// Its length.
        got: usize,
        /// The expected length.
        expected: usize,
    },
    /// The root joint's quaternion is not unit (see [`crate::floating`]).
    #[error("{what} is not a unit quaternion (norm {norm:.12}, allowed 1 ± 1e-9)")]
    NotUnitQuaternion {
        /// Which value.
        what: String,
        /// Its norm.
        norm: f64,
    },
    /// A value beyond ±[`crate::MAX_INPUT`].
    #[error(
        "{what} is {value:e}, beyond ±{:e}: products of such values in the equations of \
         motion overflow double precision",
        crate::MAX_INPUT
    )]
    OutOfRange {
        /// Which value.
        what: String,
        /// The value.
        value: f64,
    },
    /// A value is NaN or infinite.
    #[error("{what} is not finite: {value}")]
    NotFinite {
        /// Which value.
        what: String,
        /// The value.
        value: f64,
    },
}

impl QueryError {
    /// The error for a state value that fails [`crate::in_range`]: [`QueryError::NotFinite`]
    /// or [`QueryError::OutOfRange`].
    pub fn bad_value(what: String, value: f64) -> QueryError {
        if value.is_finite() {
            QueryError::OutOfRange { what, value }
        } else {
            QueryError::NotFinite { what, value }
        }
    }
}
