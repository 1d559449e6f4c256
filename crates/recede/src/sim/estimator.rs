//! The estimator interface of the closed loop, and its MHE implementation.

use crate::mhe::Mhe;
use crate::model::{wrap_angle, Discretized, RangeBearing, Unicycle};
use crate::ocp::EstimationOcp;
use crate::scenario::{Scenario, Startup};
use crate::solver::{SettingsError, SolveStatus, SolverSettings};

/// One estimator update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorStep {
    /// The estimate of the current state.
    pub estimate: [f64; 3],
    /// The solver status (an EKF update reports `Converged`).
    pub status: SolveStatus,
    /// Solver iterations (0 for a closed-form update).
    pub iterations: usize,
    /// Wall-clock time of the update, s.
    pub time_s: f64,
    /// Whether the estimate is the model prediction because the update failed.
    pub fallback: bool,
}

/// What the closed loop needs from a state estimator for the unicycle and the
/// range-bearing sensor.
pub trait StateEstimator {
    /// Starts from the known initial state `x0` and its measurement `y0`.
    fn start(&mut self, x0: [f64; 3], y0: [f64; 2]);

    /// Records a step while the ground truth is known (the seed's start-up): the
    /// commanded control, the noise-free measurement after it, and the true state.
    fn observe_known(&mut self, u_cmd: [f64; 2], y: [f64; 2], x_true: [f64; 3]);

    /// Estimates the state after the commanded control `u_cmd` and the new measurement `y`.
    fn update(&mut self, u_cmd: [f64; 2], y: [f64; 2]) -> EstimatorStep;
}

/// The seed's MHE as a [`StateEstimator`].
#[derive(Debug, Clone)]
pub struct MheEstimator {
    mhe: Mhe<Unicycle, RangeBearing, 3, 2>,
    /// The estimate at the time of each measurement in the window (for the first guess).
    estimates: std::collections::VecDeque<[f64; 3]>,
    window: usize,
    solved_once: bool,
}

impl MheEstimator {
    /// The MHE of `scenario` (window, weights, bounds, start-up mode).
    pub fn new(scenario: &Scenario, settings: SolverSettings) -> Result<Self, SettingsError> {
        let model = Discretized::new(Unicycle, scenario.dt, scenario.integrator);
        let mut ocp = EstimationOcp::new(
            model,
            RangeBearing::default(),
            &scenario.measurement_weight(),
            scenario.control_noise_weight(),
        )
        .expect("two weights for the two outputs");
        ocp.state_bounds = scenario.estimator.state_bounds();
        ocp.control_bounds = scenario.estimator.control_bounds();
        let window = scenario.estimator.horizon;
        let mut mhe = Mhe::new(ocp, window, scenario.start, settings)?;
        if scenario.estimator.startup == Startup::Growing {
            mhe.set_prior(scenario.start, scenario.prior_weight());
        }
        Ok(Self {
            mhe,
            estimates: std::collections::VecDeque::with_capacity(window + 2),
            window,
            solved_once: false,
        })
    }

    /// The underlying MHE.
    pub fn mhe(&self) -> &Mhe<Unicycle, RangeBearing, 3, 2> {
        &self.mhe
    }

    fn remember(&mut self, x: [f64; 3]) {
        self.estimates.push_back(x);
        while self.estimates.len() > self.window + 1 {
            self.estimates.pop_front();
        }
    }

    /// The first guess: positions inverted from the measurements (where the bearing is
    /// informative), headings from the estimates at those times.
    fn first_guess(&self) -> Vec<[f64; 3]> {
        let problem = self.mhe.problem();
        let n = problem.measurement_count();
        (0..n)
            .map(|k| {
                let known = self.estimates[k.min(self.estimates.len() - 1)];
                let y = problem.measurement(k);
                if problem.mask(k)[1] {
                    [y[0] * y[1].cos(), y[0] * y[1].sin(), known[2]]
                } else {
                    known
                }
            })
            .collect()
    }
}

impl StateEstimator for MheEstimator {
    fn start(&mut self, x0: [f64; 3], y0: [f64; 2]) {
        let _ = self.mhe.push_first(&y0);
        self.mhe.set_estimate(x0);
        self.estimates.clear();
        self.remember(x0);
    }

    fn observe_known(&mut self, u_cmd: [f64; 2], y: [f64; 2], x_true: [f64; 3]) {
        let _ = self.mhe.push(u_cmd, &y);
        self.mhe.set_estimate(x_true);
        self.remember(x_true);
    }

    fn update(&mut self, u_cmd: [f64; 2], y: [f64; 2]) -> EstimatorStep {
        let _ = self.mhe.push(u_cmd, &y);
        let previous = self.mhe.estimate();
        // The estimate at the newest measurement's time is not known yet: the previous one
        // stands in for it in the first guess.
        self.remember(previous);
        let guess = if self.solved_once {
            None
        } else {
            Some(self.first_guess())
        };
        let out = self.mhe.solve(guess.as_deref());
        if !out.fallback {
            self.solved_once = true;
        }
        if let Some(last) = self.estimates.back_mut() {
            *last = out.estimate;
        }
        EstimatorStep {
            estimate: out.estimate,
            status: out.info.status,
            iterations: out.info.iterations,
            time_s: out.info.solve_time.as_secs_f64(),
            fallback: out.fallback,
        }
    }
}

/// The range-bearing measurement of `x` (noise-free), as the simulated sensor produces it:
/// the exact range (the model's smoothing near zero range is a solver guard, not physics).
pub fn measure(x: &[f64; 3]) -> [f64; 2] {
    [x[0].hypot(x[1]), x[1].atan2(x[0])]
}

/// The planar distance and wrapped heading difference between two states, as one norm.
pub fn state_distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let dth = wrap_angle(a[2] - b[2]);
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + dth * dth).sqrt()
}
