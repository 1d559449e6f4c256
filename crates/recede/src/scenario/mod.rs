//! Scenarios: TOML files read with serde, validated before anything runs, and the built-in presets.
