//! Evaluating an equation model allocates nothing: the register file lives on the stack, and
//! its step programs reuse the thread's scratch array.
//! Counted with the shared counting allocator (`common/counting_alloc.rs`), this thread only.

use num_dual::{Dual2SVec64, HyperDualSVec64};
use recede::model::equations::{EquationDynamics, EquationModelSpec, Equations};
use recede::model::{Discretized, Dynamics, Integrator};

#[path = "common/counting_alloc.rs"]
mod counting_alloc;

use counting_alloc::allocations;

#[test]
fn evaluation_does_not_allocate() {
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let spec = EquationModelSpec {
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
    };
    let model = EquationDynamics::<4, 1>::new(&spec).unwrap();
    let x = [0.1, 0.4, -0.2, 0.3];
    let xd: [Dual2SVec64<4>; 4] = std::array::from_fn(|i| Dual2SVec64::from_re(x[i]).derivative(i));
    let ud = [Dual2SVec64::<4>::from_re(1.5)];
    let xm: [HyperDualSVec64<4, 1>; 4] =
        std::array::from_fn(|i| HyperDualSVec64::from_re(x[i]).derivative1(i));
    let um = [HyperDualSVec64::<4, 1>::from_re(1.5).derivative2(0)];
    let mut sum = 0.0;
    let count = allocations(|| {
        for _ in 0..100 {
            sum += model.rhs(&x, &[1.5])[2];
            sum += model.rhs(&xd, &ud)[3].re;
            sum += model.rhs(&xm, &um)[2].re;
        }
    });
    assert!(sum.is_finite());
    assert_eq!(count, 0, "allocations during 300 evaluations");
    // The step derivatives from the recorded programs: the thread's scratch array grows at
    // the first call of each rule, and never again.
    let w = [1.0, -0.5, 0.2, 0.1];
    for rule in [Integrator::Euler, Integrator::Rk4] {
        assert!(model.step_program(rule).is_some(), "{rule:?}: no program");
        let step = Discretized::new(model.clone(), 0.05, rule);
        let first = step.step_derivatives(&x, &[1.5], &w).expect("derivatives");
        let count = allocations(|| {
            for _ in 0..100 {
                let d = step.step_derivatives(&x, &[1.5], &w).expect("derivatives");
                sum += d.hxx[(1, 1)] + d.a[(2, 1)];
            }
        });
        assert!(sum.is_finite() && first.hxx[(1, 1)] != 0.0);
        assert_eq!(
            count, 0,
            "{rule:?}: allocations during 100 step derivatives"
        );
    }
    // The counter does count: building a model allocates.
    let building = allocations(|| {
        let _again = EquationDynamics::<4, 1>::new(&spec).unwrap();
    });
    assert!(building > 0, "building a model counted no allocation");
}
