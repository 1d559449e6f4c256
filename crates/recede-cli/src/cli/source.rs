//! What the command line reads: a scenario (a built-in name or a TOML file) and a noise
//! file to replay. Every file is read with a size cap (a scenario at [`MAX_SCENARIO_BYTES`],
//! a noise file at what the run can use, [`max_noise_bytes`]), so `/dev/zero` or a huge file
//! is refused with a message instead of filling the memory; text that is not UTF-8 is
//! refused with the byte offset of the first bad byte; a noise file whose last line has no
//! line end (cut short) is refused.

use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

use recede::noise::{self, NoiseChannels, NoiseSource};
use recede::scenario::{self, Scenario, ScenarioError};

use super::error::CliError;

/// Where a loaded scenario came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// A built-in scenario, by name.
    Builtin(&'static str),
    /// A TOML file.
    File(PathBuf),
    /// TOML text handed over directly (the Python package's `Scenario.from_toml`).
    Text,
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Origin::Builtin(name) => write!(f, "built-in {name}"),
            Origin::File(path) => write!(f, "{}", path.display()),
            Origin::Text => f.write_str("TOML text"),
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
    let text = read_capped(path, MAX_SCENARIO_BYTES, "scenario file")?;
    let scenario = Scenario::from_toml_str(&text).map_err(|error| ScenarioError::InFile {
        path: path.to_path_buf(),
        error: Box::new(error),
    })?;
    super::preflight::check_capacity(&scenario)
        .map_err(|e| CliError::bad_input(format!("{}: {e}", path.display())))?;
    Ok(LoadedScenario {
        scenario,
        text,
        origin: Origin::File(path.to_path_buf()),
    })
}

/// Loads a scenario from TOML `text` with the same checks as a file (size cap included).
pub fn load_text(text: &str) -> Result<LoadedScenario, CliError> {
    if text.len() as u64 > MAX_SCENARIO_BYTES {
        return Err(CliError::bad_input(format!(
            "the scenario text is larger than {} (the most recede reads for it)",
            size(MAX_SCENARIO_BYTES)
        )));
    }
    let scenario = Scenario::from_toml_str(text)?;
    super::preflight::check_capacity(&scenario)?;
    Ok(LoadedScenario {
        scenario,
        text: text.to_string(),
        origin: Origin::Text,
    })
}

/// The largest scenario file read, in bytes (the built-in ones are about 4 kB).
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// Bytes allowed per row of a noise file: a row recede writes is at most about 110 bytes
/// (a step number and four floats in shortest round-trip form).
pub const NOISE_BYTES_PER_ROW: u64 = 256;

/// The largest noise file read for `scenario`: 256 bytes for each step it can take, and
/// never less than 1 MiB (so a noise file of a longer run still replays).
pub fn max_noise_bytes(scenario: &Scenario) -> u64 {
    let rows = scenario.steps_limit() as u64 + 1;
    rows.saturating_mul(NOISE_BYTES_PER_ROW)
        .saturating_add(4096)
        .max(1 << 20)
}

/// Reads the text file `path`, at most `cap` bytes; bad input if it is longer, cannot be
/// read, or is not UTF-8 (with the offset of the first bad byte).
pub fn read_capped(path: &Path, cap: u64, what: &str) -> Result<String, CliError> {
    let shown = path.display();
    let file = std::fs::File::open(path)
        .map_err(|e| CliError::bad_input(format!("cannot read {what} {shown}: {e}")))?;
    let mut bytes = Vec::new();
    file.take(cap + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| CliError::bad_input(format!("cannot read {what} {shown}: {e}")))?;
    if bytes.len() as u64 > cap {
        return Err(CliError::bad_input(format!(
            "{what} {shown} is larger than {} (the most recede reads for it); \
             is it the right file?",
            size(cap)
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let valid = &e.as_bytes()[..at];
        let line = 1 + valid.iter().filter(|&&b| b == b'\n').count();
        let column = 1 + valid.iter().rev().take_while(|&&b| b != b'\n').count();
        CliError::bad_input(format!(
            "{what} {shown} is not UTF-8 text: byte {at} (line {line}, column {column}) \
             is {:#04x}",
            e.as_bytes()[at]
        ))
    })
}

/// A byte count for a message: `1 MiB`, `2.5 GiB`.
pub fn size(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["bytes", "KiB", "MiB", "GiB", "TiB"];
    let mut v = bytes as f64;
    let mut unit = 0;
    while v >= 1024.0 && unit + 1 < UNITS.len() {
        v /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} bytes")
    } else if v.fract() == 0.0 {
        format!("{v} {}", UNITS[unit])
    } else {
        format!("{v:.1} {}", UNITS[unit])
    }
}

/// Reads the noise file `path` for a replay of `scenario` (`--noise`): capped at
/// [`max_noise_bytes`], UTF-8, ending with a line end, and parsed by the library.
pub fn replay_noise(
    path: &Path,
    scenario: &Scenario,
    channels: &NoiseChannels,
) -> Result<NoiseSource, CliError> {
    let shown = path.display();
    let text = read_capped(path, max_noise_bytes(scenario), "noise file")
        .map_err(|e| CliError::bad_input(format!("--noise: {e}")))?;
    if !text.is_empty() && !text.ends_with('\n') {
        let line = text.lines().count();
        return Err(CliError::bad_input(format!(
            "--noise: {shown}: line {line} has no line end, so the file looks cut short \
             (recede ends every row with one); use the complete file"
        )));
    }
    let rows = noise::parse_csv(&text, channels)
        .map_err(|e| CliError::bad_input(format!("--noise: {shown}: {e}")))?;
    Ok(NoiseSource::Replay(rows))
}
