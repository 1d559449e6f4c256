//! The MPC controller: a receding-horizon problem ([`RecedingProblem`], e.g. the built-in
//! [`TrackingOcp`], or an [`Ocp`] of one's own) and a [`Solver`] used step by step.
//!
//! Each [`Mpc::step`] sets the current state, warm-starts from the previous plan shifted
//! by one sample, solves, and returns the first control. When a solve does not converge,
//! the controller falls back to the last converged plan, shifted to the current time, and
//! says so in the returned [`MpcStep`].
//!
//! ```
//! use recede::model::{Discretized, Integrator, Unicycle};
//! use recede::mpc::Mpc;
//! use recede::ocp::{Bounds, TrackingOcp};
//! use recede::solver::SolverSettings;
//!
//! let model = Discretized::new(Unicycle, 0.1, Integrator::Euler);
//! let mut ocp = TrackingOcp::new(model, 20, [1.0, 1.0, 0.0], [0.0, 0.0], [1.0, 5.0, 0.5], [0.05, 0.05]);
//! ocp.control_bounds = Bounds::new([-0.6, -0.8], [0.6, 0.8]);
//! let mut mpc = Mpc::new(ocp, SolverSettings::default()).unwrap();
//! let mut x = [0.0, 0.0, 0.0];
//! for _ in 0..50 {
//!     let out = mpc.step(x);
//!     assert!(!out.fallback);
//!     x = model.step(&x, &out.control);
//! }
//! assert!((x[0] - 1.0).abs() < 0.2 && (x[1] - 1.0).abs() < 0.2);
//! ```

use crate::model::{Discretized, StepModel, Unicycle};
use crate::ocp::{Ocp, ProblemDataError, TrackingOcp};
use crate::solver::{Iterate, SettingsError, SolveInfo, Solver, SolverSettings};

/// What the controller needs from a problem beyond [`Ocp`]: a new first state before every
/// solve, and a reference per stage. Implement it for an [`Ocp`] of your own to get the
/// controller's warm start and fallback.
pub trait RecedingProblem<const NX: usize, const NU: usize>: Ocp<NX, NU> {
    /// Fixes the first state `x_0` of the next solve.
    fn set_initial_state(&mut self, x: [f64; NX]);

    /// Sets the reference of stage `k <= N`: state `x` and control `u` (ignored at
    /// `k = N`). A problem without a reference may accept and ignore it.
    fn set_reference(
        &mut self,
        k: usize,
        x: [f64; NX],
        u: [f64; NU],
    ) -> Result<(), ProblemDataError>;
}

impl<F: StepModel<NX, NU>, const NX: usize, const NU: usize> RecedingProblem<NX, NU>
    for TrackingOcp<F, NX, NU>
{
    fn set_initial_state(&mut self, x: [f64; NX]) {
        self.initial_state = x;
    }

    fn set_reference(
        &mut self,
        k: usize,
        x: [f64; NX],
        u: [f64; NU],
    ) -> Result<(), ProblemDataError> {
        self.set_reference_at(k, x, u)
    }
}

/// The MPC over the built-in tracking problem of the discrete model `F` (continuous
/// dynamics `M` as `Discretized<M>`).
pub type TrackingMpc<F, const NX: usize, const NU: usize> = Mpc<TrackingOcp<F, NX, NU>, NX, NU>;

/// The seed's MPC: the tracking problem of the unicycle, discretised.
pub type SeedMpc = TrackingMpc<Discretized<Unicycle>, 3, 2>;

/// The outcome of one controller step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcStep<const NU: usize> {
    /// The control to apply now.
    pub control: [f64; NU],
    /// The solve of this step.
    pub info: SolveInfo,
    /// Whether `control` comes from the last converged plan instead of this solve.
    pub fallback: bool,
}

/// A receding-horizon controller over a problem `P` (a [`RecedingProblem`]).
#[derive(Debug, Clone)]
pub struct Mpc<P, const NX: usize, const NU: usize> {
    problem: P,
    solver: Solver<NX, NU>,
    /// The last converged plan, and how many steps ago it was computed.
    last_good: Iterate<NX, NU>,
    has_good: bool,
    steps_since_good: usize,
    started: bool,
}

