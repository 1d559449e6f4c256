//! Models written as equations against the same models written in Rust: values and
//! automatic derivatives at random points, closed-loop MPC trajectories, sensors, discrete
//! maps, the tape's simplifications, and every error class.

mod common;

use common::ad;
use nalgebra::{Const, SMatrix, U1};
use num_dual::Dual2SVec64;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Uniform};
use recede::model::equations::{
    EquationDynamics, EquationError, EquationMap, EquationMeasurement, EquationModel,
    EquationModelSpec, EquationOutputSpec, EquationOutputs, Equations, PoseSpec,
};
use recede::model::{
    measure, Discretized, Dynamics, Integrator, Measurement, RangeBearing, RhsDerivatives, Scalar,
    StepModel, Unicycle,
};
use recede::mpc::Mpc;
use recede::ocp::{Bounds, TrackingOcp};
use recede::solver::SolverSettings;

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn unicycle_spec() -> EquationModelSpec {
    EquationModelSpec {
        states: names(&["px", "py", "theta"]),
        controls: names(&["v", "omega"]),
        parameters: vec![],
        equations: Equations::Rhs(names(&["v*cos(theta)", "v*sin(theta)", "omega"])),
        angles: names(&["theta"]),
        pose: Some(PoseSpec {
            x: "px".into(),
            y: "py".into(),
            heading: Some("theta".into()),
        }),
    }
}

/// The acados getting-started pendulum on a cart, in Rust.
struct Pendulum;

const CART_M: f64 = 1.0;
const POLE_M: f64 = 0.1;
const G: f64 = 9.81;
const POLE_L: f64 = 0.8;

impl Dynamics<4, 1> for Pendulum {
    fn rhs<S: Scalar>(&self, x: &[S; 4], u: &[S; 1]) -> [S; 4] {
        let (s, c) = x[1].sin_cos();
        let w2 = x[3] * x[3];
        let den = -(c * c) * POLE_M + (CART_M + POLE_M);
        [
            x[2],
            x[3],
            (-(s * w2) * (POLE_M * POLE_L) + c * s * (POLE_M * G) + u[0]) / den,
            (-(c * s * w2) * (POLE_M * POLE_L) + u[0] * c + s * ((CART_M + POLE_M) * G))
                / (den * POLE_L),
        ]
    }
}

fn pendulum_spec() -> EquationModelSpec {
    EquationModelSpec {
        states: names(&["x", "theta", "v", "omega"]),
        controls: names(&["F"]),
        parameters: vec![
            ("M".into(), CART_M),
            ("m".into(), POLE_M),
            ("g".into(), G),
            ("l".into(), POLE_L),
        ],
        equations: Equations::Rhs(names(&[
            "v",
            "omega",
            "(-m*l*sin(theta)*omega^2 + m*g*cos(theta)*sin(theta) + F) / (M + m - m*cos(theta)^2)",
            "(-m*l*cos(theta)*sin(theta)*omega^2 + F*cos(theta) + (M + m)*g*sin(theta)) \
             / (l*(M + m - m*cos(theta)^2))",
        ])),
        angles: names(&["theta"]),
        pose: None,
    }
}

fn max_diff<const NX: usize, const NU: usize>(
    a: &RhsDerivatives<NX, NU>,
    b: &RhsDerivatives<NX, NU>,
) -> f64 {
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1.0);
    let mut worst = 0.0_f64;
    for (p, q) in [
        (a.f.as_slice(), b.f.as_slice()),
        (a.fx.as_slice(), b.fx.as_slice()),
        (a.fu.as_slice(), b.fu.as_slice()),
        (a.hxx.as_slice(), b.hxx.as_slice()),
        (a.hux.as_slice(), b.hux.as_slice()),
        (a.huu.as_slice(), b.huu.as_slice()),
    ] {
        for (x, y) in p.iter().zip(q) {
            worst = worst.max(rel(*x, *y));
        }
    }
    worst
}

