//! The pendulum on a cart of acados' getting-started example (`pendulum_model.py`), and its
//! swing-up problem: N = 20, Tf = 1 s, one RK4 step per interval, |F| <= 80,
//! x0 = [0, pi, 0, 0], cost `0.5 dt (x'Qx + u'Ru)` per stage plus `0.5 x_N'Q x_N`.
//!
//! Shared by `examples/pendulum.rs`, `examples/compare.rs`, the benches and the tests
//! (included with `#[path]`); no derivative is written by hand. [`CartPendulum`] leaves
//! them to the tape; [`GeneratedCartPendulum`] returns the code that
//! `recede::model::codegen` generated from it (`cart_pendulum_step.rs` and
//! `cart_pendulum_derivatives.rs`, kept up to date by `tests/codegen.rs`). [`equations`] is
//! the same model written as equations, as a scenario file gives it (its derivatives from
//! the step programs it records once); [`EquationsOnTape`] hides those programs, so the
//! tape records the equations at every point instead.

#![allow(dead_code)]

use recede::model::equations::{EquationDynamics, EquationModelSpec, Equations};
use recede::model::{
    lift, Discretized, Dynamics, Integrator, RhsDerivatives, Scalar, StepDerivatives,
};
use recede::ocp::{Bounds, TrackingOcp};

/// Cart mass (kg).
pub const CART_MASS: f64 = 1.0;
/// Pendulum mass (kg).
pub const BOB_MASS: f64 = 0.1;
/// Gravity (m/s^2).
pub const GRAVITY: f64 = 9.81;
/// Pendulum length (m).
pub const LENGTH: f64 = 0.8;
/// Horizon (intervals).
pub const HORIZON: usize = 20;
/// Sample time: Tf / N.
pub const DT: f64 = 1.0 / HORIZON as f64;
/// Force bound (N).
pub const FORCE_MAX: f64 = 80.0;
/// The swing-up start: hanging down.
pub const X0: [f64; 4] = [0.0, std::f64::consts::PI, 0.0, 0.0];

/// State `[p, theta, v, omega]` (cart position, pendulum angle from upright, their rates),
/// control `[F]` (force on the cart).
#[derive(Debug, Clone, Copy, Default)]
pub struct CartPendulum;

impl Dynamics<4, 1> for CartPendulum {
    fn rhs<S: Scalar>(&self, x: &[S; 4], u: &[S; 1]) -> [S; 4] {
        let (m_cart, m, g, l) = (CART_MASS, BOB_MASS, GRAVITY, LENGTH);
        let (sin, cos) = x[1].sin_cos();
        let omega2 = x[3] * x[3];
        let f = u[0];
        let den = lift::<S>(m_cart + m) - cos * cos * m;
        let v_dot = (sin * omega2 * (-m * l) + cos * sin * (m * g) + f) / den;
        let omega_dot =
            (cos * sin * omega2 * (-m * l) + f * cos + sin * ((m_cart + m) * g)) / (den * l);
        [x[2], x[3], v_dot, omega_dot]
    }

    fn state_names(&self) -> Vec<String> {
        ["p", "theta", "v", "omega"].map(String::from).to_vec()
    }

    fn control_names(&self) -> Vec<String> {
        vec!["F".to_string()]
    }
}

include!("cart_pendulum_derivatives.rs");
include!("cart_pendulum_step.rs");

/// [`CartPendulum`] with the derivatives generated from it: its whole RK4 step
/// (`cart_pendulum_step.rs`), and for the Euler rule its right-hand side's
/// (`cart_pendulum_derivatives.rs`).
#[derive(Debug, Clone, Copy, Default)]
pub struct GeneratedCartPendulum;

impl Dynamics<4, 1> for GeneratedCartPendulum {
    fn rhs<S: Scalar>(&self, x: &[S; 4], u: &[S; 1]) -> [S; 4] {
        CartPendulum.rhs(x, u)
    }

    fn step_derivatives(
        &self,
        dt: f64,
        integrator: Integrator,
        x: &[f64; 4],
        u: &[f64; 1],
        w: &[f64; 4],
    ) -> Option<StepDerivatives<4, 1>> {
        cart_pendulum_step(dt, integrator, x, u, w)
    }

    fn rhs_derivatives(
        &self,
        x: &[f64; 4],
        u: &[f64; 1],
        w: &[f64; 4],
    ) -> Option<RhsDerivatives<4, 1>> {
        Some(cart_pendulum_derivatives(x, u, w))
    }

