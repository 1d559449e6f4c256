#!/usr/bin/env python3
"""Independent CasADi + IPOPT reference solutions for recede.

This script builds the optimal-control problems that recede solves (the
unicycle MPC "tracking OCP" and the range-bearing MHE "estimation OCP", see
the project specification and ``reference/README.md``) with CasADi, solves them
with IPOPT to a tight tolerance, and writes the problem data together with the
solution as JSON files that the Rust tests read.  ``cargo test`` never runs
Python: the JSON files are committed.

Modes (see ``--help``):

* default (``--cases``): one JSON file per single-OCP case in
  ``crates/recede/tests/data/reference/<name>.json``.
* ``--closed-loop``: the seed closed loop (MPC + MHE + noisy robot), written as
  ``closed_loop_seed.json`` plus the noise table ``closed_loop_seed_noise.csv``.
* ``--bench``: times the seed closed loop with IPOPT (tol 1e-8) and fatrop, and
  single cold MPC solves against the horizon length; prints JSON to stdout.

Formulations (must match the Rust side exactly):

MPC, decision variables X_0..X_N, U_0..U_{N-1} (multiple shooting)::

    min  sum_{k<N} [ sum_i q_i e_ki^2 + sum_j r_j (U_kj - ur_kj)^2 ] + sum_i qf_i e_Ni^2
    e_k = X_k - xr_k,  e_k[2] = wrap(X_k[2] - xr_k[2]),  wrap(a) = atan2(sin a, cos a)
    s.t. X_0 = x0, X_{k+1} = F(X_k, U_k), state bounds on X_1..X_N, control bounds
         on every U_k, clearance^2 - |X_k[0:2] - o|^2 <= 0 for k = 0..N, every obstacle.

MHE, decision variables X_0..X_M (X_0 free), U_0..U_{M-1}::

    min  [sum_i p_i wrap_i(X_0[i] - xbar[i])^2]                      (arrival, optional)
         + sum_{k<=M} sum_l V_l mask_kl ey_kl^2 + sum_{k<M} sum_j W_j (um_kj - U_kj)^2
    ey_k = y_k - h(X_k), h(x) = [sqrt(px^2+py^2), atan2(py, px)], ey_k[1] wrapped
    s.t. X_{k+1} = F(X_k, U_k), state bounds on every X_k, control bounds on every U_k.

F is explicit Euler ``x + T f(x, u)`` or one classical RK4 step per sample.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

REPO_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUT = REPO_ROOT / "crates" / "recede" / "tests" / "data" / "reference"

INF = math.inf
D2R = math.pi / 180.0

# --- IPOPT settings of the reference (mu_strategy left at IPOPT's default) ---
REF_TOL = 1e-12
BENCH_TOL = 1e-8


def ipopt_options(tol: float) -> dict:
    """nlpsol options for IPOPT at tolerance ``tol`` (acceptable_tol = tol)."""
    return {
        "ipopt": {
            "tol": tol,
            "acceptable_tol": tol,
            "max_iter": 3000,
            "print_level": 0,
            "sb": "yes",  # no banner (keeps stdout clean for --bench)
            # IPOPT relaxes every bound by 1e-8 by default; the reference must satisfy the
            # stated bounds exactly (relaxation moves the objective by ~1e-5 on the seed MPC).
            "bound_relax_factor": 0.0,
        },
        "print_time": False,
    }


# ----------------------------------------------------------------------------
# Model
# ----------------------------------------------------------------------------

def unicycle_rhs(x, u):
    """Continuous unicycle dynamics f(x, u) = [v cos th, v sin th, omega] (CasADi)."""
    return ca.vertcat(u[0] * ca.cos(x[2]), u[0] * ca.sin(x[2]), u[1])


def discrete_map(x, u, dt: float, integrator: str):
    """One sample of the discrete map F (CasADi expressions)."""
    if integrator == "euler":
        return x + dt * unicycle_rhs(x, u)
    if integrator == "rk4":
        k1 = unicycle_rhs(x, u)
        k2 = unicycle_rhs(x + dt / 2 * k1, u)
        k3 = unicycle_rhs(x + dt / 2 * k2, u)
        k4 = unicycle_rhs(x + dt * k3, u)
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    raise ValueError(f"unknown integrator {integrator!r}")


def np_rhs(x, u):
    return np.array([u[0] * math.cos(x[2]), u[0] * math.sin(x[2]), u[1]])


def np_step(x, u, dt: float, integrator: str) -> np.ndarray:
    """The same discrete map F in plain floating point (ground-truth simulation)."""
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    if integrator == "euler":
        return x + dt * np_rhs(x, u)
    k1 = np_rhs(x, u)
    k2 = np_rhs(x + dt / 2 * k1, u)
    k3 = np_rhs(x + dt / 2 * k2, u)
    k4 = np_rhs(x + dt * k3, u)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def np_measure(x) -> np.ndarray:
    """Range and bearing from the origin, h(x) = [sqrt(px^2+py^2), atan2(py, px)]."""
    return np.array([math.hypot(x[0], x[1]), math.atan2(x[1], x[0])])


def wrap(e):
    """Angle wrap atan2(sin e, cos e) (CasADi)."""
    return ca.atan2(ca.sin(e), ca.cos(e))


# ----------------------------------------------------------------------------
# Problem builders
# ----------------------------------------------------------------------------

def _interleave(X, U, N):
    """Decision vector [X_0, U_0, X_1, U_1, ..., U_{N-1}, X_N] (stage-wise, for fatrop)."""
    parts = []
    for k in range(N):
        parts += [X[:, k], U[:, k]]
    parts.append(X[:, N])
    return ca.vertcat(*parts)


def _split(w: np.ndarray, N: int):
    """Inverse of :func:`_interleave` for numeric vectors."""
    w = np.asarray(w, dtype=float).ravel()
    X = np.zeros((N + 1, 3))
    U = np.zeros((N, 2))
    for k in range(N):
        X[k] = w[5 * k: 5 * k + 3]
        U[k] = w[5 * k + 3: 5 * k + 5]
    X[N] = w[5 * N: 5 * N + 3]
    return X, U


def _pack(X, U) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    U = np.asarray(U, dtype=float)
    N = U.shape[0]
    out = []
    for k in range(N):
        out += list(X[k]) + list(U[k])
    out += list(X[N])
    return np.array(out)


@dataclass
class SolveResult:
    X: np.ndarray
    U: np.ndarray
    f: float
    status: str
    success: bool
    iterations: int
    lam_g: np.ndarray
    lam_x: np.ndarray
    g: np.ndarray
    inf_pr: float = math.nan  # final primal infeasibility reported by IPOPT
    inf_du: float = math.nan  # final dual infeasibility reported by IPOPT

    def converged(self, tol: float) -> bool:
        """Solve_Succeeded, or IPOPT stopped at the round-off floor just above ``tol``.

        With the MHE weights of 1000 the dual infeasibility cannot always be pushed
        below 1e-12 in double precision: IPOPT then ends with
        Search_Direction_Becomes_Too_Small (step ~1e-15) at a dual infeasibility of
        ~1.1e-12. Such a point is accepted when both final infeasibilities are
        <= 10 tol; every single-OCP case file still requires Solve_Succeeded.
        """
        if self.success:
            return True
        return (self.status == "Search_Direction_Becomes_Too_Small"
                and self.inf_pr <= 10 * tol and self.inf_du <= 10 * tol)


class _OcpSolver:
    """Shared machinery: an nlpsol over the stage-wise decision vector."""

    def __init__(self, N, f, w, g, p, equality, lbx, ubx, lbg, ubg, solver, tol):
        self.N = N
        self.lbx, self.ubx = np.array(lbx), np.array(ubx)
        self.lbg, self.ubg = np.array(lbg), np.array(ubg)
        nlp = {"x": w, "f": f, "g": g, "p": p}
        if solver == "ipopt":
            opts = ipopt_options(tol)
        elif solver == "fatrop":
            opts = {
                "structure_detection": "auto",
                "expand": True,
                "equality": equality,
                "print_time": False,
                "fatrop": {"print_level": 0, "tol": tol, "max_iter": 3000},
            }
        else:
            raise ValueError(solver)
        self.solver_name = solver
        self.solver = ca.nlpsol("ocp", solver, nlp, opts)

    def solve(self, p_val, X_guess, U_guess) -> tuple[SolveResult, float]:
        """Solve; returns the result and the wall time of the solver call alone."""
        w0 = _pack(X_guess, U_guess)
        t0 = time.perf_counter()
        sol = self.solver(x0=w0, p=p_val, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        elapsed = time.perf_counter() - t0
        st = self.solver.stats()
        its = st.get("iterations", {})
        X, U = _split(sol["x"].full(), self.N)
        res = SolveResult(
            X=X,
            U=U,
            f=float(sol["f"]),
            # IPOPT reports a name; fatrop an integer flag, use CasADi's unified status there
            status=(str(st.get("return_status", "?")) if self.solver_name == "ipopt"
                    else str(st.get("unified_return_status", st.get("return_status", "?")))),
            success=bool(st.get("success", False)),
            iterations=int(st.get("iter_count", -1)),
            lam_g=np.asarray(sol["lam_g"].full()).ravel(),
            lam_x=np.asarray(sol["lam_x"].full()).ravel(),
            g=np.asarray(sol["g"].full()).ravel(),
            inf_pr=float(its["inf_pr"][-1]) if its.get("inf_pr") else math.nan,
            inf_du=float(its["inf_du"][-1]) if its.get("inf_du") else math.nan,
        )
        return res, elapsed


@dataclass
class MpcSpec:
    """Data of one MPC (tracking OCP)."""
    dt: float
    N: int
    integrator: str
    q: list
    r: list
    qf: list
    state_lower: list
    state_upper: list
    control_lower: list
    control_upper: list
    obstacles: list = field(default_factory=list)  # dicts x, y, clearance


class MpcSolver(_OcpSolver):
    """Parametric MPC: parameters p = [x0 (3), xr_0..xr_N (3 each), ur_0..ur_{N-1} (2 each)]."""

    def __init__(self, spec: MpcSpec, solver="ipopt", tol=REF_TOL):
        self.spec = spec
        N = spec.N
        X = ca.SX.sym("X", 3, N + 1)
        U = ca.SX.sym("U", 2, N)
        x0 = ca.SX.sym("x0", 3)
        XR = ca.SX.sym("xr", 3, N + 1)
        UR = ca.SX.sym("ur", 2, N)
        p = ca.vertcat(x0, ca.vec(XR), ca.vec(UR))

        def err(k):
            d = X[:, k] - XR[:, k]
            return ca.vertcat(d[0], d[1], wrap(X[2, k] - XR[2, k]))

        f = 0
        for k in range(N):
            e = err(k)
            du = U[:, k] - UR[:, k]
            f += sum(spec.q[i] * e[i] ** 2 for i in range(3))
            f += sum(spec.r[j] * du[j] ** 2 for j in range(2))
        eN = err(N)
        f += sum(spec.qf[i] * eN[i] ** 2 for i in range(3))

        # Constraints in stage order: initial, then per stage k: path(k), gap(k); path(N).
        g, lbg, ubg, eq = [], [], [], []

        def add(expr, lo, hi, is_eq):
            g.append(expr)
            lbg.extend(lo)
            ubg.extend(hi)
            eq.extend([is_eq] * len(lo))

        def path(k):
            for ob in spec.obstacles:
                dist2 = (X[0, k] - ob["x"]) ** 2 + (X[1, k] - ob["y"]) ** 2
                add(ob["clearance"] ** 2 - dist2, [-INF], [0.0], False)

        self.obstacle_rows = []  # (k, obstacle index) -> row index in g
        add(X[:, 0] - x0, [0.0] * 3, [0.0] * 3, True)
        row = 3
        for k in range(N + 1):
            for j in range(len(spec.obstacles)):
                self.obstacle_rows.append((k, j, row + j))
            path(k)
            row += len(spec.obstacles)
            if k < N:
                add(X[:, k + 1] - discrete_map(X[:, k], U[:, k], spec.dt, spec.integrator),
                    [0.0] * 3, [0.0] * 3, True)
                row += 3

        lbx, ubx = [], []
        for k in range(N + 1):
            if k == 0:  # X_0 is fixed by the equality constraint, no bounds
                lbx += [-INF] * 3
                ubx += [INF] * 3
            else:
                lbx += list(spec.state_lower)
                ubx += list(spec.state_upper)
            if k < N:
                lbx += list(spec.control_lower)
                ubx += list(spec.control_upper)

        super().__init__(N, f, _interleave(X, U, N), ca.vertcat(*g), p, eq,
                         lbx, ubx, lbg, ubg, solver, tol)

    @staticmethod
    def params(x0, xr, ur) -> np.ndarray:
        xr = np.asarray(xr, dtype=float)
        ur = np.asarray(ur, dtype=float)
        return np.concatenate([np.asarray(x0, dtype=float), xr.ravel(), ur.ravel()])


@dataclass
class MheSpec:
    """Data of one MHE (estimation OCP)."""
    dt: float
    M: int
    integrator: str
    measurement_weight: list
    control_weight: list
    state_lower: list
    state_upper: list
    control_lower: list
    control_upper: list


class MheSolver(_OcpSolver):
    """Parametric MHE: p = [y (2(M+1)), mask (2(M+1)), um (2M), xbar (3), arrival weight (3)].

    Without an arrival cost the arrival weight is zero (the term vanishes).
    """

    def __init__(self, spec: MheSpec, solver="ipopt", tol=REF_TOL):
        self.spec = spec
        M = spec.M
        X = ca.SX.sym("X", 3, M + 1)
        U = ca.SX.sym("U", 2, M)
        Y = ca.SX.sym("y", 2, M + 1)
        MASK = ca.SX.sym("mask", 2, M + 1)
        UM = ca.SX.sym("um", 2, M)
        XBAR = ca.SX.sym("xbar", 3)
        PW = ca.SX.sym("pw", 3)
        p = ca.vertcat(ca.vec(Y), ca.vec(MASK), ca.vec(UM), XBAR, PW)

        V = spec.measurement_weight
        W = spec.control_weight
        d0 = X[:, 0] - XBAR
        f = PW[0] * d0[0] ** 2 + PW[1] * d0[1] ** 2 + PW[2] * wrap(X[2, 0] - XBAR[2]) ** 2
        for k in range(M + 1):
            er = Y[0, k] - ca.sqrt(X[0, k] ** 2 + X[1, k] ** 2)
            eb = wrap(Y[1, k] - ca.atan2(X[1, k], X[0, k]))
            f += V[0] * MASK[0, k] * er ** 2 + V[1] * MASK[1, k] * eb ** 2
        for k in range(M):
            du = UM[:, k] - U[:, k]
            f += W[0] * du[0] ** 2 + W[1] * du[1] ** 2

        g, lbg, ubg, eq = [], [], [], []
        for k in range(M):
            g.append(X[:, k + 1] - discrete_map(X[:, k], U[:, k], spec.dt, spec.integrator))
            lbg += [0.0] * 3
            ubg += [0.0] * 3
            eq += [True] * 3

        lbx, ubx = [], []
        for k in range(M + 1):
            lbx += list(spec.state_lower)
            ubx += list(spec.state_upper)
            if k < M:
                lbx += list(spec.control_lower)
                ubx += list(spec.control_upper)

        super().__init__(M, f, _interleave(X, U, M), ca.vertcat(*g), p, eq,
                         lbx, ubx, lbg, ubg, solver, tol)

    @staticmethod
    def params(y, mask, um, xbar=None, pw=None) -> np.ndarray:
        xbar = np.zeros(3) if xbar is None else np.asarray(xbar, dtype=float)
        pw = np.zeros(3) if pw is None else np.asarray(pw, dtype=float)
        return np.concatenate([
            np.asarray(y, dtype=float).ravel(),
            np.asarray(mask, dtype=float).ravel(),
            np.asarray(um, dtype=float).ravel(),
            xbar, pw,
        ])


# ----------------------------------------------------------------------------
# Scenario data
# ----------------------------------------------------------------------------

V_BOUND = 0.6
W_BOUND = math.pi / 4
CONTROL_LOWER = [-V_BOUND, -W_BOUND]
CONTROL_UPPER = [V_BOUND, W_BOUND]

SEED_DT = 0.1
SEED_N = 30
SEED_GOAL = [3.5, 3.5, 0.0]
SEED_Q = [1.0, 5.0, 0.5]
SEED_R = [0.05, 0.05]
SEED_START = [0.3, 0.2, 0.0]  # off the origin, where the bearing is undefined
SEED_M = 30
SEED_ACT_STD = [0.001, 1.5 * D2R]
SEED_SENS_STD = [0.001, 1.5 * D2R]
SEED_V = [1.0 / 0.001, 1.0 / (1.5 * D2R)]
SEED_W = [1.0 / 0.001, 1.0 / (1.5 * D2R)]
SEED_MHE_LOWER = [-4.0, -4.0, -math.pi / 2]
SEED_MHE_UPPER = [4.0, 4.0, math.pi / 2]
SEED_STOP_TOL = 0.005
SEED_MAX_STEPS = 400


def seed_mpc_spec(N=SEED_N, integrator="euler") -> MpcSpec:
    return MpcSpec(SEED_DT, N, integrator, SEED_Q, SEED_R, [0.0, 0.0, 0.0],
                   [-4.0, -4.0, -INF], [4.0, 4.0, INF], CONTROL_LOWER, CONTROL_UPPER)


def seed_mhe_spec(integrator="euler") -> MheSpec:
    return MheSpec(SEED_DT, SEED_M, integrator, SEED_V, SEED_W,
                   SEED_MHE_LOWER, SEED_MHE_UPPER, CONTROL_LOWER, CONTROL_UPPER)


def workshop_mpc_spec(N=10, obstacles=()) -> MpcSpec:
    return MpcSpec(0.2, N, "euler", [1.0, 5.0, 0.1], [0.5, 0.05], [0.0, 0.0, 0.0],
                   [-2.0, -2.0, -INF], [2.0, 2.0, INF], CONTROL_LOWER, CONTROL_UPPER,
                   list(obstacles))


TRACK_DT = 0.1
TRACK_N = 50


def tracking_mpc_spec() -> MpcSpec:
    return MpcSpec(TRACK_DT, TRACK_N, "euler", [1.0, 5.0, 0.75], [0.05, 0.05], [0.0, 0.0, 0.0],
                   [-20.0, -2.0, -INF], [20.0, 2.0, INF], CONTROL_LOWER, CONTROL_UPPER)


def tracking_reference(t: float):
    """Reference at absolute time t: ramp x = 0.5 t at y = 1 until x reaches 12, then hold."""
    if 0.5 * t < 12.0:
        return [0.5 * t, 1.0, 0.0], [0.5, 0.0]
    return [12.0, 1.0, 0.0], [0.0, 0.0]


def constant_reference(N, xs, us):
    return [list(xs) for _ in range(N + 1)], [list(us) for _ in range(N)]


# ----------------------------------------------------------------------------
# JSON helpers
# ----------------------------------------------------------------------------

def jf(v):
    """Float for JSON: infinite bounds become null."""
    v = float(v)
    if math.isinf(v):
        return None
    if math.isnan(v):
        raise ValueError("NaN in reference output")
    return v


def jl(a):
    """Nested list of JSON floats."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        return [jf(v) for v in a]
    return [jl(row) for row in a]


