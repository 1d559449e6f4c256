//! A right-hand side recorded once as a program of elementary operations and replayed in
//! plain `f64` at every point: a forward sweep for the values and the local partial
//! derivatives, the tangent sweep for the Jacobian, and forward over reverse for the
//! multiplier-weighted Hessian (the sweeps of [`super::tape`]).
//!
//! The program of a model is kept in a small per-thread cache, keyed by the model's type and
//! address, so that a solve neither records nor allocates once the program exists. A
//! program is only valid while the model takes the same branches and holds the same
//! constants, so every replay is checked: the model is also evaluated with [`Val`], a plain
//! value type whose operations are the recorder's own ([`super::ops`]), and a replayed
//! output that differs from it in any bit means another branch (or another model at the
//! same address); the program is then recorded afresh at that point. A model that branches
//! on its values is therefore differentiated on the branch it takes, as before, at the
//! cost of a recording where the branch changes.

use super::ops::{self, Binary, Unary};
use super::scalar_impl::scalar_impls;
use super::sensitivity::{Blocks, PointDerivatives};
use super::tape::{reverse, rows, rows_mut, with_width, Node, MAX_INPUTS, NONE};
use crate::model::Dynamics;
use nalgebra::{SMatrix, SVector};
use num_dual::{DualNum, DualStruct, Mappable};
use num_traits::{FromPrimitive, Inv, Num, One, Signed, Zero};
use std::cell::RefCell;
use std::fmt;
use std::iter::{Product, Sum};
use std::ops::{
    Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Rem, RemAssign, Sub, SubAssign,
};

/// Stage points a rule differentiates at once (RK4: four).
pub(super) const SLOTS: usize = 4;

/// Programs kept per thread.
const CACHED: usize = 8;

/// One recorded operation; its result is the node of the same index.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Instr {
    /// The input of the same index.
    Input,
    Unary(Unary, u32),
    Binary(Binary, u32, u32),
    /// `op(c, a)` with a constant first argument.
    ConstFirst(Binary, f64, u32),
    /// `op(a, c)` with a constant second argument.
    ConstSecond(Binary, u32, f64),
}

thread_local! {
    /// The program being recorded.
    static RECORDING: RefCell<Vec<Instr>> = const { RefCell::new(Vec::new()) };
    /// Recorded programs.
    static CACHE: RefCell<Vec<Entry>> = const { RefCell::new(Vec::new()) };
}

/// A recording number: its value and its node in the program (`NONE` for constants).
#[derive(Debug, Clone, Copy)]
struct Rec {
    v: f64,
    id: u32,
}

impl Rec {
    #[inline]
    fn constant(v: f64) -> Self {
        Self { v, id: NONE }
    }

    #[inline]
    fn push(instr: Instr, v: f64) -> Self {
        let id = RECORDING.with(|r| {
            let mut r = r.borrow_mut();
            r.push(instr);
            (r.len() - 1) as u32
        });
        Self { v, id }
    }

    #[inline]
    fn un(self, op: Unary) -> Self {
        let v = ops::unary(op, self.v).0;
        if self.id == NONE {
            return Self::constant(v);
        }
        Self::push(Instr::Unary(op, self.id), v)
    }

    #[inline]
    fn bin(self, op: Binary, o: Self) -> Self {
        let v = ops::binary(op, self.v, o.v).0;
        match (self.id == NONE, o.id == NONE) {
            (true, true) => Self::constant(v),
            (false, true) => Self::push(Instr::ConstSecond(op, self.id, o.v), v),
            (true, false) => Self::push(Instr::ConstFirst(op, self.v, o.id), v),
            (false, false) => Self::push(Instr::Binary(op, self.id, o.id), v),
        }
    }

    #[inline]
    fn sin_cos_pair(self) -> (Self, Self) {
        (self.un(Unary::Sin), self.un(Unary::Cos))
    }
}

scalar_impls!([][Rec]);

/// A plain value computed with the recorder's operations: the check of a replay.
#[derive(Debug, Clone, Copy)]
struct Val {
    v: f64,
}

impl Val {
    #[inline]
    fn constant(v: f64) -> Self {
        Self { v }
    }

    #[inline]
    fn un(self, op: Unary) -> Self {
        Self::constant(ops::unary(op, self.v).0)
    }

    #[inline]
    fn bin(self, op: Binary, o: Self) -> Self {
        Self::constant(ops::binary(op, self.v, o.v).0)
    }

