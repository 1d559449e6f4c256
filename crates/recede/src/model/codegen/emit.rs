//! Writes a recorded [`Graph`] out as one straight-line Rust function: the values and local
//! partials in recording order, the tangents over the inputs with their structural zeros
//! left out (so the Jacobian costs only its nonzero paths), and, when a weight is nonzero,
//! the first-order adjoints and the weighted Hessian summed over the curved operations,
//! each entry a sum of the products that reach it.

use super::record::{Graph, Op, Operand};
use crate::model::discrete::ops::{Binary, Unary};
use std::collections::BTreeMap;
use std::fmt::Write;

/// A factor in the generated code: a unit, its negative, or a name or literal.
#[derive(Debug, Clone, PartialEq)]
enum Factor {
    One,
    MinusOne,
    Atom(String),
}

impl Factor {
    fn text(&self) -> String {
        match self {
            Self::One => "1.0".into(),
            Self::MinusOne => "(-1.0)".into(),
            Self::Atom(s) => s.clone(),
        }
    }
}

/// One product of factors, as `(negative, text)`; the text is `1.0` for a product of units.
fn product(factors: &[&Factor]) -> (bool, String) {
    let mut negative = false;
    let mut parts = Vec::new();
    for f in factors {
        match f {
            Factor::One => {}
            Factor::MinusOne => negative = !negative,
            Factor::Atom(s) => parts.push(s.as_str()),
        }
    }
    let text = if parts.is_empty() {
        "1.0".to_string()
    } else {
        parts.join(" * ")
    };
    (negative, text)
}

/// A sum of products as one expression; `None` for the empty sum.
fn sum(terms: &[(bool, String)]) -> Option<String> {
    let mut out = String::new();
    for (i, (negative, text)) in terms.iter().enumerate() {
        match (i, negative) {
            (0, false) => out.push_str(text),
            (0, true) => {
                out.push('-');
                out.push_str(text);
            }
            (_, false) => {
                out.push_str(" + ");
                out.push_str(text);
            }
            (_, true) => {
                out.push_str(" - ");
                out.push_str(text);
            }
        }
    }
    (!terms.is_empty()).then_some(out)
}

/// The factor for a one-term sum that needs no variable of its own, else `None`.
fn alias(terms: &[(bool, String)]) -> Option<Factor> {
    match terms {
        [(false, t)] if t == "1.0" => Some(Factor::One),
        [(true, t)] if t == "1.0" => Some(Factor::MinusOne),
        [(false, t)] if !t.contains(' ') => Some(Factor::Atom(t.clone())),
        _ => None,
    }
}

/// An `f64` as a Rust expression that evaluates to exactly it.
pub(super) fn literal(c: f64) -> String {
    if c.is_nan() {
        "f64::NAN".into()
    } else if c == f64::INFINITY {
        "f64::INFINITY".into()
    } else if c == f64::NEG_INFINITY {
        "f64::NEG_INFINITY".into()
    } else if c.is_sign_negative() {
        // `{:?}` prints the shortest text that reads back as the same bits.
        format!("({c:?})")
    } else {
        format!("{c:?}")
    }
}

fn unary_path(op: Unary) -> String {
    match op {
        Unary::Powi(n) => format!("Unary::Powi({n})"),
        Unary::Powf(p) => format!("Unary::Powf({})", literal(p)),
        Unary::Log(b) => format!("Unary::Log({})", literal(b)),
        other => format!("Unary::{other:?}"),
    }
}

/// Which of `binary`'s five partials `[a, b, aa, ab, bb]` can be nonzero.
pub(super) fn binary_nonzero(op: Binary) -> [bool; 5] {
    match op {
        Binary::Add | Binary::Sub | Binary::Rem => [true, true, false, false, false],
        Binary::Mul => [true, true, false, true, false],
        Binary::Div => [true, true, false, true, true],
        Binary::Atan2 => [true; 5],
    }
}

/// One node's local partials with respect to its node operands, and its second partials.
#[derive(Default)]
struct Local {
    /// `(operand node, first partial)`, one per node operand (twice for `x * x`).
    firsts: Vec<(usize, Factor)>,
    /// The second partials: `(a, b, c, cross)` adds `c ta tb'` to the Hessian of the node
    /// (with `a == b`: a square term, `aa` or `bb`), or with `cross` `c (ta tb' + tb ta')`.
    seconds: Vec<(usize, usize, Factor, bool)>,
}

/// The names the generated code uses.
struct Names<'a> {
    nx: usize,
    nu: usize,
    /// The parameters' names, after the states and controls.
    parameters: &'a [&'a str],
}

impl Names<'_> {
    fn value(&self, k: usize) -> String {
        if k < self.nx {
            format!("x[{k}]")
        } else {
            format!("v{k}")
        }
    }

    fn operand(&self, graph: &Graph, o: Operand) -> String {
        match o {
            Operand::Const(c) => literal(c),
            Operand::Node(k) => match graph.nodes[k as usize] {
                Op::Input(i) if i >= self.nx + self.nu => {
                    self.parameters[i - self.nx - self.nu].to_string()
                }
                Op::Input(i) if i >= self.nx => format!("u[{}]", i - self.nx),
                _ => self.value(k as usize),
            },
        }
    }
}

