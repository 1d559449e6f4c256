//! Shared helpers of the model tests.

use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::{Dual2SVec64, DualSVec64, HyperDualSVec64};
use recede::model::{Dynamics, RhsDerivatives};

/// `f`, Jacobians and the `w`-weighted Hessian of `model.rhs` by forward-mode AD.
pub fn ad<M: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
    model: &M,
    x: &[f64; NX],
    u: &[f64; NU],
    w: &[f64; NX],
) -> RhsDerivatives<NX, NU> {
    let xd: [DualSVec64<NX>; NX] = std::array::from_fn(|i| DualSVec64::from_re(x[i]).derivative(i));
    let uc: [DualSVec64<NX>; NU] = std::array::from_fn(|i| DualSVec64::from_re(u[i]));
    let fx = model.rhs(&xd, &uc);
    let xc: [DualSVec64<NU>; NX] = std::array::from_fn(|i| DualSVec64::from_re(x[i]));
    let ud: [DualSVec64<NU>; NU] = std::array::from_fn(|i| DualSVec64::from_re(u[i]).derivative(i));
    let fu = model.rhs(&xc, &ud);
    let x2: [Dual2SVec64<NX>; NX] =
        std::array::from_fn(|i| Dual2SVec64::from_re(x[i]).derivative(i));
    let u2c: [Dual2SVec64<NX>; NU] = std::array::from_fn(|i| Dual2SVec64::from_re(u[i]));
    let fxx = model.rhs(&x2, &u2c);
    let x2c: [Dual2SVec64<NU>; NX] = std::array::from_fn(|i| Dual2SVec64::from_re(x[i]));
    let u2: [Dual2SVec64<NU>; NU] =
        std::array::from_fn(|i| Dual2SVec64::from_re(u[i]).derivative(i));
    let fuu = model.rhs(&x2c, &u2);
    let xm: [HyperDualSVec64<NX, NU>; NX] =
        std::array::from_fn(|i| HyperDualSVec64::from_re(x[i]).derivative1(i));
    let um: [HyperDualSVec64<NX, NU>; NU] =
        std::array::from_fn(|i| HyperDualSVec64::from_re(u[i]).derivative2(i));
    let fxu = model.rhs(&xm, &um);
    let mut out = RhsDerivatives::<NX, NU>::zeros();
    for i in 0..NX {
        out.f[i] = fx[i].re;
        let rx: SVector<f64, NX> = fx[i].eps.unwrap_generic(Const::<NX>, U1);
        let ru: SVector<f64, NU> = fu[i].eps.unwrap_generic(Const::<NU>, U1);
        out.fx.set_row(i, &rx.transpose());
        out.fu.set_row(i, &ru.transpose());
        let hxx: SMatrix<f64, NX, NX> = fxx[i].v2.unwrap_generic(Const::<NX>, Const::<NX>);
        let huu: SMatrix<f64, NU, NU> = fuu[i].v2.unwrap_generic(Const::<NU>, Const::<NU>);
        let hxu: SMatrix<f64, NX, NU> = fxu[i].eps1eps2.unwrap_generic(Const::<NX>, Const::<NU>);
        out.hxx += hxx * w[i];
        out.huu += huu * w[i];
        out.hux += hxu.transpose() * w[i];
    }
    out
}
