"""CasADi + IPOPT references for the MHE forms beyond the seed's (see crates/recede/src/ocp/
estimation/mod.rs for the formulation and the weight convention |r|^2_W = r' W r):

* ``mhe/mhe_dense_arrival``: the unicycle with range-bearing, controls as process noise, a
  dense arrival weight (inverse of a full covariance), inverse-covariance weights.
* ``mhe/mhe_additive``: the 2A -> B reactor (exact discrete map, y = pA + pB), additive
  process noise x+ = F(x) + w with a dense weight inv(Q), x >= 0, a poor prior.
* ``mhe/mhe_huber``: the unicycle window with two outliers and the pseudo-Huber loss
  rho(z) = 2 d^2 (sqrt(1 + z / d^2) - 1), z = V_i r_i^2, on both channels.

Every case is one NLP over X_0..X_M and the process-noise inputs V_0..V_{M-1}, solved by IPOPT
at tol 1e-12 (bound_relax_factor 0). Files go to ``<out>/mhe/`` (outside generate.py's
``--check``, which knows only the seed formats).  Registered from generate.py's build_cases.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

K_REACTOR = 0.16
DT = 0.1


def reactor_step(x, _u):
    pa = x[0] / (1 + 2 * K_REACTOR * DT * x[0])
    return ca.vertcat(pa, x[1] + (x[0] - pa) / 2)


def np_reactor_step(x):
    pa = x[0] / (1 + 2 * K_REACTOR * DT * x[0])
    return np.array([pa, x[1] + (x[0] - pa) / 2])


def range_bearing(x):
    return [ca.sqrt(x[0] ** 2 + x[1] ** 2), ca.atan2(x[1], x[0])]


def solve(g, *, nx, nv, step, measure, out_angles, state_angles, form, y, mask, um, V, W,
          mean, Wa, losses, xlo, xhi, vlo, vhi):
    """Builds and solves one MHE NLP; returns (X0 guess, V0 guess, X, Vd, f, status)."""
    M = len(y) - 1
    X = ca.SX.sym("X", nx, M + 1)
    Vd = ca.SX.sym("V", nv, M)
    d = X[:, 0] - ca.DM(mean)
    d = ca.vertcat(*[g.wrap(d[i]) if state_angles[i] else d[i] for i in range(nx)])
    f = ca.mtimes([d.T, ca.DM(Wa), d])
    for k in range(M + 1):
        h = measure(X[:, k])
        for i in range(len(h)):
            if not mask[k][i] or V[i] == 0.0:
                continue
            r = y[k][i] - h[i]
            if out_angles[i]:
                r = g.wrap(r)
            z = V[i] * r ** 2
            if losses[i] is None:
                f += z
            else:
                d2 = losses[i] ** 2
                f += 2 * d2 * (ca.sqrt(1 + z / d2) - 1)
    cons = []
    for k in range(M):
        c = ca.DM(um[k]) if form == "actuator" else ca.DM.zeros(nv)
        e = Vd[:, k] - c
        f += ca.mtimes([e.T, ca.DM(W), e])
        if form == "actuator":
            nxt = step(X[:, k], Vd[:, k])
        else:
            nxt = step(X[:, k], um[k]) + Vd[:, k]
        cons.append(X[:, k + 1] - nxt)
    w = ca.vertcat(ca.vec(X), ca.vec(Vd))
    nlp = {"x": w, "f": f, "g": ca.vertcat(*cons)}
    solver = ca.nlpsol("mhe", "ipopt", nlp, g.ipopt_options(g.REF_TOL))
    # Initial guess: the model rolled out from the prior mean with the nominal inputs.
    Xg = np.zeros((M + 1, nx))
    Vg = np.zeros((M, nv))
    Xg[0] = mean
    for k in range(M):
        Vg[k] = um[k] if form == "actuator" else np.zeros(nv)
        Xg[k + 1] = np.array(ca.DM(ca.Function("s", [X], [step(X[:, 0], Vg[k] if form == "actuator" else um[k])])(
            np.tile(Xg[k], (M + 1, 1)).T))).ravel()
    Xg = np.clip(Xg, np.array(xlo) + 1e-3, np.array(xhi) - 1e-3)
    lbx = np.concatenate([np.tile(xlo, M + 1), np.tile(vlo, M)])
    ubx = np.concatenate([np.tile(xhi, M + 1), np.tile(vhi, M)])
    x0 = np.concatenate([Xg.ravel(), Vg.ravel()])
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=0, ubg=0)
    status = solver.stats()["return_status"]
    wv = np.array(sol["x"]).ravel()
    Xs = wv[: nx * (M + 1)].reshape(M + 1, nx)
    Vs = wv[nx * (M + 1):].reshape(M, nv)
    return Xg, Vg, Xs, Vs, float(sol["f"]), status


def case(g, name, description, model, form, y, mask, um, V, W, mean, Wa, losses, xlo, xhi,
         vlo, vhi):
    if model == "unicycle":
        nx, nv = 3, (2 if form == "actuator" else 3)
        step = lambda x, u: g.discrete_map(x, u, DT, "euler")
        measure, out_angles, state_angles = range_bearing, [False, True], [False, False, True]
    else:
        nx, nv = 2, 2
        step = reactor_step
        measure = lambda x: [x[0] + x[1]]
        out_angles, state_angles = [False], [False, False]
    Xg, Vg, X, Vs, f, status = solve(
        g, nx=nx, nv=nv, step=step, measure=measure, out_angles=out_angles,
        state_angles=state_angles, form=form, y=y, mask=mask, um=um, V=V, W=W, mean=mean,
        Wa=Wa, losses=losses, xlo=xlo, xhi=xhi, vlo=vlo, vhi=vhi)
    if status != "Solve_Succeeded":
        raise g.CaseFailed(f"{name}: {status}")

    class Res:
        pass

    res = Res()
    res.status, res.iterations, res.f = status, 0, f
    obj = {
        "name": name, "kind": "mhe_form", "description": description, "model": model,
        "form": form, "dt": DT, "integrator": "euler",
        "measurements": g.jl(y), "masks": [[bool(v) for v in m] for m in mask],
        "controls": [list(map(float, u)) for u in um],
        "measurement_weight": g.jl(V), "input_weight": g.jl(W),
        "arrival": {"mean": g.jl(mean), "weight": g.jl(Wa)},
        "losses": [None if d is None else float(d) for d in losses],
        "state_lower": g.jl(xlo), "state_upper": g.jl(xhi),
        "control_lower": g.jl(vlo), "control_upper": g.jl(vhi),
        "initial_guess": {"states": g.jl(Xg), "controls": g.jl(Vg)},
        "solution": {"states": g.jl(X), "controls": g.jl(Vs), "objective": f,
                     "status": status},
        "casadi_version": ca.__version__, "ipopt_tol": g.REF_TOL,
    }
    return obj, res


def unicycle_window(M=10, seed=3):
    """A unicycle driven by smooth commanded controls with actuator and sensor noise."""
    rng = np.random.default_rng(seed)
    act, sens = np.array([0.01, 0.02]), np.array([0.01, 0.02])
    x = np.array([0.8, 0.3, 0.4])
    xs, ys, um = [x.copy()], [], []
    for k in range(M):
        ys.append(range_bearing_np(x) + rng.normal(0, sens))
        u = np.array([0.3 + 0.1 * math.sin(0.5 * k), 0.3 * math.cos(0.3 * k)])
        um.append(u)
        x = x + DT * np.array([(u[0] + rng.normal(0, act[0])) * math.cos(x[2]),
                               (u[0] + rng.normal(0, act[0])) * math.sin(x[2]), 0.0])
        x[2] += DT * (u[1] + rng.normal(0, act[1]))
        xs.append(x.copy())
    ys.append(range_bearing_np(x) + rng.normal(0, sens))
    return np.array(xs), np.array(ys), np.array(um), act, sens


def range_bearing_np(x):
    return np.array([math.hypot(x[0], x[1]), math.atan2(x[1], x[0])])


def build(emit, g, out_dir):
    (out_dir / "mhe").mkdir(parents=True, exist_ok=True)
    inf = math.inf
    xs, ys, um, act, sens = unicycle_window()
    V = list(1 / sens ** 2)
    W = np.diag(1 / act ** 2)
    cov = np.array([[0.01, 0.004, 0.001], [0.004, 0.02, -0.002], [0.001, -0.002, 0.05]])
    mean = xs[0] + np.array([0.05, -0.04, 0.03])
    full = [[True, True]] * len(ys)
    ulo, uhi = [-0.6, -math.pi / 4], [0.6, math.pi / 4]
    emit("mhe/mhe_dense_arrival", lambda: case(
        g, "mhe_dense_arrival",
        "Unicycle (Euler, dt 0.1) with range-bearing from the origin, M = 10, controls as "
        "process noise W = diag(1/[0.01, 0.02]^2), V = diag(1/[0.01, 0.02]^2), dense arrival "
        "weight inv(cov) with a full 3x3 cov, mean = truth_0 + [0.05, -0.04, 0.03].",
        "unicycle", "actuator", ys, full, um, V, W, mean, np.linalg.inv(cov),
        [None, None], [-inf, -inf, -inf], [inf, inf, inf], ulo, uhi))

    yo = ys.copy()
    yo[4, 0] += 0.5
    yo[7, 1] += 0.4
    emit("mhe/mhe_huber", lambda: case(
        g, "mhe_huber",
        "The mhe_dense_arrival window with two outliers (range of y_4 +0.5 m, bearing of y_7 "
        "+0.4 rad), a diagonal arrival weight 1/[0.01, 0.01, 0.05] and the pseudo-Huber loss "
        "with delta = 2 (standardised units) on both channels.",
        "unicycle", "actuator", yo, full, um, V, W, mean, np.diag(1 / np.array([0.01, 0.01, 0.05])),
        [2.0, 2.0], [-inf, -inf, -inf], [inf, inf, inf], ulo, uhi))

    rng = np.random.default_rng(5)
    q = np.array([[1e-4, 2e-5], [2e-5, 5e-5]])
    x = np.array([3.0, 1.0])
    yr, ur = [], []
    for k in range(11):
        yr.append([x[0] + x[1] + rng.normal(0, 0.1)])
        if k < 10:
            ur.append([])
            x = np_reactor_step(x) + rng.multivariate_normal(np.zeros(2), q)
    emit("mhe/mhe_additive", lambda: case(
        g, "mhe_additive",
        "Haseltine & Rawlings reactor (2A -> B, k = 0.16, exact discrete map, dt 0.1), "
        "y = pA + pB with V = 1/0.01, additive process noise with dense weight inv(Q), "
        "Q = [[1e-4, 2e-5], [2e-5, 5e-5]], x >= 0, poor prior [0.1, 4.5] with weight I/36, "
        "M = 10 from the true start [3, 1].",
        "reactor", "additive", yr, [[True]] * 11, ur, [100.0], np.linalg.inv(q),
        np.array([0.1, 4.5]), np.eye(2) / 36.0, [None], [0.0, 0.0], [inf, inf],
        [-inf, -inf], [inf, inf]))
