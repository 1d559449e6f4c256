//! The draw of the truth's start and the noise of the first measurement that comes with it:
//! their own streams, step 0 only, reproducible by seed, of the stated spread, and recorded
//! in the noise CSV so that they replay bit for bit (files recorded before the first
//! measurement's noise still read).

use super::test_support::{all_bits, bits, correlation, sample_mean, std_dev};
use super::*;

const ACT: [f64; 2] = [0.001, 0.026_179_938_779_914_94];
const SEN: [f64; 2] = [0.1, 0.034_906_585_039_886_59];
const START: [f64; 3] = [0.05, 0.02, 0.1];

fn drawn(seed: u64) -> GaussianNoise {
    GaussianNoise::new(&ACT, &SEN, seed)
        .unwrap()
        .with_start(&START)
        .unwrap()
}

fn channels() -> NoiseChannels {
    NoiseChannels::seed().with_start(&["px".into(), "py".into(), "theta".into()])
}

#[test]
fn the_start_draw_changes_no_other_draw_and_fills_step_0_only() {
    let mut plain = GaussianNoise::new(&ACT, &SEN, 11).unwrap();
    let mut with = drawn(11);
    for k in 0..50 {
        let (a, b) = (plain.sample(k).unwrap(), with.sample(k).unwrap());
        assert_eq!(bits(&a), bits(&b), "step {k}");
        assert!(a.start.is_empty() && a.start_sensor.is_empty());
        assert_eq!(b.start.len(), if k == 0 { 3 } else { 0 }, "step {k}");
        assert_eq!(b.start_sensor.len(), if k == 0 { 2 } else { 0 }, "step {k}");
    }
}

#[test]
fn the_start_draw_is_a_function_of_the_seed() {
    let first = |seed| drawn(seed).sample(0).unwrap().start;
    // Whatever was sampled before: step 0 read after later steps gives the same draw.
    let mut late = drawn(5);
    for k in (1..20).rev() {
        late.sample(k).unwrap();
    }
    let again = late.sample(0).unwrap().start;
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&first(5)), bits(&again));
    assert_eq!(bits(&first(5)), bits(&first(5)));
    assert_ne!(first(5), first(6));
    assert!(first(5).iter().all(|v| *v != 0.0));
}

#[test]
fn the_start_draw_has_the_stated_spread_and_independent_states() {
    let n = 4000;
    let draws: Vec<Vec<f64>> = (0..n).map(|s| drawn(s).sample(0).unwrap().start).collect();
    for (i, &std) in START.iter().enumerate() {
        let v: Vec<f64> = draws.iter().map(|d| d[i]).collect();
        let (mean, sd) = (sample_mean(&v), std_dev(&v));
        // The sample std's relative SE is 1/sqrt(2n) ~ 1.1 %; the mean's SE is std/sqrt(n).
        assert!(
            (sd / std - 1.0).abs() < 0.05,
            "state {i}: std {sd} vs {std}"
        );
        assert!(
            mean.abs() < 4.0 * std / (n as f64).sqrt(),
            "state {i}: mean {mean}"
        );
    }
    let (a, b): (Vec<f64>, Vec<f64>) = draws.iter().map(|d| (d[0], d[2])).unzip();
    let r = correlation(&a, &b);
    assert!(r.abs() < 0.06, "px and theta draws correlate: {r}");
}

#[test]
fn a_zero_std_draws_zero_and_bad_stds_are_refused() {
    let mut g = GaussianNoise::new(&ACT, &SEN, 1)
        .unwrap()
        .with_start(&[0.0, 0.1, 0.0])
        .unwrap();
    let s = g.sample(0).unwrap().start;
    assert_eq!((s[0], s[2]), (0.0, 0.0));
    assert!(s[1] != 0.0);
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let e = GaussianNoise::new(&ACT, &SEN, 1)
            .unwrap()
            .with_start(&[0.1, bad])
            .unwrap_err();
        assert!(e.to_string().starts_with("start[1] noise"), "{e}");
    }
}

