//! `recede montecarlo`: many closed-loop runs over consecutive seeds, in parallel, with a
//! statistics table, `runs.csv`, `summary.json` and a figure of the distributions; and
//! `recede montecarlo merge`, which joins the shards of a sweep. The runner is
//! [`recede::montecarlo`], the files [`recede_cli::montecarlo`]; this is the command line.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use recede::scenario::{EstimatorKind, DEFAULT_SCENARIO};

use super::error::{CliError, EXIT_FAILURE, EXIT_OK};
use super::run_folder::Destination;
use recede_cli::montecarlo::{self as mc, Folder, MonteCarloError};

/// Arguments of `recede montecarlo`.
#[derive(Debug, Args)]
#[command(after_long_help = MONTECARLO_AFTER_HELP, args_conflicts_with_subcommands = true)]
pub struct MontecarloArgs {
    /// `merge`: join shard folders.
    #[command(subcommand)]
    pub command: Option<MontecarloCommand>,
    /// Scenario to run: a built-in name or a TOML file.
    #[arg(short, long, value_name = "NAME|FILE", default_value = DEFAULT_SCENARIO)]
    pub scenario: String,
    /// Number of runs (seeds FIRST_SEED, FIRST_SEED + 1, ...).
    #[arg(short = 'n', long, value_name = "N", default_value_t = 100)]
    pub runs: u64,
    /// The first seed (FIRST_SEED + N must stay at most 18446744073709551615). With
    /// --runs, one shard of a larger sweep: see `recede montecarlo merge`.
    #[arg(
        long = "first-seed",
        visible_alias = "seed",
        value_name = "FIRST_SEED",
        default_value_t = 0
    )]
    pub first_seed: u64,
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
    /// Run every seed with each listed estimator and compare them seed by seed (alone:
    /// mhe,ekf).
    #[arg(
        long,
        value_name = "LIST",
        num_args = 0..=1,
        default_missing_value = "mhe,ekf",
        value_parser = parse_estimator_list,
        conflicts_with = "estimator"
    )]
    pub compare: Option<EstimatorList>,
    /// Leave the wall-clock columns out of runs.csv and summary.json, so that the files
    /// depend on the seeds only (byte-identical from run to run, and after a merge).
    #[arg(long)]
    pub no_timing: bool,
    /// Leave out the estimation limit (the posterior Cramer-Rao bound along each run's
    /// true trajectory, and each estimator's RMSE / bound per state).
    #[arg(long)]
    pub no_bound: bool,
}

/// The estimators of `--compare`, in the order given.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EstimatorList(pub Vec<EstimatorKind>);

fn parse_estimator_list(list: &str) -> Result<EstimatorList, String> {
    mc::parse_estimators(list).map(EstimatorList)
}

/// Subcommands of `recede montecarlo`.
#[derive(Debug, Subcommand)]
pub enum MontecarloCommand {
    /// Join the folders of shards (`--first-seed S --runs N` each) into one table and
    /// summary.json, as one run over all their seeds would have written them.
    Merge(MergeArgs),
}

/// Arguments of `recede montecarlo merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shard folders, in any order.
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// The merged folder.
    #[arg(short, long, value_name = "DIR")]
    pub out: PathBuf,
    /// Replace the output folder if it exists (as for `recede montecarlo`).
    #[arg(long)]
    pub force: bool,
    /// Leave the wall-clock columns out (they are left out anyway unless every shard has
    /// them).
    #[arg(long)]
    pub no_timing: bool,
}

const MONTECARLO_AFTER_HELP: &str = "\
A run that fails (the solver or the noise gives an error, or a bug panics) is a row of
runs.csv with its error text; the table lists the reasons with how many runs each stopped,
and every statistic covers only the runs that finished.

The estimation limit: each run also gets the posterior Cramer-Rao bound along its true
trajectory (the scenario's Gaussian noise, from the spread noise.start_std of a drawn start
or else from the known start; with the seed start-up from the truth known at the last known
step), and the table, runs.csv (bound_rmse_<state>), summary.json (rmse_over_bound) and the
figure show each estimator's RMSE / bound per state. The bound is on the mean squared error:
an estimator at it has a mean (RMSE / bound)^2 of 1, and a mean RMSE / bound a little below.
--no-bound leaves it out.

Sweeps larger than one machine: run shards with --first-seed S --runs N (e.g. one per
job of a batch scheduler), then `recede montecarlo merge DIR... --out DIR`. The merge
refuses shards of different scenarios, estimators or builds, and seeds that overlap or leave
a gap (exit 2).

