//! The derivatives of a discrete step for models without hand-written derivatives (the
//! whole step recorded on the operation tape and swept, either rule) against dual numbers
//! through the whole step and against finite differences; and the hand-written unicycle
//! through the RK4 propagation against its automatic twin.

#[path = "../examples/support/cart_pendulum.rs"]
mod cart_pendulum;
#[path = "common/step_reference.rs"]
mod step_reference;

use recede::model::{lift, Discretized, Dynamics, Integrator, Scalar, Unicycle};
use step_reference::{dual_reference, joint, PlainUnicycle};

/// Every function a model might use, in a 3-state, 2-control right-hand side.
#[derive(Clone, Copy)]
struct KitchenSink;

impl Dynamics<3, 2> for KitchenSink {
    fn rhs<S: Scalar>(&self, x: &[S; 3], u: &[S; 2]) -> [S; 3] {
        let a = x[0].sin() * x[1].cos() + x[2].tan() * 0.1 + (x[0] * u[0]).exp() * 0.05;
        let b = (x[1] * x[1] + lift::<S>(1.0)).sqrt() + x[0].atan2(x[1] + lift::<S>(2.0))
            - (u[1] * x[2]).tanh()
            + (x[2] + lift::<S>(3.0)).ln()
            + x[0].powi(3) * 0.2
            + (x[1] + lift::<S>(2.0)).powf(1.5) * 0.1;
        let c = u[0] / (x[2] * x[2] + lift::<S>(2.0)) + x[0].recip() * 0.01
            - (x[1] - u[1]).abs() * 0.3
            + (x[0] * 0.5).asin()
            + x[1].atan() * x[2].sinh()
            + (x[2] * 0.3).cosh()
            + (x[0] + lift::<S>(1.0)).cbrt() * u[1];
        let c = if x[0] > x[1] { c * 2.0 } else { c - x[0] };
        [a, b, c]
    }
}

/// [`check_rule`] for both rules.
fn check_against_duals<
    M: Dynamics<NX, NU> + Copy,
    const NX: usize,
    const NU: usize,
    const NZ: usize,
>(
    model: M,
    dt: f64,
    x: [f64; NX],
    u: [f64; NU],
    w: [f64; NX],
) {
    check_rule::<M, NX, NU, NZ>(model, dt, Integrator::Rk4, x, u, w);
    check_rule::<M, NX, NU, NZ>(model, dt, Integrator::Euler, x, u, w);
}

fn check_rule<M: Dynamics<NX, NU>, const NX: usize, const NU: usize, const NZ: usize>(
    model: M,
    dt: f64,
    integrator: Integrator,
    x: [f64; NX],
    u: [f64; NU],
    w: [f64; NX],
) {
    let d = Discretized::new(model, dt, integrator);
    let s = d.step_derivatives(&x, &u, &w).expect("step derivatives");
    let (f, jac_ref, h_ref) = dual_reference::<_, NX, NU, NZ>(&d, &x, &u, &w);
    let (jac, h) = joint::<NX, NU, NZ>(&s);
    let scale = 1.0 + h_ref.amax();
    for (i, fi) in f.iter().enumerate() {
        assert!((s.f[i] - fi).abs() < 1e-14 * (1.0 + fi.abs()), "F{i}");
    }
    assert!(
        (jac - jac_ref).amax() < 1e-12 * (1.0 + jac_ref.amax()),
        "{jac} vs {jac_ref}"
    );
    assert!((h - h_ref).amax() < 1e-11 * scale, "{h} vs {h_ref}");
    // And against finite differences of plain f64 steps.
    let z0: Vec<f64> = x.iter().chain(u.iter()).copied().collect();
    let step = |z: &[f64]| -> [f64; NX] {
        let xs: [f64; NX] = std::array::from_fn(|i| z[i]);
        let us: [f64; NU] = std::array::from_fn(|i| z[NX + i]);
        d.step(&xs, &us)
    };
    let lag = |z: &[f64]| -> f64 { step(z).iter().zip(&w).map(|(a, b)| a * b).sum() };
    let h1 = 1e-6;
    for j in 0..NZ {
        let (mut zp, mut zm) = (z0.clone(), z0.clone());
        zp[j] += h1;
        zm[j] -= h1;
        let (fp, fm) = (step(&zp), step(&zm));
        for i in 0..NX {
            let fd = (fp[i] - fm[i]) / (2.0 * h1);
            assert!(
                (fd - jac[(i, j)]).abs() < 1e-6 * (1.0 + fd.abs()),
                "dF{i}/dz{j}"
            );
        }
    }
    let h2 = 1e-4;
    for p in 0..NZ {
        for q in 0..NZ {
            let mut e = [[z0.clone(), z0.clone()], [z0.clone(), z0.clone()]];
            for (a, sa) in [(0, 1.0), (1, -1.0)] {
                for (b, sb) in [(0, 1.0), (1, -1.0)] {
                    e[a][b][p] += sa * h2;
                    e[a][b][q] += sb * h2;
                }
            }
            let fd =
                (lag(&e[0][0]) - lag(&e[0][1]) - lag(&e[1][0]) + lag(&e[1][1])) / (4.0 * h2 * h2);
            assert!(
                (fd - h[(p, q)]).abs() < 1e-4 * (1.0 + fd.abs()),
                "H[{p}][{q}]: fd {fd} tape {}",
                h[(p, q)]
            );
        }
    }
}

