use super::test_support::{bits, correlation, std_dev};
use super::*;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn seed() -> NoiseChannels {
    NoiseChannels::seed()
}

fn sn(v: [f64; 4]) -> StepNoise {
    StepNoise {
        actuator: vec![v[0], v[1]],
        sensor: vec![v[2], v[3]],
        start: Vec::new(),
        start_sensor: Vec::new(),
    }
}

fn parse(text: &str) -> Result<Vec<StepNoise>, NoiseError> {
    parse_csv(text, &seed())
}

const ACT: [f64; 2] = [0.001, 0.026_179_938_779_914_94];
const SEN: [f64; 2] = [0.1, 0.034_906_585_039_886_59];

fn draws(source: &mut NoiseSource, n: usize) -> Vec<StepNoise> {
    (0..n).map(|k| source.sample(k).unwrap()).collect()
}

fn bits_f(n: &StepNoise) -> Vec<f64> {
    n.actuator.iter().chain(&n.sensor).copied().collect()
}

#[test]
fn same_seed_gives_the_same_numbers_bit_for_bit() {
    let mut a = NoiseSource::gaussian(&ACT, &SEN, 42).unwrap();
    let mut b = NoiseSource::gaussian(&ACT, &SEN, 42).unwrap();
    let (da, db) = (draws(&mut a, 500), draws(&mut b, 500));
    for (x, y) in da.iter().zip(&db) {
        assert_eq!(bits(x), bits(y));
    }
}

#[test]
fn different_seeds_differ() {
    let mut a = NoiseSource::gaussian(&ACT, &SEN, 1).unwrap();
    let mut b = NoiseSource::gaussian(&ACT, &SEN, 2).unwrap();
    let (da, db) = (draws(&mut a, 100), draws(&mut b, 100));
    assert!(da
        .iter()
        .zip(&db)
        .all(|(x, y)| x.actuator[0] != y.actuator[0] && x.sensor[0] != y.sensor[0]));
}

#[test]
fn a_step_does_not_depend_on_what_was_sampled_before() {
    let mut a = NoiseSource::gaussian(&ACT, &SEN, 9).unwrap();
    let in_order = draws(&mut a, 50);
    let mut b = NoiseSource::gaussian(&ACT, &SEN, 9).unwrap();
    for k in (0..50).rev() {
        assert_eq!(bits(&b.sample(k).unwrap()), bits(&in_order[k]));
    }
    assert_eq!(bits(&b.sample(17).unwrap()), bits(&in_order[17]));
}

#[test]
fn streams_are_independent_of_each_other() {
    // With the same std on all four sources, equal streams would give equal numbers.
    let mut s = NoiseSource::gaussian(&[1.0, 1.0], &[1.0, 1.0], 5).unwrap();
    let d = draws(&mut s, 20_000);
    let cols: [Vec<f64>; 4] = std::array::from_fn(|c| d.iter().map(|n| bits_f(n)[c]).collect());
    for i in 0..4 {
        for j in i + 1..4 {
            assert!(cols[i].iter().zip(&cols[j]).all(|(a, b)| a != b));
            let r = correlation(&cols[i], &cols[j]);
            assert!(r.abs() < 0.05, "streams {i} and {j} correlate: {r}");
        }
    }
    // Successive steps of one stream are uncorrelated too.
    let lag = correlation(&cols[0][..19_999], &cols[0][1..]);
    assert!(lag.abs() < 0.05, "lag-1 correlation {lag}");
}

#[test]
fn sample_std_matches_the_setting() {
    let mut s = NoiseSource::gaussian(&ACT, &SEN, 2024).unwrap();
    let d = draws(&mut s, 20_000);
    let stds = [ACT[0], ACT[1], SEN[0], SEN[1]];
    let cols: [Vec<f64>; 4] = std::array::from_fn(|c| d.iter().map(|n| bits_f(n)[c]).collect());
    for (col, &want) in cols.iter().zip(&stds) {
        let got = std_dev(col);
        assert!((got / want - 1.0).abs() < 0.03, "std {got}, want {want}");
        let mean = col.iter().sum::<f64>() / col.len() as f64;
        assert!(mean.abs() < 0.03 * want, "mean {mean} for std {want}");
    }
}

#[test]
fn zero_std_gives_zero_noise_and_bad_std_is_rejected() {
    let mut s = NoiseSource::gaussian(&[0.0, 0.0], &[0.0, 0.0], 3).unwrap();
    let n = s.sample(10).unwrap();
    assert_eq!(n.actuator, [0.0, 0.0]);
    assert_eq!(n.sensor, [0.0, 0.0]);
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let err = NoiseSource::gaussian(&ACT, &[0.1, bad], 3).unwrap_err();
        assert!(err.to_string().starts_with("sensor[1] noise"), "{err}");
    }
}

