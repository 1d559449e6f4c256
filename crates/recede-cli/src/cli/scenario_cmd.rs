//! `recede scenario list | show NAME | check FILE`.

use std::fmt::Write as _;

use clap::Subcommand;
use recede::scenario::{self, Scenario};

use super::error::CliError;
use super::source;

/// The `scenario` subcommands.
#[derive(Debug, Subcommand)]
pub enum ScenarioCommand {
    /// List the built-in scenarios with a one-line description.
    List,
    /// Print a built-in scenario as commented TOML, to save, edit and give to
    /// `recede run --scenario FILE`.
    #[command(
        after_long_help = "Example:\n  recede scenario show seed > mine.toml\n  \
                                 recede run --scenario mine.toml"
    )]
    Show {
        /// A built-in scenario name (`recede scenario list`).
        #[arg(value_name = "NAME")]
        name: String,
    },
    /// Check a scenario (a file or a built-in name) without running it: exit code 0 when
    /// it is valid, 2 with the offending field and the reason when not.
    Check {
        /// The scenario: a TOML file or a built-in name.
        #[arg(value_name = "FILE|NAME")]
        scenario: String,
    },
}

/// Runs a `scenario` subcommand.
pub fn execute(command: &ScenarioCommand) -> Result<(), CliError> {
    match command {
        ScenarioCommand::List => {
            let names = scenario::builtin_names();
            let width = names.iter().map(|n| n.len()).max().unwrap_or(0);
            let mut out = String::new();
            for &name in names {
                let s = Scenario::builtin(name)?;
                let default = if name == scenario::DEFAULT_SCENARIO {
                    " (default)"
                } else {
                    ""
                };
                let _ = writeln!(out, "{name:<width$}  {}{default}", s.description);
            }
            super::print(&out)
        }
        ScenarioCommand::Show { name } => {
            let text = scenario::builtin_toml(name)?;
            super::print(text)
        }
        ScenarioCommand::Check { scenario } => {
            let loaded = source::load(scenario)?;
            let s = &loaded.scenario;
            // The same checks as `recede run`: validation (in `load`), then building the
            // loop, which `run` does before anything runs.
            recede::scenario::build(s, &recede::sim::LoopSettings::default())
                .map_err(super::run::build_error)?;
            super::print(&format!(
                "{}: valid scenario {:?} ({} steps at most, MPC N = {}, MHE N = {})\n",
                loaded.origin,
                s.name,
                s.steps_limit(),
                s.mpc.horizon,
                s.estimator.horizon
            ))
        }
    }
}
