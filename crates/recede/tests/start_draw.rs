//! `noise.start_std`: the truth's first state is drawn around `start` (the estimator still
//! starts at `start`) and the first measurement is noisy, reproducibly by seed, and a run
//! replays bit for bit from its noise CSV; without it the truth starts at `start`, `y_0` is
//! noise-free and the noise file has no start columns.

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
        text.starts_with(
            "step,dv,domega,dr,dalpha,start_px,start_py,start_theta,y0_dr,y0_dalpha\n"
        ),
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

fn measured(r: &RunRecord, step: usize) -> (Vec<u64>, Vec<u64>) {
    let b = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect();
    let s = &r.steps[step];
    (b(&s.measurement), b(&s.measurement_clean))
}

#[test]
fn with_a_drawn_start_the_first_measurement_is_noisy_and_recorded_so() {
    let s = seed_task(&STD);
    let mut noise = s.noise_source(6).unwrap();
    let first = noise.sample(0).unwrap();
    assert_eq!(first.start_sensor.len(), 2);
    let record = run(&s, &mut noise);
    let step0 = &record.steps[0];
    // The clean measurement is of the drawn truth, the one the estimator got is that plus
    // the first measurement's noise (not step 0's sensor noise, which goes on y_1).
    let clean = recede::model::measure(
        &recede::scenario::build::try_sensors(&s).unwrap(),
        &<[f64; 3]>::try_from(step0.truth.as_slice()).unwrap(),
    );
    assert_eq!(step0.measurement_clean, clean);
    for (j, c) in clean.iter().enumerate() {
        let want = c + first.start_sensor[j];
        assert_eq!(step0.measurement[j].to_bits(), want.to_bits(), "output {j}");
        let y1 = record.steps[1].measurement_clean[j] + first.sensor[j];
        assert_eq!(record.steps[1].measurement[j].to_bits(), y1.to_bits());
    }
    assert_eq!(record.noise[0].start_sensor, first.start_sensor);

    // The seed's start-up hands over noise-free measurements while the truth is known.
    let mut seed_startup = s.clone();
    seed_startup.estimator.startup = Startup::Seed;
    let r = run(&seed_startup, &mut seed_startup.noise_source(6).unwrap());
    let (used, clean) = measured(&r, 0);
    assert_eq!(used, clean);
    // Without a drawn start, y_0 is noise-free as before.
    let plain = seed_task(&[]);
    let r = run(&plain, &mut plain.noise_source(6).unwrap());
    let (used, clean) = measured(&r, 0);
    assert_eq!(used, clean);
    assert!(r.noise[0].start_sensor.is_empty());
}

#[test]
fn a_noise_file_without_the_first_measurement_columns_replays_a_noise_free_first_measurement() {
    let mut s = seed_task(&STD);
    // Away from the beacon: at it the EKF refuses the first update (no bearing there), and
    // y_0 would change nothing.
    s.start = vec![1.0, 0.5, 0.0];
    let a = run(&s, &mut s.noise_source(8).unwrap());
    // The file as written before y_0 was noisy: the same draws, without the y0_ columns.
    let mut rows = a.noise.clone();
    let y0_noise = std::mem::take(&mut rows[0].start_sensor);
    assert!(y0_noise.iter().all(|v| *v != 0.0));
    let mut old_channels = a.noise_channels.clone();
    old_channels.start_sensor.clear();
    let old = noise::to_csv_string(&old_channels, &rows);
    assert!(old.starts_with("step,dv,domega,dr,dalpha,start_px,start_py,start_theta\n"));
    let back = noise::parse_csv(&old, &a.noise_channels).unwrap();
    assert_eq!(back, rows);
    let replayed = run(&s, &mut NoiseSource::Replay(back));
    let (used, clean) = measured(&replayed, 0);
    assert_eq!(used, clean);
    // The same truth's start and the same later noise, only y_0 differs: so do the estimates.
    assert_eq!(replayed.steps[0].truth, a.steps[0].truth);
    assert_ne!(replayed.steps[1].estimate, a.steps[1].estimate);
}
