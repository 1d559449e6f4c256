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

use super::record::{self, Graph, Op, Operand, Sym};
use super::CodegenError;
use crate::model::discrete::integrate;
use crate::model::discrete::ops::{self, Binary, Unary};
use crate::model::{Dynamics, Integrator, StepDerivatives, StepModel};
use std::cell::RefCell;
use std::collections::{BTreeMap, HashMap};

/// The slot holding `0.0`.
const ZERO: u32 = 0;
/// The slot holding `1.0`.
const ONE: u32 = 1;
/// The slot holding `-1.0`.
const MINUS_ONE: u32 = 2;

/// One instruction of the value pass. Every operand and destination is a slot.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Eval {
    Add {
        a: u32,
        b: u32,
        v: u32,
    },
    Sub {
        a: u32,
        b: u32,
        v: u32,
    },
    Mul {
        a: u32,
        b: u32,
        v: u32,
    },
    Div {
        a: u32,
        b: u32,
        v: u32,
    },
    Neg {
        a: u32,
        v: u32,
    },
    /// `(value, first, second derivative)` into `v, v + 1, v + 2`.
    Unary {
        op: Unary,
        a: u32,
        v: u32,
    },
    /// The sine's triple into `sin`, the cosine's into `cos` (one `sin_cos`).
    SinCos {
        a: u32,
        sin: u32,
        cos: u32,
    },
    /// The value and the five partials into `v .. v + 6`.
    Binary {
        op: Binary,
        a: u32,
        b: u32,
        v: u32,
    },
}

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

/// What one node contributes to the passes after the values.
#[derive(Default)]
struct Local {
    /// `(operand node, slot of the partial)`, one per node operand.
    firsts: Vec<(usize, u32)>,
    /// `(a, b, slot of the second partial, cross)`, as in the source emitter.
    seconds: Vec<(usize, usize, u32, bool)>,
}

/// Hands out slots and remembers the constants.
struct Slots {
    constants: Vec<f64>,
    by_bits: HashMap<u64, u32>,
    next: u32,
}

impl Slots {
    fn constant(&mut self, c: f64) -> u32 {
        if let Some(&s) = self.by_bits.get(&c.to_bits()) {
            return s;
        }
        let s = self.constants.len() as u32;
        self.constants.push(c);
        self.by_bits.insert(c.to_bits(), s);
        s
    }

    fn take(&mut self, n: u32) -> u32 {
        let s = self.next;
        self.next += n;
        s
    }
}

