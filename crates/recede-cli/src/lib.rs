//! The `recede` command line's library: what the binary is made of, testable on its own.
//!
//! - [`report`]: figures (PNG and SVG), the animation (GIF) and the self-contained HTML
//!   page of one closed-loop run.
//! - [`montecarlo`]: many runs over seeds in parallel, their statistics and figure, and
//!   the MHE-against-EKF comparison.
//! - [`atomic`]: how every output file and folder is written (temporary names, staging
//!   folders, manifests, clean-up on interruption).
//!
//! The commands themselves (`cli`: argument parsing, loading inputs with their caps,
//! messages, run folders) are in the library too, hidden from its documentation, so that
//! the Python package writes the same run folders and prints the same messages as the
//! binary; the binary's reference is `recede --help`.

#![warn(missing_docs)]

// The command modules name this crate by its extern name, as the binary did.
extern crate self as recede_cli;

pub mod atomic;
#[doc(hidden)]
pub mod cli;
pub mod montecarlo;
pub mod report;