#[test]
fn gaussian_rejects_steps_beyond_the_stream() {
    let mut s = NoiseSource::gaussian(&ACT, &SEN, 3).unwrap();
    assert!(s.sample((1usize << 36) - 1).is_ok());
    assert!(matches!(
        s.sample(1usize << 36),
        Err(NoiseError::StepOutOfRange { .. })
    ));
}

#[test]
fn csv_round_trip_is_bit_exact() {
    let mut s = NoiseSource::gaussian(&ACT, &SEN, 77).unwrap();
    let mut seq = draws(&mut s, 300);
    // Awkward values: extremes, subnormals, negative zero.
    seq.push(sn([f64::MAX, f64::MIN_POSITIVE, -0.0, 5e-324]));
    seq.push(sn([1e-300, -1e300, 0.1 + 0.2, std::f64::consts::PI]));
    let text = to_csv_string(&seed(), &seq);
    assert!(text.starts_with("step,dv,domega,dr,dalpha\n0,"));
    let back = parse(&text).unwrap();
    assert_eq!(back.len(), seq.len());
    for (a, b) in seq.iter().zip(&back) {
        assert_eq!(bits(a), bits(b));
    }
    let mut buf = Vec::new();
    write_csv(&mut buf, &seed(), &seq).unwrap();
    assert_eq!(String::from_utf8(buf).unwrap(), text);
}

#[test]
fn random_bit_patterns_round_trip_through_csv() {
    use rand_chacha::rand_core::Rng;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut finite = || loop {
        let v = f64::from_bits(rng.next_u64());
        if v.is_finite() {
            break v;
        }
    };
    let seq: Vec<StepNoise> = (0..5000)
        .map(|_| sn([finite(), finite(), finite(), finite()]))
        .collect();
    let back = parse(&to_csv_string(&seed(), &seq)).unwrap();
    for (a, b) in seq.iter().zip(&back) {
        assert_eq!(bits(a), bits(b));
    }
}

