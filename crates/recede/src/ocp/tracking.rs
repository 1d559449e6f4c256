use super::{
    weighted_sq, Bounds, CircleObstacle, CostDerivatives, Ocp, ProblemDataError, StageHessian,
};
use crate::model::{wrap_angle, Scalar, StepModel};
use nalgebra::SMatrix;

/// The MPC problem: track a reference (a goal is a constant one) from a fixed first state.
///
/// `min sum_{k<N} |x_k - xr_k|_Q^2 + |u_k - ur_k|_R^2 + |x_N - xr_N|_{Qf}^2` subject to the
/// discrete model `x_{k+1} = F(x_k, u_k)` (any [`StepModel`]: continuous dynamics as
/// [`Discretized`](crate::model::Discretized), or a map that is discrete by nature),
/// `x_0 = xhat`, box bounds and optional round obstacles. The
/// weights are diagonal; the residual of an angle state is wrapped to (-pi, pi].
/// Everything that changes between solves (first state, reference) is a public field or a
/// setter and is updated in place. The references are sized by the horizon, so they are
/// changed only through setters that check their length; the obstacles are checked by
/// theirs ([`TrackingOcp::set_obstacles`]).
#[derive(Debug, Clone)]
pub struct TrackingOcp<F, const NX: usize, const NU: usize> {
    /// The discrete model `F`.
    pub model: F,
    /// The fixed first state `xhat`.
    pub initial_state: [f64; NX],
    /// State reference per stage, `N + 1` entries.
    state_ref: Vec<[f64; NX]>,
    /// Control reference per stage, `N` entries.
    control_ref: Vec<[f64; NU]>,
    /// Diagonal of the state weight Q.
    pub state_weight: [f64; NX],
    /// Diagonal of the control weight R.
    pub control_weight: [f64; NU],
    /// Diagonal of the terminal weight Qf (zero for none).
    pub terminal_weight: [f64; NX],
    /// Bounds on every state after the first.
    pub state_bounds: Bounds<NX>,
    /// Bounds on every control.
    pub control_bounds: Bounds<NU>,
    /// Round obstacles on the first two state components, enforced at every stage after
    /// the (fixed) first one.
    obstacles: Vec<CircleObstacle>,
    angles: [bool; NX],
}

impl<F: StepModel<NX, NU>, const NX: usize, const NU: usize> TrackingOcp<F, NX, NU> {
    /// A regulation problem to the constant goal `(x_goal, u_goal)` over `horizon` steps.
    pub fn new(
        model: F,
        horizon: usize,
        x_goal: [f64; NX],
        u_goal: [f64; NU],
        state_weight: [f64; NX],
        control_weight: [f64; NU],
    ) -> Self {
        let angles = model.angle_states();
        Self {
            model,
            initial_state: [0.0; NX],
            state_ref: vec![x_goal; horizon + 1],
            control_ref: vec![u_goal; horizon],
            state_weight,
            control_weight,
            terminal_weight: [0.0; NX],
            state_bounds: Bounds::free(),
            control_bounds: Bounds::free(),
            obstacles: Vec::new(),
            angles,
        }
    }

    /// The state reference, one per stage `0..=N`.
    pub fn state_ref(&self) -> &[[f64; NX]] {
        &self.state_ref
    }

    /// The control reference, one per stage `0..N`.
    pub fn control_ref(&self) -> &[[f64; NU]] {
        &self.control_ref
    }

    /// Replaces the state reference: exactly `N + 1` entries.
    pub fn set_state_ref(&mut self, refs: &[[f64; NX]]) -> Result<(), ProblemDataError> {
        let expected = self.state_ref.len();
        if refs.len() != expected {
            return Err(ProblemDataError::Length {
                name: "state_ref",
                expected,
                got: refs.len(),
            });
        }
        self.state_ref.copy_from_slice(refs);
        Ok(())
    }

    /// Replaces the control reference: exactly `N` entries.
    pub fn set_control_ref(&mut self, refs: &[[f64; NU]]) -> Result<(), ProblemDataError> {
        let expected = self.control_ref.len();
        if refs.len() != expected {
            return Err(ProblemDataError::Length {
                name: "control_ref",
                expected,
                got: refs.len(),
            });
        }
        self.control_ref.copy_from_slice(refs);
        Ok(())
    }

    /// Sets the reference of stage `k <= N` (the control `u` is ignored at `k = N`).
    pub fn set_reference_at(
        &mut self,
        k: usize,
        x: [f64; NX],
        u: [f64; NU],
    ) -> Result<(), ProblemDataError> {
        let n = self.control_ref.len();
        if k > n {
            return Err(ProblemDataError::Stage {
                stage: k,
                horizon: n,
            });
        }
        self.state_ref[k] = x;
        if k < n {
            self.control_ref[k] = u;
        }
        Ok(())
    }

    /// The round obstacles (see [`TrackingOcp::set_obstacles`]).
    pub fn obstacles(&self) -> &[CircleObstacle] {
        &self.obstacles
    }