/// What the emitter counted, for the generated function's doc comment.
pub(super) struct Counts {
    pub(super) operations: usize,
    pub(super) tangent_entries: usize,
    pub(super) hessian_terms: usize,
}

/// The body of the generated function: statements that leave the result in `d`.
///
/// `jacobians` names the result's Jacobian fields: `["fx", "fu"]` for a right-hand side,
/// `["a", "b"]` for a discrete step. `parameters` names the inputs after the states and
/// controls, which are not differentiated (a step's sample time).
pub(super) fn body(
    graph: &Graph,
    outputs: &[Operand],
    nx: usize,
    nu: usize,
    jacobians: [&str; 2],
    parameters: &[&str],
) -> (String, Counts) {
    let n = nx + nu;
    let names = Names { nx, nu, parameters };
    let mut code = String::new();
    let mut tangents: Vec<Vec<(usize, Factor)>> = Vec::with_capacity(graph.nodes.len());
    let mut locals: Vec<Local> = Vec::with_capacity(graph.nodes.len());
    let mut counts = Counts {
        operations: 0,
        tangent_entries: 0,
        hessian_terms: 0,
    };
    for (k, op) in graph.nodes.iter().enumerate() {
        let mut local = Local::default();
        let node = |o: Operand| match o {
            Operand::Node(i) => Some(i as usize),
            Operand::Const(_) => None,
        };
        match *op {
            Op::Input(i) => {
                tangents.push(if i < n {
                    vec![(i, Factor::One)]
                } else {
                    vec![]
                });
                locals.push(local);
                continue;
            }
            Op::Unary(Unary::Neg, a) => {
                let _ = writeln!(code, "    let v{k} = -{};", names.operand(graph, a));
                local.firsts.extend(node(a).map(|a| (a, Factor::MinusOne)));
            }
            Op::Unary(u, a) => {
                let _ = writeln!(
                    code,
                    "    let (v{k}, d{k}, e{k}) = unary({}, {});",
                    unary_path(u),
                    names.operand(graph, a)
                );
                if let Some(a) = node(a) {
                    local.firsts.push((a, Factor::Atom(format!("d{k}"))));
                    if u != Unary::Abs {
                        local
                            .seconds
                            .push((a, a, Factor::Atom(format!("e{k}")), false));
                    }
                }
            }
            Op::Binary(b, x, y) => {
                let (xs, ys) = (names.operand(graph, x), names.operand(graph, y));
                let nonzero = binary_nonzero(b);
                // The partials that need no call: sums, products, division by a constant.
                let simple: Option<[Factor; 2]> = match (b, x, y) {
                    (Binary::Add, ..) => Some([Factor::One, Factor::One]),
                    (Binary::Sub, ..) => Some([Factor::One, Factor::MinusOne]),
                    (Binary::Mul, ..) => Some([Factor::Atom(ys.clone()), Factor::Atom(xs.clone())]),
                    (Binary::Div, _, Operand::Const(c)) => {
                        Some([Factor::Atom(literal(1.0 / c)), Factor::One])
                    }
                    _ => None,
                };
                if let Some([pa, pb]) = simple {
                    let sym = match b {
                        Binary::Add => "+",
                        Binary::Sub => "-",
                        Binary::Mul => "*",
                        _ => "/",
                    };
                    let _ = writeln!(code, "    let v{k} = {xs} {sym} {ys};");
                    local.firsts.extend(node(x).map(|a| (a, pa)));
                    local.firsts.extend(node(y).map(|b| (b, pb)));
                    if let (Binary::Mul, Some(a), Some(c)) = (b, node(x), node(y)) {
                        local.seconds.push((a, c, Factor::One, true));
                    }
                } else {
                    let _ = writeln!(
                        code,
                        "    let (v{k}, p{k}) = binary(Binary::{b:?}, {xs}, {ys});"
                    );
                    let p = |i: usize| Factor::Atom(format!("p{k}[{i}]"));
                    local.firsts.extend(node(x).map(|a| (a, p(0))));
                    local.firsts.extend(node(y).map(|b| (b, p(1))));
                    let pairs = [(x, x, 2, false), (x, y, 3, true), (y, y, 4, false)];
                    for (o1, o2, i, cross) in pairs {
                        if let (true, Some(a), Some(c)) = (nonzero[i], node(o1), node(o2)) {
                            local.seconds.push((a, c, p(i), cross));
                        }
                    }
                }
            }
        }
        counts.operations += 1;
        // The tangent lane by lane: the operands' lanes weighted by the first partials.
        let mut lanes: BTreeMap<usize, Vec<(bool, String)>> = BTreeMap::new();
        for (a, pa) in &local.firsts {
            for (j, t) in &tangents[*a] {
                lanes.entry(*j).or_default().push(product(&[pa, t]));
            }
        }
        let mut tangent = Vec::with_capacity(lanes.len());
        for (j, terms) in lanes {
            let factor = alias(&terms).unwrap_or_else(|| {
                let expr = sum(&terms).expect("a lane has a term");
                let _ = writeln!(code, "    let t{k}_{j} = {expr};");
                counts.tangent_entries += 1;
                Factor::Atom(format!("t{k}_{j}"))
            });
            tangent.push((j, factor));
        }
        tangents.push(tangent);
        locals.push(local);
    }
    // The value and the Jacobian.
    for (i, o) in outputs.iter().enumerate() {
        let _ = writeln!(code, "    d.f[{i}] = {};", names.operand(graph, *o));
        if let Operand::Node(k) = o {
            for (j, t) in &tangents[*k as usize] {
                let (name, col) = if *j < nx {
                    (jacobians[0], *j)
                } else {
                    (jacobians[1], j - nx)
                };
                let _ = writeln!(code, "    d.{name}[({i}, {col})] = {};", t.text());
            }
        }
    }
    // The adjoints, from the outputs back: each node's is complete once every later node
    // (all its users) has been given its own.
    let mut users: Vec<Vec<(usize, Factor)>> = vec![Vec::new(); graph.nodes.len()];
    for (m, local) in locals.iter().enumerate() {
        for (a, p) in &local.firsts {
            users[*a].push((m, p.clone()));
        }
    }
    let mut weights: Vec<Vec<usize>> = vec![Vec::new(); graph.nodes.len()];
    for (i, o) in outputs.iter().enumerate() {
        if let Operand::Node(k) = o {
            weights[*k as usize].push(i);
        }
    }
    let mut hess = String::new();
    let mut adjoints: Vec<Option<Factor>> = vec![None; graph.nodes.len()];
    for k in (n..graph.nodes.len()).rev() {
        // A node without tangents (a parameter, or what depends only on parameters) has
        // operands without them too: its adjoint would reach no Hessian entry.
        if tangents[k].is_empty() {
            continue;
        }
        let mut terms: Vec<(bool, String)> = weights[k]
            .iter()
            .map(|i| (false, format!("w[{i}]")))
            .collect();
        for (m, p) in &users[k] {
            if let Some(adj) = &adjoints[*m] {
                terms.push(product(&[p, adj]));
            }
        }
        if terms.is_empty() {
            continue;
        }
        adjoints[k] = Some(alias(&terms).unwrap_or_else(|| {
            let _ = writeln!(hess, "        let a{k} = {};", sum(&terms).expect("terms"));
            Factor::Atom(format!("a{k}"))
        }));
    }
    // The Hessian's lower triangle over the inputs: every curved node's adjoint times its
    // second partials, contracted with its operands' tangents.
    let mut entries: BTreeMap<(usize, usize), Vec<(bool, String)>> = BTreeMap::new();
    for (k, local) in locals.iter().enumerate() {
        let Some(adj) = &adjoints[k] else { continue };
        for (s, (a, b, second, cross)) in local.seconds.iter().enumerate() {
            let c = match product(&[second, adj]) {
                (false, t) if !t.contains(' ') => Factor::Atom(t),
                (negative, t) => {
                    let sign = if negative { "-" } else { "" };
                    let _ = writeln!(hess, "        let c{k}_{s} = {sign}{t};");
                    Factor::Atom(format!("c{k}_{s}"))
                }
            };
            for (p, tp) in &tangents[*a] {
                for (q, tq) in &tangents[*b] {
                    // A square term is symmetric already: each unordered pair once. A
                    // cross term gives each pair to both orders, so the diagonal twice.
                    if !cross && p < q {
                        continue;
                    }
                    let term = product(&[&c, tp, tq]);
                    let repeats = if *cross && p == q { 2 } else { 1 };
                    for _ in 0..repeats {
                        entries
                            .entry((*p.max(q), *p.min(q)))
                            .or_default()
                            .push(term.clone());
                        counts.hessian_terms += 1;
                    }
                }
            }
        }
    }
    for ((i, j), terms) in entries {
        let expr = sum(&terms).expect("an entry has a term");
        let _ = writeln!(hess, "        let h = {expr};");
        let mut places = vec![];
        match (i < nx, j < nx) {
            (true, _) => {
                places.push(format!("hxx[({i}, {j})]"));
                if i != j {
                    places.push(format!("hxx[({j}, {i})]"));
                }
            }
            (false, true) => places.push(format!("hux[({}, {j})]", i - nx)),
            (false, false) => {
                places.push(format!("huu[({}, {})]", i - nx, j - nx));
                if i != j {
                    places.push(format!("huu[({}, {})]", j - nx, i - nx));
                }
            }
        }
        for place in places {
            let _ = writeln!(hess, "        d.{place} = h;");
        }
    }
    if !hess.is_empty() {
        code.push_str("    if w.iter().any(|&wi| wi != 0.0) {\n");
        code.push_str(&hess);
        code.push_str("    }\n");
    }
    (code, counts)
}
