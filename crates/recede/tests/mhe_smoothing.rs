//! The smoothing arrival update (Rao, Rawlings & Mayne 2003) against an independent Kalman
//! filter: on a linear-Gaussian system without active bounds the MHE with
//! [`ArrivalCost::Smoothing`] (the previous window's smoothed estimate, less the
//! measurements counted twice) is the Kalman filter at every step, as the window grows and
//! slides, in both process-noise forms; and its prior differs from the uncorrected
//! [`ArrivalCost::Filtering`] one (whose mean is the smoothed estimate alone).

use nalgebra::Matrix2;
use recede::mhe::{ArrivalCost, Mhe, MovingHorizon};
use recede::ocp::{EstimationOcp, MheProblem};

#[path = "common/linear_gaussian.rs"]
mod linear_gaussian;
use linear_gaussian::*;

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
