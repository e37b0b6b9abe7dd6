//! Errors of the model readers (URDF, SDFormat, loop descriptions): every one names the file,
//! the element and the problem.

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
    #[error("{file}: malformed XML: {message}")]
    Xml {
        /// The file.
        file: String,
        /// What the XML parser said (with line and column).
        message: String,
    },
    /// An element is present but wrong.
    #[error("{file}:{line}: {element}: {problem}")]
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
    #[error("{file}: malformed JSON: {message}")]
    Json {
        /// The file.
        file: String,
        /// What the JSON parser said (with line and column).
        message: String,
    },
    /// A loop description is valid JSON but wrong, or does not fit the model.
    #[error("{file}: {element}: {problem}")]
    LoopDescription {
        /// The file.
        file: String,
        /// The closure or field, e.g. `closure "jC"` or `"actuated"`.
        element: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A valid construct we do not support yet (floating and planar joints).
    #[error("{file}:{line}: {element}: not supported yet: {problem}")]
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
    #[error("robot \"{robot}\" has no link named \"{name}\"")]
    UnknownLink {
        /// The robot.
        robot: String,
        /// The name asked for.
        name: String,
    },
    /// No joint of that name.
    #[error("robot \"{robot}\" has no joint named \"{name}\"")]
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
    /// A value is NaN or infinite.
    #[error("{what} is not finite: {value}")]
    NotFinite {
        /// Which value.
        what: String,
        /// The value.
        value: f64,
    },
}
