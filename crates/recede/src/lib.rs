//! # recede
//!
//! Receding-horizon control and estimation for mobile robots: a nonlinear MPC controller and
//! a nonlinear MHE estimator, each a multiple-shooting optimal-control problem, solved by a
//! structure-exploiting primal-dual interior-point method whose Newton step is a Riccati
//! recursion over the stages (cost linear in the horizon).
//!
//! The layers depend one way: [`model`] (dynamics, sensors) <- [`ocp`] (problems) <-
//! [`solver`] <- [`mpc`] / [`mhe`] / [`ekf`] <- [`estimator`] (one interface for the MHE
//! and the EKF) <- [`sim`] (the generic closed loop and its records; [`noise`] feeds it) <-
//! [`scenario`] (files, validation, presets, and building the loop).

#![warn(missing_docs)]
// Index loops over small fixed dimensions mirror the mathematics (and the matrices they
// index in parallel); iterator chains would hide it.
#![allow(clippy::needless_range_loop)]

pub mod ekf;
pub mod estimation_limit;
pub mod estimator;
pub mod mhe;
pub mod model;
pub mod montecarlo;
pub mod mpc;
pub mod noise;
pub mod ocp;
pub mod scenario;
pub mod sim;
pub mod solver;

/// The worked examples of `docs/extending.md`, compiled and run as doc-tests.
#[cfg(doctest)]
#[doc = include_str!("../../../docs/extending.md")]
pub struct ExtendingGuide;
