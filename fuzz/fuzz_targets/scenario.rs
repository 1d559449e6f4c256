//! Fuzzes the scenario parser and validator: `Scenario::from_toml_str` on arbitrary text.
//!
//! Properties checked on every input:
//! - parsing and validation never panic: the result is a scenario or an error whose message
//!   is not empty;
//! - an accepted scenario passes `validate` again, and its derived quantities (step limit,
//!   references, weights, noise source) are computed without a panic and are finite where
//!   they must be;
//! - an accepted scenario written back with `to_toml_string` reads back equal, bit for bit.

#![no_main]

use libfuzzer_sys::fuzz_target;
use recede::scenario::Scenario;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let scenario = match Scenario::from_toml_str(text) {
        Ok(s) => s,
        Err(e) => {
            assert!(!e.to_string().is_empty());
            return;
        }
    };
    scenario
        .validate()
        .expect("an accepted scenario validates again");
    let steps = scenario.steps_limit();
    assert!(steps >= 1 && steps <= recede::scenario::MAX_STEPS);
    for t in [0.0, scenario.dt, scenario.duration * 0.5, scenario.duration] {
        let (x, u) = scenario.reference_at(t);
        assert!(
            x.iter().chain(&u).all(|v| v.is_finite()),
            "reference at {t}"
        );
    }
    let weights = scenario
        .measurement_weight()
        .into_iter()
        .chain(scenario.control_noise_weight())
        .chain(scenario.prior_weight());
    for w in weights {
        assert!(w.is_finite() && w > 0.0, "weight {w}");
    }
    scenario.noise_source(0).expect("validated noise is usable");
    let back = scenario
        .to_toml_string()
        .expect("an accepted scenario serialises");
    let again = Scenario::from_toml_str(&back).expect("the written scenario reads back");
    assert_eq!(again, scenario, "round trip through {back}");
});
