"""CasADi + IPOPT references for the MHE forms beyond the seed's (see crates/recede/src/ocp/
estimation/mod.rs for the formulation and the weight convention |r|^2_W = r' W r):

* ``mhe/mhe_dense_arrival``: the unicycle with range-bearing, controls as process noise, a
  dense arrival weight (inverse of a full covariance), inverse-covariance weights.
* ``mhe/mhe_additive``: the 2A -> B reactor (exact discrete map, y = pA + pB), additive
  process noise x+ = F(x) + w with a dense weight inv(Q), x >= 0, a poor prior.
* ``mhe/mhe_huber``: the unicycle window with two outliers and the pseudo-Huber loss
  rho(z) = 2 d^2 (sqrt(1 + z / d^2) - 1), z = V_i r_i^2, on both channels.
* ``mhe/mhe_smoothing``: the smoothing update of the arrival cost (Rao, Rawlings & Mayne
  2003) over one slide: the mhe_dense_arrival window solved by IPOPT, the prior on its second
  state computed densely from that solution (below, ``smoothing_prior``), and the next window
  (one measurement later) solved by IPOPT with that prior.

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


# The dense prior on x_0 that the unicycle windows share, and its offset from the truth.
PRIOR_COV = np.array([[0.01, 0.004, 0.001], [0.004, 0.02, -0.002], [0.001, -0.002, 0.05]])
PRIOR_OFFSET = np.array([0.05, -0.04, 0.03])


def unicycle_setup(M=10):
    """The unicycle window of `unicycle_window` with its weights: V and W the inverse
    variances of the sensor and actuator noise, the prior mean the truth's first state
    moved by PRIOR_OFFSET, its covariance PRIOR_COV."""
    xs, ys, um, act, sens = unicycle_window(M)
    return xs, ys, um, act, 1 / sens ** 2, np.diag(1 / act ** 2), xs[0] + PRIOR_OFFSET


def range_bearing_np(x):
    return np.array([math.hypot(x[0], x[1]), math.atan2(x[1], x[0])])


def unicycle_jacobians(x, v):
    """A = dF/dx and B = dF/dv of the Euler unicycle at (x, v)."""
    c, s = math.cos(x[2]), math.sin(x[2])
    a = np.eye(3)
    a[0, 2] = -DT * v[0] * s
    a[1, 2] = DT * v[0] * c
    b = DT * np.array([[c, 0.0], [s, 0.0], [0.0, 1.0]])
    return a, b


def range_bearing_linearization(x, y, V):
    """H' V H and H' V (y - h(x)) of the range-bearing measurement y at x (bearing wrapped)."""
    r2 = x[0] ** 2 + x[1] ** 2
    r = math.sqrt(r2)
    h = np.array([[x[0] / r, x[1] / r, 0.0], [-x[1] / r2, x[0] / r2, 0.0]])
    e = np.asarray(y) - range_bearing_np(x)
    e[1] = math.atan2(math.sin(e[1]), math.cos(e[1]))
    vm = np.diag(V)
    return h.T @ vm @ h, h.T @ vm @ e


def smoothing_prior(X, Vs, y, um, V, W, Wa, act):
    """The smoothing prior on the second state of a window solved at (X, Vs), written out
    densely rather than by recursion.

    The covariance is the EKF step of the window's prior linearised at the solution: the
    first measurement absorbed, then predicted, P1 = A P+ A' + B Q B'. The mean is the
    smoothed estimate X_1 less P1 eta, with (Lambda, eta) the quadratic
    d' Lambda d - 2 eta' d in d = x_1 - X_1 that the measurements y_1..y_M and the process
    noise between them give after every other deviation is minimised out: the dynamics
    linearised at the solution, d_{j+1} = A_j d_j + B_j e_j with e_j = v_j - Vs_j, every
    deviation a linear map of z = [d_1, e_1 .. e_{M-1}], then a Schur complement on z.
    """
    M = len(y) - 1
    info0, _ = range_bearing_linearization(X[0], y[0], V)
    a0, b0 = unicycle_jacobians(X[0], Vs[0])
    p1 = a0 @ np.linalg.inv(Wa + info0) @ a0.T + b0 @ np.diag(act ** 2) @ b0.T
    n = 3 + 2 * (M - 1)
    Q = np.zeros((n, n))
    g = np.zeros(n)
    T = np.zeros((3, n))
    T[:, :3] = np.eye(3)
    for j in range(1, M + 1):
        info, b = range_bearing_linearization(X[j], y[j], V)
        Q += T.T @ info @ T
        g += T.T @ b
        if j < M:
            cols = slice(3 + 2 * (j - 1), 3 + 2 * j)
            # (e_j + d_j)' W (e_j + d_j) with d_j = Vs_j - um_j.
            d = Vs[j] - um[j]
            Q[cols, cols] += W
            g[cols] -= W @ d
            a, bj = unicycle_jacobians(X[j], Vs[j])
            E = np.zeros((2, n))
            E[:, cols] = np.eye(2)
            T = a @ T + bj @ E
    qaa, qae, qee = Q[:3, :3], Q[:3, 3:], Q[3:, 3:]
    lam = qaa - qae @ np.linalg.solve(qee, qae.T)
    eta = g[:3] - qae @ np.linalg.solve(qee, g[3:])
    return X[1] - p1 @ eta, np.linalg.inv(p1), lam, eta


def smoothing_case(g):
    _, ys, um, act, V, W, mean = unicycle_setup(M=11)
    cov = PRIOR_COV
    Wa = np.linalg.inv(cov)
    inf = math.inf
    common = dict(nx=3, nv=2, step=lambda x, u: g.discrete_map(x, u, DT, "euler"),
                  measure=range_bearing, out_angles=[False, True],
                  state_angles=[False, False, True], form="actuator", V=list(V), W=W,
                  losses=[None, None], xlo=[-inf] * 3, xhi=[inf] * 3, vlo=[-inf] * 2,
                  vhi=[inf] * 2)
    full = [[True, True]] * 11
    _, _, X1, V1, f1, s1 = solve(g, y=ys[:11], mask=full, um=um[:10], mean=mean, Wa=Wa,
                                 **common)
    prior_mean, prior_weight, lam, eta = smoothing_prior(X1, V1, ys[:11], um[:10], V, W, Wa,
                                                         act)
    Xg, Vg, X2, V2, f2, s2 = solve(g, y=ys[1:], mask=full, um=um[1:], mean=prior_mean,
                                   Wa=prior_weight, **common)
    for name, status in (("first window", s1), ("second window", s2)):
        if status != "Solve_Succeeded":
            raise g.CaseFailed(f"mhe_smoothing {name}: {status}")

    class Res:
        pass

    res = Res()
    res.status, res.iterations, res.f = s2, 0, f2
    obj = {
        "name": "mhe_smoothing", "kind": "mhe_smoothing",
        "description": (
            "The mhe_dense_arrival window (unicycle, Euler, dt 0.1, range-bearing from the "
            "origin, W = diag(1/[0.01, 0.02]^2), V = diag(1/[0.01, 0.02]^2), dense prior "
            "inv(cov) on x_0, no bounds) and one more measurement: `first` is the window "
            "y_0..y_10 solved by IPOPT; `smoothing_prior` the prior on x_1 from that solution "
            "(covariance: the EKF step of the prior along the solution; mean: the smoothed x_1 "
            "less P eta, (Lambda, eta) the information of y_1..y_10 and the process noise "
            "between them about x_1, by a dense Schur complement of the problem linearised at "
            "the solution); `second` the window y_1..y_11 with that prior, solved by IPOPT."),
        "dt": DT, "integrator": "euler",
        "measurements": g.jl(ys), "controls": g.jl(um),
        "measurement_weight": g.jl(V), "input_weight": g.jl(W),
        "arrival": {"mean": g.jl(mean), "covariance": g.jl(cov)},
        "first": {"states": g.jl(X1), "controls": g.jl(V1), "objective": f1, "status": s1},
        "smoothing_prior": {"mean": g.jl(prior_mean), "weight": g.jl(prior_weight),
                            "lambda": g.jl(lam), "eta": g.jl(eta)},
        "second": {"states": g.jl(X2), "controls": g.jl(V2), "objective": f2, "status": s2},
        "casadi_version": ca.__version__, "ipopt_tol": g.REF_TOL,
    }
    return obj, res


def build(emit, g, out_dir):
    (out_dir / "mhe").mkdir(parents=True, exist_ok=True)
    inf = math.inf
    _, ys, um, _, V, W, mean = unicycle_setup()
    V = list(V)
    cov = PRIOR_COV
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

    emit("mhe/mhe_smoothing", lambda: smoothing_case(g))
