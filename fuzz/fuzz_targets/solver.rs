//! Fuzzes the interior-point solver with random problem data: a unicycle MPC (Euler
//! steps) whose horizon, start, goal, weights, bounds, obstacles and solver capacity all
//! come from the input, raw float bit patterns included (NaN, infinities, 1e308,
//! subnormals), and a solver whose capacity and path-constraint count need not match the
//! problem.
//!
//! Property: `Solver::new` either refuses the settings or gives a solver, and
//! `Solver::solve` never panics and returns a status; a converged solve has a finite
//! objective.

#![no_main]

use libfuzzer_sys::fuzz_target;
use recede::model::{lift, Scalar};
use recede::ocp::{Bounds, Ocp, MAX_PATH_CONSTRAINTS};
use recede::solver::{SolveStatus, Solver, SolverSettings};

/// Reads numbers from the input: a tag byte picks a plausible value (a scaled byte) or a
/// raw bit pattern, so that both ordinary and pathological data are common.
struct Reader<'a> {
    data: &'a [u8],
}

impl Reader<'_> {
    fn byte(&mut self) -> u8 {
        match self.data.split_first() {
            Some((&b, rest)) => {
                self.data = rest;
                b
            }
            None => 0,
        }
    }

    fn float(&mut self, scale: f64) -> f64 {
        match self.byte() % 8 {
            0 => {
                let mut b = [0u8; 8];
                for x in &mut b {
                    *x = self.byte();
                }
                f64::from_le_bytes(b)
            }
            1 => [0.0, f64::INFINITY, f64::NEG_INFINITY, 1e308, -1e308, 1e-300][
                usize::from(self.byte()) % 6],
            _ => (f64::from(self.byte()) - 128.0) / 128.0 * scale,
        }
    }

    fn floats<const N: usize>(&mut self, scale: f64) -> [f64; N] {
        std::array::from_fn(|_| self.float(scale))
    }
}

struct Problem {
    n: usize,
    dt: f64,
    x0: [f64; 3],
    goal: [f64; 3],
    q: [f64; 3],
    r: [f64; 2],
    qf: [f64; 3],
    x_bounds: Bounds<3>,
    u_bounds: Bounds<2>,
    /// `(x, y, clearance)`.
    obstacles: Vec<[f64; 3]>,
}

impl Ocp<3, 2> for Problem {
    fn horizon(&self) -> usize {
        self.n
    }
    fn fixed_initial_state(&self) -> Option<[f64; 3]> {
        Some(self.x0)
    }
    fn dynamics<S: Scalar>(&self, _k: usize, x: &[S; 3], u: &[S; 2]) -> [S; 3] {
        [
            x[0] + u[0] * x[2].cos() * self.dt,
            x[1] + u[0] * x[2].sin() * self.dt,
            x[2] + u[1] * self.dt,
        ]
    }
    fn stage_cost<S: Scalar>(&self, _k: usize, x: &[S; 3], u: &[S; 2]) -> S {
        let mut c = lift::<S>(0.0);
        for i in 0..3 {
            let d = x[i] - lift::<S>(self.goal[i]);
            c += d * d * self.q[i];
        }
        for i in 0..2 {
            c += u[i] * u[i] * self.r[i];
        }
        c
    }
    fn terminal_cost<S: Scalar>(&self, x: &[S; 3]) -> S {
        let mut c = lift::<S>(0.0);
        for i in 0..3 {
            let d = x[i] - lift::<S>(self.goal[i]);
            c += d * d * self.qf[i];
        }
        c
    }
    fn state_bounds(&self, _k: usize) -> Bounds<3> {
        self.x_bounds
    }
    fn control_bounds(&self, _k: usize) -> Bounds<2> {
        self.u_bounds
    }
    fn num_path_constraints(&self) -> usize {
        self.obstacles.len()
    }
    fn path_constraints<S: Scalar>(
        &self,
        _k: usize,
        x: &[S; 3],
        _u: Option<&[S; 2]>,
        out: &mut [S],
    ) {
        for (o, g) in self.obstacles.iter().zip(out.iter_mut()) {
            let dx = x[0] - lift::<S>(o[0]);
            let dy = x[1] - lift::<S>(o[1]);
            *g = lift::<S>(o[2] * o[2]) - (dx * dx + dy * dy);
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let mut r = Reader { data };
    let n = 1 + usize::from(r.byte() % 24);
    let obstacles = usize::from(r.byte()) % (MAX_PATH_CONSTRAINTS + 1);
    let mut problem = Problem {
        n,
        dt: r.float(0.5),
        x0: r.floats(5.0),
        goal: r.floats(5.0),
        q: r.floats(10.0),
        r: r.floats(1.0),
        qf: r.floats(10.0),
        x_bounds: Bounds::new(r.floats(5.0), r.floats(5.0)),
        u_bounds: Bounds::new(r.floats(1.0), r.floats(1.0)),
        obstacles: Vec::new(),
    };
    for _ in 0..obstacles {
        problem.obstacles.push(r.floats(4.0));
    }
    // The solver's own sizes: usually the problem's, sometimes not.
    let (capacity, num_path) = match r.byte() % 4 {
        0 => (usize::from(r.byte() % 30), usize::from(r.byte() % 20)),
        _ => (n, obstacles),
    };
    let settings = SolverSettings {
        max_iterations: 1 + usize::from(r.byte() % 60),
        ..SolverSettings::default()
    };
    let max_iterations = settings.max_iterations;
    let Ok(mut solver) = Solver::<3, 2>::new(capacity, num_path, settings) else {
        return;
    };
    let info = solver.solve(&problem);
    assert!(info.iterations <= max_iterations + 1, "{info:?}");
    if info.status == SolveStatus::Converged {
        assert!(info.objective.is_finite(), "{info:?}");
    }
});
