//! A recorded step as data: the sparse program that [`super::step_derivatives_source`]
//! writes as Rust text, kept instead as index lists and run at every point, for models
//! that are not compiled ahead of time (equations read from a scenario file or given from
//! Python).
//!
//! The program is built once from the symbolic recording ([`super::record`]). It runs in
//! five passes over one scratch array of `f64` slots (constants, inputs, weights, then every
//! value, partial, tangent entry, adjoint and Hessian entry), each a flat list:
//!
//! 1. values and local partials, one instruction per operation (the only pass that
//!    dispatches on an operation kind; a sine and a cosine of one operand share one
//!    instruction);
//! 2. tangents, `s[d] = s[a] s[b] + s[c] s[e]`, over the structurally nonzero entries only,
//!    so the Jacobian costs its nonzero paths (a one-term entry with a unit factor is no
//!    entry at all: it names its operand's slot);
//! 3. the adjoints of the weighted outputs, each gathered from its users' in reverse order,
//!    by the same kernel;
//! 4. each curved node's adjoint times its second partials (the same kernel);
//! 5. the Hessian's lower triangle, each entry a sum of `s[c] s[p] s[q]` over the products
//!    of operand tangents that reach it.
//!
//! Passes 3-5 run only when a weight is nonzero. Every index is checked against the slot
//! count when the program is built, so the kernels index without bounds checks.
//!
//! Against the tape ([`crate::model::Discretized::step_derivatives`]'s fallback), the
//! program saves the recording at every point and the dense tangent lanes; against
//! generated code it pays an index load per operand and a dispatch per operation, which
//! the compiler removes (measured in `benches/derivatives.rs`).

mod build;
mod kernels;
mod outputs;

use super::record::{self, Sym};
use super::CodegenError;
use crate::model::discrete::integrate;
use crate::model::{Dynamics, Integrator, StepDerivatives, StepModel};
use kernels::{evaluate, Eval, Pairs, Sums};
use nalgebra::{SMatrix, SVector};
use std::cell::RefCell;

pub use outputs::OutputProgram;

/// The slot holding `0.0`.
const ZERO: u32 = 0;
/// The slot holding `1.0`.
const ONE: u32 = 1;
/// The slot holding `-1.0`.
const MINUS_ONE: u32 = 2;
/// A recorded function of `inputs` differentiated inputs (states, then controls) and
/// `parameters` undifferentiated ones (a sample time) with `outputs` outputs, as a
/// program of flat index lists.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Program {
    inputs: usize,
    parameters: usize,
    outputs: usize,
    /// The first slots' values: `0, 1, -1` and the constants the operations read.
    constants: Vec<f64>,
    /// The first input slot (inputs and parameters follow each other).
    input_slot: u32,
    /// The first weight slot.
    weight_slot: u32,
    evals: Vec<Eval>,
    tangents: Pairs,
    adjoints: Pairs,
    curvatures: Pairs,
    hessian: Sums,
    slots: usize,
    /// Each output's value slot.
    values: Vec<u32>,
    /// `(output, input, slot)` of every structurally nonzero Jacobian entry.
    jacobian: Vec<(u32, u32, u32)>,
    /// `(row, column, slot)` of every structurally nonzero lower-triangle Hessian entry.
    hessian_entries: Vec<(u32, u32, u32)>,
}

impl Program {
    /// Every slot an instruction names is inside the scratch array (what lets the kernels
    /// index unchecked), and the constants fit before the inputs.
    fn check(&self) {
        let n = self.slots as u32;
        let fits = |s: &u32| *s < n;
        assert!(self.constants.len() <= self.input_slot as usize);
        let eval_slots = |e: &Eval| -> Vec<u32> {
            match *e {
                Eval::Add { a, b, v }
                | Eval::Sub { a, b, v }
                | Eval::Mul { a, b, v }
                | Eval::Div { a, b, v } => vec![a, b, v],
                Eval::Neg { a, v } => vec![a, v],
                Eval::Unary { a, v, .. } => vec![a, v + 2],
                Eval::SinCos { a, sin, cos } => vec![a, sin + 2, cos + 2],
                Eval::Binary { a, b, v, .. } => vec![a, b, v + 5],
            }
        };
        assert!(self.evals.iter().flat_map(eval_slots).all(|s| s < n));
        for sums in [&self.tangents, &self.adjoints, &self.curvatures] {
            assert!(sums.fits(self.slots));
        }
        assert!(self.hessian.fits(self.slots));
        assert!(self.values.iter().all(fits));
        assert!(self.jacobian.iter().all(|(_, _, s)| fits(s)));
        assert!(self.hessian_entries.iter().all(|(_, _, s)| fits(s)));
        assert!((self.weight_slot as usize + self.outputs) <= self.slots);
    }

