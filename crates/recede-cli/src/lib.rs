//! The `recede` command line's library: what the binary is made of, testable on its own.
//!
//! - [`report`]: figures (PNG and SVG), the animation (GIF) and the self-contained HTML
//!   page of one closed-loop run.

pub mod montecarlo;
pub mod report;