/// Equation model and Rust model agree in value, Jacobians and weighted Hessians (all by
/// AD of `rhs`) to 1e-12 at 300 random points.
fn agree<A: Dynamics<NX, NU>, B: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
    eq: &A,
    rust: &B,
    x_range: [(f64, f64); NX],
    u_range: [(f64, f64); NU],
) {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut draw = |lo: f64, hi: f64| Uniform::new(lo, hi).unwrap().sample(&mut rng);
    for _ in 0..300 {
        let x: [f64; NX] = std::array::from_fn(|i| draw(x_range[i].0, x_range[i].1));
        let u: [f64; NU] = std::array::from_fn(|i| draw(u_range[i].0, u_range[i].1));
        let w: [f64; NX] = std::array::from_fn(|_| draw(-2.0, 2.0));
        let d = max_diff(&ad(eq, &x, &u, &w), &ad(rust, &x, &u, &w));
        assert!(d <= 1e-12, "at x={x:?} u={u:?}: {d:e}");
        let (fe, fr) = (eq.rhs(&x, &u), rust.rhs(&x, &u));
        for i in 0..NX {
            assert!((fe[i] - fr[i]).abs() <= 1e-12 * fr[i].abs().max(1.0));
        }
    }
}

#[test]
fn unicycle_equations_match_the_builtin_rhs_and_its_derivatives() {
    let eq = EquationDynamics::<3, 2>::new(&unicycle_spec()).unwrap();
    agree(
        &eq,
        &Unicycle,
        [(-4.0, 4.0), (-4.0, 4.0), (-3.5, 3.5)],
        [(-1.0, 1.0), (-1.0, 1.0)],
    );
    assert_eq!(eq.angle_states(), Unicycle.angle_states());
    assert_eq!(eq.state_names(), Unicycle.state_names());
    assert_eq!(eq.control_names(), Unicycle.control_names());
    assert_eq!(eq.planar_pose(), Unicycle.planar_pose());
}

#[test]
fn pendulum_equations_match_the_same_model_in_rust() {
    let eq = EquationDynamics::<4, 1>::new(&pendulum_spec()).unwrap();
    agree(
        &eq,
        &Pendulum,
        [(-2.0, 2.0), (-3.5, 3.5), (-2.0, 2.0), (-4.0, 4.0)],
        [(-20.0, 20.0)],
    );
    assert_eq!(eq.angle_states(), [false, true, false, false]);
    // Parameters fold (m*l, m*g, M + m, (M + m)*g are constants), omega^2 and the
    // denominator are computed once, and sin(theta), cos(theta) are one SinCos: 21
    // instructions remain, one per distinct operation on a state or the input.
    let tape = eq.model().tape();
    assert_eq!(tape.len(), 21);
}

/// The seed MPC (T = 0.1, N = 30, Euler, Q = diag(1, 5, 0.5), R = diag(0.05, 0.05), speed
/// and turn-rate bounds) driving the robot from [0.3, 0.2, 0] for 50 steps.
fn seed_loop<M: Dynamics<3, 2> + Clone>(model: M) -> Vec<([f64; 3], [f64; 2])> {
    seed_loop_of(Discretized::new(model, 0.1, Integrator::Euler))
}

/// [`seed_loop`] over a discrete model `d` (the plant and the MPC's model).
fn seed_loop_of<F: StepModel<3, 2> + Clone>(d: F) -> Vec<([f64; 3], [f64; 2])> {
    let mut ocp = TrackingOcp::new(
        d.clone(),
        30,
        [3.5, 3.5, 0.0],
        [0.0; 2],
        [1.0, 5.0, 0.5],
        [0.05, 0.05],
    );
    ocp.state_bounds = Bounds::new([-4.0, -4.0, f64::NEG_INFINITY], [4.0, 4.0, f64::INFINITY]);
    let w = std::f64::consts::FRAC_PI_4;
    ocp.control_bounds = Bounds::new([-0.6, -w], [0.6, w]);
    let mut mpc = Mpc::new(ocp, SolverSettings::default()).unwrap();
    let mut x = [0.3, 0.2, 0.0];
    let mut out = Vec::new();
    for _ in 0..50 {
        let step = mpc.step(x);
        assert!(step.info.status.is_usable(), "{:?}", step.info);
        out.push((x, step.control));
        x = d.step(&x, &step.control);
    }
    out
}

