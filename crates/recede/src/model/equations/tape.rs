//! The flat tape: expressions lowered to a list of scalar operations over a small register
//! file, evaluated generically over [`Scalar`] (so dual numbers give exact derivatives).
//!
//! Building the tape folds every subexpression of constants and parameters into one
//! number, shares common subexpressions, uses `powi` for integer exponents (exact for
//! negative bases too) and reuses registers once their value is dead, so a model's register
//! file is small; evaluation keeps it on the stack (no allocation) up to 64 registers.

use super::error::EquationError;
use super::parser::{BinOp, Expr, Func};
use crate::model::{lift, Scalar};
use std::collections::HashMap;

/// An operand: one of the two input blocks (states, controls), a register or a constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Arg {
    /// Component `i` of the first input block.
    A(u32),
    /// Component `i` of the second input block.
    B(u32),
    /// A register (before allocation: the defining node's index).
    Reg(u32),
    /// A constant.
    Const(f64),
}

impl Arg {
    fn key(self) -> (u8, u64) {
        match self {
            Arg::A(i) => (0, i as u64),
            Arg::B(i) => (1, i as u64),
            Arg::Reg(i) => (2, i as u64),
            Arg::Const(c) => (3, c.to_bits()),
        }
    }
}

/// One scalar operation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Op {
    Add,
    Sub,
    Mul,
    Div,
    Neg,
    /// Integer power (exponent in the op).
    Powi(i32),
    /// Real power with a constant exponent (the second operand).
    Powf,
    /// Real power with a variable exponent, `exp(b ln a)`.
    Powd,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Atan2,
    Sinh,
    Cosh,
    Tanh,
    Exp,
    Ln,
    Sqrt,
    Abs,
    Min,
    Max,
    Hypot,
}

impl Op {
    fn key(self) -> (u8, i32) {
        let code = match self {
            Op::Add => 0,
            Op::Sub => 1,
            Op::Mul => 2,
            Op::Div => 3,
            Op::Neg => 4,
            Op::Powi(n) => return (5, n),
            Op::Powf => 6,
            Op::Powd => 7,
            Op::Sin => 8,
            Op::Cos => 9,
            Op::Tan => 10,
            Op::Asin => 11,
            Op::Acos => 12,
            Op::Atan => 13,
            Op::Atan2 => 14,
            Op::Sinh => 15,
            Op::Cosh => 16,
            Op::Tanh => 17,
            Op::Exp => 18,
            Op::Ln => 19,
            Op::Sqrt => 20,
            Op::Abs => 21,
            Op::Min => 22,
            Op::Max => 23,
            Op::Hypot => 24,
        };
        (code, 0)
    }
}

/// One instruction: `regs[dst] = op(a, b)` (`b` unused by one-argument ops).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Instr {
    pub op: Op,
    pub a: Arg,
    pub b: Arg,
    pub dst: u32,
}

/// What a name resolves to while lowering.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Symbol {
    Input(Arg),
    Value(f64),
}

/// A compiled list of expressions over two input blocks.
#[derive(Debug, Clone, PartialEq)]
pub struct Tape {
    code: Vec<Instr>,
    outputs: Vec<Arg>,
    registers: usize,
    inputs_a: usize,
    inputs_b: usize,
}

#[inline(always)]
fn get<S: Scalar>(arg: Arg, a: &[S], b: &[S], regs: &[S]) -> S {
    match arg {
        Arg::A(i) => a[i as usize],
        Arg::B(i) => b[i as usize],
        Arg::Reg(r) => regs[r as usize],
        Arg::Const(c) => lift(c),
    }
}