    fn state_names(&self) -> Vec<String> {
        CartPendulum.state_names()
    }

    fn control_names(&self) -> Vec<String> {
        CartPendulum.control_names()
    }
}

/// [`CartPendulum`] with only its right-hand side's generated derivatives, chained through
/// the RK4 stages: what [`GeneratedCartPendulum`]'s whole step is measured against.
#[derive(Debug, Clone, Copy, Default)]
pub struct GeneratedRhsCartPendulum;

impl Dynamics<4, 1> for GeneratedRhsCartPendulum {
    fn rhs<S: Scalar>(&self, x: &[S; 4], u: &[S; 1]) -> [S; 4] {
        CartPendulum.rhs(x, u)
    }

    fn rhs_derivatives(
        &self,
        x: &[f64; 4],
        u: &[f64; 1],
        w: &[f64; 4],
    ) -> Option<RhsDerivatives<4, 1>> {
        Some(cart_pendulum_derivatives(x, u, w))
    }

    fn state_names(&self) -> Vec<String> {
        CartPendulum.state_names()
    }

    fn control_names(&self) -> Vec<String> {
        CartPendulum.control_names()
    }
}

/// The acados swing-up problem as a [`TrackingOcp`] (goal: upright at the origin).
pub fn swing_up() -> TrackingOcp<Discretized<CartPendulum>, 4, 1> {
    swing_up_with(CartPendulum)
}

/// The swing-up with the derivatives of `model` (one of the two forms of the pendulum).
pub fn swing_up_with<M: Dynamics<4, 1>>(model: M) -> TrackingOcp<Discretized<M>, 4, 1> {
    let model = Discretized::new(model, DT, Integrator::Rk4);
    let q = [2e3, 2e3, 2e-2, 2e-2];
    let r = 2e-2;
    let mut ocp = TrackingOcp::new(
        model,
        HORIZON,
        [0.0; 4],
        [0.0],
        q.map(|v| 0.5 * DT * v),
        [0.5 * DT * r],
    );
    ocp.terminal_weight = q.map(|v| 0.5 * v);
    ocp.control_bounds = Bounds::new([-FORCE_MAX], [FORCE_MAX]);
    ocp.initial_state = X0;
    ocp
}

/// The right-hand side as equations of the states `x, theta, v, omega`, the control `F`
/// and the parameters `M, m, g, l`: the `pendulum` scenario's.
pub const RHS_EQUATIONS: [&str; 4] = [
    "v",
    "omega",
    "(-m*l*sin(theta)*omega^2 + m*g*cos(theta)*sin(theta) + F) / (M + m - m*cos(theta)^2)",
    "(-m*l*cos(theta)*sin(theta)*omega^2 + F*cos(theta) + (M + m)*g*sin(theta)) \
     / (l*(M + m - m*cos(theta)^2))",
];

/// An equation model of the cart pendulum's states, control and parameters with the given
/// equations. No angle states, as in [`CartPendulum`]: the swing-up's cost is then acados'
/// plain quadratic (a wrapped angle error would make it another problem).
pub fn equation_spec(equations: Equations) -> EquationModelSpec {
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    EquationModelSpec {
        states: names(&["x", "theta", "v", "omega"]),
        controls: names(&["F"]),
        parameters: vec![
            ("M".into(), CART_MASS),
            ("m".into(), BOB_MASS),
            ("g".into(), GRAVITY),
            ("l".into(), LENGTH),
        ],
        equations,
        angles: vec![],
        pose: None,
    }
}

/// The cart pendulum written as equations ([`RHS_EQUATIONS`]).
pub fn equations() -> EquationDynamics<4, 1> {
    let rhs = RHS_EQUATIONS.map(String::from).to_vec();
    EquationDynamics::new(&equation_spec(Equations::Rhs(rhs))).expect("valid equations")
}

/// An equation model without its step programs: the solver's derivatives come from the
/// tape, which records the equations at every point (what equation models did before they
/// recorded programs).
#[derive(Debug, Clone)]
pub struct EquationsOnTape(pub EquationDynamics<4, 1>);

impl Dynamics<4, 1> for EquationsOnTape {
    fn rhs<S: Scalar>(&self, x: &[S; 4], u: &[S; 1]) -> [S; 4] {
        self.0.rhs(x, u)
    }
}
