//! Lexer and Pratt parser: one equation's text into an [`Expr`] tree with columns.

use super::error::{EquationError, Location};

/// The built-in functions and their number of arguments.
pub(crate) const FUNCTIONS: [(&str, Func, usize); 19] = [
    ("sin", Func::Sin, 1),
    ("cos", Func::Cos, 1),
    ("tan", Func::Tan, 1),
    ("asin", Func::Asin, 1),
    ("acos", Func::Acos, 1),
    ("atan", Func::Atan, 1),
    ("atan2", Func::Atan2, 2),
    ("sinh", Func::Sinh, 1),
    ("cosh", Func::Cosh, 1),
    ("tanh", Func::Tanh, 1),
    ("exp", Func::Exp, 1),
    ("log", Func::Log, 1),
    ("sqrt", Func::Sqrt, 1),
    ("abs", Func::Abs, 1),
    ("min", Func::Min, 2),
    ("max", Func::Max, 2),
    ("pow", Func::Pow, 2),
    ("hypot", Func::Hypot, 2),
    ("ln", Func::Log, 1),
];

/// The built-in constants.
pub(crate) const CONSTANTS: [(&str, f64); 2] =
    [("pi", std::f64::consts::PI), ("e", std::f64::consts::E)];

/// A built-in function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum Func {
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
    Log,
    Sqrt,
    Abs,
    Min,
    Max,
    Pow,
    Hypot,
}

/// A binary operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

/// A parsed expression. Names are resolved later, when the tape is built.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Expr {
    Number(f64),
    /// A name and its 1-based column.
    Name(String, usize),
    Neg(Box<Expr>),
    Binary(BinOp, Box<Expr>, Box<Expr>),
    Call(Func, Vec<Expr>),
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64),
    Ident(String),
    Plus,
    Minus,
    Star,
    Slash,
    Caret,
    LParen,
    RParen,
    Comma,
    End,
}

fn describe(t: &Tok) -> String {
    match t {
        Tok::Num(v) => format!("number {v}"),
        Tok::Ident(s) => format!("'{s}'"),
        Tok::Plus => "'+'".into(),
        Tok::Minus => "'-'".into(),
        Tok::Star => "'*'".into(),
        Tok::Slash => "'/'".into(),
        Tok::Caret => "'^'".into(),
        Tok::LParen => "'('".into(),
        Tok::RParen => "')'".into(),
        Tok::Comma => "','".into(),
        Tok::End => "the end of the equation".into(),
    }
}

/// Whether `name` is an identifier: `[A-Za-z_][A-Za-z0-9_]*`.
pub(crate) fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// The parser of one equation; `at` carries the equation's field, index and text.
pub(crate) struct Parser<'a> {
    toks: Vec<(Tok, usize)>,
    pos: usize,
    at: &'a Location,
}

impl<'a> Parser<'a> {
    fn error(&self, column: usize, message: String) -> EquationError {
        EquationError::Syntax {
            at: Location {
                column,
                ..self.at.clone()
            },
            message,
        }
    }

