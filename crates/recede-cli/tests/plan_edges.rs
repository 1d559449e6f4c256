//! `recede plan` from the edges of its input (issue 11): a heading far outside (-pi, pi],
//! and states exactly on the MPC's state bounds.

mod cli_support;

use cli_support::{fresh_dir, recede, success};

/// The `status` line of a text plan.
fn status(stdout: &str) -> &str {
    stdout
        .lines()
        .find_map(|l| l.trim().strip_prefix("status"))
        .map_or("", str::trim)
}

#[test]
fn a_huge_heading_is_wrapped_and_printed_compactly() {
    let cwd = fresh_dir("plan_huge_heading");
    let out = success(&recede(&cwd, &["plan", "--state", "0,0,1e300"]));
    assert_eq!(status(&out), "converged", "{out}");
    assert!(out.contains("from [0, 0, 1e300]"), "{out}");
    assert!(
        out.contains("note: the angle theta = 1e300 is planned as"),
        "{out}"
    );
    // No 309-digit number anywhere.
    assert!(
        out.split(|c: char| !c.is_ascii_digit())
            .all(|t| t.len() < 30),
        "{out}"
    );
    // The same plan as from the wrapped heading.
    let wrapped = 1e300_f64.rem_euclid(std::f64::consts::TAU);
    let wrapped = if wrapped > std::f64::consts::PI {
        wrapped - std::f64::consts::TAU
    } else {
        wrapped
    };
    let state = format!("0,0,{wrapped}");
    let direct = success(&recede(&cwd, &["plan", "--state", &state, "--json"]));
    let huge = success(&recede(&cwd, &["plan", "--state", "0,0,1e300", "--json"]));
    let a: serde_json::Value = serde_json::from_str(&direct).unwrap();
    let b: serde_json::Value = serde_json::from_str(&huge).unwrap();
    assert_eq!(a["controls"], b["controls"]);
    assert_eq!(a["objective"], b["objective"]);
    assert_eq!(b["state"][2].as_f64(), Some(wrapped));
}

#[test]
fn states_on_a_bound_converge_with_a_note() {
    let cwd = fresh_dir("plan_on_bound");
    // Heading 0: py cannot change in the first step, so without the relaxation no plan
    // keeps py strictly below its bound.
    for state in ["4,4,0", "0,4,0", "-4,-4,0"] {
        let out = success(&recede(&cwd, &["plan", "--state", state]));
        assert_eq!(status(&out), "converged", "{state}: {out}");
        assert!(
            out.contains("lies on its bound mpc.state_upper[1]")
                || out.contains("lies on its bound mpc.state_lower[1]"),
            "{state}: {out}"
        );
        assert!(out.contains("relaxes that bound by 4e-8"), "{state}: {out}");
    }
    let json = success(&recede(&cwd, &["plan", "--state", "4,4,0", "--json"]));
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["status"], "converged");
    assert_eq!(v["notes"].as_array().map(Vec::len), Some(2), "{json}");
    // The planned states keep within the relaxed bounds.
    for x in v["states"].as_array().unwrap() {
        let py = x[1].as_f64().unwrap();
        assert!(py <= 4.0 + 4e-8, "{json}");
    }
    // A state strictly inside gets no note.
    let out = success(&recede(&cwd, &["plan", "--state", "0,3.9,0"]));
    assert!(!out.contains("note:"), "{out}");
}
