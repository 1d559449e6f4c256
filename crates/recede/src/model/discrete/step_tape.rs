//! The whole discrete step `F(x, u)`, the rule's stages and the model's right-hand side
//! together, recorded on a compact operation tape at each point and swept twice:
//!
//! - forward: the tangent of every node over all `NX + NU` inputs, `[f64; N]` lanes per
//!   node, so that the outputs' tangents are the Jacobian `[A B]` without any propagation
//!   through the stages;
//! - reverse, differentiated along the tangents (forward over reverse): the adjoint of
//!   every node for the weights `w` and its gradient, which at the inputs is the weighted
//!   Hessian.
//!
//! Recording happens at every evaluation, so a model that branches on its values is
//! differentiated on the branch it takes at that point, with no check or cache. The
//! recording itself computes the values and the local partial derivatives; the
//! operations whose partials are their operands (sums, products, affine maps of one node)
//! store none, and the sweeps treat each kind on its own instead of multiplying by zeros.
//! Why this shape and not the earlier per-point recording propagated through the RK4
//! stages: measured in `benches/derivatives.rs` (the README's "Speed").

use super::ops::{self, Binary, Unary};
use super::scalar_impl::{scalar_impls, with_width};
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

/// One recorded operation; its result is the node of the same index.
#[derive(Debug, Clone, Copy)]
enum Op {
    /// The input of the same index.
    Input,
    /// `ca a + cb b + constant`: sums and differences, with the factors of any
    /// [`Op::Scale`] operands folded in (so that those drop out of the sweeps).
    Lin(u32, u32, f64, f64),
    Mul(u32, u32),
    /// `c a + constant`: negation, a constant added, subtracted or multiplied.
    Scale(u32, f64),
    /// `phi(a)` with its first and second derivatives.
    Unary(u32, f64, f64),
    /// `phi(a, b)` with its partials `[phi_a, phi_b, phi_aa, phi_ab, phi_bb]` at the
    /// given index of [`Tape::partials`].
    Binary(u32, u32, u32),
}

impl Op {
    /// The nodes this operation reads.
    #[inline]
    fn args(self) -> (u32, u32) {
        match self {
            Op::Input => (NONE, NONE),
            Op::Scale(a, _) | Op::Unary(a, _, _) => (a, NONE),
            Op::Lin(a, b, _, _) | Op::Mul(a, b) | Op::Binary(a, b, _) => (a, b),
        }
    }
}

/// The record of one evaluation and the sweeps' scratch space (one per thread, reused,
/// so that a solve allocates nothing once the buffers have grown to the model's size).
struct Tape {
    ops: Vec<Op>,
    values: Vec<f64>,
    partials: Vec<[f64; 5]>,
    /// The operations that reach an output, renumbered densely, and their values: what
    /// the sweeps run over.
    live_ops: Vec<Op>,
    live_values: Vec<f64>,
    /// Per recorded node: its index among the live ones (`NONE`: dead).
    index: Vec<u32>,
    /// `N` lanes per node.
    tangents: Vec<f64>,
    adjoints: Vec<f64>,
    /// The adjoints' tangents; the input nodes' rows end as the Hessian's rows.
    dadj: Vec<f64>,
    /// The argument node of the last sine or cosine and its sine and cosine, so that
    /// `x.sin()` and `x.cos()` of one node evaluate `sin_cos` once.
    trig: (u32, f64, f64),
    /// A recording is under way: a model that differentiates another model inside its
    /// right-hand side must not clear this one.
    busy: bool,
}

impl Tape {
    #[inline]
    fn push(&mut self, op: Op, v: f64) -> u32 {
        self.ops.push(op);
        self.values.push(v);
        (self.ops.len() - 1) as u32
    }

    /// Node `a` times `c` as an unscaled node and a factor: through `a`'s own factor if
    /// `a` is an [`Op::Scale`].
    #[inline]
    fn unscale(&self, a: u32, c: f64) -> (u32, f64) {
        match self.ops.get(a as usize) {
            Some(&Op::Scale(s, k)) => (s, c * k),
            _ => (a, c),
        }
    }

