//! Models from equations: the spec, its checks, and the typed wrappers that implement
//! [`Dynamics`] and [`StepModel`] (sensors are in `outputs.rs`, on the same symbol table and
//! compiler).

use super::error::{EquationError, Location};
use super::lower::TapeBuilder;
use super::parser::{is_identifier, Parser, CONSTANTS, FUNCTIONS};
use super::tape::{Arg, Symbol, Tape};
use crate::model::codegen::StepProgram;
use crate::model::{
    Discretized, Dynamics, Integrator, PlanarPose, Scalar, StepDerivatives, StepModel,
};
use std::collections::HashMap;
use std::sync::Arc;

/// The equations of a model: continuous `xdot = f(x, u)` or a discrete map `x+ = F(x, u)`.
#[derive(Debug, Clone, PartialEq)]
pub enum Equations {
    /// One right-hand side per state (integrated by the problem's integrator).
    Rhs(Vec<String>),
    /// One next-state expression per state (a discrete model, over one sample).
    Next(Vec<String>),
}

impl Equations {
    fn field(&self) -> &'static str {
        match self {
            Equations::Rhs(_) => "rhs",
            Equations::Next(_) => "next",
        }
    }

    fn texts(&self) -> &[String] {
        match self {
            Equations::Rhs(v) | Equations::Next(v) => v,
        }
    }
}

/// Where the planar pose sits, by state name (see [`PlanarPose`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PoseSpec {
    /// The x coordinate's state.
    pub x: String,
    /// The y coordinate's state.
    pub y: String,
    /// The heading's state, if any.
    pub heading: Option<String>,
}

/// A model written as equations: names of states, controls and parameters, one equation
/// per state, the angle states and the pose.
#[derive(Debug, Clone, PartialEq)]
pub struct EquationModelSpec {
    /// State names, in state order.
    pub states: Vec<String>,
    /// Control names, in control order.
    pub controls: Vec<String>,
    /// Parameters: name and value (folded into the tape as constants).
    pub parameters: Vec<(String, f64)>,
    /// The equations.
    pub equations: Equations,
    /// The states that are angles (their errors are wrapped).
    pub angles: Vec<String>,
    /// The planar pose, for figures.
    pub pose: Option<PoseSpec>,
}

