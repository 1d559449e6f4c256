//! The real-time iteration (like acados' SQP-RTI, on the interior-point Newton step): one
//! Newton step per control step, split so that almost all of its work happens before the
//! new state is measured.
//!
//! 1. [`Solver::prepare_realtime`], before the measurement: at the shifted iterate, with the
//!    problem's fixed first state as the predicted state, the derivatives, the residuals,
//!    the barrier condensing and the Riccati factorisation, with the barrier parameter
//!    fixed at [`SolverSettings::realtime_mu`].
//! 2. [`Solver::feedback`], when the state `x0` is measured: the first control
//!    `u0 + du0`, `du0 = K0 (x0 - x0_pred) + k0`, from the first stage's gain and
//!    feedforward, cut by the fraction-to-the-boundary rule on `u0`'s bounds. A
//!    matrix-vector product: it can be sent at once.
//! 3. [`Solver::finish_realtime`], after the control is sent: the forward rollout from
//!    `x0 - x0_pred`, the multiplier steps, the fraction-to-the-boundary step of all
//!    primal and dual variables (no line search: the real-time iteration takes the full
//!    step), and the iterate updated with the measured `x0` and the sent control.
//!
//! The finish is a call of its own, not part of the feedback, so that the control leaves
//! before the rest of the step is computed (under a microsecond on the pendulum swing-up,
//! but a rollout over the whole horizon all the same). A closed loop then runs: finish,
//! [`crate::solver::Iterate::shift`], set the problem's first state to the prediction for
//! the next sample (the shifted plan's first state, or the model's prediction from the sent
//! control), prepare, wait for the measurement, feedback, send. Between the preparation and
//! the finish the iterate must be left alone; a solve or a cold start forgets the
//! preparation. Nothing here allocates.

use super::*;
use crate::solver::riccati::forward_from;

/// What the preparation leaves for the feedback and the finish.
#[derive(Debug, Clone, Copy)]
pub(super) struct Prepared<const NX: usize, const NU: usize> {
    /// The horizon.
    n: usize,
    /// The fixed barrier parameter and the fraction to the boundary it implies.
    mu: f64,
    tau: f64,
    /// The first state the step was linearised for.
    x0_pred: SVector<f64, NX>,
    /// The measured state and the sent control of the last feedback (`None` before a
    /// feedback, or after one that failed).
    measured: Option<(SVector<f64, NX>, SVector<f64, NU>)>,
    /// The scaled KKT error at the prepared point and the regularisation used.
    error: f64,
    regularization: f64,
}

/// The outcome of one finished real-time iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealTimeStep {
    /// The scaled KKT error (IPOPT's, for barrier parameter 0, as a solve's convergence
    /// test) of the iterate the step was prepared at, with the predicted first state: how
    /// far from optimal the plan behind the sent control was.
    pub error: f64,
    /// The primal step taken (1 unless a variable would otherwise come too close to a
    /// bound).
    pub alpha_primal: f64,
    /// The step of the bound and path multipliers.
    pub alpha_dual: f64,
    /// The Hessian regularisation of the factorisation (0 when the Hessian was convex).
    pub regularization: f64,
}

impl<const NX: usize, const NU: usize> Solver<NX, NU> {
    /// The preparation phase of the real-time iteration: factorises the Newton step at the
    /// current iterate for the problem's fixed first state (the prediction of the state to
    /// come), so that [`Solver::feedback`] gives the first control for any measured state
    /// in a matrix-vector product.
    ///
    /// Call it on the shifted previous iterate (a warm start: from a converged solve or a
    /// finished real-time iteration). The barrier parameter stays at
    /// [`SolverSettings::realtime_mu`]; the Hessian is the settings' one.
    ///
    /// Errors: [`SolveStatus::InvalidProblem`] when the problem does not fit the solver or
    /// has no fixed first state, [`SolveStatus::NonFinite`] for non-finite data, values or
    /// derivatives, [`SolveStatus::Stalled`] when no regularisation makes the Hessian
    /// convex. The iterate's primal plan is then unchanged but for the push inside the
    /// bounds: its first control ([`crate::solver::Iterate::control`]`(0)`, the shifted
    /// previous plan's) is the fallback to send.
    pub fn prepare_realtime<P: Ocp<NX, NU>>(&mut self, problem: &P) -> Result<(), SolveStatus> {
        self.realtime = None;
        let begin = self.prepare(problem)?;
        if begin.free {
            return Err(SolveStatus::InvalidProblem);
        }
        let n = begin.n;
        let mu = self.settings.realtime_mu;
        if !self.evaluate(problem, n, self.settings.hessian, Point::Current) {
            return Err(SolveStatus::NonFinite);
        }
        let error = self.residuals(n, false).error();
        if !error.is_finite() {
            return Err(SolveStatus::NonFinite);
        }
        let fallback = self.settings.cost_hessian_fallback && !begin.warm;
        let mut count = 0;
        let regularization = self
            .condense_factorize(n, mu, false, fallback, &mut count)
            .ok_or(SolveStatus::Stalled)?;
        let first = &self.stages[0];
        if !first
            .gain
            .iter()
            .chain(first.kf.iter())
            .all(|v| v.is_finite())
        {
            return Err(SolveStatus::NonFinite);
        }
        self.realtime = Some(Prepared {
            n,
            mu,
            tau: 0.99_f64.max(1.0 - mu),
            x0_pred: self.iterate.x[0],
            measured: None,
            error,
            regularization,
        });
        Ok(())
    }

