//! The `recede` command line: run MPC + MHE scenarios, plan one MPC, show the built-in
//! scenarios. See `recede --help`.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
