//! The posterior Cramér-Rao bound: on a linear-Gaussian system it is the Kalman filter's
//! covariance exactly; it handles a known initial state and a singular process noise; it
//! shrinks with more information and ignores masked channels.

use nalgebra::{DMatrix, Matrix2, SMatrix, Vector2};
use recede::estimation_limit::{posterior_cramer_rao, CramerRao, LimitError, TrueNoise};
use recede::model::{Discretized, Dynamics, Integrator, Measurement, Scalar};

const DT: f64 = 0.1;

/// A damped oscillator driven by a force (linear).
struct Oscillator;

impl Dynamics<2, 1> for Oscillator {
    fn rhs<S: Scalar>(&self, x: &[S; 2], u: &[S; 1]) -> [S; 2] {
        [x[1], x[0] * (-0.5) - x[1] * 0.1 + u[0]]
    }
}

/// Two linear outputs.
struct Linear2;

impl Measurement<2> for Linear2 {
    fn outputs(&self) -> usize {
        2
    }
    fn measure_into<S: Scalar>(&self, x: &[S; 2], y: &mut [S]) {
        y[0] = x[0] + x[1] * 0.3;
        y[1] = x[1];
    }
}

fn model() -> Discretized<Oscillator> {
    Discretized::new(Oscillator, DT, Integrator::Euler)
}

fn a() -> Matrix2<f64> {
    Matrix2::new(1.0, DT, -0.5 * DT, 1.0 - 0.1 * DT)
}

fn b() -> Vector2<f64> {
    Vector2::new(0.0, DT)
}

fn noise(r: [f64; 2]) -> TrueNoise<2, 1> {
    TrueNoise {
        actuator: SMatrix::<f64, 1, 1>::new(0.04),
        additive: Matrix2::new(1e-4, 2e-5, 2e-5, 3e-4),
        sensor: r.to_vec(),
    }
}

/// A trajectory of `n + 1` states (the bound of a linear system does not depend on it).
fn trajectory(n: usize) -> (Vec<[f64; 2]>, Vec<[f64; 1]>) {
    let mut x = [0.3, -0.2];
    let mut xs = vec![x];
    let mut us = Vec::new();
    for k in 0..n {
        let u = [(k as f64 * 0.37).sin()];
        let next = a() * Vector2::from(x) + b() * u[0];
        x = [next[0], next[1]];
        xs.push(x);
        us.push(u);
    }
    (xs, us)
}

/// Masks: the second output is lost every third step.
fn masks(n: usize) -> Vec<bool> {
    (0..=n).flat_map(|k| [true, k % 3 != 1]).collect()
}

#[test]
fn on_a_linear_system_the_bound_is_the_kalman_covariance() {
    let (xs, us) = trajectory(40);
    let flags = masks(40);
    let r = [0.01, 0.09];
    let p0 = Matrix2::new(0.5, 0.1, 0.1, 0.3);
    let bound = posterior_cramer_rao(&model(), &Linear2, &xs, &us, &flags, &noise(r), p0).unwrap();
    // The Kalman filter's covariance, Joseph form, one scalar update per used output.
    let n = noise(r);
    let q = b() * b().transpose() * n.actuator[(0, 0)] + n.additive;
    let h = Matrix2::new(1.0, 0.3, 0.0, 1.0);
    let mut p = p0;
    for k in 0..=40 {
        if k > 0 {
            p = a() * p * a().transpose() + q;
        }
        for i in 0..2 {
            if !flags[2 * k + i] {
                continue;
            }
            let hi = h.row(i).into_owned();
            let s = (hi * p * hi.transpose())[(0, 0)] + r[i];
            let gain = p * hi.transpose() / s;
            let ikh = Matrix2::identity() - gain * hi;
            p = ikh * p * ikh.transpose() + gain * gain.transpose() * r[i];
        }
        assert!(
            (bound[k] - p).amax() < 1e-12,
            "k = {k}: {} vs {p}",
            bound[k]
        );
    }
}

