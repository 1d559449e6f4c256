//! Evaluation of values, first derivatives and the Newton Hessian at the current iterate
//! (problem-supplied derivatives where the problem has them, automatic ones otherwise).

use super::*;

impl<const NX: usize, const NU: usize> Solver<NX, NU> {
    /// Evaluates values, first derivatives and the Newton Hessian at the current iterate.
    /// Returns `false` when anything is not finite.
    ///
    /// At [`Point::Trial`] it evaluates the line search's trial point instead, with the
    /// costates the accepted step would give it, so that an accepted trial point needs no
    /// second evaluation; the path multipliers' step depends on the slacks' clamp, so a
    /// trial point is only evaluated so without path constraints.
    pub(super) fn evaluate<P: Ocp<NX, NU>>(
        &mut self,
        problem: &P,
        n: usize,
        mode: HessianMode,
        at: Point,
    ) -> bool {
        let m = self.num_path;
        debug_assert!(m == 0 || at == Point::Current);
        let mut ok = true;
        for k in 0..=n {
            let (xv, uv, x_next, lam_next_v) = match at {
                Point::Current => (
                    self.iterate.x[k],
                    self.iterate.u[k.min(n - 1)],
                    self.iterate.x[(k + 1).min(n)],
                    self.iterate.lam[(k + 1).min(n)],
                ),
                Point::Trial(alpha) => {
                    let next = (k + 1).min(n);
                    let lam = self.iterate.lam[next];
                    (
                        self.stages[k].x_trial,
                        self.stages[k].u_trial,
                        self.stages[next].x_trial,
                        lam + (self.stages[next].lam_new - lam) * alpha,
                    )
                }
            };
            let x: [f64; NX] = xv.into();
            let range = k * m..(k + 1) * m;
            let zk = &self.iterate.z[range.clone()];
            let st = &mut self.stages[k];
            if k < n {
                let u: [f64; NU] = uv.into();
                let mut cd = CostDerivatives::default();
                let own_cost = problem.stage_cost_derivatives(k, &x, &u, &mut cd);
                let lam_next: [f64; NX] = match mode {
                    HessianMode::Exact => lam_next_v.into(),
                    HessianMode::GaussNewton => [0.0; NX],
                };
                let dynamics = if own_cost {
                    problem.dynamics_derivatives(k, &x, &u, &lam_next)
                } else {
                    None
                };
                st.has_cost_hessian = own_cost;
                if own_cost {
                    // Block by block: the whole struct at once is a `memcpy` call.
                    st.cost_hessian.xx = cd.hessian.xx;
                    st.cost_hessian.ux = cd.hessian.ux;
                    st.cost_hessian.uu = cd.hessian.uu;
                }
                if let Some(dd) = dynamics {
                    // The problem's own derivatives (the common case), written straight
                    // into the stage: the intermediate copies of these blocks (and of the
                    // cost Hessian as one struct) were 3.5 % of the seed run's
                    // instructions, in `memcpy`.
                    st.f = dd.f;
                    st.a = dd.a;
                    st.b = dd.b;
                    st.c = dd.f - x_next;
                    st.cost = cd.value;
                    st.grad_x = cd.grad_x;
                    st.grad_u = cd.grad_u;
                    match mode {
                        HessianMode::Exact => {
                            st.hxx = dd.hxx + cd.hessian.xx;
                            st.hux = dd.hux + cd.hessian.ux;
                            st.huu = dd.huu + cd.hessian.uu;
                        }
                        HessianMode::GaussNewton => {
                            let mut h = StageHessian::default();
                            if problem.gauss_newton_stage(k, &x, &u, &mut h) {
                                (st.hxx, st.hux, st.huu) = (h.xx, h.ux, h.uu);
                            } else {
                                (st.hxx, st.hux, st.huu) =
                                    (cd.hessian.xx, cd.hessian.ux, cd.hessian.uu);
                            }
                        }
                    }
                } else {
                    let mut d = match mode {
                        HessianMode::Exact => {
                            stage_second_order(problem, k, &x, &u, &lam_next_v, !own_cost)
                        }
                        HessianMode::GaussNewton => {
                            let mut d = stage_first_order(problem, k, &x, &u, !own_cost);
                            let mut h = StageHessian::default();
                            if problem.gauss_newton_stage(k, &x, &u, &mut h) {
                                d.hxx = h.xx;
                                d.hux = h.ux;
                                d.huu = h.uu;
                            } else if own_cost {
                                d.hxx = cd.hessian.xx;
                                d.hux = cd.hessian.ux;
                                d.huu = cd.hessian.uu;
                            } else {
                                let so = second_order(&StageCost { problem, k }, &x, &u);
                                d.hxx = so.hxx;
                                d.hux = so.hux;
                                d.huu = so.huu;
                            }
                            d
                        }
                    };
                    if own_cost {
                        d.cost = cd.value;
                        d.gx = cd.grad_x;
                        d.gu = cd.grad_u;
                        if mode == HessianMode::Exact {
                            d.hxx += cd.hessian.xx;
                            d.hux += cd.hessian.ux;
                            d.huu += cd.hessian.uu;
                        }
                    }
                    st.f = d.f;
                    st.a = d.a;
                    st.b = d.b;
                    st.c = d.f - x_next;
                    st.cost = d.cost;
                    st.grad_x = d.gx;
                    st.grad_u = d.gu;
                    st.hxx = d.hxx;
                    st.hux = d.hux;
                    st.huu = d.huu;
                }
                if m > 0 {
                    constraint_jacobians(
                        problem,
                        k,
                        &x,
                        Some(&u),
                        &mut self.path.g[range.clone()],
                        &mut self.path.gx[range.clone()],
                        &mut self.path.gu[range.clone()],
                    );
                    if mode == HessianMode::Exact {
                        let so = second_order(&ConstraintLagrangian { problem, k, z: zk }, &x, &u);
                        st.hxx += so.hxx;
                        st.hux += so.hux;
                        st.huu += so.huu;
                    }
                }
            } else {
                st.f = SVector::zeros();
                st.c = SVector::zeros();
                let mut no_u = [SVector::<f64, NU>::zeros(); MAX_PATH_CONSTRAINTS];
                constraint_jacobians::<P, NX, NU>(
                    problem,
                    k,
                    &x,
                    None,
                    &mut self.path.g[range.clone()],
                    &mut self.path.gx[range.clone()],
                    &mut no_u[..m],
                );
                self.path.gu[range.clone()]
                    .iter_mut()
                    .for_each(|v| *v = SVector::zeros());
                let mut cd = CostDerivatives::<NX, NU>::default();
                if problem.terminal_cost_derivatives(&x, &mut cd) {
                    st.cost = cd.value;
                    st.grad_x = cd.grad_x;
                    let mut hg = SMatrix::<f64, NX, NX>::zeros();
                    st.hxx = if mode == HessianMode::GaussNewton
                        && problem.gauss_newton_terminal(&x, &mut hg)
                    {
                        hg
                    } else {
                        cd.hessian.xx
                    };
                    if mode == HessianMode::Exact && m > 0 {
                        let lag = TerminalLagrangian::<P, NU> {
                            problem,
                            k,
                            cost_weight: 0.0,
                            z: zk,
                        };
                        st.hxx += second_order_x(&lag, &x).2;
                    }
                } else {
                    match mode {
                        HessianMode::Exact => {
                            let lag = TerminalLagrangian::<P, NU> {
                                problem,
                                k,
                                cost_weight: 1.0,
                                z: zk,
                            };
                            let (mut value, mut gx, h) = second_order_x(&lag, &x);
                            for i in 0..m {
                                gx -= self.path.gx[k * m + i] * zk[i];
                                value -= self.path.g[k * m + i] * zk[i];
                            }
                            st.cost = value;
                            st.grad_x = gx;
                            st.hxx = h;
                        }
                        HessianMode::GaussNewton => {
                            let cost = TerminalCost::<P, NU> { problem };
                            let (value, gx, h) = second_order_x(&cost, &x);
                            st.cost = value;
                            st.grad_x = gx;
                            let mut hg = SMatrix::<f64, NX, NX>::zeros();
                            st.hxx = if problem.gauss_newton_terminal(&x, &mut hg) {
                                hg
                            } else {
                                h
                            };
                        }
                    }
                }
                st.grad_u = SVector::zeros();
                st.hux = SMatrix::zeros();
                st.huu = SMatrix::zeros();
                st.has_cost_hessian = m == 0;
                if m == 0 {
                    st.cost_hessian = StageHessian {
                        xx: st.hxx,
                        ux: st.hux,
                        uu: st.huu,
                    };
                }
            }
            let zero = st.cost * 0.0
                + zeroed(st.f.iter())
                + zeroed(st.a.iter())
                + zeroed(st.b.iter())
                + zeroed(st.grad_x.iter())
                + zeroed(st.grad_u.iter())
                + zeroed(st.hxx.iter())
                + zeroed(st.hux.iter())
                + zeroed(st.huu.iter());
            ok &= zero == 0.0;
        }
        let range = 0..(n + 1) * m;
        ok && self.path.g[range.clone()].iter().all(|v| v.is_finite())
            && self.path.gx[range.clone()]
                .iter()
                .all(|v| v.iter().all(|e| e.is_finite()))
            && self.path.gu[range]
                .iter()
                .all(|v| v.iter().all(|e| e.is_finite()))
    }
}

/// The sum of `v * 0` over the entries: 0 when all are finite, NaN otherwise, so one
/// comparison checks a block without a branch per entry.
#[inline(always)]
fn zeroed<'a>(values: impl Iterator<Item = &'a f64>) -> f64 {
    values.fold(0.0, |acc, v| acc + v * 0.0)
}