def write_json(out_dir: Path, name: str, obj: dict):
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name}.json"
    tmp = path.with_suffix(".json.tmp")
    with open(tmp, "w") as fh:
        json.dump(obj, fh, indent=1, allow_nan=False)
        fh.write("\n")
    os.replace(tmp, path)
    return path


def common_header(name, kind, description, integrator, dt, horizon,
                  state_lower, state_upper, control_lower, control_upper):
    return {
        "name": name,
        "kind": kind,
        "description": description,
        "integrator": integrator,
        "dt": dt,
        "horizon": horizon,
        "state_lower": jl(state_lower),
        "state_upper": jl(state_upper),
        "control_lower": jl(control_lower),
        "control_upper": jl(control_upper),
    }


def solution_block(res: SolveResult):
    return {
        "states": jl(res.X),
        "controls": jl(res.U),
        "objective": float(res.f),
        "status": res.status,
        "iterations": res.iterations,
    }


# ----------------------------------------------------------------------------
# Single-OCP cases
# ----------------------------------------------------------------------------

class CaseFailed(RuntimeError):
    pass


def active_summary(res: SolveResult, solver: MpcSolver, thr=1e-8) -> str:
    """Human-readable list of nonzero multipliers (obstacle rows and bounds)."""
    parts = []
    obst = [(k, j, res.lam_g[row], res.g[row]) for (k, j, row) in solver.obstacle_rows
            if abs(res.lam_g[row]) > thr]
    if obst:
        parts.append("obstacle constraint active (lam_g > 1e-8) at k = "
                     + ", ".join(f"{k} (lam={lam:.6g}, g={gv:.2e})" for k, j, lam, gv in obst))
    elif solver.obstacle_rows:
        parts.append("no obstacle constraint active")
    lamx = res.lam_x
    ub, lb = [], []
    for idx, lam in enumerate(lamx):
        if abs(lam) > thr:
            k, off = divmod(idx, 5)
            what = ("x", "y", "theta", "v", "omega")[off]
            (ub if lam > 0 else lb).append(f"{what}_{k}")
    if ub:
        parts.append("upper bounds active: " + " ".join(ub))
    if lb:
        parts.append("lower bounds active: " + " ".join(lb))
    if not ub and not lb:
        parts.append("no variable bound active")
    return "; ".join(parts)


