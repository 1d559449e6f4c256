//! `recede run`: one closed-loop run, its summary table and its run folder.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use recede::noise::{self, NoiseSource};
use recede::scenario::{self as scenarios, ReferenceKind, Scenario, DEFAULT_SCENARIO};
use recede::sim::record::{RunSummary, StepRecord};
use recede::sim::{LoopSettings, RunOutput, SimError, Simulation};
use recede_cli::report::{self, ReportContext};

use super::error::CliError;
use super::output::{self, NoiseOrigin, SummaryFile, Timing};
use super::run_folder::{Destination, Staged};
use super::source::{self, LoadedScenario};
use super::table::{self, TableContext};

/// The seed used when `--seed` is not given.
pub const DEFAULT_SEED: u64 = 0;

/// Arguments of `recede run`.
#[derive(Debug, Args)]
#[command(after_long_help = RUN_AFTER_HELP)]
pub struct RunArgs {
    /// Scenario to run: a built-in name (`recede scenario list`) or a TOML file.
    ///
    /// A built-in name wins over a file of the same name: write ./NAME for the file.
    #[arg(short, long, value_name = "NAME|FILE", default_value = DEFAULT_SCENARIO)]
    pub scenario: String,

    /// Seed of the actuator and sensor noise streams [default: 0].
    ///
    /// The same scenario and seed give the same run, bit for bit, on the same build.
    #[arg(
        long,
        value_name = "N",
        conflicts_with = "noise",
        allow_hyphen_values = true
    )]
    pub seed: Option<u64>,

    /// Replay the noise recorded in FILE instead of drawing it from a seed.
    ///
    /// FILE is a run folder's noise.csv (header `step,dv,domega,dr,dalpha`).
    #[arg(long, value_name = "FILE")]
    pub noise: Option<PathBuf>,

    /// Run folder to write [default: runs/<scenario>-seed<N>].
    ///
    /// With --noise the default is runs/<scenario>-replay-<file stem>.
    #[arg(short, long, value_name = "DIR")]
    pub out: Option<PathBuf>,

    /// Replace the run folder if it exists.
    ///
    /// Only an empty folder or a folder recede wrote (its .recede-manifest lists every file
    /// in it, unchanged) is ever replaced, and only once the new run is complete.
    #[arg(long)]
    pub force: bool,

    /// Do not draw the figures, the animation and index.html (much faster).
    #[arg(long)]
    pub no_plots: bool,

    /// Leave the wall-clock times out: no timing.csv, and null timing fields in
    /// summary.json, which is then byte-identical for the same scenario and seed (steps.csv
    /// always is).
    #[arg(long)]
    pub no_timing: bool,
}

const RUN_AFTER_HELP: &str = "\
The run folder holds:
  steps.csv      one row per control step: time, ground truth, estimate, reference, clean and
                 noisy measurement, commanded and applied control, MPC and MHE status,
                 iterations and fallback, and (last two columns) their solve times in µs
  summary.json   scenario, seed, recede version, the run summary, final truth and estimate
  noise.csv      the noise drawn at every step, to replay with --noise
  scenario.toml  the scenario as given (run it again with --scenario FILE)
  *.png, *.svg   figures: sensor, states, path, controls, solve_times
  animation.gif  the robot, its path and the MPC's predicted horizon, step by step
  index.html     one page with the summary, every figure and the animation

Everything is written to a hidden folder next to DIR first and renamed to DIR at the end: a
run that fails leaves nothing under DIR. Exit codes: 0 done (whether or not the goal was
reached), 2 bad input (scenario, option, noise file, existing DIR), 1 failure.

Examples:
  recede run
  recede run --scenario tracking --seed 7 --no-plots
  recede scenario show seed > mine.toml && recede run --scenario mine.toml --out runs/mine
  recede run --noise runs/seed-seed0/noise.csv --out runs/replay";

/// One run with every input checked: the scenario's loop and its noise, ready to run.
pub struct Prepared {
    /// The closed loop.
    pub simulation: Box<dyn Simulation>,
    /// The noise it will be driven by.
    pub noise: NoiseSource,
    /// Where the noise comes from (a seed or a replayed file).
    pub origin: NoiseOrigin,
}

