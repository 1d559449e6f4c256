//! Fuzzes the noise CSV parser: `recede::sim::noise::parse_csv` on arbitrary text.
//!
//! Properties checked on every input:
//! - parsing never panics: the result is rows or an error whose message is not empty;
//! - accepted rows are all finite, and written back with `to_csv_string` they parse again
//!   to the same numbers, bit for bit, and the text written ends with a line end.

#![no_main]

use libfuzzer_sys::fuzz_target;
use recede::sim::noise::{parse_csv, to_csv_string};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let rows = match parse_csv(text) {
        Ok(rows) => rows,
        Err(e) => {
            assert!(!e.to_string().is_empty());
            return;
        }
    };
    let bits = |r: &recede::sim::noise::StepNoise| {
        [r.dv, r.domega, r.dr, r.dalpha].map(f64::to_bits)
    };
    assert!(rows
        .iter()
        .all(|r| [r.dv, r.domega, r.dr, r.dalpha].iter().all(|v| v.is_finite())));
    let written = to_csv_string(&rows);
    assert!(written.ends_with('\n'));
    let again = parse_csv(&written).expect("recede reads what it writes");
    assert_eq!(rows.len(), again.len());
    for (a, b) in rows.iter().zip(&again) {
        assert_eq!(bits(a), bits(b));
    }
});