def restart_check(solver: _OcpSolver, p_val, X0, U0, res: SolveResult, state_scale,
                  n=4, seed=0) -> str:
    """Re-solve from ``n`` perturbed initial guesses; describe how many reach ``res``.

    Perturbation: states + state_scale * N(0, 1) per component, controls uniform
    inside half of their bounds (deterministic, numpy default_rng(seed)).
    """
    rng = np.random.default_rng(seed)
    lo = np.asarray(CONTROL_LOWER)
    hi = np.asarray(CONTROL_UPPER)
    same, other, failed, worst = 0, [], 0, 0.0
    for _ in range(n):
        Xp = X0 + rng.normal(0.0, 1.0, X0.shape) * np.asarray(state_scale)
        Up = rng.uniform(0.5 * lo, 0.5 * hi, U0.shape)
        r, _ = solver.solve(p_val, Xp, Up)
        if not r.success:
            failed += 1
            continue
        d = max(np.abs(r.X - res.X).max(), np.abs(r.U - res.U).max())
        if d < 1e-6:
            same += 1
            worst = max(worst, d)
        else:
            other.append(r.f)
    txt = (f" Restarts from {n} perturbed initial guesses: {same} reach this solution "
           f"(max |diff| {worst:.1e})")
    if other:
        txt += ", " + str(len(other)) + " reach other points with objective " + \
            ", ".join(f"{f:.10g}" for f in other)
    if failed:
        txt += f", {failed} do not converge"
    return txt + "."


