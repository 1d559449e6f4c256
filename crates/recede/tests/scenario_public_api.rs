//! The scenario and noise APIs as a user of the library sees them.

use recede::noise::{self, NoiseChannels, NoiseSource, StepNoise};
use recede::scenario::{self, Scenario, ScenarioError};

#[test]
fn every_preset_loads_from_its_shipped_text_and_round_trips() {
    for name in scenario::builtin_names() {
        let text = scenario::builtin_toml(name).unwrap();
        let parsed = Scenario::from_toml_str(text).unwrap();
        assert_eq!(parsed, Scenario::builtin(name).unwrap());
        let written = parsed.to_toml_string().unwrap();
        let back = Scenario::from_toml_str(&written).unwrap();
        assert_eq!(back, parsed, "{name}");
        assert_eq!(back.to_toml_string().unwrap(), written, "{name}");
    }
}

#[test]
fn the_default_scenario_is_the_seed() {
    let s = Scenario::builtin(scenario::DEFAULT_SCENARIO).unwrap();
    assert_eq!(s.name, "seed");
    assert_eq!(s.steps_limit(), 400);
}

#[test]
fn scenario_files_are_read_and_errors_name_field_and_file() {
    let dir = std::env::temp_dir().join(format!("recede-scenario-it-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();

    let path = dir.join("tracking.toml");
    std::fs::write(&path, scenario::builtin_toml("tracking").unwrap()).unwrap();
    let s = Scenario::from_file(&path).unwrap();
    assert_eq!(s.reference_at(10.0), (vec![5.0, 1.0, 0.0], vec![0.5, 0.0]));

    let bad = dir.join("bad.toml");
    let text = scenario::builtin_toml("seed")
        .unwrap()
        .replace("[noise]", "[noise]\nbias = [0.0, 0.0]");
    std::fs::write(&bad, text).unwrap();
    let err = Scenario::from_file(&bad).unwrap_err();
    let msg = err.to_string();
    println!("{msg}");
    assert!(matches!(err, ScenarioError::InFile { .. }));
    assert!(
        msg.contains("bad.toml") && msg.contains("unknown field `bias`"),
        "{msg}"
    );

    let text = scenario::builtin_toml("seed").unwrap().replace(
        "control_weight = [0.05, 0.05]",
        "control_weight = [0.05, -0.05]",
    );
    std::fs::write(&bad, text).unwrap();
    let err = Scenario::from_file(&bad).unwrap_err();
    println!("{err}");
    assert_eq!(err.field(), Some("mpc.control_weight[1]"));
    assert!(err
        .to_string()
        .ends_with("mpc.control_weight[1]: must be positive, got -0.05"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_run_records_its_noise_and_replays_it_bit_for_bit() {
    let s = Scenario::builtin("seed").unwrap();
    let mut live = s.noise_source(12345).unwrap();
    let steps = s.steps_limit();
    let recorded: Vec<StepNoise> = (0..steps).map(|k| live.sample(k).unwrap()).collect();

    let dir = std::env::temp_dir().join(format!("recede-noise-it-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("noise.csv");
    noise::write_csv_file(&path, &NoiseChannels::seed(), &recorded).unwrap();
    let mut replay = NoiseSource::replay_file(&path, &NoiseChannels::seed()).unwrap();
    assert_eq!(replay.available_steps(), Some(steps));
    for (k, n) in recorded.iter().enumerate() {
        let r = replay.sample(k).unwrap();
        let bits = |n: &StepNoise| -> Vec<u64> {
            n.actuator
                .iter()
                .chain(&n.sensor)
                .map(|v| v.to_bits())
                .collect()
        };
        assert_eq!(bits(&r), bits(n));
        assert_eq!((r.actuator.len(), r.sensor.len()), (2, 2));
    }
    let err = replay.sample(steps).unwrap_err();
    println!("{err}");
    assert!(err.to_string().contains("no row for step 400"));
    std::fs::remove_dir_all(&dir).unwrap();
}
