//! The linear-Gaussian test system of the arrival-cost tests: a damped oscillator with two
//! linear outputs, an independent Kalman filter, the data and the MHE-against-filter check.
// Each test file that includes this uses only part of it.
#![allow(dead_code)]

use nalgebra::{Matrix2, Vector2};
use recede::mhe::MovingHorizon;
use recede::model::{Discretized, Dynamics, Integrator, Measurement, Scalar};
use recede::solver::SolverSettings;

pub const DT: f64 = 0.1;
pub const Q_STD: f64 = 0.2;
pub const R_STD: [f64; 2] = [0.1, 0.3];
pub const WINDOW: usize = 4;

/// A damped oscillator driven by a force (linear).
#[derive(Debug, Clone, Copy)]
pub struct Oscillator;

impl Dynamics<2, 1> for Oscillator {
    fn rhs<S: Scalar>(&self, x: &[S; 2], u: &[S; 1]) -> [S; 2] {
        [x[1], x[0] * (-0.5) - x[1] * 0.1 + u[0]]
    }
}

/// Two linear outputs; the second is masked when the first reads negative.
#[derive(Debug, Clone, Copy)]
pub struct Linear2;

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

pub fn a() -> Matrix2<f64> {
    Matrix2::new(1.0, DT, -0.5 * DT, 1.0 - 0.1 * DT)
}

pub fn b() -> Vector2<f64> {
    Vector2::new(0.0, DT)
}

/// The textbook Kalman filter (covariance form), skipping masked rows.
pub struct Kalman {
    pub x: Vector2<f64>,
    pub p: Matrix2<f64>,
    pub q: Matrix2<f64>,
}

impl Kalman {
    pub fn predict(&mut self, u: f64) {
        self.x = a() * self.x + b() * u;
        self.p = a() * self.p * a().transpose() + self.q;
    }

    pub fn update(&mut self, y: &[f64; 2]) {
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
pub fn wiggle(k: usize, phase: f64) -> f64 {
    ((k as f64 * 0.731 + phase).sin() * 3.7).sin()
}

/// The truth's measurements and commanded controls over `steps` steps.
pub fn data(steps: usize) -> (Vec<[f64; 2]>, Vec<f64>) {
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

pub fn settings() -> SolverSettings {
    SolverSettings {
        tolerance: 1e-11,
        ..SolverSettings::default()
    }
}

pub const PRIOR: [f64; 2] = [0.1, 0.2];

pub fn p0() -> Matrix2<f64> {
    Matrix2::new(0.5, 0.1, 0.1, 0.3)
}

pub fn measurement_weight() -> [f64; 2] {
    R_STD.map(|s| 1.0 / (s * s))
}

pub fn model() -> Discretized<Oscillator> {
    Discretized::new(Oscillator, DT, Integrator::Euler)
}

/// Runs an MHE and a Kalman filter over the same data and checks every estimate; returns
/// the filter's predicted covariances (index k: of x_k given data up to k - 1).
pub fn compare<const NV: usize>(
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