def mpc_case(name, description, spec: MpcSpec, x0, xr, ur, note_active=False):
    solver = MpcSolver(spec)
    X0 = np.tile(np.asarray(x0, dtype=float), (spec.N + 1, 1))
    U0 = np.zeros((spec.N, 2))
    res, _ = solver.solve(MpcSolver.params(x0, xr, ur), X0, U0)
    if res.status != "Solve_Succeeded":
        raise CaseFailed(f"{name}: {res.status} after {res.iterations} iterations")
    if note_active:
        description = description + " Solution: " + active_summary(res, solver) + "."
    description += restart_check(solver, MpcSolver.params(x0, xr, ur), X0, U0, res, [0.1, 0.1, 0.3])
    obj = common_header(name, "mpc", description, spec.integrator, spec.dt, spec.N,
                        spec.state_lower, spec.state_upper, spec.control_lower, spec.control_upper)
    obj.update({
        "x0": jl(x0),
        "state_ref": jl(xr),
        "control_ref": jl(ur),
        "q": jl(spec.q),
        "r": jl(spec.r),
        "q_terminal": jl(spec.qf),
        "obstacles": [{"x": float(o["x"]), "y": float(o["y"]), "clearance": float(o["clearance"])}
                      for o in spec.obstacles],
        "initial_guess": {"states": jl(X0), "controls": jl(U0)},
        "solution": solution_block(res),
        "casadi_version": ca.__version__,
        "ipopt_tol": REF_TOL,
    })
    return obj, res


def simulate_seed_run(integrator: str, steps: int, seed: int):
    """Noisy seed run for MHE data: MPC with ground-truth feedback drives the robot.

    Per step i: u_cmd_i = MPC(x_true_i) (warm-started, shifted), u_app_i = u_cmd_i +
    actuator noise, x_true_{i+1} = F(x_true_i, u_app_i); every measurement
    y_i = h(x_true_i) + sensor noise (y_0 too).
    """
    rng = np.random.default_rng(seed)
    spec = seed_mpc_spec(integrator=integrator)
    mpc = MpcSolver(spec)
    xr, ur = constant_reference(spec.N, SEED_GOAL, [0.0, 0.0])
    x = np.array(SEED_START, dtype=float)
    xs, ys, ucmd = [x.copy()], [], []
    Xg = np.tile(x, (spec.N + 1, 1))
    Ug = np.zeros((spec.N, 2))
    for i in range(steps):
        ys.append(np_measure(x) + rng.normal(0.0, SEED_SENS_STD))
        res, _ = mpc.solve(MpcSolver.params(x, xr, ur), Xg, Ug)
        if not res.success:
            raise CaseFailed(f"simulation MPC step {i}: {res.status}")
        u = res.U[0].copy()
        ucmd.append(u)
        x = np_step(x, u + rng.normal(0.0, SEED_ACT_STD), spec.dt, integrator)
        xs.append(x.copy())
        Xg = np.vstack([res.X[1:], res.X[-1:]])
        Ug = np.vstack([res.U[1:], res.U[-1:]])
    ys.append(np_measure(x) + rng.normal(0.0, SEED_SENS_STD))
    return np.array(xs), np.array(ys), np.array(ucmd)


def mhe_case(name, description, spec: MheSpec, y, mask, um, truth, arrival=None):
    solver = MheSolver(spec)
    M = spec.M
    X0 = np.zeros((M + 1, 3))
    X0[:, 0] = y[:, 0] * np.cos(y[:, 1])
    X0[:, 1] = y[:, 0] * np.sin(y[:, 1])
    X0[:, 2] = truth[:, 2]
    U0 = np.array(um, dtype=float)
    xbar = pw = None
    if arrival is not None:
        xbar, pw = arrival["mean"], arrival["weight"]
    res, _ = solver.solve(MheSolver.params(y, mask, um, xbar, pw), X0, U0)
    if res.status != "Solve_Succeeded":
        raise CaseFailed(f"{name}: {res.status} after {res.iterations} iterations")
    description += restart_check(solver, MheSolver.params(y, mask, um, xbar, pw), X0, U0, res,
                                 [0.05, 0.05, 0.2])
    err = res.X[-1] - truth[-1]
    description += (f" Estimate X_M minus ground truth: [{err[0]:.3e}, {err[1]:.3e}, {err[2]:.3e}];"
                    f" ground truth at the window's end: [{truth[-1][0]:.6f}, {truth[-1][1]:.6f},"
                    f" {truth[-1][2]:.6f}].")
    obj = common_header(name, "mhe", description, spec.integrator, spec.dt, M,
                        spec.state_lower, spec.state_upper, spec.control_lower, spec.control_upper)
    obj.update({
        "measurements": jl(y),
        "masks": [[bool(m[0]), bool(m[1])] for m in mask],
        "controls": jl(um),
        "measurement_weight": jl(spec.measurement_weight),
        "control_weight": jl(spec.control_weight),
        "arrival": None if arrival is None else {"mean": jl(arrival["mean"]),
                                                 "weight": jl(arrival["weight"])},
        "ground_truth": jl(truth),
        "initial_guess": {"states": jl(X0), "controls": jl(U0)},
        "solution": solution_block(res),
        "casadi_version": ca.__version__,
        "ipopt_tol": REF_TOL,
    })
    return obj, res


