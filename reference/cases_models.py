"""CasADi + IPOPT reference MPC solves for the built-in bicycle and dynamic-unicycle models.

Called from ``generate.py`` (``build`` while writing cases, ``check_dir`` under ``--check``);
writes ``crates/recede/tests/data/reference/models/<name>.json``, read by
``crates/recede/tests/models_reference.rs``.

The formulation mirrors ``generate.MpcSolver`` for any state and control dimension::

    min  sum_{k<N} [ sum_i q_i e_ki^2 + sum_j r_j (U_kj - ur_kj)^2 ] + sum_i qf_i e_Ni^2
    e_k = X_k - xr_k, with e_ki = wrap(X_ki - xr_ki) for the angle states
    s.t. X_0 = x0, X_{k+1} = F(X_k, U_k) (explicit Euler or one RK4 step),
         state bounds on X_1..X_N, control bounds on every U_k.

Models (continuous right-hand sides f(x, u)):

* bicycle, x = [px, py, theta, delta], u = [v, delta_rate], wheelbase L:
  f = [v cos theta, v sin theta, v tan(delta) / L, delta_rate]; theta is an angle.
* unicycle_dynamic, x = [px, py, theta, v, omega], u = [a, alpha]:
  f = [v cos theta, v sin theta, omega, a, alpha]; theta is an angle.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import casadi as ca
import numpy as np

import generate as g

INF = math.inf


def rhs(model: dict, x, u, lib):
    """The model's f(x, u) with ``lib`` = casadi or math (same formula for both)."""
    if model["kind"] == "bicycle":
        L = model["wheelbase"]
        return [u[0] * lib.cos(x[2]), u[0] * lib.sin(x[2]), u[0] * lib.tan(x[3]) / L, u[1]]
    if model["kind"] == "unicycle_dynamic":
        return [x[3] * lib.cos(x[2]), x[3] * lib.sin(x[2]), x[4], u[0], u[1]]
    raise ValueError(model["kind"])


