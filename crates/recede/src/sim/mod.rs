//! Simulation: the noisy plant and sensor, seeded noise, and the closed loop.

pub mod closed_loop;
pub mod ekf_estimator;
pub mod estimator;
pub mod noise;
pub mod record;

pub use closed_loop::{run, LoopSettings, RunOutput, SimError};
