//! A second-order operation tape: the number type [`Taped`] records every elementary
//! operation of a model's right-hand side with its first and second local partial
//! derivatives, and three sweeps over the record give the Jacobian and any weighted
//! Hessian of the function at the recorded point:
//!
//! - forward: the tangent (gradient with respect to the inputs) of every node, whose
//!   values at the outputs are the Jacobian;
//! - reverse, differentiated along the tangents (forward over reverse): the adjoint of
//!   every node for the output weights and the gradient of that adjoint, which at the
//!   inputs are the rows of the weighted Hessian.
//!
//! The point is recorded afresh at every evaluation, so models that branch on values
//! (comparisons, `abs`, `max`) are differentiated correctly on the branch taken.

use super::ops::{self, Binary, Unary};
use num_dual::{DualNum, DualStruct, Mappable};
use num_traits::{FromPrimitive, Inv, Num, One, Signed, Zero};
use std::cell::RefCell;
use std::fmt;
use std::iter::{Product, Sum};
use std::ops::{
    Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Rem, RemAssign, Sub, SubAssign,
};

/// The most inputs (`NX + NU`) the tape differentiates.
pub(super) const MAX_INPUTS: usize = 32;

/// No node: a constant.
pub(super) const NONE: u32 = u32::MAX;

/// One elementary operation `v = phi(a, b)` (or `phi(a)`, `b = NONE`).
#[derive(Debug, Clone, Copy)]
pub(super) struct Node {
    pub(super) a: u32,
    pub(super) b: u32,
    pub(super) da: f64,
    pub(super) db: f64,
    pub(super) daa: f64,
    pub(super) dab: f64,
    pub(super) dbb: f64,
}

/// The record and the sweeps' scratch space (one per thread, reused).
pub(super) struct Tape {
    nodes: Vec<Node>,
    /// Tangents, `inputs` entries per node.
    tangents: Vec<f64>,
    adjoints: Vec<f64>,
    hessian: Vec<f64>,
}

thread_local! {
    static TAPE: RefCell<Tape> = const {
        RefCell::new(Tape {
            nodes: Vec::new(),
            tangents: Vec::new(),
            adjoints: Vec::new(),
            hessian: Vec::new(),
        })
    };
}

/// A recorded number: its value and its node on the thread's tape (`NONE` for constants).
#[derive(Debug, Clone, Copy)]
pub(super) struct Taped {
    v: f64,
    id: u32,
}

impl Taped {
    #[inline]
    fn constant(v: f64) -> Self {
        Self { v, id: NONE }
    }

    /// The value, read to decide something (recorded afresh at every point).
    #[inline]
    fn peek(&self) -> f64 {
        self.v
    }

    #[inline]
    fn push(node: Node, v: f64) -> Self {
        let id = TAPE.with(|t| {
            let mut t = t.borrow_mut();
            let id = t.nodes.len() as u32;
            t.nodes.push(node);
            id
        });
        Self { v, id }
    }

    /// The elementary function `op` of `self`.
    #[inline]
    fn un(self, op: Unary) -> Self {
        let (v, d1, d2) = ops::unary(op, self.v);
        self.unary(v, d1, d2)
    }

    /// The elementary function `op` of `self` and `o`.
    #[inline]
    fn bin(self, op: Binary, o: Self) -> Self {
        let (v, [da, db, daa, dab, dbb]) = ops::binary(op, self.v, o.v);
        self.binary(o, v, da, db, daa, dab, dbb)
    }

    #[inline]
    fn sin_cos_pair(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        (self.unary(s, c, -s), self.unary(c, -s, -c))
    }

    /// `phi(self)` with value `v`, first and second derivatives `d1`, `d2`.
    #[inline]
    fn unary(self, v: f64, d1: f64, d2: f64) -> Self {
        if self.id == NONE {
            return Self::constant(v);
        }
        let node = Node {
            a: self.id,
            b: NONE,
            da: d1,
            db: 0.0,
            daa: d2,
            dab: 0.0,
            dbb: 0.0,
        };
        Self::push(node, v)
    }

