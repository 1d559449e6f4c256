//! Sensors from equations: `y = h(x)` compiled on the models' symbol table and compiler,
//! with run-time dimensions ([`EquationOutputs`]) and as a typed [`Measurement`].

use super::error::EquationError;
use super::model::{compile, symbols};
use super::tape::Tape;
use crate::model::codegen::OutputProgram;
use crate::model::{Measurement, OutputSink, Scalar, WeightedOutputSink};
use nalgebra::SMatrix;
use std::sync::Arc;

/// A sensor written as equations of the state: `y = h(x)`.
#[derive(Debug, Clone, PartialEq)]
pub struct EquationOutputSpec {
    /// State names, in state order (the model's).
    pub states: Vec<String>,
    /// Parameters: name and value (landmark positions, offsets, ...).
    pub parameters: Vec<(String, f64)>,
    /// One expression per output.
    pub outputs: Vec<String>,
    /// Output names; empty means `y0`, `y1`, ...
    pub names: Vec<String>,
    /// One flag per output: whether it is an angle (its residual is wrapped).
    pub angles: Vec<bool>,
}

/// A sensor from equations with run-time dimensions: `outputs(x)` plus names and angle
/// flags, ready to back a run-time measurement trait.
///
/// Its outputs are also recorded once, when it is built, as an [`OutputProgram`]: the
/// estimator's derivatives of the outputs (each one's gradient and Hessian) come from it,
/// not from dual numbers through the tape. Outputs with `min` or `max` branch on their
/// values and have no program.
#[derive(Debug, Clone, PartialEq)]
pub struct EquationOutputs {
    num_states: usize,
    tape: Tape,
    names: Vec<String>,
    angles: Vec<bool>,
    /// The recorded outputs (`None` when they branch), shared by the clones.
    program: Option<Arc<OutputProgram>>,
}

impl EquationOutputs {
    /// Checks and compiles `spec`.
    pub fn new(spec: &EquationOutputSpec) -> Result<Self, EquationError> {
        let n = spec.outputs.len();
        if spec.angles.len() != n {
            return Err(EquationError::CountMismatch {
                field: "outputs",
                what: "output angle flags",
                expected: spec.angles.len(),
                found: n,
                hint: "give one angle flag per output",
            });
        }
        if !spec.names.is_empty() && spec.names.len() != n {
            return Err(EquationError::CountMismatch {
                field: "outputs",
                what: "output names",
                expected: spec.names.len(),
                found: n,
                hint: "give one name per output, or none",
            });
        }
        let table = symbols((&spec.states, "state"), (&[], "control"), &spec.parameters)?;
        let tape = compile("outputs", &spec.outputs, &table, (spec.states.len(), 0))?;
        let names = if spec.names.is_empty() {
            (0..n).map(|i| format!("y{i}")).collect()
        } else {
            spec.names.clone()
        };
        let mut outputs = Self {
            num_states: spec.states.len(),
            tape,
            names,
            angles: spec.angles.clone(),
            program: None,
        };
        outputs.program = OutputProgram::for_equations(&outputs).ok().map(Arc::new);
        Ok(outputs)
    }

    /// The number of states the outputs read.
    pub fn num_states(&self) -> usize {
        self.num_states
    }

    /// The number of outputs.
    pub fn num_outputs(&self) -> usize {
        self.names.len()
    }

    /// The noise-free outputs `h(x)` into `out`.
    ///
    /// # Panics
    /// When a slice has the wrong length.
    #[inline]
    pub fn outputs<S: Scalar>(&self, x: &[S], out: &mut [S]) {
        self.tape.eval_split(x, &[], out);
    }

    /// The output names.
    pub fn output_names(&self) -> &[String] {
        &self.names
    }

    /// The angle flag of each output.
    pub fn angle_outputs(&self) -> &[bool] {
        &self.angles
    }

    /// The compiled tape.
    pub fn tape(&self) -> &Tape {
        &self.tape
    }

    /// The recorded program of the outputs, which [`Measurement::measure_derivatives`] and
    /// [`Measurement::measure_weighted`] run; `None` for outputs that branch on their values (`min`, `max`), which the
    /// estimator differentiates with dual numbers instead.
    pub fn program(&self) -> Option<&OutputProgram> {
        self.program.as_deref()
    }

    /// Each output's value, gradient and Hessian at `x` from the program: `false` when the
    /// outputs have none or `x` is not of this sensor's state dimension.
    pub fn output_derivatives<const NX: usize>(
        &self,
        x: &[f64; NX],
        sink: &mut OutputSink<'_, NX>,
    ) -> bool {
        self.program().is_some_and(|p| p.derivatives(x, sink))
    }

    /// The outputs' values and gradients at `x`, and their Hessians summed with the
    /// weights `weigh` returns, from the program (see [`Measurement::measure_weighted`]):
    /// `false` when the outputs have none or `x` is not of this sensor's state dimension.
    pub fn output_weighted<const NX: usize>(
        &self,
        x: &[f64; NX],
        weigh: &mut WeightedOutputSink<'_, NX>,
        hessian: &mut SMatrix<f64, NX, NX>,
    ) -> bool {
        self.program()
            .is_some_and(|p| p.weighted(x, weigh, hessian))
    }
}

/// [`EquationOutputs`] over a compile-time number of states, implementing [`Measurement`]
/// (the number of outputs stays a run-time length, as for every sensor).
#[derive(Debug, Clone, PartialEq)]
pub struct EquationMeasurement<const NX: usize> {
    outputs: EquationOutputs,
}

impl<const NX: usize> EquationMeasurement<NX> {
    /// Compiles `spec`; fails when it is invalid or reads another number of states.
    pub fn new(spec: &EquationOutputSpec) -> Result<Self, EquationError> {
        let outputs = EquationOutputs::new(spec)?;
        if outputs.num_states != NX {
            return Err(EquationError::DimensionMismatch {
                what: "states",
                expected: NX,
                found: outputs.num_states,
            });
        }
        Ok(Self { outputs })
    }

    /// The run-time outputs this measurement evaluates.
    pub fn equations(&self) -> &EquationOutputs {
        &self.outputs
    }
}

impl<const NX: usize> Measurement<NX> for EquationMeasurement<NX> {
    fn outputs(&self) -> usize {
        self.outputs.num_outputs()
    }

    #[inline]
    fn measure_into<S: Scalar>(&self, x: &[S; NX], y: &mut [S]) {
        self.outputs.outputs(x, y);
    }

    fn measure_derivatives(&self, x: &[f64; NX], sink: &mut OutputSink<'_, NX>) -> bool {
        self.outputs.output_derivatives(x, sink)
    }

    fn measure_weighted(
        &self,
        x: &[f64; NX],
        weigh: &mut WeightedOutputSink<'_, NX>,
        hessian: &mut SMatrix<f64, NX, NX>,
    ) -> bool {
        self.outputs.output_weighted(x, weigh, hessian)
    }

    fn angle_outputs(&self, out: &mut [bool]) {
        out.copy_from_slice(&self.outputs.angles);
    }

    fn output_names(&self) -> Vec<String> {
        self.outputs.names.clone()
    }
}
