//! Where a scenario comes from: a built-in name or a TOML file.

use std::fmt;
use std::path::{Path, PathBuf};

use recede::scenario::{self, Scenario, ScenarioError};

use super::error::CliError;

/// Where a loaded scenario came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// A built-in scenario, by name.
    Builtin(&'static str),
    /// A TOML file.
    File(PathBuf),
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Origin::Builtin(name) => write!(f, "built-in {name}"),
            Origin::File(path) => write!(f, "{}", path.display()),
        }
    }
}

/// A validated scenario with the exact text it was read from.
#[derive(Debug, Clone)]
pub struct LoadedScenario {
    /// The scenario.
    pub scenario: Scenario,
    /// The TOML text it was parsed from (the preset's commented text, or the file's).
    pub text: String,
    /// Where it came from.
    pub origin: Origin,
}

/// Loads `arg`: a built-in name if it is one, else a file path when it looks like one (it
/// exists, contains a path separator or ends in `.toml`), else an unknown-name error.
/// Every error is bad input.
pub fn load(arg: &str) -> Result<LoadedScenario, CliError> {
    if let Some(&name) = scenario::builtin_names().iter().find(|&&n| n == arg) {
        let text = scenario::builtin_toml(name)?;
        let scenario = Scenario::from_toml_str(text)?;
        return Ok(LoadedScenario {
            scenario,
            text: text.to_string(),
            origin: Origin::Builtin(name),
        });
    }
    let path = Path::new(arg);
    let looks_like_path =
        path.exists() || arg.contains('/') || arg.contains('\\') || arg.ends_with(".toml");
    if !looks_like_path {
        let e = ScenarioError::UnknownPreset {
            name: arg.to_string(),
        };
        return Err(CliError::bad_input(format!(
            "--scenario: {e}; or give the path of a scenario TOML file"
        )));
    }
    // The same as `Scenario::from_file`, keeping the text to copy into the run folder.
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let scenario = Scenario::from_toml_str(&text).map_err(|error| ScenarioError::InFile {
        path: path.to_path_buf(),
        error: Box::new(error),
    })?;
    Ok(LoadedScenario {
        scenario,
        text,
        origin: Origin::File(path.to_path_buf()),
    })
}
