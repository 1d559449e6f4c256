//! The outlier noise model: no outliers leaves every draw as it was, the outlier rate and
//! size match the setting, and a recording with outliers replays exactly.

use super::test_support::bits;
use super::*;

const ACT: [f64; 2] = [0.001, 0.026_179_938_779_914_94];
const SEN: [f64; 2] = [0.001, 0.026_179_938_779_914_94];

fn gaussian(seed: u64) -> GaussianNoise {
    GaussianNoise::new(&ACT, &SEN, seed).unwrap()
}

#[test]
fn probability_zero_gives_todays_noise_bit_for_bit() {
    for seed in [0, 1, 42] {
        let mut plain = gaussian(seed);
        let mut zero = gaussian(seed)
            .with_outliers(&[0.0, 0.0], &[0.1, 0.5])
            .unwrap();
        for k in (0..2000).chain([1 << 20, (1 << 36) - 1]) {
            assert_eq!(
                bits(&plain.sample(k).unwrap()),
                bits(&zero.sample(k).unwrap())
            );
        }
    }
}

#[test]
fn outliers_change_only_their_channel_and_step_by_the_drawn_value() {
    let mut plain = gaussian(9);
    let mut with = gaussian(9).with_outliers(&[0.2, 0.0], &[0.1, 0.5]).unwrap();
    let mut probe = Outliers::new(&[0.2, 0.0], &[0.1, 0.5], 9).unwrap();
    let mut seen = 0;
    for k in 0..500 {
        let (a, b) = (plain.sample(k).unwrap(), with.sample(k).unwrap());
        assert_eq!(a.actuator, b.actuator);
        let drawn = probe.draw(k);
        assert_eq!(drawn[1], None, "probability 0 never draws");
        assert_eq!(b.sensor[1].to_bits(), a.sensor[1].to_bits());
        match drawn[0] {
            Some(o) => {
                seen += 1;
                assert_eq!(b.sensor[0], a.sensor[0] + o);
            }
            None => assert_eq!(b.sensor[0].to_bits(), a.sensor[0].to_bits()),
        }
    }
    assert!(seen > 0);
    // A step's outliers do not depend on what was sampled before.
    let mut fresh = Outliers::new(&[0.2, 0.0], &[0.1, 0.5], 9).unwrap();
    assert_eq!(fresh.draw(321), probe.draw(321));
}

#[test]
fn the_outlier_rate_and_size_match_the_setting() {
    let p = [0.05, 0.3];
    let std = [0.1, 2.0];
    let n = 40_000;
    let mut o = Outliers::new(&p, &std, 3).unwrap();
    let mut count = [0usize; 2];
    let mut sum_sq = [0.0; 2];
    for k in 0..n {
        for (i, d) in o.draw(k).into_iter().enumerate() {
            if let Some(v) = d {
                count[i] += 1;
                sum_sq[i] += v * v;
            }
        }
    }
    for i in 0..2 {
        // The count is Binomial(n, p): within 5 of its standard deviations.
        let expected = n as f64 * p[i];
        let sigma = (n as f64 * p[i] * (1.0 - p[i])).sqrt();
        let c = count[i] as f64;
        assert!(
            (c - expected).abs() < 5.0 * sigma,
            "channel {i}: {c} vs {expected} +- {sigma}"
        );
        // The mean square of c zero-mean Gaussians is std^2 with relative std sqrt(2 / c).
        let ms = sum_sq[i] / c;
        let rel = (ms / (std[i] * std[i]) - 1.0).abs();
        assert!(
            rel < 5.0 * (2.0 / c).sqrt(),
            "channel {i}: mean square {ms}"
        );
    }
    // The two channels' outliers are not the same events.
    let mut o = Outliers::new(&[0.5, 0.5], &[1.0, 1.0], 3).unwrap();
    let both = (0..4000)
        .filter(|&k| {
            let d = o.draw(k);
            d[0].is_some() && d[1].is_some()
        })
        .count() as f64;
    // Independent: P(both) = 0.25, binomial std sqrt(4000 * 0.25 * 0.75) = 27.4.
    assert!((both - 1000.0).abs() < 5.0 * 27.4, "{both}");
}

#[test]
fn bad_outlier_settings_are_rejected() {
    let e = gaussian(0).with_outliers(&[0.1], &[0.1]).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("outlier_probability: has 1 entries"),
        "{e}"
    );
    let e = gaussian(0).with_outliers(&[0.1, 0.1], &[0.1]).unwrap_err();
    assert!(
        e.to_string().starts_with("outlier_std: has 1 entries"),
        "{e}"
    );
    let e = gaussian(0)
        .with_outliers(&[0.1, 1.5], &[0.1, 0.1])
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "outlier_probability[1]: must be in [0, 1], got 1.5"
    );
    let e = gaussian(0)
        .with_outliers(&[0.1, 0.1], &[f64::NAN, 0.1])
        .unwrap_err();
    assert!(matches!(e, NoiseError::InvalidStd { .. }), "{e}");
}

#[test]
fn a_recording_with_outliers_replays_exactly() {
    let mut live =
        NoiseSource::Gaussian(gaussian(4).with_outliers(&[0.1, 0.1], &[0.1, 0.5]).unwrap());
    let recorded: Vec<StepNoise> = (0..300).map(|k| live.sample(k).unwrap()).collect();
    let channels = NoiseChannels::seed();
    let csv = to_csv_string(&channels, &recorded);
    let mut replay = NoiseSource::Replay(parse_csv(&csv, &channels).unwrap());
    for (k, r) in recorded.iter().enumerate() {
        assert_eq!(bits(&replay.sample(k).unwrap()), bits(r));
    }
}