#[test]
fn rk4_tape_derivatives_of_the_cart_pendulum_match_dual_numbers_and_differences() {
    let m = cart_pendulum::CartPendulum;
    check_against_duals::<_, 4, 1, 5>(
        m,
        0.05,
        [0.1, 2.9, 0.3, -0.4],
        [12.0],
        [1.5, -2.0, 0.7, 0.3],
    );
    check_against_duals::<_, 4, 1, 5>(m, 0.05, [0.0, 3.0, 0.0, 0.0], [0.0], [1.0, 0.0, 0.0, 0.0]);
    check_against_duals::<_, 4, 1, 5>(
        m,
        0.05,
        [-1.0, 0.2, 2.0, 5.0],
        [-80.0],
        [0.0, 0.0, 0.0, 3.0],
    );
}

#[test]
fn rk4_tape_derivatives_of_every_elementary_function_match() {
    // Both branches of the comparison.
    check_against_duals::<_, 3, 2, 5>(
        KitchenSink,
        0.1,
        [0.3, -0.2, 0.4],
        [0.5, 0.2],
        [1.5, -2.0, 0.7],
    );
    check_against_duals::<_, 3, 2, 5>(
        KitchenSink,
        0.1,
        [-0.4, 0.6, 0.2],
        [0.1, 0.9],
        [0.3, 0.8, -1.1],
    );
}

#[test]
fn rk4_tape_derivatives_of_the_unicycle_match() {
    check_against_duals::<_, 3, 2, 5>(
        PlainUnicycle,
        0.1,
        [0.3, -0.2, 0.4],
        [0.5, 0.2],
        [1.5, -2.0, 0.7],
    );
}

#[test]
fn hand_written_rk4_propagation_matches_the_tape() {
    let (x, u, w) = ([0.3, -0.2, 0.4], [0.5, 0.2], [1.5, -2.0, 0.7]);
    let own = Discretized::new(Unicycle, 0.1, Integrator::Rk4)
        .step_derivatives(&x, &u, &w)
        .expect("hand-written");
    let tape = Discretized::new(PlainUnicycle, 0.1, Integrator::Rk4)
        .step_derivatives(&x, &u, &w)
        .expect("tape");
    assert!((own.f - tape.f).amax() < 1e-15);
    assert!((own.a - tape.a).amax() < 1e-14);
    assert!((own.b - tape.b).amax() < 1e-14);
    assert!((own.hxx - tape.hxx).amax() < 1e-13);
    assert!((own.hux - tape.hux).amax() < 1e-13);
    assert!((own.huu - tape.huu).amax() < 1e-13);
}

#[test]
fn euler_without_hand_written_derivatives_matches_the_hand_written_ones() {
    let (x, u, w) = ([0.3, -0.2, 0.4], [0.5, 0.2], [1.5, -2.0, 0.7]);
    let tape = Discretized::new(PlainUnicycle, 0.1, Integrator::Euler)
        .step_derivatives(&x, &u, &w)
        .expect("tape");
    let own = Discretized::new(Unicycle, 0.1, Integrator::Euler)
        .step_derivatives(&x, &u, &w)
        .expect("hand-written");
    assert!((own.f - tape.f).amax() < 1e-15);
    assert!((own.a - tape.a).amax() < 1e-15);
    assert!((own.b - tape.b).amax() < 1e-15);
    assert!((own.hxx - tape.hxx).amax() < 1e-15);
    assert!((own.hux - tape.hux).amax() < 1e-15);
    assert!((own.huu - tape.huu).amax() < 1e-15);
}
