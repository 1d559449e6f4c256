//! Haseltine & Rawlings (2005) example 1 as a regression test (the full study is
//! `examples/reactor.rs`): from a poor prior the bounded MHE with the propagated arrival
//! cost finds the true state and keeps pA >= 0; the seed's fixed arrival weight does not
//! recover; the EKF goes negative.

use nalgebra::SMatrix;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use recede::ekf::ExtendedKalman;
use recede::mhe::{ArrivalCost, MovingHorizon};
use recede::model::{Measurement, Scalar, StepModel};
use recede::ocp::{Bounds, MheProblem};
use recede::solver::SolverSettings;

const K: f64 = 0.16;
const DT: f64 = 0.1;
const R: f64 = 0.01;
const Q: f64 = 1e-6;

struct Reactor;

impl StepModel<2, 0> for Reactor {
    fn step<S: Scalar>(&self, x: &[S; 2], _u: &[S; 0]) -> [S; 2] {
        let pa = x[0] / (x[0] * (2.0 * K * DT) + 1.0);
        [pa, x[1] + (x[0] - pa) * 0.5]
    }
}

struct Pressure;

impl Measurement<2> for Pressure {
    fn outputs(&self) -> usize {
        1
    }
    fn measure_into<S: Scalar>(&self, x: &[S; 2], y: &mut [S]) {
        y[0] = x[0] + x[1];
    }
}

struct Outcome {
    /// RMS error over t in [10, 30].
    rms_late: f64,
    min_pa: f64,
    ekf_min_pa: f64,
}

fn run(seed: u64, arrival: ArrivalCost<2>) -> Outcome {
    let prior = [0.1, 4.5];
    let mut p =
        MheProblem::new_additive(Reactor, Pressure, &[1.0 / R], SMatrix::identity() / Q).unwrap();
    p.state_bounds = Bounds::new([0.0, 0.0], [f64::INFINITY; 2]);
    let mut mhe = MovingHorizon::new(p, 10, prior, SolverSettings::default()).unwrap();
    mhe.set_arrival_cost(arrival).unwrap();
    let mut ekf =
        ExtendedKalman::new(Reactor, Pressure, prior, [36.0; 2], [], &[R.sqrt()]).unwrap();
    ekf.set_process_noise(SMatrix::identity() * Q).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (wn, vn) = (
        Normal::new(0.0, Q.sqrt()).unwrap(),
        Normal::new(0.0, R.sqrt()).unwrap(),
    );
    let mut x = [3.0, 1.0];
    let (mut sq, mut count) = (0.0, 0);
    let (mut min_pa, mut ekf_min_pa) = (f64::INFINITY, f64::INFINITY);
    for k in 0..=300 {
        if k > 0 {
            let n = Reactor.step(&x, &[]);
            x = [n[0] + wn.sample(&mut rng), n[1] + wn.sample(&mut rng)];
        }
        let y = [x[0] + x[1] + vn.sample(&mut rng)];
        if k == 0 {
            mhe.push_first(&y).unwrap();
        } else {
            mhe.push([], &y).unwrap();
            ekf.predict(&[]).unwrap();
        }
        ekf.update(&y).unwrap();
        let e = mhe.solve(None).estimate;
        min_pa = min_pa.min(e[0]);
        ekf_min_pa = ekf_min_pa.min(ekf.state()[0]);
        if k >= 100 {
            sq += (e[0] - x[0]).powi(2) + (e[1] - x[1]).powi(2);
            count += 1;
        }
    }
    Outcome {
        rms_late: (sq / count as f64).sqrt(),
        min_pa,
        ekf_min_pa,
    }
}

#[test]
fn the_propagated_arrival_cost_recovers_from_a_poor_prior_and_the_ekf_does_not() {
    let p0 = SMatrix::<f64, 2, 2>::identity() * 36.0;
    for seed in [1, 2, 3] {
        for arrival in [
            ArrivalCost::Filtering {
                mean: [0.1, 4.5],
                covariance: p0,
            },
            ArrivalCost::Kalman {
                mean: [0.1, 4.5],
                covariance: p0,
            },
        ] {
            let o = run(seed, arrival);
            assert!(
                o.rms_late < 0.05,
                "seed {seed}: rms over [10, 30] = {}",
                o.rms_late
            );
            assert!(o.min_pa >= 0.0, "seed {seed}: pA estimate {}", o.min_pa);
            assert!(
                o.ekf_min_pa < -0.5,
                "seed {seed}: EKF min pA {}",
                o.ekf_min_pa
            );
        }
        let fixed = run(
            seed,
            ArrivalCost::Fixed {
                mean: [0.1, 4.5],
                weight: [1.0 / 36.0; 2],
            },
        );
        assert!(
            fixed.rms_late > 0.2,
            "seed {seed}: fixed weight {}",
            fixed.rms_late
        );
    }
}
