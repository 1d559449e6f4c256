//! The sweeps over a recorded step tape ([`super::step_tape`]):
//!
//! - forward: the tangent of every node over all inputs, `N` lanes per node (the outputs'
//!   rows are the Jacobian `[A B]`);
//! - reverse, first order only: the adjoint of every node for the weights `w`;
//! - the weighted Hessian as a sum over the nodes with second partials,
//!   `H = sum_k adj_k (h_aa t_a t_a' + h_ab (t_a t_b' + t_b t_a') + h_bb t_b t_b')`, with
//!   `t_a`, `t_b` the tangents of node `k`'s operands.
//!
//! The Hessian sum replaced a forward-over-reverse sweep (an adjoint's tangent of `N` lanes
//! per node, updated at both operands of every node): sums and differences, about half the
//! nodes of an RK4 step, have no second partials and now cost only their first-order
//! adjoint, and the sum needs no `N` lanes per node to clear before each sweep. Only the
//! lower triangle of `H` is summed, in pairs of lanes.

use super::step_tape::Tape;

/// One recorded operation to first order, `dv = ca da + cb db` (a function of one node
/// has `b = a`, `cb = 0`).
#[derive(Debug, Clone, Copy)]
pub(super) struct Node {
    pub(super) a: u32,
    pub(super) b: u32,
    pub(super) ca: f64,
    pub(super) cb: f64,
}

/// The second derivative `h` of node `k`, a function of node `a` alone.
#[derive(Debug, Clone, Copy)]
pub(super) struct Bend {
    pub(super) k: u32,
    pub(super) a: u32,
    pub(super) h: f64,
}

/// The second partials `[phi_aa, phi_ab, phi_bb]` of node `k`, a function of `a` and `b`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Twist {
    pub(super) k: u32,
    pub(super) a: u32,
    pub(super) b: u32,
    pub(super) h: [f64; 3],
}

/// The sweeps over `t` with `N >= inputs` lanes (the inputs are the first `inputs` nodes,
/// every operand precedes its node, as the caller checked), the outputs `(node, factor)`
/// weighted by `w`. The tangents always; the adjoints and the Hessian's lower triangle
/// (`t.hessian`, `N` by `N`) when `weighted`.
pub(super) fn sweep<const N: usize>(
    t: &mut Tape,
    inputs: usize,
    ids: &[(u32, f64)],
    w: &[f64],
    weighted: bool,
) {
    let len = t.nodes.len();
    if t.tangents.len() < len * N {
        t.tangents.resize(len * N, 0.0);
    }
    let tangents = rows_mut::<N>(&mut t.tangents[..len * N]);
    for (k, row) in tangents[..inputs].iter_mut().enumerate() {
        *row = [0.0; N];
        row[k] = 1.0;
    }
    forward::<N>(&t.nodes, inputs, tangents);
    if !weighted {
        return;
    }
    if t.adjoints.len() < len {
        t.adjoints.resize(len, 0.0);
    }
    let adjoints = &mut t.adjoints[..len];
    adjoints.fill(0.0);
    for (&(id, c), &wi) in ids.iter().zip(w) {
        if id != NONE {
            adjoints[id as usize] += c * wi;
        }
    }
    reverse(&t.nodes, inputs, adjoints);
    if t.hessian.len() < N * N {
        t.hessian.resize(N * N, 0.0);
    }
    let h = rows_mut::<N>(&mut t.hessian[..N * N]);
    h.fill([0.0; N]);
    let tangents = rows::<N>(&t.tangents[..len * N]);
    curvature::<N>(inputs, &t.bends, &t.twists, tangents, adjoints, h);
}

/// No node (a constant output).
const NONE: u32 = u32::MAX;

/// `v` as rows of `N` (`N >= 1`, `v.len()` a multiple of `N`).
#[inline]
fn rows<const N: usize>(v: &[f64]) -> &[[f64; N]] {
    // SAFETY: `[f64; N]` has the size of `N` `f64`s and their alignment, and the length
    // keeps the view inside `v` (what `slice::as_chunks` does from Rust 1.88).
    unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<[f64; N]>(), v.len() / N) }
}

