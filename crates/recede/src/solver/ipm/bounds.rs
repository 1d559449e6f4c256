//! The box bounds of one block of variables (a stage's states, or its controls) in each
//! pass of the iteration: complementarity products, barrier condensing, multiplier steps
//! and step limits, the log-barrier sum and the multiplier update. Each pass visits the
//! entries in order, the lower bound before the upper one, so the state and control blocks
//! share one code path with the accumulation order of a hand-written loop.

use super::LogSum;
use nalgebra::{SMatrix, SVector};

/// One block's bounds, values and bound multipliers (an infinite bound has none).
#[derive(Clone, Copy)]
pub(super) struct BoxBlock<'a, const D: usize> {
    pub lo: &'a SVector<f64, D>,
    pub hi: &'a SVector<f64, D>,
    pub value: &'a SVector<f64, D>,
    pub zl: &'a SVector<f64, D>,
    pub zu: &'a SVector<f64, D>,
}

/// `1 + 4 eps`: the margin by which a product test of a step limit errs toward dividing.
const SAFE: f64 = 1.0 + 4.0 * f64::EPSILON;

/// Running sums of the complementarity pass.
pub(super) struct Products<F: FnMut(f64)> {
    /// Receives every product `distance * multiplier`.
    pub product: F,
    /// Sum of the bound multipliers.
    pub sum: f64,
    /// Number of finite bounds.
    pub count: usize,
}

/// The step limits and barrier slope that the direction pass accumulates.
pub(super) struct StepLimits {
    pub alpha_primal: f64,
    pub alpha_dual: f64,
    pub slope: f64,
    pub tau: f64,
}

impl StepLimits {
    /// Fraction to the boundary: `value + a step >= (1 - tau) value`.
    #[inline(always)]
    pub fn limit(tau: f64, a: &mut f64, value: f64, step: f64) {
        // The division only where the limit may bind (`tau value < a |step|`, with a
        // margin of a few rounding errors so that the `min` keeps the exact result).
        if step < 0.0 && tau * value < -*a * step * SAFE {
            *a = a.min(-tau * value / step);
        }
    }

    /// The same for a relative step `r = step / value` (`value + a step >= (1 - tau) value`
    /// is `a <= -tau / r` for `r < 0`).
    #[inline(always)]
    pub fn limit_relative(tau: f64, a: &mut f64, r: f64) {
        if r < 0.0 && tau < -*a * r * SAFE {
            *a = a.min(-tau / r);
        }
    }
}

impl<const D: usize> BoxBlock<'_, D> {
    /// Pushes each `distance * multiplier`, sums the multipliers, and writes the inverse
    /// distances (0 for an infinite bound) for the condensing and direction passes.
    #[inline(always)]
    pub fn products<F: FnMut(f64)>(
        &self,
        out: &mut Products<F>,
        inv_lo: &mut SVector<f64, D>,
        inv_hi: &mut SVector<f64, D>,
    ) {
        for i in 0..D {
            inv_lo[i] = 0.0;
            inv_hi[i] = 0.0;
            if self.lo[i].is_finite() {
                let d = self.value[i] - self.lo[i];
                (out.product)(d * self.zl[i]);
                out.sum += self.zl[i];
                out.count += 1;
                inv_lo[i] = 1.0 / d;
            }
            if self.hi[i].is_finite() {
                let d = self.hi[i] - self.value[i];
                (out.product)(d * self.zu[i]);
                out.sum += self.zu[i];
                out.count += 1;
                inv_hi[i] = 1.0 / d;
            }
        }
    }
}

impl<const D: usize> BoxBlock<'_, D> {
    /// Calls `push(distance, its step, multiplier, its step)` for each finite bound, for
    /// the primal `step` and the multipliers' steps `dzl`, `dzu` (the distance to an upper
    /// bound moves by `-step`).
    #[inline(always)]
    pub fn with_steps(
        &self,
        step: &SVector<f64, D>,
        (dzl, dzu): (&SVector<f64, D>, &SVector<f64, D>),
        push: &mut impl FnMut(f64, f64, f64, f64),
    ) {
        for i in 0..D {
            if self.lo[i].is_finite() {
                push(self.value[i] - self.lo[i], step[i], self.zl[i], dzl[i]);
            }
            if self.hi[i].is_finite() {
                push(self.hi[i] - self.value[i], -step[i], self.zu[i], dzu[i]);
            }
        }
    }
}