    /// `phi(self, o)` with value `v` and partials.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn binary(self, o: Self, v: f64, da: f64, db: f64, daa: f64, dab: f64, dbb: f64) -> Self {
        match (self.id == NONE, o.id == NONE) {
            (true, true) => Self::constant(v),
            (false, true) => self.unary(v, da, daa),
            (true, false) => o.unary(v, db, dbb),
            (false, false) => {
                let node = Node {
                    a: self.id,
                    b: o.id,
                    da,
                    db,
                    daa,
                    dab,
                    dbb,
                };
                Self::push(node, v)
            }
        }
    }
}

/// The outputs of one recorded evaluation and where its nodes sit on the tape.
#[derive(Debug, Clone, Copy)]
pub(super) struct Segment<const NY: usize> {
    start: usize,
    end: usize,
    inputs: usize,
    outputs: [Taped; NY],
}

/// Records `f` at `z` (`inputs = z.len()` entries), runs the tangent sweep, and hands
/// each output's gradient to `jac(i, gradient)` (outputs that are constants are skipped).
/// Recordings accumulate on the tape until [`clear`]; the returned segment names this one
/// for [`weighted_hessian`].
pub(super) fn record<const NY: usize>(
    z: &[f64],
    f: impl FnOnce(&[Taped]) -> [Taped; NY],
    mut jac: impl FnMut(usize, &[f64]),
) -> Segment<NY> {
    let n = z.len();
    assert!(n <= MAX_INPUTS, "at most {MAX_INPUTS} inputs");
    let start = TAPE.with(|t| {
        let mut t = t.borrow_mut();
        let start = t.nodes.len();
        for _ in 0..n {
            t.nodes.push(Node {
                a: NONE,
                b: NONE,
                da: 0.0,
                db: 0.0,
                daa: 0.0,
                dab: 0.0,
                dbb: 0.0,
            });
        }
        start
    });
    let mut vars = [Taped::constant(0.0); MAX_INPUTS];
    for (j, (var, &zj)) in vars.iter_mut().zip(z).enumerate() {
        *var = Taped {
            v: zj,
            id: (start + j) as u32,
        };
    }
    let outputs = f(&vars[..n]);
    TAPE.with(|t| {
        let t = &mut *t.borrow_mut();
        let end = t.nodes.len();
        if t.tangents.len() < end * n {
            t.tangents.resize(end * n, 0.0);
        }
        let tangents = &mut t.tangents[..end * n];
        with_width!(n, N => {
            let rows = rows_mut::<N>(tangents);
            forward::<N>(&t.nodes[start..end], start, rows)
        });
        for (i, o) in outputs.iter().enumerate() {
            if o.id != NONE {
                let k = o.id as usize * n;
                jac(i, &tangents[k..k + n]);
            }
        }
    });
    Segment {
        start,
        end: TAPE.with(|t| t.borrow().nodes.len()),
        inputs: n,
        outputs,
    }
}

impl<const NY: usize> Segment<NY> {
    /// The recorded output values.
    pub fn values(&self) -> [f64; NY] {
        self.outputs.map(|o| o.v)
    }
}

/// `sum_i w_i d2 f_i / dz2` (row-major, `inputs` columns) of a recorded segment, handed
/// to `read`.
pub(super) fn weighted_hessian<const NY: usize, R>(
    seg: &Segment<NY>,
    w: &[f64; NY],
    read: impl FnOnce(&[f64]) -> R,
) -> R {
    let n = seg.inputs;
    TAPE.with(|t| {
        let t = &mut *t.borrow_mut();
        let len = seg.end - seg.start;
        t.adjoints.clear();
        t.adjoints.resize(len, 0.0);
        for (o, &wi) in seg.outputs.iter().zip(w) {
            if o.id != NONE {
                t.adjoints[o.id as usize - seg.start] += wi;
            }
        }
        t.hessian.clear();
        t.hessian.resize(len * n, 0.0);
        let tangents = &t.tangents[..seg.end * n];
        with_width!(n, N => {
            let rows = rows::<N>(tangents);
            let dadj = rows_mut::<N>(&mut t.hessian);
            reverse::<N>(&t.nodes[seg.start..seg.end], seg.start, rows, &mut t.adjoints, dadj)
        });
        // The input nodes (the segment's first) hold the Hessian's rows.
        read(&t.hessian[..n * n])
    })
}

