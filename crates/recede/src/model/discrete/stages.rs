//! The exact derivatives of one discrete step for a model without hand-written
//! derivatives, as acados' explicit Runge-Kutta integrator forms them: the right-hand side
//! recorded on the compact tape of [`super::step_tape`] once per stage point (one for
//! Euler, four for RK4), each recording swept on its own, and the stages chained in small
//! `f64` products:
//!
//! - forward: the tangents of each recording over the inputs that its operations read
//!   (the *live* inputs: a cart pendulum's right-hand side reads three of its five, a
//!   unicycle's two), whose outputs give `J_i = df/d(X_i, u)`; the stage sensitivities
//!   `S_{i+1} = [I 0] + a_i dt J_i S_i` and the Jacobian `sum_i b_i dt J_i S_i`;
//! - backward: the adjoint `mu_i` of each stage derivative `k_i = f(X_i, u)`, from the
//!   reverse sweep of the next recording, and the forward-over-reverse sweep of each
//!   recording for the weights `mu_i`, which gives the Hessian of `mu_i' f` over its live
//!   inputs; the step's Hessian is `sum_i S_i' (mu_i' f'') S_i`, exact because every other
//!   operation of the rule is linear.
//!
//! Compared with the whole step on one tape, the stages' linear combinations cost no node,
//! and the lanes swept per node are the live inputs of one evaluation rather than all of
//! `x` and `u`. Recording happens at every evaluation, so a model that branches on its
//! values is differentiated on the branch each stage point takes.

use super::scalar_impl::with_width;
use super::step_tape::{self, Node, Rec, Tape, MAX_INPUTS, NONE};
use super::{Integrator, StepDerivatives};
use nalgebra::{SMatrix, SVector};

/// RK4's stage points `X_{i+1} = x + A[i] dt k_i` and output weights `B`.
const A: [f64; 3] = [0.5, 0.5, 1.0];
const B: [f64; 4] = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];

/// No lane: an input that no operation of its recording reads.
const DEAD: u8 = u8::MAX;

/// Derivatives with respect to the step's inputs `(x, u)`, one row per state: of a stage
/// point (its sensitivity) or of a stage derivative `k_i`.
#[derive(Clone, Copy)]
struct Rows<const NX: usize, const NU: usize> {
    x: [[f64; NX]; NX],
    u: [[f64; NU]; NX],
}

impl<const NX: usize, const NU: usize> Rows<NX, NU> {
    const ZERO: Self = Self {
        x: [[0.0; NX]; NX],
        u: [[0.0; NU]; NX],
    };

    fn identity() -> Self {
        let mut s = Self::ZERO;
        for (i, row) in s.x.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        s
    }

    /// The derivative of the recording's input `j` (a state of the stage point, or a
    /// control) with respect to `(x, u)`.
    #[inline(always)]
    fn input(&self, j: usize) -> ([f64; NX], [f64; NU]) {
        if j < NX {
            (self.x[j], self.u[j])
        } else {
            let mut e = [0.0; NU];
            e[j - NX] = 1.0;
            ([0.0; NX], e)
        }
    }
}

/// `acc += c v`, entrywise.
#[inline(always)]
fn axpy<const M: usize>(acc: &mut [f64; M], c: f64, v: &[f64; M]) {
    for (a, b) in acc.iter_mut().zip(v) {
        *a += c * b;
    }
}

/// One recording of the right-hand side at a stage point.
#[derive(Clone, Copy)]
struct Stage<const NX: usize> {
    /// Its first node (its `NX + NU` inputs come first) and the end of its nodes.
    start: usize,
    end: usize,
    /// Its outputs: node (`NONE` for a constant) and factor.
    out: [(u32, f64); NX],
    /// The live inputs in lane order, and how many.
    live: [u8; MAX_INPUTS],
    lanes: usize,
    /// Where its tangent rows (`lanes` each, one per node) start in the tape's tangents.
    offset: usize,
}

