//! `recede plan`: one MPC solve from a given state.

use std::fmt::Write as _;

use clap::Args;
use recede::scenario::{build_planner, DEFAULT_SCENARIO};
use recede::solver::SolverSettings;
use serde::Serialize;
use serde_json::Value;

use super::error::{compact, CliError};
use super::output::float_json;
use super::source;

/// Arguments of `recede plan`.
#[derive(Debug, Args)]
#[command(after_long_help = PLAN_AFTER_HELP)]
pub struct PlanArgs {
    /// Scenario whose MPC to solve: a built-in name or a TOML file.
    #[arg(short, long, value_name = "NAME|FILE", default_value = DEFAULT_SCENARIO)]
    pub scenario: String,

    /// State to plan from, one number per model state (the unicycle's `px,py,theta` in m,
    /// m, rad); negative numbers as typed: `--state -2,1.5,-2.5`.
    #[arg(long, value_name = "PX,PY,THETA", allow_hyphen_values = true)]
    pub state: String,

    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
}

const PLAN_AFTER_HELP: &str = "\
The MPC is the scenario's (horizon, weights, bounds, obstacles), with its reference at t = 0,
solved cold from --state. The output gives the solver status, the objective, the iterations,
the KKT residuals (stationarity, feasibility, complementarity; unscaled infinity norms) and
the N + 1 planned states and N planned controls.

