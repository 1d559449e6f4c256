use std::fmt;

/// Where in the user's equations an error sits: the field (`rhs`, `next`, `outputs`), the
/// equation's index in it, the equation's text and the 1-based column (in characters).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The list the equation came from: `rhs`, `next` or `outputs`.
    pub field: String,
    /// The equation's index in that list (0-based, as written `rhs[2]`).
    pub index: usize,
    /// The equation as written.
    pub text: String,
    /// 1-based column of the offending character or token.
    pub column: usize,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}[{}] ({:?}), column {}",
            self.field, self.index, self.text, self.column
        )
    }
}

/// Why a set of equations was rejected. Every message names the equation (and column) or
/// the declaration at fault, in the user's own terms.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EquationError {
    /// The text is not an expression (stray character, missing operand or parenthesis).
    #[error("{at}: syntax error: {message}")]
    Syntax {
        /// Where.
        at: Location,
        /// What was expected or found.
        message: String,
    },
    /// A name that is not a declared state, control, parameter or built-in constant.
    #[error("{at}: unknown symbol '{name}'")]
    UnknownSymbol {
        /// Where.
        at: Location,
        /// The name as written.
        name: String,
    },
    /// A call of something that is not a built-in function.
    #[error("{at}: unknown function '{name}' (known: {known})")]
    UnknownFunction {
        /// Where.
        at: Location,
        /// The name as written.
        name: String,
        /// The built-in functions, comma separated.
        known: String,
    },
    /// A built-in function called with the wrong number of arguments.
    #[error("{at}: {function}() takes {expected} argument{}, found {found}", if *expected == 1 { "" } else { "s" })]
    WrongArity {
        /// Where (the function's name).
        at: Location,
        /// The function.
        function: String,
        /// Its number of arguments.
        expected: usize,
        /// The number written.
        found: usize,
    },
    /// A name declared twice (as a state, control or parameter).
    #[error("'{name}' is declared twice (as a {first} and as a {second})")]
    DuplicateName {
        /// The name.
        name: String,
        /// The first declaration's kind (`state`, `control`, `parameter`).
        first: &'static str,
        /// The second declaration's kind.
        second: &'static str,
    },
    /// A declared name that is a built-in function or constant.
    #[error("the {kind} name '{name}' is reserved (a built-in function or constant)")]
    ReservedName {
        /// The name.
        name: String,
        /// The declaration's kind.
        kind: &'static str,
    },
    /// A declared name that is not an identifier (`[A-Za-z_][A-Za-z0-9_]*`).
    #[error("the {kind} name {name:?} is not a valid name (letters, digits and '_', not starting with a digit)")]
    InvalidName {
        /// The name.
        name: String,
        /// The declaration's kind.
        kind: &'static str,
    },
    /// A parameter value that is NaN or infinite.
    #[error("parameter '{name}' = {value} is not a finite number")]
    NonFiniteParameter {
        /// The parameter.
        name: String,
        /// Its value.
        value: f64,
    },
    /// The number of equations differs from the number of states (or outputs from their
    /// flags).
    #[error("{expected} {what} but {found} {field} equation{}: {hint}", if *found == 1 { "" } else { "s" })]
    CountMismatch {
        /// The equation list (`rhs`, `next`, `outputs`).
        field: &'static str,
        /// What is counted (`states`, `output angle flags`).
        what: &'static str,
        /// How many there should be.
        expected: usize,
        /// How many equations were given.
        found: usize,
        /// How to fix it.
        hint: &'static str,
    },
    /// An angle or pose entry that names no declared state.
    #[error("{role} '{name}' is not a declared state")]
    UnknownState {
        /// What the name was given as (`angle`, `pose x`, `pose y`, `pose heading`).
        role: &'static str,
        /// The name.
        name: String,
    },
    /// The equations' dimensions differ from the Rust type they are loaded into.
    #[error("the equations declare {found} {what}, but this model type has {expected}")]
    DimensionMismatch {
        /// `states`, `controls` or `outputs`.
        what: &'static str,
        /// The type's dimension.
        expected: usize,
        /// The spec's count.
        found: usize,
    },
    /// Continuous equations where discrete ones are needed, or the reverse.
    #[error("the model is given as {found} equations but {expected} equations are needed here")]
    WrongKind {
        /// `continuous (rhs)` or `discrete (next)`.
        expected: &'static str,
        /// The spec's kind.
        found: &'static str,
    },
}