/// Checks the recording from `start` (every operand inside it and before its node, every
/// output inside it: false only if a recorded number outlived its recording), finds its
/// live inputs and runs its tangent sweep into the tangents from `offset`.
fn analyse<const NX: usize, const NU: usize>(
    t: &mut Tape,
    start: usize,
    out: &[Rec; NX],
    offset: usize,
) -> Option<Stage<NX>> {
    let n = NX + NU;
    let end = t.nodes.len();
    let base = start as u32;
    let mut lane_of = [DEAD; MAX_INPUTS];
    let mut live = [0u8; MAX_INPUTS];
    let mut lanes = 0;
    for (k, node) in t.nodes[start..end].iter().enumerate().skip(n) {
        let (a, b) = (
            node.a.wrapping_sub(base) as usize,
            node.b.wrapping_sub(base) as usize,
        );
        if a >= k || b >= k {
            return None;
        }
        for j in [a, b] {
            if j < n && lane_of[j] == DEAD {
                lane_of[j] = lanes as u8;
                live[lanes] = j as u8;
                lanes += 1;
            }
        }
    }
    let mut ids = [(NONE, 0.0); NX];
    for (id, o) in ids.iter_mut().zip(out) {
        if o.id != NONE && !(start..end).contains(&(o.id as usize)) {
            return None;
        }
        *id = (o.id, o.c);
    }
    let len = end - start;
    if lanes > 0 {
        let need = offset + len * lanes;
        if t.tangents.len() < need {
            t.tangents.resize(need, 0.0);
        }
        let (nodes, tangents) = (&t.nodes[start..end], &mut t.tangents[offset..need]);
        with_width!(lanes, N => forward::<N>(nodes, base, n, &lane_of, rows_mut::<N>(tangents)));
    }
    Some(Stage {
        start,
        end,
        out: ids,
        live,
        lanes,
        offset,
    })
}

/// `J_i S_i`: the stage derivative's rows from the recording's tangents and the stage
/// point's sensitivity `s`.
fn stage_jacobian<const NX: usize, const NU: usize>(
    t: &Tape,
    st: &Stage<NX>,
    s: &Rows<NX, NU>,
) -> Rows<NX, NU> {
    let n = NX + NU;
    let mut dk = Rows::ZERO;
    for (o, &(id, c)) in st.out.iter().enumerate() {
        if id == NONE {
            continue;
        }
        let local = id as usize - st.start;
        if local < n {
            let (rx, ru) = s.input(local);
            axpy(&mut dk.x[o], c, &rx);
            axpy(&mut dk.u[o], c, &ru);
            continue;
        }
        let row = &t.tangents[st.offset + local * st.lanes..][..st.lanes];
        for (&g, &j) in row.iter().zip(&st.live) {
            let (rx, ru) = s.input(j as usize);
            axpy(&mut dk.x[o], c * g, &rx);
            axpy(&mut dk.u[o], c * g, &ru);
        }
    }
    dk
}

/// The step's Hessian, by blocks, being summed.
struct Hessian<const NX: usize, const NU: usize> {
    xx: [[f64; NX]; NX],
    ux: [[f64; NX]; NU],
    uu: [[f64; NU]; NU],
}

/// The reverse sweeps of one recording for the weights `mu` of its outputs: adds
/// `S' (mu' f'') S` to `h` (`s` the stage point's sensitivity) and returns `J_x' mu`, the
/// adjoint of the stage point's states.
fn stage_hessian<const NX: usize, const NU: usize>(
    t: &mut Tape,
    st: &Stage<NX>,
    mu: &[f64; NX],
    s: &Rows<NX, NU>,
    h: &mut Hessian<NX, NU>,
) -> [f64; NX] {
    let n = NX + NU;
    let len = st.end - st.start;
    let lanes = st.lanes;
    if t.adjoints.len() < len {
        t.adjoints.resize(len, 0.0);
    }
    let adj = &mut t.adjoints[..len];
    adj.fill(0.0);
    for (&(id, c), &m) in st.out.iter().zip(mu) {
        if id != NONE {
            adj[id as usize - st.start] += c * m;
        }
    }
    if lanes > 0 {
        if t.dadj.len() < len * lanes {
            t.dadj.resize(len * lanes, 0.0);
        }
        let d = &mut t.dadj[..len * lanes];
        d.fill(0.0);
        let nodes = &t.nodes[st.start..st.end];
        let tangents = &t.tangents[st.offset..st.offset + len * lanes];
        with_width!(lanes, N => reverse::<N>(
            nodes,
            st.start as u32,
            n,
            rows::<N>(tangents),
            adj,
            rows_mut::<N>(d),
        ));
        // With `G` the live inputs' rows of `S`, `G' Hc G` for the live inputs' Hessian
        // `Hc` (the input nodes' rows of `d`), one row of `Hc G` at a time.
        let d = &t.dadj[..len * lanes];
        for l in 0..lanes {
            let hrow = &d[st.live[l] as usize * lanes..][..lanes];
            let (mut mx, mut mu) = ([0.0; NX], [0.0; NU]);
            for (&hv, &j) in hrow.iter().zip(&st.live) {
                let (rx, ru) = s.input(j as usize);
                axpy(&mut mx, hv, &rx);
                axpy(&mut mu, hv, &ru);
            }
            let (gx, gu) = s.input(st.live[l] as usize);
            for (row, &g) in h.xx.iter_mut().zip(&gx) {
                axpy(row, g, &mx);
            }
            for ((rx, ru), &g) in h.ux.iter_mut().zip(h.uu.iter_mut()).zip(&gu) {
                axpy(rx, g, &mx);
                axpy(ru, g, &mu);
            }
        }
    }
    let mut lam = [0.0; NX];
    lam.copy_from_slice(&t.adjoints[..NX]);
    lam
}

