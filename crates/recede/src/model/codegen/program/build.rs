//! Building a [`Program`] from a recorded graph: slots for the constants, inputs, values and
//! partials, then the sparse tangents, the adjoints and the Hessian's terms.

use super::kernels::{Eval, Pairs, Sums};
use super::{Program, MINUS_ONE, ONE, ZERO};
use crate::model::codegen::emit::binary_nonzero;
use crate::model::codegen::record::{Graph, Op, Operand};
use crate::model::discrete::ops::{Binary, Unary};
use std::collections::{BTreeMap, HashMap};

/// What one node contributes to the passes after the values.
#[derive(Default)]
struct Local {
    /// `(operand node, slot of the partial)`, one per node operand.
    firsts: Vec<(usize, u32)>,
    /// `(a, b, slot of the second partial, cross)`, as in the source emitter.
    seconds: Vec<(usize, usize, u32, bool)>,
}

/// Hands out slots and remembers the constants.
pub(super) struct Slots {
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

    pub(super) fn take(&mut self, n: u32) -> u32 {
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
                        let nonzero = binary_nonzero(b);
                        local.firsts.extend(node(x).map(|a| (a, v + 1)));
                        local.firsts.extend(node(y).map(|b| (b, v + 2)));
                        let pairs = [(x, x, 0, false), (x, y, 1, true), (y, y, 2, false)];
                        for (o1, o2, i, cross) in pairs {
                            if let (true, Some(a), Some(c)) = (nonzero[2 + i], node(o1), node(o2)) {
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
}