#[test]
fn a_recording_with_a_start_draw_replays_bit_for_bit() {
    let mut g = drawn(9);
    let rows: Vec<StepNoise> = (0..4).map(|k| g.sample(k).unwrap()).collect();
    let text = to_csv_string(&channels(), &rows);
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("step,dv,domega,dr,dalpha,start_px,start_py,start_theta,y0_dr,y0_dalpha")
    );
    let first = lines.next().unwrap();
    assert_eq!(first.split(',').count(), 10, "{first}");
    assert!(first.split(',').skip(5).all(|v| !v.is_empty()), "{first}");
    assert!(lines.all(|l| l.ends_with(",,,,,")), "{text}");
    let back = parse_csv(&text, &channels()).unwrap();
    assert_eq!(back.len(), rows.len());
    for (a, b) in back.iter().zip(&rows) {
        assert_eq!(all_bits(a), all_bits(b));
        assert_eq!(a.start.len(), b.start.len());
        assert_eq!(a.start_sensor.len(), b.start_sensor.len());
    }
}

#[test]
fn a_file_without_start_columns_still_reads_and_a_misplaced_draw_is_refused() {
    let mut plain = GaussianNoise::new(&ACT, &SEN, 9).unwrap();
    let rows: Vec<StepNoise> = (0..3).map(|k| plain.sample(k).unwrap()).collect();
    let old = to_csv_string(&NoiseChannels::seed(), &rows);
    let back = parse_csv(&old, &channels()).unwrap();
    assert_eq!(back, rows);
    assert!(back.iter().all(|r| r.start.is_empty()));

    let header = "step,dv,domega,dr,dalpha,start_px,start_py,start_theta\n";
    let late = format!("{header}0,0,0,0,0,0.1,0.2,0.3\n1,0,0,0,0,0.1,,\n");
    let e = parse_csv(&late, &channels()).unwrap_err().to_string();
    assert!(
        e.starts_with("line 3, column 6 (start_px): the start draw belongs on step 0's row"),
        "{e}"
    );
    let missing = format!("{header}0,0,0,0,0,0.1,,0.3\n");
    let e = parse_csv(&missing, &channels()).unwrap_err().to_string();
    assert_eq!(e, "line 2, column 7 (start_py): missing value");
    let nan = format!("{header}0,0,0,0,0,0.1,NaN,0.3\n");
    let e = parse_csv(&nan, &channels()).unwrap_err().to_string();
    assert!(
        e.starts_with("line 2, column 7 (start_py): must be finite"),
        "{e}"
    );
}

#[test]
fn a_file_with_the_start_draw_but_no_first_measurement_noise_reads_as_a_noise_free_y0() {
    // The format between the start draw and the first measurement's noise: its runs had a
    // noise-free `y_0`, and replay so.
    let text = "step,dv,domega,dr,dalpha,start_px,start_py,start_theta\n\
                0,0.1,0.2,0.3,0.4,0.5,0.6,0.7\n1,1,2,3,4,,,\n";
    let back = parse_csv(text, &channels()).unwrap();
    assert_eq!(back[0].start, [0.5, 0.6, 0.7]);
    assert!(back.iter().all(|r| r.start_sensor.is_empty()));
    assert_eq!(back[1].sensor, [3.0, 4.0]);
    // Written back with the channels of today, the missing noise is left empty, and read
    // again the same.
    let again = to_csv_string(&channels(), &back);
    assert!(again.lines().nth(1).unwrap().ends_with(",0.7,,"), "{again}");
    assert_eq!(parse_csv(&again, &channels()).unwrap(), back);
    // A run without any start draw (the replay of a file without start columns) writes both
    // groups empty on step 0, and reads back so.
    let mut plain = GaussianNoise::new(&ACT, &SEN, 9).unwrap();
    let rows: Vec<StepNoise> = (0..3).map(|k| plain.sample(k).unwrap()).collect();
    let text = to_csv_string(&channels(), &rows);
    assert!(text.lines().nth(1).unwrap().ends_with(",,,,,"), "{text}");
    assert_eq!(parse_csv(&text, &channels()).unwrap(), rows);
    // The first measurement's noise belongs on step 0's row only.
    let header = "step,dv,domega,dr,dalpha,start_px,start_py,start_theta,y0_dr,y0_dalpha\n";
    let late = format!("{header}0,0,0,0,0,0.1,0.2,0.3,0.4,0.5\n1,0,0,0,0,,,,0.4,\n");
    let e = parse_csv(&late, &channels()).unwrap_err().to_string();
    assert!(
        e.starts_with("line 3, column 9 (y0_dr): the start draw belongs on step 0's row"),
        "{e}"
    );
    let missing = format!("{header}0,0,0,0,0,0.1,0.2,0.3,,0.5\n");
    let e = parse_csv(&missing, &channels()).unwrap_err().to_string();
    assert_eq!(e, "line 2, column 9 (y0_dr): missing value");
}

