//! The `recede` command line's library: what the binary is made of, testable on its own.
//!
//! - [`report`]: figures (PNG and SVG), the animation (GIF) and the self-contained HTML
//!   page of one closed-loop run.
//! - [`montecarlo`]: many runs over seeds in parallel, their statistics and figure, and
//!   the MHE-against-EKF comparison.

#![warn(missing_docs)]

pub mod montecarlo;
pub mod report;
