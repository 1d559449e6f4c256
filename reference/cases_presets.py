"""CasADi + IPOPT closed loops and MHE windows for the built-in presets beyond the seed.

For each preset ``car`` (bicycle, obstacle, three landmarks and a compass), ``landmarks``
(unicycle, three range-bearing beacons), ``dynamic`` (acceleration-level unicycle, two
landmarks and a compass) and ``pendulum`` (cart pendulum, model and sensor written as
equations) this script reads the preset's own TOML file
(``crates/recede/src/scenario/presets/<name>.toml``), rebuilds its MPC and MHE in CasADi,
and replays the closed loop with a recorded noise table, solving every step's MPC and MHE
with IPOPT at tol 1e-12 (``bound_relax_factor`` 0). It writes
``crates/recede/tests/data/reference/presets/<name>.json`` (trajectories, statuses and a few
MHE windows with their problem data) and ``<name>_noise.csv`` (the noise, in recede's noise
CSV format), read by ``crates/recede/tests/presets_reference.rs``.

Loop (the rules of recede's closed loop, ``sim/closed_loop.rs``)::

    x_true_0 = x_est_0 = start; y_0 = h(x_true_0) noise-free, the MHE's first measurement.
    step i = 0, 1, ...: stop before it if |x_est_i - goal| <= goal_tolerance (angle states
    wrapped) or i == the step limit. u_cmd_i = U_0 of the MPC from x_est_i; u_app_i = u_cmd_i +
    actuator noise row i; x_true_{i+1} = F(x_true_i, u_app_i) (the preset's integrator);
    y_{i+1} = h(x_true_{i+1}) + sensor noise row i, then the MHE over the newest window of at
    most N_MHE controls gives x_est_{i+1} = its last state, each angle state moved by the
    multiple of 2 pi that puts it nearest the prediction F(x_est_i, u_cmd_i) (the window is
    invariant to a full turn of an angle, so its solution may land on any branch: the
    estimate stays continuous; the MHE's own solution, warm start and arrival mean are left
    as solved). MHE guesses: the first solve from the estimates at the window's times (the
    newest one repeated) with the planar position where the first range-bearing landmark
    whose bearing counts places the robot; later solves from the previous solution shifted
    and extended by the model with the newest commanded control. A later solve that fails
    is retried once from the first kind of guess (recede's warm-started interior point can
    stall where IPOPT does not; IPOPT never needs the retry here). Start-up "seed": while
    i + 1 < N_MHE the measurement is noise-free and x_est_{i+1} = x_true_{i+1}, no solve.
    Start-up "growing": the window grows from y_0 and carries the arrival cost
    |x_0 - mean|^2_diag(P) with P from prior_std; mean = start, and once the window slides
    the mean becomes the previous solution's estimate of the new first state.

MPC (as ``cases_models.py`` plus obstacles)::

    min sum_{k<N} q.e_k^2 + r.(U_k - u_goal)^2 + qf.e_N^2 + rho sum E,  e = X - goal (angles wrapped)
    s.t. X_0 = x_est, X_{k+1} = F(X_k, U_k), state bounds on X_1..X_N, control bounds,
         clearance^2 - |p_k - c|^2 <= E_kj, E >= 0 for k = 0..N and every obstacle

Its guesses: the first solve from X = x0 repeated, U = 0 (or, where ``OVERRIDES`` gives
``mpc_first_controls``, from those controls rolled out from x0); later solves from the
previous solution shifted by one (the last stage repeated).

The obstacle rows are elastic with recede's default path penalty rho = 1e4 (an exact
penalty: when the constrained problem is feasible with multipliers below rho, E = 0 and
the solution is the constrained one).

MHE (``ocp/estimation``, weights by the preset's ``weighting``)::

    min  |wrap(X_0 - mean)|^2_P + sum_k sum_i V_i mask_ki ey_ki^2 + sum_{k<M} W.(u_cmd_k - U_k)^2
    s.t. X_{k+1} = F(X_k, U_k), MHE state bounds on every X_k, MHE control bounds on every U_k

with angle outputs wrapped and a bearing masked when its measured range is below 0.01 m.

Where a preset's own file is not a well-posed reference its change is listed in
``OVERRIDES`` and recorded in the JSON (the Rust test applies the same change).
"""