/// The mutable [`rows`].
#[inline]
fn rows_mut<const N: usize>(v: &mut [f64]) -> &mut [[f64; N]] {
    // SAFETY: as in `rows`; the borrow of `v` is moved into the view.
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr().cast::<[f64; N]>(), v.len() / N) }
}

/// The tangent sweep from node `start` on (the rows before it seeded). Every node's
/// operands precede it (checked by the caller), `t` has a row per node.
fn forward<const N: usize>(nodes: &[Node], start: usize, t: &mut [[f64; N]]) {
    assert!(t.len() >= nodes.len());
    for (k, node) in nodes.iter().enumerate().skip(start) {
        let (a, b) = (node.a as usize, node.b as usize);
        // SAFETY: `a, b < k < nodes.len() <= t.len()` (the caller's ordering check and the
        // assertion above), and `out` is row `k`, distinct from rows `a` and `b`.
        unsafe {
            let base = t.as_mut_ptr();
            let (ta, tb) = (&*base.add(a), &*base.add(b));
            let out = &mut *base.add(k);
            for j in 0..N {
                out[j] = node.ca * ta[j] + node.cb * tb[j];
            }
        }
    }
}

/// The first-order adjoint sweep down to node `start` (`adj` seeded at the outputs).
/// Every node's operands precede it (checked by the caller).
fn reverse(nodes: &[Node], start: usize, adj: &mut [f64]) {
    let len = nodes.len();
    assert!(adj.len() >= len);
    for k in (start..len).rev() {
        let node = &nodes[k];
        // SAFETY: `a, b < k < len <= adj.len()` (the caller's ordering check and the
        // assertion above).
        unsafe {
            let ak = *adj.get_unchecked(k);
            *adj.get_unchecked_mut(node.a as usize) += node.ca * ak;
            *adj.get_unchecked_mut(node.b as usize) += node.cb * ak;
        }
    }
}

/// The end of row `i`'s lanes in the lower triangle, rounded up to a pair.
#[inline(always)]
const fn end(i: usize, n: usize) -> usize {
    let e = (i | 1) + 1;
    if e < n {
        e
    } else {
        n
    }
}

/// Adds every curved node's term to `h` (rows `i < inputs`, lanes `j <= i` and the rest
/// of their pair): `adj_k` times the node's second partials, contracted with its operands'
/// tangents on either side.
fn curvature<const N: usize>(
    inputs: usize,
    bends: &[Bend],
    twists: &[Twist],
    t: &[[f64; N]],
    adj: &[f64],
    h: &mut [[f64; N]],
) {
    let Ok(h) = <&mut [[f64; N]; N]>::try_from(h) else {
        return;
    };
    // The rows past the inputs (the padding lane) are zero: skipped, with a branch that
    // goes the same way at every node.
    for c in bends {
        let s = adj[c.k as usize] * c.h;
        let ta = t[c.a as usize];
        for i in 0..N {
            if i < inputs {
                let p = s * ta[i];
                for j in 0..end(i, N) {
                    h[i][j] += p * ta[j];
                }
            }
        }
    }
    for c in twists {
        let s = adj[c.k as usize];
        let (haa, hab, hbb) = (s * c.h[0], s * c.h[1], s * c.h[2]);
        let (ta, tb) = (t[c.a as usize], t[c.b as usize]);
        // The row factors as whole vectors, not one row at a time.
        let mut p = [0.0; N];
        let mut q = [0.0; N];
        for i in 0..N {
            p[i] = haa * ta[i] + hab * tb[i];
            q[i] = hab * ta[i] + hbb * tb[i];
        }
        for i in 0..N {
            if i < inputs {
                for j in 0..end(i, N) {
                    h[i][j] += p[i] * ta[j] + q[i] * tb[j];
                }
            }
        }
    }
}