impl Program {
    /// Builds the program of `graph` (inputs: `inputs` differentiated, then `parameters`)
    /// with the given outputs. The graph must not have branched.
    pub(super) fn new(
        graph: &Graph,
        outputs: &[Operand],
        inputs: usize,
        parameters: usize,
    ) -> Self {
        let len = graph.nodes.len();
        // The constants first, so that every other slot's place is known as it is handed
        // out: the operations' constant operands and the reciprocals of constant divisors.
        let mut slots = Slots {
            constants: Vec::new(),
            by_bits: HashMap::new(),
            next: 0,
        };
        for c in [0.0, 1.0, -1.0] {
            slots.constant(c);
        }
        let mut read = Vec::new();
        for op in &graph.nodes {
            match *op {
                Op::Input(_) => {}
                Op::Unary(_, a) => read.push(a),
                Op::Binary(b, x, y) => {
                    read.extend([x, y]);
                    if let (Binary::Div, Operand::Const(c)) = (b, y) {
                        read.push(Operand::Const(1.0 / c));
                    }
                }
            }
        }
        read.extend_from_slice(outputs);
        for o in read {
            if let Operand::Const(c) = o {
                slots.constant(c);
            }
        }
        slots.next = slots.constants.len() as u32;
        let input_slot = slots.take((inputs + parameters) as u32);
        let weight_slot = slots.take(outputs.len() as u32);

        // Pass 1: a value slot (and partial slots) per operation.
        let mut value = vec![0u32; len];
        let mut locals: Vec<Local> = Vec::with_capacity(len);
        let mut evals = Vec::new();
        // The cosine that a sine of the same operand already computes.
        let mut cosines: HashMap<u32, usize> = HashMap::new();
        for (k, op) in graph.nodes.iter().enumerate() {
            if let Op::Unary(Unary::Cos, Operand::Node(a)) = op {
                cosines.entry(*a).or_insert(k);
            }
        }
        let mut fused = vec![false; len];
        for (k, op) in graph.nodes.iter().enumerate() {
            let mut local = Local::default();
            let node = |o: &Operand| match *o {
                Operand::Node(i) => Some(i as usize),
                Operand::Const(_) => None,
            };
            let slot = |o: &Operand, value: &[u32], slots: &mut Slots| match *o {
                Operand::Node(i) => value[i as usize],
                Operand::Const(c) => slots.constant(c),
            };
            match *op {
                Op::Input(i) => value[k] = input_slot + i as u32,
                Op::Unary(Unary::Neg, ref a) => {
                    let (a_slot, v) = (slot(a, &value, &mut slots), slots.take(1));
                    value[k] = v;
                    evals.push(Eval::Neg { a: a_slot, v });
                    local.firsts.extend(node(a).map(|a| (a, MINUS_ONE)));
                }
                Op::Unary(u, ref a) => {
                    let a_slot = slot(a, &value, &mut slots);
                    if !fused[k] {
                        let v = slots.take(3);
                        value[k] = v;
                        let paired = match (u, a) {
                            (Unary::Sin, Operand::Node(i)) => cosines.get(i).copied(),
                            _ => None,
                        };
                        match paired.filter(|&m| m > k) {
                            Some(m) => {
                                let cos = slots.take(3);
                                value[m] = cos;
                                fused[m] = true;
                                evals.push(Eval::SinCos {
                                    a: a_slot,
                                    sin: v,
                                    cos,
                                });
                            }
                            None => evals.push(Eval::Unary {
                                op: u,
                                a: a_slot,
                                v,
                            }),
                        }
                    }
                    let v = value[k];
                    if let Some(a) = node(a) {
                        local.firsts.push((a, v + 1));
                        if u != Unary::Abs {
                            local.seconds.push((a, a, v + 2, false));
                        }
                    }
                }
                Op::Binary(b, ref x, ref y) => {
                    let (xs, ys) = (slot(x, &value, &mut slots), slot(y, &value, &mut slots));
                    let simple = match (b, y) {
                        (Binary::Add, _) => Some([ONE, ONE]),
                        (Binary::Sub, _) => Some([ONE, MINUS_ONE]),
                        (Binary::Mul, _) => Some([ys, xs]),
                        (Binary::Div, Operand::Const(c)) => Some([slots.constant(1.0 / c), ZERO]),
                        _ => None,
                    };
                    if let Some([pa, pb]) = simple {
                        let v = slots.take(1);
                        value[k] = v;
                        evals.push(match b {
                            Binary::Add => Eval::Add { a: xs, b: ys, v },
                            Binary::Sub => Eval::Sub { a: xs, b: ys, v },
                            Binary::Mul => Eval::Mul { a: xs, b: ys, v },
                            _ => Eval::Div { a: xs, b: ys, v },
                        });
                        local.firsts.extend(node(x).map(|a| (a, pa)));
                        local.firsts.extend(node(y).map(|b| (b, pb)));
                        if let (Binary::Mul, Some(a), Some(c)) = (b, node(x), node(y)) {
                            local.seconds.push((a, c, ONE, true));
                        }
                    } else {
                        let v = slots.take(6);
                        value[k] = v;
                        evals.push(Eval::Binary {
                            op: b,
                            a: xs,
                            b: ys,
                            v,
                        });
                        let nonzero = second_partials(b);
                        local.firsts.extend(node(x).map(|a| (a, v + 1)));
                        local.firsts.extend(node(y).map(|b| (b, v + 2)));
                        let pairs = [(x, x, 0, false), (x, y, 1, true), (y, y, 2, false)];
                        for (o1, o2, i, cross) in pairs {
                            if let (true, Some(a), Some(c)) = (nonzero[i], node(o1), node(o2)) {
                                local.seconds.push((a, c, v + 3 + i as u32, cross));
                            }
                        }
                    }
                }
            }
            locals.push(local);
        }

        // Pass 2: the tangents, lane by lane, with their structural zeros left out.
        let mut tangent_sums = Pairs::default();
        let mut tangent_lanes: Vec<Vec<(usize, u32)>> = Vec::with_capacity(len);
        for (k, op) in graph.nodes.iter().enumerate() {
            if let Op::Input(i) = *op {
                tangent_lanes.push(if i < inputs { vec![(i, ONE)] } else { vec![] });
                continue;
            }
            let mut lanes: BTreeMap<usize, Vec<[u32; 2]>> = BTreeMap::new();
            for &(a, pa) in &locals[k].firsts {
                for &(j, t) in &tangent_lanes[a] {
                    lanes.entry(j).or_default().push([pa, t]);
                }
            }
            let lane_slots = lanes
                .into_iter()
                .map(|(j, terms)| (j, tangent_sums.sum(&terms, &mut slots)))
                .collect();
            tangent_lanes.push(lane_slots);
        }

        // Pass 3: the adjoints of the nodes between the inputs and the outputs that carry
        // tangents (the others reach no Hessian entry), each gathered from the weights of
        // the outputs it is and from its users' adjoints, later nodes first.
        let mut reaches = vec![false; len];
        for o in outputs {
            if let Operand::Node(k) = o {
                reaches[*k as usize] = true;
            }
        }
        for k in (0..len).rev() {
            if reaches[k] {
                for &(a, _) in &locals[k].firsts {
                    reaches[a] = true;
                }
            }
        }
        let mut users: Vec<Vec<(usize, u32)>> = vec![Vec::new(); len];
        for (m, local) in locals.iter().enumerate() {
            for &(a, p) in &local.firsts {
                users[a].push((m, p));
            }
        }
        let mut weights: Vec<Vec<u32>> = vec![Vec::new(); len];
        for (i, o) in outputs.iter().enumerate() {
            if let Operand::Node(k) = o {
                weights[*k as usize].push(weight_slot + i as u32);
            }
        }
        let mut adjoint_sums = Pairs::default();
        let mut adjoint: Vec<Option<u32>> = vec![None; len];
        for k in (0..len).rev() {
            let operation = !matches!(graph.nodes[k], Op::Input(_));
            if !(operation && reaches[k] && !tangent_lanes[k].is_empty()) {
                continue;
            }
            let mut terms: Vec<[u32; 2]> = weights[k].iter().map(|&w| [w, ONE]).collect();
            for &(m, p) in &users[k] {
                if let Some(am) = adjoint[m] {
                    terms.push([p, am]);
                }
            }
            adjoint[k] = Some(adjoint_sums.sum(&terms, &mut slots));
        }

        // Passes 4 and 5: every curved node's adjoint times its second partials,
        // contracted with its operands' tangents into the lower triangle.
        let mut curvature_sums = Pairs::default();
        let mut terms: BTreeMap<(usize, usize), Vec<[u32; 3]>> = BTreeMap::new();
        for (k, local) in locals.iter().enumerate() {
            let Some(ak) = adjoint[k] else { continue };
            for &(a, b, second, cross) in &local.seconds {
                let c = curvature_sums.sum(&[[second, ak]], &mut slots);
                for &(p, tp) in &tangent_lanes[a] {
                    for &(q, tq) in &tangent_lanes[b] {
                        // A square term is symmetric already: each unordered pair once. A
                        // cross term gives each pair to both orders, so the diagonal twice.
                        if !cross && p < q {
                            continue;
                        }
                        let repeats = if cross && p == q { 2 } else { 1 };
                        for _ in 0..repeats {
                            terms
                                .entry((p.max(q), p.min(q)))
                                .or_default()
                                .push([c, tp, tq]);
                        }
                    }
                }
            }
        }
        let mut hessian = Sums::default();
        let mut hessian_entries = Vec::new();
        for ((i, j), products) in terms {
            let h = slots.take(1);
            hessian.push(h, &products);
            hessian_entries.push((i as u32, j as u32, h));
        }

        // The results' slots.
        let operand_slot = |o: &Operand, slots: &mut Slots| match *o {
            Operand::Node(k) => value[k as usize],
            Operand::Const(c) => slots.constant(c),
        };
        let values: Vec<u32> = outputs
            .iter()
            .map(|o| operand_slot(o, &mut slots))
            .collect();
        let mut jacobian = Vec::new();
        for (i, o) in outputs.iter().enumerate() {
            if let Operand::Node(k) = o {
                for &(j, t) in &tangent_lanes[*k as usize] {
                    jacobian.push((i as u32, j as u32, t));
                }
            }
        }
        for pass in [&mut tangent_sums, &mut adjoint_sums, &mut curvature_sums] {
            pass.schedule();
        }
        let program = Self {
            inputs,
            parameters,
            outputs: outputs.len(),
            constants: slots.constants,
            input_slot,
            weight_slot,
            evals,
            tangents: tangent_sums,
            adjoints: adjoint_sums,
            curvatures: curvature_sums,
            hessian,
            slots: slots.next as usize,
            values,
            jacobian,
            hessian_entries,
        };
        program.check();
        program
    }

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