/// Builds the symbol table: inputs of block A, of block B, then parameters.
pub(super) fn symbols(
    a: (&[String], &'static str),
    b: (&[String], &'static str),
    parameters: &[(String, f64)],
) -> Result<HashMap<String, Symbol>, EquationError> {
    let mut table: HashMap<String, (Symbol, &'static str)> = HashMap::new();
    let mut declare = |name: &str, kind: &'static str, sym: Symbol| {
        if !is_identifier(name) {
            return Err(EquationError::InvalidName {
                name: name.to_string(),
                kind,
            });
        }
        if FUNCTIONS.iter().any(|f| f.0 == name) || CONSTANTS.iter().any(|c| c.0 == name) {
            return Err(EquationError::ReservedName {
                name: name.to_string(),
                kind,
            });
        }
        if let Some((_, first)) = table.get(name) {
            return Err(EquationError::DuplicateName {
                name: name.to_string(),
                first,
                second: kind,
            });
        }
        table.insert(name.to_string(), (sym, kind));
        Ok(())
    };
    for (i, n) in a.0.iter().enumerate() {
        declare(n, a.1, Symbol::Input(Arg::A(i as u32)))?;
    }
    for (i, n) in b.0.iter().enumerate() {
        declare(n, b.1, Symbol::Input(Arg::B(i as u32)))?;
    }
    for (n, v) in parameters {
        if !v.is_finite() {
            return Err(EquationError::NonFiniteParameter {
                name: n.clone(),
                value: *v,
            });
        }
        declare(n, "parameter", Symbol::Value(*v))?;
    }
    let mut out: HashMap<String, Symbol> = table.into_iter().map(|(k, (s, _))| (k, s)).collect();
    for (name, value) in CONSTANTS {
        out.insert(name.to_string(), Symbol::Value(value));
    }
    Ok(out)
}

/// Parses every text of `field` into one tape.
pub(super) fn compile(
    field: &str,
    texts: &[String],
    table: &HashMap<String, Symbol>,
    inputs: (usize, usize),
) -> Result<Tape, EquationError> {
    let mut builder = TapeBuilder::new(table);
    for (index, text) in texts.iter().enumerate() {
        let at = Location {
            field: field.to_string(),
            index,
            text: text.clone(),
            column: 1,
        };
        let expr = Parser::parse(&at)?;
        let unknown = |name: &str, column: usize| EquationError::UnknownSymbol {
            at: Location {
                column,
                ..at.clone()
            },
            name: name.to_string(),
        };
        builder.push(&expr, &unknown)?;
    }
    Ok(builder.finish(inputs.0, inputs.1))
}

fn state_index(states: &[String], role: &'static str, name: &str) -> Result<usize, EquationError> {
    states
        .iter()
        .position(|s| s == name)
        .ok_or_else(|| EquationError::UnknownState {
            role,
            name: name.to_string(),
        })
}

/// A checked and compiled [`EquationModelSpec`] with run-time dimensions.
#[derive(Debug, Clone, PartialEq)]
pub struct EquationModel {
    states: Vec<String>,
    controls: Vec<String>,
    discrete: bool,
    tape: Tape,
    angles: Vec<bool>,
    pose: Option<PlanarPose>,
}

impl EquationModel {
    /// Checks the declarations, parses every equation once and builds the tape.
    pub fn new(spec: &EquationModelSpec) -> Result<Self, EquationError> {
        let texts = spec.equations.texts();
        let field = spec.equations.field();
        if texts.len() != spec.states.len() {
            return Err(EquationError::CountMismatch {
                field,
                what: "states",
                expected: spec.states.len(),
                found: texts.len(),
                hint: "every state needs exactly one equation, in state order",
            });
        }
        let table = symbols(
            (&spec.states, "state"),
            (&spec.controls, "control"),
            &spec.parameters,
        )?;
        let tape = compile(
            field,
            texts,
            &table,
            (spec.states.len(), spec.controls.len()),
        )?;
        let mut angles = vec![false; spec.states.len()];
        for a in &spec.angles {
            angles[state_index(&spec.states, "angle", a)?] = true;
        }
        let pose = match &spec.pose {
            None => None,
            Some(p) => Some(PlanarPose {
                x: state_index(&spec.states, "pose x", &p.x)?,
                y: state_index(&spec.states, "pose y", &p.y)?,
                heading: match &p.heading {
                    Some(h) => Some(state_index(&spec.states, "pose heading", h)?),
                    None => None,
                },
            }),
        };
        Ok(Self {
            states: spec.states.clone(),
            controls: spec.controls.clone(),
            discrete: matches!(spec.equations, Equations::Next(_)),
            tape,
            angles,
            pose,
        })
    }

    /// The number of states.
    pub fn num_states(&self) -> usize {
        self.states.len()
    }

    /// The number of controls.
    pub fn num_controls(&self) -> usize {
        self.controls.len()
    }

    /// Whether the equations are a discrete map (`next`) rather than a right-hand side.
    pub fn is_discrete(&self) -> bool {
        self.discrete
    }

    /// The compiled tape (states first, then controls).
    pub fn tape(&self) -> &Tape {
        &self.tape
    }

    /// The state names.
    pub fn state_names(&self) -> &[String] {
        &self.states
    }

    /// The control names.
    pub fn control_names(&self) -> &[String] {
        &self.controls
    }

    /// The angle flag of each state.
    pub fn angle_states(&self) -> &[bool] {
        &self.angles
    }

    /// The planar pose, if declared.
    pub fn planar_pose(&self) -> Option<PlanarPose> {
        self.pose
    }

    /// Evaluates the equations (`f(x, u)` or `F(x, u)`) into `out`.
    ///
    /// # Panics
    /// When a slice has the wrong length.
    #[inline]
    pub fn eval<S: Scalar>(&self, x: &[S], u: &[S], out: &mut [S]) {
        self.tape.eval_split(x, u, out);
    }

    fn check_dims(&self, nx: usize, nu: usize) -> Result<(), EquationError> {
        for (what, expected, found) in [
            ("states", nx, self.num_states()),
            ("controls", nu, self.num_controls()),
        ] {
            if expected != found {
                return Err(EquationError::DimensionMismatch {
                    what,
                    expected,
                    found,
                });
            }
        }
        Ok(())
    }
}

/// Continuous dynamics from equations, with `NX` states and `NU` controls: implements
/// [`Dynamics`], so the solver differentiates the tape exactly like a Rust model.
#[derive(Debug, Clone, PartialEq)]
pub struct EquationDynamics<const NX: usize, const NU: usize> {
    model: EquationModel,
    angles: [bool; NX],
    /// The whole Euler and RK4 steps recorded as programs (`None` for equations that
    /// branch: `min`, `max`), shared by the clones.
    programs: Option<Arc<[StepProgram<NX, NU>; 2]>>,
}

impl<const NX: usize, const NU: usize> EquationDynamics<NX, NU> {
    /// Compiles `spec`; fails when it is invalid, discrete, or its dimensions differ from
    /// `NX` and `NU`.
    pub fn new(spec: &EquationModelSpec) -> Result<Self, EquationError> {
        Self::from_model(EquationModel::new(spec)?)
    }

    /// Wraps an already compiled model.
    pub fn from_model(model: EquationModel) -> Result<Self, EquationError> {
        if model.discrete {
            return Err(EquationError::WrongKind {
                expected: "continuous (rhs)",
                found: "discrete (next)",
            });
        }
        model.check_dims(NX, NU)?;
        let angles = std::array::from_fn(|i| model.angles[i]);
        let mut dynamics = Self {
            model,
            angles,
            programs: None,
        };
        // Recorded once here, at no point in particular: the equations' operations do not
        // depend on the values unless they branch, and then the tape records each point.
        let euler = StepProgram::for_dynamics(&dynamics, Integrator::Euler);
        let rk4 = StepProgram::for_dynamics(&dynamics, Integrator::Rk4);
        if let (Ok(euler), Ok(rk4)) = (euler, rk4) {
            dynamics.programs = Some(Arc::new([euler, rk4]));
        }
        Ok(dynamics)
    }

    /// The compiled model.
    pub fn model(&self) -> &EquationModel {
        &self.model
    }

    /// The recorded step program of `integrator`, which [`Dynamics::step_derivatives`]
    /// runs; `None` for equations that branch on their values (`min`, `max`),
    /// whose steps are recorded afresh at every point instead.
    pub fn step_program(&self, integrator: Integrator) -> Option<&StepProgram<NX, NU>> {
        let programs = self.programs.as_deref()?;
        Some(match integrator {
            Integrator::Euler => &programs[0],
            Integrator::Rk4 => &programs[1],
        })
    }
}

impl<const NX: usize, const NU: usize> Dynamics<NX, NU> for EquationDynamics<NX, NU> {
    #[inline]
    fn rhs<S: Scalar>(&self, x: &[S; NX], u: &[S; NU]) -> [S; NX] {
        let mut out = [S::zero(); NX];
        self.model.tape.eval_split(x, u, &mut out);
        out
    }

    fn step_derivatives(
        &self,
        dt: f64,
        integrator: Integrator,
        x: &[f64; NX],
        u: &[f64; NU],
        w: &[f64; NX],
    ) -> Option<StepDerivatives<NX, NU>> {
        Some(self.step_program(integrator)?.derivatives(dt, x, u, w))
    }

    fn angle_states(&self) -> [bool; NX] {
        self.angles
    }

    fn state_names(&self) -> Vec<String> {
        self.model.states.clone()
    }

    fn control_names(&self) -> Vec<String> {
        self.model.controls.clone()
    }

    fn planar_pose(&self) -> Option<PlanarPose> {
        self.model.pose
    }
}

/// A discrete model from `next` equations: `x+ = F(x, u)` over one sample. Implements
/// [`StepModel`], so the MPC, the MHE, the EKF and the plant use it as they use a
/// discretised continuous model (the solver differentiates the tape).
#[derive(Debug, Clone, PartialEq)]
pub struct EquationMap<const NX: usize, const NU: usize> {
    model: EquationModel,
    angles: [bool; NX],
    /// The map recorded as a program (`None` for equations that branch), shared by the
    /// clones.
    program: Option<Arc<StepProgram<NX, NU>>>,
}

impl<const NX: usize, const NU: usize> EquationMap<NX, NU> {
    /// Compiles `spec`; fails when it is invalid, continuous, or of other dimensions.
    pub fn new(spec: &EquationModelSpec) -> Result<Self, EquationError> {
        Self::from_model(EquationModel::new(spec)?)
    }

    /// Wraps an already compiled model; fails when it is continuous or of other
    /// dimensions.
    pub fn from_model(model: EquationModel) -> Result<Self, EquationError> {
        if !model.discrete {
            return Err(EquationError::WrongKind {
                expected: "discrete (next)",
                found: "continuous (rhs)",
            });
        }
        model.check_dims(NX, NU)?;
        let angles = std::array::from_fn(|i| model.angles[i]);
        let mut map = Self {
            model,
            angles,
            program: None,
        };
        map.program = StepProgram::for_map(&map).ok().map(Arc::new);
        Ok(map)
    }

    /// The recorded program of the map, which [`StepModel::step_derivatives`] runs; `None`
    /// for equations that branch on their values (`min`, `max`), which the solver
    /// differentiates with dual numbers instead.
    pub fn step_program(&self) -> Option<&StepProgram<NX, NU>> {
        self.program.as_deref()
    }

    /// The next state `F(x, u)`.
    #[inline]
    pub fn next<S: Scalar>(&self, x: &[S; NX], u: &[S; NU]) -> [S; NX] {
        let mut out = [S::zero(); NX];
        self.model.tape.eval_split(x, u, &mut out);
        out
    }

    /// The compiled model (names, angles, pose).
    pub fn model(&self) -> &EquationModel {
        &self.model
    }
}

impl<const NX: usize, const NU: usize> StepModel<NX, NU> for EquationMap<NX, NU> {
    #[inline]
    fn step<S: Scalar>(&self, x: &[S; NX], u: &[S; NU]) -> [S; NX] {
        self.next(x, u)
    }

    fn step_derivatives(
        &self,
        x: &[f64; NX],
        u: &[f64; NU],
        w: &[f64; NX],
    ) -> Option<StepDerivatives<NX, NU>> {
        // The map reads no sample time.
        Some(self.step_program()?.derivatives(0.0, x, u, w))
    }

    fn angle_states(&self) -> [bool; NX] {
        self.angles
    }

    fn state_names(&self) -> Vec<String> {
        self.model.states.clone()
    }

    fn control_names(&self) -> Vec<String> {
        self.model.controls.clone()
    }

    fn planar_pose(&self) -> Option<PlanarPose> {
        self.model.pose
    }
}

/// An equation model of either kind as one [`StepModel`]: `rhs` equations discretised
/// with a sample time and an integrator, or `next` equations as they are.
///
/// One type for both kinds, so that a scenario's equation model is dispatched to one
/// closed loop per pair of dimensions rather than two (each is a full monomorphisation of
/// the MPC, the MHE and the EKF); the kind is matched once per evaluation, which costs
/// nothing next to the tape.
#[derive(Debug, Clone, PartialEq)]
pub enum EquationStep<const NX: usize, const NU: usize> {
    /// Continuous dynamics (`rhs`), discretised.
    Continuous(Discretized<EquationDynamics<NX, NU>>),
    /// A discrete map (`next`).
    Discrete(EquationMap<NX, NU>),
}

impl<const NX: usize, const NU: usize> EquationStep<NX, NU> {
    /// Wraps a compiled model of either kind: `rhs` equations are discretised with the
    /// sample time `dt` and `integrator`, `next` equations ignore both (they already are
    /// the map over one sample). Fails when the dimensions differ from `NX` and `NU`.
    pub fn from_model(
        model: EquationModel,
        dt: f64,
        integrator: Integrator,
    ) -> Result<Self, EquationError> {
        Ok(if model.discrete {
            EquationStep::Discrete(EquationMap::from_model(model)?)
        } else {
            EquationStep::Continuous(Discretized::new(
                EquationDynamics::from_model(model)?,
                dt,
                integrator,
            ))
        })
    }

    /// The compiled model (names, angles, pose).
    pub fn model(&self) -> &EquationModel {
        match self {
            EquationStep::Continuous(d) => &d.model.model,
            EquationStep::Discrete(m) => &m.model,
        }
    }
}

impl<const NX: usize, const NU: usize> StepModel<NX, NU> for EquationStep<NX, NU> {
    #[inline]
    fn step<S: Scalar>(&self, x: &[S; NX], u: &[S; NU]) -> [S; NX] {
        match self {
            EquationStep::Continuous(d) => d.step(x, u),
            EquationStep::Discrete(m) => m.next(x, u),
        }
    }

    #[inline]
    fn step_derivatives(
        &self,
        x: &[f64; NX],
        u: &[f64; NU],
        w: &[f64; NX],
    ) -> Option<StepDerivatives<NX, NU>> {
        match self {
            EquationStep::Continuous(d) => d.step_derivatives(x, u, w),
            EquationStep::Discrete(m) => m.step_derivatives(x, u, w),
        }
    }

    fn angle_states(&self) -> [bool; NX] {
        let angles = self.model().angle_states();
        std::array::from_fn(|i| angles[i])
    }

    fn state_names(&self) -> Vec<String> {
        self.model().states.clone()
    }

    fn control_names(&self) -> Vec<String> {
        self.model().controls.clone()
    }

    fn planar_pose(&self) -> Option<PlanarPose> {
        self.model().pose
    }
}
