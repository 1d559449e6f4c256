//! The draw of the truth's start: its own streams, step 0 only, reproducible by seed, of the
//! stated spread, and recorded in the noise CSV so that it replays bit for bit.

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
        let bits = |n: &StepNoise| -> Vec<u64> {
            n.actuator
                .iter()
                .chain(&n.sensor)
                .map(|v| v.to_bits())
                .collect()
        };
        assert_eq!(bits(&a), bits(&b), "step {k}");
        assert!(a.start.is_empty());
        assert_eq!(b.start.len(), if k == 0 { 3 } else { 0 }, "step {k}");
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
        let mean = v.iter().sum::<f64>() / n as f64;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n as f64 - 1.0)).sqrt();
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
    let (ma, mb) = (
        a.iter().sum::<f64>() / n as f64,
        b.iter().sum::<f64>() / n as f64,
    );
    let cov: f64 = a.iter().zip(&b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let var = |v: &[f64], m: f64| v.iter().map(|x| (x - m).powi(2)).sum::<f64>();
    let r = cov / (var(&a, ma) * var(&b, mb)).sqrt();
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
        Some("step,dv,domega,dr,dalpha,start_px,start_py,start_theta")
    );
    let first = lines.next().unwrap();
    assert!(first.split(',').skip(5).all(|v| !v.is_empty()), "{first}");
    assert!(lines.all(|l| l.ends_with(",,,")), "{text}");
    let back = parse_csv(&text, &channels()).unwrap();
    assert_eq!(back.len(), rows.len());
    for (a, b) in back.iter().zip(&rows) {
        let bits = |n: &StepNoise| -> Vec<u64> {
            n.actuator
                .iter()
                .chain(&n.sensor)
                .chain(&n.start)
                .map(|v| v.to_bits())
                .collect()
        };
        assert_eq!(bits(a), bits(b));
        assert_eq!(a.start.len(), b.start.len());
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
