//! Equation models against the same model in Rust: MPC solve times of the seed problem with
//! the unicycle written as equations and with a Rust unicycle that leaves derivatives to
//! automatic differentiation (the same path the tape takes), plus one dual-number `rhs`
//! evaluation and the parse-and-compile time of a model; and a sensor written as equations
//! (range and bearing to three landmarks), its output programs against hyper-dual numbers
//! and against the built-in sensor's hand-written derivatives: each output's Hessian, and
//! the weighted sum of the Hessians that the estimator's cost asks for.
//!
//! `cargo bench -p recede --bench equations`

use criterion::{criterion_group, BatchSize, Criterion};
use nalgebra::{SMatrix, SVector};
use num_dual::{Dual2SVec64, HyperDualSVec64};
use recede::model::equations::{
    EquationDynamics, EquationModel, EquationModelSpec, EquationOutputSpec, EquationOutputs,
    Equations,
};
use recede::model::{
    Discretized, Dynamics, Integrator, Measurement, RangeBearing, Scalar, Unicycle,
};
use recede::mpc::{Mpc, TrackingMpc};
use recede::ocp::{Bounds, TrackingOcp};
use recede::solver::SolverSettings;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// The built-in unicycle without its hand-written derivatives.
#[derive(Clone, Copy)]
struct AdUnicycle;

impl Dynamics<3, 2> for AdUnicycle {
    #[inline]
    fn rhs<S: Scalar>(&self, x: &[S; 3], u: &[S; 2]) -> [S; 3] {
        Unicycle.rhs(x, u)
    }

    fn angle_states(&self) -> [bool; 3] {
        Unicycle.angle_states()
    }
}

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
        pose: None,
    }
}