    #[inline]
    fn sin_cos_pair(self) -> (Self, Self) {
        // The values of `ops::unary` for `Sin` and `Cos`, from one evaluation.
        let (s, c) = self.v.sin_cos();
        (Self::constant(s), Self::constant(c))
    }
}

scalar_impls!([][Val]);

/// The sweeps' record of one point: local partials and tangents of every node.
#[derive(Debug, Default)]
struct Slot {
    nodes: Vec<Node>,
    /// `width` entries per node.
    tangents: Vec<f64>,
    /// The output nodes and input columns of the program this slot was swept with.
    outputs: Vec<u32>,
    cols: Vec<u32>,
    width: usize,
}

/// A recorded right-hand side and the scratch space of its replays.
///
/// Only the active inputs, those that some operation takes as an argument, get a
/// direction in the sweeps: an input that enters no operation (a state whose derivative
/// is another state, a position that the dynamics do not depend on) has a constant
/// derivative and no curvature. The sweeps are `width` wide instead of `inputs`.
#[derive(Debug, Default)]
struct Program {
    instrs: Vec<Instr>,
    inputs: usize,
    /// Output nodes (`NONE`: a constant output, its value in `constants`).
    outputs: Vec<u32>,
    constants: Vec<f64>,
    /// The sweep column of each input (`NONE`: inactive).
    cols: Vec<u32>,
    width: usize,
    values: Vec<f64>,
    slots: [Slot; SLOTS],
    adjoints: Vec<f64>,
    /// The adjoints' tangents; the first `inputs` rows end as the Hessian's rows.
    dadj: Vec<f64>,
}

/// Which model a program belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Key {
    addr: usize,
    type_name: &'static str,
    nx: usize,
    nu: usize,
}

#[derive(Debug)]
struct Entry {
    key: Key,
    program: Program,
}

impl Program {
    /// Records `model`'s right-hand side at `z = (x, u)`.
    fn record<M: Dynamics<NX, NU>, const NX: usize, const NU: usize>(
        &mut self,
        model: &M,
        z: &[f64],
    ) {
        let n = NX + NU;
        let outputs = RECORDING.with(|r| {
            let mut r = r.borrow_mut();
            r.clear();
            r.extend(std::iter::repeat_n(Instr::Input, n));
            drop(r);
            let x: [Rec; NX] = std::array::from_fn(|i| Rec {
                v: z[i],
                id: i as u32,
            });
            let u: [Rec; NU] = std::array::from_fn(|i| Rec {
                v: z[NX + i],
                id: (NX + i) as u32,
            });
            model.rhs(&x, &u)
        });
        RECORDING.with(|r| self.instrs.clone_from(&r.borrow()));
        self.inputs = n;
        self.outputs.clear();
        self.outputs.extend(outputs.iter().map(|o| o.id));
        self.constants.clear();
        self.constants.extend(outputs.iter().map(|o| o.v));
        self.cols.clear();
        self.cols.resize(n, NONE);
        let n32 = n as u32;
        for ins in &self.instrs {
            let (a, b) = match *ins {
                Instr::Input => (NONE, NONE),
                Instr::Unary(_, a) | Instr::ConstFirst(_, _, a) | Instr::ConstSecond(_, a, _) => {
                    (a, NONE)
                }
                Instr::Binary(_, a, b) => (a, b),
            };
            for arg in [a, b] {
                if arg < n32 {
                    self.cols[arg as usize] = 0;
                }
            }
        }
        let mut width = 0;
        for c in self.cols.iter_mut().filter(|c| **c != NONE) {
            *c = width;
            width += 1;
        }
        self.width = width as usize;
        let len = self.instrs.len();
        self.values.resize(len, 0.0);
        self.adjoints.resize(len, 0.0);
        self.dadj.resize(len * self.width, 0.0);
    }

