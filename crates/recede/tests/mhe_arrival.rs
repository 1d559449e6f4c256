//! The propagated arrival cost and the start-up window, against an independent Kalman
//! filter: on a linear-Gaussian system without active bounds the MHE with the
//! [`ArrivalCost::Kalman`] prior is the Kalman filter at every step, from the first
//! measurement on, in both process-noise forms; the [`ArrivalCost::Filtering`] covariance
//! is the filter's predicted covariance at the window's first state.

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
use recede::mhe::{ArrivalCost, Mhe, MovingHorizon};
use recede::ocp::{EstimationOcp, MheProblem};

#[path = "common/linear_gaussian.rs"]
mod linear_gaussian;
use linear_gaussian::*;

#[test]
fn kalman_arrival_with_actuator_noise_is_the_kalman_filter_from_the_first_measurement() {
    let ocp = EstimationOcp::new(
        model(),
        Linear2,
        &measurement_weight(),
        [1.0 / (Q_STD * Q_STD)],
    )
    .unwrap();
    let mut mhe = Mhe::new(ocp, WINDOW, PRIOR, settings()).unwrap();
    mhe.set_arrival_cost(ArrivalCost::Kalman {
        mean: PRIOR,
        covariance: p0(),
    })
    .unwrap();
    compare(mhe, b() * b().transpose() * (Q_STD * Q_STD));
}

#[test]
fn kalman_arrival_with_dense_additive_noise_is_the_kalman_filter() {
    let q = Matrix2::new(0.004, 0.001, 0.001, 0.002);
    let ocp = MheProblem::new_additive(
        model(),
        Linear2,
        &measurement_weight(),
        q.try_inverse().unwrap(),
    )
    .unwrap();
    let mut mhe = MovingHorizon::new(ocp, WINDOW, PRIOR, settings()).unwrap();
    mhe.set_arrival_cost(ArrivalCost::Kalman {
        mean: PRIOR,
        covariance: p0(),
    })
    .unwrap();
    compare(mhe, q);
}

#[test]
fn filtering_covariance_is_the_predicted_covariance_at_the_window_start() {
    let q = Matrix2::new(0.004, 0.0, 0.0, 0.002);
    let ocp = MheProblem::new_additive(
        model(),
        Linear2,
        &measurement_weight(),
        q.try_inverse().unwrap(),
    )
    .unwrap();
    let mut mhe = MovingHorizon::new(ocp, WINDOW, PRIOR, settings()).unwrap();
    mhe.set_arrival_cost(ArrivalCost::Filtering {
        mean: PRIOR,
        covariance: p0(),
    })
    .unwrap();
    // The reference: the Kalman filter's predicted covariances (linear, so independent of
    // the linearisation point).
    let mut kf = Kalman {
        x: Vector2::from(PRIOR),
        p: p0(),
        q,
    };
    let (ys, us) = data(15);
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
        assert!(!mhe.solve(None).fallback);
        let first = k.saturating_sub(WINDOW);
        let p = mhe.arrival_covariance().unwrap();
        assert!(
            (p - predicted[first]).amax() < 1e-12,
            "step {k}: {p} vs {}",
            predicted[first]
        );
    }
}

#[test]
fn the_first_measurement_alone_gives_the_posterior_mean() {
    // Prior plus one measurement, through the fixed diagonal weight: the estimate is the
    // Kalman update of the prior, and the measurement is used.
    let ocp = EstimationOcp::new(model(), Linear2, &measurement_weight(), [25.0]).unwrap();
    let mut mhe = Mhe::new(ocp, WINDOW, PRIOR, settings()).unwrap();
    let var = [0.5, 0.3];
    mhe.set_prior(PRIOR, var.map(|v| 1.0 / v));
    let y = [0.9, 0.4];
    mhe.push_first(&y).unwrap();
    let step = mhe.solve(None);
    assert!(!step.fallback, "{:?}", step.info.status);
    assert!(step.info.status.is_usable());
    let mut kf = Kalman {
        x: Vector2::from(PRIOR),
        p: SMatrix::from_diagonal(&SVector::from(var)),
        q: Matrix2::zeros(),
    };
    kf.update(&y);
    for i in 0..2 {
        assert!(
            (step.estimate[i] - kf.x[i]).abs() < 1e-8,
            "{:?} vs {}",
            step.estimate,
            kf.x
        );
    }
    assert_eq!(mhe.trajectory().len(), 1);
    // The next measurement grows the window from that solution.
    mhe.push([0.1], &[1.0, 0.5]).unwrap();
    assert!(!mhe.solve(None).fallback);
    assert_eq!(mhe.trajectory().len(), 2);
}

#[test]
fn a_covariance_that_is_not_positive_definite_is_refused() {
    let ocp = EstimationOcp::new(model(), Linear2, &measurement_weight(), [25.0]).unwrap();
    let mut mhe = Mhe::new(ocp, WINDOW, PRIOR, settings()).unwrap();
    let err = mhe
        .set_arrival_cost(ArrivalCost::Filtering {
            mean: PRIOR,
            covariance: Matrix2::new(1.0, 2.0, 2.0, 1.0),
        })
        .unwrap_err();
    assert!(err.to_string().contains("prior_covariance"), "{err}");
    assert!(mhe.arrival_covariance().is_none());
}
