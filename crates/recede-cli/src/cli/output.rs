//! The files of a run folder: `steps.csv`, `timing.csv` and `summary.json`.

use std::fmt::Write as _;

use recede::scenario::Scenario;
use recede::sim::record::{RecordNames, SolveRecord, StepRecord};
use recede::sim::RunOutput;
use serde::Serialize;
use serde_json::Value;

/// The header of `timing.csv`: the wall-clock solve times of each step, in microseconds.
pub const TIMING_HEADER: &str = "step,mpc_solve_us,mhe_solve_us";

/// `steps.csv`: the header [`RecordNames::step_columns`] (the seed's is
/// `step,t,truth_px,...,mhe_status,mhe_iterations,mhe_fallback`; everything a seed
/// reproduces bit for bit), then one row per step. Numbers are written in Rust's shortest round-trip form
/// (they read back bit for bit), except `t`, rounded to 1e-9 s for readability. The
/// estimator columns are empty at steps where no estimator ran.
pub fn steps_csv(names: &RecordNames, steps: &[StepRecord]) -> String {
    let mut out = String::with_capacity(64 + steps.len() * 400);
    out.push_str(&names.step_columns().join(","));
    out.push('\n');
    for s in steps {
        let t = (s.t * 1e9).round() / 1e9;
        let _ = write!(out, "{},{}", s.step, t);
        for v in s
            .truth
            .iter()
            .chain(&s.estimate)
            .chain(&s.reference)
            .chain(&s.measurement_clean)
            .chain(&s.measurement)
            .chain(&s.control_commanded)
            .chain(&s.control_applied)
        {
            let _ = write!(out, ",{v}");
        }
        push_solve(&mut out, Some(&s.mpc));
        push_solve(&mut out, s.estimator.as_ref());
        out.push('\n');
    }
    out
}

/// `timing.csv`: the MPC and estimator solve times of each step in microseconds with 3
/// decimals (the estimator column is empty where none ran).
pub fn timing_csv(steps: &[StepRecord]) -> String {
    let mut out = String::with_capacity(32 + steps.len() * 24);
    out.push_str(TIMING_HEADER);
    out.push('\n');
    for s in steps {
        let _ = write!(out, "{},{:.3},", s.step, s.mpc.time_s * 1e6);
        if let Some(e) = &s.estimator {
            let _ = write!(out, "{:.3}", e.time_s * 1e6);
        }
        out.push('\n');
    }
    out
}

fn push_solve(out: &mut String, record: Option<&SolveRecord>) {
    match record {
        Some(r) => {
            let _ = write!(
                out,
                ",{},{},{}",
                r.status,
                r.iterations,
                u8::from(r.fallback)
            );
        }
        None => out.push_str(",,,"),
    }
}

/// How the noise of a run was made.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NoiseOrigin {
    /// Seeded Gaussian noise.
    Gaussian {
        /// The seed.
        seed: u64,
    },
    /// A replayed noise file.
    Replay {
        /// The file, as given.
        file: String,
    },
}

/// Wall-clock figures of a run (null in `--no-timing` mode).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Timing {
    /// The closed loop (solves and simulation, no file writing), s.
    pub loop_s: f64,
}

/// The contents of `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SummaryFile {
    /// The version of recede that made the run.
    pub recede_version: &'static str,
    /// Where the scenario came from (`built-in seed` or the file path).
    pub scenario_source: String,
    /// The seed of the noise streams (null for a replay).
    pub seed: Option<u64>,
    /// How the noise was made.
    pub noise: NoiseOrigin,
    /// Whether the timing fields were written (false with `--no-timing`).
    pub timing_recorded: bool,
    /// The run's outcome (`recede::sim::record::RunSummary`); its `mpc_time` and
    /// `estimator_time` are null without timing.
    pub summary: Value,
    /// Ground truth at the end of the run.
    pub final_truth: Vec<f64>,
    /// Estimate at the end of the run.
    pub final_estimate: Vec<f64>,
    /// Wall-clock figures, null without timing.
    pub timing: Option<Timing>,
    /// The full scenario. JSON has no infinity: open bounds are the strings `"inf"` and
    /// `"-inf"` (as in TOML).
    pub scenario: Value,
}

impl SummaryFile {
    /// The summary of `output`.
    pub fn new(
        scenario: &Scenario,
        scenario_source: String,
        noise: NoiseOrigin,
        output: &RunOutput,
        timing: Option<Timing>,
    ) -> Self {
        let mut summary = serde_json::to_value(&output.summary).unwrap_or(Value::Null);
        if timing.is_none() {
            if let Value::Object(map) = &mut summary {
                for key in ["mpc_time", "estimator_time"] {
                    if let Some(v) = map.get_mut(key) {
                        *v = Value::Null;
                    }
                }
            }
        }
        let seed = match noise {
            NoiseOrigin::Gaussian { seed } => Some(seed),
            NoiseOrigin::Replay { .. } => None,
        };
        Self {
            recede_version: env!("CARGO_PKG_VERSION"),
            scenario_source,
            seed,
            noise,
            timing_recorded: timing.is_some(),
            summary,
            final_truth: output.final_truth.clone(),
            final_estimate: output.final_estimate.clone(),
            timing,
            scenario: scenario_json(scenario),
        }
    }

    /// Pretty-printed JSON with a final newline.
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        let mut s = serde_json::to_string_pretty(self)?;
        s.push('\n');
        Ok(s)
    }
}

/// The scenario as JSON, through its TOML form so that infinite bounds survive as strings.
pub fn scenario_json(scenario: &Scenario) -> Value {
    match toml::Value::try_from(scenario) {
        Ok(v) => toml_to_json(v),
        Err(_) => Value::Null,
    }
}

fn toml_to_json(v: toml::Value) -> Value {
    match v {
        toml::Value::String(s) => Value::String(s),
        toml::Value::Integer(i) => Value::from(i),
        toml::Value::Float(f) => float_json(f),
        toml::Value::Boolean(b) => Value::Bool(b),
        toml::Value::Datetime(d) => Value::String(d.to_string()),
        toml::Value::Array(a) => Value::Array(a.into_iter().map(toml_to_json).collect()),
        toml::Value::Table(t) => {
            Value::Object(t.into_iter().map(|(k, v)| (k, toml_to_json(v))).collect())
        }
    }
}

/// A float as JSON: a number when finite, else `"inf"`, `"-inf"` or `"nan"`.
pub fn float_json(f: f64) -> Value {
    if f.is_finite() {
        Value::from(f)
    } else if f.is_nan() {
        Value::String("nan".into())
    } else if f > 0.0 {
        Value::String("inf".into())
    } else {
        Value::String("-inf".into())
    }
}