    /// The number of operations in the value pass.
    pub(super) fn operations(&self) -> usize {
        self.evals.len()
    }

    /// The floating-point operations of one run, with the Hessian passes when `weighted`.
    pub(super) fn flops(&self, weighted: bool) -> usize {
        let values: usize = self.evals.iter().map(Eval::flops).sum();
        let first = values + self.tangents.flops();
        if weighted {
            first + self.adjoints.flops() + self.curvatures.flops() + self.hessian.flops()
        } else {
            first
        }
    }

    /// Runs the program at `inputs` (`self.inputs` entries) and `parameters`: the value and
    /// tangent passes, then each output's weight set to what `weigh(i, scratch)` returns
    /// (in output order, so that a weight may depend on the output's value and tangents),
    /// then the Hessian passes when a weight is nonzero; hands the scratch array to `read`
    /// with whether they ran.
    fn run<R>(
        &self,
        inputs: &[&[f64]],
        parameters: &[f64],
        mut weigh: impl FnMut(usize, &[f64]) -> f64,
        read: impl FnOnce(&[f64], bool) -> R,
    ) -> R {
        SCRATCH.with(|cell| {
            let mut guard = cell.borrow_mut();
            let s = self.load(&mut guard, inputs, parameters);
            // SAFETY (for the kernels): every slot an instruction names is below
            // `self.slots` (checked when the program was built), the length of `s`.
            unsafe {
                evaluate(&self.evals, s);
                self.tangents.run(s);
            }
            let ws = self.weight_slot as usize;
            let mut weighted = false;
            for i in 0..self.outputs {
                let w = weigh(i, s);
                s[ws + i] = w;
                weighted |= w != 0.0;
            }
            if weighted {
                // SAFETY: as above.
                unsafe {
                    self.adjoints.run(s);
                    self.curvatures.run(s);
                    self.hessian.run(s);
                }
            }
            read(s, weighted)
        })
    }

    /// The scratch array sized for the program, with the constants, `inputs` (blocks one
    /// after the other) and `parameters` in their slots.
    fn load<'s>(
        &self,
        scratch: &'s mut Vec<f64>,
        inputs: &[&[f64]],
        parameters: &[f64],
    ) -> &'s mut [f64] {
        if scratch.len() < self.slots {
            scratch.resize(self.slots, 0.0);
        }
        let s = &mut scratch[..self.slots];
        s[..self.constants.len()].copy_from_slice(&self.constants);
        let mut at = self.input_slot as usize;
        for block in inputs {
            s[at..at + block.len()].copy_from_slice(block);
            at += block.len();
        }
        s[at..at + parameters.len()].copy_from_slice(parameters);
        s
    }

    /// The gradient of the output whose Jacobian entries are `entries`, read from the
    /// scratch array after a run.
    fn gradient<const NX: usize>(entries: &[(u32, u32, u32)], s: &[f64]) -> SVector<f64, NX> {
        let mut grad = SVector::<f64, NX>::zeros();
        for &(_, j, t) in entries {
            grad[j as usize] = s[t as usize];
        }
        grad
    }

    /// Adds the Hessian, read from the scratch array after a weighted run, into `m`: each
    /// lower-triangle entry and its mirror.
    fn add_hessian<const NX: usize>(&self, s: &[f64], m: &mut SMatrix<f64, NX, NX>) {
        for &(r, c, h) in &self.hessian_entries {
            let (r, c, h) = (r as usize, c as usize, s[h as usize]);
            m[(r, c)] += h;
            if r != c {
                m[(c, r)] += h;
            }
        }
    }
}

thread_local! {
    /// The scratch array, reused by every program run on the thread (it grows to the
    /// largest program once, so that solves allocate nothing after their first call).
    static SCRATCH: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
}

