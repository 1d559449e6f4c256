//! The whole discrete step `F(x, u)`, the rule's stages and the model's right-hand side
//! together, recorded on a compact operation tape at each point and swept
//! ([`super::step_sweep`]):
//!
//! - forward: the tangent of every node over all `NX + NU` inputs, `[f64; N]` lanes per
//!   node, so that the outputs' tangents are the Jacobian `[A B]` without any propagation
//!   through the stages;
//! - reverse, first order: the adjoint of every node for the weights `w`; the weighted
//!   Hessian is then the sum, over the nodes with second partials, of each node's adjoint
//!   times its second partials contracted with its operands' tangents. With all weights
//!   zero (a Gauss-Newton iteration) only the forward sweep runs.
//!
//! Recording happens at every evaluation, so a model that branches on its values is
//! differentiated on the branch it takes at that point, with no check or cache. The
//! recording computes the values and every node's local partial derivatives, so the
//! sweeps never look at the operation: every node is `v = phi(a, b)` with its two first
//! partials, and the sweeps run without a branch per node (a `match` over operation kinds
//! mispredicted its jump at most nodes and cost more than the arithmetic it saved, in
//! `perf`); the second partials go to one of two side lists (functions of one node, of
//! two), so that sums and differences have none. Affine maps of one node (negation, a
//! constant added or multiplied) record no node at all: a recorded number carries a factor
//! on its node, folded into the partials of the operations that use it. Measured in
//! `benches/derivatives.rs` (the README's "Speed").

use super::ops::{self, Binary, Unary};
use super::scalar_impl::{scalar_impls, with_width};
use super::step_sweep::{sweep, Bend, Node, Twist};
use super::StepDerivatives;
use nalgebra::{SMatrix, SVector};
use num_dual::{DualNum, DualStruct, Mappable};
use num_traits::{FromPrimitive, Inv, Num, One, Signed, Zero};
use std::cell::UnsafeCell;
use std::fmt;
use std::iter::{Product, Sum};
use std::ops::{
    Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Rem, RemAssign, Sub, SubAssign,
};

/// The most inputs (`NX + NU`) the tape differentiates.
pub(super) const MAX_INPUTS: usize = 32;

/// No node: a constant.
const NONE: u32 = u32::MAX;

/// An input's place on the tape (never swept).
const INPUT: Node = Node {
    a: 0,
    b: 0,
    ca: 0.0,
    cb: 0.0,
};

/// The record of one evaluation and the sweeps' scratch space (one per thread, reused,
/// so that a solve allocates nothing once the buffers have grown to the model's size).
pub(super) struct Tape {
    pub(super) nodes: Vec<Node>,
    /// The second partials of the nodes of one operand that have any.
    pub(super) bends: Vec<Bend>,
    /// The second partials of the nodes of two operands that have any.
    pub(super) twists: Vec<Twist>,
    /// `N` lanes per node.
    pub(super) tangents: Vec<f64>,
    pub(super) adjoints: Vec<f64>,
    /// The weighted Hessian over the inputs, `N` by `N` (its lower triangle).
    pub(super) hessian: Vec<f64>,
    /// The bits of the last argument of a sine or cosine and its sine and cosine, so that
    /// `x.sin()` and `x.cos()` of one value evaluate `sin_cos` once.
    trig: (u64, f64, f64),
    /// A recording is under way: a model that differentiates another model inside its
    /// right-hand side must not clear this one.
    busy: bool,
    /// An operand did not precede its node (a recorded number outlived its recording):
    /// the sweeps, which rely on the order, must not run on this tape.
    disordered: bool,
}

thread_local! {
    static TAPE: UnsafeCell<Tape> = const {
        UnsafeCell::new(Tape {
            nodes: Vec::new(),
            bends: Vec::new(),
            twists: Vec::new(),
            tangents: Vec::new(),
            adjoints: Vec::new(),
            hessian: Vec::new(),
            trig: (u64::MAX, 0.0, 0.0),
            busy: false,
            disordered: false,
        })
    };
}

