//! Recorded output programs (`recede::model::codegen::OutputProgram`): a sensor's outputs
//! `y = h(x)` recorded once, each output's value, gradient and Hessian run at every point.
//!
//! - A sensor written as equations (range, bearing, products, `abs`, an output that is a
//!   state) reports every output once, in order, and matches hyper-dual numbers through
//!   its tape.
//! - Outputs with `min` or `max` have no program and report nothing (dual numbers then).
//! - Rust sensors: the position fix and the heading record and agree with their
//!   hand-written derivatives; the range-bearing sensor's smoothing branches and is refused.
//! - The estimator's stage cost through an equation sensor is the one through dual
//!   numbers, and a suite that mixes a built-in sensor with an equation sensor keeps its
//!   derivatives (before, one sensor without them sent the suite to dual numbers).
//! - The outputs' Hessians summed with weights chosen from their values
//!   (`Measurement::measure_weighted`, one reverse sweep of the whole program) match
//!   hyper-dual numbers, add to what the matrix held, skip the sweep when every weight is
//!   zero, and agree with the per-output Hessians summed in a suite; the estimator's cost
//!   with a pseudo-Huber loss through it, and its Gauss-Newton Hessian, are the dual
//!   numbers' ones.
//! - Each output runs only the operations it depends on, and running the programs
//!   allocates nothing after the first call.

#[path = "common/counting_alloc.rs"]
mod counting_alloc;

use counting_alloc::allocations;
use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::HyperDualSVec64;
use proptest::prelude::*;
use recede::model::codegen::{CodegenError, OutputProgram};
use recede::model::equations::{EquationOutputSpec, EquationOutputs};
use recede::model::{
    Discretized, Heading, Integrator, Measurement, OutputSink, PositionFix, RangeBearing, Scalar,
    Sensor, SensorSuite, Unicycle, WeightedOutputSink,
};
use recede::ocp::{CostDerivatives, Loss, MheProblem, Ocp, StageHessian};

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// A sensor of a four-state robot `[px, py, theta, v]` that exercises what sensors write.
fn rich_sensor() -> EquationOutputs {
    let outputs = names(&[
        "hypot(px - lx, py - ly)",
        "atan2(py - ly, px - lx) - theta",
        "v*cos(theta)",
        "px",
        "abs(v)*v",
        "exp(-0.1*px^2) / (1 + py^2) + sqrt(1 + theta^2)",
    ]);
    EquationOutputs::new(&EquationOutputSpec {
        states: names(&["px", "py", "theta", "v"]),
        parameters: vec![("lx".into(), 1.5), ("ly".into(), -0.5)],
        angles: vec![false, true, false, false, false, false],
        names: Vec::new(),
        outputs,
    })
    .expect("valid")
}

/// Range and bearing to the origin written as equations, for the unicycle `[x, y, theta]`.
fn range_bearing_equations() -> EquationOutputs {
    EquationOutputs::new(&EquationOutputSpec {
        states: names(&["x", "y", "theta"]),
        parameters: Vec::new(),
        outputs: names(&["sqrt(x^2 + y^2)", "atan2(y, x)"]),
        names: names(&["range", "bearing"]),
        angles: vec![false, true],
    })
    .expect("valid")
}

/// One reported output: its index, value, gradient and Hessian.
type Output<const NX: usize> = (usize, f64, SVector<f64, NX>, SMatrix<f64, NX, NX>);

/// Every output of `sensor` at `x` from its `measure_derivatives`, in call order.
fn reported<M: Measurement<NX>, const NX: usize>(
    sensor: &M,
    x: &[f64; NX],
) -> Option<Vec<Output<NX>>> {
    let mut seen = Vec::new();
    let mut sink = |i: usize, h: f64, g: &SVector<f64, NX>, hh: &SMatrix<f64, NX, NX>| {
        seen.push((i, h, *g, *hh))
    };
    sensor.measure_derivatives(x, &mut sink).then_some(seen)
}

