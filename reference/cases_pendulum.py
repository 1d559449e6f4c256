"""The acados getting-started problem (pendulum on a cart) with CasADi: the reference
swing-up for recede's tests, and the timings for ``examples/compare.rs``.

Model (acados ``pendulum_model.py``): M = 1, m = 0.1, g = 9.81, l = 0.8, state
[p, theta, v, omega], control [F]. N = 20, Tf = 1 s, one RK4 step per interval,
|F| <= 80, x0 = [0, pi, 0, 0]; cost ``0.5 dt (x'Qx + u'Ru)`` per stage plus
``0.5 x_N'Q x_N``, Q = 2 diag(1e3, 1e3, 1e-2, 1e-2), R = 2e-2. Cold start: every
state x0, every control 0. Decision vector stage-wise [X_0, U_0, ..., X_N] and
constraints in stage order, so fatrop sees the OCP structure.
"""

from __future__ import annotations

import math
import statistics
import time
from types import SimpleNamespace

import casadi as ca
import numpy as np

M_CART, M_BOB, G, L = 1.0, 0.1, 9.81, 0.8
N, TF = 20, 1.0
DT = TF / N
F_MAX = 80.0
X0 = [0.0, math.pi, 0.0, 0.0]
Q = [2e3, 2e3, 2e-2, 2e-2]
R = 2e-2
NAME = "pendulum_swing_up"


def rhs(x, u):
    s, c = ca.sin(x[1]), ca.cos(x[1])
    den = M_CART + M_BOB - M_BOB * c * c
    v_dot = (-M_BOB * L * s * x[3] ** 2 + M_BOB * G * c * s + u[0]) / den
    w_dot = (-M_BOB * L * c * s * x[3] ** 2 + u[0] * c + (M_CART + M_BOB) * G * s) / (L * den)
    return ca.vertcat(x[2], x[3], v_dot, w_dot)


def rk4(x, u):
    k1 = rhs(x, u)
    k2 = rhs(x + DT / 2 * k1, u)
    k3 = rhs(x + DT / 2 * k2, u)
    k4 = rhs(x + DT * k3, u)
    return x + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


class Problem:
    """The swing-up NLP, parameter x0; constraints in stage order (X_0 = x0, then the gap
    X_{k+1} - F(X_k, U_k) of each stage), as fatrop's structure detection wants them."""

    def __init__(self, solver: str, tol: float):
        from generate import ipopt_options

        X = ca.SX.sym("X", 4, N + 1)
        U = ca.SX.sym("U", 1, N)
        x0 = ca.SX.sym("x0", 4)
        q = ca.DM(Q)
        w, f = [], 0
        g = [X[:, 0] - x0]
        for k in range(N):
            w += [X[:, k], U[:, k]]
            f += 0.5 * DT * (ca.dot(q, X[:, k] ** 2) + R * U[0, k] ** 2)
            g.append(X[:, k + 1] - rk4(X[:, k], U[:, k]))
        w.append(X[:, N])
        f += 0.5 * ca.dot(q, X[:, N] ** 2)
        nlp = {"x": ca.vertcat(*w), "f": f, "g": ca.vertcat(*g), "p": x0}
        if solver == "ipopt":
            opts = ipopt_options(tol)
        else:
            opts = {"structure_detection": "auto", "expand": True,
                    "equality": [True] * (4 * (N + 1)), "print_time": False,
                    "fatrop": {"print_level": 0, "tol": tol, "max_iter": 3000}}
        self.solver = ca.nlpsol("pendulum", solver, nlp, opts)
        self.name = solver

    @staticmethod
    def bounds():
        lb, ub = [], []
        for _ in range(N):
            lb += [-math.inf] * 4 + [-F_MAX]
            ub += [math.inf] * 4 + [F_MAX]
        return lb + [-math.inf] * 4, ub + [math.inf] * 4

    def solve(self, x0, w0):
        lb, ub = self.bounds()
        t0 = time.perf_counter()
        sol = self.solver(x0=w0, p=x0, lbx=lb, ubx=ub, lbg=0, ubg=0)
        elapsed = time.perf_counter() - t0
        st = self.solver.stats()
        return sol, st, elapsed


def cold_guess():
    return (X0 + [0.0]) * N + X0


def split(w):
    w = np.asarray(w, dtype=float).ravel()
    xs = [list(w[5 * k: 5 * k + 4]) for k in range(N + 1)]
    us = [[float(w[5 * k + 4])] for k in range(N)]
    return xs, us