#[test]
fn a_known_start_and_a_singular_process_noise_are_handled() {
    let (xs, us) = trajectory(20);
    let flags = masks(20);
    let mut n = noise([0.01, 0.09]);
    n.additive = Matrix2::zeros(); // only the force: a rank-1 process noise
    let bound =
        posterior_cramer_rao(&model(), &Linear2, &xs, &us, &flags, &n, Matrix2::zeros()).unwrap();
    assert_eq!(bound[0], Matrix2::zeros());
    for (k, p) in bound.iter().enumerate() {
        let eig = p.symmetric_eigen().eigenvalues;
        assert!(eig.min() > -1e-15, "k = {k}: {p}");
        assert!(p.iter().all(|v| v.is_finite()));
    }
    assert!(bound[20][(1, 1)] > 0.0);
}

/// `a - b` is positive semidefinite.
fn psd_diff(a: &Matrix2<f64>, b: &Matrix2<f64>) -> bool {
    (a - b).symmetric_eigen().eigenvalues.min() > -1e-14
}

#[test]
fn more_information_gives_a_smaller_bound_and_masked_channels_give_none() {
    let (xs, us) = trajectory(30);
    let p0 = Matrix2::identity() * 0.2;
    let flags = masks(30);
    let coarse = posterior_cramer_rao(
        &model(),
        &Linear2,
        &xs,
        &us,
        &flags,
        &noise([0.04, 0.2]),
        p0,
    )
    .unwrap();
    let fine = posterior_cramer_rao(
        &model(),
        &Linear2,
        &xs,
        &us,
        &flags,
        &noise([0.01, 0.05]),
        p0,
    )
    .unwrap();
    let all: Vec<bool> = vec![true; 62];
    let more =
        posterior_cramer_rao(&model(), &Linear2, &xs, &us, &all, &noise([0.04, 0.2]), p0).unwrap();
    let none = vec![false; 62];
    let blind =
        posterior_cramer_rao(&model(), &Linear2, &xs, &us, &none, &noise([0.04, 0.2]), p0).unwrap();
    let q = b() * b().transpose() * 0.04 + noise([1.0; 2]).additive;
    let mut pred = p0;
    for k in 0..=30 {
        assert!(psd_diff(&coarse[k], &fine[k]), "k = {k}");
        assert!(psd_diff(&coarse[k], &more[k]), "k = {k}");
        assert!(psd_diff(&blind[k], &coarse[k]), "k = {k}");
        if k > 0 {
            pred = a() * pred * a().transpose() + q;
        }
        assert!((blind[k] - pred).amax() < 1e-12);
    }
    // Strictly smaller somewhere: the finer sensor is informative.
    assert!(fine[30][(0, 0)] < coarse[30][(0, 0)]);
}

#[test]
fn bad_input_is_an_error() {
    let (xs, us) = trajectory(3);
    let p0 = Matrix2::identity();
    let e = posterior_cramer_rao(
        &model(),
        &Linear2,
        &xs,
        &us[..2],
        &masks(3),
        &noise([0.01, 0.01]),
        p0,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            LimitError::Length {
                name: "controls",
                ..
            }
        ),
        "{e}"
    );
    let e = posterior_cramer_rao(
        &model(),
        &Linear2,
        &xs,
        &us,
        &masks(3),
        &noise([0.01, 0.0]),
        p0,
    )
    .unwrap_err();
    assert!(e.to_string().contains("sensor_variance[1]"), "{e}");
    let mut cr = CramerRao::new(p0);
    let h = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
    assert!(cr.update(&h, &[0.1], &[true, true]).is_err());
    // A masked channel with a zero variance is fine: it carries nothing.
    cr.update(&h, &[0.1, 0.0], &[true, false]).unwrap();
    assert!(cr.std()[0] < 1.0 && (cr.std()[1] - 1.0).abs() < 1e-15);
}
