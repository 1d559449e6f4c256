//! The Newton step of the barrier subproblem as a backward Riccati recursion and a forward
//! rollout over the stages (the Newton step is an equality-constrained LQ problem).

use crate::ocp::StageHessian;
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
    /// the problem supplies it (`has_cost_hessian`): the fallback when the exact Hessian is
    /// not convex.
    pub cost_hessian: StageHessian<NX, NU>,
    pub has_cost_hessian: bool,
    // Box bounds of this stage.
    pub lo_x: SVector<f64, NX>,
    pub hi_x: SVector<f64, NX>,
    pub lo_u: SVector<f64, NU>,
    pub hi_u: SVector<f64, NU>,
    /// Whether any state (control) bound is finite: the barrier passes skip open blocks.
    pub bounded_x: bool,
    pub bounded_u: bool,
    /// Inverse distances to the bounds at the current iterate (0 for an infinite bound),
    /// computed with the residuals and shared by the condensing and the direction pass.
    pub inv_lo_x: SVector<f64, NX>,
    pub inv_hi_x: SVector<f64, NX>,
    pub inv_lo_u: SVector<f64, NU>,
    pub inv_hi_u: SVector<f64, NU>,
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
    /// The reduced control Hessian's Cholesky factor `L` and `Y = L^-1 S`, kept so that a
    /// second right-hand side costs a vector sweep ([`backward_vector`]), not a
    /// refactorisation.
    pub chol: SMatrix<f64, NU, NU>,
    pub y: SMatrix<f64, NU, NX>,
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
            cost_hessian: StageHessian::default(),
            has_cost_hessian: false,
            lo_x: SVector::repeat(f64::NEG_INFINITY),
            hi_x: SVector::repeat(f64::INFINITY),
            lo_u: SVector::repeat(f64::NEG_INFINITY),
            hi_u: SVector::repeat(f64::INFINITY),
            bounded_x: false,
            bounded_u: false,
            inv_lo_x: SVector::zeros(),
            inv_hi_x: SVector::zeros(),
            inv_lo_u: SVector::zeros(),
            inv_hi_u: SVector::zeros(),
            qq: SMatrix::zeros(),
            ss: SMatrix::zeros(),
            rr: SMatrix::zeros(),
            qv: SVector::zeros(),
            rv: SVector::zeros(),
            p: SMatrix::zeros(),
            pv: SVector::zeros(),
            gain: SMatrix::zeros(),
            kf: SVector::zeros(),
            chol: SMatrix::zeros(),
            y: SMatrix::zeros(),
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
///
/// With the reduced control Hessian `R = L L'`, `Y = L^-1 S` and `y = L^-1 (r + B'e)`, the
/// cost-to-go is `Q - Y'Y` and `q + A'e - Y'y`: the control Hessian's inverse is never
/// formed, and `P` comes out symmetric from its upper triangle.
pub(crate) fn backward<const NX: usize, const NU: usize>(
    stages: &mut [StageWork<NX, NU>],
    n: usize,
    delta: f64,
    free_initial_state: bool,
) -> bool {
    let mut p = stages[n].qq;
    for i in 0..NX {
        p[(i, i)] += delta;
    }
    let mut pv = stages[n].qv;
    stages[n].p = p;
    stages[n].pv = pv;
    for k in (0..n).rev() {
        let st = &mut stages[k];
        let pa = p * st.a;
        let pb = p * st.b;
        let e = pv + p * st.c;
        let mut rb = st.rr + st.b.tr_mul(&pb);
        let sb = st.ss + st.b.tr_mul(&pa);
        let mut qb = st.qq + st.a.tr_mul(&pa);
        for i in 0..NU {
            rb[(i, i)] += delta;
        }
        for i in 0..NX {
            qb[(i, i)] += delta;
        }
        let Some(l) = cholesky(&rb) else {
            return false;
        };
        let mut y = sb;
        let mut yv = st.rv + st.b.tr_mul(&e);
        lower_solve(&l, &mut y);
        lower_solve(&l, &mut yv);
        let mut gain = -y;
        let mut kf = -yv;
        upper_solve(&l, &mut gain);
        upper_solve(&l, &mut kf);
        for j in 0..NX {
            for i in 0..=j {
                let mut v = qb[(i, j)];
                for r in 0..NU {
                    v -= y[(r, i)] * y[(r, j)];
                }
                p[(i, j)] = v;
                p[(j, i)] = v;
            }
        }
        pv = st.qv + st.a.tr_mul(&e) - y.tr_mul(&yv);
        st.gain = gain;
        st.kf = kf;
        st.chol = l;
        st.y = y;
        st.p = p;
        st.pv = pv;
    }
    if free_initial_state && stages[0].p.cholesky().is_none() {
        return false;
    }
    p.iter().all(|v| v.is_finite()) && pv.iter().all(|v| v.is_finite())
}

