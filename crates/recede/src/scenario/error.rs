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
            _ => None,
        }
    }
}
