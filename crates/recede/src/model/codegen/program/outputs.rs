//! A sensor's outputs `y = h(x)` as programs: what [`super::StepProgram`] is for a step,
//! in two forms: one Hessian per output (what
//! [`crate::model::Measurement::measure_derivatives`] hands on), and one sum of the
//! outputs' Hessians with weights chosen from their values (what
//! [`crate::model::Measurement::measure_weighted`] hands on, and all a least-squares cost
//! needs).

use super::super::record::{self, Sym};
use super::super::{recording_point, CodegenError};
use super::Program;
use crate::model::equations::EquationOutputs;
use crate::model::{Measurement, OutputSink, WeightedOutputSink};
use nalgebra::SMatrix;

/// The outputs `y = h(x)` of a sensor of `states` states, recorded once and run as
/// programs of flat index lists at every point: each output's value, gradient and Hessian,
/// with only their structurally nonzero entries computed.
///
/// For the Hessians one by one ([`OutputProgram::derivatives`]), each output has a program
/// of its own over the operations it depends on (its cone), so that an output's Hessian
/// costs its own reverse passes only; the subexpressions that outputs share (the offsets
/// to one landmark) are evaluated once per output. For their weighted sum
/// ([`OutputProgram::weighted`]), one program of all the outputs runs its value and
/// tangent passes once, then a single reverse sweep seeded with the weights: the
/// forward-over-reverse way, whose cost does not grow with the number of outputs.
///
/// The sizes are run-time ones, as a sensor's number of outputs is: a sensor written as
/// equations ([`EquationOutputs`]) keeps one, and so can a Rust sensor
/// ([`OutputProgram::for_measurement`]), answering its
/// [`Measurement::measure_derivatives`] and [`Measurement::measure_weighted`] from it.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputProgram {
    states: usize,
    /// One program per output, each with a single output.
    programs: Vec<Program>,
    /// One program of every output, for the weighted sum.
    whole: Program,
    /// Where each output's gradient entries sit in `whole`'s Jacobian list.
    rows: Vec<std::ops::Range<usize>>,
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
        let whole = Program::new(&graph, &outputs, states, 0);
        // The Jacobian list is built output by output, so each output's entries are a run.
        let rows = (0..outputs.len())
            .map(|i| {
                let of_i = |&(o, _, _): &(u32, u32, u32)| o as usize == i;
                let start = whole.jacobian.iter().position(of_i);
                let len = whole.jacobian.iter().filter(|e| of_i(e)).count();
                start.map_or(0..0, |s| s..s + len)
            })
            .collect();
        Ok(Self {
            states,
            programs,
            whole,
            rows,
        })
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

    /// The floating-point operations of one [`OutputProgram::weighted`] call with a
    /// nonzero weight, counted the same way.
    pub fn weighted_flops(&self) -> usize {
        self.whole.flops(true)
    }

    /// Calls `weigh(i, h_i, grad h_i)` for every output `i` at `x`, in order, adds
    /// `sum_i c_i hess h_i` into `hessian`, `c_i` being what `weigh` returned for output
    /// `i`, and returns `true`; `false` (and no call) when `NX` is not
    /// [`OutputProgram::states`]. The Hessian passes run once, and only when a weight is
    /// nonzero.
    pub fn weighted<const NX: usize>(
        &self,
        x: &[f64; NX],
        weigh: &mut WeightedOutputSink<'_, NX>,
        hessian: &mut SMatrix<f64, NX, NX>,
    ) -> bool {
        if NX != self.states {
            return false;
        }
        let p = &self.whole;
        let weigh_output = |i: usize, s: &[f64]| {
            let grad = Program::gradient::<NX>(&p.jacobian[self.rows[i].clone()], s);
            weigh(i, s[p.values[i] as usize], &grad)
        };
        p.run(&[x], &[], weigh_output, |s, weighted| {
            if weighted {
                p.add_hessian(s, hessian);
            }
        });
        true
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
            p.run(
                &[x],
                &[],
                |_, _| 1.0,
                |s, _| {
                    let grad = Program::gradient::<NX>(&p.jacobian, s);
                    let mut hess = SMatrix::<f64, NX, NX>::zeros();
                    p.add_hessian(s, &mut hess);
                    sink(i, s[p.values[0] as usize], &grad, &hess);
                },
            );
        }
        true
    }
}