#[inline(always)]
fn apply<S: Scalar>(ins: &Instr, a: &[S], b: &[S], regs: &[S]) -> S {
    let x = || get(ins.a, a, b, regs);
    let y = || get(ins.b, a, b, regs);
    match ins.op {
        Op::Add => match (ins.a, ins.b) {
            (_, Arg::Const(c)) => x() + c,
            (Arg::Const(c), _) => y() + c,
            _ => x() + y(),
        },
        Op::Sub => match (ins.a, ins.b) {
            (_, Arg::Const(c)) => x() - c,
            (Arg::Const(c), _) => -y() + c,
            _ => x() - y(),
        },
        Op::Mul => match (ins.a, ins.b) {
            (_, Arg::Const(c)) => x() * c,
            (Arg::Const(c), _) => y() * c,
            _ => x() * y(),
        },
        Op::Div => match (ins.a, ins.b) {
            (_, Arg::Const(c)) => x() / c,
            (Arg::Const(c), _) => y().recip() * c,
            _ => x() / y(),
        },
        Op::Neg => -x(),
        Op::Powi(n) => x().powi(n),
        Op::Powf => match ins.b {
            Arg::Const(c) => x().powf(c),
            _ => x().powd(y()),
        },
        Op::Powd => x().powd(y()),
        Op::Sin => x().sin(),
        Op::Cos => x().cos(),
        Op::Tan => x().tan(),
        Op::Asin => x().asin(),
        Op::Acos => x().acos(),
        Op::Atan => x().atan(),
        Op::Atan2 => x().atan2(y()),
        Op::Sinh => x().sinh(),
        Op::Cosh => x().cosh(),
        Op::Tanh => x().tanh(),
        Op::Exp => x().exp(),
        Op::Ln => x().ln(),
        Op::Sqrt => x().sqrt(),
        Op::Abs => {
            let v = x();
            if v.re() < 0.0 {
                -v
            } else {
                v
            }
        }
        Op::Min => {
            let (p, q) = (x(), y());
            if q.re() < p.re() {
                q
            } else {
                p
            }
        }
        Op::Max => {
            let (p, q) = (x(), y());
            if q.re() > p.re() {
                q
            } else {
                p
            }
        }
        Op::Hypot => {
            let (p, q) = (x(), y());
            (p * p + q * q).sqrt()
        }
    }
}

impl Tape {
    /// The number of instructions.
    pub fn len(&self) -> usize {
        self.code.len()
    }

    /// Whether the tape has no instruction (every output is an input or a constant).
    pub fn is_empty(&self) -> bool {
        self.code.is_empty()
    }

    /// The size of the register file one evaluation uses.
    pub fn registers(&self) -> usize {
        self.registers
    }

    /// The number of expressions (outputs).
    pub fn num_outputs(&self) -> usize {
        self.outputs.len()
    }

    /// The number of inputs: both blocks together.
    pub fn num_inputs(&self) -> usize {
        self.inputs_a + self.inputs_b
    }

    /// Evaluates every expression at `inputs` (the first block, e.g. the states, followed by
    /// the second, e.g. the controls) into `out`.
    ///
    /// # Panics
    /// When `inputs` or `out` have the wrong length (a programming error: the typed models
    /// check their dimensions once, when they are built).
    pub fn eval<S: Scalar>(&self, inputs: &[S], out: &mut [S]) {
        assert_eq!(inputs.len(), self.num_inputs(), "tape inputs");
        let (a, b) = inputs.split_at(self.inputs_a);
        self.eval_split(a, b, out);
    }

    /// Evaluates with the two input blocks given separately (no copy into one slice).
    ///
    /// # Panics
    /// On wrong lengths, like [`Tape::eval`].
    #[inline]
    pub fn eval_split<S: Scalar>(&self, a: &[S], b: &[S], out: &mut [S]) {
        assert!(
            a.len() == self.inputs_a && b.len() == self.inputs_b && out.len() == self.outputs.len(),
            "tape dimensions"
        );
        match self.registers {
            0..=4 => self.run::<S, 4>(a, b, out),
            5..=8 => self.run::<S, 8>(a, b, out),
            9..=16 => self.run::<S, 16>(a, b, out),
            17..=32 => self.run::<S, 32>(a, b, out),
            33..=64 => self.run::<S, 64>(a, b, out),
            _ => {
                let mut regs = vec![S::zero(); self.registers];
                self.exec(a, b, &mut regs, out);
            }
        }
    }

    #[inline]
    fn run<S: Scalar, const K: usize>(&self, a: &[S], b: &[S], out: &mut [S]) {
        let mut regs = [S::zero(); K];
        self.exec(a, b, &mut regs, out);
    }