/// The largest difference between two loops' states and controls, checked `<= 1e-9` at
/// every step.
fn loop_difference(a: &[([f64; 3], [f64; 2])], b: &[([f64; 3], [f64; 2])]) -> f64 {
    assert_eq!(a.len(), b.len());
    let mut worst = 0.0_f64;
    for (k, ((xa, ua), (xb, ub))) in a.iter().zip(b).enumerate() {
        for i in 0..3 {
            worst = worst.max((xa[i] - xb[i]).abs());
        }
        for i in 0..2 {
            worst = worst.max((ua[i] - ub[i]).abs());
        }
        assert!(worst <= 1e-9, "step {k}: {xa:?} {ua:?} vs {xb:?} {ub:?}");
    }
    // The loop goes somewhere: the robot has moved well towards the goal.
    let last = a.last().unwrap().0;
    assert!(last[0] > 1.5 && last[1] > 1.5, "{last:?}");
    worst
}

#[test]
fn unicycle_equations_give_the_builtin_closed_loop_trajectory() {
    let eq = EquationDynamics::<3, 2>::new(&unicycle_spec()).unwrap();
    let worst = loop_difference(&seed_loop(eq), &seed_loop(Unicycle));
    eprintln!("equation vs built-in unicycle over 50 steps: max diff {worst:.1e}");
}

/// The seed's unicycle as its Euler map over `T = 0.1`, written as `next` equations.
fn unicycle_map_spec() -> EquationModelSpec {
    EquationModelSpec {
        equations: Equations::Next(names(&[
            "px + v*cos(theta)*T",
            "py + v*sin(theta)*T",
            "theta + omega*T",
        ])),
        parameters: vec![("T".into(), 0.1)],
        ..unicycle_spec()
    }
}

#[test]
fn the_unicycle_as_a_next_map_gives_the_builtin_euler_closed_loop_trajectory() {
    let map = EquationMap::<3, 2>::new(&unicycle_map_spec()).unwrap();
    // The map carries the names, the angle and the pose the loop and the records read.
    assert_eq!(StepModel::angle_states(&map), [false, false, true]);
    assert_eq!(StepModel::state_names(&map), ["px", "py", "theta"]);
    assert_eq!(StepModel::control_names(&map), ["v", "omega"]);
    assert_eq!(
        StepModel::planar_pose(&map),
        Some(recede::model::PlanarPose {
            x: 0,
            y: 1,
            heading: Some(2)
        })
    );
    // The MPC over the map (no hand-written derivatives: dual numbers through the tape)
    // against the built-in unicycle (hand-written derivatives) with the Euler rule.
    let worst = loop_difference(&seed_loop_of(map), &seed_loop(Unicycle));
    eprintln!("next-equation vs built-in Euler unicycle over 50 steps: max diff {worst:.1e}");
}

/// The finite-horizon LQR of `x+ = A x + B u` with cost `sum_{k<N} x'Qx + u'Ru + x_N'Qf x_N`,
/// by the backward Riccati recursion: the gains `K_k` (`u_k = -K_k x_k`), `k = 0..N`.
fn riccati_gains(
    a: SMatrix<f64, 2, 2>,
    b: SMatrix<f64, 2, 1>,
    q: SMatrix<f64, 2, 2>,
    r: SMatrix<f64, 1, 1>,
    qf: SMatrix<f64, 2, 2>,
    n: usize,
) -> Vec<SMatrix<f64, 1, 2>> {
    let mut p = qf;
    let mut gains = vec![SMatrix::<f64, 1, 2>::zeros(); n];
    for k in (0..n).rev() {
        let s = r + b.transpose() * p * b;
        let kk = s.try_inverse().unwrap() * b.transpose() * p * a;
        p = q + a.transpose() * p * a - a.transpose() * p * b * kk;
        gains[k] = kk;
    }
    gains
}