from __future__ import annotations

import csv
import json
import math
import tomllib

import casadi as ca
import numpy as np

import generate as g

PRESET_DIR = g.REPO_ROOT / "crates" / "recede" / "src" / "scenario" / "presets"
NAMES = ("car", "landmarks", "dynamic", "pendulum")
NOISE_SEED = 2026
RHO = 1e4  # recede's SolverSettings::path_penalty default
FLOOR = 1e-10  # dual infeasibility accepted at Search_Direction_Becomes_Too_Small
MASK_RANGE = 1e-2  # RangeBearing::mask_range default

# Changes to the preset files for a well-posed reference (each with its reason).
OVERRIDES = {
    "dynamic": {
        "start": [0.3, 0.2, 0.0, 0.0, 0.0],
        "why": "the preset starts at rest on the landmark at the origin, where the range "
               "|p| has no derivative: the first MHE windows minimise at that cusp. The "
               "reference starts 0.36 m off it.",
    },
    "pendulum": {
        "mpc_first_controls": [-80.0, -3.27356, 51.2703, 16.4944, 28.9287, 80.0, 80.0, 36.4678,
                               -80.0, -80.0, -80.0, -80.0, -74.9991, 80.0, 80.0, 36.0668,
                               -0.0945, -7.0981, -4.1809, -1.0293],
        "why": "the swing-up MPC is nonconvex and its first solve starts cold (X = x0 "
               "repeated, U = 0), where several local optima compete: IPOPT's cold start ends "
               "at objective 9.1156e4, recede's at 8.6071e4, and others exist (4.48e4 from "
               "another guess). Which one a cold start finds is the algorithm's, not the "
               "problem's. The reference's first MPC starts instead from these controls "
               "(recede's first plan, rounded to 6 digits) rolled out from x0; IPOPT "
               "converges from them to a KKT point (recorded as first_plan, with IPOPT's own "
               "cold-start objective), which the Rust test compares with recede's first plan. "
               "Every later solve is IPOPT's own, warm-started as in the loop rules.",
    },
}

# Extra MHE windows written as single-problem cases: the step where recede's closed loop of
# `dynamic` leaves IPOPT's (its estimate after this solve differs by 6e-4; IPOPT reaches the
# same optimum from 8 perturbed guesses), so that the window is tested on its own.
EXTRA_WINDOWS = {"dynamic": (39,)}

# Window lengths (number of controls) and steps after which an MHE window is also written
# as a single-problem case: the first solve, the first full window, and one further on.
WINDOW_CASES = 3


def wrap(e):
    return ca.atan2(ca.sin(e), ca.cos(e))


def np_wrap(e):
    return math.atan2(math.sin(e), math.cos(e))