    /// Keeps the operations that reach the outputs `ids` (renumbered into
    /// [`Tape::live_ops`], the inputs first) and renames `ids` accordingly.
    fn compact(&mut self, inputs: usize, ids: &mut [u32]) {
        let len = self.ops.len();
        self.index.clear();
        self.index.resize(len, NONE);
        for &id in ids.iter().filter(|&&id| id != NONE) {
            self.index[id as usize] = 0;
        }
        for k in (inputs..len).rev() {
            if self.index[k] == NONE {
                continue;
            }
            let (a, b) = self.ops[k].args();
            for arg in [a, b] {
                if arg != NONE {
                    self.index[arg as usize] = 0;
                }
            }
        }
        self.live_ops.clear();
        self.live_values.clear();
        let index = &mut self.index;
        for k in 0..len {
            if k >= inputs && index[k] == NONE {
                continue;
            }
            index[k] = self.live_ops.len() as u32;
            let op = match self.ops[k] {
                Op::Input => Op::Input,
                Op::Lin(a, b, ca, cb) => Op::Lin(index[a as usize], index[b as usize], ca, cb),
                Op::Mul(a, b) => Op::Mul(index[a as usize], index[b as usize]),
                Op::Scale(a, c) => Op::Scale(index[a as usize], c),
                Op::Unary(a, d1, d2) => Op::Unary(index[a as usize], d1, d2),
                Op::Binary(a, b, i) => Op::Binary(index[a as usize], index[b as usize], i),
            };
            self.live_ops.push(op);
            self.live_values.push(self.values[k]);
        }
        for id in ids.iter_mut().filter(|id| **id != NONE) {
            *id = index[*id as usize];
        }
    }
}

thread_local! {
    static TAPE: UnsafeCell<Tape> = const {
        UnsafeCell::new(Tape {
            ops: Vec::new(),
            values: Vec::new(),
            partials: Vec::new(),
            live_ops: Vec::new(),
            live_values: Vec::new(),
            index: Vec::new(),
            tangents: Vec::new(),
            adjoints: Vec::new(),
            dadj: Vec::new(),
            trig: (NONE, 0.0, 0.0),
            busy: false,
        })
    };
}

/// Runs `f` on the thread's tape.
#[inline]
fn with_tape<R>(f: impl FnOnce(&mut Tape) -> R) -> R {
    // SAFETY: every caller's `f` is this module's own code, which runs no model code and
    // does not re-enter `with_tape`, so no other reference to the tape is live meanwhile.
    TAPE.with(|t| f(unsafe { &mut *t.get() }))
}

/// A recording number: its value and its node (`NONE` for constants).
#[derive(Debug, Clone, Copy)]
pub(super) struct Rec {
    v: f64,
    id: u32,
}

impl Rec {
    #[inline]
    fn constant(v: f64) -> Self {
        Self { v, id: NONE }
    }

    #[inline]
    fn push(op: Op, v: f64) -> Self {
        let id = with_tape(|t| t.push(op, v));
        Self { v, id }
    }

    /// `ca a + cb b` (plus a constant), through the factors of scaled operands.
    #[inline]
    fn push_lin(a: u32, b: u32, ca: f64, cb: f64, v: f64) -> Self {
        let id = with_tape(|t| {
            let ((a, ca), (b, cb)) = (t.unscale(a, ca), t.unscale(b, cb));
            t.push(Op::Lin(a, b, ca, cb), v)
        });
        Self { v, id }
    }

    /// `c a` (plus a constant), through the factor of a scaled operand.
    #[inline]
    fn push_scale(a: u32, c: f64, v: f64) -> Self {
        let id = with_tape(|t| {
            let (a, c) = t.unscale(a, c);
            t.push(Op::Scale(a, c), v)
        });
        Self { v, id }
    }

    /// `phi(a)` with `phi'`, `phi''`, through the factor of a scaled operand.
    #[inline]
    fn push_unary(a: u32, d1: f64, d2: f64, v: f64) -> Self {
        let id = with_tape(|t| {
            let (a, c) = t.unscale(a, 1.0);
            t.push(Op::Unary(a, d1 * c, d2 * c * c), v)
        });
        Self { v, id }
    }

    #[inline]
    fn push_binary(a: u32, b: u32, v: f64, p: [f64; 5]) -> Self {
        let id = with_tape(|t| {
            let ((a, ca), (b, cb)) = (t.unscale(a, 1.0), t.unscale(b, 1.0));
            let p = [
                p[0] * ca,
                p[1] * cb,
                p[2] * ca * ca,
                p[3] * ca * cb,
                p[4] * cb * cb,
            ];
            t.partials.push(p);
            let i = (t.partials.len() - 1) as u32;
            t.push(Op::Binary(a, b, i), v)
        });
        Self { v, id }
    }

