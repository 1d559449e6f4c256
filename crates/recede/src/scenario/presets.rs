//! The built-in scenarios, kept as commented TOML files compiled into the library.

use super::ScenarioError;

/// The scenario `recede run` uses when given none.
pub const DEFAULT_SCENARIO: &str = "seed";

/// Name and TOML text of each built-in scenario, in the order [`builtin_names`] lists them.
const PRESETS: [(&str, &str); 9] = [
    ("seed", include_str!("presets/seed.toml")),
    ("workshop", include_str!("presets/workshop.toml")),
    ("tracking", include_str!("presets/tracking.toml")),
    ("obstacle", include_str!("presets/obstacle.toml")),
    ("car", include_str!("presets/car.toml")),
    ("landmarks", include_str!("presets/landmarks.toml")),
    ("dynamic", include_str!("presets/dynamic.toml")),
    ("pendulum", include_str!("presets/pendulum.toml")),
    ("outliers", include_str!("presets/outliers.toml")),
];

const NAMES: [&str; 9] = {
    let mut names = [""; 9];
    let mut i = 0;
    while i < 9 {
        names[i] = PRESETS[i].0;
        i += 1;
    }
    names
};

/// The names of the built-in scenarios: `seed` (the default), `workshop`, `tracking`,
/// `obstacle`, `car`, `landmarks`, `dynamic`, `pendulum`, `outliers`.
pub fn builtin_names() -> &'static [&'static str] {
    &NAMES
}

/// The commented TOML text of the built-in scenario `name`, exactly as shipped (what
/// `recede scenario show NAME` prints).
pub fn builtin_toml(name: &str) -> Result<&'static str, ScenarioError> {
    PRESETS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
        .ok_or_else(|| ScenarioError::UnknownPreset {
            name: name.to_string(),
        })
}
