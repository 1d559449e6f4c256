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

/// Where an executable instruction reads an operand: an input block, a register or an
/// output already written.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Src {
    A(u32),
    B(u32),
    R(u32),
    O(u32),
}

/// Where an instruction writes: a register, or straight into an output (a value that is an
/// output needs no register and no copy at the end).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Dst {
    R(u32),
    O(u32),
}

/// An executable operation. Constant operands are part of the operation (a dual number
/// times a constant is cheaper than a product of two dual numbers), and the frequent
/// operations have their own variants; the rest share [`Code::Other`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Code {
    Add(Src, Src),
    Sub(Src, Src),
    Mul(Src, Src),
    Div(Src, Src),
    AddC(Src, f64),
    /// `x - c`.
    SubC(Src, f64),
    /// `c - x`.
    CSub(f64, Src),
    MulC(Src, f64),
    /// `x / c`.
    DivC(Src, f64),
    /// `c / x`.
    CDiv(f64, Src),
    Neg(Src),
    Powi(Src, i32),
    PowfC(Src, f64),
    Sin(Src),
    Cos(Src),
    /// Sine into `dst`, cosine into the given destination.
    SinCos(Src, Dst),
    Sqrt(Src),
    /// A constant into a register (an operand of [`Code::Other`]).
    Load(f64),
    Other(Op, Src, Src),
}

/// One instruction: `dst = code(...)`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Instr {
    code: Code,
    dst: Dst,
}

/// How an output gets its value after the instructions ran.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Out {
    /// Already written by its instruction.
    Written,
    /// A copy of an input or of another output.
    Src(Src),
    Const(f64),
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
    outputs: Vec<Out>,
    registers: usize,
    inputs_a: usize,
    inputs_b: usize,
}

#[inline(always)]
fn at<'v, S>(src: Src, a: &'v [S], b: &'v [S], regs: &'v [S], out: &'v [S]) -> &'v S {
    match src {
        Src::A(i) => &a[i as usize],
        Src::B(i) => &b[i as usize],
        Src::R(r) => &regs[r as usize],
        Src::O(i) => &out[i as usize],
    }
}

#[inline(always)]
fn store<S>(dst: Dst, v: S, regs: &mut [S], out: &mut [S]) {
    match dst {
        Dst::R(r) => regs[r as usize] = v,
        Dst::O(i) => out[i as usize] = v,
    }
}

fn is_binary(op: Op) -> bool {
    matches!(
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
    )
}

/// Any operation on values (`y` is ignored by one-argument operations): constant folding
/// uses it with `f64`, and evaluation for the less frequent functions.
#[inline(never)]
fn eval_op<S: Scalar>(op: Op, x: &S, y: &S) -> S {
    match op {
        Op::Add => *x + y,
        Op::Sub => *x - y,
        Op::Mul => *x * y,
        Op::Div => *x / y,
        Op::Neg => -*x,
        Op::Powi(n) => x.powi(n),
        Op::Powf => x.powf(y.re()),
        Op::Powd => x.powd(*y),
        Op::Sin => x.sin(),
        Op::Cos => x.cos(),
        Op::Tan => x.tan(),
        Op::Asin => x.asin(),
        Op::Acos => x.acos(),
        Op::Atan => x.atan(),
        Op::Atan2 => x.atan2(*y),
        Op::Sinh => x.sinh(),
        Op::Cosh => x.cosh(),
        Op::Tanh => x.tanh(),
        Op::Exp => x.exp(),
        Op::Ln => x.ln(),
        Op::Sqrt => x.sqrt(),
        Op::Abs => {
            if x.re() < 0.0 {
                -*x
            } else {
                *x
            }
        }
        Op::Min => {
            if y.re() < x.re() {
                *y
            } else {
                *x
            }
        }
        Op::Max => {
            if y.re() > x.re() {
                *y
            } else {
                *x
            }
        }
        Op::Hypot => (*x * x + *y * y).sqrt(),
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
            0 => self.exec(a, b, &mut [], out),
            1..=2 => self.run::<S, 2>(a, b, out),
            3..=4 => self.run::<S, 4>(a, b, out),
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
            if let Code::SinCos(p, cos_dst) = ins.code {
                let (sin, cos) = at(p, a, b, regs, out).sin_cos();
                store(ins.dst, sin, regs, out);
                store(cos_dst, cos, regs, out);
                continue;
            }
            let v = {
                let (r, o) = (&*regs, &*out);
                let x = |s: Src| at(s, a, b, r, o);
                match ins.code {
                    Code::Add(p, q) => *x(p) + x(q),
                    Code::Sub(p, q) => *x(p) - x(q),
                    Code::Mul(p, q) => *x(p) * x(q),
                    Code::Div(p, q) => *x(p) / x(q),
                    Code::AddC(p, c) => *x(p) + c,
                    Code::SubC(p, c) => *x(p) - c,
                    Code::CSub(c, p) => -*x(p) + c,
                    Code::MulC(p, c) => *x(p) * c,
                    Code::DivC(p, c) => *x(p) / c,
                    Code::CDiv(c, p) => x(p).recip() * c,
                    Code::Neg(p) => -*x(p),
                    Code::Powi(p, n) => x(p).powi(n),
                    Code::PowfC(p, c) => x(p).powf(c),
                    Code::Sin(p) | Code::SinCos(p, _) => x(p).sin(),
                    Code::Cos(p) => x(p).cos(),
                    Code::Sqrt(p) => x(p).sqrt(),
                    Code::Load(c) => lift(c),
                    Code::Other(op, p, q) => eval_op(op, x(p), x(q)),
                }
            };
            store(ins.dst, v, regs, out);
        }
        for (i, src) in self.outputs.iter().enumerate() {
            match *src {
                Out::Written => {}
                Out::Src(s) => out[i] = *at(s, a, b, regs, out),
                Out::Const(c) => out[i] = lift(c),
            }
        }
    }
}