    /// The sine and cosine of this node's value, from the last evaluation if it was of
    /// the same node.
    #[inline]
    fn trig(self) -> (f64, f64) {
        with_tape(|t| {
            if t.trig.0 != self.id {
                let (s, c) = self.v.sin_cos();
                t.trig = (self.id, s, c);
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
        let a = self.id;
        match op {
            Unary::Neg => Self::push_scale(a, -1.0, -x),
            Unary::Sin => {
                let (s, c) = self.trig();
                Self::push_unary(a, c, -s, s)
            }
            Unary::Cos => {
                let (s, c) = self.trig();
                Self::push_unary(a, -s, -c, c)
            }
            _ => {
                let (v, d1, d2) = ops::unary(op, x);
                Self::push_unary(a, d1, d2, v)
            }
        }
    }

    #[inline]
    fn bin(self, op: Binary, o: Self) -> Self {
        let (x, y) = (self.v, o.v);
        match (self.id == NONE, o.id == NONE) {
            (true, true) => Self::constant(ops::binary(op, x, y).0),
            (false, true) => {
                let a = self.id;
                match op {
                    Binary::Add => Self::push_scale(a, 1.0, x + y),
                    Binary::Sub => Self::push_scale(a, 1.0, x - y),
                    Binary::Mul => Self::push_scale(a, y, x * y),
                    Binary::Div => Self::push_scale(a, 1.0 / y, x / y),
                    _ => {
                        let (v, p) = ops::binary(op, x, y);
                        Self::push_unary(a, p[0], p[2], v)
                    }
                }
            }
            (true, false) => {
                let b = o.id;
                match op {
                    Binary::Add => Self::push_scale(b, 1.0, x + y),
                    Binary::Sub => Self::push_scale(b, -1.0, x - y),
                    Binary::Mul => Self::push_scale(b, x, x * y),
                    _ => {
                        let (v, p) = ops::binary(op, x, y);
                        Self::push_unary(b, p[1], p[4], v)
                    }
                }
            }
            (false, false) => {
                let (a, b) = (self.id, o.id);
                match op {
                    Binary::Add => Self::push_lin(a, b, 1.0, 1.0, x + y),
                    Binary::Sub => Self::push_lin(a, b, 1.0, -1.0, x - y),
                    Binary::Mul => Self::push(Op::Mul(a, b), x * y),
                    _ => {
                        let (v, p) = ops::binary(op, x, y);
                        Self::push_binary(a, b, v, p)
                    }
                }
            }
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
        t.ops.clear();
        t.values.clear();
        t.partials.clear();
        t.trig = (NONE, 0.0, 0.0);
        t.ops.extend(std::iter::repeat_n(Op::Input, n));
        t.values.extend_from_slice(x);
        t.values.extend_from_slice(u);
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
    });
    let us: [Rec; NU] = std::array::from_fn(|i| Rec {
        v: u[i],
        id: (NX + i) as u32,
    });
    let out = step(&xs, &us);
    drop(release);
    let mut ids = [NONE; MAX_INPUTS];
    for (id, o) in ids.iter_mut().zip(&out) {
        *id = o.id;
    }
    let ids = &mut ids[..NX];
    Some(with_tape(|t| {
        t.compact(n, ids);
        with_width!(n, N => sweep::<N>(t, ids, w));
        let (tangents, dadj) = (&t.tangents, &t.dadj);
        let mut d = StepDerivatives {
            f: SVector::from(out.map(|o| o.v)),
            a: SMatrix::zeros(),
            b: SMatrix::zeros(),
            hxx: SMatrix::from_fn(|i, j| dadj[i * n + j]),
            hux: SMatrix::from_fn(|i, j| dadj[(NX + i) * n + j]),
            huu: SMatrix::from_fn(|i, j| dadj[(NX + i) * n + NX + j]),
        };
        for (i, &id) in ids.iter().enumerate() {
            if id == NONE {
                continue;
            }
            let row = &tangents[id as usize * n..(id as usize + 1) * n];
            for j in 0..NX {
                d.a[(i, j)] = row[j];
            }
            for j in 0..NU {
                d.b[(i, j)] = row[NX + j];
            }
        }
        d
    }))
}

/// Both sweeps over the recorded tape with `N` input lanes, the outputs `ids` weighted
/// by `w`.
fn sweep<const N: usize>(t: &mut Tape, ids: &[u32], w: &[f64]) {
    let len = t.live_ops.len();
    if t.tangents.len() < len * N {
        t.tangents.resize(len * N, 0.0);
    }
    let tangents = rows_mut::<N>(&mut t.tangents[..len * N]);
    forward::<N>(&t.live_ops, &t.live_values, &t.partials, tangents);
    if t.adjoints.len() < len {
        t.adjoints.resize(len, 0.0);
    }
    if t.dadj.len() < len * N {
        t.dadj.resize(len * N, 0.0);
    }
    let adjoints = &mut t.adjoints[..len];
    adjoints.fill(0.0);
    for (&id, &wi) in ids.iter().zip(w) {
        if id != NONE {
            adjoints[id as usize] += wi;
        }
    }
    let dadj = &mut t.dadj[..len * N];
    dadj.fill(0.0);
    reverse::<N>(
        &t.live_ops,
        &t.live_values,
        &t.partials,
        rows::<N>(&t.tangents[..len * N]),
        adjoints,
        rows_mut::<N>(dadj),
    );
}

/// `v` as rows of `N` (`N >= 1`, `v.len()` a multiple of `N`).
#[inline]
fn rows<const N: usize>(v: &[f64]) -> &[[f64; N]] {
    // SAFETY: `[f64; N]` has the size of `N` `f64`s and their alignment, and the length
    // keeps the view inside `v` (what `slice::as_chunks` does from Rust 1.88).
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<[f64; N]>(), v.len() / N) }
}

/// The mutable [`rows`].
#[inline]
fn rows_mut<const N: usize>(v: &mut [f64]) -> &mut [[f64; N]] {
    // SAFETY: as in `rows`; the borrow of `v` is moved into the view.
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr().cast::<[f64; N]>(), v.len() / N) }
}

