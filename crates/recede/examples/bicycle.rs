//! Your own model: a car-like robot with a steering state, written once generically over the
//! number type, controlled by recede's MPC with automatic derivatives.
//!
//! `cargo run --release -p recede --example bicycle`

use recede::model::{Discretized, Dynamics, Integrator, Scalar};
use recede::mpc::Mpc;
use recede::ocp::{Bounds, TrackingOcp};
use recede::solver::SolverSettings;

/// A kinematic bicycle: `x = [px, py, theta, steer]`, `u = [v, steer rate]`.
#[derive(Clone, Copy)]
struct Bicycle {
    wheelbase: f64,
}

impl Dynamics<4, 2> for Bicycle {
    fn rhs<S: Scalar>(&self, x: &[S; 4], u: &[S; 2]) -> [S; 4] {
        let (s, c) = x[2].sin_cos();
        [u[0] * c, u[0] * s, u[0] * x[3].tan() / self.wheelbase, u[1]]
    }

    fn angle_states(&self) -> [bool; 4] {
        [false, false, true, false]
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = Discretized::new(Bicycle { wheelbase: 0.3 }, 0.1, Integrator::Rk4);
    let goal = [2.0, 1.0, 0.0, 0.0];
    let mut ocp = TrackingOcp::new(
        model,
        30,
        goal,
        [0.0, 0.0],
        [1.0, 5.0, 0.5, 0.1],
        [0.05, 0.05],
    );
    ocp.state_bounds = Bounds::new(
        [-5.0, -5.0, f64::NEG_INFINITY, -0.5],
        [5.0, 5.0, f64::INFINITY, 0.5],
    );
    ocp.control_bounds = Bounds::new([-0.6, -0.5], [0.6, 0.5]);
    let mut mpc = Mpc::new(ocp, SolverSettings::default())?;
    let mut x = [0.0, 0.0, 0.0, 0.0];
    for k in 0..80 {
        let step = mpc.step(x);
        if k % 10 == 0 {
            println!(
                "t = {:4.1} s  x = [{:6.3}, {:6.3}, {:6.3}, {:6.3}]  u = [{:6.3}, {:6.3}]  {} in {} iterations, {:?}",
                k as f64 * 0.1,
                x[0],
                x[1],
                x[2],
                x[3],
                step.control[0],
                step.control[1],
                step.info.status,
                step.info.iterations,
                step.info.solve_time
            );
        }
        x = model.step(&x, &step.control);
    }
    println!("final state {x:.3?}, goal {goal:?}");
    Ok(())
}
