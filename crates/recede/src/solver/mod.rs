//! The structure-exploiting solver: a primal-dual interior-point method on the whole
//! multiple-shooting NLP, whose Newton step is computed by a Riccati recursion over the
//! stages, so one iteration costs O(N).
//!
//! - [`SolverSettings`]: validated settings with documented defaults.
//! - [`Solver`]: owns the workspace (allocated once for a maximum horizon) and the
//!   [`Iterate`] (primal and dual), which carries the warm start between solves.
//! - [`SolveInfo`]: status, iterations, objective and KKT residuals of one solve.
//!
//! Globalisation is a backtracking line search on an l1 merit function with
//! fraction-to-the-boundary rules; the barrier parameter follows IPOPT's monotone
//! (Fiacco-McCormick) rule; indefinite Hessians are regularised with IPOPT's inertia
//! heuristic, where the inertia test is the positive definiteness of every reduced
//! control Hessian in the recursion (and of the first cost-to-go when `x_0` is free).
//!
//! ```
//! use recede::model::{Discretized, Integrator, Unicycle};
//! use recede::ocp::{Bounds, TrackingOcp};
//! use recede::solver::{Solver, SolverSettings, SolveStatus};
//!
//! let model = Discretized::new(Unicycle, 0.1, Integrator::Euler);
//! let mut ocp = TrackingOcp::new(model, 30, [3.5, 3.5, 0.0], [0.0, 0.0], [1.0, 5.0, 0.5], [0.05, 0.05]);
//! ocp.control_bounds = Bounds::new([-0.6, -0.785], [0.6, 0.785]);
//! let mut solver = Solver::<3, 2>::new(30, 0, SolverSettings::default()).unwrap();
//! solver.initialize_constant(&ocp, [0.0, 0.0, 0.0], [0.0, 0.0]);
//! let info = solver.solve(&ocp);
//! assert_eq!(info.status, SolveStatus::Converged);
//! let u0 = solver.iterate().control(0);
//! assert!(u0[0] > 0.0); // drives towards the goal
//! ```

mod derivatives;
mod ipm;
mod iterate;
mod riccati;
mod settings;
mod status;

pub use ipm::{RealTimeStep, Solver};
pub use iterate::Iterate;
pub use settings::{BarrierStrategy, HessianMode, SettingsError, SolverSettings};
pub use status::{KktResiduals, SolveInfo, SolveStatus};
