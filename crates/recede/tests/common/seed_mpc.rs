//! The seed MPC with horizon `n` (start and goal of the seed, its weights and bounds), shared
//! by the tests of cold-solve iteration counts.

use recede::model::{Discretized, Integrator, Unicycle};
use recede::ocp::{Bounds, TrackingOcp};

/// The seed MPC (reference case `seed_mpc_n300`: IPOPT objective 2185.970904921463).
pub fn seed_mpc(n: usize) -> TrackingOcp<Discretized<Unicycle>, 3, 2> {
    let model = Discretized::new(Unicycle, 0.1, Integrator::Euler);
    let mut ocp = TrackingOcp::new(
        model,
        n,
        [3.5, 3.5, 0.0],
        [0.0, 0.0],
        [1.0, 5.0, 0.5],
        [0.05, 0.05],
    );
    ocp.state_bounds = Bounds::new([-4.0, -4.0, f64::NEG_INFINITY], [4.0, 4.0, f64::INFINITY]);
    let w = std::f64::consts::FRAC_PI_4;
    ocp.control_bounds = Bounds::new([-0.6, -w], [0.6, w]);
    ocp
}