def build_cases(out_dir: Path, only: set | None, log):
    """Solve and write every single-OCP case. Returns names written and failures."""
    written, failed = [], []

    def emit(name, fn):
        if only and name not in only:
            return
        t0 = time.perf_counter()
        try:
            obj, res = fn()
        except CaseFailed as exc:
            failed.append(str(exc))
            log(f"FAILED {exc}")
            return
        write_json(out_dir, name, obj)
        written.append(name)
        log(f"{name}: {res.status}, {res.iterations} it, f = {res.f:.12g} "
            f"({time.perf_counter() - t0:.2f} s)")

    # --- seed MPC ------------------------------------------------------------
    def seed(name, x0, N=SEED_N, integrator="euler", extra=""):
        spec = seed_mpc_spec(N, integrator)
        xr, ur = constant_reference(N, SEED_GOAL, [0.0, 0.0])
        desc = (f"Seed stabilisation MPC (T={spec.dt}, N={N}, {integrator}) from {list(x0)} "
                f"to the goal {SEED_GOAL}, Q=diag{tuple(SEED_Q)}, R=diag{tuple(SEED_R)}, "
                f"no terminal cost.{extra}")
        return lambda: mpc_case(name, desc, spec, x0, xr, ur, note_active=True)

    emit("seed_mpc_origin", seed("seed_mpc_origin", [0.0, 0.0, 0.0]))
    emit("seed_mpc_far", seed("seed_mpc_far", [-3.0, -3.5, 0.5]))
    emit("seed_mpc_heading_pos", seed(
        "seed_mpc_heading_pos", [1.0, 2.0, 3.1],
        extra=" Heading near +pi: the wrapped heading error is near its discontinuity at the start."))
    emit("seed_mpc_heading_neg", seed(
        "seed_mpc_heading_neg", [2.0, 1.0, -3.1],
        extra=" Heading near -pi: the wrapped heading error is near its discontinuity at the start."))
    emit("seed_mpc_rk4", seed("seed_mpc_rk4", [0.0, 0.0, 0.0], integrator="rk4"))
    emit("seed_mpc_n100", seed("seed_mpc_n100", [0.0, 0.0, 0.0], N=100))
    emit("seed_mpc_n300", seed("seed_mpc_n300", [0.0, 0.0, 0.0], N=300))

    # --- workshop and obstacle -----------------------------------------------
    def workshop():
        spec = workshop_mpc_spec()
        xr, ur = constant_reference(spec.N, [1.5, 1.5, 0.0], [0.0, 0.0])
        return mpc_case("workshop_mpc",
                        "Workshop stabilisation MPC (T=0.2, N=10) from [0.1, 0.1, 0] to [1.5, 1.5, 0], "
                        "Q=diag(1,5,0.1), R=diag(0.5,0.05), px,py in [-2,2].",
                        spec, [0.1, 0.1, 0.0], xr, ur, note_active=True)

    def obstacle():
        ob = {"x": 0.5, "y": 0.5, "clearance": (0.3 + 0.3) / 2}
        spec = workshop_mpc_spec(N=14, obstacles=[ob])
        xr, ur = constant_reference(spec.N, [1.5, 1.5, 0.0], [0.0, 0.0])
        return mpc_case("obstacle_mpc",
                        "Workshop MPC with N=14 from [0, 0, 0] to [1.5, 1.5, 0] and one round obstacle "
                        "at (0.5, 0.5), clearance (0.3+0.3)/2 = 0.3, constraint "
                        "clearance^2 - |p_k - o|^2 <= 0 at k = 0..N (rows ordered by k).",
                        spec, [0.0, 0.0, 0.0], xr, ur, note_active=True)

    emit("workshop_mpc", workshop)
    emit("obstacle_mpc", obstacle)

    # --- tracking --------------------------------------------------------------
    def tracking(name, t0, x0, extra):
        spec = tracking_mpc_spec()
        xr = [tracking_reference(t0 + k * spec.dt)[0] for k in range(spec.N + 1)]
        ur = [tracking_reference(t0 + k * spec.dt)[1] for k in range(spec.N)]
        desc = (f"Tracking MPC (T=0.1, N=50, Q=diag(1,5,0.75), R=diag(0.05,0.05)) solved at t0 = {t0} "
                f"from {list(x0)}; stage k uses the reference at t0 + k*T (x_ref = 0.5 t, y_ref = 1, "
                f"theta_ref = 0, u_ref = [0.5, 0] while 0.5 t < 12, then [12, 1, 0] and u_ref = 0).{extra}")
        return lambda: mpc_case(name, desc, spec, x0, xr, ur, note_active=True)

    emit("tracking_mpc", tracking("tracking_mpc", 3.0, [1.2, 0.7, 0.1], ""))
    emit("tracking_mpc_switch", tracking(
        "tracking_mpc_switch", 22.0, [10.8, 1.1, -0.05],
        " The reference switches to the hold point inside the horizon (at k = 20, t = 24)."))

    # --- MHE -------------------------------------------------------------------
    want_mhe = (not only) or any(n.startswith("seed_mhe") for n in only)
    if want_mhe:
        sim_steps = 130
        log("simulating the noisy seed run for the MHE windows (euler) ...")
        xs_e, ys_e, uc_e = simulate_seed_run("euler", sim_steps, seed=7)
        log("simulating the noisy seed run for the MHE windows (rk4) ...")
        xs_r, ys_r, uc_r = simulate_seed_run("rk4", 60, seed=11)
        M = SEED_M
        full = np.ones((M + 1, 2))

        def window(xs, ys, uc, k0):
            return ys[k0:k0 + M + 1], uc[k0:k0 + M], xs[k0:k0 + M + 1]

        def sim_note(seed, k0):
            return ("Data: noisy seed run from [0.3, 0.2, 0] (MPC with ground-truth feedback, "
                    "actuator noise std [0.001, 1.5 deg/s], sensor noise std [0.001 m, 1.5 deg], "
                    f"numpy default_rng(seed={seed})); window of measurements y_{k0}..y_{k0 + M} and "
                    f"commanded controls u_{k0}..u_{k0 + M - 1}. Weights V = W = "
                    "[1/0.001, 1/deg2rad(1.5)]. Initial guess: px,py = (r cos b, r sin b), theta "
                    "from the ground truth (field ground_truth), U = commanded controls.")

        for k0, label in ((0, "start"), (40, "middle"), (95, "end")):
            name = f"seed_mhe_{label}"
            y, um, truth = window(xs_e, ys_e, uc_e, k0)
            emit(name, lambda y=y, um=um, truth=truth, k0=k0, name=name: mhe_case(
                name, "Seed MHE window, no arrival cost. " + sim_note(7, k0),
                seed_mhe_spec(), y, full, um, truth))

        y, um, truth = window(xs_e, ys_e, uc_e, 40)
        arrival = {"mean": list(truth[0] + np.array([0.02, -0.015, 0.03])),
                   "weight": [100.0, 100.0, 10.0]}
        emit("seed_mhe_arrival", lambda: mhe_case(
            "seed_mhe_arrival",
            "Seed MHE window with an arrival cost: mean = ground truth at k0 + [0.02, -0.015, 0.03], "
            "weight [100, 100, 10] (theta difference wrapped). " + sim_note(7, 40),
            seed_mhe_spec(), y, full, um, truth, arrival))

        mask = np.ones((M + 1, 2))
        mask[12, 1] = 0.0
        y_m = y.copy()
        y_m[12, 1] = y_m[12, 1] + 0.5  # an outlier that the mask removes
        emit("seed_mhe_mask", lambda: mhe_case(
            "seed_mhe_mask",
            "Seed MHE window with the bearing of measurement k = 12 masked out (mask 0); that bearing "
            "was also corrupted by +0.5 rad, which must have no effect. " + sim_note(7, 40),
            seed_mhe_spec(), y_m, mask, um, truth))

        y, um, truth = window(xs_r, ys_r, uc_r, 20)
        emit("seed_mhe_rk4", lambda: mhe_case(
            "seed_mhe_rk4",
            "Seed MHE window with the RK4 model (ground truth also simulated with RK4). "
            + sim_note(11, 20),
            seed_mhe_spec("rk4"), y, full, um, truth))

    import cases_models  # bicycle and dynamic-unicycle MPC cases, written to models/
    for acc, more in zip((written, failed), cases_models.build(out_dir / "models", only, log)):
        acc += more
    __import__("cases_mhe").build(emit, sys.modules[__name__], out_dir)  # MHE forms
    import cases_pendulum  # the acados cart pendulum (reference/cases_pendulum.py)
    emit(cases_pendulum.NAME, cases_pendulum.case)
    __import__("cases_presets").build(out_dir / "presets", only, log, written, failed)  # loops
    return written, failed


# ----------------------------------------------------------------------------
# Closed loop
# ----------------------------------------------------------------------------

CLOSED_LOOP_SEED = 42
NOISE_STD = [SEED_ACT_STD[0], SEED_ACT_STD[1], SEED_SENS_STD[0], SEED_SENS_STD[1]]

