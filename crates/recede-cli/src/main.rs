//! The `recede` command line: run MPC + MHE scenarios, plan one MPC, show the built-in
//! scenarios. See `recede --help`.

fn main() -> std::process::ExitCode {
    recede_cli::cli::main()
}