#[test]
fn csv_file_round_trip_and_replay() {
    let dir = std::env::temp_dir().join(format!("recede-noise-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("noise.csv");
    let mut s = NoiseSource::gaussian(&ACT, &SEN, 8).unwrap();
    let seq = draws(&mut s, 20);
    write_csv_file(&path, &seed(), &seq).unwrap();
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        names,
        vec![std::ffi::OsString::from("noise.csv")],
        "no temporary file left"
    );
    let mut replay = NoiseSource::replay_file(&path, &seed()).unwrap();
    assert_eq!(replay.available_steps(), Some(20));
    for (k, n) in seq.iter().enumerate() {
        assert_eq!(bits(&replay.sample(k).unwrap()), bits(n));
    }
    let err = replay.sample(20).unwrap_err();
    assert!(matches!(
        err,
        NoiseError::ReplayTooShort { step: 20, len: 20 }
    ));
    assert!(err.to_string().contains("no row for step 20"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn csv_accepts_crlf_bom_spaces_and_blank_lines() {
    let text = "\u{feff}step,dv,domega,dr,dalpha\r\n0, 1.5 ,-2,3e-3,4\r\n\r\n1,0,0,0,0\r\n\r\n";
    let rows = parse(text).unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0], sn([1.5, -2.0, 0.003, 4.0]));
}

fn csv_error(text: &str) -> String {
    parse(text).unwrap_err().to_string()
}

#[test]
fn csv_rejects_a_wrong_header() {
    let msg = csv_error("step,dv,domega,range,dalpha\n0,0,0,0,0\n");
    assert!(
        msg.starts_with("line 1, column 4 (dr): wrong header"),
        "{msg}"
    );
    assert!(msg.contains("step,dv,domega,dr,dalpha"), "{msg}");
    let msg = csv_error("step,dv,domega,dr,dalpha,extra\n");
    assert!(msg.starts_with("line 1: wrong header"), "{msg}");
    let msg = csv_error("0,0,0,0,0\n");
    assert!(
        msg.starts_with("line 1, column 1 (step): wrong header"),
        "{msg}"
    );
}

#[test]
fn csv_rejects_an_empty_file_and_a_file_without_rows() {
    assert!(csv_error("").contains("empty"));
    assert!(csv_error("\n\n").contains("empty"));
    let msg = csv_error("step,dv,domega,dr,dalpha\n");
    assert!(
        msg.starts_with("line 1: the file has a header but no rows"),
        "{msg}"
    );
}

#[test]
fn csv_rejects_a_missing_value() {
    let msg = csv_error("step,dv,domega,dr,dalpha\n0,0,0,0,0\n1,0,,0,0\n");
    assert_eq!(msg, "line 3, column 3 (domega): missing value");
    let msg = csv_error("step,dv,domega,dr,dalpha\n0,0,0,0\n");
    assert!(msg.starts_with("line 2: expected 5 values"), "{msg}");
    let msg = csv_error("step,dv,domega,dr,dalpha\n0,0,0,0,0,0\n");
    assert!(msg.contains("found 6"), "{msg}");
}

#[test]
fn csv_rejects_non_numeric_and_non_finite_values() {
    let msg = csv_error("step,dv,domega,dr,dalpha\n0,0,0,abc,0\n");
    assert_eq!(msg, "line 2, column 4 (dr): not a number: \"abc\"");
    for bad in ["NaN", "nan", "inf", "-infinity"] {
        let msg = csv_error(&format!("step,dv,domega,dr,dalpha\n0,0,0,0,{bad}\n"));
        assert_eq!(
            msg,
            format!("line 2, column 5 (dalpha): must be finite, got {bad:?}")
        );
    }
    let msg = csv_error("step,dv,domega,dr,dalpha\n0.5,0,0,0,0\n");
    assert_eq!(msg, "line 2, column 1 (step): not a step number: \"0.5\"");
    let msg = csv_error("step,dv,domega,dr,dalpha\n-1,0,0,0,0\n");
    assert!(msg.contains("not a step number"), "{msg}");
}

#[test]
fn csv_rejects_out_of_order_steps() {
    let msg = csv_error("step,dv,domega,dr,dalpha\n0,0,0,0,0\n2,0,0,0,0\n");
    assert!(
        msg.starts_with("line 3, column 1 (step): expected step 1, found 2"),
        "{msg}"
    );
    let msg = csv_error("step,dv,domega,dr,dalpha\n1,0,0,0,0\n");
    assert!(msg.contains("expected step 0, found 1"), "{msg}");
    let msg = csv_error("step,dv,domega,dr,dalpha\n0,0,0,0,0\n0,0,0,0,0\n");
    assert!(msg.contains("expected step 1, found 0"), "{msg}");
}

#[test]
fn csv_file_errors_name_the_file() {
    let dir = std::env::temp_dir().join(format!("recede-noise-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.csv");
    std::fs::write(&path, "step,dv,domega,dr,dalpha\n0,0,x,0,0\n").unwrap();
    let msg = read_csv(&path, &seed()).unwrap_err().to_string();
    assert!(
        msg.starts_with(&format!("{}: line 2, column 3 (domega)", path.display())),
        "{msg}"
    );
    std::fs::write(&path, b"step,dv,domega,dr,dalpha\n0,0,\xff,0,0\n").unwrap();
    let msg = read_csv(&path, &seed()).unwrap_err().to_string();
    assert!(msg.contains("line 2: not valid UTF-8"), "{msg}");
    let missing = dir.join("missing.csv");
    let err = read_csv(&missing, &seed()).unwrap_err();
    assert!(matches!(err, NoiseError::Io { .. }));
    assert!(err.to_string().contains("missing.csv"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_short_replay_errors_at_the_missing_step() {
    let mut r = NoiseSource::Replay(vec![StepNoise::zero(2, 2); 3]);
    assert!(r.sample(2).is_ok());
    let err = r.sample(3).unwrap_err();
    assert_eq!(
        err.to_string(),
        "the noise replay has no row for step 3: it holds 3 rows, so the run can last at most 3 steps"
    );
    let mut empty = NoiseSource::Replay(Vec::new());
    assert!(empty.sample(0).is_err());
}

#[test]
fn the_seed_streams_are_unchanged() {
    // The first draws of seed 0 with the seed scenario's standard deviations, as recorded
    // in a run folder's noise.csv before the noise module became generic.
    let mut s = NoiseSource::gaussian(
        &[0.001, 0.026_179_938_779_914_94],
        &[0.001, 0.026_179_938_779_914_94],
        0,
    )
    .unwrap();
    let n = s.sample(0).unwrap();
    assert_eq!(n.actuator[0], 0.0006999607946268154);
    assert_eq!(n.actuator[1], 0.035229972338506436);
    assert_eq!(n.sensor[0], -0.0006469624568446362);
    assert_eq!(n.sensor[1], -0.030390880173981484);
}

#[test]
fn other_channel_counts_name_their_columns() {
    let channels = NoiseChannels::new(
        &["a".to_string(), "steer".to_string(), "b".to_string()],
        vec!["dpos_x".into()],
    );
    assert_eq!(channels.header(), "step,da,dsteer,db,dpos_x");
    let mut s = NoiseSource::gaussian(&[0.1, 0.2, 0.3], &[0.4], 1).unwrap();
    let seq: Vec<StepNoise> = (0..3).map(|k| s.sample(k).unwrap()).collect();
    assert_eq!((seq[0].actuator.len(), seq[0].sensor.len()), (3, 1));
    let text = to_csv_string(&channels, &seq);
    assert_eq!(parse_csv(&text, &channels).unwrap(), seq);
    // The seed's header does not read as these channels.
    let msg = parse_csv(&text, &seed()).unwrap_err().to_string();
    assert!(
        msg.starts_with("line 1, column 2 (dv): wrong header"),
        "{msg}"
    );
}
