//! Simulation: the generic closed loop ([`ClosedLoop`]) of a plant, its sensors, an MPC and
//! an [`Estimator`](crate::estimator::Estimator), and the records it leaves ([`record`]).
//!
//! This module knows no scenario: `scenario::build` assembles a [`ClosedLoop`] from a file
//! and hands it out as a [`Simulation`], whose records are sized at run time.

pub mod closed_loop;
pub mod record;

pub use closed_loop::{ClosedLoop, LoopConfig, Reference};
pub use record::{state_distance, RecordNames, RunOutput, RunRecord, RunSummary, StepRecord};

use crate::noise::{NoiseChannels, NoiseError, NoiseSource};
use crate::solver::{SettingsError, SolverSettings};

/// Why a run could not be carried out (bad input found while building or running).
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The noise source failed (e.g. a replay file shorter than the run).
    #[error("noise: {0}")]
    Noise(#[from] NoiseError),
    /// Invalid solver settings.
    #[error("{0}")]
    Settings(#[from] SettingsError),
    /// The estimator could not be constructed from the given settings.
    #[error("estimator: {0}")]
    Estimator(String),
}

/// Solver settings for the two problems of the loop.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LoopSettings {
    /// The MPC's solver.
    pub mpc: SolverSettings,
    /// The MHE's solver.
    pub estimator: SolverSettings,
}

/// A closed loop ready to run, whatever its model and sensors: the dynamic layer above the
/// const-generic [`ClosedLoop`].
pub trait Simulation: Send {
    /// The names of the record's vectors.
    fn names(&self) -> RecordNames;

    /// The names of the noise channels (the noise CSV columns after `step`).
    fn noise_channels(&self) -> NoiseChannels;

    /// Runs the loop with `noise` until the estimate is within the goal tolerance or the
    /// step limit.
    fn run(self: Box<Self>, noise: &mut NoiseSource) -> Result<RunRecord, SimError>;
}