#[test]
fn a_linear_next_map_through_the_mpc_is_the_riccati_solution() {
    // A sampled double integrator, exact over T = 0.1 for a constant acceleration.
    let t = 0.1;
    let spec = EquationModelSpec {
        states: names(&["p", "v"]),
        controls: names(&["acc"]),
        parameters: vec![("T".into(), t)],
        equations: Equations::Next(names(&["p + T*v + 0.5*T^2*acc", "v + T*acc"])),
        angles: vec![],
        pose: None,
    };
    let map = EquationMap::<2, 1>::new(&spec).unwrap();
    let (q, r, qf, n) = ([1.0, 0.5], [0.1], [2.0, 1.0], 15);
    let mut ocp = TrackingOcp::new(map.clone(), n, [0.0; 2], [0.0], q, r);
    ocp.terminal_weight = qf;
    let mut mpc = Mpc::new(ocp, SolverSettings::default()).unwrap();

    let a = SMatrix::<f64, 2, 2>::new(1.0, t, 0.0, 1.0);
    let b = SMatrix::<f64, 2, 1>::new(0.5 * t * t, t);
    let gains = riccati_gains(
        a,
        b,
        SMatrix::from_diagonal(&q.into()),
        SMatrix::from_diagonal(&r.into()),
        SMatrix::from_diagonal(&qf.into()),
        n,
    );
    // The map is the linear system.
    let (x, u) = ([0.7, -0.3], [2.0]);
    let lin = a * SMatrix::<f64, 2, 1>::from(x) + b * u[0];
    let next = map.step(&x, &u);
    assert!((next[0] - lin[0]).abs() < 1e-15 && (next[1] - lin[1]).abs() < 1e-15);

    // The first plan: the whole predicted trajectory is the LQR's.
    let mut x = [1.0, 0.5];
    let step = mpc.step(x);
    assert!(step.info.status.is_converged(), "{:?}", step.info);
    let (states, controls) = (mpc.predicted_states(), mpc.planned_controls());
    let mut xk = SMatrix::<f64, 2, 1>::from(x);
    let mut worst = 0.0_f64;
    for k in 0..n {
        let uk = -(gains[k] * xk)[0];
        worst = worst.max((controls[k][0] - uk).abs());
        xk = a * xk + b * uk;
        worst = worst.max((states[k + 1][0] - xk[0]).abs());
        worst = worst.max((states[k + 1][1] - xk[1]).abs());
    }
    assert!(worst < 1e-6, "plan vs Riccati: {worst:e}");
    // Receding horizon on the map itself: every step applies the first gain.
    for k in 0..20 {
        let step = mpc.step(x);
        assert!(step.info.status.is_converged(), "step {k}: {:?}", step.info);
        let want = -(gains[0] * SMatrix::<f64, 2, 1>::from(x))[0];
        assert!(
            (step.control[0] - want).abs() < 1e-6,
            "step {k}: {} vs {want}",
            step.control[0]
        );
        x = map.step(&x, &step.control);
    }
    // The stabilising gain brings it towards the origin.
    assert!(x[0].hypot(x[1]) < 1.0f64.hypot(0.5), "{x:?}");
    eprintln!("linear map: plan vs Riccati {worst:.1e}");
}

#[test]
fn range_bearing_as_equations_matches_the_builtin_sensor() {
    let spec = EquationOutputSpec {
        states: names(&["px", "py", "theta"]),
        parameters: vec![],
        outputs: names(&["sqrt(px^2 + py^2)", "atan2(py, px)"]),
        names: names(&["range", "bearing"]),
        angles: vec![false, true],
    };
    let eq = EquationMeasurement::<3>::new(&spec).unwrap();
    let rb = RangeBearing::default();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let dist = Uniform::new(-4.0, 4.0).unwrap();
    for _ in 0..200 {
        let x: [f64; 3] = std::array::from_fn(|_| dist.sample(&mut rng));
        let xd: [Dual2SVec64<3>; 3] =
            std::array::from_fn(|i| Dual2SVec64::from_re(x[i]).derivative(i));
        let (he, hr) = (measure(&eq, &xd), measure(&rb, &xd));
        for j in 0..2 {
            assert!((he[j].re - hr[j].re).abs() < 1e-12);
            let g =
                |d: &Dual2SVec64<3>| -> SMatrix<f64, 1, 3> { d.v1.unwrap_generic(U1, Const::<3>) };
            let h = |d: &Dual2SVec64<3>| -> SMatrix<f64, 3, 3> {
                d.v2.unwrap_generic(Const::<3>, Const::<3>)
            };
            assert!((g(&he[j]) - g(&hr[j])).amax() < 1e-12);
            assert!((h(&he[j]) - h(&hr[j])).amax() < 1e-12);
        }
    }
    let (mut ae, mut ar) = ([false; 2], [false; 2]);
    eq.angle_outputs(&mut ae);
    Measurement::<3>::angle_outputs(&rb, &mut ar);
    assert_eq!(ae, ar);
    assert_eq!(eq.output_names(), ["range", "bearing"]);
    // The run-time form: the same numbers through a slice.
    let outputs = EquationOutputs::new(&spec).unwrap();
    let mut y = [0.0; 2];
    outputs.outputs(&[3.0, 4.0, 0.0], &mut y);
    assert_eq!(y, [5.0, 4.0f64.atan2(3.0)]);
    assert_eq!(outputs.angle_outputs(), [false, true]);
}

