//! The extended Kalman filter: equal to the Kalman filter on a linear model, wrapped angle
//! innovations, masked outputs skipped, a symmetric covariance, refused non-finite input,
//! and the seed scenario's closed loop tracked to within a few centimetres.

use nalgebra::{SMatrix, SVector};
use recede::ekf::{Ekf, EkfError};
use recede::estimator::{EkfEstimator, Estimator, FilterFailure, Outcome};
use recede::model::{
    measure, Discretized, Dynamics, Integrator, Measurement, RangeBearing, Scalar,
};
use recede::scenario::run;
use recede::scenario::{EstimatorKind, Scenario, Startup};
use recede::sim::LoopSettings;

/// A damped oscillator driven by a force: linear, so the EKF is the Kalman filter.
#[derive(Debug, Clone, Copy)]
struct Oscillator;

impl Dynamics<2, 1> for Oscillator {
    fn rhs<S: Scalar>(&self, x: &[S; 2], u: &[S; 1]) -> [S; 2] {
        [x[1], x[0] * (-0.5) - x[1] * 0.1 + u[0]]
    }
}

/// Two linear outputs; the second is masked when the first reads negative.
#[derive(Debug)]
struct Linear2 {
    mask_second_when_first_negative: bool,
}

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
        out[1] = !(self.mask_second_when_first_negative && y[0] < 0.0);
    }
}

const DT: f64 = 0.1;
const Q_STD: f64 = 0.2;
const R_STD: [f64; 2] = [0.1, 0.3];

/// A deterministic, irregular sequence in [-1, 1].
fn wiggle(k: usize, phase: f64) -> f64 {
    ((k as f64 * 0.731 + phase).sin() * 3.7).sin()
}

/// The textbook Kalman filter for the oscillator, standard covariance update.
struct Kalman {
    x: SVector<f64, 2>,
    p: SMatrix<f64, 2, 2>,
}

impl Kalman {
    fn a() -> SMatrix<f64, 2, 2> {
        SMatrix::<f64, 2, 2>::new(1.0, DT, -0.5 * DT, 1.0 - 0.1 * DT)
    }

    fn b() -> SMatrix<f64, 2, 1> {
        SMatrix::<f64, 2, 1>::new(0.0, DT)
    }

    fn predict(&mut self, u: f64) {
        let (a, b) = (Self::a(), Self::b());
        self.x = a * self.x + b * u;
        self.p = a * self.p * a.transpose() + b * b.transpose() * (Q_STD * Q_STD);
    }