class Preset:
    """A preset's model, sensors and settings, evaluated with CasADi or numpy."""

    def __init__(self, name: str):
        with open(PRESET_DIR / f"{name}.toml", "rb") as fh:
            s = tomllib.load(fh)
        self.name = name
        self.over = OVERRIDES.get(name, {})
        self.s = s
        self.dt = float(s["dt"])
        self.integrator = s["integrator"]
        self.start = [float(v) for v in self.over.get("start", s["start"])]
        self.goal = [float(v) for v in s["goal"]]
        self.goal_control = [float(v) for v in s["goal_control"]]
        self.tol = float(s["goal_tolerance"])
        self.limit = int(round(s["duration"] / self.dt))
        model = s.get("model", {"kind": "unicycle"})
        self.model = model
        kind = model["kind"]
        if kind == "unicycle":
            self.nx, self.nu, self.angles, self.controls = 3, 2, [False, False, True], ["v", "omega"]
        elif kind == "bicycle":
            self.nx, self.nu, self.angles = 4, 2, [False, False, True, False]
            self.controls = ["v", "delta_rate"]
        elif kind == "unicycle_dynamic":
            self.nx, self.nu, self.angles = 5, 2, [False, False, True, False, False]
            self.controls = ["a", "alpha"]
        elif kind == "equations":
            self.nx, self.nu = len(model["states"]), len(model["controls"])
            self.angles = [n in model.get("angles", []) for n in model["states"]]
            self.controls = list(model["controls"])
        else:
            raise ValueError(kind)
        self.pose = model["kind"] != "equations"  # the built-in models' [px, py, theta, ...]
        self.sensors = s.get("sensors") or [{"kind": "range_bearing", "landmarks": [[0.0, 0.0]],
                                             "std": s["noise"]["sensor_std"]}]
        self.mpc = s["mpc"]
        self.est = s["estimator"]
        weight = {"inverse_std": lambda v: 1.0 / v,
                  "inverse_covariance": lambda v: 1.0 / (v * v)}[self.est["weighting"]]
        self.sensor_std = []
        self.output_angles = []
        self.noise_names = []
        for sen in self.sensors:
            k = sen["kind"]
            if k == "range_bearing":
                many = len(sen["landmarks"]) > 1
                for li, _ in enumerate(sen["landmarks"]):
                    self.sensor_std += list(sen["std"])
                    self.output_angles += [False, True]
                    sfx = f"_{li}" if many else ""
                    self.noise_names += [f"dr{sfx}", f"dalpha{sfx}"]
            elif k == "heading":
                self.sensor_std.append(float(sen["std"]))
                self.output_angles.append(True)
                self.noise_names.append("dheading")
            elif k == "equations":
                self.sensor_std += list(sen["std"])
                self.output_angles += list(sen["angles"])
                self.noise_names += [f"d{n}" for n in sen["names"]]
            else:
                raise ValueError(k)
        self.ny = len(self.sensor_std)
        self.V = [weight(v) for v in self.sensor_std]
        self.W = [weight(v) for v in s["noise"]["actuator_std"]]
        self.P = [weight(v) for v in self.est["prior_std"]]
        self.obstacles = [{"x": o["x"], "y": o["y"],
                           "clearance": (s["robot_diameter"] + o["diameter"]) / 2}
                          for o in s.get("obstacles", [])]

    # --- model and sensors (lib = ca or np) --------------------------------------------

    def rhs(self, x, u, lib):
        kind = self.model["kind"]
        if kind == "unicycle":
            return [u[0] * lib.cos(x[2]), u[0] * lib.sin(x[2]), u[1]]
        if kind == "bicycle":
            L = self.model["wheelbase"]
            return [u[0] * lib.cos(x[2]), u[0] * lib.sin(x[2]), u[0] * lib.tan(x[3]) / L, u[1]]
        if kind == "unicycle_dynamic":
            return [x[3] * lib.cos(x[2]), x[3] * lib.sin(x[2]), x[4], u[0], u[1]]
        env = self._env(x, u, lib)
        return [eval(e.replace("^", "**"), {"__builtins__": {}}, env) for e in self.model["rhs"]]

    def _env(self, x, u, lib):
        m = self.model
        env = {"sin": lib.sin, "cos": lib.cos, "tan": lib.tan, "sqrt": lib.sqrt,
               "exp": lib.exp}
        env.update({k: float(v) for k, v in m.get("parameters", {}).items()})
        env.update({n: x[i] for i, n in enumerate(m["states"])})
        env.update({n: u[i] for i, n in enumerate(m["controls"])})
        return env

    def step(self, x, u, lib):
        cat = ca.vertcat if lib is ca else (lambda *a: np.array(a, dtype=float))

        def f(xx):
            return cat(*self.rhs(xx, u, lib))
        if self.integrator == "euler":
            return x + self.dt * f(x)
        k1 = f(x)
        k2 = f(x + self.dt / 2 * k1)
        k3 = f(x + self.dt / 2 * k2)
        k4 = f(x + self.dt * k3)
        return x + self.dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def measure(self, x, lib):
        """h(x); ``lib`` = np gives the simulated reading (a compass reads a wrapped angle)."""
        out = []
        for sen in self.sensors:
            k = sen["kind"]
            if k == "range_bearing":
                for lx, ly in sen["landmarks"]:
                    dx, dy = x[0] - lx, x[1] - ly
                    out += [lib.sqrt(dx * dx + dy * dy),
                            (ca.atan2 if lib is ca else math.atan2)(dy, dx)]
            elif k == "heading":
                out.append(x[2] if lib is ca else np_wrap(x[2]))
            else:
                env = self._env(x, [0.0] * self.nu, lib)
                out += [eval(e.replace("^", "**"), {"__builtins__": {}}, env)
                        for e in sen["outputs"]]
        return out

    def informative(self, y):
        mask, i = [], 0
        for sen in self.sensors:
            if sen["kind"] == "range_bearing":
                for _ in sen["landmarks"]:
                    mask += [1.0, 1.0 if y[i] >= MASK_RANGE else 0.0]
                    i += 2
            elif sen["kind"] == "heading":
                mask.append(1.0)
                i += 1
            else:
                mask += [1.0] * len(sen["outputs"])
                i += len(sen["outputs"])
        return mask

    def position_hint(self, y, mask):
        """Where the first range-bearing landmark whose bearing counts places the robot."""
        i = 0
        for sen in self.sensors:
            if sen["kind"] != "range_bearing":
                i += 1 if sen["kind"] == "heading" else len(sen["outputs"])
                continue
            for lx, ly in sen["landmarks"]:
                if mask[i + 1]:
                    return [lx + y[i] * math.cos(y[i + 1]), ly + y[i] * math.sin(y[i + 1])]
                i += 2
        return None

    def distance(self, a, b):
        d = [np_wrap(a[i] - b[i]) if self.angles[i] else a[i] - b[i] for i in range(self.nx)]
        return math.sqrt(sum(v * v for v in d))


