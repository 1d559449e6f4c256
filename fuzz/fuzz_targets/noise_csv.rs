//! Fuzzes the noise CSV parser: `recede::noise::parse_csv` on arbitrary text, for the seed's
//! channels and for the same channels with a drawn start (`start_<state>` and `y0_<output>`
//! columns on step 0's row).
//!
//! Properties checked on every input:
//! - parsing never panics: the result is rows or an error whose message is not empty;
//! - accepted rows are all finite, and written back with `to_csv_string` they parse again
//!   to the same numbers, bit for bit, and the text written ends with a line end.

#![no_main]

use libfuzzer_sys::fuzz_target;
use recede::noise::{parse_csv, to_csv_string, NoiseChannels, StepNoise};

/// Every number of a row, in one order, as bits.
fn bits(r: &StepNoise) -> Vec<u64> {
    r.actuator
        .iter()
        .chain(&r.sensor)
        .chain(&r.start)
        .chain(&r.start_sensor)
        .map(|v| v.to_bits())
        .collect()
}

fn check(text: &str, channels: &NoiseChannels) {
    let rows = match parse_csv(text, channels) {
        Ok(rows) => rows,
        Err(e) => {
            assert!(!e.to_string().is_empty());
            return;
        }
    };
    assert!(rows
        .iter()
        .all(|r| bits(r).into_iter().all(|b| f64::from_bits(b).is_finite())));
    let written = to_csv_string(channels, &rows);
    assert!(written.ends_with('\n'));
    let again = parse_csv(&written, channels).expect("recede reads what it writes");
    assert_eq!(rows.len(), again.len());
    for (a, b) in rows.iter().zip(&again) {
        assert_eq!(bits(a), bits(b));
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let seed = NoiseChannels::seed();
    let states = ["px", "py", "theta"].map(String::from);
    check(text, &seed);
    check(text, &seed.clone().with_start(&states));
});