    /// Runs the program at `inputs` (`self.inputs` entries) and `parameters`, with output
    /// weights `w` (`self.outputs` entries, or none), and hands the scratch array to `read`
    /// with a view of where the results are.
    fn run<R>(
        &self,
        inputs: &[&[f64]],
        parameters: &[f64],
        w: &[f64],
        weighted: bool,
        read: impl FnOnce(&[f64]) -> R,
    ) -> R {
        SCRATCH.with(|cell| {
            let mut guard = cell.borrow_mut();
            let s = &mut *guard;
            if s.len() < self.slots {
                s.resize(self.slots, 0.0);
            }
            let s = &mut s[..self.slots];
            s[..self.constants.len()].copy_from_slice(&self.constants);
            let mut at = self.input_slot as usize;
            for block in inputs {
                s[at..at + block.len()].copy_from_slice(block);
                at += block.len();
            }
            s[at..at + parameters.len()].copy_from_slice(parameters);
            let ws = self.weight_slot as usize;
            s[ws..ws + w.len()].copy_from_slice(w);
            // SAFETY (for the kernels): every slot an instruction names is below
            // `self.slots` (checked when the program was built), the length of `s`.
            unsafe {
                evaluate(&self.evals, s);
                self.tangents.run(s);
                if weighted {
                    self.adjoints.run(s);
                    self.curvatures.run(s);
                    self.hessian.run(s);
                }
            }
            read(s)
        })
    }
}