Exit codes:
  0  every run finished, whether or not it reached the goal (the table says how many did)
  1  at least one run failed with an error or a panic; the table and the files are still
     written, and list the reasons
  2  bad input (scenario, option, an existing --out that is not replaceable, a job too big
     for the machine, shards that do not belong together), found before any run starts
The output folder follows the rules of `recede run --out`: it is written to a hidden folder
next to DIR and renamed at the end, an existing DIR needs --force, and --force replaces only
a folder recede wrote.";

/// Runs `recede montecarlo`; the exit code is 0 when every run finished, 1 when one failed.
pub fn execute(args: &MontecarloArgs) -> Result<u8, CliError> {
    if let Some(MontecarloCommand::Merge(merge)) = &args.command {
        return execute_merge(merge);
    }
    let mut scenario = super::source::load(&args.scenario)?.scenario;
    if let Some(kind) = args.estimator {
        scenario = mc::with_estimator(&scenario, kind);
    }
    if args.runs == 0 {
        return Err(CliError::bad_input("--runs: must be at least 1, got 0"));
    }
    let Some(seeds) = mc::checked_seeds(args.first_seed, args.runs) else {
        return Err(CliError::bad_input(format!(
            "--first-seed (--seed) {} with --runs {}: the seeds would go past the largest seed, {}; \
             with --runs {} the first seed can be at most {}",
            args.first_seed,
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
    let estimators = args.compare.as_ref().map_or(&[][..], |l| &l.0[..]);
    let total = args.runs * estimators.len().max(1) as u64;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-montecarlo", scenario.name)));
    let destination = Destination::check(&out, args.force)?;
    super::preflight::check(&scenario, total, workers, false)?;

    let bar = progress_bar(total);
    // `inc`, not `set_position`: completions arrive out of order from the workers.
    let progress = |_done: usize| bar.inc(1);
    let bound: &mc::BoundFn = &mc::cramer_rao_bound;
    let options = mc::Options {
        jobs,
        bound: (!args.no_bound).then_some(bound),
    };
    let timing = !args.no_timing;
    let result = if args.compare.is_some() {
        let c = mc::compare(&scenario, estimators, seeds, &options, progress).map_err(classify)?;
        bar.finish_and_clear();
        Folder::Comparison(c)
    } else {
        let r = mc::run_with(&scenario, seeds, &options, progress).map_err(classify)?;
        bar.finish_and_clear();
        Folder::Single(Box::new(r))
    };
    finish(&out, destination, &result, timing)
}

fn progress_bar(total: u64) -> ProgressBar {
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
    bar
}

fn classify(e: MonteCarloError) -> CliError {
    match e {
        MonteCarloError::Scenario(_)
        | MonteCarloError::NoRuns
        | MonteCarloError::TooManyRuns { .. }
        | MonteCarloError::Estimators(_)
        | MonteCarloError::Mismatch(_) => CliError::bad_input(e.to_string()),
        _ => CliError::failure(e.to_string()),
    }
}

/// Writes `result` into `out` (staged, then renamed), prints the table, and gives the exit
/// code: 1 when a run failed.
fn finish(
    out: &std::path::Path,
    destination: Destination,
    result: &Folder,
    timing: bool,
) -> Result<u8, CliError> {
    let staged = destination.stage()?;
    let written = match result {
        Folder::Single(r) => mc::write(&staged.dir, r, timing),
        Folder::Comparison(c) => mc::write_comparison(&staged.dir, c, timing),
    };
    written.map_err(|e| CliError::failure(e.to_string()))?;
    staged.commit()?;
    let (table, failed, runs) = match result {
        Folder::Single(r) => (mc::format_table(r), r.summary.errors, r.summary.runs),
        Folder::Comparison(c) => (
            mc::format_comparison(c),
            c.results.iter().map(|r| r.summary.errors).sum(),
            c.results.iter().map(|r| r.summary.runs).sum(),
        ),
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

/// Runs `recede montecarlo merge`: bad or mismatched shards are bad input (exit 2).
fn execute_merge(args: &MergeArgs) -> Result<u8, CliError> {
    let destination = Destination::check(&args.out, args.force)?;
    let (merged, timed) =
        mc::merge_folders(&args.dirs).map_err(|e| CliError::bad_input(e.to_string()))?;
    finish(&args.out, destination, &merged, timed && !args.no_timing)
}
