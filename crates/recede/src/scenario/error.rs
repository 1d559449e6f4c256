use std::path::PathBuf;

/// Why a scenario was rejected. Every variant is bad input (the CLI exits with code 2).
///
/// The `Display` text names the field by its TOML path and the reason, for example
/// `mpc.control_weight[1]: must be positive, got -0.05`.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The text is not TOML, or does not fit the schema (an unknown field, a wrong type, a
    /// missing field, an array of the wrong length). The message is the TOML parser's: it
    /// names the key and shows the line.
    #[error("{}", .0.to_string().trim_end())]
    Parse(#[from] toml::de::Error),
    /// As [`ScenarioError::Parse`], where the offending value's TOML path is known: a wrong
    /// type, a value out of its type's range, an array of the wrong length.
    #[error("{field}: {}", .error.to_string().trim_end())]
    ParseAt {
        /// The TOML path of the value, e.g. `mpc.horizon`.
        field: String,
        /// The parser's message (with the line).
        error: toml::de::Error,
    },
    /// A value fits the schema but not the rules (see [`Scenario::validate`](super::Scenario::validate)).
    #[error("{field}: {reason}")]
    Invalid {
        /// The TOML path of the field, e.g. `mpc.control_weight[1]`.
        field: String,
        /// What is wrong, with the offending value.
        reason: String,
    },
    /// No built-in scenario has this name.
    #[error("unknown scenario {name:?}; the built-in scenarios are: {}", super::builtin_names().join(", "))]
    UnknownPreset {
        /// The name asked for.
        name: String,
    },
    /// A scenario file could not be read.
    #[error("cannot read scenario file {}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// An error in a scenario file, with the file's path.
    #[error("{}: {error}", .path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// What is wrong in it.
        error: Box<ScenarioError>,
    },
    /// An equation model or sensor was rejected: the message names the TOML field, the
    /// equation and the column, e.g.
    /// `model.rhs[2] ("v*tan(delta)/L"), column 14: unknown symbol 'L'`.
    #[error("{}", equation_message(prefix, error))]
    Equations {
        /// The TOML table the equations are in (`model`, `sensors[1]`).
        prefix: String,
        /// The equations' error.
        error: Box<crate::model::equations::EquationError>,
    },
    /// The scenario could not be written as TOML.
    #[error("cannot write the scenario as TOML: {0}")]
    Serialize(#[from] toml::ser::Error),
}

impl ScenarioError {
    /// A validation error for `field` with `reason`.
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        ScenarioError::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// The TOML path of the offending field, for validation errors.
    pub fn field(&self) -> Option<&str> {
        match self {
            ScenarioError::Invalid { field, .. } | ScenarioError::ParseAt { field, .. } => {
                Some(field)
            }
            ScenarioError::InFile { error, .. } => error.field(),
            ScenarioError::Equations { prefix, .. } => Some(prefix),
            _ => None,
        }
    }
}

/// The location of an equation error, if it has one.
fn location(
    error: &crate::model::equations::EquationError,
) -> Option<&crate::model::equations::Location> {
    use crate::model::equations::EquationError as E;
    match error {
        E::Syntax { at, .. }
        | E::UnknownSymbol { at, .. }
        | E::UnknownFunction { at, .. }
        | E::WrongArity { at, .. } => Some(at),
        _ => None,
    }
}

/// `model.rhs[2] (...), column 14: ...` for an error in an equation, `model.next: ...` for
/// a wrong number of equations, `model: ...` for an error in the declarations.
fn equation_message(prefix: &str, error: &crate::model::equations::EquationError) -> String {
    use crate::model::equations::EquationError as E;
    if location(error).is_some() {
        format!("{prefix}.{error}")
    } else if let E::CountMismatch { field, .. } = error {
        // The list whose length is wrong (`model.next`), not just its table.
        format!("{prefix}.{field}: {error}")
    } else {
        format!("{prefix}: {error}")
    }
}