/// The tangent sweep: input `j` gets the unit vector `e_j`.
fn forward<const N: usize>(ops: &[Op], values: &[f64], partials: &[[f64; 5]], t: &mut [[f64; N]]) {
    for (k, op) in ops.iter().enumerate() {
        let (done, rest) = t.split_at_mut(k);
        let out = &mut rest[0];
        match *op {
            Op::Input => {
                *out = [0.0; N];
                out[k] = 1.0;
            }
            Op::Lin(a, b, ca, cb) => {
                let (ta, tb) = (&done[a as usize], &done[b as usize]);
                for j in 0..N {
                    out[j] = ca * ta[j] + cb * tb[j];
                }
            }
            Op::Mul(a, b) => {
                let (a, b) = (a as usize, b as usize);
                let (va, vb) = (values[a], values[b]);
                let (ta, tb) = (&done[a], &done[b]);
                for j in 0..N {
                    out[j] = vb * ta[j] + va * tb[j];
                }
            }
            Op::Scale(a, c) | Op::Unary(a, c, _) => {
                let ta = &done[a as usize];
                for j in 0..N {
                    out[j] = c * ta[j];
                }
            }
            Op::Binary(a, b, i) => {
                let p = &partials[i as usize];
                let (ta, tb) = (&done[a as usize], &done[b as usize]);
                for j in 0..N {
                    out[j] = p[0] * ta[j] + p[1] * tb[j];
                }
            }
        }
    }
}

/// `d[a] += c dv + e ta` lane by lane.
#[inline(always)]
fn axpy2<const N: usize>(d: &mut [f64; N], c: f64, dv: &[f64; N], e: f64, ta: &[f64; N]) {
    for j in 0..N {
        d[j] += c * dv[j] + e * ta[j];
    }
}

/// The adjoint sweep, differentiated along the tangents (forward over reverse): each node
/// carries its adjoint and the adjoint's gradient; the input nodes end with the
/// Hessian's rows.
fn reverse<const N: usize>(
    ops: &[Op],
    values: &[f64],
    partials: &[[f64; 5]],
    t: &[[f64; N]],
    adj: &mut [f64],
    d: &mut [[f64; N]],
) {
    for k in (0..ops.len()).rev() {
        let ak = adj[k];
        let (lo, hi) = d.split_at_mut(k);
        let dk = &hi[0];
        match ops[k] {
            Op::Input => {}
            Op::Lin(a, b, ca, cb) => {
                let (a, b) = (a as usize, b as usize);
                adj[a] += ca * ak;
                adj[b] += cb * ak;
                for j in 0..N {
                    lo[a][j] += ca * dk[j];
                }
                for j in 0..N {
                    lo[b][j] += cb * dk[j];
                }
            }
            Op::Mul(a, b) => {
                let (a, b) = (a as usize, b as usize);
                let (va, vb) = (values[a], values[b]);
                adj[a] += vb * ak;
                adj[b] += va * ak;
                axpy2(&mut lo[a], vb, dk, ak, &t[b]);
                axpy2(&mut lo[b], va, dk, ak, &t[a]);
            }
            Op::Scale(a, c) => {
                let a = a as usize;
                adj[a] += c * ak;
                for j in 0..N {
                    lo[a][j] += c * dk[j];
                }
            }
            Op::Unary(a, d1, d2) => {
                let a = a as usize;
                adj[a] += d1 * ak;
                axpy2(&mut lo[a], d1, dk, ak * d2, &t[a]);
            }
            Op::Binary(a, b, i) => {
                let (a, b) = (a as usize, b as usize);
                let p = partials[i as usize];
                adj[a] += p[0] * ak;
                adj[b] += p[1] * ak;
                let (caa, cab, cbb) = (ak * p[2], ak * p[3], ak * p[4]);
                let (ta, tb) = (&t[a], &t[b]);
                for j in 0..N {
                    lo[a][j] += p[0] * dk[j] + caa * ta[j] + cab * tb[j];
                }
                for j in 0..N {
                    lo[b][j] += p[1] * dk[j] + cab * ta[j] + cbb * tb[j];
                }
            }
        }
    }
}
