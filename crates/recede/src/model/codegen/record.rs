//! The symbolic recording: the number type [`Sym`] turns one evaluation of a right-hand side
//! into a graph of elementary operations ([`Graph`]) whose operands are earlier nodes or
//! constants. Constant subexpressions are folded with `f64` arithmetic as they are met, so
//! the graph holds only what depends on the inputs.

use crate::model::discrete::ops::{self, Binary, Unary};
use crate::model::discrete::scalar_impl::scalar_impls;
use num_dual::{DualNum, DualStruct, Mappable};
use num_traits::{FromPrimitive, Inv, Num, One, Signed, Zero};
use std::cell::RefCell;
use std::fmt;
use std::iter::{Product, Sum};
use std::ops::{
    Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Rem, RemAssign, Sub, SubAssign,
};

/// An operand: an earlier node, or a constant (compared by its bits, so that two
/// recordings with the same constants compare equal).
#[derive(Debug, Clone, Copy)]
pub(super) enum Operand {
    Node(u32),
    Const(f64),
}

impl PartialEq for Operand {
    fn eq(&self, o: &Self) -> bool {
        match (self, o) {
            (Self::Node(a), Self::Node(b)) => a == b,
            (Self::Const(a), Self::Const(b)) => a.to_bits() == b.to_bits(),
            _ => false,
        }
    }
}

/// One recorded node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Op {
    /// Input `i` (states first, then controls, then the parameters, which are not
    /// differentiated: a discrete step's sample time).
    Input(usize),
    Unary(Unary, Operand),
    /// At least one operand is a node.
    Binary(Binary, Operand, Operand),
}

/// The operations of one evaluation, in order (every operand precedes its node).
#[derive(Debug, Clone, PartialEq, Default)]
pub(super) struct Graph {
    pub(super) nodes: Vec<Op>,
    /// A value was compared, or its sign or `signum` taken: the evaluation may branch.
    pub(super) inspected: bool,
}

impl Graph {
    /// The part of the graph that `output` depends on, every input kept in its place: the
    /// nodes renumbered in their order, and `output` in the new numbering.
    pub(super) fn cone(&self, output: Operand) -> (Graph, Operand) {
        let mut needed = vec![false; self.nodes.len()];
        if let Operand::Node(k) = output {
            needed[k as usize] = true;
        }
        for k in (0..self.nodes.len()).rev() {
            if !needed[k] {
                continue;
            }
            let operands = match self.nodes[k] {
                Op::Input(_) => [None, None],
                Op::Unary(_, a) => [Some(a), None],
                Op::Binary(_, a, b) => [Some(a), Some(b)],
            };
            for o in operands.into_iter().flatten() {
                if let Operand::Node(a) = o {
                    needed[a as usize] = true;
                }
            }
        }
        let mut renumbered = vec![0u32; self.nodes.len()];
        let mut nodes = Vec::new();
        let new = |o: Operand, renumbered: &[u32]| match o {
            Operand::Node(a) => Operand::Node(renumbered[a as usize]),
            c => c,
        };
        for (k, op) in self.nodes.iter().enumerate() {
            let keep = matches!(op, Op::Input(_)) || needed[k];
            if !keep {
                continue;
            }
            renumbered[k] = nodes.len() as u32;
            nodes.push(match *op {
                Op::Input(i) => Op::Input(i),
                Op::Unary(u, a) => Op::Unary(u, new(a, &renumbered)),
                Op::Binary(b, x, y) => Op::Binary(b, new(x, &renumbered), new(y, &renumbered)),
            });
        }
        let graph = Graph {
            nodes,
            inspected: self.inspected,
        };
        (graph, new(output, &renumbered))
    }
}

thread_local! {
    static GRAPH: RefCell<Option<Graph>> = const { RefCell::new(None) };
}

/// A recording number: its value at the recording point and its operand.
#[derive(Debug, Clone, Copy)]
pub(super) struct Sym {
    v: f64,
    op: Operand,
}

impl Sym {
    #[inline]
    fn constant(v: f64) -> Self {
        Self {
            v,
            op: Operand::Const(v),
        }
    }

    fn push(op: Op, v: f64) -> Self {
        let id = GRAPH.with(|g| {
            let mut g = g.borrow_mut();
            let g = g.as_mut().expect("Sym is used only inside `record`");
            g.nodes.push(op);
            (g.nodes.len() - 1) as u32
        });
        Self {
            v,
            op: Operand::Node(id),
        }
    }

    fn un(self, op: Unary) -> Self {
        let v = ops::unary(op, self.v).0;
        match self.op {
            Operand::Const(_) => Self::constant(v),
            a => Self::push(Op::Unary(op, a), v),
        }
    }

    fn bin(self, op: Binary, o: Self) -> Self {
        let v = ops::binary(op, self.v, o.v).0;
        match (self.op, o.op) {
            (Operand::Const(_), Operand::Const(_)) => Self::constant(v),
            (a, b) => Self::push(Op::Binary(op, a, b), v),
        }
    }

    fn sin_cos_pair(self) -> (Self, Self) {
        (self.un(Unary::Sin), self.un(Unary::Cos))
    }

    /// The value, read to decide something: the evaluation may branch on it.
    fn peek(&self) -> f64 {
        GRAPH.with(|g| {
            if let Some(g) = g.borrow_mut().as_mut() {
                g.inspected = true;
            }
        });
        self.v
    }
}

scalar_impls!([][Sym]);

/// Records `f` at the inputs `z` (states, controls, then `NP` parameters): the graph and
/// the outputs.
pub(super) fn record<const NX: usize, const NU: usize, const NP: usize>(
    z: &[f64],
    f: impl FnOnce(&[Sym; NX], &[Sym; NU], &[Sym; NP]) -> [Sym; NX],
) -> (Graph, [Operand; NX]) {
    let (graph, out) = record_slice(&z[..NX + NU + NP], |z| {
        let xs: [Sym; NX] = std::array::from_fn(|i| z[i]);
        let us: [Sym; NU] = std::array::from_fn(|j| z[NX + j]);
        let ps: [Sym; NP] = std::array::from_fn(|j| z[NX + NU + j]);
        f(&xs, &us, &ps).to_vec()
    });
    (graph, std::array::from_fn(|i| out[i]))
}

/// Records `f` at the inputs `z`, with run-time sizes (a sensor's outputs): the graph and
/// the outputs.
pub(super) fn record_slice(z: &[f64], f: impl FnOnce(&[Sym]) -> Vec<Sym>) -> (Graph, Vec<Operand>) {
    GRAPH.with(|g| {
        *g.borrow_mut() = Some(Graph {
            nodes: (0..z.len()).map(Op::Input).collect(),
            inspected: false,
        })
    });
    /// Takes the graph down however `f` ends (a panic included).
    struct Finish;
    impl Drop for Finish {
        fn drop(&mut self) {
            GRAPH.with(|g| g.borrow_mut().take());
        }
    }
    let finish = Finish;
    let inputs: Vec<Sym> = z
        .iter()
        .enumerate()
        .map(|(i, &v)| Sym {
            v,
            op: Operand::Node(i as u32),
        })
        .collect();
    let out = f(&inputs);
    let graph = GRAPH.with(|g| g.borrow_mut().take()).unwrap_or_default();
    drop(finish);
    (graph, out.iter().map(|o| o.op).collect())
}
