//! The program's passes: the value pass, which dispatches on each operation, and the two
//! arithmetic kernels over slots ([`Pairs`], [`Sums`]).

use super::build::Slots;
use super::{ONE, ZERO};
use crate::model::discrete::ops::{self, Binary, Unary};
use std::collections::HashMap;

/// One instruction of the value pass. Every operand and destination is a slot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Eval {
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

impl Eval {
    /// The values and partials the instruction writes, each counted as one floating-point
    /// operation (an elementary function too).
    pub(super) fn flops(&self) -> usize {
        match self {
            Eval::Add { .. } | Eval::Sub { .. } | Eval::Mul { .. } | Eval::Div { .. } => 1,
            Eval::Neg { .. } => 1,
            Eval::Unary { .. } => 3,
            Eval::SinCos { .. } | Eval::Binary { .. } => 6,
        }
    }
}

/// The value pass.
///
/// # Safety
/// Every slot of `evals` (up to `v + 5` for a binary operation) is below `s.len()`.
#[inline]
pub(super) unsafe fn evaluate(evals: &[Eval], s: &mut [f64]) {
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
pub(super) struct Pairs {
    entries: Vec<[u32; 5]>,
}

impl Pairs {
    /// The slot of the sum of `terms` (two-factor products): the one factor of a single
    /// term whose other factor is the unit (no entry), else new entries.
    pub(super) fn sum(&mut self, terms: &[[u32; 2]], slots: &mut Slots) -> u32 {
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
    pub(super) fn schedule(&mut self) {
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
    pub(super) fn fits(&self, slots: usize) -> bool {
        self.entries.iter().flatten().all(|&i| (i as usize) < slots)
    }

    /// The floating-point operations of one run: two products and a sum per entry.
    pub(super) fn flops(&self) -> usize {
        3 * self.entries.len()
    }

    /// Computes every entry in order.
    ///
    /// # Safety
    /// Every slot named is below `s.len()` ([`Pairs::fits`]).
    #[inline]
    pub(super) unsafe fn run(&self, s: &mut [f64]) {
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
pub(super) struct Sums {
    /// `(destination, end of its terms)`, in order.
    ends: Vec<(u32, u32)>,
    terms: Vec<[u32; 3]>,
}

impl Sums {
    /// Appends the entry `d` with `terms`.
    pub(super) fn push(&mut self, d: u32, terms: &[[u32; 3]]) {
        self.terms.extend_from_slice(terms);
        self.ends.push((d, self.terms.len() as u32));
    }

    /// Every slot named is below `slots`, and the entries' terms tile the term list.
    pub(super) fn fits(&self, slots: usize) -> bool {
        let n = slots as u32;
        let tiled = self.ends.windows(2).all(|e| e[0].1 <= e[1].1)
            && self.ends.last().map_or(0, |e| e.1 as usize) == self.terms.len();
        tiled
            && self.ends.iter().all(|&(d, _)| d < n)
            && self.terms.iter().flatten().all(|&i| i < n)
    }

    /// The floating-point operations of one run: two products and a sum per term, and
    /// the three sums that join an entry's four partial sums.
    pub(super) fn flops(&self) -> usize {
        3 * self.terms.len() + 3 * self.ends.len()
    }

    /// Computes every entry in order.
    ///
    /// # Safety
    /// Every slot named is below `s.len()` ([`Sums::fits`]).
    #[inline]
    pub(super) unsafe fn run(&self, s: &mut [f64]) {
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
