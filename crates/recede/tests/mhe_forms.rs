//! The MHE problem's new forms: the pseudo-Huber loss (hand-written and automatic
//! derivatives agree, finite differences confirm them, and one gross outlier no longer
//! drags the estimate), additive process noise (the model's hand-written derivatives carry
//! over), and bad settings named.

use nalgebra::SMatrix;
use recede::mhe::{ArrivalCost, MovingHorizon};
use recede::model::{
    Discretized, Dynamics, Integrator, Measurement, OutputSink, RangeBearing, Scalar, Unicycle,
};
use recede::ocp::{CostDerivatives, Loss, MheProblem, Ocp};
use recede::solver::SolverSettings;

/// The range-bearing sensor without its hand-written derivatives: the problem falls back
/// to automatic differentiation.
struct AutoRangeBearing(RangeBearing);

impl Measurement<3> for AutoRangeBearing {
    fn outputs(&self) -> usize {
        2
    }
    fn measure_into<S: Scalar>(&self, x: &[S; 3], y: &mut [S]) {
        self.0.measure_into(x, y)
    }
    fn measure_derivatives(&self, _x: &[f64; 3], _sink: &mut OutputSink<'_, 3>) -> bool {
        false
    }
    fn angle_outputs(&self, out: &mut [bool]) {
        Measurement::<3>::angle_outputs(&self.0, out)
    }
}

const Y: [f64; 8] = [1.0, 0.5, 1.2, 0.62, 3.0, 0.7, 1.5, -2.9];
const U: [[f64; 2]; 3] = [[0.3, 0.1], [0.35, -0.2], [0.3, 0.0]];
const HUBER: [Loss; 2] = [
    Loss::PseudoHuber { delta: 1.5 },
    Loss::PseudoHuber { delta: 0.8 },
];

fn problem<H: Measurement<3>>(sensor: H) -> MheProblem<Discretized<Unicycle>, H, 3, 2> {
    let model = Discretized::new(Unicycle, 0.1, Integrator::Euler);
    let mut p = MheProblem::new(model, sensor, &[40.0, 90.0], [25.0, 16.0]).unwrap();
    p.set_window(&Y, &[true; 8], &U).unwrap();
    p.set_losses(&HUBER).unwrap();
    p.arrival = Some(([0.8, 0.4, 0.5], [4.0, 4.0, 1.0]));
    p
}

#[test]
fn huber_derivatives_from_the_sensor_match_automatic_differentiation_and_differences() {
    let hand = problem(RangeBearing::default());
    let auto = problem(AutoRangeBearing(RangeBearing::default()));
    for (k, x) in [
        (0, [0.85, 0.45, 0.4]),
        (2, [2.7, 1.9, -0.3]),
        (1, [1.0, 0.75, 2.0]),
    ] {
        let u = [0.31, 0.05];
        let mut a = CostDerivatives::<3, 2>::default();
        let mut b = CostDerivatives::<3, 2>::default();
        assert!(hand.stage_cost_derivatives(k, &x, &u, &mut a));
        assert!(auto.stage_cost_derivatives(k, &x, &u, &mut b));
        assert!((a.value - b.value).abs() < 1e-10 * (1.0 + a.value.abs()));
        assert!(
            (a.grad_x - b.grad_x).amax() < 1e-8,
            "{} vs {}",
            a.grad_x,
            b.grad_x
        );
        assert!((a.hessian.xx - b.hessian.xx).amax() < 1e-7);
        assert_eq!(a.value, hand.stage_cost(k, &x, &u));
        // Central differences of the value.
        let h = 1e-6;
        for i in 0..3 {
            let (mut xp, mut xm) = (x, x);
            xp[i] += h;
            xm[i] -= h;
            let fd = (hand.stage_cost(k, &xp, &u) - hand.stage_cost(k, &xm, &u)) / (2.0 * h);
            assert!(
                (fd - a.grad_x[i]).abs() < 1e-5 * (1.0 + fd.abs()),
                "k {k} i {i}: {fd} vs {}",
                a.grad_x[i]
            );
            let mut gp = CostDerivatives::<3, 2>::default();
            let mut gm = CostDerivatives::<3, 2>::default();
            hand.stage_cost_derivatives(k, &xp, &u, &mut gp);
            hand.stage_cost_derivatives(k, &xm, &u, &mut gm);
            let col = (gp.grad_x - gm.grad_x) / (2.0 * h);
            assert!((col - a.hessian.xx.column(i)).amax() < 1e-4 * (1.0 + col.amax()));
        }
    }
}

/// A constant-velocity point observed in position.
struct Drift;

impl Dynamics<2, 1> for Drift {
    fn rhs<S: Scalar>(&self, x: &[S; 2], u: &[S; 1]) -> [S; 2] {
        [x[1], u[0]]
    }
}

struct Position;

