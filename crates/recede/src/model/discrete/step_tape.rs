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
//! recording computes the values and every node's local partial derivatives, so the
//! sweeps never look at the operation: every node is `v = phi(a, b)` with the same five
//! partials, and the sweeps run without a branch per node (a `match` over operation kinds
//! mispredicted its jump at most nodes and cost more than the arithmetic it saved, in
//! `perf`). Affine maps of one node (negation, a constant added or multiplied) record no
//! node at all: a recorded number carries a factor on its node, folded into the partials
//! of the operations that use it. Measured in `benches/derivatives.rs` (the README's
//! "Speed").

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

/// One recorded operation `v = phi(a, b)` (a function of one node has `b = a`, `cb = 0`)
/// with its partials: `ca = phi_a`, `cb = phi_b`, `h = [phi_aa, phi_ab, phi_bb]`.
#[derive(Debug, Clone, Copy)]
struct Node {
    a: u32,
    b: u32,
    ca: f64,
    cb: f64,
    h: [f64; 3],
}

/// An input's place on the tape (never swept).
const INPUT: Node = Node {
    a: 0,
    b: 0,
    ca: 0.0,
    cb: 0.0,
    h: [0.0; 3],
};

/// The record of one evaluation and the sweeps' scratch space (one per thread, reused,
/// so that a solve allocates nothing once the buffers have grown to the model's size).
struct Tape {
    nodes: Vec<Node>,
    /// `N` lanes per node.
    tangents: Vec<f64>,
    adjoints: Vec<f64>,
    /// The adjoints' tangents; the input nodes' rows end as the Hessian's rows.
    dadj: Vec<f64>,
    /// The bits of the last argument of a sine or cosine and its sine and cosine, so that
    /// `x.sin()` and `x.cos()` of one value evaluate `sin_cos` once.
    trig: (u64, f64, f64),
    /// A recording is under way: a model that differentiates another model inside its
    /// right-hand side must not clear this one.
    busy: bool,
}

thread_local! {
    static TAPE: UnsafeCell<Tape> = const {
        UnsafeCell::new(Tape {
            nodes: Vec::new(),
            tangents: Vec::new(),
            adjoints: Vec::new(),
            dadj: Vec::new(),
            trig: (u64::MAX, 0.0, 0.0),
            busy: false,
        })
    };
}