    /// Replaces the round obstacles on the first two state components, enforced at every
    /// stage after the (fixed) first one: each centre finite, each clearance finite and
    /// positive. The number of obstacles is the number of path constraints, so set them
    /// before the solver is sized for the problem ([`crate::mpc::Mpc::new`]).
    pub fn set_obstacles(&mut self, obstacles: &[CircleObstacle]) -> Result<(), ProblemDataError> {
        for (index, o) in obstacles.iter().enumerate() {
            let invalid = |value: f64, reason: &'static str| ProblemDataError::Invalid {
                name: "obstacles",
                index,
                value,
                reason,
            };
            if let Some(&value) = [o.x, o.y].iter().find(|v| !v.is_finite()) {
                return Err(invalid(value, "centre must be finite"));
            }
            if !(o.clearance.is_finite() && o.clearance > 0.0) {
                return Err(invalid(
                    o.clearance,
                    "clearance must be finite and positive",
                ));
            }
        }
        self.obstacles = obstacles.to_vec();
        Ok(())
    }

    /// Sets a constant goal at every stage.
    pub fn set_goal(&mut self, x_goal: [f64; NX], u_goal: [f64; NU]) {
        self.state_ref.iter_mut().for_each(|r| *r = x_goal);
        self.control_ref.iter_mut().for_each(|r| *r = u_goal);
    }

    #[inline]
    fn state_residual<S: Scalar>(&self, x: &[S; NX], r: &[f64; NX]) -> [S; NX] {
        std::array::from_fn(|i| {
            let e = x[i] - r[i];
            if self.angles[i] {
                wrap_angle(e)
            } else {
                e
            }
        })
    }
}

impl<F: StepModel<NX, NU>, const NX: usize, const NU: usize> Ocp<NX, NU>
    for TrackingOcp<F, NX, NU>
{
    fn horizon(&self) -> usize {
        self.control_ref.len()
    }

    fn fixed_initial_state(&self) -> Option<[f64; NX]> {
        Some(self.initial_state)
    }

    #[inline]
    fn dynamics<S: Scalar>(&self, _k: usize, x: &[S; NX], u: &[S; NU]) -> [S; NX] {
        self.model.step(x, u)
    }

    #[inline]
    fn dynamics_derivatives(
        &self,
        _k: usize,
        x: &[f64; NX],
        u: &[f64; NU],
        lam: &[f64; NX],
    ) -> Option<crate::model::StepDerivatives<NX, NU>> {
        self.model.step_derivatives(x, u, lam)
    }

    fn stage_cost<S: Scalar>(&self, k: usize, x: &[S; NX], u: &[S; NU]) -> S {
        let ex = self.state_residual(x, &self.state_ref[k]);
        let ur = &self.control_ref[k];
        let eu: [S; NU] = std::array::from_fn(|i| u[i] - ur[i]);
        weighted_sq(&ex, &self.state_weight) + weighted_sq(&eu, &self.control_weight)
    }

    #[inline]
    fn terminal_cost<S: Scalar>(&self, x: &[S; NX]) -> S {
        let n = self.horizon();
        let ex = self.state_residual(x, &self.state_ref[n]);
        weighted_sq(&ex, &self.terminal_weight)
    }

    fn state_bounds(&self, _k: usize) -> Bounds<NX> {
        self.state_bounds
    }

    fn control_bounds(&self, _k: usize) -> Bounds<NU> {
        self.control_bounds
    }

    fn num_path_constraints(&self) -> usize {
        self.obstacles.len()
    }

    fn path_constraints<S: Scalar>(
        &self,
        _k: usize,
        x: &[S; NX],
        _u: Option<&[S; NU]>,
        out: &mut [S],
    ) {
        for (o, g) in self.obstacles.iter().zip(out.iter_mut()) {
            *g = o.constraint(x[0], x[1]);
        }
    }

    fn gauss_newton_stage(
        &self,
        _k: usize,
        _x: &[f64; NX],
        _u: &[f64; NU],
        h: &mut StageHessian<NX, NU>,
    ) -> bool {
        // The residuals are affine (the wrap only shifts them), so this is the exact Hessian.
        h.xx = SMatrix::from_diagonal(&self.state_weight.into()) * 2.0;
        h.ux = SMatrix::zeros();
        h.uu = SMatrix::from_diagonal(&self.control_weight.into()) * 2.0;
        true
    }

    fn stage_cost_derivatives(
        &self,
        k: usize,
        x: &[f64; NX],
        u: &[f64; NU],
        out: &mut CostDerivatives<NX, NU>,
    ) -> bool {
        let ex = self.state_residual(x, &self.state_ref[k]);
        let ur = &self.control_ref[k];
        let mut value = 0.0;
        for i in 0..NX {
            let w = self.state_weight[i];
            value += w * ex[i] * ex[i];
            out.grad_x[i] = 2.0 * w * ex[i];
        }
        for i in 0..NU {
            let w = self.control_weight[i];
            let e = u[i] - ur[i];
            value += w * e * e;
            out.grad_u[i] = 2.0 * w * e;
        }
        out.value = value;
        self.gauss_newton_stage(k, x, u, &mut out.hessian)
    }

    fn terminal_cost_derivatives(&self, x: &[f64; NX], out: &mut CostDerivatives<NX, NU>) -> bool {
        let ex = self.state_residual(x, &self.state_ref[self.horizon()]);
        let mut value = 0.0;
        for i in 0..NX {
            let w = self.terminal_weight[i];
            value += w * ex[i] * ex[i];
            out.grad_x[i] = 2.0 * w * ex[i];
        }
        out.value = value;
        out.grad_u.fill(0.0);
        self.gauss_newton_terminal(x, &mut out.hessian.xx)
    }

    fn gauss_newton_terminal(&self, _x: &[f64; NX], h: &mut SMatrix<f64, NX, NX>) -> bool {
        *h = SMatrix::from_diagonal(&self.terminal_weight.into()) * 2.0;
        true
    }
}