impl Measurement<2> for Position {
    fn outputs(&self) -> usize {
        1
    }
    fn measure_into<S: Scalar>(&self, x: &[S; 2], y: &mut [S]) {
        y[0] = x[0];
    }
}

/// The final-state error of an MHE over a window with one gross outlier.
fn error_with_outlier(loss: Loss) -> f64 {
    let model = Discretized::new(Drift, 0.1, Integrator::Euler);
    let r_std = 0.01;
    let mut p = MheProblem::new(model, Position, &[1.0 / (r_std * r_std)], [1.0 / 0.01]).unwrap();
    p.set_losses(&[loss]).unwrap();
    let mut mhe = MovingHorizon::new(p, 20, [0.0, 1.0], SolverSettings::default()).unwrap();
    mhe.set_arrival_cost(ArrivalCost::Kalman {
        mean: [0.0, 1.0],
        covariance: SMatrix::identity() * 0.01,
    })
    .unwrap();
    let mut x = [0.0, 1.0];
    let mut last = [0.0; 2];
    for k in 0..=20 {
        if k > 0 {
            x = [x[0] + 0.1 * x[1], x[1]];
        }
        let noise = r_std * ((k as f64 * 1.7).sin() * 0.8);
        let outlier = if k == 15 { 2.0 } else { 0.0 };
        let y = [x[0] + noise + outlier];
        if k == 0 {
            mhe.push_first(&y).unwrap();
        } else {
            mhe.push([0.0], &y).unwrap();
        }
        let step = mhe.solve(None);
        assert!(!step.fallback);
        last = step.estimate;
    }
    ((last[0] - x[0]).powi(2) + (last[1] - x[1]).powi(2)).sqrt()
}

#[test]
fn the_pseudo_huber_loss_resists_a_gross_outlier() {
    let quadratic = error_with_outlier(Loss::Quadratic);
    let huber = error_with_outlier(Loss::PseudoHuber { delta: 2.0 });
    assert!(
        quadratic > 0.1,
        "the outlier drags the quadratic MHE: {quadratic}"
    );
    assert!(
        huber < 0.2 * quadratic,
        "huber {huber} vs quadratic {quadratic}"
    );
}

#[test]
fn additive_noise_keeps_the_models_hand_written_derivatives() {
    let model = Discretized::new(Unicycle, 0.1, Integrator::Euler);
    let mut p = MheProblem::new_additive(
        model,
        RangeBearing::default(),
        &[40.0, 90.0],
        SMatrix::<f64, 3, 3>::new(1e4, 1e3, 0.0, 1e3, 1e4, 0.0, 0.0, 0.0, 1e3),
    )
    .unwrap();
    p.set_window(&Y, &[true; 8], &U).unwrap();
    let (x, w, lam) = ([0.9, 0.4, 0.3], [0.01, -0.02, 0.005], [0.3, -1.2, 0.7]);
    let d = p
        .dynamics_derivatives(1, &x, &w, &lam)
        .expect("the unicycle has them");
    let f = p.dynamics(1, &x, &w);
    let expected = model.step(&x, &U[1]);
    for i in 0..3 {
        assert!((f[i] - expected[i] - w[i]).abs() < 1e-15);
        assert!((d.f[i] - f[i]).abs() < 1e-15);
    }
    assert_eq!(d.b, SMatrix::<f64, 3, 3>::identity());
    let h = 1e-7;
    for j in 0..3 {
        let (mut xp, mut xm) = (x, x);
        xp[j] += h;
        xm[j] -= h;
        let (fp, fm) = (p.dynamics(1, &xp, &w), p.dynamics(1, &xm, &w));
        for i in 0..3 {
            assert!((d.a[(i, j)] - (fp[i] - fm[i]) / (2.0 * h)).abs() < 1e-7);
        }
    }
    // A dense process weight enters the input Hessian as given (times 2).
    let mut out = CostDerivatives::<3, 3>::default();
    assert!(p.stage_cost_derivatives(1, &x, &w, &mut out));
    assert!((out.hessian.uu - p.input_weight() * 2.0).amax() < 1e-9);
    assert!((out.value - p.stage_cost(1, &x, &w)).abs() < 1e-9 * out.value.abs());
}

#[test]
fn bad_settings_are_named() {
    let mut p = problem(RangeBearing::default());
    let err = p
        .set_losses(&[Loss::Quadratic, Loss::PseudoHuber { delta: -1.0 }])
        .unwrap_err();
    assert!(err.to_string().contains("huber_delta[1]"), "{err}");
    assert!(p.set_losses(&[Loss::Quadratic]).is_err());
    let model = Discretized::new(Unicycle, 0.1, Integrator::Euler);
    let asym = SMatrix::<f64, 3, 3>::new(1.0, 2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
    let err =
        MheProblem::new_additive(model, RangeBearing::default(), &[1.0, 1.0], asym).unwrap_err();
    assert!(err.to_string().contains("process_weight"), "{err}");
}