/// Checks what one run of `loaded` needs (its size, its noise file) and builds its loop;
/// nothing runs yet. `noise_file` replays a noise file instead of drawing from `seed`.
pub fn prepare(
    loaded: &LoadedScenario,
    seed: Option<u64>,
    noise_file: Option<&Path>,
    plots: bool,
) -> Result<Prepared, CliError> {
    let scenario = &loaded.scenario;
    super::preflight::check_resources(scenario, 1, 1, plots)?;
    let simulation = scenarios::build(scenario, &LoopSettings::default()).map_err(build_error)?;
    let channels = simulation.noise_channels();
    let (noise, origin) = match noise_file {
        Some(path) => {
            let replay = source::replay_noise(path, scenario, &channels)?;
            let file = path.display().to_string();
            (replay, NoiseOrigin::Replay { file })
        }
        None => {
            let seed = seed.unwrap_or(DEFAULT_SEED);
            let gaussian = scenario
                .noise_source(seed)
                .map_err(|e| CliError::bad_input(format!("noise: {e}")))?;
            (gaussian, NoiseOrigin::Gaussian { seed })
        }
    };
    Ok(Prepared {
        simulation,
        noise,
        origin,
    })
}

impl Prepared {
    /// Runs the loop; returns the record and the loop's wall-clock time in seconds.
    pub fn run(self) -> Result<(RunOutput, f64), CliError> {
        let Prepared {
            simulation,
            mut noise,
            origin,
        } = self;
        let started = Instant::now();
        let result = simulation.run(&mut noise);
        let loop_s = started.elapsed().as_secs_f64();
        result
            .map(|o| (o, loop_s))
            .map_err(|e| sim_error(e, &origin))
    }
}

/// Runs `recede run`.
pub fn execute(args: &RunArgs) -> Result<(), CliError> {
    // Every input is checked before anything runs or is written.
    let loaded = source::load(&args.scenario)?;
    let scenario = &loaded.scenario;
    let prepared = prepare(&loaded, args.seed, args.noise.as_deref(), !args.no_plots)?;
    let origin = prepared.origin.clone();
    let out = match &args.out {
        Some(dir) => dir.clone(),
        None => default_folder(&scenario.name, &origin),
    };
    let destination = Destination::check(&out, args.force)?;

    let progress = Progress::new();
    progress.say(&format!("running {} ...", scenario.name));
    let (output, loop_s) = prepared.run().inspect_err(|_| progress.clear())?;

    if !args.no_plots {
        progress.say("drawing figures and animation ...");
    }
    let timing = (!args.no_timing).then_some(Timing { loop_s });
    let written = write_folder(
        &destination,
        &loaded,
        &origin,
        &output,
        timing,
        !args.no_plots,
    );
    progress.clear();
    let folder = written?;

    let noise_text = match &origin {
        NoiseOrigin::Gaussian { seed } => format!("seed {seed}"),
        NoiseOrigin::Replay { file } => format!("noise replayed from {file}"),
    };
    let ctx = TableContext {
        scenario: &scenario.name,
        origin: loaded.origin.to_string(),
        noise: noise_text,
        dt: scenario.dt,
        goal_tolerance: scenario.goal_tolerance,
        loop_s,
        estimator: report::estimator_label(&output.names.estimator),
        states: output.names.states.clone(),
    };
    let mut text = table::summary_table(&ctx, &output.summary);
    text.push_str(&format!("\nrun folder: {}", folder.display()));
    if !args.no_plots {
        text.push_str(&format!(
            " (figures and animation: {})",
            folder.join(report::PAGE_FILE).display()
        ));
    }
    text.push('\n');
    super::print(&text)
}