/// A node's identity for sharing: operation and operands.
type NodeKey = ((u8, i32), (u8, u64), (u8, u64));

/// Lowers expression trees into a [`Tape`]: constant folding, common subexpressions and
/// register allocation.
pub(crate) struct TapeBuilder<'s> {
    symbols: &'s HashMap<String, Symbol>,
    nodes: Vec<(Op, Arg, Arg)>,
    shared: HashMap<NodeKey, Arg>,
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
        let b = if is_binary(op) { b } else { Arg::Const(0.0) };
        // Fold constants: every operand known.
        if let (Arg::Const(x), Arg::Const(y)) = (a, b) {
            return Arg::Const(eval_op::<f64>(op, &x, &y));
        }
        // Identities that keep derivatives exact.
        match (op, a, b) {
            (Op::Add, x, Arg::Const(c)) | (Op::Add, Arg::Const(c), x) if c == 0.0 => return x,
            (Op::Sub, x, Arg::Const(0.0)) => return x,
            (Op::Mul, x, Arg::Const(c)) | (Op::Mul, Arg::Const(c), x) if c == 1.0 => return x,
            (Op::Div, x, Arg::Const(1.0)) => return x,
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
        // Pair sin(a) and cos(a) of the same operand into one SinCos at the first of them.
        let mut trig: HashMap<(u8, u64), [Option<usize>; 2]> = HashMap::new();
        for (j, (op, a, _)) in self.nodes.iter().enumerate() {
            let which = match op {
                Op::Sin => 0,
                Op::Cos => 1,
                _ => continue,
            };
            if last_use[j].is_some() {
                trig.entry(a.key()).or_default()[which] = Some(j);
            }
        }
        // For the first node of a pair: (sine node, cosine node); the second is skipped.
        let mut pair: HashMap<usize, (usize, usize)> = HashMap::new();
        let mut second = vec![false; n];
        for [s, c] in trig.values() {
            if let (Some(s), Some(c)) = (*s, *c) {
                pair.insert(s.min(c), (s, c));
                second[s.max(c)] = true;
            }
        }
        // A node that is an output is written straight into its first output.
        let mut first_output: Vec<Option<u32>> = vec![None; n];
        for (i, arg) in self.outputs.iter().enumerate() {
            if let Arg::Reg(r) = arg {
                first_output[*r as usize].get_or_insert(i as u32);
            }
        }
        let mut slot = vec![Src::R(0); n];
        let mut regs = Registers::default();
        let place = |j: usize, regs: &mut Registers| match first_output[j] {
            Some(i) => (Src::O(i), Dst::O(i)),
            None => {
                let r = regs.take();
                (Src::R(r), Dst::R(r))
            }
        };
        let mut code = Vec::with_capacity(n);
        for (j, &(op, a, b)) in self.nodes.iter().enumerate() {
            if last_use[j].is_none() {
                continue; // dead (e.g. the base of `x^0`): never read
            }
            let src = |arg: Arg| match arg {
                Arg::A(i) => Ok(Src::A(i)),
                Arg::B(i) => Ok(Src::B(i)),
                Arg::Reg(r) => Ok(slot[r as usize]),
                Arg::Const(c) => Err(c),
            };
            let (sa, sb) = (src(a), src(b));
            let fast = match (op, sa, sb) {
                (Op::Add, Ok(x), Ok(y)) => Some(Code::Add(x, y)),
                (Op::Add, Ok(x), Err(c)) | (Op::Add, Err(c), Ok(x)) => Some(Code::AddC(x, c)),
                (Op::Sub, Ok(x), Ok(y)) => Some(Code::Sub(x, y)),
                (Op::Sub, Ok(x), Err(c)) => Some(Code::SubC(x, c)),
                (Op::Sub, Err(c), Ok(x)) => Some(Code::CSub(c, x)),
                (Op::Mul, Ok(x), Ok(y)) => Some(Code::Mul(x, y)),
                (Op::Mul, Ok(x), Err(c)) | (Op::Mul, Err(c), Ok(x)) => Some(Code::MulC(x, c)),
                (Op::Div, Ok(x), Ok(y)) => Some(Code::Div(x, y)),
                (Op::Div, Ok(x), Err(c)) => Some(Code::DivC(x, c)),
                (Op::Div, Err(c), Ok(x)) => Some(Code::CDiv(c, x)),
                (Op::Neg, Ok(x), _) => Some(Code::Neg(x)),
                (Op::Powi(n), Ok(x), _) => Some(Code::Powi(x, n)),
                (Op::Powf, Ok(x), Err(c)) => Some(Code::PowfC(x, c)),
                (Op::Sin, Ok(x), _) => Some(Code::Sin(x)),
                (Op::Cos, Ok(x), _) => Some(Code::Cos(x)),
                (Op::Sqrt, Ok(x), _) => Some(Code::Sqrt(x)),
                _ => None,
            };
            // Constant operands of the other operations are loaded into registers, taken
            // before this node's operands are released so that they cannot collide.
            let mut temps = Vec::new();
            let mut load = |v: Result<Src, f64>, code: &mut Vec<Instr>| match v {
                Ok(s) => s,
                Err(c) => {
                    let t = regs.take();
                    code.push(Instr {
                        code: Code::Load(c),
                        dst: Dst::R(t),
                    });
                    temps.push(t);
                    Src::R(t)
                }
            };
            let ins = if second[j] {
                None // computed (and given a register) by its SinCos
            } else if let Some(c) = fast {
                Some(c)
            } else {
                let x = load(sa, &mut code);
                let y = if is_binary(op) {
                    load(sb, &mut code)
                } else {
                    x
                };
                Some(Code::Other(op, x, y))
            };
            // Operands whose last use is this node release their registers first: an
            // instruction reads its operands before it writes its result.
            for arg in [a, b] {
                if let Arg::Reg(r) = arg {
                    let r = r as usize;
                    if let (Some(last), Src::R(reg)) = (last_use[r], slot[r]) {
                        if last == j {
                            regs.release(reg);
                        }
                    }
                }
            }
            for t in temps {
                regs.release(t);
            }
            let Some(ins) = ins else { continue };
            // A pair's first node is a sine or cosine of a non-constant operand (a constant's
            // is folded): one evaluation gives both.
            if let (Some(&(s, c)), Ok(x)) = (pair.get(&j), sa) {
                let (src_s, dst_s) = place(s, &mut regs);
                let (src_c, dst_c) = place(c, &mut regs);
                slot[s] = src_s;
                slot[c] = src_c;
                code.push(Instr {
                    code: Code::SinCos(x, dst_c),
                    dst: dst_s,
                });
                continue;
            }
            let (src_j, dst_j) = place(j, &mut regs);
            slot[j] = src_j;
            code.push(Instr {
                code: ins,
                dst: dst_j,
            });
        }
        let outputs = self
            .outputs
            .iter()
            .enumerate()
            .map(|(i, arg)| match *arg {
                Arg::A(k) => Out::Src(Src::A(k)),
                Arg::B(k) => Out::Src(Src::B(k)),
                Arg::Reg(r) if slot[r as usize] == Src::O(i as u32) => Out::Written,
                Arg::Reg(r) => Out::Src(slot[r as usize]),
                Arg::Const(c) => Out::Const(c),
            })
            .collect();
        let registers = regs.count as usize;
        Tape {
            code,
            outputs,
            registers,
            inputs_a,
            inputs_b,
        }
    }
}

/// The register file's allocator: released registers are reused first.
#[derive(Default)]
struct Registers {
    free: Vec<u32>,
    count: u32,
}

impl Registers {
    fn take(&mut self) -> u32 {
        self.free.pop().unwrap_or_else(|| {
            self.count += 1;
            self.count - 1
        })
    }

    fn release(&mut self, r: u32) {
        if !self.free.contains(&r) {
            self.free.push(r);
        }
    }
}
