//! Simulation: the noisy plant and sensor, seeded noise, and the closed loop.

pub mod noise;
pub mod record;
