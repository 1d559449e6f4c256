//! The Newton step of the barrier subproblem as a backward Riccati recursion and a forward
//! rollout over the stages (the Newton step is an equality-constrained LQ problem).

use nalgebra::{SMatrix, SVector};

/// One stage's condensed Newton data, its Riccati factors and its step.
#[derive(Debug, Clone)]
pub(crate) struct StageWork<const NX: usize, const NU: usize> {
    // Linearisation of the dynamics and the defect `c = F(x_k, u_k) - x_{k+1}`.
    pub f: SVector<f64, NX>,
    pub a: SMatrix<f64, NX, NX>,
    pub b: SMatrix<f64, NX, NU>,
    pub c: SVector<f64, NX>,
    // Cost value and gradient; Hessian of the Lagrangian (or its Gauss-Newton model).
    pub cost: f64,
    pub grad_x: SVector<f64, NX>,
    pub grad_u: SVector<f64, NU>,
    pub hxx: SMatrix<f64, NX, NX>,
    pub hux: SMatrix<f64, NU, NX>,
    pub huu: SMatrix<f64, NU, NU>,
    /// The cost's own Hessian (without the dynamics' and constraints' curvature), when
    /// the problem supplies it: the fallback when the exact Hessian is not convex.
    pub cost_hessian: Option<(
        SMatrix<f64, NX, NX>,
        SMatrix<f64, NU, NX>,
        SMatrix<f64, NU, NU>,
    )>,
    // Box bounds of this stage.
    pub lo_x: SVector<f64, NX>,
    pub hi_x: SVector<f64, NX>,
    pub lo_u: SVector<f64, NU>,
    pub hi_u: SVector<f64, NU>,
    // Condensed (barrier-augmented) Hessian blocks and gradient.
    pub qq: SMatrix<f64, NX, NX>,
    pub ss: SMatrix<f64, NU, NX>,
    pub rr: SMatrix<f64, NU, NU>,
    pub qv: SVector<f64, NX>,
    pub rv: SVector<f64, NU>,
    // Riccati factors: cost-to-go `P`, `p`; feedback `K`, feedforward `kf`.
    pub p: SMatrix<f64, NX, NX>,
    pub pv: SVector<f64, NX>,
    pub gain: SMatrix<f64, NU, NX>,
    pub kf: SVector<f64, NU>,
    // The step: primal, the new costate, bound-multiplier steps.
    pub dx: SVector<f64, NX>,
    pub du: SVector<f64, NU>,
    pub lam_new: SVector<f64, NX>,
    pub dzl_x: SVector<f64, NX>,
    pub dzu_x: SVector<f64, NX>,
    pub dzl_u: SVector<f64, NU>,
    pub dzu_u: SVector<f64, NU>,
    // The line-search trial point.
    pub x_trial: SVector<f64, NX>,
    pub u_trial: SVector<f64, NU>,
}

impl<const NX: usize, const NU: usize> Default for StageWork<NX, NU> {
    fn default() -> Self {
        Self {
            f: SVector::zeros(),
            a: SMatrix::zeros(),
            b: SMatrix::zeros(),
            c: SVector::zeros(),
            cost: 0.0,
            grad_x: SVector::zeros(),
            grad_u: SVector::zeros(),
            hxx: SMatrix::zeros(),
            hux: SMatrix::zeros(),
            huu: SMatrix::zeros(),
            cost_hessian: None,
            lo_x: SVector::repeat(f64::NEG_INFINITY),
            hi_x: SVector::repeat(f64::INFINITY),
            lo_u: SVector::repeat(f64::NEG_INFINITY),
            hi_u: SVector::repeat(f64::INFINITY),
            qq: SMatrix::zeros(),
            ss: SMatrix::zeros(),
            rr: SMatrix::zeros(),
            qv: SVector::zeros(),
            rv: SVector::zeros(),
            p: SMatrix::zeros(),
            pv: SVector::zeros(),
            gain: SMatrix::zeros(),
            kf: SVector::zeros(),
            dx: SVector::zeros(),
            du: SVector::zeros(),
            lam_new: SVector::zeros(),
            dzl_x: SVector::zeros(),
            dzu_x: SVector::zeros(),
            dzl_u: SVector::zeros(),
            dzu_u: SVector::zeros(),
            x_trial: SVector::zeros(),
            u_trial: SVector::zeros(),
        }
    }
}

/// Backward recursion over stages `n-1..0` with `delta` added to every Hessian diagonal.
///
/// Returns `false` when a reduced control Hessian (or, with a free first state, the first
/// cost-to-go) is not positive definite: the inertia is wrong and `delta` must grow.
pub(crate) fn backward<const NX: usize, const NU: usize>(
    stages: &mut [StageWork<NX, NU>],
    n: usize,
    delta: f64,
    free_initial_state: bool,
) -> bool {
    let dx_eye = SMatrix::<f64, NX, NX>::identity() * delta;
    let du_eye = SMatrix::<f64, NU, NU>::identity() * delta;
    let mut p = stages[n].qq + dx_eye;
    let mut pv = stages[n].qv;
    stages[n].p = p;
    stages[n].pv = pv;
    for k in (0..n).rev() {
        let st = &mut stages[k];
        let pa = p * st.a;
        let pb = p * st.b;
        let rb = st.rr + du_eye + st.b.transpose() * pb;
        let sb = st.ss + st.b.transpose() * pa;
        let qb = st.qq + dx_eye + st.a.transpose() * pa;
        let e = pv + p * st.c;
        let Some(chol) = rb.cholesky() else {
            return false;
        };
        let gain = -chol.solve(&sb);
        let kf = -chol.solve(&(st.rv + st.b.transpose() * e));
        let pk = qb + sb.transpose() * gain;
        p = (pk + pk.transpose()) * 0.5;
        pv = st.qv + st.a.transpose() * e + sb.transpose() * kf;
        st.gain = gain;
        st.kf = kf;
        st.p = p;
        st.pv = pv;
    }
    if free_initial_state && stages[0].p.cholesky().is_none() {
        return false;
    }
    p.iter().all(|v| v.is_finite()) && pv.iter().all(|v| v.is_finite())
}

/// Forward rollout of the step and the new costates `lam_k = P_k dx_k + p_k`.
pub(crate) fn forward<const NX: usize, const NU: usize>(
    stages: &mut [StageWork<NX, NU>],
    n: usize,
    free_initial_state: bool,
) {
    let mut dx = if free_initial_state {
        match stages[0].p.cholesky() {
            Some(chol) => -chol.solve(&stages[0].pv),
            None => SVector::zeros(),
        }
    } else {
        SVector::zeros()
    };
    for k in 0..n {
        let st = &mut stages[k];
        st.dx = dx;
        st.du = st.gain * dx + st.kf;
        st.lam_new = st.p * dx + st.pv;
        dx = st.a * dx + st.b * st.du + st.c;
    }
    let last = &mut stages[n];
    last.dx = dx;
    last.du = SVector::zeros();
    last.lam_new = last.p * dx + last.pv;
}
