//! The smoothing arrival update (Rao, Rawlings & Mayne 2003) against an independent Kalman
//! filter: on a linear-Gaussian system without active bounds the MHE with
//! [`ArrivalCost::Smoothing`] (the previous window's smoothed estimate, less the
//! measurements counted twice) is the Kalman filter at every step, as the window grows and
//! slides, in both process-noise forms; and its prior differs from the uncorrected
//! [`ArrivalCost::Filtering`] one (whose mean is the smoothed estimate alone).

use nalgebra::{Matrix2, Vector2};
use recede::mhe::{ArrivalCost, Mhe, MovingHorizon};
use recede::model::{Discretized, Dynamics, Integrator, Measurement, Scalar};
use recede::ocp::{EstimationOcp, MheProblem};
use recede::solver::SolverSettings;

const DT: f64 = 0.1;
const Q_STD: f64 = 0.2;
const R_STD: [f64; 2] = [0.1, 0.3];
const WINDOW: usize = 4;

/// A damped oscillator driven by a force (linear).
#[derive(Debug, Clone, Copy)]
struct Oscillator;

impl Dynamics<2, 1> for Oscillator {
    fn rhs<S: Scalar>(&self, x: &[S; 2], u: &[S; 1]) -> [S; 2] {
        [x[1], x[0] * (-0.5) - x[1] * 0.1 + u[0]]
    }
}

/// Two linear outputs; the second is masked when the first reads negative.
#[derive(Debug, Clone, Copy)]
struct Linear2;

impl Measurement<2> for Linear2 {
    fn outputs(&self) -> usize {
        2
    }
    fn measure_into<S: Scalar>(&self, x: &[S; 2], y: &mut [S]) {
        y[0] = x[0] + x[1] * 0.3;
        y[1] = x[1];
    }
    fn informative(&self, y: &[f64], out: &mut [bool]) {
        out[0] = true;
        out[1] = y[0] >= 0.0;
    }
}

fn a() -> Matrix2<f64> {
    Matrix2::new(1.0, DT, -0.5 * DT, 1.0 - 0.1 * DT)
}

fn b() -> Vector2<f64> {
    Vector2::new(0.0, DT)
}

/// The textbook Kalman filter (covariance form), skipping masked rows.
struct Kalman {
    x: Vector2<f64>,
    p: Matrix2<f64>,
    q: Matrix2<f64>,
}

impl Kalman {
    fn predict(&mut self, u: f64) {
        self.x = a() * self.x + b() * u;
        self.p = a() * self.p * a().transpose() + self.q;
    }

    fn update(&mut self, y: &[f64; 2]) {
        let h = Matrix2::new(1.0, 0.3, 0.0, 1.0);
        let rows: Vec<usize> = if y[0] >= 0.0 { vec![0, 1] } else { vec![0] };
        for &i in &rows {
            // Sequential scalar updates: equal to the joint one (R is diagonal).
            let hi = h.row(i).into_owned();
            let s = (hi * self.p * hi.transpose())[(0, 0)] + R_STD[i] * R_STD[i];
            let k = self.p * hi.transpose() / s;
            let e = y[i] - (hi * self.x)[(0, 0)];
            self.x += k * e;
            self.p = (Matrix2::identity() - k * hi) * self.p;
            self.p = (self.p + self.p.transpose()) * 0.5;
        }
    }
}

/// A deterministic, irregular sequence in [-1, 1].
fn wiggle(k: usize, phase: f64) -> f64 {
    ((k as f64 * 0.731 + phase).sin() * 3.7).sin()
}

/// The truth's measurements and commanded controls over `steps` steps.
fn data(steps: usize) -> (Vec<[f64; 2]>, Vec<f64>) {
    let mut x = Vector2::new(0.4, -0.3);
    let mut ys = Vec::new();
    let mut us = Vec::new();
    for k in 0..=steps {
        if k > 0 {
            let u = wiggle(k, 0.2);
            us.push(u);
            x = a() * x
                + b() * (u + Q_STD * wiggle(k, 1.3))
                + Vector2::new(0.01, -0.02) * wiggle(k, 2.1);
        }
        let y = [
            x[0] + 0.3 * x[1] + R_STD[0] * wiggle(k, 0.7),
            x[1] + R_STD[1] * wiggle(k, 2.9),
        ];
        ys.push(y);
    }
    (ys, us)
}

fn settings() -> SolverSettings {
    SolverSettings {
        tolerance: 1e-11,
        ..SolverSettings::default()
    }
}

