//! The `recede` command line's library: what the binary is made of, testable on its own.
//!
//! - [`report`]: figures (PNG and SVG), the animation (GIF) and the self-contained HTML
//!   page of one closed-loop run.
//! - [`montecarlo`]: many runs over seeds in parallel, their statistics and figure, and
//!   the MHE-against-EKF comparison.
//! - [`atomic`]: how every output file and folder is written (temporary names, staging
//!   folders, manifests, clean-up on interruption).

#![warn(missing_docs)]

pub mod atomic;
pub mod montecarlo;
pub mod report;