    fn update(&mut self, y: &[f64; 2], rows: &[usize]) {
        let full = SMatrix::<f64, 2, 2>::new(1.0, 0.3, 0.0, 1.0);
        match rows {
            [0, 1] => {
                let r = SMatrix::<f64, 2, 2>::from_diagonal(&SVector::from(R_STD.map(|s| s * s)));
                let s = full * self.p * full.transpose() + r;
                let k = self.p * full.transpose() * s.try_inverse().unwrap();
                let e = SVector::from(*y) - full * self.x;
                self.x += k * e;
                self.p = (SMatrix::identity() - k * full) * self.p;
            }
            [0] => {
                let h = full.row(0).into_owned();
                let s = (h * self.p * h.transpose())[(0, 0)] + R_STD[0] * R_STD[0];
                let k = self.p * h.transpose() / s;
                let e = y[0] - (h * self.x)[(0, 0)];
                self.x += k * e;
                self.p = (SMatrix::identity() - k * h) * self.p;
            }
            _ => unreachable!(),
        }
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-10 * (1.0 + a.abs().max(b.abs()))
}

fn linear_filters(mask: bool) -> (Ekf<Oscillator, Linear2, 2, 1>, Kalman) {
    let model = Discretized::new(Oscillator, DT, Integrator::Euler);
    let sensor = Linear2 {
        mask_second_when_first_negative: mask,
    };
    let ekf = Ekf::new(model, sensor, [0.5, -0.2], [0.3, 0.2], [Q_STD], &R_STD).unwrap();
    let kf = Kalman {
        x: SVector::from([0.5, -0.2]),
        p: SMatrix::from_diagonal(&SVector::from([0.3, 0.2])),
    };
    (ekf, kf)
}

fn assert_same(ekf: &Ekf<Oscillator, Linear2, 2, 1>, kf: &Kalman, k: usize) {
    for i in 0..2 {
        assert!(
            close(ekf.state()[i], kf.x[i]),
            "step {k}: x {:?} vs {}",
            ekf.state(),
            kf.x
        );
        for j in 0..2 {
            assert!(
                close(ekf.covariance()[(i, j)], kf.p[(i, j)]),
                "step {k}: P {} vs {}",
                ekf.covariance(),
                kf.p
            );
        }
    }
}

#[test]
fn on_a_linear_model_the_ekf_is_the_kalman_filter() {
    let (mut ekf, mut kf) = linear_filters(false);
    for k in 0..200 {
        let u = wiggle(k, 0.0);
        let y = [wiggle(k, 1.0) * 0.8, wiggle(k, 2.0) * 0.5];
        ekf.predict(&[u]).unwrap();
        kf.predict(u);
        assert_same(&ekf, &kf, k);
        let out = ekf.update(&y).unwrap();
        assert_eq!(out.used, [true, true]);
        kf.update(&y, &[0, 1]);
        assert_same(&ekf, &kf, k);
    }
}

#[test]
fn masked_outputs_are_skipped_exactly() {
    let (mut ekf, mut kf) = linear_filters(true);
    let mut masked = 0;
    for k in 0..200 {
        let u = wiggle(k, 0.3);
        let y = [wiggle(k, 1.3), wiggle(k, 2.3)];
        ekf.predict(&[u]).unwrap();
        kf.predict(u);
        let out = ekf.update(&y).unwrap();
        if y[0] < 0.0 {
            masked += 1;
            assert_eq!(out.used, [true, false]);
            assert_eq!(out.innovation[1], 0.0);
            kf.update(&y, &[0]);
        } else {
            kf.update(&y, &[0, 1]);
        }
        assert_same(&ekf, &kf, k);
    }
    assert!(
        masked > 30,
        "the test must exercise the mask ({masked} masked)"
    );
}

#[test]
fn non_finite_outputs_are_skipped_and_non_finite_controls_refused() {
    let (mut ekf, _) = linear_filters(false);
    ekf.predict(&[0.1]).unwrap();
    let before = (ekf.state(), *ekf.covariance());
    let out = ekf.update(&[f64::NAN, f64::INFINITY]).unwrap();
    assert_eq!(out.used, [false, false]);
    assert_eq!((ekf.state(), *ekf.covariance()), before);
    // Only the finite output counts.
    let out = ekf.update(&[0.2, f64::NAN]).unwrap();
    assert_eq!(out.used, [true, false]);
    let before = (ekf.state(), *ekf.covariance());
    assert_eq!(
        ekf.predict(&[f64::NAN]),
        Err(EkfError::NonFinite("control"))
    );
    assert_eq!((ekf.state(), *ekf.covariance()), before);
}

#[test]
fn bad_noise_settings_are_refused() {
    let model = Discretized::new(Oscillator, DT, Integrator::Euler);
    let sensor = || Linear2 {
        mask_second_when_first_negative: false,
    };
    let err = Ekf::new(model, sensor(), [0.0; 2], [1.0; 2], [-0.1], &R_STD).unwrap_err();
    assert_eq!(
        err.to_string(),
        "actuator_std[0]: must be finite and not negative, got -0.1"
    );
    let err = Ekf::new(model, sensor(), [0.0; 2], [1.0; 2], [0.1], &[0.1, f64::NAN]).unwrap_err();
    assert!(err.to_string().starts_with("sensor_std[1]"), "{err}");
    let err = Ekf::new(
        model,
        sensor(),
        [0.0; 2],
        [1.0, f64::INFINITY],
        [0.1],
        &R_STD,
    )
    .unwrap_err();
    assert!(err.to_string().starts_with("prior_variance[1]"), "{err}");
    assert!(Ekf::new(model, sensor(), [f64::NAN, 0.0], [1.0; 2], [0.1], &R_STD).is_err());
}

/// A heading measured directly, as an angle.
#[derive(Debug, Clone, Copy)]
struct Heading;

impl Dynamics<1, 1> for Heading {
    fn rhs<S: Scalar>(&self, _x: &[S; 1], u: &[S; 1]) -> [S; 1] {
        [u[0]]
    }
}

#[derive(Debug)]
struct Compass;

impl Measurement<1> for Compass {
    fn outputs(&self) -> usize {
        1
    }

    fn measure_into<S: Scalar>(&self, x: &[S; 1], y: &mut [S]) {
        y[0] = x[0];
    }

