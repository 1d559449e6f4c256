//! `recede montecarlo`: many closed-loop runs over consecutive seeds, in parallel, with a
//! statistics table, `runs.csv`, `summary.json` and a figure of the distributions. The
//! logic lives in [`recede_cli::montecarlo`]; this is its command line.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use recede::scenario::{EstimatorKind, DEFAULT_SCENARIO};

use super::error::{CliError, EXIT_FAILURE, EXIT_OK};
use super::run_folder::Destination;
use recede_cli::montecarlo::{self as mc, MonteCarloError};

/// Arguments of `recede montecarlo`.
#[derive(Debug, Args)]
#[command(after_long_help = MONTECARLO_AFTER_HELP)]
pub struct MontecarloArgs {
    /// Scenario to run: a built-in name or a TOML file.
    #[arg(short, long, value_name = "NAME|FILE", default_value = DEFAULT_SCENARIO)]
    pub scenario: String,
    /// Number of runs (seeds FIRST_SEED, FIRST_SEED + 1, ...).
    #[arg(short = 'n', long, value_name = "N", default_value_t = 100)]
    pub runs: u64,
    /// The first seed (FIRST_SEED + N must stay at most 18446744073709551615).
    #[arg(long, value_name = "FIRST_SEED", default_value_t = 0)]
    pub seed: u64,
    /// Worker threads [default: all cores]. The results do not depend on it.
    #[arg(short, long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Folder for runs.csv, summary.json and the figure [default: runs/<scenario>-montecarlo].
    #[arg(short, long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Replace the output folder if it exists (only an empty folder or one recede wrote,
    /// with nothing added to it).
    #[arg(long)]
    pub force: bool,
    /// Run the scenario with this estimator instead of its own.
    #[arg(long, value_name = "mhe|ekf", value_parser = mc::parse_estimator)]
    pub estimator: Option<EstimatorKind>,
    /// Run every seed with both the MHE and the EKF and compare them seed by seed.
    #[arg(long, conflicts_with = "estimator")]
    pub compare: bool,
}

const MONTECARLO_AFTER_HELP: &str = "\
A run that fails (the solver or the noise gives an error, or a bug panics) is a row of
runs.csv with its error text; the table lists the reasons with how many runs each stopped,
and every statistic covers only the runs that finished.

Exit codes:
  0  every run finished, whether or not it reached the goal (the table says how many did)
  1  at least one run failed with an error or a panic; the table and the files are still
     written, and list the reasons
  2  bad input (scenario, option, an existing --out that is not replaceable, a job too big
     for the machine), found before any run starts
The output folder follows the rules of `recede run --out`: it is written to a hidden folder
next to DIR and renamed at the end, an existing DIR needs --force, and --force replaces only
a folder recede wrote.";

/// Runs `recede montecarlo`; the exit code is 0 when every run finished, 1 when one failed.
pub fn execute(args: &MontecarloArgs) -> Result<u8, CliError> {
    let mut scenario = super::source::load(&args.scenario)?.scenario;
    if let Some(kind) = args.estimator {
        scenario = mc::with_estimator(&scenario, kind);
    }
    if args.runs == 0 {
        return Err(CliError::bad_input("--runs: must be at least 1, got 0"));
    }
    let Some(seeds) = mc::checked_seeds(args.seed, args.runs) else {
        return Err(CliError::bad_input(format!(
            "--seed {} with --runs {}: the seeds would go past the largest seed, {}; \
             with --runs {} the first seed can be at most {}",
            args.seed,
            args.runs,
            u64::MAX,
            args.runs,
            u64::MAX - args.runs
        )));
    };
    if args.runs > mc::MAX_RUNS {
        return Err(CliError::bad_input(format!(
            "--runs: at most {} runs at a time, got {}",
            mc::MAX_RUNS,
            args.runs
        )));
    }
    scenario.validate()?;
    let jobs = args.jobs.unwrap_or(0);
    let workers = if jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        jobs
    };
    let total = args.runs * if args.compare { 2 } else { 1 };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-montecarlo", scenario.name)));
    let destination = Destination::check(&out, args.force)?;
    super::preflight::check(&scenario, total, workers, false)?;

    let target = if std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    };
    let bar = ProgressBar::with_draw_target(Some(total), target);
    if let Ok(style) =
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs {elapsed_precise} eta {eta}")
    {
        bar.set_style(style);
    }
    // `inc`, not `set_position`: completions arrive out of order from the workers.
    let progress = |_done: usize| bar.inc(1);
    let classify = |e: MonteCarloError| match e {
        MonteCarloError::Scenario(_)
        | MonteCarloError::NoRuns
        | MonteCarloError::TooManyRuns { .. } => CliError::bad_input(e.to_string()),
        _ => CliError::failure(e.to_string()),
    };
    let (table, failed, runs) = if args.compare {
        let c = mc::compare(&scenario, seeds, jobs, progress).map_err(classify)?;
        bar.finish_and_clear();
        let staged = destination.stage()?;
        mc::write_comparison(&staged.dir, &c).map_err(|e| CliError::failure(e.to_string()))?;
        staged.commit()?;
        let failed = c.mhe.summary.errors + c.ekf.summary.errors;
        (mc::format_comparison(&c), failed, 2 * c.mhe.summary.runs)
    } else {
        let r = mc::run(&scenario, seeds, jobs, progress).map_err(classify)?;
        bar.finish_and_clear();
        let staged = destination.stage()?;
        mc::write(&staged.dir, &r).map_err(|e| CliError::failure(e.to_string()))?;
        staged.commit()?;
        (mc::format_table(&r), r.summary.errors, r.summary.runs)
    };
    super::print(&format!("{table}wrote {}\n", out.display()))?;
    if failed > 0 {
        eprintln!(
            "error: {failed} of {runs} runs failed (the reasons are in the table above and in \
             the error column of runs.csv)"
        );
        return Ok(EXIT_FAILURE);
    }
    Ok(EXIT_OK)
}