def case():
    """The reference swing-up: IPOPT at tol 1e-12 without bound relaxation; returns the
    JSON object and a summary for generate.py's log."""
    from generate import REF_TOL

    p = Problem("ipopt", REF_TOL)
    sol, st, _ = p.solve(X0, cold_guess())
    if not st.get("success"):
        raise RuntimeError(f"{NAME}: IPOPT {st.get('return_status')}")
    xs, us = split(sol["x"].full())
    obj = {
        "name": NAME,
        "kind": "pendulum",
        "description": __doc__.split("\n\n")[0].replace("\n", " "),
        "solver": f"CasADi {ca.__version__} + IPOPT, tol {REF_TOL}, bound_relax_factor 0",
        "dt": DT, "horizon": N, "x0": X0, "force_max": F_MAX, "q": Q, "r": R,
        "objective": float(sol["f"]),
        "iterations": int(st.get("iter_count", -1)),
        "states": xs,
        "controls": us,
    }
    return obj, SimpleNamespace(status=st.get("return_status"), iterations=obj["iterations"],
                                f=obj["objective"])


def np_rk4(x, u):
    def f(x):
        s, c = math.sin(x[1]), math.cos(x[1])
        den = M_CART + M_BOB - M_BOB * c * c
        v_dot = (-M_BOB * L * s * x[3] ** 2 + M_BOB * G * c * s + u) / den
        w_dot = (-M_BOB * L * c * s * x[3] ** 2 + u * c + (M_CART + M_BOB) * G * s) / (L * den)
        return np.array([x[2], x[3], v_dot, w_dot])

    x = np.asarray(x, dtype=float)
    k1 = f(x)
    k2 = f(x + DT / 2 * k1)
    k3 = f(x + DT / 2 * k2)
    k4 = f(x + DT * k3)
    return x + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def check(d):
    """Re-evaluates a written swing-up with plain numpy: objective, dynamics, bounds, x0."""
    xs, us = np.array(d["states"]), np.array(d["controls"])[:, 0]
    q = np.array(Q)
    f = sum(0.5 * DT * (q @ xs[k] ** 2 + R * us[k] ** 2) for k in range(N)) + 0.5 * q @ xs[N] ** 2
    c = {
        "objective_diff": abs(f - d["objective"]) / abs(d["objective"]),
        "dynamics": max(np.abs(np_rk4(xs[k], us[k]) - xs[k + 1]).max() for k in range(N)),
        "bound_violation": max(0.0, np.abs(us).max() - F_MAX),
        "x0": np.abs(xs[0] - np.array(X0)).max(),
    }
    return c, (c["objective_diff"] < 1e-12 and c["dynamics"] < 1e-12
               and c["bound_violation"] == 0.0 and c["x0"] < 1e-12)


def bench(log, repeats=21, steps=100, tol=1e-8):
    """Cold solves and a warm-started closed loop (100 steps) with IPOPT and fatrop."""
    out = {"tol": tol}
    for name in ("ipopt", "fatrop"):
        p = Problem(name, tol)
        times, iters, f = [], 0, math.nan
        for _ in range(repeats):
            sol, st, el = p.solve(X0, cold_guess())
            times.append(el)
            iters, f = int(st.get("iter_count", -1)), float(sol["f"])
        x = np.array(X0)
        w = np.array(cold_guess())
        xs, us = ca.MX.sym("x", 4), ca.MX.sym("u", 1)
        step_fn = ca.Function("F", [xs, us], [rk4(xs, us)])
        warm, warm_iters = [], []
        for k in range(steps):
            sol, st, el = p.solve(list(x), w)
            warm.append(el)
            warm_iters.append(int(st.get("iter_count", -1)))
            w = np.asarray(sol["x"].full()).ravel()
            x = np.asarray(step_fn(x, w[4]).full()).ravel()
            w = np.concatenate([w[5:], w[-5:]])  # shift, repeat the last stage
        out[name] = {"cold_median_s": statistics.median(times), "cold_iterations": iters,
                     "objective": f, "warm_median_s": statistics.median(warm),
                     "warm_max_s": max(warm), "warm_median_iterations": statistics.median(warm_iters)}
        log(f"pendulum {name}: cold {out[name]['cold_median_s'] * 1e3:.3f} ms ({iters} it), "
            f"warm {out[name]['warm_median_s'] * 1e3:.3f} ms")
    return out