    fn angle_outputs(&self, out: &mut [bool]) {
        out.fill(true);
    }
}

#[test]
fn angle_innovations_are_wrapped() {
    let pi = std::f64::consts::PI;
    let model = Discretized::new(Heading, 0.1, Integrator::Euler);
    let mut ekf = Ekf::new(model, Compass, [pi - 0.05], [0.01], [0.1], &[0.1]).unwrap();
    // The true heading is 0.1 further on, across the wrap: it reads -pi + 0.05.
    let out = ekf.update(&[-pi + 0.05]).unwrap();
    assert!(
        (out.innovation[0] - 0.1).abs() < 1e-12,
        "{:?}",
        out.innovation
    );
    // The estimate moves forward (half-way, equal variances) and is not wrapped.
    assert!(
        (ekf.state()[0] - (pi - 0.05 + 0.05)).abs() < 1e-12,
        "{:?}",
        ekf.state()
    );
}

#[test]
fn the_covariance_stays_symmetric_and_positive_with_precise_sensors() {
    let model = Discretized::new(recede::model::Unicycle, 0.1, Integrator::Rk4);
    let mut ekf = Ekf::new(
        model,
        RangeBearing::default(),
        [1.0, 1.0, 0.3],
        [1.0, 1.0, 1.0],
        [1e-4, 1e-4],
        &[1e-6, 1e-6],
    )
    .unwrap();
    let mut x = [1.0, 1.0, 0.3];
    for k in 0..500 {
        let u = [0.3 * wiggle(k, 0.0), 0.5 * wiggle(k, 1.0)];
        x = model.step(&x, &u);
        let y = measure(&RangeBearing::default(), &x);
        ekf.predict(&u).unwrap();
        ekf.update(&y).unwrap();
        let p = ekf.covariance();
        assert_eq!(*p, p.transpose(), "step {k}");
        let eig = p.symmetric_eigenvalues();
        assert!(eig.iter().all(|&v| v >= -1e-15), "step {k}: {eig}");
    }
    let e = ekf.state();
    assert!((e[0] - x[0]).hypot(e[1] - x[1]) < 1e-4, "{e:?} vs {x:?}");
}

#[test]
fn the_estimator_falls_back_on_bad_data_and_masks_zero_range() {
    let mut s = Scenario::builtin("seed").unwrap();
    s.estimator.kind = EstimatorKind::Ekf;
    let p = &s.estimator.prior_std;
    let prior_variance = [p[0] * p[0], p[1] * p[1], p[2] * p[2]];
    let model = Discretized::new(recede::model::Unicycle, s.dt, s.integrator);
    let a = &s.noise.actuator_std;
    let ekf = Ekf::new(
        model,
        RangeBearing::default(),
        [s.start[0], s.start[1], s.start[2]],
        prior_variance,
        [a[0], a[1]],
        &s.sensor_std(),
    )
    .unwrap();
    let mut est = EkfEstimator::new(ekf, prior_variance, false);
    est.start([0.0, 0.0, 0.0], &[0.0, 0.0]);
    // At the sensor: the bearing is masked, the range alone keeps the estimate finite.
    let step = est.update([0.1, 0.0], &[0.0, 1.234]);
    assert!(!step.fallback && step.outcome == Outcome::Filtered);
    assert!(step.estimate.iter().all(|v| v.is_finite()));
    let before = step.estimate;
    let step = est.update([f64::NAN, 0.0], &[0.01, 0.0]);
    assert!(step.fallback);
    assert_eq!(
        step.outcome,
        Outcome::FilterFailed(FilterFailure::NonFinite)
    );
    assert_eq!(step.estimate, before);
    // observe_known holds the truth.
    est.observe_known([0.0, 0.0], &[1.0, 0.5], [0.8, 0.4, 0.2]);
    assert_eq!(est.ekf().state(), [0.8, 0.4, 0.2]);
    assert!((est.ekf().covariance()[(0, 0)] - 0.01).abs() < 1e-15);
}

fn ekf_run(startup: Startup, seed: u64) -> (recede::sim::RunOutput, f64) {
    let mut s = Scenario::builtin("seed").unwrap();
    s.estimator.kind = EstimatorKind::Ekf;
    s.estimator.startup = startup;
    s.validate().unwrap();
    let out = run(
        &s,
        &mut s.noise_source(seed).unwrap(),
        &LoopSettings::default(),
    )
    .unwrap();
    let worst = out
        .steps
        .iter()
        .filter(|st| st.estimator.is_some())
        .map(|st| (st.estimate[0] - st.truth[0]).hypot(st.estimate[1] - st.truth[1]))
        .fold(0.0, f64::max);
    (out, worst)
}

#[test]
fn in_the_seed_scenario_the_ekf_tracks_the_truth_to_a_few_cm() {
    // Seed 3 is among the harder ones (position RMSE 3.3 cm with the seed start-up).
    for seed in [1, 3] {
        for startup in [Startup::Seed, Startup::Growing] {
            let (out, worst) = ekf_run(startup, seed);
            let sum = &out.summary;
            let case = format!("seed {seed}, {startup:?} start-up");
            assert_eq!(sum.estimator_fallbacks, 0, "{case}");
            assert!(
                sum.rmse[0] < 0.04 && sum.rmse[1] < 0.04,
                "{case}: {:?}",
                sum.rmse
            );
            assert!(sum.rmse[2] < 0.05, "{case}: {:?}", sum.rmse);
            assert!(worst < 0.08, "{case}: worst position error {worst}");
            assert!(sum.final_truth_distance < 0.06, "{case}: {sum:?}");
            assert!(out.steps.iter().all(|st| st
                .estimator
                .as_ref()
                .is_none_or(|e| e.status == Outcome::Filtered)));
        }
    }
}