/// A discrete step `F(x, u)` of `NX` states and `NU` controls, recorded once and run as a
/// program of flat index lists at every point: its value, Jacobians and weighted Hessian
/// with only their structurally nonzero entries computed.
///
/// What [`super::step_derivatives_source`] writes as Rust, for a model that is not
/// compiled ahead of time: a model written as equations keeps one per rule
/// ([`crate::model::equations::EquationDynamics`]). A Rust model can keep one too, and
/// return it from [`crate::model::Dynamics::step_derivatives`]. The sample time stays an
/// input ([`StepProgram::derivatives`]'s `dt`).
#[derive(Debug, Clone, PartialEq)]
pub struct StepProgram<const NX: usize, const NU: usize> {
    program: Program,
}

impl<const NX: usize, const NU: usize> StepProgram<NX, NU> {
    /// Records `model`'s discrete step by `integrator`, with the sample time an input.
    ///
    /// `Err(CodegenError::Branches)` for a right-hand side that compares a value or takes
    /// its sign: a program without branches would be right only on the recorded branch.
    pub fn for_dynamics<M: Dynamics<NX, NU>>(
        model: &M,
        integrator: Integrator,
    ) -> Result<Self, CodegenError> {
        Self::record::<1>(|x, u, p| integrate(model, integrator, p[0], x, u))
    }

    /// Records a discrete map `x+ = F(x, u)`; the program ignores `dt`.
    ///
    /// `Err(CodegenError::Branches)` for a map that branches on its values.
    pub fn for_map<M: StepModel<NX, NU>>(model: &M) -> Result<Self, CodegenError> {
        Self::record::<0>(|x, u, _| model.step(x, u))
    }

    fn record<const NP: usize>(
        f: impl FnOnce(&[Sym; NX], &[Sym; NU], &[Sym; NP]) -> [Sym; NX],
    ) -> Result<Self, CodegenError> {
        let z = super::recording_point(NX + NU + NP);
        let (graph, outputs) = record::record::<NX, NU, NP>(&z, f);
        if graph.inspected {
            return Err(CodegenError::Branches);
        }
        Ok(Self {
            program: Program::new(&graph, &outputs, NX + NU, NP),
        })
    }

    /// The number of elementary operations the program evaluates at each point.
    pub fn operations(&self) -> usize {
        self.program.operations()
    }

    /// The floating-point operations of one [`StepProgram::derivatives`] call: with the
    /// Hessian when `weighted` (a nonzero weight), else the value and Jacobians only. Each
    /// product and sum counts one, and so does each value or local partial of the value
    /// pass (an elementary function too): the arithmetic the program executes, which the
    /// benches set against its time.
    pub fn flops(&self, weighted: bool) -> usize {
        self.program.flops(weighted)
    }

    /// `F(x, u)` over the sample time `dt` (ignored by a program of a discrete map), its
    /// Jacobians and the `w`-weighted Hessian of its components; the Hessian is zero, and
    /// not computed, when every weight is zero.
    pub fn derivatives(
        &self,
        dt: f64,
        x: &[f64; NX],
        u: &[f64; NU],
        w: &[f64; NX],
    ) -> StepDerivatives<NX, NU> {
        let p = &self.program;
        let parameters = [dt];
        p.run(
            &[x, u],
            &parameters[..p.parameters],
            |i, _| w[i],
            |s, weighted| {
                let mut d = StepDerivatives::zeros();
                for (i, &v) in p.values.iter().enumerate() {
                    d.f[i] = s[v as usize];
                }
                for &(i, j, t) in &p.jacobian {
                    let (i, j) = (i as usize, j as usize);
                    if j < NX {
                        d.a[(i, j)] = s[t as usize];
                    } else {
                        d.b[(i, j - NX)] = s[t as usize];
                    }
                }
                if weighted {
                    for &(i, j, h) in &p.hessian_entries {
                        let (i, j, h) = (i as usize, j as usize, s[h as usize]);
                        match (i < NX, j < NX) {
                            (true, _) => {
                                d.hxx[(i, j)] = h;
                                d.hxx[(j, i)] = h;
                            }
                            (false, true) => d.hux[(i - NX, j)] = h,
                            (false, false) => {
                                d.huu[(i - NX, j - NX)] = h;
                                d.huu[(j - NX, i - NX)] = h;
                            }
                        }
                    }
                }
                d
            },
        )
    }
}