CLOSED_LOOP_SEMANTICS = (
    "x_true_0 = x_est_0 = start; y_0 = h(x_true_0) noise-free. For step i = 0, 1, ...: stop before "
    "the step if ||x_est_i - goal||_2 <= stop_tolerance (3-vector, theta not wrapped) or i == max_steps. "
    "MPC from x_est_i, warm-started from its previous solution shifted by one (X[k] <- X[k+1], last "
    "repeated; U likewise; first solve X = x_est_0 repeated, U = 0); u_cmd_i = U_0. u_app_i = u_cmd_i + "
    "[dv_i, domega_i]; x_true_{i+1} = x_true_i + T f(x_true_i, u_app_i). If i+1 < mhe_horizon: "
    "y_{i+1} = h(x_true_{i+1}) noise-free and x_est_{i+1} = x_true_{i+1}. Else y_{i+1} = h(x_true_{i+1}) "
    "+ [dr_i, dalpha_i]; MHE over y_{i+1-M}..y_{i+1} and u_cmd_{i+1-M}..u_cmd_i; x_est_{i+1} = X_M "
    "with its theta moved by the multiple of 2 pi nearest the prediction x_est_i + T f(x_est_i, u_cmd_i) "
    "(the window is invariant to a full turn of theta: the estimate stays continuous). "
    "MHE initial guess: the first time (i+1 = M) X[k] = (r_k cos b_k, r_k sin b_k, theta of x_est_k) for "
    "k < M and theta of x_est_{M-1} for k = M (x_est_M is not known yet), U = the window's commanded "
    "controls; afterwards the previous MHE solution shifted by one (X[k] <- X[k+1], last repeated; "
    "U[k] <- U[k+1] and U[M-1] = u_cmd_i, the newest commanded control). No arrival cost, all masks 1."
)


def unwrap_to(x, near, angles) -> np.ndarray:
    """``x`` with each angle state moved by the multiple of 2 pi nearest ``near``'s branch
    (recede's ``estimator::unwrap_angles``: 2 pi round((near - x) / 2 pi), halves away from
    zero)."""
    out = np.array(x, dtype=float)
    for i, a in enumerate(angles):
        if a:
            turns = (near[i] - out[i]) / (2.0 * math.pi)
            k = math.copysign(math.floor(abs(turns) + 0.5), turns)
            if k != 0.0:
                out[i] += k * 2.0 * math.pi
    return out


def make_noise(steps=SEED_MAX_STEPS, seed=CLOSED_LOOP_SEED) -> np.ndarray:
    """Noise table: row i = [dv_i, domega_i, dr_i, dalpha_i] = default_rng(seed).normal(0, std, (steps, 4))."""
    rng = np.random.default_rng(seed)
    return rng.normal(0.0, NOISE_STD, size=(steps, 4))


def write_noise_csv(path: Path, noise: np.ndarray):
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as fh:
        fh.write("step,dv,domega,dr,dalpha\n")
        for i, row in enumerate(noise):
            fh.write(f"{i}," + ",".join("%.17g" % v for v in row) + "\n")
    os.replace(tmp, path)


def read_noise_csv(path: Path) -> np.ndarray:
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return np.array([[float(r["dv"]), float(r["domega"]), float(r["dr"]), float(r["dalpha"])]
                     for r in rows])


def run_closed_loop(noise, mpc: MpcSolver, mhe: MheSolver, start=SEED_START, timing=None,
                    require_success=True, tol=REF_TOL):
    """The seed closed loop (see CLOSED_LOOP_SEMANTICS). Returns a dict of trajectories.

    ``timing`` (a dict with lists "mpc" and "mhe") receives the solver wall times.
    """
    N, M, dt = mpc.spec.N, mhe.spec.M, mpc.spec.dt
    goal = np.array(SEED_GOAL)
    xr, ur = constant_reference(N, SEED_GOAL, [0.0, 0.0])
    x_true = [np.array(start, dtype=float)]
    x_est = [np.array(start, dtype=float)]
    ys = [np_measure(x_true[0])]
    u_cmd, u_app = [], []
    mpc_status, mpc_iter, mhe_status, mhe_iter, dist = [], [], [], [], []
    mpc_res, mhe_res = [], []  # final [inf_pr, inf_du] of every solve
    unconverged = 0
    Xg = np.tile(x_est[0], (N + 1, 1))
    Ug = np.zeros((N, 2))
    mhe_X = mhe_U = None
    mask = np.ones((M + 1, 2))
    stop_reason = "max_steps"
    i = 0
    while True:
        d = float(np.linalg.norm(x_est[i] - goal))
        dist.append(d)
        if d <= SEED_STOP_TOL:
            stop_reason = "goal"
            break
        if i == SEED_MAX_STEPS:
            break
        res, el = mpc.solve(MpcSolver.params(x_est[i], xr, ur), Xg, Ug)
        if timing is not None:
            timing["mpc"].append(el)
        mpc_status.append(res.status)
        mpc_iter.append(res.iterations)
        mpc_res.append([res.inf_pr, res.inf_du])
        unconverged += not res.converged(tol)
        if require_success and not res.converged(tol):
            raise CaseFailed(f"closed loop MPC at step {i}: {res.status}")
        uc = res.U[0].copy()
        Xg = np.vstack([res.X[1:], res.X[-1:]])
        Ug = np.vstack([res.U[1:], res.U[-1:]])
        ua = uc + noise[i, 0:2]
        u_cmd.append(uc)
        u_app.append(ua)
        xt = np_step(x_true[i], ua, dt, "euler")
        x_true.append(xt)
        if i + 1 < M:
            ys.append(np_measure(xt))
            x_est.append(xt.copy())
            mhe_status.append(None)
            mhe_iter.append(None)
            mhe_res.append(None)
        else:
            ys.append(np_measure(xt) + noise[i, 2:4])
            ywin = np.array(ys[i + 1 - M: i + 2])
            uwin = np.array(u_cmd[i + 1 - M: i + 1])
            if mhe_X is None:
                Xg_m = np.zeros((M + 1, 3))
                Xg_m[:, 0] = ywin[:, 0] * np.cos(ywin[:, 1])
                Xg_m[:, 1] = ywin[:, 0] * np.sin(ywin[:, 1])
                for k in range(M + 1):
                    idx = min(i + 1 - M + k, i)  # x_est_{i+1} is not known yet
                    Xg_m[k, 2] = x_est[idx][2]
                Ug_m = uwin.copy()
            else:
                Xg_m = np.vstack([mhe_X[1:], mhe_X[-1:]])
                Ug_m = np.vstack([mhe_U[1:], uc[None, :]])
            r, el = mhe.solve(MheSolver.params(ywin, mask, uwin), Xg_m, Ug_m)
            if timing is not None:
                timing["mhe"].append(el)
            mhe_status.append(r.status)
            mhe_iter.append(r.iterations)
            mhe_res.append([r.inf_pr, r.inf_du])
            unconverged += not r.converged(tol)
            if require_success and not r.converged(tol):
                raise CaseFailed(f"closed loop MHE at step {i}: {r.status}")
            mhe_X, mhe_U = r.X, r.U
            x_est.append(unwrap_to(r.X[-1], np_step(x_est[i], uc, dt, "euler"), [False, False, True]))
        i += 1
    return {
        "steps": i,
        "stop_reason": stop_reason,
        "x_true": x_true,
        "x_est": x_est,
        "y": ys,
        "u_cmd": u_cmd,
        "u_app": u_app,
        "mpc_status": mpc_status,
        "mpc_iterations": mpc_iter,
        "mhe_status": mhe_status,
        "mhe_iterations": mhe_iter,
        "mpc_final_infeasibility": mpc_res,
        "mhe_final_infeasibility": mhe_res,
        "distance_to_goal": dist,
        "unconverged": unconverged,
    }


