//! The built-in models' hand-written derivatives against automatic differentiation of their
//! `rhs` and against central finite differences, at random points.

mod common;

use common::ad;
use nalgebra::SVector;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Uniform};
use recede::model::{Bicycle, Dynamics, RhsDerivatives, Unicycle, UnicycleDynamic};

/// Central finite differences of `f` (Jacobians) and of the `w`-weighted AD gradient
/// (Hessian), independent of the hand-written code.
fn finite_differences<M: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
    model: &M,
    x: &[f64; NX],
    u: &[f64; NU],
    w: &[f64; NX],
) -> RhsDerivatives<NX, NU> {
    let h = 1e-6;
    let mut out = ad(model, x, u, w);
    let lag_grad = |x: &[f64; NX], u: &[f64; NU]| {
        let d = ad(model, x, u, w);
        let w = SVector::<f64, NX>::from(*w);
        (d.fx.transpose() * w, d.fu.transpose() * w)
    };
    for j in 0..NX {
        let (mut xp, mut xm) = (*x, *x);
        xp[j] += h;
        xm[j] -= h;
        let (fp, fm) = (model.rhs(&xp, u), model.rhs(&xm, u));
        for i in 0..NX {
            out.fx[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
        let ((gxp, gup), (gxm, gum)) = (lag_grad(&xp, u), lag_grad(&xm, u));
        out.hxx.set_column(j, &((gxp - gxm) / (2.0 * h)));
        out.hux.set_column(j, &((gup - gum) / (2.0 * h)));
    }
    for j in 0..NU {
        let (mut up, mut um) = (*u, *u);
        up[j] += h;
        um[j] -= h;
        let (fp, fm) = (model.rhs(x, &up), model.rhs(x, &um));
        for i in 0..NX {
            out.fu[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
        let ((_, gup), (_, gum)) = (lag_grad(x, &up), lag_grad(x, &um));
        out.huu.set_column(j, &((gup - gum) / (2.0 * h)));
    }
    out
}

fn max_diff<const NX: usize, const NU: usize>(
    a: &RhsDerivatives<NX, NU>,
    b: &RhsDerivatives<NX, NU>,
) -> f64 {
    [
        (a.f - b.f).amax(),
        (a.fx - b.fx).amax(),
        (a.fu - b.fu).amax(),
        (a.hxx - b.hxx).amax(),
        (a.hux - b.hux).amax(),
        (a.huu - b.huu).amax(),
    ]
    .into_iter()
    .fold(0.0, f64::max)
}

/// Hand derivatives == AD to 1e-12 and == finite differences to 1e-6 at 200 random points
/// drawn from `lo..hi` (states, then controls, then weights).
fn check_model<M: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
    model: &M,
    x_range: [(f64, f64); NX],
    u_range: [(f64, f64); NU],
) {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut draw = |lo: f64, hi: f64| Uniform::new(lo, hi).unwrap().sample(&mut rng);
    for _ in 0..200 {
        let x: [f64; NX] = std::array::from_fn(|i| draw(x_range[i].0, x_range[i].1));
        let u: [f64; NU] = std::array::from_fn(|i| draw(u_range[i].0, u_range[i].1));
        let w: [f64; NX] = std::array::from_fn(|_| draw(-2.0, 2.0));
        let hand = model
            .rhs_derivatives(&x, &u, &w)
            .expect("the model has hand derivatives");
        let auto = ad(model, &x, &u, &w);
        let f = model.rhs(&x, &u);
        assert!(
            (hand.f - SVector::from(f)).amax() < 1e-14,
            "f at {x:?} {u:?}"
        );
        let d = max_diff(&hand, &auto);
        assert!(
            d < 1e-12,
            "hand vs AD at x={x:?} u={u:?}: {d:e}\n{hand:?}\n{auto:?}"
        );
        let fd = finite_differences(model, &x, &u, &w);
        let d = max_diff(&hand, &fd);
        assert!(
            d < 1e-6,
            "hand vs finite differences at x={x:?} u={u:?}: {d:e}"
        );
    }
}

#[test]
fn unicycle_hand_derivatives_match_ad_and_finite_differences() {
    check_model(
        &Unicycle,
        [(-4.0, 4.0), (-4.0, 4.0), (-3.5, 3.5)],
        [(-1.0, 1.0), (-1.0, 1.0)],
    );
}

#[test]
fn bicycle_hand_derivatives_match_ad_and_finite_differences() {
    check_model(
        &Bicycle::new(0.37),
        [(-4.0, 4.0), (-4.0, 4.0), (-3.5, 3.5), (-0.6, 0.6)],
        [(-1.0, 1.0), (-1.0, 1.0)],
    );
}

#[test]
fn unicycle_dynamic_hand_derivatives_match_ad_and_finite_differences() {
    check_model(
        &UnicycleDynamic,
        [
            (-4.0, 4.0),
            (-4.0, 4.0),
            (-3.5, 3.5),
            (-1.0, 1.0),
            (-1.0, 1.0),
        ],
        [(-2.0, 2.0), (-2.0, 2.0)],
    );
}

#[test]
fn bicycle_rhs_is_the_kinematic_car() {
    // Straight ahead at heading pi/2 and a turn with delta = atan(L / R): yaw rate v / R.
    let car = Bicycle::new(0.5);
    let f = car.rhs(&[1.0, 2.0, std::f64::consts::FRAC_PI_2, 0.0], &[2.0, 0.3]);
    assert!(f[0].abs() < 1e-15 && (f[1] - 2.0).abs() < 1e-15);
    assert_eq!([f[2], f[3]], [0.0, 0.3]);
    let radius: f64 = 1.25;
    let f = car.rhs(&[0.0, 0.0, 0.0, (0.5 / radius).atan()], &[0.8, 0.0]);
    assert!((f[2] - 0.8 / radius).abs() < 1e-15);
}

#[test]
fn declared_names_and_poses() {
    assert_eq!(
        Bicycle::default().state_names(),
        ["px", "py", "theta", "delta"]
    );
    assert_eq!(Bicycle::default().control_names(), ["v", "delta_rate"]);
    assert_eq!(
        Dynamics::<4, 2>::angle_states(&Bicycle::default()),
        [false, false, true, false]
    );
    assert_eq!(
        UnicycleDynamic.state_names(),
        ["px", "py", "theta", "v", "omega"]
    );
    assert_eq!(UnicycleDynamic.control_names(), ["a", "alpha"]);
    assert_eq!(
        UnicycleDynamic.angle_states(),
        [false, false, true, false, false]
    );
    for pose in [
        Bicycle::default().planar_pose(),
        UnicycleDynamic.planar_pose(),
    ] {
        let p = pose.unwrap();
        assert_eq!((p.x, p.y, p.heading), (0, 1, Some(2)));
    }
}
