//! # recede
//!
//! Receding-horizon control and estimation for mobile robots: a nonlinear MPC controller and
//! a nonlinear MHE estimator, each a multiple-shooting optimal-control problem, solved by a
//! structure-exploiting primal-dual interior-point method whose Newton step is a Riccati
//! recursion over the stages (cost linear in the horizon).
//!
//! Data flows one way: a [`scenario`] builds problems ([`ocp`]) over a [`model`]; the
//! [`mpc`] controller and the [`mhe`] estimator solve them with the [`solver`]; the
//! simulation loop ([`sim`]) calls both and emits records for reports.

#![warn(missing_docs)]
// Index loops over small fixed dimensions mirror the mathematics (and the matrices they
// index in parallel); iterator chains would hide it.
#![allow(clippy::needless_range_loop)]

pub mod ekf;
pub mod estimation_limit;
pub mod mhe;
pub mod model;
pub mod mpc;
pub mod ocp;
pub mod scenario;
pub mod sim;
pub mod solver;