pub(super) use super::scalar_impl::with_width;

/// `v` as rows of `N` (the tail shorter than a row is left out; `N >= 1`).
#[inline]
pub(super) fn rows<const N: usize>(v: &[f64]) -> &[[f64; N]] {
    // SAFETY: `[f64; N]` has the size of `N` `f64`s and their alignment, and the length
    // keeps the view inside `v` (what `slice::as_chunks` does from Rust 1.88).
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<[f64; N]>(), v.len() / N) }
}

/// The mutable [`rows`].
#[inline]
pub(super) fn rows_mut<const N: usize>(v: &mut [f64]) -> &mut [[f64; N]] {
    // SAFETY: as in `rows`; the borrow of `v` is moved into the view.
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr().cast::<[f64; N]>(), v.len() / N) }
}

/// The tangent sweep over `nodes` (the tape from `offset`): input nodes get unit vectors.
#[inline]
pub(super) fn forward<const N: usize>(nodes: &[Node], offset: usize, rows: &mut [[f64; N]]) {
    for (k, node) in nodes.iter().enumerate() {
        let k = k + offset;
        let g = if node.a == NONE {
            let mut e = [0.0; N];
            e[k - offset] = 1.0;
            e
        } else if node.b == NONE {
            let ga = rows[node.a as usize];
            ga.map(|v| node.da * v)
        } else {
            let (ga, gb) = (rows[node.a as usize], rows[node.b as usize]);
            std::array::from_fn(|j| node.da * ga[j] + node.db * gb[j])
        };
        rows[k] = g;
    }
}

/// The adjoint sweep, differentiated along the tangents (forward over reverse): each node
/// carries its adjoint and the gradient of that adjoint, and the input nodes end with the
/// Hessian's rows. One vector update per argument, whatever the local second derivatives.
#[inline]
pub(super) fn reverse<const N: usize>(
    nodes: &[Node],
    offset: usize,
    rows: &[[f64; N]],
    adjoints: &mut [f64],
    dadj: &mut [[f64; N]],
) {
    for (k, node) in nodes.iter().enumerate().rev() {
        if node.a == NONE {
            continue;
        }
        let (adj, dv) = (adjoints[k], dadj[k]);
        let a = node.a as usize;
        let ga = &rows[a];
        if node.b == NONE {
            adjoints[a - offset] += node.da * adj;
            let c = adj * node.daa;
            let da = &mut dadj[a - offset];
            for j in 0..N {
                da[j] += node.da * dv[j] + c * ga[j];
            }
        } else {
            let b = node.b as usize;
            let gb = &rows[b];
            adjoints[a - offset] += node.da * adj;
            adjoints[b - offset] += node.db * adj;
            let (caa, cab, cbb) = (adj * node.daa, adj * node.dab, adj * node.dbb);
            let da = &mut dadj[a - offset];
            for j in 0..N {
                da[j] += node.da * dv[j] + caa * ga[j] + cab * gb[j];
            }
            let db = &mut dadj[b - offset];
            for j in 0..N {
                db[j] += node.db * dv[j] + cab * ga[j] + cbb * gb[j];
            }
        }
    }
}

/// Forgets every recording.
pub(super) fn clear() {
    TAPE.with(|t| t.borrow_mut().nodes.clear());
}

super::scalar_impl::scalar_impls!([][Taped]);