/// The derivatives of one step of `integrator` with sample time `dt` for the right-hand
/// side `rhs` (evaluated with the recording number) at `(x, u)`: value, Jacobians and the
/// `w`-weighted Hessian. `None` above [`MAX_INPUTS`] inputs, when the thread's tape is in
/// use (a model differentiating another inside its right-hand side) and when a recorded
/// number outlived its recording; the caller then falls back to dual numbers.
pub(super) fn derivatives<const NX: usize, const NU: usize>(
    rhs: impl Fn(&[Rec; NX], &[Rec; NU]) -> [Rec; NX],
    integrator: Integrator,
    dt: f64,
    x: &[f64; NX],
    u: &[f64; NU],
    w: &[f64; NX],
) -> Option<StepDerivatives<NX, NU>> {
    if NX + NU > MAX_INPUTS || NX + NU == 0 {
        return None;
    }
    let session = step_tape::begin()?;
    let (count, weights) = match integrator {
        Integrator::Euler => (1, [dt, 0.0, 0.0, 0.0]),
        Integrator::Rk4 => (4, B.map(|b| b * dt)),
    };
    let empty = Stage {
        start: 0,
        end: 0,
        out: [(NONE, 0.0); NX],
        live: [0; MAX_INPUTS],
        lanes: 0,
        offset: 0,
    };
    let mut stages = [empty; 4];
    let mut sens = [Rows::<NX, NU>::identity(); 4];
    let mut ks = [[0.0; NX]; 4];
    let mut jac = Rows::<NX, NU>::ZERO;
    let mut point = *x;
    let mut offset = 0;
    for i in 0..count {
        let (start, out) = step_tape::record_point(&session, |a, b| rhs(a, b), &point, u);
        let st = step_tape::with_tape(|t| analyse::<NX, NU>(t, start, &out, offset))?;
        offset += (st.end - st.start) * st.lanes;
        ks[i] = out.map(|o| o.v);
        let dk = step_tape::with_tape(|t| stage_jacobian(t, &st, &sens[i]));
        for r in 0..NX {
            axpy(&mut jac.x[r], weights[i], &dk.x[r]);
            axpy(&mut jac.u[r], weights[i], &dk.u[r]);
        }
        if i + 1 < count {
            // As `Discretized::step` forms the stage point, for the same bits.
            let c = A[i] * dt;
            let next = &mut sens[i + 1];
            for r in 0..NX {
                point[r] = x[r] + ks[i][r] * c;
                axpy(&mut next.x[r], c, &dk.x[r]);
                axpy(&mut next.u[r], c, &dk.u[r]);
            }
        }
        stages[i] = st;
    }
    // The value by `Discretized::step`'s operations, for the same bits.
    let mut f = *x;
    match integrator {
        Integrator::Euler => {
            for r in 0..NX {
                f[r] += ks[0][r] * dt;
            }
        }
        Integrator::Rk4 => {
            let sixth = dt / 6.0;
            for r in 0..NX {
                let acc = ks[0][r] + ks[1][r] * 2.0 + ks[2][r] * 2.0 + ks[3][r];
                f[r] += acc * sixth;
            }
        }
    }
    let mut h = Hessian {
        xx: [[0.0; NX]; NX],
        ux: [[0.0; NX]; NU],
        uu: [[0.0; NU]; NU],
    };
    if w.iter().any(|&wi| wi != 0.0) {
        let mut mu = w.map(|wi| wi * weights[count - 1]);
        for i in (0..count).rev() {
            let lam = step_tape::with_tape(|t| stage_hessian(t, &stages[i], &mu, &sens[i], &mut h));
            if i > 0 {
                let c = A[i - 1] * dt;
                for r in 0..NX {
                    mu[r] = w[r] * weights[i - 1] + lam[r] * c;
                }
            }
        }
    }
    drop(session);
    Some(StepDerivatives {
        f: SVector::from(f),
        a: SMatrix::from_fn(|r, c| jac.x[r][c] + if r == c { 1.0 } else { 0.0 }),
        b: SMatrix::from_fn(|r, c| jac.u[r][c]),
        hxx: SMatrix::from_fn(|r, c| h.xx[r][c]),
        hux: SMatrix::from_fn(|r, c| h.ux[r][c]),
        huu: SMatrix::from_fn(|r, c| h.uu[r][c]),
    })
}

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