    /// The feedback phase: the first control for the measured state `x0`, from the
    /// factorisation of [`Solver::prepare_realtime`]: `u0 + alpha du0` with
    /// `du0 = K0 (x0 - x0_pred) + k0` and `alpha <= 1` the fraction-to-the-boundary limit of
    /// `u0`'s bounds, so the control stays strictly inside them. It changes nothing but the
    /// measured state remembered for [`Solver::finish_realtime`]: called again, the last
    /// call counts.
    ///
    /// Errors: [`SolveStatus::InvalidProblem`] without a preparation since the last solve
    /// or finish, [`SolveStatus::NonFinite`] for a non-finite `x0` or control. Either way
    /// the fallback is the shifted previous plan's first control,
    /// [`crate::solver::Iterate::control`]`(0)`.
    pub fn feedback(&mut self, x0: [f64; NX]) -> Result<[f64; NU], SolveStatus> {
        let Some(prepared) = self.realtime.as_mut() else {
            return Err(SolveStatus::InvalidProblem);
        };
        prepared.measured = None;
        let (x0_pred, tau) = (prepared.x0_pred, prepared.tau);
        let x0 = SVector::from(x0);
        let st = &self.stages[0];
        let step = st.gain * (x0 - x0_pred) + st.kf;
        let control = self.clip_first_control(self.iterate.u[0] + step, tau);
        if !control.iter().all(|v| v.is_finite()) {
            return Err(SolveStatus::NonFinite);
        }
        if let Some(prepared) = self.realtime.as_mut() {
            prepared.measured = Some((x0, control));
        }
        Ok(control.into())
    }

    /// The rest of the real-time iteration, after the control of [`Solver::feedback`] is
    /// sent: the Newton step rolled out from the measured first state, the multiplier
    /// steps, the fraction-to-the-boundary step of every variable (no line search), and the
    /// iterate moved, with the measured state as its first state and the sent control as
    /// its first control. Then shift the iterate and prepare the next step.
    ///
    /// Errors: [`SolveStatus::InvalidProblem`] without a successful feedback since the
    /// preparation, [`SolveStatus::NonFinite`] when the step is not finite; the iterate is
    /// then left as it was prepared (its plan the shifted previous one).
    pub fn finish_realtime(&mut self) -> Result<RealTimeStep, SolveStatus> {
        let Some(prepared) = self.realtime.take() else {
            return Err(SolveStatus::InvalidProblem);
        };
        let Some((x0, u0)) = prepared.measured else {
            return Err(SolveStatus::InvalidProblem);
        };
        let n = prepared.n;
        forward_from(&mut self.stages, n, x0 - prepared.x0_pred);
        let dirs = self.directions(n, prepared.mu, prepared.tau);
        if !(dirs.alpha_primal.is_finite() && dirs.alpha_dual.is_finite() && self.step_finite(n)) {
            return Err(SolveStatus::NonFinite);
        }
        self.accept(n, dirs.alpha_primal, dirs.alpha_dual, prepared.mu);
        // Whatever step the whole plan takes, its first state is the measured one and its
        // first control the one sent.
        self.iterate.x[0] = x0;
        self.iterate.u[0] = u0;
        self.iterate.has_duals = true;
        Ok(RealTimeStep {
            error: prepared.error,
            alpha_primal: dirs.alpha_primal,
            alpha_dual: dirs.alpha_dual,
            regularization: prepared.regularization,
        })
    }

    /// The first control moved towards `control`, the step cut by the fraction to the
    /// boundary of its bounds.
    fn clip_first_control(&self, control: SVector<f64, NU>, tau: f64) -> SVector<f64, NU> {
        let st = &self.stages[0];
        let u = self.iterate.u[0];
        let du = control - u;
        let mut alpha = 1.0_f64;
        for i in 0..NU {
            let (lo, hi) = (st.lo_u[i], st.hi_u[i]);
            if lo.is_finite() && du[i] < 0.0 {
                alpha = alpha.min(-tau * (u[i] - lo) / du[i]);
            }
            if hi.is_finite() && du[i] > 0.0 {
                alpha = alpha.min(tau * (hi - u[i]) / du[i]);
            }
        }
        u + du * alpha
    }

    /// Whether every primal and dual step in the workspace is finite (the direction pass's
    /// limits and norms pass NaN over in their comparisons).
    fn step_finite(&self, n: usize) -> bool {
        let finite = |v: &f64| v.is_finite();
        let stages = self.stages[..=n].iter().all(|st| {
            st.dx.iter().all(finite)
                && st.du.iter().all(finite)
                && st.lam_new.iter().all(finite)
                && st.dzl_x.iter().chain(st.dzu_x.iter()).all(finite)
                && st.dzl_u.iter().chain(st.dzu_u.iter()).all(finite)
        });
        let m = (n + 1) * self.num_path;
        let path = &self.path;
        stages
            && path.ds[..m]
                .iter()
                .chain(&path.dz[..m])
                .chain(&path.de[..m])
                .all(finite)
    }
}