/// Runs `f` on the thread's tape.
#[inline(always)]
fn with_tape<R>(f: impl FnOnce(&mut Tape) -> R) -> R {
    // SAFETY: every caller's `f` is this module's own code, which runs no model code and
    // does not re-enter `with_tape`, so no other reference to the tape is live meanwhile.
    TAPE.with(|t| f(unsafe { &mut *t.get() }))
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

    /// The same node with value `v` and factor `c`.
    #[inline]
    fn affine(self, v: f64, c: f64) -> Self {
        Self { v, id: self.id, c }
    }

    #[inline]
    fn push(node: Node, v: f64) -> Self {
        let id = with_tape(|t| {
            t.nodes.push(node);
            (t.nodes.len() - 1) as u32
        });
        Self { v, id, c: 1.0 }
    }

    /// `phi(self)` with value `v` and derivatives `d1`, `d2` (with respect to `self`).
    #[inline]
    fn push_unary(self, v: f64, d1: f64, d2: f64) -> Self {
        let c = self.c;
        let node = Node {
            a: self.id,
            b: self.id,
            ca: d1 * c,
            cb: 0.0,
            h: [d2 * c * c, 0.0, 0.0],
        };
        Self::push(node, v)
    }

    /// `phi(self, o)` with value `v` and partials `p` (with respect to `self` and `o`).
    #[inline]
    fn push_binary(self, o: Self, v: f64, p: [f64; 5]) -> Self {
        let (ca, cb) = (self.c, o.c);
        let node = Node {
            a: self.id,
            b: o.id,
            ca: p[0] * ca,
            cb: p[1] * cb,
            h: [p[2] * ca * ca, p[3] * ca * cb, p[4] * cb * cb],
        };
        Self::push(node, v)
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

    #[inline]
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
                Binary::Add => self.push_binary(o, x + y, [1.0, 1.0, 0.0, 0.0, 0.0]),
                Binary::Sub => self.push_binary(o, x - y, [1.0, -1.0, 0.0, 0.0, 0.0]),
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
    with_tape(|t| {
        // Every operand precedes its node, which the sweeps rely on: true by construction,
        // unless a recorded number outlived its recording.
        let len = t.nodes.len();
        let ordered = t
            .nodes
            .iter()
            .enumerate()
            .skip(n)
            .all(|(k, node)| (node.a as usize) < k && (node.b as usize) < k);
        if !ordered || ids.iter().any(|&(id, _)| id != NONE && id as usize >= len) {
            return None;
        }
        // Lanes in pairs, so that the lane loops run on whole SIMD registers (the extra
        // lane is zero throughout).
        let lanes = n.next_multiple_of(2);
        with_width!(lanes, N => sweep::<N>(t, n, ids, w));
        let (tangents, dadj) = (&t.tangents, &t.dadj);
        let m = lanes;
        let mut d = StepDerivatives {
            f: SVector::from(out.map(|o| o.v)),
            a: SMatrix::zeros(),
            b: SMatrix::zeros(),
            hxx: SMatrix::from_fn(|i, j| dadj[i * m + j]),
            hux: SMatrix::from_fn(|i, j| dadj[(NX + i) * m + j]),
            huu: SMatrix::from_fn(|i, j| dadj[(NX + i) * m + NX + j]),
        };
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

/// Both sweeps over the recorded tape with `N >= inputs` lanes (the inputs are the first
/// `inputs` nodes, every operand precedes its node), the outputs `(node, factor)`
/// weighted by `w`.
fn sweep<const N: usize>(t: &mut Tape, inputs: usize, ids: &[(u32, f64)], w: &[f64]) {
    let len = t.nodes.len();
    if t.tangents.len() < len * N {
        t.tangents.resize(len * N, 0.0);
    }
    let tangents = rows_mut::<N>(&mut t.tangents[..len * N]);
    for (k, row) in tangents[..inputs].iter_mut().enumerate() {
        *row = [0.0; N];
        row[k] = 1.0;
    }
    forward::<N>(&t.nodes, inputs, tangents);
    if t.adjoints.len() < len {
        t.adjoints.resize(len, 0.0);
    }
    if t.dadj.len() < len * N {
        t.dadj.resize(len * N, 0.0);
    }
    let dadj = &mut t.dadj[..len * N];
    dadj.fill(0.0);
    if w.iter().all(|&wi| wi == 0.0) {
        // No curvature to weigh (a Gauss-Newton iteration): the Hessian is zero.
        return;
    }
    let adjoints = &mut t.adjoints[..len];
    adjoints.fill(0.0);
    for (&(id, c), &wi) in ids.iter().zip(w) {
        if id != NONE {
            adjoints[id as usize] += c * wi;
        }
    }
    reverse::<N>(
        &t.nodes,
        inputs,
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

/// The tangent sweep from node `start` on (the rows before it seeded). Every node's
/// operands precede it (checked by the caller), `t` has a row per node.
fn forward<const N: usize>(nodes: &[Node], start: usize, t: &mut [[f64; N]]) {
    assert!(t.len() >= nodes.len());
    for (k, node) in nodes.iter().enumerate().skip(start) {
        let (a, b) = (node.a as usize, node.b as usize);
        // SAFETY: `a, b < k < nodes.len() <= t.len()` (the caller's ordering check and the
        // assertion above), and `out` is row `k`, distinct from rows `a` and `b`.
        unsafe {
            let base = t.as_mut_ptr();
            let (ta, tb) = (&*base.add(a), &*base.add(b));
            let out = &mut *base.add(k);
            for j in 0..N {
                out[j] = node.ca * ta[j] + node.cb * tb[j];
            }
        }
    }
}

/// The adjoint sweep down to node `start`, differentiated along the tangents (forward
/// over reverse): each node carries its adjoint and the adjoint's gradient; the input
/// nodes end with the Hessian's rows. Every node's operands precede it (checked by the
/// caller), `t`, `adj` and `d` have an entry per node.
fn reverse<const N: usize>(
    nodes: &[Node],
    start: usize,
    t: &[[f64; N]],
    adj: &mut [f64],
    d: &mut [[f64; N]],
) {
    let len = nodes.len();
    assert!(t.len() >= len && adj.len() >= len && d.len() >= len);
    for k in (start..len).rev() {
        let node = &nodes[k];
        let (a, b) = (node.a as usize, node.b as usize);
        // SAFETY: `a, b < k < len`, within every slice (the caller's ordering check and
        // the assertion above); row `k` of `d` is read before rows `a` and `b` (which may
        // be one and the same) are updated, one after the other.
        unsafe {
            let ak = *adj.get_unchecked(k);
            *adj.get_unchecked_mut(a) += node.ca * ak;
            *adj.get_unchecked_mut(b) += node.cb * ak;
            let (eaa, eab, ebb) = (ak * node.h[0], ak * node.h[1], ak * node.h[2]);
            let dk = *d.get_unchecked(k);
            let (ta, tb) = (t.get_unchecked(a), t.get_unchecked(b));
            let da = d.get_unchecked_mut(a);
            for j in 0..N {
                da[j] += node.ca * dk[j] + eaa * ta[j] + eab * tb[j];
            }
            let db = d.get_unchecked_mut(b);
            for j in 0..N {
                db[j] += node.cb * dk[j] + eab * ta[j] + ebb * tb[j];
            }
        }
    }
}
