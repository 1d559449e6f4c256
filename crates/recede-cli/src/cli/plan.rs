//! `recede plan`: one MPC solve from a given state.

use std::fmt::Write as _;

use clap::Args;
use recede::scenario::{build_planner, DEFAULT_SCENARIO};
use recede::solver::SolverSettings;
use serde::Serialize;
use serde_json::Value;

use super::error::CliError;
use super::output::float_json;
use super::source;

/// Arguments of `recede plan`.
#[derive(Debug, Args)]
#[command(after_long_help = PLAN_AFTER_HELP)]
pub struct PlanArgs {
    /// Scenario whose MPC to solve: a built-in name or a TOML file.
    #[arg(short, long, value_name = "NAME|FILE", default_value = DEFAULT_SCENARIO)]
    pub scenario: String,

    /// State to plan from, `px,py,theta` (m, m, rad); negative numbers as typed:
    /// `--state -2,1.5,-2.5`.
    #[arg(
        long,
        value_name = "PX,PY,THETA",
        allow_hyphen_values = true,
        value_parser = parse_state
    )]
    pub state: [f64; 3],

    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
}

const PLAN_AFTER_HELP: &str = "\
The MPC is the scenario's (horizon, weights, bounds, obstacles), with its reference at t = 0,
solved cold from --state. The output gives the solver status, the objective, the iterations,
the KKT residuals (stationarity, feasibility, complementarity; unscaled infinity norms) and
the N + 1 planned states and N planned controls.

Exit codes: 0 converged, 1 the solver did not converge (the result is still printed),
2 bad input (scenario, a state that is not 3 finite numbers, outside the MPC's state bounds
or inside an obstacle).

Examples:
  recede plan --state -2,1.5,-2.5
  recede plan --scenario obstacle --state 0,0,0 --json";

/// Parses `px,py,theta`: exactly three finite numbers.
pub fn parse_state(text: &str) -> Result<[f64; 3], String> {
    if text.trim().is_empty() {
        return Err("expected 3 comma-separated numbers px,py,theta, got nothing".into());
    }
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!(
            "expected 3 comma-separated numbers px,py,theta, found {} value{}",
            parts.len(),
            if parts.len() == 1 { "" } else { "s" }
        ));
    }
    let names = ["px", "py", "theta"];
    let mut state = [0.0; 3];
    for (i, part) in parts.iter().enumerate() {
        let v: f64 = part
            .parse()
            .map_err(|_| format!("{} is not a number: {part:?}", names[i]))?;
        if !v.is_finite() {
            return Err(format!("{} must be finite, got {part:?}", names[i]));
        }
        state[i] = v;
    }
    Ok(state)
}

/// Runs `recede plan`. Returns whether the solve converged.
pub fn execute(args: &PlanArgs) -> Result<bool, CliError> {
    let loaded = source::load(&args.scenario)?;
    let scenario = &loaded.scenario;
    let x = args.state;
    check_state(scenario, &x)?;

    // The scenario builds the MPC, with its reference at t = 0.
    let mut mpc = build_planner(scenario, SolverSettings::default())
        .map_err(|e| CliError::failure(e.to_string()))?;
    let step = mpc.plan(&x);
    let states = &step.states;
    let controls = &step.controls;
    let info = step.info;
    let converged = info.status.is_usable();

    let text = if args.json {
        let doc = PlanJson {
            scenario: &scenario.name,
            state: x,
            status: info.status.as_str(),
            converged,
            objective: float_json(info.objective),
            iterations: info.iterations,
            kkt: Kkt {
                stationarity: float_json(info.kkt.stationarity),
                feasibility: float_json(info.kkt.feasibility),
                complementarity: float_json(info.kkt.complementarity),
            },
            solve_time_us: info.solve_time.as_secs_f64() * 1e6,
            fallback: step.fallback,
            dt: scenario.dt,
            horizon: scenario.mpc.horizon,
            control: floats_json(&step.control),
            states: states.iter().map(|v| floats_json(v)).collect(),
            controls: controls.iter().map(|u| floats_json(u)).collect(),
        };
        let mut s = serde_json::to_string_pretty(&doc)
            .map_err(|e| CliError::failure(format!("cannot write JSON: {e}")))?;
        s.push('\n');
        s
    } else {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "recede plan: {} ({}) from [{}, {}, {}]",
            scenario.name, loaded.origin, x[0], x[1], x[2]
        );
        let _ = writeln!(s, "  {:<16} {}", "status", info.status);
        let _ = writeln!(s, "  {:<16} {}", "objective", info.objective);
        let _ = writeln!(s, "  {:<16} {}", "iterations", info.iterations);
        let _ = writeln!(
            s,
            "  {:<16} stationarity {:.2e}   feasibility {:.2e}   complementarity {:.2e}",
            "KKT residuals", info.kkt.stationarity, info.kkt.feasibility, info.kkt.complementarity
        );
        let _ = writeln!(
            s,
            "  {:<16} {:.1} µs",
            "solve time",
            info.solve_time.as_secs_f64() * 1e6
        );
        let _ = writeln!(
            s,
            "  {:<16} v = {:.6} m/s, omega = {:.6} rad/s{}",
            "first control",
            step.control[0],
            step.control[1],
            if step.fallback { " (fallback)" } else { "" }
        );
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "  {:>4} {:>8} {:>12} {:>12} {:>12} {:>12} {:>12}",
            "k", "t [s]", "px [m]", "py [m]", "theta [rad]", "v [m/s]", "omega [rad/s]"
        );
        for (k, xk) in states.iter().enumerate() {
            let _ = write!(
                s,
                "  {:>4} {:>8.3} {:>12.6} {:>12.6} {:>12.6}",
                k,
                k as f64 * scenario.dt,
                xk[0],
                xk[1],
                xk[2]
            );
            if let Some(u) = controls.get(k) {
                let _ = write!(s, " {:>12.6} {:>12.6}", u[0], u[1]);
            }
            s.push('\n');
        }
        s
    };
    super::print(&text)?;
    Ok(converged)
}

