//! The errors of one case or of a solver's setup, below every command module: [`CaseError`]
//! (a bad case or vector flag, from the case parser) and [`LineError`] (why a closed-loop,
//! floating-base or contact case, or such a solver, failed: the input named, or the library's
//! own typed error). Their messages are a case line's `"error"` (CONTRACT.md) or the text
//! after `fgdyn: error: `; `main`'s `CliError` wraps them for the exit status.

use fgdyn_classic::ClassicError;
use fgdyn_dynamics::DynamicsError;
use fgdyn_model::{ContactError, QueryError};

/// A bad case or bad vector flag: the message names the field or flag, the joint and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct CaseError(pub String);

/// Why a case of a closed-loop, floating-base or contact solve (or the solver for one) failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LineError {
    /// The case or option is malformed or inconsistent: the message names the field, the
    /// joint (or link) and the value.
    #[error("{0}")]
    Input(String),
    /// A bad case, from the shared case parser (`case.rs`).
    #[error(transparent)]
    Case(#[from] CaseError),
    /// Building, planning or solving the dynamics graph.
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// The classical algorithms (`--method classic`).
    #[error(transparent)]
    Classic(#[from] ClassicError),
    /// A bad contact list.
    #[error(transparent)]
    Contact(#[from] ContactError),
    /// A link, joint or state the model does not have.
    #[error(transparent)]
    Query(#[from] QueryError),
}

impl LineError {
    /// [`LineError::Input`] from a message.
    pub fn input(msg: impl Into<String>) -> LineError {
        LineError::Input(msg.into())
    }
}