def _bounds(v):
    return [float(x) for x in v]


class Mpc:
    """The preset's MPC as a parametric NLP in x0; warm-started by shifting."""

    def __init__(self, p: Preset):
        self.p = p
        nx, nu, N = p.nx, p.nu, p.mpc["horizon"]
        self.N = N
        no = len(p.obstacles)
        X = ca.SX.sym("X", nx, N + 1)
        U = ca.SX.sym("U", nu, N)
        E = ca.SX.sym("E", no, N + 1)
        x0 = ca.SX.sym("x0", nx)
        q, r, qf = p.mpc["state_weight"], p.mpc["control_weight"], p.mpc["terminal_weight"]

        def err(k):
            return [wrap(X[i, k] - p.goal[i]) if p.angles[i] else X[i, k] - p.goal[i]
                    for i in range(nx)]
        f = 0
        for k in range(N):
            e = err(k)
            f += sum(q[i] * e[i] ** 2 for i in range(nx))
            f += sum(r[j] * (U[j, k] - p.goal_control[j]) ** 2 for j in range(nu))
        eN = err(N)
        f += sum(qf[i] * eN[i] ** 2 for i in range(nx))
        if no:
            f += RHO * ca.sum1(ca.vec(E))
        cons, lbg, ubg = [X[:, 0] - x0], [0.0] * nx, [0.0] * nx
        for k in range(N + 1):
            for j, ob in enumerate(p.obstacles):
                d2 = (X[0, k] - ob["x"]) ** 2 + (X[1, k] - ob["y"]) ** 2
                cons.append(ob["clearance"] ** 2 - d2 - E[j, k])
                lbg.append(-math.inf)
                ubg.append(0.0)
            if k < N:
                cons.append(X[:, k + 1] - p.step(X[:, k], U[:, k], ca))
                lbg += [0.0] * nx
                ubg += [0.0] * nx
        lbx, ubx = [], []
        slo, sup = _bounds(p.mpc["state_lower"]), _bounds(p.mpc["state_upper"])
        for k in range(N + 1):
            lbx += [-math.inf] * nx if k == 0 else slo
            ubx += [math.inf] * nx if k == 0 else sup
        lbx += _bounds(p.mpc["control_lower"]) * N
        ubx += _bounds(p.mpc["control_upper"]) * N
        lbx += [0.0] * (no * (N + 1))
        ubx += [math.inf] * (no * (N + 1))
        w = ca.vertcat(ca.vec(X), ca.vec(U), ca.vec(E))
        self.bounds = dict(lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        self.solver = ca.nlpsol("mpc", "ipopt", {"x": w, "f": f, "g": ca.vertcat(*cons), "p": x0},
                                g.ipopt_options(g.REF_TOL))
        self.X = self.U = None
        self.no = no

    def solve(self, x0, first_controls=None):
        p, N = self.p, self.N
        if self.X is None and first_controls is not None:  # OVERRIDES' first plan
            U = np.asarray(first_controls, dtype=float).reshape(N, p.nu)
            X = [np.asarray(x0, dtype=float)]
            for k in range(N):
                X.append(p.step(X[-1], U[k], np))
            X = np.array(X)
        elif self.X is None:
            X = np.tile(np.asarray(x0, dtype=float), (N + 1, 1))
            U = np.zeros((N, p.nu))
        else:
            X = np.vstack([self.X[1:], self.X[-1:]])
            U = np.vstack([self.U[1:], self.U[-1:]])
        E = np.zeros((self.no, N + 1))
        w0 = np.concatenate([X.ravel(), U.ravel(), E.T.ravel()])
        sol = self.solver(x0=w0, p=x0, **self.bounds)
        z = np.asarray(sol["x"].full()).ravel()
        nX = p.nx * (N + 1)
        self.X = z[:nX].reshape(N + 1, p.nx)
        self.U = z[nX:nX + p.nu * N].reshape(N, p.nu)
        out = _stats(self.solver)
        out["objective"] = float(sol["f"])
        return out


def _stats(solver):
    st = solver.stats()
    its = st.get("iterations", {})
    status = str(st.get("return_status"))
    inf = [float(its["inf_pr"][-1]), float(its["inf_du"][-1])] if its.get("inf_pr") else [0.0, 0.0]
    # As for the seed loop: IPOPT may stop at the round-off floor of large weights (the
    # pendulum's 1/std^2 reach 1e6: dual infeasibility ~1e-11). Accepted at FLOOR and recorded.
    ok = status == "Solve_Succeeded" or (
        status == "Search_Direction_Becomes_Too_Small" and inf[0] <= 10 * g.REF_TOL
        and inf[1] <= FLOOR)
    return {"status": status, "iterations": int(st.get("iter_count", -1)),
            "final_infeasibility": inf, "converged": ok}


class Mhe:
    """The preset's MHE: one parametric NLP per window length (the window grows)."""

    def __init__(self, p: Preset):
        self.p = p
        self.solvers = {}

    def _solver(self, n):
        if n in self.solvers:
            return self.solvers[n]
        p = self.p
        nx, nu, ny = p.nx, p.nu, p.ny
        X = ca.SX.sym("X", nx, n + 1)
        U = ca.SX.sym("U", nu, n)
        Y = ca.SX.sym("Y", ny, n + 1)
        MASK = ca.SX.sym("MASK", ny, n + 1)
        UM = ca.SX.sym("UM", nu, n)
        XBAR = ca.SX.sym("XBAR", nx)
        PW = ca.SX.sym("PW", nx)
        f = 0
        for i in range(nx):
            d = X[i, 0] - XBAR[i]
            f += PW[i] * (wrap(d) if p.angles[i] else d) ** 2
        for k in range(n + 1):
            h = p.measure(X[:, k], ca)
            for i in range(ny):
                e = Y[i, k] - h[i]
                f += p.V[i] * MASK[i, k] * (wrap(e) if p.output_angles[i] else e) ** 2
        for k in range(n):
            f += sum(p.W[j] * (UM[j, k] - U[j, k]) ** 2 for j in range(nu))
        cons = [X[:, k + 1] - p.step(X[:, k], U[:, k], ca) for k in range(n)]
        lbx = _bounds(p.est["state_lower"]) * (n + 1) + _bounds(p.est["control_lower"]) * n
        ubx = _bounds(p.est["state_upper"]) * (n + 1) + _bounds(p.est["control_upper"]) * n
        par = ca.vertcat(ca.vec(Y), ca.vec(MASK), ca.vec(UM), XBAR, PW)
        solver = ca.nlpsol("mhe", "ipopt",
                           {"x": ca.vertcat(ca.vec(X), ca.vec(U)), "f": f,
                            "g": ca.vertcat(*cons), "p": par},
                           g.ipopt_options(g.REF_TOL))
        self.solvers[n] = (solver, dict(lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0))
        return self.solvers[n]

    def solve(self, ys, masks, us, arrival, Xg, Ug):
        p, n = self.p, len(us)
        solver, bounds = self._solver(n)
        xbar, pw = arrival if arrival is not None else ([0.0] * p.nx, [0.0] * p.nx)
        par = np.concatenate([np.asarray(ys, float).ravel(), np.asarray(masks, float).ravel(),
                              np.asarray(us, float).ravel(), xbar, pw])
        # CasADi's vec is column-major: a (rows x cols) matrix symbol takes column k = stage k,
        # which is the row-major ravel of the stage-by-row arrays used here.
        w0 = np.concatenate([np.asarray(Xg, float).ravel(), np.asarray(Ug, float).ravel()])
        sol = solver(x0=w0, p=par, **bounds)
        z = np.asarray(sol["x"].full()).ravel()
        X = z[:p.nx * (n + 1)].reshape(n + 1, p.nx)
        U = z[p.nx * (n + 1):].reshape(n, p.nu)
        out = _stats(solver)
        out["objective"] = float(sol["f"])
        return X, U, out


def make_noise(p: Preset, seed=NOISE_SEED):
    rng = np.random.default_rng(seed)
    std = list(p.s["noise"]["actuator_std"]) + p.sensor_std
    return rng.normal(0.0, std, size=(p.limit, len(std)))


def write_noise(path, p: Preset, noise):
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as fh:
        fh.write(",".join(["step"] + [f"d{c}" for c in p.controls] + p.noise_names) + "\n")
        for i, row in enumerate(noise):
            fh.write(f"{i}," + ",".join("%.17g" % v for v in row) + "\n")
    tmp.replace(path)


def read_noise(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))[1:]
    return np.array([[float(v) for v in r[1:]] for r in rows])


