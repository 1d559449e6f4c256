//! `recede montecarlo`: many closed-loop runs over consecutive seeds, in parallel, with a
//! statistics table, `runs.csv`, `summary.json` and a figure of the distributions. The
//! logic lives in [`recede_cli::montecarlo`]; this is its command line.

use std::io::IsTerminal;
use std::path::PathBuf;

use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use recede::scenario::{EstimatorKind, DEFAULT_SCENARIO};

use super::error::CliError;
use recede_cli::montecarlo::{self as mc, MonteCarloError};

/// Arguments of `recede montecarlo`.
#[derive(Debug, Args)]
pub struct MontecarloArgs {
    /// Scenario to run: a built-in name or a TOML file.
    #[arg(short, long, value_name = "NAME|FILE", default_value = DEFAULT_SCENARIO)]
    pub scenario: String,
    /// Number of runs (seeds FIRST_SEED, FIRST_SEED + 1, ...).
    #[arg(short = 'n', long, value_name = "N", default_value_t = 100)]
    pub runs: u64,
    /// The first seed.
    #[arg(long, value_name = "FIRST_SEED", default_value_t = 0)]
    pub seed: u64,
    /// Worker threads [default: all cores]. The results do not depend on it.
    #[arg(short, long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Folder for runs.csv, summary.json and the figure [default: runs/<scenario>-montecarlo].
    #[arg(short, long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Run the scenario with this estimator instead of its own.
    #[arg(long, value_name = "mhe|ekf", value_parser = mc::parse_estimator)]
    pub estimator: Option<EstimatorKind>,
    /// Run every seed with both the MHE and the EKF and compare them seed by seed.
    #[arg(long, conflicts_with = "estimator")]
    pub compare: bool,
}

/// Runs `recede montecarlo`.
pub fn execute(args: &MontecarloArgs) -> Result<(), CliError> {
    let mut scenario = super::source::load(&args.scenario)?.scenario;
    if let Some(kind) = args.estimator {
        scenario = mc::with_estimator(&scenario, kind);
    }
    if args.runs == 0 {
        return Err(CliError::bad_input("--runs: must be at least 1"));
    }
    let seeds = mc::seeds(args.seed, args.runs);
    let total = (seeds.end - seeds.start) * if args.compare { 2 } else { 1 };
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
    let jobs = args.jobs.unwrap_or(0);
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-montecarlo", scenario.name)));
    let classify = |e: MonteCarloError| match e {
        MonteCarloError::Scenario(_)
        | MonteCarloError::NoRuns
        | MonteCarloError::TooManyRuns { .. } => CliError::bad_input(e.to_string()),
        _ => CliError::failure(e.to_string()),
    };
    if args.compare {
        let c = mc::compare(&scenario, seeds, jobs, progress).map_err(classify)?;
        bar.finish_and_clear();
        print!("{}", mc::format_comparison(&c));
        mc::write_comparison(&out, &c).map_err(|e| CliError::write(&out, e))?;
    } else {
        let r = mc::run(&scenario, seeds, jobs, progress).map_err(classify)?;
        bar.finish_and_clear();
        print!("{}", mc::format_table(&r));
        mc::write(&out, &r).map_err(|e| CliError::write(&out, e))?;
    }
    println!("wrote {}", out.display());
    Ok(())
}
