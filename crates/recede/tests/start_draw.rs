//! `noise.start_std`: the truth's first state is drawn around `start` (the estimator still
//! starts at `start`), reproducibly by seed, and a run replays bit for bit from its noise
//! CSV; without it the truth starts at `start` and the noise file has no start columns.

use recede::model::wrap_angle;
use recede::noise::{self, NoiseSource, StepNoise};
use recede::scenario::{self, EstimatorKind, Scenario, Startup};
use recede::sim::{LoopSettings, RunRecord};

fn seed_task(start_std: &[f64]) -> Scenario {
    let mut s = Scenario::builtin("seed").unwrap();
    s.estimator.kind = EstimatorKind::Ekf;
    s.estimator.startup = Startup::Growing;
    s.noise.start_std = start_std.to_vec();
    s.validate().expect("valid");
    s
}

fn run(s: &Scenario, noise: &mut NoiseSource) -> RunRecord {
    scenario::run(s, noise, &LoopSettings::default()).unwrap()
}

fn bits(r: &RunRecord) -> Vec<u64> {
    r.steps
        .iter()
        .flat_map(|s| s.truth.iter().chain(&s.estimate).chain(&s.control_applied))
        .chain(&r.final_truth)
        .map(|v| v.to_bits())
        .collect()
}

const STD: [f64; 3] = [0.1, 0.1, 0.5];

#[test]
fn the_truth_starts_at_the_drawn_state_and_the_estimator_at_start() {
    let mut s = seed_task(&STD);
    // Near pi, so that some draws of theta cross the wrap.
    s.start[2] = 3.0;
    let angles = s.model_info().angle_states;
    assert_eq!(angles, [false, false, true]);
    let theta = |seed| s.noise_source(seed).unwrap().sample(0).unwrap().start[2];
    let crossing = (0..50).find(|&k| 3.0 + theta(k) > std::f64::consts::PI);
    let inside = (0..50).find(|&k| 3.0 + theta(k) < 3.0);
    let (crossing, inside) = (crossing.expect("a wrapped draw"), inside.expect("a draw"));
    for seed in [crossing, inside] {
        let mut noise = s.noise_source(seed).unwrap();
        let offset = noise.sample(0).unwrap().start;
        assert_eq!(offset.len(), 3);
        let record = run(&s, &mut noise);
        let first = &record.steps[0];
        assert_eq!(first.estimate, s.start, "seed {seed}");
        for i in 0..3 {
            let x = s.start[i] + offset[i];
            let want = if angles[i] { wrap_angle(x) } else { x };
            assert_eq!(
                first.truth[i].to_bits(),
                want.to_bits(),
                "seed {seed}, state {i}"
            );
        }
        assert!(first.truth[2].abs() <= std::f64::consts::PI);
        assert_eq!(record.noise[0].start, offset);
        assert!(record.noise[1..].iter().all(|n| n.start.is_empty()));
    }
}

#[test]
fn a_drawn_start_run_is_reproducible_by_seed_and_replays_from_its_noise_csv() {
    let s = seed_task(&STD);
    let a = run(&s, &mut s.noise_source(4).unwrap());
    let b = run(&s, &mut s.noise_source(4).unwrap());
    assert_eq!(bits(&a), bits(&b));
    let other = run(&s, &mut s.noise_source(5).unwrap());
    assert_ne!(a.steps[0].truth, other.steps[0].truth);

    let text = noise::to_csv_string(&a.noise_channels, &a.noise);
    assert!(
        text.starts_with("step,dv,domega,dr,dalpha,start_px,start_py,start_theta\n"),
        "{}",
        &text[..80]
    );
    let rows: Vec<StepNoise> = noise::parse_csv(&text, &a.noise_channels).unwrap();
    let replayed = run(&s, &mut NoiseSource::Replay(rows));
    assert_eq!(bits(&a), bits(&replayed));
    assert_eq!(
        noise::to_csv_string(&replayed.noise_channels, &replayed.noise),
        text
    );
}

#[test]
fn without_start_std_the_truth_starts_at_start_and_the_noise_has_no_start_columns() {
    let s = seed_task(&[]);
    let record = run(&s, &mut s.noise_source(4).unwrap());
    assert_eq!(record.steps[0].truth, s.start);
    assert!(record.noise.iter().all(|n| n.start.is_empty()));
    let text = noise::to_csv_string(&record.noise_channels, &record.noise);
    assert!(text.starts_with("step,dv,domega,dr,dalpha\n"));
    // The same seed's actuator and sensor noise, with or without the start draw: only the
    // start differs between the two experiments.
    let drawn = seed_task(&STD);
    let mut with = drawn.noise_source(4).unwrap();
    let mut without = s.noise_source(4).unwrap();
    for k in 0..record.steps.len() {
        let (x, y) = (with.sample(k).unwrap(), without.sample(k).unwrap());
        assert_eq!(
            (&x.actuator, &x.sensor),
            (&y.actuator, &y.sensor),
            "step {k}"
        );
    }
}