/// One block's inverse distances to its bounds (0 for an infinite bound, whose multiplier
/// is 0 too, so that it drops out of every barrier term without a branch).
#[derive(Clone, Copy)]
pub(super) struct Inverses<'a, const D: usize> {
    pub lo: &'a SVector<f64, D>,
    pub hi: &'a SVector<f64, D>,
    pub zl: &'a SVector<f64, D>,
    pub zu: &'a SVector<f64, D>,
}

impl<const D: usize> Inverses<'_, D> {
    /// Adds the barrier terms: `z / d` on the Hessian's diagonal, `-+ mu / d` on the
    /// gradient.
    #[inline(always)]
    pub fn condense(&self, mu: f64, hess: &mut SMatrix<f64, D, D>, grad: &mut SVector<f64, D>) {
        for i in 0..D {
            hess[(i, i)] += self.zl[i] * self.lo[i] + self.zu[i] * self.hi[i];
            grad[i] += mu * (self.hi[i] - self.lo[i]);
        }
    }

    /// The bound multipliers' steps for the primal `step` (0 for an infinite bound), their
    /// contribution to the barrier slope, and the fraction-to-the-boundary limits.
    #[inline(always)]
    pub fn directions(
        &self,
        step: &SVector<f64, D>,
        mu: f64,
        dzl: &mut SVector<f64, D>,
        dzu: &mut SVector<f64, D>,
        out: &mut StepLimits,
    ) {
        let tau = out.tau;
        for i in 0..D {
            let dv = step[i];
            let (il, iu) = (self.lo[i], self.hi[i]);
            let (zl, zu) = (self.zl[i], self.zu[i]);
            dzl[i] = mu * il - zl - zl * il * dv;
            dzu[i] = mu * iu - zu + zu * iu * dv;
            out.slope += mu * dv * (iu - il);
            // The distances move by `dv` and `-dv`: relative steps `dv / d`, `-dv / d`.
            StepLimits::limit_relative(tau, &mut out.alpha_primal, dv * il);
            StepLimits::limit_relative(tau, &mut out.alpha_primal, -dv * iu);
            StepLimits::limit(tau, &mut out.alpha_dual, zl, dzl[i]);
            StepLimits::limit(tau, &mut out.alpha_dual, zu, dzu[i]);
        }
    }
}

/// Pushes the distance of `value` to each finite bound into the log-barrier sum.
#[inline(always)]
pub(super) fn log_distances<const D: usize>(
    lo: &SVector<f64, D>,
    hi: &SVector<f64, D>,
    value: &SVector<f64, D>,
    log: &mut LogSum,
) {
    for i in 0..D {
        if lo[i].is_finite() {
            log.push(value[i] - lo[i]);
        }
        if hi[i].is_finite() {
            log.push(hi[i] - value[i]);
        }
    }
}

/// Moves the bound multipliers by `alpha_dual` times their steps and keeps each within
/// `clamp(z, distance)` of its barrier value, at the new primal `value`.
#[inline(always)]
pub(super) fn update_multipliers<const D: usize>(
    lo: &SVector<f64, D>,
    hi: &SVector<f64, D>,
    value: &SVector<f64, D>,
    (zl, zu): (&mut SVector<f64, D>, &mut SVector<f64, D>),
    (dzl, dzu): (&SVector<f64, D>, &SVector<f64, D>),
    alpha_dual: f64,
    clamp: impl Fn(f64, f64) -> f64,
) {
    for i in 0..D {
        if lo[i].is_finite() {
            let z = zl[i] + alpha_dual * dzl[i];
            zl[i] = clamp(z, value[i] - lo[i]);
        }
        if hi[i].is_finite() {
            let z = zu[i] + alpha_dual * dzu[i];
            zu[i] = clamp(z, hi[i] - value[i]);
        }
    }
}