def build_closed_loop(out_dir: Path, log):
    out_dir.mkdir(parents=True, exist_ok=True)
    noise = make_noise()
    csv_path = out_dir / "closed_loop_seed_noise.csv"
    write_noise_csv(csv_path, noise)
    noise = read_noise_csv(csv_path)  # use exactly what the Rust side reads
    mpc = MpcSolver(seed_mpc_spec())
    mhe = MheSolver(seed_mhe_spec())
    t0 = time.perf_counter()
    run = run_closed_loop(noise, mpc, mhe)
    el = time.perf_counter() - t0
    floor = [i for i, s in enumerate(run["mhe_status"]) if s not in (None, "Solve_Succeeded")]
    floor_mpc = [i for i, s in enumerate(run["mpc_status"]) if s != "Solve_Succeeded"]
    worst_floor = max([run["mhe_final_infeasibility"][i][1] for i in floor] +
                      [run["mpc_final_infeasibility"][i][1] for i in floor_mpc] + [0.0])
    worst_floor_pr = max([run["mhe_final_infeasibility"][i][0] for i in floor] +
                         [run["mpc_final_infeasibility"][i][0] for i in floor_mpc] + [0.0])
    mspec, hspec = mpc.spec, mhe.spec
    obj = {
        "name": "closed_loop_seed",
        "kind": "closed_loop",
        "description": "Seed closed loop (MPC + MHE, Euler, noisy actuators and sensor), IPOPT at tol 1e-12 "
                       "for every solve. Per-step arrays: x_true, x_est, y and distance_to_goal have "
                       "steps+1 rows (index 0..steps); u_cmd, u_app, mpc_*, mhe_* have steps rows; "
                       "mhe_status/mhe_iterations are null during the start-up (i+1 < mhe_horizon). "
                       f"{len(floor_mpc)} MPC and {len(floor)} MHE solves (MHE at steps {floor}) end "
                       "with Search_Direction_Becomes_Too_Small at the double-precision floor: "
                       f"primal infeasibility <= {worst_floor_pr:.3g}, dual infeasibility <= "
                       f"{worst_floor:.3g} (the tolerance 1e-12 is below the round-off of the "
                       "weight-1000 gradient terms); *_final_infeasibility hold [inf_pr, inf_du] of "
                       "every solve. Every other solve is Solve_Succeeded.",
        "accepted_statuses": "Solve_Succeeded, or Search_Direction_Becomes_Too_Small with final "
                             "inf_pr and inf_du <= 1e-11",
        "semantics": CLOSED_LOOP_SEMANTICS,
        "integrator": "euler",
        "dt": mspec.dt,
        "horizon": mspec.N,
        "mhe_horizon": hspec.M,
        "goal": jl(SEED_GOAL),
        "control_goal": [0.0, 0.0],
        "q": jl(mspec.q),
        "r": jl(mspec.r),
        "q_terminal": jl(mspec.qf),
        "state_lower": jl(mspec.state_lower),
        "state_upper": jl(mspec.state_upper),
        "control_lower": jl(mspec.control_lower),
        "control_upper": jl(mspec.control_upper),
        "mhe_state_lower": jl(hspec.state_lower),
        "mhe_state_upper": jl(hspec.state_upper),
        "measurement_weight": jl(hspec.measurement_weight),
        "control_weight": jl(hspec.control_weight),
        "actuator_noise_std": jl(SEED_ACT_STD),
        "sensor_noise_std": jl(SEED_SENS_STD),
        "noise_seed": CLOSED_LOOP_SEED,
        "noise_file": csv_path.name,
        "stop_tolerance": SEED_STOP_TOL,
        "max_steps": SEED_MAX_STEPS,
        "start": jl(SEED_START),
        "steps": run["steps"],
        "stop_reason": run["stop_reason"],
        "x_true": jl(run["x_true"]),
        "x_est": jl(run["x_est"]),
        "y": jl(run["y"]),
        "u_cmd": jl(run["u_cmd"]),
        "u_app": jl(run["u_app"]),
        "distance_to_goal": jl(run["distance_to_goal"]),
        "mpc_status": run["mpc_status"],
        "mpc_iterations": run["mpc_iterations"],
        "mhe_status": run["mhe_status"],
        "mhe_iterations": run["mhe_iterations"],
        "mpc_final_infeasibility": run["mpc_final_infeasibility"],
        "mhe_final_infeasibility": run["mhe_final_infeasibility"],
        "casadi_version": ca.__version__,
        "ipopt_tol": REF_TOL,
    }
    write_json(out_dir, "closed_loop_seed", obj)
    d = run["distance_to_goal"]
    log(f"closed loop: {run['steps']} steps, stop: {run['stop_reason']}, final distance {d[-1]:.6g}, "
        f"min distance before the last step {min(d[:-1]):.6g}; {len(floor)} MHE solves at the "
        f"round-off floor (worst inf_du {worst_floor:.3g}) ({el:.1f} s)")
    return obj


# ----------------------------------------------------------------------------
# Self-check of written files (plain numpy, independent of the CasADi graphs)
# ----------------------------------------------------------------------------

def np_wrap(e):
    return math.atan2(math.sin(e), math.cos(e))


def _bounds(lst, default):
    return np.array([default if v is None else v for v in lst], dtype=float)


def check_case(d: dict) -> dict:
    """Re-evaluate objective, dynamics, bounds and obstacles of one case file with numpy."""
    X = np.array(d["solution"]["states"])
    U = np.array(d["solution"]["controls"])
    N = d["horizon"]
    dt, integ = d["dt"], d["integrator"]
    slo, sup = _bounds(d["state_lower"], -INF), _bounds(d["state_upper"], INF)
    clo, cup = _bounds(d["control_lower"], -INF), _bounds(d["control_upper"], INF)
    assert X.shape == (N + 1, 3) and U.shape == (N, 2)
    dyn = max(np.abs(X[k + 1] - np_step(X[k], U[k], dt, integ)).max() for k in range(N))
    first_bounded = 1 if d["kind"] == "mpc" else 0
    bviol = max(0.0, float(np.max(slo - X[first_bounded:])), float(np.max(X[first_bounded:] - sup)),
                float(np.max(clo - U)), float(np.max(U - cup)))
    f = 0.0
    extra = 0.0
    if d["kind"] == "mpc":
        q, r, qf = d["q"], d["r"], d["q_terminal"]
        xr, ur = np.array(d["state_ref"]), np.array(d["control_ref"])

        def e(k):
            v = X[k] - xr[k]
            v[2] = np_wrap(X[k][2] - xr[k][2])
            return v
        for k in range(N):
            ek = e(k)
            f += sum(q[i] * ek[i] ** 2 for i in range(3))
            f += sum(r[j] * (U[k][j] - ur[k][j]) ** 2 for j in range(2))
        eN = e(N)
        f += sum(qf[i] * eN[i] ** 2 for i in range(3))
        extra = float(np.abs(X[0] - np.array(d["x0"])).max())
        for ob in d["obstacles"]:
            for k in range(N + 1):
                gk = ob["clearance"] ** 2 - ((X[k][0] - ob["x"]) ** 2 + (X[k][1] - ob["y"]) ** 2)
                bviol = max(bviol, gk)
    else:
        V, W = d["measurement_weight"], d["control_weight"]
        y, um = np.array(d["measurements"]), np.array(d["controls"])
        mask = np.array(d["masks"], dtype=float)
        if d["arrival"] is not None:
            xb, pw = d["arrival"]["mean"], d["arrival"]["weight"]
            f += pw[0] * (X[0][0] - xb[0]) ** 2 + pw[1] * (X[0][1] - xb[1]) ** 2
            f += pw[2] * np_wrap(X[0][2] - xb[2]) ** 2
        for k in range(N + 1):
            er = y[k][0] - math.hypot(X[k][0], X[k][1])
            eb = np_wrap(y[k][1] - math.atan2(X[k][1], X[k][0]))
            f += V[0] * mask[k][0] * er ** 2 + V[1] * mask[k][1] * eb ** 2
        for k in range(N):
            f += W[0] * (um[k][0] - U[k][0]) ** 2 + W[1] * (um[k][1] - U[k][1]) ** 2
    fs = d["solution"]["objective"]
    return {"objective_diff": abs(f - fs) / max(1.0, abs(fs)), "dynamics": dyn,
            "bound_violation": bviol, "x0": extra, "status": d["solution"]["status"]}