def step(model, x, u, dt, integrator, lib):
    """One sample of the discrete map F; x, u are CasADi column vectors or numpy arrays."""
    cat = ca.vertcat if lib is ca else (lambda *a: np.array(a, dtype=float))

    def f(xx):
        return cat(*rhs(model, xx, u, lib))
    if integrator == "euler":
        return x + dt * f(x)
    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def solve(c: dict):
    """Build and solve one case with IPOPT from the case's initial guess."""
    nx, nu, N = c["nx"], c["nu"], c["horizon"]
    X = ca.SX.sym("X", nx, N + 1)
    U = ca.SX.sym("U", nu, N)
    angles = c["angles"]

    def err(k):
        d = X[:, k] - np.array(c["state_ref"][k])
        return [g.wrap(d[i]) if angles[i] else d[i] for i in range(nx)]

    f = 0
    for k in range(N):
        e = err(k)
        f += sum(c["q"][i] * e[i] ** 2 for i in range(nx))
        f += sum(c["r"][j] * (U[j, k] - c["control_ref"][k][j]) ** 2 for j in range(nu))
    eN = err(N)
    f += sum(c["q_terminal"][i] * eN[i] ** 2 for i in range(nx))
    cons = [X[:, 0] - np.array(c["x0"])]
    for k in range(N):
        cons.append(X[:, k + 1] - step(c["model"], X[:, k], U[:, k], c["dt"], c["integrator"], ca))
    w, lbx, ubx, w0 = [], [], [], []
    for k in range(N + 1):
        w.append(X[:, k])
        lbx += [-INF] * nx if k == 0 else c["state_lower"]
        ubx += [INF] * nx if k == 0 else c["state_upper"]
        w0 += list(c["initial_guess"]["states"][k])
        if k < N:
            w.append(U[:, k])
            lbx += c["control_lower"]
            ubx += c["control_upper"]
            w0 += list(c["initial_guess"]["controls"][k])
    gg = ca.vertcat(*cons)
    solver = ca.nlpsol("ocp", "ipopt", {"x": ca.vertcat(*w), "f": f, "g": gg},
                       g.ipopt_options(g.REF_TOL))
    sol = solver(x0=w0, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
    st = solver.stats()
    z = np.asarray(sol["x"].full()).ravel()
    n = nx + nu
    Xs = [z[n * k: n * k + nx] for k in range(N + 1)]
    Us = [z[n * k + nx: n * k + n] for k in range(N)]
    return Xs, Us, float(sol["f"]), str(st.get("return_status")), int(st.get("iter_count", -1))


def case(name, description, model, nx, nu, angles, dt, N, integrator, x0, goal, q, r, qf,
         state_lower, state_upper, control_lower, control_upper):
    c = {
        "name": name,
        "kind": "model_mpc",
        "description": description,
        "model": model,
        "nx": nx,
        "nu": nu,
        "angles": angles,
        "integrator": integrator,
        "dt": dt,
        "horizon": N,
        "x0": list(map(float, x0)),
        "state_ref": [list(map(float, goal))] * (N + 1),
        "control_ref": [[0.0] * nu] * N,
        "q": q,
        "r": r,
        "q_terminal": qf,
        "state_lower": state_lower,
        "state_upper": state_upper,
        "control_lower": control_lower,
        "control_upper": control_upper,
        "initial_guess": {"states": [list(map(float, x0))] * (N + 1), "controls": [[0.0] * nu] * N},
    }
    return c


def cases():
    car = {"kind": "bicycle", "wheelbase": 0.3}
    dyn = {"kind": "unicycle_dynamic"}
    steer = 0.5
    car_lo, car_hi = [-3.0, -3.0, -INF, -steer], [3.0, 3.0, INF, steer]
    car_ulo, car_uhi = [-0.6, -0.8], [0.6, 0.8]
    vmax, wmax = 0.6, math.pi / 4
    dyn_lo, dyn_hi = [-4.0, -4.0, -INF, -vmax, -wmax], [4.0, 4.0, INF, vmax, wmax]
    dyn_ulo, dyn_uhi = [-1.0, -2.0], [1.0, 2.0]
    yield case("bicycle_park", "Bicycle (wheelbase 0.3) parks from rest at the origin into the pose "
               "[1.5, 0.5, 0, 0] (T=0.1, N=40, Euler); |delta| <= 0.5, |v| <= 0.6, "
               "|delta_rate| <= 0.8, Q=diag(1,5,0.5,0.1), R=diag(0.05,0.05), Qf=diag(10,10,5,1).",
               car, 4, 2, [False, False, True, False], 0.1, 40, "euler",
               [0.0, 0.0, 0.0, 0.0], [1.5, 0.5, 0.0, 0.0], [1.0, 5.0, 0.5, 0.1], [0.05, 0.05],
               [10.0, 10.0, 5.0, 1.0], car_lo, car_hi, car_ulo, car_uhi)
    yield case("bicycle_park_rk4", "Bicycle (wheelbase 0.3) from [0.2, -0.4, 0.6, 0.1] to the pose "
               "[1.2, 0.4, 0, 0] (T=0.1, N=40, RK4); bounds and weights as bicycle_park.",
               car, 4, 2, [False, False, True, False], 0.1, 40, "rk4",
               [0.2, -0.4, 0.6, 0.1], [1.2, 0.4, 0.0, 0.0], [1.0, 5.0, 0.5, 0.1], [0.05, 0.05],
               [10.0, 10.0, 5.0, 1.0], car_lo, car_hi, car_ulo, car_uhi)
    yield case("unicycle_dynamic_goal", "Acceleration-level unicycle from rest at the origin to "
               "rest at [1.2, 0.6, 0, 0, 0] (T=0.1, N=40, Euler); |a| <= 1, |alpha| <= 2, |v| <= 0.6, "
               "|omega| <= pi/4, |px|,|py| <= 4, Q=diag(1,5,0.5,0.1,0.1), R=diag(0.05,0.05), "
               "Qf=diag(10,10,5,1,1).",
               dyn, 5, 2, [False, False, True, False, False], 0.1, 40, "euler",
               [0.0] * 5, [1.2, 0.6, 0.0, 0.0, 0.0], [1.0, 5.0, 0.5, 0.1, 0.1], [0.05, 0.05],
               [10.0, 10.0, 5.0, 1.0, 1.0], dyn_lo, dyn_hi, dyn_ulo, dyn_uhi)
    yield case("unicycle_dynamic_rk4", "Acceleration-level unicycle from [1, -1, 2.5, 0.3, -0.2] "
               "(moving) to rest at the origin (T=0.1, N=30, RK4); bounds and weights as "
               "unicycle_dynamic_goal.",
               dyn, 5, 2, [False, False, True, False, False], 0.1, 30, "rk4",
               [1.0, -1.0, 2.5, 0.3, -0.2], [0.0] * 5, [1.0, 5.0, 0.5, 0.1, 0.1], [0.05, 0.05],
               [10.0, 10.0, 5.0, 1.0, 1.0], dyn_lo, dyn_hi, dyn_ulo, dyn_uhi)


def _json_case(c: dict) -> dict:
    """Infinite bounds become null, as in the other reference files."""
    out = dict(c)
    for key in ("state_lower", "state_upper", "control_lower", "control_upper"):
        out[key] = g.jl(c[key])
    return out


def build(out_dir: Path, only, log):
    """Solve and write every case (or those named in ``only``); returns (written, failed)."""
    written, failed = [], []
    for c in cases():
        if only and c["name"] not in only:
            continue
        X, U, f, status, its = solve(c)
        if status != "Solve_Succeeded":
            failed.append(f"{c['name']}: {status} after {its} iterations")
            log(f"FAILED {failed[-1]}")
            continue
        obj = _json_case(c)
        obj["solution"] = {"states": g.jl(X), "controls": g.jl(U), "objective": f,
                           "status": status, "iterations": its}
        obj["casadi_version"] = ca.__version__
        obj["ipopt_tol"] = g.REF_TOL
        g.write_json(out_dir, c["name"], obj)
        written.append(c["name"])
        log(f"{c['name']}: {status}, {its} it, f = {f:.12g}")
    return written, failed


def check_dir(out_dir: Path, log) -> bool:
    """Re-evaluate objective, dynamics and bounds of every written file with plain numpy."""
    ok = True
    for path in sorted(out_dir.glob("*.json")):
        d = json.load(open(path))
        X = np.array(d["solution"]["states"])
        U = np.array(d["solution"]["controls"])
        N, nx = d["horizon"], d["nx"]
        lo = [g._bounds(d[k], s) for k, s in (("state_lower", -INF), ("state_upper", INF),
                                               ("control_lower", -INF), ("control_upper", INF))]
        dyn = max(np.abs(X[k + 1] - step(d["model"], X[k], U[k], d["dt"], d["integrator"], np)).max()
                  for k in range(N))
        bviol = max(0.0, float(np.max(lo[0] - X[1:])), float(np.max(X[1:] - lo[1])),
                    float(np.max(lo[2] - U)), float(np.max(U - lo[3])))

        def e(k):
            v = X[k] - np.array(d["state_ref"][k])
            return [g.np_wrap(v[i]) if d["angles"][i] else v[i] for i in range(nx)]
        f = sum(sum(d["q"][i] * e(k)[i] ** 2 for i in range(nx))
                + sum(d["r"][j] * (U[k][j] - d["control_ref"][k][j]) ** 2 for j in range(d["nu"]))
                for k in range(N))
        f += sum(d["q_terminal"][i] * e(N)[i] ** 2 for i in range(nx))
        fs = d["solution"]["objective"]
        fdiff = abs(f - fs) / max(1.0, abs(fs))
        x0 = float(np.abs(X[0] - np.array(d["x0"])).max())
        good = (fdiff < 1e-12 and dyn < 1e-12 and bviol <= 1e-12 and x0 < 1e-12
                and d["solution"]["status"] == "Solve_Succeeded")
        ok &= good
        log(f"{'ok  ' if good else 'BAD '} models/{path.name}: objective_diff={fdiff:.2e}, "
            f"dynamics={dyn:.2e}, bound_violation={bviol:.2e}, x0={x0:.2e}")
    return ok
