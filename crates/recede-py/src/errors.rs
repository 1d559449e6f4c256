//! Python exceptions carrying the command line's messages.

use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::PyErr;
use recede_cli::cli::error::{tidy, CliError, EXIT_BAD_INPUT};

create_exception!(
    recede,
    ScenarioError,
    PyValueError,
    "Bad input: a scenario, noise file, state or output folder that recede refuses (the \
     command line's exit code 2). The message names the field and the value."
);
create_exception!(
    recede,
    RunError,
    PyRuntimeError,
    "A failure while running or writing (the command line's exit code 1)."
);

/// The Python exception of a command-line error, with the message `recede` prints.
pub fn from_cli(e: CliError) -> PyErr {
    let message = tidy(&e.message);
    if e.exit_code() == EXIT_BAD_INPUT {
        ScenarioError::new_err(message)
    } else {
        RunError::new_err(message)
    }
}

/// A bad-input exception with `message`.
pub fn bad_input(message: impl Into<String>) -> PyErr {
    from_cli(CliError::bad_input(message))
}
