//! The MHE ([`crate::mhe::Mhe`]) as the closed loop's [`Estimator`].

use super::{unwrap_angles, Estimator, EstimatorStep, Outcome};
use crate::mhe::MovingHorizon;
use crate::model::{Measurement, PlanarPose, StepModel};
use std::collections::VecDeque;

/// A moving-horizon estimator in the closed loop.
///
/// Its first solve starts from a guess made of the window's measurements: where the sensors
/// place the robot ([`Measurement::position_hint`]) the planar position (at the model's
/// [`PlanarPose`]) comes from them, the other states from the estimates at those times.
/// Later solves are warm-started from the previous one; when a warm-started solve fails, it
/// is retried once from that guess (the window's measurements and estimates) before the
/// estimate falls back to the model prediction.
///
/// The window problem is invariant to a full turn of an angle state (the model is periodic
/// in it and angle residuals are wrapped), so a solve may land on any branch of an angle:
/// each new estimate's angle states are moved by the multiple of 2 pi that puts them
/// nearest the model's prediction from the previous estimate with the commanded control
/// ([`unwrap_angles`]), which keeps the estimate continuous, as the ground truth is, and
/// the controller's warm start consistent with it. The MHE's own solution (its warm start
/// and arrival mean) is left on the branch it was solved on.
#[derive(Debug, Clone)]
pub struct MheEstimator<F, H, const NX: usize, const NU: usize> {
    mhe: MovingHorizon<F, H, NX, NU>,
    /// The estimate at the time of each measurement in the window (for the first guess).
    estimates: VecDeque<[f64; NX]>,
    window: usize,
    pose: Option<PlanarPose>,
    /// Which states are angles (see the type's documentation).
    angles: [bool; NX],
    solved_once: bool,
}

impl<F, H, const NX: usize, const NU: usize> MheEstimator<F, H, NX, NU>
where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    /// The estimator over `mhe`, whose window holds `window` controls.
    pub fn new(mhe: MovingHorizon<F, H, NX, NU>, window: usize) -> Self {
        let pose = mhe.model().planar_pose();
        let angles = mhe.model().angle_states();
        Self {
            mhe,
            estimates: VecDeque::with_capacity(window + 2),
            window,
            pose,
            angles,
            solved_once: false,
        }
    }

    /// The underlying MHE.
    pub fn mhe(&self) -> &MovingHorizon<F, H, NX, NU> {
        &self.mhe
    }

    fn remember(&mut self, x: [f64; NX]) {
        self.estimates.push_back(x);
        while self.estimates.len() > self.window + 1 {
            self.estimates.pop_front();
        }
    }

    /// The first guess, one state per measurement of the problem's current window.
    ///
    /// The problem's window is the one of its last solve: before the first solve it is
    /// empty, so the guess is empty and the solver starts from its own initial point (as
    /// the seed always did); after a failed solve, the retry's, it is the current window.
    fn first_guess(&self) -> Vec<[f64; NX]> {
        let problem = self.mhe.problem();
        (0..problem.measurement_count())
            .map(|k| {
                let mut x = self.estimates[k.min(self.estimates.len() - 1)];
                if let Some(pose) = self.pose {
                    let hint = problem
                        .sensor()
                        .position_hint(problem.measurement(k), problem.mask(k));
                    if let Some([px, py]) = hint {
                        x[pose.x] = px;
                        x[pose.y] = py;
                    }
                }
                x
            })
            .collect()
    }
}

impl<F, H, const NX: usize, const NU: usize> Estimator<NX, NU> for MheEstimator<F, H, NX, NU>
where
    F: StepModel<NX, NU>,
    H: Measurement<NX>,
{
    fn name(&self) -> &'static str {
        "mhe"
    }

    fn start(&mut self, x0: [f64; NX], y0: &[f64]) {
        // The loop passes measurements of the sensor's size.
        let _ = self.mhe.push_first(y0);
        self.mhe.set_estimate(x0);
        self.estimates.clear();
        self.remember(x0);
    }

    fn observe_known(&mut self, u_cmd: [f64; NU], y: &[f64], x_true: [f64; NX]) {
        let _ = self.mhe.push(u_cmd, y);
        self.mhe.set_estimate(x_true);
        self.remember(x_true);
    }

    fn update(&mut self, u_cmd: [f64; NU], y: &[f64]) -> EstimatorStep<NX> {
        let _ = self.mhe.push(u_cmd, y);
        let previous = self.mhe.estimate();
        // The estimate at the newest measurement's time is not known yet: the previous one
        // stands in for it in the first guess.
        self.remember(previous);
        let guess = if self.solved_once {
            None
        } else {
            Some(self.first_guess())
        };
        let mut out = self.mhe.solve(guess.as_deref());
        let (mut iterations, mut time) = (out.info.iterations, out.info.solve_time);
        if out.fallback && guess.is_none() {
            // A warm start can stall where a cold one does not: the newest control starts at
            // the commanded one, which a saturated plan leaves a hair from the bound that the
            // estimate's control shares, and the barrier can reach its floor before that bound
            // settles. The solver no longer stalls so in the presets (the `dynamic` preset's
            // step 40, `tests/solver_warm_floor.rs`), but with the bounds widened by 5 std
            // (`examples/estimator_replay.rs`, `wide5`) 97 solves in 100 seeds still fall back
            // without this retry. One cold retry from the window's measurements and estimates
            // before falling back to the prediction.
            self.mhe.set_estimate(previous);
            let retry = self.first_guess();
            out = self.mhe.solve(Some(&retry));
            iterations += out.info.iterations;
            time += out.info.solve_time;
        }
        if !out.fallback {
            self.solved_once = true;
        }
        let prediction = self.mhe.model().step(&previous, &u_cmd);
        let estimate = unwrap_angles(out.estimate, &prediction, &self.angles);
        self.mhe.set_estimate(estimate);
        if let Some(last) = self.estimates.back_mut() {
            *last = estimate;
        }
        EstimatorStep {
            estimate,
            outcome: Outcome::Solved(out.info.status),
            iterations,
            time_s: time.as_secs_f64(),
            fallback: out.fallback,
        }
    }

    fn estimate(&self) -> [f64; NX] {
        self.mhe.estimate()
    }
}
