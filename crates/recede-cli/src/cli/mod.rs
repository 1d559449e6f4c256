//! The `recede` command line: argument parsing, dispatch, error reporting and exit codes.
//!
//! - [`run`]: `recede run`, a closed-loop run and its run folder ([`run_folder`],
//!   [`output`], [`table`]);
//! - [`plan`]: `recede plan`, one MPC solve;
//! - [`scenario_cmd`]: `recede scenario list | show | check`;
//! - [`montecarlo`]: `recede montecarlo`, many seeds in parallel.
//!
//! Exit codes: 0 success, 2 bad input, 1 failure, 130 interrupted (SIGINT, SIGTERM,
//! SIGHUP: the unfinished output folder is removed first). Errors are printed as
//! `error: <message>` on stderr, made readable by [`error::tidy`]; a panic is caught and
//! reported the same way (exit 1). A closed stdout (`recede montecarlo | head`) is not an
//! error: the command finishes its work and exits quietly.

pub mod error;
pub mod montecarlo;
pub mod output;
pub mod plan;
pub mod preflight;
pub mod run;
pub mod run_folder;
pub mod scenario_cmd;
pub mod source;
pub mod table;

use std::io::Write;
use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};

use error::{CliError, EXIT_FAILURE, EXIT_OK};

const ABOUT: &str = "Receding-horizon MPC + MHE for a unicycle robot with a range-bearing sensor";

const LONG_ABOUT: &str = "\
Receding-horizon control and estimation for a unicycle robot: a nonlinear MPC controller and
a nonlinear MHE estimator in one closed loop with a simulated robot whose actuators and
range-bearing sensor are noisy.

`recede run` with no arguments runs the seed scenario (stabilization at [3.5, 3.5, 0] under
noise, seed 0), prints a summary and writes runs/seed-seed0/ with the per-step CSV, a summary
JSON, the noise, the scenario, figures, an animation and index.html.";

const AFTER_HELP: &str = "\
Exit codes: 0 success, 2 bad input (scenario, option, file), 1 failure (for montecarlo: a run
failed), 130 interrupted (the unfinished output is removed).
Run `recede <COMMAND> --help` for a command's options and examples.";

/// The `recede` command line.
#[derive(Debug, Parser)]
#[command(
    name = "recede",
    version,
    about = ABOUT,
    long_about = LONG_ABOUT,
    after_help = AFTER_HELP,
    propagate_version = true
)]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scenario in closed loop (MPC + MHE + noisy robot) and write a run folder.
    Run(run::RunArgs),
    /// Solve one MPC from a given state and print the plan.
    Plan(plan::PlanArgs),
    /// List, show or check scenarios.
    #[command(subcommand)]
    Scenario(scenario_cmd::ScenarioCommand),
    /// Many runs over seeds in parallel, with statistics (and MHE vs EKF with --compare).
    Montecarlo(montecarlo::MontecarloArgs),
}

/// Parses the arguments, runs the command and turns the outcome into an exit code.
pub fn main() -> ExitCode {
    std::panic::set_hook(Box::new(|info| {
        let text = info.to_string();
        if text.contains("Broken pipe") {
            // A print to a closed pipe: the reader has seen what it wanted.
            recede_cli::atomic::remove_unfinished();
            std::process::exit(i32::from(EXIT_OK));
        }
        let _ = writeln!(
            std::io::stderr(),
            "error: internal error (a bug in recede, please report it): {text}"
        );
    }));
    // On an interruption, remove the unfinished output before exiting (exit 130, as a
    // shell reports SIGINT). Without a handler (it cannot be set twice) the default
    // behaviour stays, and the next output to the same folder removes what is left.
    let _ = ctrlc::set_handler(|| {
        let removed = recede_cli::atomic::remove_unfinished();
        let note = if removed > 0 {
            "; the unfinished output was removed"
        } else {
            ""
        };
        let _ = writeln!(std::io::stderr(), "\nerror: interrupted{note}");
        std::process::exit(EXIT_INTERRUPTED);
    });
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // Usage errors exit with 2, --help and --version with 0; clap prints them.
        Err(e) => e.exit(),
    };
    let Some(command) = cli.command else {
        let help = Cli::command().render_long_help().to_string();
        return match print(&help) {
            Ok(()) => ExitCode::from(EXIT_OK),
            Err(e) => report(&e),
        };
    };
    match std::panic::catch_unwind(|| dispatch(&command)) {
        Ok(Ok(code)) => ExitCode::from(code),
        Ok(Err(e)) => report(&e),
        // The hook has printed the message.
        Err(_) => ExitCode::from(EXIT_FAILURE),
    }
}

fn dispatch(command: &Command) -> Result<u8, CliError> {
    match command {
        Command::Run(args) => run::execute(args).map(|()| EXIT_OK),
        Command::Plan(args) => {
            let converged = plan::execute(args)?;
            if converged {
                Ok(EXIT_OK)
            } else {
                eprintln!("error: the MPC did not converge (see the status above)");
                Ok(EXIT_FAILURE)
            }
        }
        Command::Scenario(c) => scenario_cmd::execute(c).map(|()| EXIT_OK),
        Command::Montecarlo(args) => montecarlo::execute(args),
    }
}

/// The exit code after an interruption (128 + SIGINT, as a shell reports it).
pub const EXIT_INTERRUPTED: i32 = 130;

fn report(e: &CliError) -> ExitCode {
    let _ = writeln!(std::io::stderr(), "error: {}", error::tidy(&e.message));
    ExitCode::from(e.exit_code())
}

/// Writes `text` to stdout. A closed pipe (`recede scenario show seed | head`) is not an
/// error; any other write error is a failure.
pub fn print(text: &str) -> Result<(), CliError> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(CliError::failure(format!("cannot write to stdout: {e}"))),
    }
}