/// `sensor`'s reported derivatives at `x` are every output's, once and in order, and match
/// hyper-dual numbers through `reference` (the same outputs by another path).
fn agrees<M: Measurement<NX>, R: Measurement<NX>, const NX: usize>(
    sensor: &M,
    reference: &R,
    x: [f64; NX],
) -> Result<(), TestCaseError> {
    let seen = reported(sensor, &x).expect("the sensor has derivatives");
    let ny = reference.outputs();
    prop_assert_eq!(
        seen.iter().map(|s| s.0).collect::<Vec<_>>(),
        (0..ny).collect::<Vec<_>>()
    );
    let xd: [HyperDualSVec64<NX, NX>; NX] =
        std::array::from_fn(|i| HyperDualSVec64::from_re(x[i]).derivative1(i).derivative2(i));
    let mut y = vec![HyperDualSVec64::<NX, NX>::from_re(0.0); ny];
    reference.measure_into(&xd, &mut y);
    for ((i, h, g, hh), yi) in seen.iter().zip(&y) {
        let g_ref = yi.eps1.unwrap_generic(Const::<NX>, U1);
        let h_ref = yi.eps1eps2.unwrap_generic(Const::<NX>, Const::<NX>);
        let scale = 1.0 + yi.re.abs();
        prop_assert!(
            (h - yi.re).abs() <= 1e-13 * scale,
            "output {}: {} vs {}",
            i,
            h,
            yi.re
        );
        prop_assert!(
            (g - g_ref).amax() <= 1e-11 * (1.0 + g_ref.amax()),
            "output {}: {} vs {}",
            i,
            g,
            g_ref
        );
        prop_assert!(
            (hh - h_ref).amax() <= 1e-10 * (1.0 + h_ref.amax()),
            "output {}: {} vs {}",
            i,
            hh,
            h_ref
        );
        prop_assert_eq!(*hh, hh.transpose(), "output {}: symmetric", i);
    }
    Ok(())
}

/// A weight that depends on the output's index and value (as an estimator's `-2 w r`
/// does), zero for output 3.
fn weight_of(i: usize, h: f64) -> f64 {
    if i == 3 {
        0.0
    } else {
        (i as f64 - 2.5) * (1.0 + 0.5 * h.sin())
    }
}

/// One output handed to the weights: its index, value and gradient.
type Weighed<const NX: usize> = (usize, f64, SVector<f64, NX>);

/// `sensor.measure_weighted` at `x` with [`weight_of`], from a start of `start`: the calls'
/// `(index, value, gradient)` in order and the matrix after.
fn weighted<M: Measurement<NX>, const NX: usize>(
    sensor: &M,
    x: &[f64; NX],
    start: SMatrix<f64, NX, NX>,
) -> Option<(Vec<Weighed<NX>>, SMatrix<f64, NX, NX>)> {
    let mut seen = Vec::new();
    let mut hessian = start;
    let mut weigh = |i: usize, h: f64, g: &SVector<f64, NX>| {
        seen.push((i, h, *g));
        weight_of(i, h)
    };
    sensor
        .measure_weighted(x, &mut weigh, &mut hessian)
        .then_some((seen, hessian))
}

/// Keeps a sensor's per-output derivatives but not its own weighted sum: the trait's
/// default sums the per-output Hessians instead.
struct PerOutput<M>(M);

impl<M: Measurement<NX>, const NX: usize> Measurement<NX> for PerOutput<M> {
    fn outputs(&self) -> usize {
        self.0.outputs()
    }
    fn measure_into<S: Scalar>(&self, x: &[S; NX], y: &mut [S]) {
        self.0.measure_into(x, y)
    }
    fn measure_derivatives(&self, x: &[f64; NX], sink: &mut OutputSink<'_, NX>) -> bool {
        self.0.measure_derivatives(x, sink)
    }
}

/// Hides a sensor's derivatives: the estimator differentiates it with dual numbers.
struct Hidden<M>(M);