def run(p: Preset, noise, log, window_steps=()):
    """The closed loop (module docstring); returns the JSON object."""
    mpc, mhe = Mpc(p), Mhe(p)
    M = p.est["horizon"]
    growing = p.est["startup"] == "growing"
    known = 0 if growing else M
    truth = np.array(p.start, dtype=float)
    est = truth.copy()
    ys = [p.measure(truth, np)]
    masks = [p.informative(ys[0])]
    us = []
    truth_est = [list(p.start)]  # the estimates at the window's times (first-guess data)
    arrival = (list(p.start), list(p.P)) if growing else None
    prev = None  # previous MHE solution (X, U)
    rec = {k: [] for k in ("x_true", "x_est", "u_cmd", "mpc", "mhe")}
    windows = []
    rec["x_true"].append(truth.tolist())
    rec["x_est"].append(est.tolist())
    i = 0
    first_plan = None
    while i < p.limit and p.distance(est, p.goal) > p.tol:
        first = p.over.get("mpc_first_controls") if i == 0 else None
        st = mpc.solve(est, first)
        if not st["converged"]:
            raise g.CaseFailed(f"{p.name}: MPC at step {i}: {st['status']}")
        if first is not None:
            cold = Mpc(p)
            cold_st = cold.solve(est)
            first_plan = {"states": mpc.X.tolist(), "controls": mpc.U.tolist(),
                          "objective": st["objective"],
                          "cold_start_objective": cold_st["objective"] if cold_st["converged"]
                          else None}
        rec["mpc"].append(st)
        u = mpc.U[0].copy()
        rec["u_cmd"].append(u.tolist())
        ua = u + noise[i, :p.nu]
        truth = p.step(truth, ua, np)
        yc = p.measure(truth, np)
        noisy = i + 1 >= known
        y = [yc[j] + (noise[i, p.nu + j] if noisy else 0.0) for j in range(p.ny)]
        ys.append(y)
        masks.append(p.informative(y))
        us.append(u)
        slid = len(us) > M
        if slid:
            ys.pop(0)
            masks.pop(0)
            us.pop(0)
            truth_est.pop(0)
            if arrival is not None and prev is not None:
                arrival = (prev[0][1].tolist(), arrival[1])
        if not noisy:
            est = truth.copy()
            truth_est.append(est.tolist())
            rec["mhe"].append(None)
        else:
            n = len(us)

            def measured_guess():  # the estimates so far, the previous one repeated
                Xm = np.array(truth_est + [truth_est[-1]], dtype=float)
                for k in range(n + 1):  # the planar position from the measurements
                    hint = p.position_hint(ys[k], masks[k]) if p.pose else None
                    if hint is not None:
                        Xm[k, 0:2] = hint
                return Xm, np.array(us, dtype=float)
            if prev is None:
                Xg, Ug = measured_guess()
            else:
                Xp, Up = prev
                if slid:
                    Xp, Up = Xp[1:], Up[1:]
                Xg = np.vstack([Xp, p.step(Xp[-1], u, np)])
                Ug = np.vstack([Up, u[None, :]])
            X, U, st = mhe.solve(ys, masks, us, arrival, Xg, Ug)
            if not st["converged"] and prev is not None:  # the loop's one cold retry
                log(f"{p.name}: MHE at step {i}: {st['status']}, retried from the measurements")
                Xg, Ug = measured_guess()
                X, U, st = mhe.solve(ys, masks, us, arrival, Xg, Ug)
            if not st["converged"]:
                raise g.CaseFailed(f"{p.name}: MHE at step {i}: {st['status']}")
            rec["mhe"].append({k: st[k] for k in ("status", "iterations", "final_infeasibility")})
            if i in window_steps or (len(windows) < WINDOW_CASES and (
                    prev is None or (slid and len(windows) == 1)
                    or (len(windows) == 2 and i >= 3 * M))):
                windows.append({
                    "step": i, "measurements": [list(map(float, v)) for v in ys],
                    "masks": [[bool(m) for m in v] for v in masks],
                    "controls": [list(map(float, v)) for v in us],
                    "arrival": None if arrival is None else {"mean": arrival[0],
                                                             "weight": arrival[1]},
                    "initial_guess": {"states": Xg.tolist(), "controls": Ug.tolist()},
                    "solution": {"states": X.tolist(), "controls": U.tolist(),
                                 "objective": st["objective"], "status": st["status"]},
                })
            prev = (X, U)
            est = g.unwrap_to(X[-1], p.step(est, u, np), p.angles)
            truth_est.append(est.tolist())
        rec["x_true"].append(truth.tolist())
        rec["x_est"].append(est.tolist())
        i += 1
    d = p.distance(est, p.goal)
    log(f"preset {p.name}: {i} steps, final distance {d:.4g} (tolerance {p.tol}), "
        f"{len(windows)} MHE windows recorded")
    return {
        "name": p.name,
        "kind": "preset_closed_loop",
        "description": f"Closed loop of the preset {p.name!r} replayed with the noise in "
                       f"{p.name}_noise.csv (numpy default_rng({NOISE_SEED}), the preset's std), "
                       "every MPC and MHE solved by IPOPT at tol 1e-12; see reference/cases_presets.py.",
        "overrides": {k: v for k, v in p.over.items()},
        "start": p.start,
        "steps": i,
        "reached_goal": d <= p.tol,
        "noise_file": f"{p.name}_noise.csv",
        "x_true": rec["x_true"],
        "x_est": rec["x_est"],
        "u_cmd": rec["u_cmd"],
        "mpc": [{k: s[k] for k in ("status", "iterations", "final_infeasibility")}
                for s in rec["mpc"]],
        "mhe": rec["mhe"],
        "mhe_windows": windows,
        **({"first_plan": first_plan} if first_plan is not None else {}),
        "casadi_version": ca.__version__,
        "ipopt_tol": g.REF_TOL,
    }