/// `recede plan --json`.
#[derive(Serialize)]
struct PlanJson<'a> {
    scenario: &'a str,
    state: [f64; 3],
    status: &'static str,
    converged: bool,
    objective: Value,
    iterations: usize,
    kkt: Kkt,
    solve_time_us: f64,
    fallback: bool,
    dt: f64,
    horizon: usize,
    control: Vec<Value>,
    states: Vec<Vec<Value>>,
    controls: Vec<Vec<Value>>,
}

/// KKT residuals in JSON.
#[derive(Serialize)]
struct Kkt {
    stationarity: Value,
    feasibility: Value,
    complementarity: Value,
}

fn floats_json(v: &[f64]) -> Vec<Value> {
    v.iter().map(|&f| float_json(f)).collect()
}

/// The state must lie within the MPC's state bounds and outside every obstacle.
fn check_state(scenario: &recede::scenario::Scenario, x: &[f64; 3]) -> Result<(), CliError> {
    let names = ["px", "py", "theta"];
    let m = &scenario.mpc;
    for i in 0..3 {
        if x[i] < m.state_lower[i] || x[i] > m.state_upper[i] {
            return Err(CliError::bad_input(format!(
                "--state: {} = {} is outside the MPC's state bounds [{}, {}] \
                 (mpc.state_lower[{i}] .. mpc.state_upper[{i}])",
                names[i], x[i], m.state_lower[i], m.state_upper[i]
            )));
        }
    }
    for (k, o) in scenario.obstacles.iter().enumerate() {
        let clearance = o.clearance(scenario.robot_diameter);
        let distance = (x[0] - o.x).hypot(x[1] - o.y);
        if distance < clearance {
            return Err(CliError::bad_input(format!(
                "--state: the robot at ({}, {}) overlaps obstacles[{k}] at ({}, {}): the \
                 centres are {distance} apart, less than the clearance {clearance}",
                x[0], x[1], o.x, o.y
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::parse_state;

    #[test]
    fn parses_states() {
        assert_eq!(parse_state("-2,1.5,-2.5"), Ok([-2.0, 1.5, -2.5]));
        assert_eq!(parse_state(" 1 , 2 ,3 "), Ok([1.0, 2.0, 3.0]));
        assert!(parse_state("1,2").unwrap_err().contains("found 2 values"));
        assert!(parse_state("1,2,3,4").is_err());
        assert!(parse_state("1,x,3")
            .unwrap_err()
            .contains("py is not a number"));
        assert!(parse_state("nan,0,0")
            .unwrap_err()
            .contains("px must be finite"));
        assert!(parse_state("0,0,inf")
            .unwrap_err()
            .contains("theta must be finite"));
        assert!(parse_state("").is_err());
    }
}