    fn lex(at: &'a Location) -> Result<Vec<(Tok, usize)>, EquationError> {
        let chars: Vec<char> = at.text.chars().collect();
        let mut toks = Vec::new();
        let mut i = 0;
        let err = |column: usize, message: String| EquationError::Syntax {
            at: Location {
                column,
                ..at.clone()
            },
            message,
        };
        while i < chars.len() {
            let c = chars[i];
            let col = i + 1;
            if c.is_whitespace() {
                i += 1;
                continue;
            }
            if c.is_ascii_digit()
                || (c == '.' && chars.get(i + 1).is_some_and(|d| d.is_ascii_digit()))
            {
                let start = i;
                while i < chars.len() && chars[i].is_ascii_digit() {
                    i += 1;
                }
                if i < chars.len() && chars[i] == '.' {
                    i += 1;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
                if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                    let mut j = i + 1;
                    if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                        j += 1;
                    }
                    if j < chars.len() && chars[j].is_ascii_digit() {
                        i = j;
                        while i < chars.len() && chars[i].is_ascii_digit() {
                            i += 1;
                        }
                    } else {
                        return Err(err(i + 1, "exponent of a number needs digits".into()));
                    }
                }
                let text: String = chars[start..i].iter().collect();
                if i < chars.len() && (chars[i].is_ascii_alphabetic() || chars[i] == '_') {
                    return Err(err(
                        i + 1,
                        format!(
                            "a number ({text}) directly followed by a name: write '*' between them"
                        ),
                    ));
                }
                let value = text
                    .parse::<f64>()
                    .map_err(|_| err(col, format!("invalid number {text:?}")))?;
                toks.push((Tok::Num(value), col));
                continue;
            }
            if c.is_ascii_alphabetic() || c == '_' {
                let start = i;
                while i < chars.len() && (chars[i].is_ascii_alphanumeric() || chars[i] == '_') {
                    i += 1;
                }
                toks.push((Tok::Ident(chars[start..i].iter().collect()), col));
                continue;
            }
            let tok = match c {
                '+' => Tok::Plus,
                '-' => Tok::Minus,
                '*' if chars.get(i + 1) == Some(&'*') => {
                    i += 1;
                    Tok::Caret
                }
                '*' => Tok::Star,
                '/' => Tok::Slash,
                '^' => Tok::Caret,
                '(' => Tok::LParen,
                ')' => Tok::RParen,
                ',' => Tok::Comma,
                other => return Err(err(col, format!("unexpected character '{other}'"))),
            };
            toks.push((tok, col));
            i += 1;
        }
        toks.push((Tok::End, chars.len() + 1));
        Ok(toks)
    }

    /// Parses the whole equation.
    pub(crate) fn parse(at: &'a Location) -> Result<Expr, EquationError> {
        let toks = Self::lex(at)?;
        let mut p = Parser { toks, pos: 0, at };
        let e = p.expr(0)?;
        let (t, col) = p.peek();
        if *t != Tok::End {
            let msg = format!("unexpected {} after a complete expression", describe(t));
            return Err(p.error(col, msg));
        }
        Ok(e)
    }

    fn peek(&self) -> (&Tok, usize) {
        let (t, c) = &self.toks[self.pos];
        (t, *c)
    }

    fn next(&mut self) -> (Tok, usize) {
        let t = self.toks[self.pos].clone();
        if self.pos + 1 < self.toks.len() {
            self.pos += 1;
        }
        t
    }

    /// Binding powers: `+ -` 10, `* /` 20, unary minus 30 (its operand), `^` 40 (right
    /// associative, so `-x^2 = -(x^2)` and `2^-x` works).
    fn expr(&mut self, min_bp: u8) -> Result<Expr, EquationError> {
        let mut lhs = self.prefix()?;
        loop {
            let (op, lbp, rbp) = match self.peek().0 {
                Tok::Plus => (BinOp::Add, 10, 11),
                Tok::Minus => (BinOp::Sub, 10, 11),
                Tok::Star => (BinOp::Mul, 20, 21),
                Tok::Slash => (BinOp::Div, 20, 21),
                Tok::Caret => (BinOp::Pow, 40, 39),
                _ => break,
            };
            if lbp < min_bp {
                break;
            }
            self.next();
            let rhs = self.expr(rbp)?;
            lhs = Expr::Binary(op, Box::new(lhs), Box::new(rhs));
        }
        Ok(lhs)
    }

    fn prefix(&mut self) -> Result<Expr, EquationError> {
        let (tok, col) = self.next();
        match tok {
            Tok::Num(v) => Ok(Expr::Number(v)),
            Tok::Minus => Ok(Expr::Neg(Box::new(self.expr(30)?))),
            Tok::Plus => self.expr(30),
            Tok::LParen => {
                let e = self.expr(0)?;
                self.expect_close(col)?;
                Ok(e)
            }
            Tok::Ident(name) => {
                if *self.peek().0 != Tok::LParen {
                    return Ok(Expr::Name(name, col));
                }
                let Some(&(_, func, arity)) = FUNCTIONS.iter().find(|(n, _, _)| *n == name) else {
                    return Err(EquationError::UnknownFunction {
                        at: Location {
                            column: col,
                            ..self.at.clone()
                        },
                        name,
                        known: FUNCTIONS.map(|f| f.0).join(", "),
                    });
                };
                let (_, open) = self.next();
                let mut args = Vec::new();
                if *self.peek().0 != Tok::RParen {
                    loop {
                        args.push(self.expr(0)?);
                        if *self.peek().0 == Tok::Comma {
                            self.next();
                        } else {
                            break;
                        }
                    }
                }
                self.expect_close(open)?;
                if args.len() != arity {
                    return Err(EquationError::WrongArity {
                        at: Location {
                            column: col,
                            ..self.at.clone()
                        },
                        function: name,
                        expected: arity,
                        found: args.len(),
                    });
                }
                Ok(Expr::Call(func, args))
            }
            other => Err(self.error(
                col,
                format!(
                    "expected a number, a name or '(', found {}",
                    describe(&other)
                ),
            )),
        }
    }

    fn expect_close(&mut self, open: usize) -> Result<(), EquationError> {
        let (t, col) = self.peek();
        if *t == Tok::RParen {
            self.next();
            return Ok(());
        }
        let msg = format!(
            "expected ')' to close the '(' at column {open}, found {}",
            describe(t)
        );
        Err(self.error(col, msg))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Expr, EquationError> {
        let at = Location {
            field: "rhs".into(),
            index: 0,
            text: text.into(),
            column: 0,
        };
        Parser::parse(&at)
    }

    fn n(v: f64) -> Box<Expr> {
        Box::new(Expr::Number(v))
    }

    #[test]
    fn precedence_and_associativity() {
        use BinOp::*;
        // 1 - 2 - 3 = (1 - 2) - 3
        assert_eq!(
            parse("1 - 2 - 3").unwrap(),
            Expr::Binary(Sub, Box::new(Expr::Binary(Sub, n(1.0), n(2.0))), n(3.0))
        );
        // 2 ^ 3 ^ 2 = 2 ^ (3 ^ 2), and ** is ^
        let right = Expr::Binary(Pow, n(2.0), Box::new(Expr::Binary(Pow, n(3.0), n(2.0))));
        assert_eq!(parse("2^3^2").unwrap(), right);
        assert_eq!(parse("2**3**2").unwrap(), right);
        // -2^2 = -(2^2); 2^-1 parses
        assert_eq!(
            parse("-2^2").unwrap(),
            Expr::Neg(Box::new(Expr::Binary(Pow, n(2.0), n(2.0))))
        );
        assert_eq!(
            parse("2^-1").unwrap(),
            Expr::Binary(Pow, n(2.0), Box::new(Expr::Neg(n(1.0))))
        );
        // 1 + 2 * 3
        assert_eq!(
            parse("1 + 2 * 3").unwrap(),
            Expr::Binary(Add, n(1.0), Box::new(Expr::Binary(Mul, n(2.0), n(3.0))))
        );
        assert_eq!(parse("1.5e-3").unwrap(), Expr::Number(1.5e-3));
        assert_eq!(parse(".25").unwrap(), Expr::Number(0.25));
    }

    #[test]
    fn syntax_errors_name_the_column() {
        let col = |t: &str| match parse(t) {
            Err(EquationError::Syntax { at, .. }) => at.column,
            other => panic!("{t}: {other:?}"),
        };
        assert_eq!(col("1 +"), 4);
        assert_eq!(col("(1 + 2"), 7);
        assert_eq!(col("1 $ 2"), 3);
        assert_eq!(col("2x"), 2);
        assert_eq!(col("1 2"), 3);
        assert_eq!(col("sin(1,)"), 7);
        assert_eq!(col("1e+"), 2);
        assert_eq!(col(""), 1);
    }
}