def check_closed_loop(d: dict, noise: np.ndarray) -> dict:
    """Re-simulate the ground truth and measurements of the closed-loop file from its u_cmd."""
    dt, M, n = d["dt"], d["mhe_horizon"], d["steps"]
    xt = np.array(d["x_true"])
    ys = np.array(d["y"])
    uc, ua = np.array(d["u_cmd"]), np.array(d["u_app"])
    worst = 0.0
    for i in range(n):
        worst = max(worst, np.abs(ua[i] - (uc[i] + noise[i, :2])).max())
        worst = max(worst, np.abs(xt[i + 1] - np_step(xt[i], ua[i], dt, "euler")).max())
        yy = np_measure(xt[i + 1]) + (noise[i, 2:] if i + 1 >= M else 0.0)
        worst = max(worst, np.abs(ys[i + 1] - yy).max())
    dist = np.linalg.norm(np.array(d["x_est"]) - np.array(d["goal"]), axis=1)
    ok_stop = (dist[-1] <= d["stop_tolerance"] or n == d["max_steps"]) and bool(
        np.all(dist[:-1] > d["stop_tolerance"]))
    return {"replay": worst, "stop_rule_ok": ok_stop,
            "all_converged": all(
                s is None or s == "Solve_Succeeded" or (
                    s == "Search_Direction_Becomes_Too_Small" and max(res) <= 1e-11)
                for s, res in zip(d["mpc_status"] + d["mhe_status"],
                                  d["mpc_final_infeasibility"] + d["mhe_final_infeasibility"]))}


def check_dir(out_dir: Path, log) -> bool:
    ok = True
    for path in sorted(out_dir.glob("*.json")):
        d = json.load(open(path))
        if d["kind"] == "closed_loop":
            c = check_closed_loop(d, read_noise_csv(out_dir / d["noise_file"]))
            good = c["replay"] == 0.0 and c["stop_rule_ok"] and c["all_converged"]
        elif d["kind"] == "pendulum":  # reference/cases_pendulum.py
            c, good = __import__("cases_pendulum").check(d)
        else:
            c = check_case(d)
            good = (c["objective_diff"] < 1e-12 and c["dynamics"] < 1e-12
                    and c["bound_violation"] <= 1e-12 and c["x0"] < 1e-12
                    and c["status"] == "Solve_Succeeded")
        ok &= good
        log(f"{'ok  ' if good else 'BAD '} {path.name}: "
            + ", ".join(f"{k}={v:.2e}" if isinstance(v, float) else f"{k}={v}" for k, v in c.items()))
    import cases_models  # the model cases in models/
    ok &= __import__("cases_presets").check_dir(out_dir / "presets", log)
    return cases_models.check_dir(out_dir / "models", log) and ok


# ----------------------------------------------------------------------------
# Benchmark
# ----------------------------------------------------------------------------

def bench(log, repeats=3):
    """Time the seed closed loop with IPOPT (tol 1e-8) and fatrop, and MPC solves vs N."""
    noise = make_noise()
    out = {"casadi_version": ca.__version__, "tol": BENCH_TOL, "start": SEED_START, "repeats": repeats}
    for name in ("ipopt", "fatrop"):
        mpc = MpcSolver(seed_mpc_spec(), solver=name, tol=BENCH_TOL)
        mhe = MheSolver(seed_mhe_spec(), solver=name, tol=BENCH_TOL)
        mpc_med, mhe_med, loops, steps, fails = [], [], [], [], []
        for rep in range(repeats):
            timing = {"mpc": [], "mhe": []}
            t0 = time.perf_counter()
            run = run_closed_loop(noise, mpc, mhe, timing=timing, require_success=False, tol=BENCH_TOL)
            loops.append(time.perf_counter() - t0)
            mpc_med.append(statistics.median(timing["mpc"]))
            mhe_med.append(statistics.median(timing["mhe"]) if timing["mhe"] else float("nan"))
            steps.append(run["steps"])
            nbad = run["unconverged"]
            fails.append(nbad)
            log(f"{name} loop {rep}: {run['steps']} steps, {loops[-1]:.3f} s, "
                f"mpc median {mpc_med[-1] * 1e3:.3f} ms, mhe median {mhe_med[-1] * 1e3:.3f} ms, "
                f"unsuccessful solves {nbad}, final distance {run['distance_to_goal'][-1]:.3g}")
        out[name] = {
            "mpc_median_s": statistics.median(mpc_med),
            "mhe_median_s": statistics.median(mhe_med),
            "loop_s": statistics.median(loops),
            "steps": int(statistics.median(steps)),
            "unsuccessful_solves": int(max(fails)),
        }
    vs_n = {}
    for N in (10, 30, 100, 300, 1000):
        spec = seed_mpc_spec(N)
        mpc = MpcSolver(spec, solver="ipopt", tol=BENCH_TOL)
        xr, ur = constant_reference(N, SEED_GOAL, [0.0, 0.0])
        p = MpcSolver.params([0.0, 0.0, 0.0], xr, ur)
        times, iters = [], []
        for _ in range(5):
            res, el = mpc.solve(p, np.zeros((N + 1, 3)), np.zeros((N, 2)))
            times.append(el)
            iters.append(res.iterations)
        vs_n[str(N)] = {"median_s": statistics.median(times), "iterations": iters[0],
                        "status": res.status}
        log(f"mpc N={N}: {vs_n[str(N)]['median_s'] * 1e3:.3f} ms, {iters[0]} it, {res.status}")
    out["mpc_vs_n"] = vs_n
    out["pendulum"] = __import__("cases_pendulum").bench(log)
    return out


# ----------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--cases", action="store_true", help="write the single-OCP cases (default)")
    mode.add_argument("--closed-loop", action="store_true", help="write the seed closed-loop reference")
    mode.add_argument("--all", action="store_true", help="cases and closed loop")
    mode.add_argument("--bench", action="store_true", help="benchmark IPOPT and fatrop, JSON to stdout")
    mode.add_argument("--check", action="store_true",
                      help="re-evaluate every written file with plain numpy (objective, dynamics, bounds)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    ap.add_argument("--only", nargs="*", help="write only these case names")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = ap.parse_args(argv)

    def log(msg):
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    if args.bench:
        print(json.dumps(bench(log), indent=1))
        return 0

    if args.check:
        return 0 if check_dir(args.out, log) else 1

    status = 0
    if args.closed_loop or args.all:
        try:
            build_closed_loop(args.out, log)
        except CaseFailed as exc:
            log(f"FAILED {exc}")
            status = 1
    if not args.closed_loop:
        written, failed = build_cases(args.out, set(args.only) if args.only else None, log)
        log(f"wrote {len(written)} case files to {args.out}")
        if failed:
            log("did not converge: " + "; ".join(failed))
            status = 1
    return status


if __name__ == "__main__":
    sys.exit(main())