impl<M: Measurement<NX>, const NX: usize> Measurement<NX> for Hidden<M> {
    fn outputs(&self) -> usize {
        self.0.outputs()
    }
    fn measure_into<S: Scalar>(&self, x: &[S; NX], y: &mut [S]) {
        self.0.measure_into(x, y)
    }
    fn measure_derivatives(&self, _x: &[f64; NX], _sink: &mut OutputSink<'_, NX>) -> bool {
        false
    }
    fn angle_outputs(&self, out: &mut [bool]) {
        self.0.angle_outputs(out)
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn equation_sensor_programs_match_dual_numbers(
        p in proptest::array::uniform2(-4.0..4.0f64),
        theta in -4.0..4.0f64,
        v in -3.0..3.0f64,
    ) {
        let sensor = rich_sensor();
        prop_assert!(sensor.program().is_some());
        agrees::<_, _, 4>(&sensor, &Hidden(sensor.clone()), [p[0], p[1], theta, v])?;
    }

    #[test]
    fn rust_sensor_programs_match_their_hand_written_derivatives(
        x in proptest::array::uniform4(-4.0..4.0f64),
    ) {
        let position = PositionFix { position: [3, 1] };
        let heading = Heading::default();
        let program = OutputProgram::for_measurement::<4, _>(&position).expect("no branch");
        let recorded = Recorded(program);
        agrees::<_, _, 4>(&recorded, &position, x)?;
        let recorded = Recorded(OutputProgram::for_measurement::<4, _>(&heading).expect("no branch"));
        agrees::<_, _, 4>(&recorded, &heading, x)?;
    }

    /// One sweep of the whole program weighted by values it computed: the values and
    /// gradients handed to the weights and the summed Hessian (added to what the matrix
    /// held) are the hyper-dual numbers'.
    #[test]
    fn weighted_hessian_sums_match_dual_numbers(
        p in proptest::array::uniform2(-4.0..4.0f64),
        theta in -4.0..4.0f64,
        v in -3.0..3.0f64,
    ) {
        let sensor = rich_sensor();
        let x = [p[0], p[1], theta, v];
        let start = SMatrix::<f64, 4, 4>::from_fn(|i, j| 0.1 * (i + j) as f64);
        let (seen, hessian) = weighted::<_, 4>(&sensor, &x, start).expect("a program");
        let xd: [HyperDualSVec64<4, 4>; 4] =
            std::array::from_fn(|i| HyperDualSVec64::from_re(x[i]).derivative1(i).derivative2(i));
        let mut y = vec![HyperDualSVec64::<4, 4>::from_re(0.0); 6];
        Hidden(sensor).measure_into(&xd, &mut y);
        prop_assert_eq!(seen.iter().map(|s| s.0).collect::<Vec<_>>(), (0..6).collect::<Vec<_>>());
        let mut expected = start;
        for ((i, h, g), yi) in seen.iter().zip(&y) {
            let g_ref = yi.eps1.unwrap_generic(Const::<4>, U1);
            prop_assert!((h - yi.re).abs() <= 1e-13 * (1.0 + yi.re.abs()), "output {}", i);
            prop_assert!((g - g_ref).amax() <= 1e-11 * (1.0 + g_ref.amax()), "output {}", i);
            expected += yi.eps1eps2.unwrap_generic(Const::<4>, Const::<4>) * weight_of(*i, yi.re);
        }
        prop_assert!(
            (hessian - expected).amax() <= 1e-10 * (1.0 + expected.amax()),
            "{} vs {}", hessian, expected
        );
        prop_assert_eq!(hessian, hessian.transpose());
    }

    /// The estimator's stage cost (value, gradient, Hessian) through the equation sensor's
    /// program is the one through dual numbers, with the quadratic loss and with a
    /// pseudo-Huber loss on the range (whose `rho'` scales that output's Hessian weight).
    #[test]
    fn the_estimator_cost_through_a_program_is_the_dual_numbers_one(
        x in proptest::array::uniform3(-3.0..3.0f64),
        k in 0usize..3,
        huber in proptest::bool::ANY,
    ) {
        prop_assume!(x[0].hypot(x[1]) > 0.1);
        let mut program = mhe_problem(range_bearing_equations());
        let mut dual = mhe_problem(Hidden(range_bearing_equations()));
        if huber {
            let losses = [Loss::PseudoHuber { delta: 0.5 }, Loss::Quadratic];
            program.set_losses(&losses).unwrap();
            dual.set_losses(&losses).unwrap();
        }
        let u = [0.3, 0.1];
        let mut a = CostDerivatives::<3, 2>::default();
        let mut b = CostDerivatives::<3, 2>::default();
        prop_assert!(program.stage_cost_derivatives(k, &x, &u, &mut a));
        prop_assert!(dual.stage_cost_derivatives(k, &x, &u, &mut b));
        prop_assert!((a.value - b.value).abs() <= 1e-11 * (1.0 + b.value.abs()));
        prop_assert!((a.grad_x - b.grad_x).amax() <= 1e-9 * (1.0 + b.grad_x.amax()));
        prop_assert!(
            (a.hessian.xx - b.hessian.xx).amax() <= 1e-8 * (1.0 + b.hessian.xx.amax()),
            "{} vs {}", a.hessian.xx, b.hessian.xx
        );
        // The Gauss-Newton Hessian, from the program's gradients (its Hessian sweep
        // skipped), is the dual numbers' too.
        let mut ga = StageHessian::<3, 2>::default();
        let mut gb = StageHessian::<3, 2>::default();
        prop_assert!(program.gauss_newton_stage(k, &x, &u, &mut ga));
        prop_assert!(dual.gauss_newton_stage(k, &x, &u, &mut gb));
        prop_assert!(
            (ga.xx - gb.xx).amax() <= 1e-9 * (1.0 + gb.xx.amax()),
            "{} vs {}", ga.xx, gb.xx
        );
        prop_assert!(ga.xx.amax() > 0.0);
    }
}

/// An [`OutputProgram`] as a sensor of its own: the outputs' values come from the program
/// too, so a test can set it against the sensor it recorded.
struct Recorded(OutputProgram);

impl<const NX: usize> Measurement<NX> for Recorded {
    fn outputs(&self) -> usize {
        self.0.outputs()
    }
    fn measure_into<S: Scalar>(&self, _x: &[S; NX], _y: &mut [S]) {
        unreachable!("only the derivatives are compared")
    }
    fn measure_derivatives(&self, x: &[f64; NX], sink: &mut OutputSink<'_, NX>) -> bool {
        self.0.derivatives(x, sink)
    }
}

fn mhe_problem<H: Measurement<3>>(sensor: H) -> MheProblem<Discretized<Unicycle>, H, 3, 2> {
    let model = Discretized::new(Unicycle, 0.1, Integrator::Euler);
    let mut p = MheProblem::new(model, sensor, &[40.0, 90.0], [25.0, 16.0]).unwrap();
    let y = [1.0, 0.5, 1.2, 0.62, 3.0, 0.7, 1.5, -2.9];
    let u = [[0.3, 0.1], [0.35, -0.2], [0.3, 0.0]];
    p.set_window(&y, &[true; 8], &u).unwrap();
    p.arrival = Some(([0.8, 0.4, 0.5], [4.0, 4.0, 1.0]));
    p
}

#[test]
fn clipped_outputs_have_no_program() {
    let sensor = EquationOutputs::new(&EquationOutputSpec {
        states: names(&["x", "y"]),
        parameters: Vec::new(),
        outputs: names(&["max(-1, min(x, 1))", "y"]),
        names: Vec::new(),
        angles: vec![false, false],
    })
    .expect("valid");
    assert!(sensor.program().is_none());
    assert!(reported::<_, 2>(&sensor, &[0.3, 0.2]).is_none());
    assert_eq!(
        OutputProgram::for_equations(&sensor).unwrap_err(),
        CodegenError::Branches
    );
}

#[test]
fn the_range_bearing_smoothing_is_refused() {
    assert_eq!(
        OutputProgram::for_measurement::<3, _>(&RangeBearing::default()).unwrap_err(),
        CodegenError::Branches
    );
}

#[test]
fn a_wrong_state_dimension_reports_nothing() {
    let program = rich_sensor().program().cloned().expect("program");
    assert_eq!((program.states(), program.outputs()), (4, 6));
    let mut calls = 0;
    let mut sink = |_: usize, _: f64, _: &SVector<f64, 3>, _: &SMatrix<f64, 3, 3>| calls += 1;
    assert!(!program.derivatives(&[0.0; 3], &mut sink));
    assert_eq!(calls, 0);
}

#[test]
fn a_suite_with_an_equation_sensor_keeps_its_derivatives() {
    let suite = SensorSuite::new(vec![
        Sensor::Heading(Heading { heading: 2 }),
        Sensor::Equations(range_bearing_equations()),
    ]);
    let x = [1.2, -0.7, 0.4];
    let seen = reported::<_, 3>(&suite, &x).expect("every sensor has derivatives");
    assert_eq!(seen.iter().map(|s| s.0).collect::<Vec<_>>(), vec![0, 1, 2]);
    let r = 1.2f64.hypot(-0.7);
    assert!((seen[1].1 - r).abs() < 1e-15);
    assert!((seen[2].1 - (-0.7f64).atan2(1.2)).abs() < 1e-15);
    // The range's gradient is the unit vector from the landmark.
    assert!((seen[1].2 - SVector::from([1.2 / r, -0.7 / r, 0.0])).amax() < 1e-15);
}

#[test]
fn zero_weights_skip_the_hessian_sweep() {
    let sensor = rich_sensor();
    let x = [0.4, -1.1, 0.3, 0.8];
    let start = SMatrix::<f64, 4, 4>::identity() * 3.0;
    let mut calls = Vec::new();
    let mut hessian = start;
    let mut weigh = |i: usize, _: f64, _: &SVector<f64, 4>| {
        calls.push(i);
        0.0
    };
    assert!(Measurement::<4>::measure_weighted(
        &sensor,
        &x,
        &mut weigh,
        &mut hessian
    ));
    assert_eq!(calls, (0..6).collect::<Vec<_>>());
    assert_eq!(hessian, start);
    // A wrong state dimension: no call, nothing added.
    let program = sensor.program().expect("program");
    let mut h3 = SMatrix::<f64, 3, 3>::zeros();
    let mut called = false;
    let mut weigh3 = |_: usize, _: f64, _: &SVector<f64, 3>| {
        called = true;
        1.0
    };
    let weigh3: &mut WeightedOutputSink<'_, 3> = &mut weigh3;
    assert!(!program.weighted(&[0.0; 3], weigh3, &mut h3));
    assert!(!called);
    assert_eq!(h3, SMatrix::<f64, 3, 3>::zeros());
}

#[test]
fn a_suite_sums_each_sensors_weighted_hessians() {
    let suite = SensorSuite::new(vec![
        Sensor::Heading(Heading { heading: 2 }),
        Sensor::Equations(range_bearing_equations()),
        Sensor::RangeBearing(RangeBearing::new(vec![[2.0, 1.0]], [0, 1])),
        Sensor::Position(PositionFix { position: [0, 1] }),
    ]);
    let x = [1.2, -0.7, 0.4];
    let start = SMatrix::<f64, 3, 3>::identity();
    let (seen, fast) = weighted::<_, 3>(&suite, &x, start).expect("derivatives");
    let (seen_ref, summed) = weighted::<_, 3>(&PerOutput(suite), &x, start).expect("derivatives");
    assert_eq!(
        seen.iter().map(|s| s.0).collect::<Vec<_>>(),
        (0..7).collect::<Vec<_>>()
    );
    assert_eq!(seen, seen_ref);
    assert!((fast - summed).amax() <= 1e-13, "{fast} vs {summed}");
    // The equation sensor's range and bearing, and the built-in range and bearing, curve:
    // the sum is not the start.
    assert!((fast - start).amax() > 0.1);
}

#[test]
fn running_a_program_does_not_allocate() {
    let sensor = rich_sensor();
    let x = [0.4, -1.1, 0.3, 0.8];
    let mut sum = 0.0;
    let mut sink = |_: usize, h: f64, g: &SVector<f64, 4>, hh: &SMatrix<f64, 4, 4>| {
        sum += h + g[0] + hh[(1, 1)]
    };
    assert!(Measurement::<4>::measure_derivatives(
        &sensor, &x, &mut sink
    ));
    let mut hessian = SMatrix::<f64, 4, 4>::zeros();
    let mut weigh = |i: usize, h: f64, _: &SVector<f64, 4>| weight_of(i, h);
    assert!(Measurement::<4>::measure_weighted(
        &sensor,
        &x,
        &mut weigh,
        &mut hessian
    ));
    let count = allocations(|| {
        for _ in 0..100 {
            Measurement::<4>::measure_derivatives(&sensor, &x, &mut sink);
            Measurement::<4>::measure_weighted(&sensor, &x, &mut weigh, &mut hessian);
        }
    });
    assert!(hessian.iter().all(|h| h.is_finite()));
    assert!(sum.is_finite());
    assert_eq!(count, 0, "allocations during 100 runs");
}

#[test]
fn each_output_runs_only_the_operations_it_depends_on() {
    let sensor = EquationOutputs::new(&EquationOutputSpec {
        states: names(&["x", "y"]),
        parameters: Vec::new(),
        outputs: names(&["x", "sin(y)*exp(y)"]),
        names: Vec::new(),
        angles: vec![false, false],
    })
    .expect("valid");
    let program = sensor.program().expect("program");
    // The state itself costs nothing; the product its three operations, once.
    assert_eq!(program.operations(), 3);
    assert!(program.flops() > 3);
}