/// The vector part of [`backward`] for new gradients `qv`, `rv` (defects unchanged), with
/// the factors of the last successful [`backward`]: the feedforwards `kf` and cost-to-go
/// gradients `pv` of the same Newton matrix with another right-hand side.
pub(crate) fn backward_vector<const NX: usize, const NU: usize>(
    stages: &mut [StageWork<NX, NU>],
    n: usize,
) -> bool {
    let mut pv = stages[n].qv;
    stages[n].pv = pv;
    for k in (0..n).rev() {
        let p = stages[k + 1].p;
        let st = &mut stages[k];
        let e = pv + p * st.c;
        let mut yv = st.rv + st.b.tr_mul(&e);
        lower_solve(&st.chol, &mut yv);
        let mut kf = -yv;
        upper_solve(&st.chol, &mut kf);
        pv = st.qv + st.a.tr_mul(&e) - st.y.tr_mul(&yv);
        st.kf = kf;
        st.pv = pv;
    }
    pv.iter().all(|v| v.is_finite())
}

/// The lower Cholesky factor of a small symmetric matrix (its lower triangle is read), or
/// `None` when it is not positive definite (or not finite).
#[inline(always)]
fn cholesky<const D: usize>(m: &SMatrix<f64, D, D>) -> Option<SMatrix<f64, D, D>> {
    let mut l = SMatrix::<f64, D, D>::zeros();
    for j in 0..D {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let djj = d.sqrt();
        l[(j, j)] = djj;
        for i in j + 1..D {
            let mut v = m[(i, j)];
            for k in 0..j {
                v -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = v / djj;
        }
    }
    Some(l)
}

/// Solves `L V = B` in place, column by column.
#[inline(always)]
fn lower_solve<const D: usize, const C: usize>(l: &SMatrix<f64, D, D>, b: &mut SMatrix<f64, D, C>) {
    for c in 0..C {
        for i in 0..D {
            let mut s = b[(i, c)];
            for k in 0..i {
                s -= l[(i, k)] * b[(k, c)];
            }
            b[(i, c)] = s / l[(i, i)];
        }
    }
}

/// Solves `L' V = B` in place, column by column.
#[inline(always)]
fn upper_solve<const D: usize, const C: usize>(l: &SMatrix<f64, D, D>, b: &mut SMatrix<f64, D, C>) {
    for c in 0..C {
        for i in (0..D).rev() {
            let mut s = b[(i, c)];
            for k in i + 1..D {
                s -= l[(k, i)] * b[(k, c)];
            }
            b[(i, c)] = s / l[(i, i)];
        }
    }
}

/// Forward rollout of the step and the new costates `lam_k = P_k dx_k + p_k`.
pub(crate) fn forward<const NX: usize, const NU: usize>(
    stages: &mut [StageWork<NX, NU>],
    n: usize,
    free_initial_state: bool,
) {
    let dx = if free_initial_state {
        match stages[0].p.cholesky() {
            Some(chol) => -chol.solve(&stages[0].pv),
            None => SVector::zeros(),
        }
    } else {
        SVector::zeros()
    };
    forward_from(stages, n, dx);
}

/// The rollout of [`forward`] from a given first-state step `dx0`: with a fixed first
/// state that a measurement moves by `dx0` after the factorisation (the real-time
/// iteration's feedback), the Newton step of the problem with the new first state, which
/// is linear in `dx0` since the factors do not depend on it.
pub(crate) fn forward_from<const NX: usize, const NU: usize>(
    stages: &mut [StageWork<NX, NU>],
    n: usize,
    dx0: SVector<f64, NX>,
) {
    let mut dx = dx0;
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