    #[inline]
    fn exec<S: Scalar>(&self, a: &[S], b: &[S], regs: &mut [S], out: &mut [S]) {
        for ins in &self.code {
            let v = apply(ins, a, b, regs);
            regs[ins.dst as usize] = v;
        }
        for (o, arg) in out.iter_mut().zip(&self.outputs) {
            *o = get(*arg, a, b, regs);
        }
    }
}

/// Lowers expression trees into a [`Tape`]: constant folding, common subexpressions and
/// register allocation.
pub(crate) struct TapeBuilder<'s> {
    symbols: &'s HashMap<String, Symbol>,
    nodes: Vec<(Op, Arg, Arg)>,
    shared: HashMap<((u8, i32), (u8, u64), (u8, u64)), Arg>,
    outputs: Vec<Arg>,
}

impl<'s> TapeBuilder<'s> {
    pub(crate) fn new(symbols: &'s HashMap<String, Symbol>) -> Self {
        Self {
            symbols,
            nodes: Vec::new(),
            shared: HashMap::new(),
            outputs: Vec::new(),
        }
    }

    /// Adds one expression as the next output. `unknown(name, column)` builds the error for
    /// a name that is not a symbol.
    pub(crate) fn push(
        &mut self,
        e: &Expr,
        unknown: &dyn Fn(&str, usize) -> EquationError,
    ) -> Result<(), EquationError> {
        let v = self.lower(e, unknown)?;
        self.outputs.push(v);
        Ok(())
    }

    fn node(&mut self, op: Op, a: Arg, b: Arg) -> Arg {
        let unary = !matches!(
            op,
            Op::Add
                | Op::Sub
                | Op::Mul
                | Op::Div
                | Op::Powf
                | Op::Powd
                | Op::Atan2
                | Op::Min
                | Op::Max
                | Op::Hypot
        );
        let b = if unary { Arg::Const(0.0) } else { b };
        // Fold constants: every operand known.
        if let (Arg::Const(_), Arg::Const(_)) = (a, b) {
            let ins = Instr { op, a, b, dst: 0 };
            return Arg::Const(apply::<f64>(&ins, &[], &[], &[]));
        }
        // Identities that keep derivatives exact.
        match (op, a, b) {
            (Op::Add, x, Arg::Const(c)) | (Op::Add, Arg::Const(c), x) if c == 0.0 => return x,
            (Op::Sub, x, Arg::Const(c)) if c == 0.0 => return x,
            (Op::Mul, x, Arg::Const(c)) | (Op::Mul, Arg::Const(c), x) if c == 1.0 => return x,
            (Op::Div, x, Arg::Const(c)) if c == 1.0 => return x,
            (Op::Powi(1), x, _) => return x,
            _ => {}
        }
        // Commutative operations share one key for both operand orders.
        let (a, b) = match op {
            Op::Add | Op::Mul | Op::Min | Op::Max | Op::Hypot if b.key() < a.key() => (b, a),
            _ => (a, b),
        };
        let key = (op.key(), a.key(), b.key());
        if let Some(&v) = self.shared.get(&key) {
            return v;
        }
        let v = Arg::Reg(self.nodes.len() as u32);
        self.nodes.push((op, a, b));
        self.shared.insert(key, v);
        v
    }

