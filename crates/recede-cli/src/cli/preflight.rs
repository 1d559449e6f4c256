//! Checks made before any work starts, beyond the scenario's own validation: what the
//! solver can hold, and whether the run fits the machine.
//!
//! The resource estimate comes from measurements of `recede run` (release build, one core
//! of the development machine), peak resident memory and loop time over horizons 10 to
//! 1000 and 500 to 10,000 steps:
//!
//! - memory ≈ 8 MiB + steps × (1 KiB + 32 bytes × (MPC horizon + 1)) + 2 KiB per horizon
//!   stage of the two solvers (each step keeps its MPC prediction; measured 0.95 KiB a
//!   step at horizon 10, 3.2 KiB at horizon 100), plus 64 MiB and 1 KiB a step for the
//!   figures and the animation;
//! - time ≈ steps × (20 µs + 4 µs × (MPC horizon + estimator horizon)) (measured 46 µs a
//!   step at horizons 10 + 10, 300 µs at 100 + 10, 3.6 ms at 1000 + 10).
//!
//! A Monte Carlo holds one run per worker at a time, and 1 KiB for each run's row. A job
//! whose memory estimate is above half the machine's memory ([`memory_limit`]) is refused
//! with the numbers (exit 2); one estimated at more than [`SLOW_WARNING_S`] gets a note on
//! stderr.

use recede::ocp::MAX_PATH_CONSTRAINTS;
use recede::scenario::Scenario;

use super::error::CliError;
use super::source::size;

/// Above this estimated wall-clock time, a note says how long the job will take, s.
pub const SLOW_WARNING_S: f64 = 600.0;

/// What a job is estimated to need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Peak memory, bytes.
    pub memory: u64,
    /// Wall-clock time, s.
    pub time_s: f64,
}

/// The estimate for `runs` runs of `scenario` on `jobs` workers, with or without figures.
pub fn estimate(scenario: &Scenario, runs: u64, jobs: usize, plots: bool) -> Estimate {
    let steps = scenario.steps_limit() as f64;
    let n_mpc = scenario.mpc.horizon as f64;
    let n_est = scenario.estimator.horizon as f64;
    let mut per_run =
        8.0 * 1024.0 * 1024.0 + steps * (1024.0 + 32.0 * (n_mpc + 1.0)) + 2048.0 * (n_mpc + n_est);
    if plots {
        per_run += 64.0 * 1024.0 * 1024.0 + 1024.0 * steps;
    }
    let runs_f = runs as f64;
    let workers = (jobs.max(1) as f64).min(runs_f.max(1.0));
    let memory = per_run * workers + 1024.0 * runs_f;
    let time_s = runs_f * steps * (20e-6 + 4e-6 * (n_mpc + n_est)) / workers;
    Estimate {
        memory: if memory.is_finite() && memory < 1.8e19 {
            memory as u64
        } else {
            u64::MAX
        },
        time_s,
    }
}

/// Half the machine's memory (from /proc/meminfo), or 8 GiB where it cannot be read.
pub fn memory_limit() -> u64 {
    let total_kib = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("MemTotal:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse::<u64>().ok())
        });
    match total_kib {
        Some(kib) if kib > 0 => kib.saturating_mul(1024) / 2,
        _ => 8 << 30,
    }
}

/// A duration for a message: `40 s`, `12 min`, `3.5 h`, `2.1 days`.
pub fn duration(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 172_800.0 {
        format!("{:.1} h", s / 3600.0)
    } else {
        format!("{:.1} days", s / 86_400.0)
    }
}

/// Checks what the solver can hold: at most [`MAX_PATH_CONSTRAINTS`] obstacles (each is one
/// path constraint of the MPC at every stage).
pub fn check_capacity(scenario: &Scenario) -> Result<(), CliError> {
    let n = scenario.obstacles.len();
    if n > MAX_PATH_CONSTRAINTS {
        return Err(CliError::bad_input(format!(
            "obstacles: at most {MAX_PATH_CONSTRAINTS} obstacles, got {n} (each is a path \
             constraint of the MPC, and the solver holds at most {MAX_PATH_CONSTRAINTS} per stage)"
        )));
    }
    Ok(())
}

/// Checks that `runs` runs of `scenario` on `jobs` workers fit the machine: refused (bad
/// input) above [`memory_limit`], a note on stderr when slow.
pub fn check_resources(
    scenario: &Scenario,
    runs: u64,
    jobs: usize,
    plots: bool,
) -> Result<Estimate, CliError> {
    let e = estimate(scenario, runs, jobs, plots);
    let limit = memory_limit();
    let shape = format!(
        "MPC horizon {}, estimator horizon {}, up to {} steps{}",
        scenario.mpc.horizon,
        scenario.estimator.horizon,
        scenario.steps_limit(),
        if runs > 1 {
            format!(", {runs} runs on {jobs} workers")
        } else {
            String::new()
        }
    );
    if e.memory > limit {
        return Err(CliError::bad_input(format!(
            "this job is too big for this machine: {shape} needs about {} of memory \
             (the limit is {}, half the machine's memory) and about {}; shorten \
             `duration`, `mpc.horizon` or `estimator.horizon`{}",
            size(e.memory),
            size(limit),
            duration(e.time_s),
            if runs > 1 {
                ", or use fewer --jobs"
            } else {
                ""
            }
        )));
    }
    if e.time_s > SLOW_WARNING_S {
        eprintln!(
            "note: {shape}: estimated at about {} and {} of memory",
            duration(e.time_s),
            size(e.memory)
        );
    }
    Ok(e)
}

/// Every check of this module, for a job of `runs` runs on `jobs` workers.
pub fn check(scenario: &Scenario, runs: u64, jobs: usize, plots: bool) -> Result<(), CliError> {
    check_capacity(scenario)?;
    check_resources(scenario, runs, jobs, plots).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_grows_with_horizon_steps_and_workers() {
        let mut s = Scenario::builtin("seed").unwrap();
        let small = estimate(&s, 1, 1, false);
        assert!(small.memory < 64 << 20, "{small:?}");
        s.mpc.horizon = 10_000;
        s.duration = s.dt * 1e6;
        let huge = estimate(&s, 1, 1, false);
        assert!(huge.memory > 100 << 30, "{huge:?}");
        assert!(huge.time_s > 3600.0, "{huge:?}");
        let s = Scenario::builtin("seed").unwrap();
        assert!(estimate(&s, 100, 4, false).memory > estimate(&s, 100, 1, false).memory);
        assert!(estimate(&s, 1, 1, true).memory > small.memory);
    }

    #[test]
    fn durations_read_well() {
        assert_eq!(duration(40.0), "40 s");
        assert_eq!(duration(720.0), "12 min");
        assert_eq!(duration(3.5 * 3600.0), "3.5 h");
    }
}