thread_local! {
    /// The scratch array, reused by every program run on the thread (it grows to the
    /// largest program once, so that solves allocate nothing after their first call).
    static SCRATCH: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
}

/// Which of `binary`'s second partials `[aa, ab, bb]` can be nonzero (the first partials
/// always can).
fn second_partials(op: Binary) -> [bool; 3] {
    match op {
        Binary::Add | Binary::Sub | Binary::Rem => [false; 3],
        Binary::Mul => [false, true, false],
        Binary::Div => [false, true, true],
        Binary::Atan2 => [true; 3],
    }
}

/// The value pass.
///
/// # Safety
/// Every slot of `evals` (up to `v + 5` for a binary operation) is below `s.len()`.
#[inline]
unsafe fn evaluate(evals: &[Eval], s: &mut [f64]) {
    let p = s.as_mut_ptr();
    let get = |i: u32| *p.add(i as usize);
    let set = |i: u32, x: f64| *p.add(i as usize) = x;
    for e in evals {
        match *e {
            Eval::Add { a, b, v } => set(v, get(a) + get(b)),
            Eval::Sub { a, b, v } => set(v, get(a) - get(b)),
            Eval::Mul { a, b, v } => set(v, get(a) * get(b)),
            Eval::Div { a, b, v } => set(v, get(a) / get(b)),
            Eval::Neg { a, v } => set(v, -get(a)),
            Eval::Unary { op, a, v } => {
                let (f, d1, d2) = ops::unary(op, get(a));
                set(v, f);
                set(v + 1, d1);
                set(v + 2, d2);
            }
            Eval::SinCos { a, sin, cos } => {
                let (sn, cs) = get(a).sin_cos();
                set(sin, sn);
                set(sin + 1, cs);
                set(sin + 2, -sn);
                set(cos, cs);
                set(cos + 1, -sn);
                set(cos + 2, -cs);
            }
            Eval::Binary { op, a, b, v } => {
                let (f, d) = ops::binary(op, get(a), get(b));
                set(v, f);
                for (i, di) in d.into_iter().enumerate() {
                    set(v + 1 + i as u32, di);
                }
            }
        }
    }
}

/// Entries of at most two products of two slots, `s[d] = s[a] * s[b] + s[c] * s[e]`
/// for each `[d, a, b, c, e]`, in order: a tangent entry, an adjoint or a curvature.
///
/// A fixed shape, so that the loop has no inner trip count: the tangents' entries have one
/// or two terms (a variable inner loop mispredicted its exit at most entries, in `perf`);
/// a single term is padded with `0 * 0`, and a longer sum is split into a chain of entries,
/// each adding up to one more term to the last.
#[derive(Debug, Clone, PartialEq, Default)]
struct Pairs {
    entries: Vec<[u32; 5]>,
}

impl Pairs {
    /// The slot of the sum of `terms` (two-factor products): the one factor of a single
    /// term whose other factor is the unit (no entry), else new entries.
    fn sum(&mut self, terms: &[[u32; 2]], slots: &mut Slots) -> u32 {
        let pad = [ZERO, ZERO];
        match *terms {
            [[ONE, t]] | [[t, ONE]] => t,
            [] => ZERO,
            [t] => self.push(t, pad, slots),
            [t, q, ref rest @ ..] => {
                let mut d = self.push(t, q, slots);
                for &r in rest {
                    d = self.push([d, ONE], r, slots);
                }
                d
            }
        }
    }