fn pendulum_spec() -> EquationModelSpec {
    EquationModelSpec {
        states: names(&["x", "theta", "v", "omega"]),
        controls: names(&["F"]),
        parameters: vec![
            ("M".into(), 1.0),
            ("m".into(), 0.1),
            ("g".into(), 9.81),
            ("l".into(), 0.8),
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

/// The seed MPC over `model`, warmed up by 20 closed-loop steps from [0.3, 0.2, 0]; returns
/// the controller and the state of step 20.
fn warm_mpc<M: Dynamics<3, 2> + Clone>(model: M) -> (TrackingMpc<Discretized<M>, 3, 2>, [f64; 3]) {
    let d = Discretized::new(model, 0.1, Integrator::Euler);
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
    for _ in 0..20 {
        let u = mpc.step(x).control;
        x = d.step(&x, &u);
    }
    (mpc, x)
}

fn solves(c: &mut Criterion) {
    let eq = EquationDynamics::<3, 2>::new(&unicycle_spec()).unwrap();
    let (mpc_eq, x_eq) = warm_mpc(eq);
    let (mpc_ad, x_ad) = warm_mpc(AdUnicycle);
    let (mpc_hand, x_hand) = warm_mpc(Unicycle);
    let mut group = c.benchmark_group("seed MPC (N = 30), unicycle as");
    group.measurement_time(Duration::from_secs(4));
    macro_rules! bench {
        ($label:expr, $mpc:expr, $x:expr, $reset:expr) => {
            group.bench_function($label, |b| {
                b.iter_batched(
                    || {
                        let mut m = $mpc.clone();
                        if $reset {
                            m.reset();
                        }
                        m
                    },
                    |mut m| black_box(m.step($x)),
                    BatchSize::SmallInput,
                )
            });
        };
    }
    bench!("equations, warm", mpc_eq, x_eq, false);
    bench!("Rust (AD), warm", mpc_ad, x_ad, false);
    bench!("Rust (hand derivatives), warm", mpc_hand, x_hand, false);
    bench!("equations, cold", mpc_eq, x_eq, true);
    bench!("Rust (AD), cold", mpc_ad, x_ad, true);
    group.finish();
}

fn evaluations(c: &mut Criterion) {
    let eq = EquationDynamics::<3, 2>::new(&unicycle_spec()).unwrap();
    let x: [Dual2SVec64<3>; 3] =
        std::array::from_fn(|i| Dual2SVec64::from_re([0.3, -0.2, 0.7][i]).derivative(i));
    let u = [Dual2SVec64::from_re(0.5), Dual2SVec64::from_re(-0.1)];
    let xm: [HyperDualSVec64<3, 2>; 3] =
        std::array::from_fn(|i| HyperDualSVec64::from_re([0.3, -0.2, 0.7][i]).derivative1(i));
    let um: [HyperDualSVec64<3, 2>; 2] =
        std::array::from_fn(|i| HyperDualSVec64::from_re([0.5, -0.1][i]).derivative2(i));
    let mut group = c.benchmark_group("unicycle rhs");
    group.measurement_time(Duration::from_secs(2));
    group.bench_function("equations, Dual2<3>", |b| {
        b.iter(|| black_box(eq.rhs(black_box(&x), black_box(&u))))
    });
    group.bench_function("Rust, Dual2<3>", |b| {
        b.iter(|| black_box(AdUnicycle.rhs(black_box(&x), black_box(&u))))
    });
    group.bench_function("equations, HyperDual<3, 2>", |b| {
        b.iter(|| black_box(eq.rhs(black_box(&xm), black_box(&um))))
    });
    group.bench_function("Rust, HyperDual<3, 2>", |b| {
        b.iter(|| black_box(AdUnicycle.rhs(black_box(&xm), black_box(&um))))
    });
    group.finish();
    let spec = pendulum_spec();
    c.bench_function("parse and compile the cart-pendulum equations", |b| {
        b.iter(|| black_box(EquationModel::new(black_box(&spec)).unwrap()))
    });
}

/// A sensor written as equations, per stage: each output's value, gradient and Hessian
/// from its output programs against hyper-dual numbers through the tape (what the MHE ran
/// before them), and the built-in range-bearing sensor's hand-written derivatives; then
/// the values, gradients and weighted Hessian sum that the MHE's cost asks for
/// (`measure_weighted`: one sweep of the whole program for the equations, the hand-written
/// Hessians summed for the built-in sensor).
fn sensors(c: &mut Criterion) {
    let landmarks = [[0.0, 2.0], [2.0, 0.0], [3.0, 3.0]];
    let mut outputs = Vec::new();
    for [lx, ly] in landmarks {
        outputs.push(format!("hypot(px - {lx}, py - {ly})"));
        outputs.push(format!("atan2(py - {ly}, px - {lx})"));
    }
    let equations = EquationOutputs::new(&EquationOutputSpec {
        states: names(&["px", "py", "theta"]),
        parameters: Vec::new(),
        angles: (0..outputs.len()).map(|i| i % 2 == 1).collect(),
        outputs,
        names: Vec::new(),
    })
    .unwrap();
    let hand = RangeBearing::new(landmarks.to_vec(), [0, 1]);
    let x = [0.3, -0.2, 0.7];
    let mut sum = 0.0;
    let mut group = c.benchmark_group("range and bearing to 3 landmarks, per stage");
    group.measurement_time(Duration::from_secs(2));
    group.bench_function("equations, output program", |b| {
        b.iter(|| {
            let mut sink = |_: usize, h: f64, g: &SVector<f64, 3>, hh: &SMatrix<f64, 3, 3>| {
                sum += h + g[0] + hh[(0, 1)]
            };
            Measurement::<3>::measure_derivatives(&equations, black_box(&x), &mut sink)
        })
    });
    group.bench_function("equations, hyper-dual numbers", |b| {
        b.iter(|| {
            let xd: [HyperDualSVec64<3, 3>; 3] = std::array::from_fn(|i| {
                HyperDualSVec64::from_re(black_box(x)[i])
                    .derivative1(i)
                    .derivative2(i)
            });
            let mut y = [HyperDualSVec64::<3, 3>::from_re(0.0); 6];
            Measurement::<3>::measure_into(&equations, &xd, &mut y);
            black_box(y)
        })
    });
    group.bench_function("built-in, hand-written", |b| {
        b.iter(|| {
            let mut sink = |_: usize, h: f64, g: &SVector<f64, 3>, hh: &SMatrix<f64, 3, 3>| {
                sum += h + g[0] + hh[(0, 1)]
            };
            Measurement::<3>::measure_derivatives(&hand, black_box(&x), &mut sink)
        })
    });
    let mut hessian = SMatrix::<f64, 3, 3>::zeros();
    group.bench_function("equations, weighted sum (one sweep)", |b| {
        b.iter(|| {
            let mut weigh = |i: usize, h: f64, g: &SVector<f64, 3>| {
                sum += h + g[0];
                0.3 + 0.1 * i as f64
            };
            Measurement::<3>::measure_weighted(&equations, black_box(&x), &mut weigh, &mut hessian)
        })
    });
    group.bench_function("built-in, weighted sum", |b| {
        b.iter(|| {
            let mut weigh = |i: usize, h: f64, g: &SVector<f64, 3>| {
                sum += h + g[0];
                0.3 + 0.1 * i as f64
            };
            Measurement::<3>::measure_weighted(&hand, black_box(&x), &mut weigh, &mut hessian)
        })
    });
    group.finish();
    black_box((sum, hessian));
}

/// Interleaved warm and cold solves, 300 each: on a shared, loaded machine the criterion
/// groups above run one after the other under different load, so this prints the best and
/// median times and their ratios measured under the same conditions.
fn interleaved_ratio() {
    let eq = EquationDynamics::<3, 2>::new(&unicycle_spec()).unwrap();
    let (m_eq, x_eq) = warm_mpc(eq);
    let (m_ad, x_ad) = warm_mpc(AdUnicycle);
    let mut times: [Vec<f64>; 4] = Default::default();
    for _ in 0..300 {
        for (i, reset) in [(0, false), (2, true)] {
            let mut m = m_eq.clone();
            if reset {
                m.reset();
            }
            let t = Instant::now();
            black_box(m.step(x_eq));
            times[i].push(t.elapsed().as_secs_f64());
            let mut m = m_ad.clone();
            if reset {
                m.reset();
            }
            let t = Instant::now();
            black_box(m.step(x_ad));
            times[i + 1].push(t.elapsed().as_secs_f64());
        }
    }
    for t in &mut times {
        t.sort_by(f64::total_cmp);
    }
    let best = |i: usize| times[i][0];
    let median = |i: usize| times[i][times[i].len() / 2];
    for (label, e, r) in [("warm", 0, 1), ("cold", 2, 3)] {
        eprintln!(
            "seed MPC {label}, 300 interleaved: equations best {:.1} us / median {:.1} us, \
             Rust (AD) best {:.1} us / median {:.1} us, ratio best {:.2} / median {:.2}",
            best(e) * 1e6,
            median(e) * 1e6,
            best(r) * 1e6,
            median(r) * 1e6,
            best(e) / best(r),
            median(e) / median(r)
        );
    }
}

criterion_group!(benches, solves, evaluations, sensors);

fn main() {
    interleaved_ratio();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