#[test]
fn discrete_next_equations_are_the_euler_map() {
    let spec = EquationModelSpec {
        equations: Equations::Next(names(&[
            "px + T*v*cos(theta)",
            "py + T*v*sin(theta)",
            "theta + T*omega",
        ])),
        parameters: vec![("T".into(), 0.1)],
        ..unicycle_spec()
    };
    let map = EquationMap::<3, 2>::new(&spec).unwrap();
    let euler = Discretized::new(Unicycle, 0.1, Integrator::Euler);
    let (x, u): ([f64; 3], [f64; 2]) = ([1.0, -0.5, 2.0], [0.4, -0.3]);
    let (a, b) = (map.next(&x, &u), euler.step(&x, &u));
    for i in 0..3 {
        assert!((a[i] - b[i]).abs() < 1e-15);
    }
    assert!(map.model().is_discrete());
    // A discrete spec is not continuous dynamics, and the reverse.
    assert!(matches!(
        EquationDynamics::<3, 2>::new(&spec),
        Err(EquationError::WrongKind { .. })
    ));
    assert!(matches!(
        EquationMap::<3, 2>::new(&unicycle_spec()),
        Err(EquationError::WrongKind { .. })
    ));
}

/// Evaluates one expression of `x` (state `x`, control `u`) as a dual number.
fn eval1(text: &str, x: f64) -> (f64, f64, f64) {
    let spec = EquationModelSpec {
        states: names(&["x"]),
        controls: names(&["u"]),
        parameters: vec![("k".into(), 3.0)],
        equations: Equations::Rhs(vec![text.into()]),
        angles: vec![],
        pose: None,
    };
    let m = EquationModel::new(&spec).unwrap();
    let xd = [Dual2SVec64::<1>::from_re(x).derivative(0)];
    let mut out = [Dual2SVec64::<1>::from_re(0.0)];
    m.eval(&xd, &[Dual2SVec64::from_re(0.0)], &mut out);
    let g: SMatrix<f64, 1, 1> = out[0].v1.unwrap_generic(U1, Const::<1>);
    let h: SMatrix<f64, 1, 1> = out[0].v2.unwrap_generic(Const::<1>, Const::<1>);
    (out[0].re, g[0], h[0])
}