/// The tangent sweep of one recording (`nodes`, its first node's id `base`, its first `n`
/// nodes the inputs, seeded with the unit vector of their lane or zero). Every operand
/// precedes its node inside the recording (checked by [`analyse`]), `t` has a row per node.
fn forward<const N: usize>(
    nodes: &[Node],
    base: u32,
    n: usize,
    lane_of: &[u8; MAX_INPUTS],
    t: &mut [[f64; N]],
) {
    assert!(t.len() >= nodes.len() && n <= nodes.len());
    for (row, &lane) in t[..n].iter_mut().zip(lane_of) {
        *row = [0.0; N];
        if lane != DEAD {
            row[lane as usize] = 1.0;
        }
    }
    for k in n..nodes.len() {
        // SAFETY: `k < nodes.len() <= t.len()`, and `a, b < k` (checked by `analyse`), so
        // `out`, row `k`, is distinct from rows `a` and `b`.
        unsafe {
            let node = nodes.get_unchecked(k);
            let (a, b) = ((node.a - base) as usize, (node.b - base) as usize);
            let p = t.as_mut_ptr();
            let (ta, tb) = (&*p.add(a), &*p.add(b));
            let out = &mut *p.add(k);
            for j in 0..N {
                out[j] = node.ca * ta[j] + node.cb * tb[j];
            }
        }
    }
}

/// The adjoint sweep of one recording down to its inputs, differentiated along the
/// tangents (forward over reverse): each node carries its adjoint and the adjoint's
/// gradient; the input nodes end with the adjoints `J' mu` and the Hessian's rows. As
/// [`forward`], with `t`, `adj` and `d` an entry per node.
fn reverse<const N: usize>(
    nodes: &[Node],
    base: u32,
    n: usize,
    t: &[[f64; N]],
    adj: &mut [f64],
    d: &mut [[f64; N]],
) {
    let len = nodes.len();
    assert!(t.len() >= len && adj.len() >= len && d.len() >= len);
    for k in (n..len).rev() {
        // SAFETY: `a, b < k < len`, within every slice (checked by `analyse`, and the
        // assertion above); row `k` of `d` is read before rows `a` and `b` (which may be
        // one and the same) are updated, one after the other.
        unsafe {
            let node = nodes.get_unchecked(k);
            let (a, b) = ((node.a - base) as usize, (node.b - base) as usize);
            let ak = *adj.get_unchecked(k);
            *adj.get_unchecked_mut(a) += node.ca * ak;
            *adj.get_unchecked_mut(b) += node.cb * ak;
            let (eaa, eab, ebb) = (ak * node.h[0], ak * node.h[1], ak * node.h[2]);
            let dk = *d.get_unchecked(k);
            let (ta, tb) = (t.get_unchecked(a), t.get_unchecked(b));
            let da = d.get_unchecked_mut(a);
            for j in 0..N {
                da[j] += node.ca * dk[j] + eaa * ta[j] + eab * tb[j];
            }
            let db = d.get_unchecked_mut(b);
            for j in 0..N {
                db[j] += node.cb * dk[j] + eab * ta[j] + ebb * tb[j];
            }
        }
    }
}
