//! The flat tape: expressions lowered to a list of scalar operations over a small register
//! file, evaluated generically over [`Scalar`] (so dual numbers give exact derivatives).
//!
//! Building the tape folds every subexpression of constants and parameters into one
//! number, shares common subexpressions, uses `powi` for integer exponents (exact for
//! negative bases too) and reuses registers once their value is dead, so a model's register
//! file is small; evaluation keeps it on the stack (no allocation) up to 64 registers.

use crate::model::{lift, Scalar};

/// An operand: one of the two input blocks (states, controls), a register or a constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Arg {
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
    pub(super) fn key(self) -> (u8, u64) {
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
pub(super) enum Op {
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
    pub(super) fn key(self) -> (u8, i32) {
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
pub(super) enum Src {
    A(u32),
    B(u32),
    R(u32),
    O(u32),
}

/// Where an instruction writes: a register, or straight into an output (a value that is an
/// output needs no register and no copy at the end).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Dst {
    R(u32),
    O(u32),
}

/// An executable operation. Constant operands are part of the operation (a dual number
/// times a constant is cheaper than a product of two dual numbers), and the frequent
/// operations have their own variants; the rest share [`Code::Other`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Code {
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
pub(super) struct Instr {
    pub(super) code: Code,
    pub(super) dst: Dst,
}

/// How an output gets its value after the instructions ran.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Out {
    /// Already written by its instruction.
    Written,
    /// A copy of an input or of another output.
    Src(Src),
    Const(f64),
}

/// What a name resolves to while lowering.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Symbol {
    Input(Arg),
    Value(f64),
}

/// A compiled list of expressions over two input blocks.
#[derive(Debug, Clone, PartialEq)]
pub struct Tape {
    pub(super) code: Vec<Instr>,
    pub(super) outputs: Vec<Out>,
    pub(super) registers: usize,
    pub(super) inputs_a: usize,
    pub(super) inputs_b: usize,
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

pub(super) fn is_binary(op: Op) -> bool {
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
pub(super) fn eval_op<S: Scalar>(op: Op, x: &S, y: &S) -> S {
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
        // `abs` is the number's own (an operation with slope +-1 when recorded), not a
        // comparison: a recording then sees no branch, and `abs` models get step programs.
        Op::Abs => x.abs(),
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