    fn lower(
        &mut self,
        e: &Expr,
        unknown: &dyn Fn(&str, usize) -> EquationError,
    ) -> Result<Arg, EquationError> {
        Ok(match e {
            Expr::Number(v) => Arg::Const(*v),
            Expr::Name(name, col) => match self.symbols.get(name.as_str()) {
                Some(Symbol::Input(arg)) => *arg,
                Some(Symbol::Value(v)) => Arg::Const(*v),
                None => return Err(unknown(name, *col)),
            },
            Expr::Neg(x) => {
                let x = self.lower(x, unknown)?;
                self.node(Op::Neg, x, x)
            }
            Expr::Binary(op, l, r) => {
                let l = self.lower(l, unknown)?;
                let r = self.lower(r, unknown)?;
                match op {
                    BinOp::Add => self.node(Op::Add, l, r),
                    BinOp::Sub => self.node(Op::Sub, l, r),
                    BinOp::Mul => self.node(Op::Mul, l, r),
                    BinOp::Div => self.node(Op::Div, l, r),
                    BinOp::Pow => self.power(l, r),
                }
            }
            Expr::Call(func, args) => {
                let mut v = Vec::with_capacity(args.len());
                for a in args {
                    v.push(self.lower(a, unknown)?);
                }
                let x = v[0];
                let y = v.get(1).copied().unwrap_or(x);
                let op = match func {
                    Func::Sin => Op::Sin,
                    Func::Cos => Op::Cos,
                    Func::Tan => Op::Tan,
                    Func::Asin => Op::Asin,
                    Func::Acos => Op::Acos,
                    Func::Atan => Op::Atan,
                    Func::Atan2 => Op::Atan2,
                    Func::Sinh => Op::Sinh,
                    Func::Cosh => Op::Cosh,
                    Func::Tanh => Op::Tanh,
                    Func::Exp => Op::Exp,
                    Func::Log => Op::Ln,
                    Func::Sqrt => Op::Sqrt,
                    Func::Abs => Op::Abs,
                    Func::Min => Op::Min,
                    Func::Max => Op::Max,
                    Func::Hypot => Op::Hypot,
                    Func::Pow => return Ok(self.power(x, y)),
                };
                self.node(op, x, y)
            }
        })
    }

    /// `a ^ b`: `powi` for a small integer constant exponent, `powf` for another constant,
    /// `exp(b ln a)` for a variable one.
    fn power(&mut self, a: Arg, b: Arg) -> Arg {
        match b {
            Arg::Const(c) if c.fract() == 0.0 && c.abs() <= 64.0 => {
                if c == 0.0 {
                    Arg::Const(1.0)
                } else {
                    self.node(Op::Powi(c as i32), a, a)
                }
            }
            Arg::Const(_) => self.node(Op::Powf, a, b),
            _ => self.node(Op::Powd, a, b),
        }
    }

    /// Allocates registers (a register is reused once its value is dead) and returns the
    /// tape over input blocks of `inputs_a` and `inputs_b` components.
    pub(crate) fn finish(self, inputs_a: usize, inputs_b: usize) -> Tape {
        let n = self.nodes.len();
        const LIVE: usize = usize::MAX;
        // Last use of each node's value (LIVE for an output, which is read at the end).
        let mut last_use = vec![None::<usize>; n];
        for (j, (_, a, b)) in self.nodes.iter().enumerate() {
            for arg in [a, b] {
                if let Arg::Reg(r) = arg {
                    last_use[*r as usize] = Some(j);
                }
            }
        }
        for arg in &self.outputs {
            if let Arg::Reg(r) = arg {
                last_use[*r as usize] = Some(LIVE);
            }
        }
        let mut slot = vec![0u32; n];
        let mut free: Vec<u32> = Vec::new();
        let mut registers = 0u32;
        let mut code = Vec::with_capacity(n);
        for (j, &(op, a, b)) in self.nodes.iter().enumerate() {
            if last_use[j].is_none() {
                continue; // dead (e.g. the base of `x^0`): never read
            }
            let map = |arg: Arg| match arg {
                Arg::Reg(r) => Arg::Reg(slot[r as usize]),
                other => other,
            };
            let (pa, pb) = (map(a), map(b));
            // Operands whose last use is this node free their registers first: the
            // instruction reads its operands before it writes its result.
            for arg in [a, b] {
                if let Arg::Reg(r) = arg {
                    let r = r as usize;
                    if last_use[r] == Some(j) && !free.contains(&slot[r]) {
                        free.push(slot[r]);
                    }
                }
            }
            let dst = free.pop().unwrap_or_else(|| {
                registers += 1;
                registers - 1
            });
            slot[j] = dst;
            code.push(Instr {
                op,
                a: pa,
                b: pb,
                dst,
            });
        }
        let outputs = self
            .outputs
            .iter()
            .map(|arg| match arg {
                Arg::Reg(r) => Arg::Reg(slot[*r as usize]),
                other => *other,
            })
            .collect();
        Tape {
            code,
            outputs,
            registers: registers as usize,
            inputs_a,
            inputs_b,
        }
    }
}