/// Runs `f` on the thread's tape.
#[inline(always)]
fn with_tape<R>(f: impl FnOnce(&mut Tape) -> R) -> R {
    // Only the pointer inside `LocalKey::with`: with the recording's pushes inside its
    // closure, `with` was no longer inlined, and every recorded node paid a call.
    let t = TAPE.with(UnsafeCell::get);
    // SAFETY: the pointer is the live thread-local's (`with` panics once it is destroyed);
    // every caller's `f` is this module's own code, which runs no model code and does not
    // re-enter `with_tape`, so no other reference to the tape is live meanwhile.
    f(unsafe { &mut *t })
}

impl Tape {
    /// Appends `v = ca a + cb b` (to first order) and returns its id.
    #[inline(always)]
    fn node(&mut self, a: u32, b: u32, ca: f64, cb: f64) -> u32 {
        let k = self.nodes.len();
        // The order the sweeps rely on, checked here rather than in a pass over the tape
        // (without a branch: the flag is read once, before the sweeps).
        self.disordered |= (a as usize >= k) | (b as usize >= k);
        self.nodes.push(Node { a, b, ca, cb });
        k as u32
    }
}

/// A recording number: its value `v` and, unless it is a constant (`id = NONE`), the
/// node it is an affine function of, `v = c node + constant`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Rec {
    v: f64,
    id: u32,
    c: f64,
}

impl Rec {
    #[inline]
    fn constant(v: f64) -> Self {
        Self {
            v,
            id: NONE,
            c: 0.0,
        }
    }

    /// The value, read to decide something (recorded afresh at every point).
    #[inline]
    fn peek(&self) -> f64 {
        self.v
    }

    /// The same node with value `v` and factor `c`.
    #[inline]
    fn affine(self, v: f64, c: f64) -> Self {
        Self { v, id: self.id, c }
    }

    /// `p0 self + p1 o` with value `v` (a sum or difference: no second partials).
    #[inline(always)]
    fn push_linear(self, o: Self, v: f64, p0: f64, p1: f64) -> Self {
        let (ca, cb) = (p0 * self.c, p1 * o.c);
        let id = with_tape(|t| t.node(self.id, o.id, ca, cb));
        Self { v, id, c: 1.0 }
    }

    /// `phi(self)` with value `v` and derivatives `d1`, `d2` (with respect to `self`).
    #[inline(always)]
    fn push_unary(self, v: f64, d1: f64, d2: f64) -> Self {
        let (a, c) = (self.id, self.c);
        let (ca, h) = (d1 * c, d2 * c * c);
        let id = with_tape(|t| {
            let k = t.node(a, a, ca, 0.0);
            t.bends.push(Bend { k, a, h });
            k
        });
        Self { v, id, c: 1.0 }
    }

    /// `phi(self, o)` with value `v` and partials `p` (with respect to `self` and `o`).
    #[inline(always)]
    fn push_binary(self, o: Self, v: f64, p: [f64; 5]) -> Self {
        let (a, b, ca, cb) = (self.id, o.id, self.c, o.c);
        let h = [p[2] * ca * ca, p[3] * ca * cb, p[4] * cb * cb];
        let (pa, pb) = (p[0] * ca, p[1] * cb);
        let id = with_tape(|t| {
            let k = t.node(a, b, pa, pb);
            t.twists.push(Twist { k, a, b, h });
            k
        });
        Self { v, id, c: 1.0 }
    }

    /// The sine and cosine of `x`, from the last evaluation if it was of the same value.
    #[inline]
    fn trig(x: f64) -> (f64, f64) {
        with_tape(|t| {
            if t.trig.0 != x.to_bits() {
                let (s, c) = x.sin_cos();
                t.trig = (x.to_bits(), s, c);
            }
            (t.trig.1, t.trig.2)
        })
    }