#[test]
fn the_first_measurement_noise_has_the_sensor_spread_and_its_own_streams() {
    let n = 4000;
    let rows: Vec<StepNoise> = (0..n).map(|s| drawn(s).sample(0).unwrap()).collect();
    for (j, &std) in SEN.iter().enumerate() {
        let v: Vec<f64> = rows.iter().map(|r| r.start_sensor[j]).collect();
        let (mean, sd) = (sample_mean(&v), std_dev(&v));
        // As for the start draw: the sample std's relative SE is 1/sqrt(2n) ~ 1.1 %.
        assert!(
            (sd / std - 1.0).abs() < 0.05,
            "channel {j}: std {sd} vs {std}"
        );
        assert!(
            mean.abs() < 4.0 * std / (n as f64).sqrt(),
            "channel {j}: mean {mean}"
        );
        // Not the noise of step 0's own measurement (y_1) in disguise: uncorrelated with it.
        let w: Vec<f64> = rows.iter().map(|r| r.sensor[j]).collect();
        let r = correlation(&v, &w);
        assert!(
            r.abs() < 0.06,
            "channel {j}: correlation {r} with y_1's noise"
        );
    }
    // A function of the seed, whatever was sampled before.
    let mut late = drawn(3);
    late.sample(17).unwrap();
    assert_eq!(late.sample(0).unwrap().start_sensor, rows[3].start_sensor);
}

#[test]
fn the_first_measurement_has_outliers_like_every_other() {
    let p = [1.0, 0.0];
    let o = [0.5, 0.5];
    let plain = drawn(21).sample(0).unwrap().start_sensor;
    // Either order of the builders gives the same draw.
    let a = GaussianNoise::new(&ACT, &SEN, 21)
        .unwrap()
        .with_outliers(&p, &o)
        .unwrap()
        .with_start(&START)
        .unwrap()
        .sample(0)
        .unwrap();
    let b = drawn(21).with_outliers(&p, &o).unwrap().sample(0).unwrap();
    assert_eq!(a, b);
    // Channel 0 always an outlier: the ordinary draw plus one from the first measurement's
    // own outlier streams; channel 1 never.
    let mut probe = Outliers::on_streams(&p, &o, 21, START_OUTLIER_STREAM_BASE).unwrap();
    let outlier = probe.draw(0)[0].expect("probability 1");
    assert_eq!(a.start_sensor[0], plain[0] + outlier);
    assert_eq!(a.start_sensor[1].to_bits(), plain[1].to_bits());
    // Different from step 0's ordinary outlier, which stays what it was.
    let ordinary = Outliers::new(&p, &o, 21).unwrap().draw(0)[0].unwrap();
    assert_ne!(outlier, ordinary);
    let without_start = GaussianNoise::new(&ACT, &SEN, 21)
        .unwrap()
        .with_outliers(&p, &o)
        .unwrap()
        .sample(0)
        .unwrap();
    assert_eq!(without_start.sensor, a.sensor);
    assert!(without_start.start_sensor.is_empty());
}

#[test]
fn an_empty_start_draw_leaves_the_first_measurement_noise_free() {
    let n = GaussianNoise::new(&ACT, &SEN, 2)
        .unwrap()
        .with_start(&[])
        .unwrap()
        .sample(0)
        .unwrap();
    assert!(n.start.is_empty() && n.start_sensor.is_empty());
}