    fn push(&mut self, [a, b]: [u32; 2], [c, e]: [u32; 2], slots: &mut Slots) -> u32 {
        let d = slots.take(1);
        self.entries.push([d, a, b, c, e]);
        d
    }

    /// Reorders the entries by level (an entry's level is one more than the highest level
    /// of the entries whose results it reads; the others' are 0), keeping the order within
    /// a level: consecutive entries are then independent, and the processor overlaps them
    /// instead of waiting at each for the one before (a store and a reload, a multiply and
    /// an add: about 13 cycles per entry in the recording order, in `perf`).
    fn schedule(&mut self) {
        let mut level: HashMap<u32, u32> = HashMap::new();
        let mut levels = Vec::with_capacity(self.entries.len());
        for &[d, a, b, c, e] in &self.entries {
            let l = 1 + [a, b, c, e]
                .iter()
                .map(|i| level.get(i).copied().unwrap_or(0))
                .max()
                .unwrap_or(0);
            level.insert(d, l);
            levels.push(l);
        }
        let mut order: Vec<usize> = (0..self.entries.len()).collect();
        order.sort_by_key(|&i| levels[i]);
        self.entries = order.into_iter().map(|i| self.entries[i]).collect();
    }

    /// Every slot named is below `slots`.
    fn fits(&self, slots: usize) -> bool {
        self.entries.iter().flatten().all(|&i| (i as usize) < slots)
    }

    /// Computes every entry in order.
    ///
    /// # Safety
    /// Every slot named is below `s.len()` ([`Pairs::fits`]).
    #[inline]
    unsafe fn run(&self, s: &mut [f64]) {
        let p = s.as_mut_ptr();
        let at = |i: u32| *p.add(i as usize);
        for &[d, a, b, c, e] in &self.entries {
            *p.add(d as usize) = at(a) * at(b) + at(c) * at(e);
        }
    }
}

/// The Hessian's entries, long sums of three-factor products: `s[d] = sum of s[c] * s[p]
/// * s[q]` over each entry's terms, kept in a register and stored once.
#[derive(Debug, Clone, PartialEq, Default)]
struct Sums {
    /// `(destination, end of its terms)`, in order.
    ends: Vec<(u32, u32)>,
    terms: Vec<[u32; 3]>,
}

impl Sums {
    /// Appends the entry `d` with `terms`.
    fn push(&mut self, d: u32, terms: &[[u32; 3]]) {
        self.terms.extend_from_slice(terms);
        self.ends.push((d, self.terms.len() as u32));
    }

    /// Every slot named is below `slots`, and the entries' terms tile the term list.
    fn fits(&self, slots: usize) -> bool {
        let n = slots as u32;
        let tiled = self.ends.windows(2).all(|e| e[0].1 <= e[1].1)
            && self.ends.last().map_or(0, |e| e.1 as usize) == self.terms.len();
        tiled
            && self.ends.iter().all(|&(d, _)| d < n)
            && self.terms.iter().flatten().all(|&i| i < n)
    }

    /// Computes every entry in order.
    ///
    /// # Safety
    /// Every slot named is below `s.len()` ([`Sums::fits`]).
    #[inline]
    unsafe fn run(&self, s: &mut [f64]) {
        let p = s.as_mut_ptr();
        let at = |i: u32| *p.add(i as usize);
        let mut k = 0;
        for &(d, end) in &self.ends {
            // Four partial sums: one would wait for each addition before the next (the
            // pendulum's entries have about fifty terms each).
            let terms = self.terms.get_unchecked(k..end as usize);
            let mut acc = [0.0; 4];
            let mut quads = terms.chunks_exact(4);
            for quad in &mut quads {
                for (a, &[c, x, y]) in acc.iter_mut().zip(quad) {
                    *a += at(c) * at(x) * at(y);
                }
            }
            for (a, &[c, x, y]) in acc.iter_mut().zip(quads.remainder()) {
                *a += at(c) * at(x) * at(y);
            }
            *p.add(d as usize) = (acc[0] + acc[1]) + (acc[2] + acc[3]);
            k = end as usize;
        }
    }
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
        let weighted = w.iter().any(|&wi| wi != 0.0);
        let parameters = [dt];
        p.run(&[x, u], &parameters[..p.parameters], w, weighted, |s| {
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
        })
    }
}