    /// Replays the program at `z` into `slot`: values, local partials and tangents. The
    /// outputs' values are written to `f`, their gradients (`inputs` wide) handed to `jac`.
    fn replay(
        &mut self,
        slot: usize,
        z: &[f64],
        f: &mut [f64],
        mut jac: impl FnMut(usize, &[f64]),
    ) {
        let (n, w) = (self.inputs, self.width);
        let len = self.instrs.len();
        let s = &mut self.slots[slot];
        s.nodes.resize(len, LEAF);
        s.tangents.resize(len * w, 0.0);
        s.outputs.clone_from(&self.outputs);
        s.cols.clone_from(&self.cols);
        s.width = w;
        let values = &mut self.values[..len];
        // The last sine or cosine: its argument's node, sine and cosine.
        let mut trig = (NONE, 0.0, 0.0);
        for (k, (ins, node)) in self.instrs.iter().zip(s.nodes.iter_mut()).enumerate() {
            let (v, local) = match *ins {
                Instr::Input => (z[k], LEAF),
                Instr::Unary(op @ (Unary::Sin | Unary::Cos), a) => {
                    if trig.0 != a {
                        let (sn, cs) = values[a as usize].sin_cos();
                        trig = (a, sn, cs);
                    }
                    let (_, sn, cs) = trig;
                    if op == Unary::Sin {
                        (sn, unary_node(a, cs, -sn))
                    } else {
                        (cs, unary_node(a, -sn, -cs))
                    }
                }
                Instr::Unary(op, a) => {
                    let (v, d1, d2) = ops::unary(op, values[a as usize]);
                    (v, unary_node(a, d1, d2))
                }
                Instr::Binary(op, a, b) => {
                    let (v, [da, db, daa, dab, dbb]) =
                        ops::binary(op, values[a as usize], values[b as usize]);
                    let node = Node {
                        a,
                        b,
                        da,
                        db,
                        daa,
                        dab,
                        dbb,
                    };
                    (v, node)
                }
                Instr::ConstFirst(op, c, b) => {
                    let (v, p) = ops::binary(op, c, values[b as usize]);
                    (v, unary_node(b, p[1], p[4]))
                }
                Instr::ConstSecond(op, a, c) => {
                    let (v, p) = ops::binary(op, values[a as usize], c);
                    (v, unary_node(a, p[0], p[2]))
                }
            };
            values[k] = v;
            *node = local;
        }
        let tangents = &mut s.tangents[..len * w];
        if w > 0 {
            with_width!(w, N => seeded_forward::<N>(&s.nodes, &s.cols, rows_mut::<N>(tangents)));
        }
        let mut g = [0.0; MAX_INPUTS];
        for (i, (&o, &c)) in self.outputs.iter().zip(&self.constants).enumerate() {
            if o == NONE {
                f[i] = c;
                continue;
            }
            f[i] = values[o as usize];
            let g = &mut g[..n];
            g.fill(0.0);
            if (o as usize) < n {
                g[o as usize] = 1.0;
            } else {
                let t = &tangents[o as usize * w..(o as usize + 1) * w];
                for (gj, &cj) in g.iter_mut().zip(&self.cols) {
                    if cj != NONE {
                        *gj = t[cj as usize];
                    }
                }
            }
            jac(i, g);
        }
    }

    /// Sweeps `sum_i w_i d2 f_i / dz2` at the point replayed into `slot`; read it with
    /// [`Program::hessian_at`].
    fn hessian(&mut self, slot: usize, weights: &[f64]) {
        let s = &self.slots[slot];
        let (len, w) = (s.nodes.len(), s.width);
        if self.adjoints.len() < len || self.dadj.len() < len * w {
            // A slot swept before a longer program replaced a shorter one.
            self.adjoints.resize(len, 0.0);
            self.dadj.resize(len * w, 0.0);
        }
        if w == 0 {
            return;
        }
        let adjoints = &mut self.adjoints[..len];
        adjoints.fill(0.0);
        for (&o, &wi) in s.outputs.iter().zip(weights) {
            if o != NONE {
                adjoints[o as usize] += wi;
            }
        }
        let dadj = &mut self.dadj[..len * w];
        dadj.fill(0.0);
        let tangents = &s.tangents[..len * w];
        with_width!(w, N => reverse::<N>(
            &s.nodes,
            0,
            rows::<N>(tangents),
            adjoints,
            rows_mut::<N>(dadj)
        ));
    }

    /// Entry `(i, j)` of the Hessian swept last for `slot`.
    #[inline]
    fn hessian_at(&self, slot: usize, i: usize, j: usize) -> f64 {
        let s = &self.slots[slot];
        let (ci, cj) = (s.cols[i], s.cols[j]);
        if ci == NONE || cj == NONE {
            0.0
        } else {
            self.dadj[i * s.width + cj as usize]
        }
    }
}