    #[inline]
    fn un(self, op: Unary) -> Self {
        let x = self.v;
        if self.id == NONE {
            return Self::constant(ops::unary(op, x).0);
        }
        match op {
            Unary::Neg => self.affine(-x, -self.c),
            Unary::Sin => {
                let (s, c) = Self::trig(x);
                self.push_unary(s, c, -s)
            }
            Unary::Cos => {
                let (s, c) = Self::trig(x);
                self.push_unary(c, -s, -c)
            }
            _ => {
                let (v, d1, d2) = ops::unary(op, x);
                self.push_unary(v, d1, d2)
            }
        }
    }

    #[inline(always)]
    fn bin(self, op: Binary, o: Self) -> Self {
        let (x, y) = (self.v, o.v);
        match (self.id == NONE, o.id == NONE) {
            (true, true) => Self::constant(ops::binary(op, x, y).0),
            (false, true) => match op {
                Binary::Add => self.affine(x + y, self.c),
                Binary::Sub => self.affine(x - y, self.c),
                Binary::Mul => self.affine(x * y, self.c * y),
                Binary::Div => self.affine(x / y, self.c / y),
                _ => {
                    let (v, p) = ops::binary(op, x, y);
                    self.push_unary(v, p[0], p[2])
                }
            },
            (true, false) => match op {
                Binary::Add => o.affine(x + y, o.c),
                Binary::Sub => o.affine(x - y, -o.c),
                Binary::Mul => o.affine(x * y, x * o.c),
                _ => {
                    let (v, p) = ops::binary(op, x, y);
                    o.push_unary(v, p[1], p[4])
                }
            },
            (false, false) => match op {
                Binary::Add if self.id == o.id => self.affine(x + y, self.c + o.c),
                Binary::Sub if self.id == o.id => self.affine(x - y, self.c - o.c),
                Binary::Add => self.push_linear(o, x + y, 1.0, 1.0),
                Binary::Sub => self.push_linear(o, x - y, 1.0, -1.0),
                Binary::Mul => self.push_binary(o, x * y, [y, x, 0.0, 1.0, 0.0]),
                _ => {
                    let (v, p) = ops::binary(op, x, y);
                    self.push_binary(o, v, p)
                }
            },
        }
    }

    #[inline]
    fn sin_cos_pair(self) -> (Self, Self) {
        (self.un(Unary::Sin), self.un(Unary::Cos))
    }
}

scalar_impls!([][Rec]);