impl<P: RecedingProblem<NX, NU>, const NX: usize, const NU: usize> Mpc<P, NX, NU> {
    /// A controller for `problem`, with its solver workspace allocated once.
    pub fn new(problem: P, settings: SolverSettings) -> Result<Self, SettingsError> {
        let solver = Solver::new(problem.horizon(), problem.num_path_constraints(), settings)?;
        let last_good = solver.iterate().clone();
        Ok(Self {
            problem,
            solver,
            last_good,
            has_good: false,
            steps_since_good: 0,
            started: false,
        })
    }

    /// The problem (weights, bounds, reference).
    pub fn problem(&self) -> &P {
        &self.problem
    }

    /// Mutable access to the problem, to update weights or bounds between steps. The
    /// horizon and the number of path constraints must not change.
    pub fn problem_mut(&mut self) -> &mut P {
        &mut self.problem
    }

    /// Sets the reference of stage `k <= N` for the next step (see
    /// [`RecedingProblem::set_reference`]).
    pub fn set_reference(
        &mut self,
        k: usize,
        x: [f64; NX],
        u: [f64; NU],
    ) -> Result<(), ProblemDataError> {
        self.problem.set_reference(k, x, u)
    }

    /// The solver (settings and the current primal-dual point).
    pub fn solver(&self) -> &Solver<NX, NU> {
        &self.solver
    }

    /// Forgets the warm start: the next step starts cold.
    pub fn reset(&mut self) {
        self.started = false;
        self.has_good = false;
    }

    /// Plans from state `x` and returns the control to apply now.
    pub fn step(&mut self, x: [f64; NX]) -> MpcStep<NU> {
        self.problem.set_initial_state(x);
        if self.started {
            self.solver.iterate_mut().shift(None);
            self.reshape_tail();
        } else {
            self.solver.initialize_constant(&self.problem, x, [0.0; NU]);
            self.started = true;
        }
        let info = self.solver.solve(&self.problem);
        if info.status.is_usable() {
            self.last_good.clone_from(self.solver.iterate());
            self.has_good = true;
            self.steps_since_good = 0;
            return MpcStep {
                control: self.solver.iterate().control(0),
                info,
                fallback: false,
            };
        }
        self.steps_since_good += 1;
        let control = if self.has_good {
            let n = self.problem.horizon();
            self.last_good.control(self.steps_since_good.min(n - 1))
        } else {
            [0.0; NU]
        };
        // Restart the next solve from the fallback plan, shifted to now, without duals.
        if self.has_good {
            self.solver.iterate_mut().clone_from(&self.last_good);
            for _ in 0..self.steps_since_good {
                self.solver.iterate_mut().shift(None);
            }
            self.solver.iterate_mut().forget_duals();
        } else {
            self.started = false;
        }
        MpcStep {
            control,
            info,
            fallback: true,
        }
    }

    /// After the shift, the previous plan's last control (shaped by the terminal cost alone)
    /// sits at the last-but-one stage, where it is a poor guess: the seed MPC's plan stops
    /// in its last stage, and the Newton step from a stopped tail wants a speed of about 12
    /// that the bound cuts to a 5 % step. So the last-but-one control repeats the one before
    /// it (with its bound multipliers), the last keeps its terminal role, and the two tail
    /// states are rolled out by the model. The seed closed loop's warm MPC solves take 4.8
    /// iterations on average instead of 5.4.
    fn reshape_tail(&mut self) {
        let n = self.problem.horizon();
        if n < 3 {
            return;
        }
        let it = self.solver.iterate_mut();
        it.u[n - 2] = it.u[n - 3];
        it.zl_u[n - 2] = it.zl_u[n - 3];
        it.zu_u[n - 2] = it.zu_u[n - 3];
        for k in (n - 2)..n {
            let next = self.problem.dynamics(k, &it.state(k), &it.control(k));
            it.set_state(k + 1, next);
        }
    }

    /// The plan of the last step: `N + 1` predicted states from the current state (the
    /// fallback plan after a failed solve).
    pub fn predicted_states(&self) -> Vec<[f64; NX]> {
        self.solver.iterate().states().collect()
    }

    /// The planned controls of the last step.
    pub fn planned_controls(&self) -> Vec<[f64; NU]> {
        self.solver.iterate().controls().collect()
    }
}