/// `runs/<name>-seed<N>`, or `runs/<name>-replay-<file stem>` for a replay.
pub fn default_folder(name: &str, origin: &NoiseOrigin) -> PathBuf {
    let leaf = match origin {
        NoiseOrigin::Gaussian { seed } => format!("{name}-seed{seed}"),
        NoiseOrigin::Replay { file } => {
            let stem = Path::new(file)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let stem: String = stem
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || matches!(c, '-' | '_') {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            format!("{name}-replay-{stem}")
        }
    };
    Path::new("runs").join(leaf)
}

/// An error while building the loop (before anything runs).
pub fn build_error(e: SimError) -> CliError {
    match e {
        e @ (SimError::Estimator(_) | SimError::Noise(_)) => CliError::bad_input(e.to_string()),
        e @ SimError::Settings(_) => CliError::failure(e.to_string()),
    }
}

fn sim_error(e: SimError, origin: &NoiseOrigin) -> CliError {
    match (e, origin) {
        (SimError::Noise(n), NoiseOrigin::Replay { file }) => {
            CliError::bad_input(format!("--noise: {file}: {n}"))
        }
        (SimError::Noise(n), NoiseOrigin::Gaussian { .. }) => {
            CliError::bad_input(format!("noise: {n}"))
        }
        (e @ SimError::Estimator(_), _) => CliError::bad_input(e.to_string()),
        (e @ SimError::Settings(_), _) => CliError::failure(e.to_string()),
    }
}

/// Writes the run folder of `output` at `destination`: the CSV files, the scenario, the
/// summary and (with `plots`) the figures, the animation and the page; staged and renamed
/// at the end, so a failure leaves nothing behind. Returns the folder.
pub fn write_folder(
    destination: &Destination,
    loaded: &LoadedScenario,
    origin: &NoiseOrigin,
    output: &RunOutput,
    timing: Option<Timing>,
    plots: bool,
) -> Result<PathBuf, CliError> {
    let scenario = &loaded.scenario;
    let staged = destination.stage()?;
    staged.write("steps.csv", output::steps_csv(&output.names, &output.steps))?;
    if timing.is_some() {
        staged.write("timing.csv", output::timing_csv(&output.steps))?;
    }
    staged.write(
        "noise.csv",
        noise::to_csv_string(&output.noise_channels, &output.noise),
    )?;
    staged.write("scenario.toml", &loaded.text)?;
    if plots {
        let ctx = report_context(loaded, origin, output);
        write_figures(&staged, &ctx, &output.steps, &output.summary)?;
    }
    let summary = SummaryFile::new(
        scenario,
        loaded.origin.to_string(),
        origin.clone(),
        output,
        timing,
    );
    let json = summary
        .to_json()
        .map_err(|e| CliError::failure(format!("cannot write summary.json: {e}")))?;
    staged.write("summary.json", json)?;
    staged.commit()
}

/// Draws the figures, the animation and index.html into the staging folder.
fn write_figures(
    staged: &Staged,
    ctx: &ReportContext,
    steps: &[StepRecord],
    summary: &RunSummary,
) -> Result<(), CliError> {
    report::write_report(&staged.dir, ctx, steps, summary)
        .map(|_| ())
        .map_err(|e| CliError::failure(format!("report: {e}")))
}

/// What the report needs from the scenario.
fn report_context(
    loaded: &LoadedScenario,
    origin: &NoiseOrigin,
    output: &RunOutput,
) -> ReportContext {
    let s: &Scenario = &loaded.scenario;
    let reference_path = if s.reference.kind == ReferenceKind::Line {
        let n = output.steps.len().max(1) + s.mpc.horizon;
        (0..=n)
            .map(|k| {
                let r = s.reference_at(k as f64 * s.dt).0;
                [r[0], r[1]]
            })
            .collect()
    } else {
        Vec::new()
    };
    let noise = match origin {
        NoiseOrigin::Gaussian { seed } => format!("Gaussian, seed {seed}"),
        NoiseOrigin::Replay { file } => format!("replayed from {file}"),
    };
    let source = loaded.origin.to_string();
    let info = s.model_info();
    let sensors =
        report::from_scenario::sensor_view(&s.sensor_list(), info.states.len(), info.pose);
    ReportContext {
        scenario_name: s.name.clone(),
        dt: s.dt,
        names: output.names.clone(),
        angle_outputs: sensors.angle_outputs,
        sensor_title: sensors.title,
        from_measurement: sensors.from_measurement,
        pose: info.pose,
        shape: report::from_scenario::robot_shape(&s.model, &info.states),
        landmarks: sensors.landmarks,
        goal: planar_goal(s),
        robot_diameter: s.robot_diameter,
        obstacles: s
            .obstacles
            .iter()
            .map(|o| report::Obstacle {
                x: o.x,
                y: o.y,
                diameter: o.diameter,
            })
            .collect(),
        reference_path,
        control_lower: s.mpc.control_lower.clone(),
        control_upper: s.mpc.control_upper.clone(),
        scenario_toml: loaded.text.clone(),
        summary_rows: vec![
            ("scenario source".into(), source),
            ("noise".into(), noise),
            (
                "integrator".into(),
                format!("{:?}", s.integrator).to_lowercase(),
            ),
            (
                "horizons".into(),
                if output.names.estimator == "mhe" {
                    format!("MPC N = {}, MHE N = {}", s.mpc.horizon, s.estimator.horizon)
                } else {
                    format!("MPC N = {}", s.mpc.horizon)
                },
            ),
            ("recede version".into(), env!("CARGO_PKG_VERSION").into()),
        ],
    }
}

/// The goal's planar pose `[x, y, heading]` (NaN where the model has none) for the figures.
fn planar_goal(s: &Scenario) -> [f64; 3] {
    match s.model_info().pose {
        Some(p) => [
            s.goal[p.x],
            s.goal[p.y],
            p.heading.map_or(f64::NAN, |h| s.goal[h]),
        ],
        None => [f64::NAN; 3],
    }
}

/// A one-line status on stderr, only when both stdout and stderr are terminals.
struct Progress {
    on: bool,
}

impl Progress {
    fn new() -> Self {
        Self {
            on: std::io::stdout().is_terminal() && std::io::stderr().is_terminal(),
        }
    }

    fn say(&self, text: &str) {
        if self.on {
            eprint!("\r\x1b[2K{text}");
        }
    }

    fn clear(&self) {
        if self.on {
            eprint!("\r\x1b[2K");
        }
    }
}
