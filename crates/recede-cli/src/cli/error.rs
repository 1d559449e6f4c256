//! Errors of the command line and their exit codes: 2 for bad input, 1 for a failure.

use std::fmt;
use std::path::Path;

use recede::scenario::ScenarioError;

/// Exit code of a successful command.
pub const EXIT_OK: u8 = 0;
/// Exit code of a failure (an I/O error while writing, a solve that failed, a bug).
pub const EXIT_FAILURE: u8 = 1;
/// Exit code of bad input (a bad scenario, CLI value, noise file, output folder ...).
pub const EXIT_BAD_INPUT: u8 = 2;

/// Which kind of error, deciding the exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// The user gave something recede cannot use: exit code 2.
    BadInput,
    /// Something went wrong while doing the work: exit code 1.
    Failure,
}

/// An error the command line reports as `error: <message>` on stderr.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CliError {
    /// Bad input or failure.
    pub kind: ErrorKind,
    /// The message, naming the field (or option, or file) and the reason.
    pub message: String,
}

impl CliError {
    /// Bad input (exit code 2).
    pub fn bad_input(message: impl Into<String>) -> Self {
        Self {
            kind: ErrorKind::BadInput,
            message: message.into(),
        }
    }

    /// A failure (exit code 1).
    pub fn failure(message: impl Into<String>) -> Self {
        Self {
            kind: ErrorKind::Failure,
            message: message.into(),
        }
    }

    /// A failure to write `path`.
    pub fn write(path: &Path, error: impl fmt::Display) -> Self {
        Self::failure(format!("cannot write {}: {error}", path.display()))
    }

    /// The process exit code for this error.
    pub fn exit_code(&self) -> u8 {
        match self.kind {
            ErrorKind::BadInput => EXIT_BAD_INPUT,
            ErrorKind::Failure => EXIT_FAILURE,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl From<ScenarioError> for CliError {
    fn from(e: ScenarioError) -> Self {
        match e {
            // Writing a scenario as TOML is ours to get right, not the user's.
            ScenarioError::Serialize(_) => CliError::failure(e.to_string()),
            _ => CliError::bad_input(e.to_string()),
        }
    }
}