const PRIOR: [f64; 2] = [0.1, 0.2];

fn p0() -> Matrix2<f64> {
    Matrix2::new(0.5, 0.1, 0.1, 0.3)
}

fn measurement_weight() -> [f64; 2] {
    R_STD.map(|s| 1.0 / (s * s))
}

fn model() -> Discretized<Oscillator> {
    Discretized::new(Oscillator, DT, Integrator::Euler)
}

/// Runs an MHE and a Kalman filter over the same data and checks every estimate; returns
/// the filter's predicted covariances (index k: of x_k given data up to k - 1).
fn compare<const NV: usize>(
    mut mhe: MovingHorizon<Discretized<Oscillator>, Linear2, 2, 1, NV>,
    q: Matrix2<f64>,
) -> Vec<Matrix2<f64>> {
    let (ys, us) = data(25);
    let mut kf = Kalman {
        x: Vector2::from(PRIOR),
        p: p0(),
        q,
    };
    let mut predicted = vec![p0()];
    for (k, y) in ys.iter().enumerate() {
        if k == 0 {
            mhe.push_first(y).unwrap();
        } else {
            mhe.push([us[k - 1]], y).unwrap();
            kf.predict(us[k - 1]);
            predicted.push(kf.p);
        }
        kf.update(y);
        let step = mhe.solve(None);
        assert!(!step.fallback, "step {k}: {:?}", step.info.status);
        for i in 0..2 {
            assert!(
                (step.estimate[i] - kf.x[i]).abs() < 1e-7,
                "step {k}: MHE {:?} vs Kalman {:?}",
                step.estimate,
                kf.x
            );
        }
    }
    predicted
}

fn smoothing() -> ArrivalCost<2> {
    ArrivalCost::Smoothing {
        mean: PRIOR,
        covariance: p0(),
    }
}

#[test]
fn smoothing_arrival_with_actuator_noise_is_the_kalman_filter() {
    let ocp = EstimationOcp::new(
        model(),
        Linear2,
        &measurement_weight(),
        [1.0 / (Q_STD * Q_STD)],
    )
    .unwrap();
    let mut mhe = Mhe::new(ocp, WINDOW, PRIOR, settings()).unwrap();
    mhe.set_arrival_cost(smoothing()).unwrap();
    compare(mhe, b() * b().transpose() * (Q_STD * Q_STD));
}

#[test]
fn smoothing_arrival_with_dense_additive_noise_is_the_kalman_filter() {
    let q = Matrix2::new(0.004, 0.001, 0.001, 0.002);
    let ocp = MheProblem::new_additive(
        model(),
        Linear2,
        &measurement_weight(),
        q.try_inverse().unwrap(),
    )
    .unwrap();
    let mut mhe = MovingHorizon::new(ocp, WINDOW, PRIOR, settings()).unwrap();
    mhe.set_arrival_cost(smoothing()).unwrap();
    compare(mhe, q);
}

#[test]
fn the_correction_for_measurements_counted_twice_changes_the_estimates() {
    // Without the correction (Filtering: the smoothed estimate as the mean) the MHE is not
    // the Kalman filter once the window slides: the correction is doing real work.
    let (ys, us) = data(25);
    let run = |arrival: ArrivalCost<2>| {
        let ocp = EstimationOcp::new(
            model(),
            Linear2,
            &measurement_weight(),
            [1.0 / (Q_STD * Q_STD)],
        )
        .unwrap();
        let mut mhe = Mhe::new(ocp, WINDOW, PRIOR, settings()).unwrap();
        mhe.set_arrival_cost(arrival).unwrap();
        let mut out = Vec::new();
        for (k, y) in ys.iter().enumerate() {
            if k == 0 {
                mhe.push_first(y).unwrap();
            } else {
                mhe.push([us[k - 1]], y).unwrap();
            }
            out.push(mhe.solve(None).estimate);
        }
        out
    };
    let smooth = run(smoothing());
    let filtering = run(ArrivalCost::Filtering {
        mean: PRIOR,
        covariance: p0(),
    });
    // Equal while the window grows (the full-information problem), apart after.
    for k in 0..=WINDOW {
        assert!((smooth[k][0] - filtering[k][0]).abs() < 1e-7, "step {k}");
    }
    let gap = (WINDOW + 2..smooth.len())
        .map(|k| (smooth[k][0] - filtering[k][0]).abs())
        .fold(0.0, f64::max);
    assert!(gap > 1e-4, "largest gap {gap}");
}
