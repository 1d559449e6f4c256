//! Lowering expression trees into a [`Tape`]: constant folding, shared subexpressions,
//! `sin`/`cos` pairing and register allocation.

use super::error::EquationError;
use super::parser::{BinOp, Expr, Func};
use super::tape::{eval_op, is_binary, Arg, Code, Dst, Instr, Op, Out, Src, Symbol, Tape};
use std::collections::HashMap;

/// A node's identity for sharing: operation and operands.
type NodeKey = ((u8, i32), (u8, u64), (u8, u64));

/// Lowers expression trees into a [`Tape`]: constant folding, common subexpressions and
/// register allocation.
pub(super) struct TapeBuilder<'s> {
    symbols: &'s HashMap<String, Symbol>,
    nodes: Vec<(Op, Arg, Arg)>,
    shared: HashMap<NodeKey, Arg>,
    outputs: Vec<Arg>,
}

impl<'s> TapeBuilder<'s> {
    pub(super) fn new(symbols: &'s HashMap<String, Symbol>) -> Self {
        Self {
            symbols,
            nodes: Vec::new(),
            shared: HashMap::new(),
            outputs: Vec::new(),
        }
    }

    /// Adds one expression as the next output. `unknown(name, column)` builds the error for
    /// a name that is not a symbol.
    pub(super) fn push(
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
    pub(super) fn finish(self, inputs_a: usize, inputs_b: usize) -> Tape {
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
