//! A sensor's outputs `y = h(x)` as programs: what [`super::StepProgram`] is for a step,
//! with one Hessian per output (what [`crate::model::Measurement::measure_derivatives`]
//! hands on) instead of one weighted sum.

use super::super::record::{self, Sym};
use super::super::{recording_point, CodegenError};
use super::Program;
use crate::model::equations::EquationOutputs;
use crate::model::{Measurement, OutputSink};
use nalgebra::{SMatrix, SVector};

/// The outputs `y = h(x)` of a sensor of `states` states, recorded once and run as
/// programs of flat index lists at every point: each output's value, gradient and Hessian,
/// with only their structurally nonzero entries computed.
///
/// Each output has a program of its own over the operations it depends on (its cone), so
/// that an output's Hessian costs its own reverse passes only; the subexpressions that
/// outputs share (the offsets to one landmark) are evaluated once per output.
///
/// The sizes are run-time ones, as a sensor's number of outputs is: a sensor written as
/// equations ([`EquationOutputs`]) keeps one, and so can a Rust sensor
/// ([`OutputProgram::for_measurement`]), returning it from its
/// [`Measurement::measure_derivatives`].
#[derive(Debug, Clone, PartialEq)]
pub struct OutputProgram {
    states: usize,
    /// One program per output, each with a single output.
    programs: Vec<Program>,
}

impl OutputProgram {
    /// Records the outputs of `sensor`.
    ///
    /// `Err(CodegenError::Branches)` for outputs that compare a value or take its sign
    /// (`min`, `max`; the range-bearing sensor's smoothing near zero range): a program
    /// without branches would be right only on the recorded branch.
    pub fn for_measurement<const NX: usize, M: Measurement<NX>>(
        sensor: &M,
    ) -> Result<Self, CodegenError> {
        let ny = sensor.outputs();
        Self::record(NX, |x| {
            let x: [Sym; NX] = std::array::from_fn(|i| x[i]);
            let mut y = vec![Sym::from(0.0); ny];
            sensor.measure_into(&x, &mut y);
            y
        })
    }

    /// Records a sensor written as equations.
    ///
    /// `Err(CodegenError::Branches)` for equations that use `min` or `max`.
    pub fn for_equations(outputs: &EquationOutputs) -> Result<Self, CodegenError> {
        Self::record(outputs.num_states(), |x| {
            let mut y = vec![Sym::from(0.0); outputs.num_outputs()];
            outputs.outputs(x, &mut y);
            y
        })
    }

    fn record(states: usize, h: impl FnOnce(&[Sym]) -> Vec<Sym>) -> Result<Self, CodegenError> {
        let (graph, outputs) = record::record_slice(&recording_point(states), h);
        if graph.inspected {
            return Err(CodegenError::Branches);
        }
        let programs = outputs
            .iter()
            .map(|&o| {
                let (cone, output) = graph.cone(o);
                Program::new(&cone, &[output], states, 0)
            })
            .collect();
        Ok(Self { states, programs })
    }

    /// The number of states the outputs read.
    pub fn states(&self) -> usize {
        self.states
    }

    /// The number of outputs.
    pub fn outputs(&self) -> usize {
        self.programs.len()
    }

    /// The number of elementary operations the programs evaluate at each point (an
    /// operation that several outputs share counts once per output).
    pub fn operations(&self) -> usize {
        self.programs.iter().map(Program::operations).sum()
    }

    /// The floating-point operations of one [`OutputProgram::derivatives`] call, counted as
    /// [`super::StepProgram::flops`] counts them.
    pub fn flops(&self) -> usize {
        self.programs.iter().map(|p| p.flops(true)).sum()
    }

    /// Calls `sink(i, h_i, grad h_i, hess h_i)` for every output `i` at `x`, in order, and
    /// returns `true`; `false` (and no call) when `NX` is not [`OutputProgram::states`].
    pub fn derivatives<const NX: usize>(
        &self,
        x: &[f64; NX],
        sink: &mut OutputSink<'_, NX>,
    ) -> bool {
        if NX != self.states {
            return false;
        }
        for (i, p) in self.programs.iter().enumerate() {
            p.run(&[x], &[], &[1.0], true, |s| {
                let mut grad = SVector::<f64, NX>::zeros();
                for &(_, j, t) in &p.jacobian {
                    grad[j as usize] = s[t as usize];
                }
                let mut hess = SMatrix::<f64, NX, NX>::zeros();
                for &(r, c, h) in &p.hessian_entries {
                    let (r, c, h) = (r as usize, c as usize, s[h as usize]);
                    hess[(r, c)] = h;
                    hess[(c, r)] = h;
                }
                sink(i, s[p.values[0] as usize], &grad, &hess);
            });
        }
        true
    }
}