/// The derivatives of `step` (the discrete map, evaluated with the recording number) at
/// `(x, u)`: value, Jacobians and the `w`-weighted Hessian. `None` above
/// [`MAX_INPUTS`] inputs, and when the thread's tape is in use (a model differentiating
/// another inside its right-hand side); the caller then falls back to dual numbers.
pub(super) fn derivatives<const NX: usize, const NU: usize>(
    step: impl FnOnce(&[Rec; NX], &[Rec; NU]) -> [Rec; NX],
    x: &[f64; NX],
    u: &[f64; NU],
    w: &[f64; NX],
) -> Option<StepDerivatives<NX, NU>> {
    let n = NX + NU;
    if n > MAX_INPUTS || n == 0 {
        return None;
    }
    let free = with_tape(|t| {
        if t.busy {
            return false;
        }
        t.busy = true;
        t.nodes.clear();
        t.bends.clear();
        t.twists.clear();
        t.disordered = false;
        t.nodes.extend(std::iter::repeat_n(INPUT, n));
        t.trig = (u64::MAX, 0.0, 0.0);
        true
    });
    if !free {
        return None;
    }
    /// Frees the tape however the model's evaluation ends (a panic included).
    struct Release;
    impl Drop for Release {
        fn drop(&mut self) {
            with_tape(|t| t.busy = false);
        }
    }
    let release = Release;
    let xs: [Rec; NX] = std::array::from_fn(|i| Rec {
        v: x[i],
        id: i as u32,
        c: 1.0,
    });
    let us: [Rec; NU] = std::array::from_fn(|i| Rec {
        v: u[i],
        id: (NX + i) as u32,
        c: 1.0,
    });
    let out = step(&xs, &us);
    drop(release);
    let mut ids = [(NONE, 0.0); MAX_INPUTS];
    for (id, o) in ids.iter_mut().zip(&out) {
        *id = (o.id, o.c);
    }
    let ids = &ids[..NX];
    // Without weights (a Gauss-Newton iteration) there is no curvature to weigh: the
    // Hessian is zero, and only the tangents are swept.
    let weighted = w.iter().any(|&wi| wi != 0.0);
    with_tape(|t| {
        // Every operand precedes its node (checked as each node was recorded) and every
        // output is on the tape, unless a recorded number outlived its recording.
        let len = t.nodes.len();
        if t.disordered || ids.iter().any(|&(id, _)| id != NONE && id as usize >= len) {
            return None;
        }
        // Lanes in pairs, so that the lane loops run on whole SIMD registers (the extra
        // lane is zero throughout).
        let lanes = n.next_multiple_of(2);
        with_width!(lanes, N => sweep::<N>(t, n, ids, w, weighted));
        let (tangents, h) = (&t.tangents, &t.hessian);
        let m = lanes;
        // The sweep fills the Hessian's lower triangle.
        let low = |i: usize, j: usize| h[i.max(j) * m + i.min(j)];
        let mut d = StepDerivatives {
            f: SVector::from(out.map(|o| o.v)),
            a: SMatrix::zeros(),
            b: SMatrix::zeros(),
            hxx: SMatrix::zeros(),
            hux: SMatrix::zeros(),
            huu: SMatrix::zeros(),
        };
        if weighted {
            d.hxx = SMatrix::from_fn(low);
            d.hux = SMatrix::from_fn(|i, j| low(NX + i, j));
            d.huu = SMatrix::from_fn(|i, j| low(NX + i, NX + j));
        }
        for (i, &(id, c)) in ids.iter().enumerate() {
            if id == NONE {
                continue;
            }
            let row = &tangents[id as usize * m..id as usize * m + n];
            for j in 0..NX {
                d.a[(i, j)] = c * row[j];
            }
            for j in 0..NU {
                d.b[(i, j)] = c * row[NX + j];
            }
        }
        Some(d)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A recorded number kept from a longer recording names a node past the end of a
    /// shorter one: the derivatives are refused (the caller falls back to dual numbers),
    /// whether the number is an operand or an output.
    #[test]
    fn a_number_from_an_earlier_recording_is_refused() {
        let mut kept = None;
        let long = derivatives::<1, 1>(
            |x, u| {
                let mut v = x[0] * u[0];
                for _ in 0..20 {
                    v = v * x[0] + u[0].sin();
                }
                kept = Some(v);
                [v]
            },
            &[0.3],
            &[0.7],
            &[1.0],
        );
        assert!(long.is_some());
        let stale = kept.expect("recorded");
        for weight in [1.0, 0.0] {
            let used = derivatives::<1, 1>(|x, u| [x[0] * u[0] * stale], &[0.3], &[0.7], &[weight]);
            assert!(used.is_none());
            let returned = derivatives::<1, 1>(|_, _| [stale], &[0.3], &[0.7], &[weight]);
            assert!(returned.is_none());
        }
        // The tape is usable again afterwards.
        let d = derivatives::<1, 1>(|x, u| [x[0] * u[0]], &[0.3], &[0.7], &[2.0]).expect("fresh");
        assert_eq!((d.a[(0, 0)], d.b[(0, 0)]), (0.7, 0.3));
        assert_eq!(
            (d.hxx[(0, 0)], d.hux[(0, 0)], d.huu[(0, 0)]),
            (0.0, 2.0, 0.0)
        );
    }
}