def build(out_dir, only, log, written, failed):
    """Writes ``preset_<name>`` (or those of them named in ``only``)."""
    for name in NAMES:
        case = f"preset_{name}"
        if only and case not in only:
            continue
        p = Preset(name)
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / f"{name}_noise.csv"
        write_noise(path, p, make_noise(p))
        try:
            obj = run(p, read_noise(path), log, EXTRA_WINDOWS.get(name, ()))  # as Rust reads
        except g.CaseFailed as exc:
            failed.append(str(exc))
            log(f"FAILED {exc}")
            continue
        g.write_json(out_dir, name, obj)
        written.append(case)


def check_dir(out_dir, log) -> bool:
    """Re-simulates each file's ground truth from its u_cmd and noise (numpy) and checks the
    stop rule, and the windows' solutions and a pinned first plan against their dynamics."""
    ok = True
    for name in NAMES:
        path = out_dir / f"{name}.json"
        if not path.exists():
            continue
        d = json.load(open(path))
        p = Preset(name)
        noise = read_noise(out_dir / d["noise_file"])
        xt, uc, xe = np.array(d["x_true"]), np.array(d["u_cmd"]), d["x_est"]
        replay = max((np.abs(xt[i + 1] - p.step(xt[i], uc[i] + noise[i, :p.nu], np)).max()
                      for i in range(d["steps"])), default=0.0)
        stop = (p.distance(xe[-1], p.goal) <= p.tol or d["steps"] == p.limit) and all(
            p.distance(x, p.goal) > p.tol for x in xe[:-1])
        dyn = max(np.abs(np.array(w["solution"]["states"][k + 1]) - p.step(
            np.array(w["solution"]["states"][k]), np.array(w["solution"]["controls"][k]), np)).max()
            for w in d["mhe_windows"] for k in range(len(w["controls"])))
        fp = d.get("first_plan")
        if fp is not None:  # the pinned first plan: from the start, along the dynamics
            fx, fu = np.array(fp["states"]), np.array(fp["controls"])
            dyn = max([dyn, np.abs(fx[0] - np.array(p.start)).max()] + [
                np.abs(fx[k + 1] - p.step(fx[k], fu[k], np)).max() for k in range(len(fu))])
        good = replay == 0.0 and stop and dyn < 1e-12 and d["start"] == p.start
        ok &= good
        log(f"{'ok  ' if good else 'BAD '} presets/{name}.json: replay={replay:.2e}, "
            f"stop_rule_ok={stop}, window_dynamics={dyn:.2e}")
    return ok


if __name__ == "__main__":
    import sys
    build(g.DEFAULT_OUT / "presets", set(sys.argv[1:]) or None,
          lambda m: print(m, file=sys.stderr, flush=True), [], [])