/// The tangent sweep with the active inputs as unit directions (inactive ones zero).
#[inline]
fn seeded_forward<const N: usize>(nodes: &[Node], cols: &[u32], rows: &mut [[f64; N]]) {
    for (k, node) in nodes.iter().enumerate() {
        let g = if node.a == NONE {
            let mut e = [0.0; N];
            if let Some(&c) = cols.get(k).filter(|c| **c != NONE) {
                e[c as usize] = 1.0;
            }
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

/// An input node.
const LEAF: Node = Node {
    a: NONE,
    b: NONE,
    da: 0.0,
    db: 0.0,
    daa: 0.0,
    dab: 0.0,
    dbb: 0.0,
};

#[inline]
fn unary_node(a: u32, d1: f64, d2: f64) -> Node {
    Node {
        a,
        b: NONE,
        da: d1,
        db: 0.0,
        daa: d2,
        dab: 0.0,
        dbb: 0.0,
    }
}

/// Runs `f` with the program of `model` from the thread's cache (recorded at `z` if there
/// is none yet). `None` when the cache is in use (a model differentiating another inside
/// its right-hand side).
pub(super) fn with_program<M: Dynamics<NX, NU>, const NX: usize, const NU: usize, R>(
    model: &M,
    z: &[f64],
    f: impl FnOnce(&mut Replayed<'_, M, NX, NU>) -> R,
) -> Option<R> {
    debug_assert!(NX + NU <= MAX_INPUTS);
    let key = Key {
        addr: model as *const M as usize,
        type_name: std::any::type_name::<M>(),
        nx: NX,
        nu: NU,
    };
    CACHE.with(|c| {
        let mut cache = c.try_borrow_mut().ok()?;
        let index = match cache.iter().position(|e| e.key == key) {
            Some(i) => i,
            None => {
                let mut program = Program::default();
                program.record(model, z);
                if cache.len() >= CACHED {
                    // The oldest entry goes.
                    cache.remove(0);
                }
                cache.push(Entry { key, program });
                cache.len() - 1
            }
        };
        let mut p = Replayed {
            model,
            program: &mut cache[index].program,
        };
        Some(f(&mut p))
    })
}

/// A cached program replayed at the stage points of a rule ([`PointDerivatives`]).
pub(super) struct Replayed<'a, M, const NX: usize, const NU: usize> {
    model: &'a M,
    program: &'a mut Program,
}

impl<M: Dynamics<NX, NU>, const NX: usize, const NU: usize> PointDerivatives<NX, NU>
    for Replayed<'_, M, NX, NU>
{
    #[inline]
    fn first(
        &mut self,
        slot: usize,
        x: &[f64; NX],
        u: &[f64; NU],
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        let mut z = [0.0; MAX_INPUTS];
        z[..NX].copy_from_slice(x);
        z[NX..NX + NU].copy_from_slice(u);
        let z = &z[..NX + NU];
        let check = self
            .model
            .rhs(&x.map(Val::constant), &u.map(Val::constant))
            .map(|v| v.v);
        let mut f = [0.0; NX];
        let mut fx = SMatrix::<f64, NX, NX>::zeros();
        let mut fu = SMatrix::<f64, NX, NU>::zeros();
        for attempt in 0..2 {
            fx.fill(0.0);
            fu.fill(0.0);
            self.program.replay(slot, z, &mut f, |i, g| {
                for j in 0..NX {
                    fx[(i, j)] = g[j];
                }
                for j in 0..NU {
                    fu[(i, j)] = g[NX + j];
                }
            });
            let same = f
                .iter()
                .zip(&check)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            if same || attempt == 1 {
                // After a fresh recording the values agree by construction (but NaN).
                break;
            }
            self.program.record(self.model, z);
        }
        (SVector::from(f), fx, fu)
    }

    #[inline]
    fn hessian(&mut self, slot: usize, mu: &[f64; NX]) -> Blocks<NX, NU> {
        self.program.hessian(slot, mu);
        let p = &*self.program;
        Blocks {
            xx: SMatrix::from_fn(|i, j| p.hessian_at(slot, i, j)),
            ux: SMatrix::from_fn(|i, j| p.hessian_at(slot, NX + i, j)),
            uu: SMatrix::from_fn(|i, j| p.hessian_at(slot, NX + i, NX + j)),
        }
    }
}