Angle states (the unicycle's theta) are planned from their value in (-pi, pi]. A state exactly
on one of the MPC's state bounds gets that bound relaxed by 1e-8 relative, with a note: the
interior-point solver needs room inside the bounds, and from a bound the first step may have
none (py on its upper bound with heading 0 stays there whatever the controls).

Exit codes: 0 converged, 1 the solver did not converge (the result is still printed),
2 bad input (scenario, a state that is not 3 finite numbers, outside the MPC's state bounds
or inside an obstacle).

Examples:
  recede plan --state -2,1.5,-2.5
  recede plan --scenario obstacle --state 0,0,0 --json";

/// Parses a state: one finite number per name in `names` (the model's states), comma
/// separated.
pub fn parse_state(text: &str, names: &[String]) -> Result<Vec<f64>, String> {
    let n = names.len();
    let joined = names.join(",");
    if text.trim().is_empty() {
        return Err(format!(
            "expected {n} comma-separated numbers {joined}, got nothing"
        ));
    }
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != n {
        return Err(format!(
            "expected {n} comma-separated numbers {joined}, found {} value{}",
            parts.len(),
            if parts.len() == 1 { "" } else { "s" }
        ));
    }
    let mut state = vec![0.0; n];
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
    let info_names = scenario.model_info();
    let typed = parse_state(&args.state, &info_names.states)
        .map_err(|e| CliError::bad_input(format!("--state: {e}")))?;
    // Angles are planned from their value in (-pi, pi]: a heading of 1e300 is a heading.
    let x: Vec<f64> = typed
        .iter()
        .zip(&info_names.angle_states)
        .map(|(&v, &angle)| if angle { wrap(v) } else { v })
        .collect();
    check_state(scenario, &x)?;

    // The scenario builds the MPC, with its reference at t = 0. A state exactly on one of
    // its bounds gets that bound relaxed a little (see `relax_touched_bounds`).
    let mut planned = scenario.clone();
    let notes = relax_touched_bounds(&mut planned, &x);
    let mut mpc = build_planner(&planned, SolverSettings::default())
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
            notes: notes.clone(),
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
            "recede plan: {} ({}) from [{}]",
            scenario.name,
            loaded.origin,
            typed
                .iter()
                .map(|&v| compact(v))
                .collect::<Vec<_>>()
                .join(", ")
        );
        for (i, (&t, &w)) in typed.iter().zip(&x).enumerate() {
            if t != w {
                let _ = writeln!(
                    s,
                    "  note: the angle {} = {} is planned as {}",
                    info_names.states[i],
                    compact(t),
                    compact(w)
                );
            }
        }
        for note in &notes {
            let _ = writeln!(s, "  note: {note}");
        }
        let _ = writeln!(s, "  {:<16} {}", "status", info.status);
        let _ = writeln!(s, "  {:<16} {}", "objective", compact(info.objective));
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
        let first: Vec<String> = info_names
            .controls
            .iter()
            .zip(&step.control)
            .map(|(name, &u)| format!("{name} = {}", fixed(u)))
            .collect();
        let _ = writeln!(
            s,
            "  {:<16} {}{}",
            "first control",
            first.join(", "),
            if step.fallback { " (fallback)" } else { "" }
        );
        let _ = writeln!(s);
        let _ = write!(s, "  {:>4} {:>8}", "k", "t [s]");
        for name in info_names.states.iter().chain(&info_names.controls) {
            let _ = write!(s, " {name:>12}");
        }
        s.push('\n');
        for (k, xk) in states.iter().enumerate() {
            let _ = write!(s, "  {:>4} {:>8.3}", k, k as f64 * scenario.dt);
            for &v in xk {
                let _ = write!(s, " {:>12}", fixed(v));
            }
            if let Some(u) = controls.get(k) {
                for &v in u {
                    let _ = write!(s, " {:>12}", fixed(v));
                }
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
    state: Vec<f64>,
    status: &'static str,
    converged: bool,
    objective: Value,
    iterations: usize,
    kkt: Kkt,
    solve_time_us: f64,
    fallback: bool,
    /// What the plan changed about its input: relaxed bounds.
    notes: Vec<String>,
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

/// A table cell: six decimals for ordinary magnitudes, the compact form (`1e300`) beyond.
fn fixed(v: f64) -> String {
    if v.is_finite() && v.abs() < 1e9 {
        format!("{v:.6}")
    } else {
        compact(v)
    }
}

/// `angle` in (-pi, pi], exact for any finite magnitude (the remainder of a division is
/// exact in floating point, where `angle - round(angle / 2 pi) 2 pi` is not for 1e300).
fn wrap(angle: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let r = angle.rem_euclid(tau);
    if r > std::f64::consts::PI {
        r - tau
    } else {
        r
    }
}

/// Relative relaxation of a state bound that the start touches (IPOPT's default
/// `bound_relax_factor`).
const BOUND_RELAX: f64 = 1e-8;

/// Relaxes the MPC's state bounds that the start `x` lies exactly on, by [`BOUND_RELAX`]
/// relative, and returns a note for each.
///
/// The interior-point solver keeps every planned state strictly inside its bounds. From a
/// start on a bound, the first step may be unable to leave it: the unicycle at `py` = its
/// upper bound with heading 0 moves along x only, so `py` stays on the bound at the next
/// stage whatever the controls, no strictly interior plan exists, and the solve stalls.
fn relax_touched_bounds(scenario: &mut recede::scenario::Scenario, x: &[f64]) -> Vec<String> {
    let names = scenario.model_info().states;
    let m = &mut scenario.mpc;
    let mut notes = Vec::new();
    let relax = |b: f64| BOUND_RELAX * b.abs().max(1.0);
    for (i, &v) in x.iter().enumerate() {
        for (field, bound, sign) in [
            ("mpc.state_lower", &mut m.state_lower[i], -1.0),
            ("mpc.state_upper", &mut m.state_upper[i], 1.0),
        ] {
            if v == *bound {
                let by = relax(v);
                *bound = v + sign * by;
                notes.push(format!(
                    "{} = {} lies on its bound {field}[{i}]; the interior-point solver needs \
                     room inside the bounds, so this plan relaxes that bound by {}",
                    names[i],
                    compact(v),
                    compact(by)
                ));
            }
        }
    }
    notes
}

fn floats_json(v: &[f64]) -> Vec<Value> {
    v.iter().map(|&f| float_json(f)).collect()
}

/// The state must lie within the MPC's state bounds and outside every obstacle.
fn check_state(scenario: &recede::scenario::Scenario, x: &[f64]) -> Result<(), CliError> {
    let info = scenario.model_info();
    let names = &info.states;
    let m = &scenario.mpc;
    for i in 0..x.len() {
        if x[i] < m.state_lower[i] || x[i] > m.state_upper[i] {
            return Err(CliError::bad_input(format!(
                "--state: {} = {} is outside the MPC's state bounds [{}, {}] \
                 (mpc.state_lower[{i}] .. mpc.state_upper[{i}])",
                names[i], x[i], m.state_lower[i], m.state_upper[i]
            )));
        }
    }
    let (ix, iy) = info.pose.map_or((0, 1), |p| (p.x, p.y));
    for (k, o) in scenario.obstacles.iter().enumerate() {
        let clearance = o.clearance(scenario.robot_diameter);
        let distance = (x[ix] - o.x).hypot(x[iy] - o.y);
        if distance < clearance {
            return Err(CliError::bad_input(format!(
                "--state: the robot at ({}, {}) overlaps obstacles[{k}] at ({}, {}): the \
                 centres are {distance} apart, less than the clearance {clearance}",
                x[ix], x[iy], o.x, o.y
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    fn parse_state(text: &str) -> Result<Vec<f64>, String> {
        let names = ["px", "py", "theta"].map(String::from);
        super::parse_state(text, &names)
    }

    #[test]
    fn wraps_any_finite_angle_into_the_half_open_circle() {
        use std::f64::consts::PI;
        for a in [
            0.0,
            1.0,
            -1.0,
            PI,
            -PI,
            7.0,
            -7.0,
            1e300,
            -1e300,
            1e16,
            f64::MAX,
        ] {
            let w = super::wrap(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            if a.abs() < 10.0 {
                let turns = (a - w) / (2.0 * PI);
                assert!((turns - turns.round()).abs() < 1e-12, "{a} -> {w}");
            }
        }
        assert_eq!(super::wrap(-PI), PI);
    }

    #[test]
    fn parses_states() {
        assert_eq!(parse_state("-2,1.5,-2.5"), Ok(vec![-2.0, 1.5, -2.5]));
        assert_eq!(parse_state(" 1 , 2 ,3 "), Ok(vec![1.0, 2.0, 3.0]));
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