#[test]
fn operators_functions_and_constants() {
    let close = |a: (f64, f64, f64), b: (f64, f64, f64)| {
        assert!(
            (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12 && (a.2 - b.2).abs() < 1e-12,
            "{a:?} vs {b:?}"
        );
    };
    // Integer powers of a negative number, with exact derivatives.
    close(eval1("x^2", -2.0), (4.0, -4.0, 2.0));
    close(eval1("x**3", -2.0), (-8.0, 12.0, -12.0));
    close(eval1("x^-1", -2.0), (-0.5, -0.25, -0.25));
    close(eval1("-x^2", 3.0), (-9.0, -6.0, -2.0));
    close(eval1("2^3^2 + 0*x", 1.0), (512.0, 0.0, 0.0));
    close(eval1("pow(x, 0.5)", 4.0), (2.0, 0.25, -1.0 / 32.0));
    close(
        eval1("x^x", 2.0),
        (
            4.0,
            4.0 * (2f64.ln() + 1.0),
            4.0 * ((2f64.ln() + 1.0).powi(2) + 0.5),
        ),
    );
    close(eval1("k*x - k/x", 2.0), (6.0 - 1.5, 3.0 + 0.75, -0.75));
    close(
        eval1("exp(x) * e / exp(1)", 0.5),
        (0.5f64.exp(), 0.5f64.exp(), 0.5f64.exp()),
    );
    close(eval1("log(x) + ln(x)", 2.0), (2.0 * 2f64.ln(), 1.0, -0.5));
    close(eval1("sqrt(x)", 4.0), (2.0, 0.25, -1.0 / 32.0));
    close(eval1("abs(x)", -2.0), (2.0, -1.0, 0.0));
    close(eval1("min(x, 1) + max(x, 1)", 3.0), (4.0, 1.0, 0.0));
    close(eval1("hypot(x, 4)", 3.0), (5.0, 0.6, 16.0 / 125.0));
    close(eval1("atan2(x, 1) - atan(x)", 0.7), (0.0, 0.0, 0.0));
    close(eval1("sin(pi/2 + 0*x)", 1.0), (1.0, 0.0, 0.0));
    close(eval1("tanh(x) - sinh(x)/cosh(x)", 0.3), (0.0, 0.0, 0.0));
    close(
        eval1("asin(x) + acos(x)", 0.3),
        (std::f64::consts::FRAC_PI_2, 0.0, 0.0),
    );
    close(eval1("tan(x) - sin(x)/cos(x)", 0.3), (0.0, 0.0, 0.0));
    close(eval1("(1 - 2 - 3) * x", 1.0), (-4.0, -4.0, 0.0));
    close(eval1("+x - -x", 1.5), (3.0, 2.0, 0.0));
}

#[test]
fn the_tape_folds_parameters_shares_subexpressions_and_reuses_registers() {
    let spec = EquationModelSpec {
        states: names(&["a", "b"]),
        controls: names(&["u"]),
        parameters: vec![("k".into(), 2.0), ("c".into(), 0.5)],
        equations: Equations::Rhs(names(&[
            // k*c*(k + 1) folds to 3: one multiplication by a constant.
            "k*c*(k + 1)*a",
            // sin(a) once; the sum is shared between the two equations.
            "sin(a)*sin(a) + (a + b) + (b + a)*u",
        ])),
        angles: vec![],
        pose: None,
    };
    let m = EquationModel::new(&spec).unwrap();
    // 3*a, sin(a), sin^2, a+b, (a+b)*u, sum, sum: 7 at most.
    assert!(m.tape().len() <= 7, "{} instructions", m.tape().len());
    assert!(
        m.tape().registers() <= 4,
        "{} registers",
        m.tape().registers()
    );
    let mut out = [0.0f64; 2];
    m.eval(&[0.7, -0.2], &[1.5], &mut out);
    assert!((out[0] - 2.1).abs() < 1e-15);
    let want = 0.7f64.sin().powi(2) + 0.5 + 0.5 * 1.5;
    assert!((out[1] - want).abs() < 1e-15);
    // An output that is an input or a constant needs no instruction at all.
    let id = EquationModel::new(&EquationModelSpec {
        equations: Equations::Rhs(names(&["b", "k*c"])),
        ..spec
    })
    .unwrap();
    assert!(id.tape().is_empty());
    id.eval(&[0.7, -0.2], &[1.5], &mut out);
    assert_eq!(out, [-0.2, 1.0]);
}

/// A right-nested sum keeps every left term alive until the innermost sum: 70 live
/// registers, beyond the stack buckets (the heap fallback), and the value and derivative
/// still right.
#[test]
fn many_live_registers() {
    let n = 70;
    let mut text = String::new();
    for k in 1..=n {
        text.push_str(&format!("sin({k}*x) + ("));
    }
    text.push('0');
    text.push_str(&")".repeat(n));
    let (value, slope, _) = eval1(&text, 0.3);
    let want: f64 = (1..=n).map(|k| (k as f64 * 0.3).sin()).sum();
    let want_slope: f64 = (1..=n).map(|k| k as f64 * (k as f64 * 0.3).cos()).sum();
    assert!((value - want).abs() < 1e-12, "{value} vs {want}");
    assert!((slope - want_slope).abs() < 1e-9, "{slope} vs {want_slope}");
    let spec = EquationModelSpec {
        states: names(&["x"]),
        controls: names(&["u"]),
        parameters: vec![],
        equations: Equations::Rhs(vec![text]),
        angles: vec![],
        pose: None,
    };
    assert!(EquationModel::new(&spec).unwrap().tape().registers() > 64);
}
