"""Periodic steady state by direct collocation in crank angle.

With the crank angle as independent variable (d/dt = theta_dot d/dtheta) the period
in theta is fixed at 4 pi. Unknowns: the states other than theta, z = (phi, y,
theta_dot, phi_dot, y_dot) (with ``model.lateral`` also x and x_dot, in the model's
state order), and the time t at the mesh and collocation points of ``n_intervals`` equal intervals
(Radau or Legendre points of ``degree``) plus the load torque (speed given) -- the
cycle time T = integral dtheta / theta_dot is fixed by the target speed. Equations:
collocation, continuity, periodicity z(4 pi) = z(0) and the speed condition. Solved
by a sparse Newton method (CasADi rootfinder, CSparse LU). Built once per model and
reused for any parameter values and warm starts.
"""

from __future__ import annotations

import time as _time

import casadi as ca
import numpy as np
import pandas as pd

from ..model import EngineModel
from .solution import CYCLE, OperatingPoint, PeriodicSolution

DEFAULT_INTERVALS = 60
DEFAULT_DEGREE = 4
DEFAULT_SCHEME = "legendre"
#: Gauss-Legendre points per interval at which solutions are reported.
DEFAULT_SAMPLES_PER_INTERVAL = 8


class CollocationSolver:
    """Collocation solver for one model, mesh and scheme.

    Parameters
    ----------
    model
        Built engine model.
    n_intervals, degree, scheme
        Mesh of equal intervals over 4 pi, collocation polynomial degree, point set
        ("radau" or "legendre"). Defaults from the convergence study in
        docs/periodic.md.
    tol
        Newton stopping tolerance on the scaled residual (max-norm).
    samples_per_interval
        Solutions are reported at this many Gauss-Legendre points per interval,
        states and outputs interpolated by the interval polynomials from their values
        at the interval's nodes (start and collocation points). Max/min metrics are
        taken over these points and means integrated with their Gauss weights, here
        and in the optimiser alike.
    """

    method = "collocation"

    def __init__(self, model: EngineModel, n_intervals: int = DEFAULT_INTERVALS,
                 degree: int = DEFAULT_DEGREE, scheme: str = DEFAULT_SCHEME,
                 tol: float = 1e-10, max_iter: int = 50,
                 samples_per_interval: int = DEFAULT_SAMPLES_PER_INTERVAL):
        if n_intervals < 4:
            raise ValueError(f"n_intervals = {n_intervals}: must be >= 4")
        if not 1 <= degree <= 9:
            raise ValueError(f"degree = {degree}: must be in 1..9")
        if scheme not in ("radau", "legendre"):
            raise ValueError(f"scheme = {scheme!r}: must be 'radau' or 'legendre'")
        self.model, self.N, self.d, self.scheme = model, n_intervals, degree, scheme
        self.tol, self.max_iter = tol, max_iter
        if samples_per_interval < 1:
            raise ValueError(f"samples_per_interval = {samples_per_interval}: must be >= 1")
        tau = ca.collocation_points(degree, scheme)
        C, D, B = (np.array(m) for m in ca.collocation_coeff(tau))
        self.tau = np.array(tau)
        self.h = CYCLE / n_intervals
        # z = (states without theta, time t): time is the last row, crank speed row
        # n_q - 1; the model's state order is kept.
        nz, N, d = model.n_x, n_intervals, degree
        self.nz, self._iw = nz, model.n_q - 1
        nm = nz - 1  # mechanical rows of z
        # Unknown layout: per interval [z_k (start), z_k1..z_kd], then M_Q (or T).
        self.n_per = nz * (d + 1)
        self.n_w = self.n_per * N + 1
        w = ca.MX.sym("w", self.n_w)
        p = ca.MX.sym("p", len(model.p0))
        target = ca.MX.sym("target")  # speed mode: T_cycle; load mode: M_Q
        self._w, self._p, self._target = w, p, target
        Z = ca.reshape(w[:-1], nz, (d + 1) * N)  # columns: state samples
        self.theta_nodes = np.concatenate(
            [self.h * (k + np.concatenate([[0.0], self.tau])) for k in range(N)])
        col_idx = np.array([k * (d + 1) + 1 + j for k in range(N) for j in range(d)])
        theta_col = self.theta_nodes[col_idx]
        self.col_idx = col_idx
        # Quadrature weights in theta at the collocation points.
        self.col_weights = np.tile(B.ravel() * self.h, N)
        Zc = Z[:, col_idx.tolist()]
        # Linear parts of the equations as two constant sparse matrices acting on Z:
        # collocation (Z @ Mc) and continuity/periodicity (Z @ Md).
        rows_c, cols_c, vals_c, rows_d, cols_d, vals_d = [], [], [], [], [], []
        for k in range(N):
            for r in range(d + 1):
                for j in range(d):
                    rows_c.append(k * (d + 1) + r)
                    cols_c.append(k * d + j)
                    vals_c.append(C[r, j])
                rows_d.append(k * (d + 1) + r)
                cols_d.append(k)
                vals_d.append(D[r, 0])
            rows_d.append(((k + 1) % N) * (d + 1))
            cols_d.append(k)
            vals_d.append(-1.0)
        Mc = _triplet(rows_c, cols_c, vals_c, (d + 1) * N, d * N)
        Md = _triplet(rows_d, cols_d, vals_d, (d + 1) * N, N)
        fmap = model.dynamics.map(N * d, "serial")
        unknown = w[-1]
        inv_scale = 1.0 / self._scales(model)
        self._modes: dict[str, tuple[ca.Function, ca.Function]] = {}
        self._g: dict[str, ca.MX] = {}
        for mode in ("speed", "load"):
            load = unknown if mode == "speed" else target
            X = ca.vertcat(ca.DM(theta_col).T, Zc[:nm, :])
            U = ca.vertcat(ca.repmat(load, 1, N * d), ca.DM.zeros(1, N * d))
            xdot = fmap(X, ca.repmat(p, 1, N * d), U)
            omega = Zc[self._iw, :]
            # Time is the last row of z (dt/dtheta = 1/omega): keeps the Jacobian banded.
            dz = ca.vertcat(xdot[1:, :], ca.DM.ones(1, N * d)) / ca.repmat(omega, nz, 1)
            col = (Z @ Mc - self.h * dz) * ca.repmat(inv_scale, 1, N * d)
            # Periodic in the mechanical states; time runs from 0 to T.
            period = target if mode == "speed" else unknown
            wrap = ca.DM.zeros(nz, N)
            wrap[nm, N - 1] = 1.0
            cont = (Z @ Md - period * wrap) * ca.repmat(inv_scale, 1, N)
            g = ca.vertcat(ca.vec(col), ca.vec(cont), Z[nm, 0] / self._time_scale)
            self._g[mode] = g
        # Reporting samples: Gauss-Legendre points of each interval, values obtained
        # from those at the interval's nodes by the interval's Lagrange polynomial.
        m = samples_per_interval
        gl, glw = np.polynomial.legendre.leggauss(m)
        tau_s, w_s = (gl + 1) / 2, glw / 2
        node_tau = np.concatenate([[0.0], self.tau])
        L = np.zeros((d + 1, m))
        for r in range(d + 1):
            basis = np.ones(m)
            for q in range(d + 1):
                if q != r:
                    basis *= (tau_s - node_tau[q]) / (node_tau[r] - node_tau[q])
            L[r] = basis
        rows, cols, vals = [], [], []
        for k in range(N):
            for r in range(d + 1):
                for j in range(m):
                    rows.append(k * (d + 1) + r)
                    cols.append(k * m + j)
                    vals.append(L[r, j])
        self.interp = _triplet(rows, cols, vals, (d + 1) * N, m * N)
        self._interp_np = np.array(ca.densify(self.interp)) if (d + 1) * N * m * N < 4e7 \
            else None
        self.sample_theta = np.concatenate([self.h * (k + tau_s) for k in range(N)])
        self.sample_weights = np.tile(w_s * self.h, N)
        # Node states as functions of the unknowns (for NLPs using this transcription).
        self.nodes_function = ca.Function(
            "nodes", [w], [ca.vertcat(ca.DM(self.theta_nodes).T, Z[:nm, :]), Z[nm, :], w[-1]],
            ["w"], ["x", "t", "last"])

    def to_samples(self, node_values: np.ndarray) -> np.ndarray:
        """Values at the reporting samples from values at the nodes (rows = nodes)."""
        if self._interp_np is not None:
            return self._interp_np.T @ node_values
        return np.array(ca.mtimes(self.interp.T, ca.DM(node_values)))

    def mode(self, mode: str) -> tuple[ca.Function, ca.Function]:
        """(Newton rootfinder, residual Function) of a mode, built on first use."""
        if mode not in self._modes:
            w, p, target = self._w, self._p, self._target
            g = self._g[mode]
            rf = ca.rootfinder(f"periodic_{mode}", "newton",
                               {"x": w, "p": ca.vertcat(p, target), "g": g},
                               {"linear_solver": "csparse", "abstol": self.tol,
                                "max_iter": self.max_iter, "error_on_fail": False,
                                "print_iteration": False})
            self._modes[mode] = (rf, ca.Function(f"residual_{mode}", [w, p, target], [g]))
        return self._modes[mode]

    def residual(self, mode: str = "speed") -> ca.Function:
        """``g(w, p, target)``: the scaled collocation equations (zero at a solution).

        ``target`` is the cycle time T (speed mode) or the load torque (load mode).
        """
        if mode not in self._modes:
            return ca.Function(f"residual_{mode}", [self._w, self._p, self._target],
                               [self._g[mode]])
        return self._modes[mode][1]

    def variable_scale(self) -> np.ndarray:
        """Typical magnitude of each unknown (for scaling NLP variables to order one)."""
        z = _z_scale(self.model)
        return np.concatenate([np.tile(z, (self.d + 1) * self.N), [30.0]])

    @staticmethod
    def _scales(model: EngineModel) -> ca.DM:
        """Residual scaling so Newton's tolerance means the same for every state."""
        return ca.DM(_z_scale(model)) / 300.0

    _time_scale = 0.04 / 300.0

    # -- guesses ---------------------------------------------------------------------
    def initial_guess(self, op: OperatingPoint, p: np.ndarray) -> np.ndarray:
        """Constant speed, block at its static position under the load."""
        omega = op.speed_rad_s if op.is_speed else 300.0
        load = self._load_guess(p, omega) if op.is_speed else op.load_torque_Nm
        keys = self.model.param_keys
        k = p[keys.index("mounts.k")]
        D = p[keys.index("mounts.spacing")]
        phi0 = -load / (2 * k * (D / 2) ** 2)
        z = np.zeros(self.nz)
        z[0], z[self._iw] = phi0, omega
        w = np.tile(z, (self.d + 1) * self.N)
        w[self.nz - 1::self.nz] = self.theta_nodes / omega
        last = load if op.is_speed else CYCLE / omega
        return np.concatenate([w, [last]])

    def _load_guess(self, p: np.ndarray, omega: float) -> float:
        """Mean gas torque minus mean friction torque at constant speed (N m)."""
        th = np.linspace(0, CYCLE, 721)[:-1]
        X = np.zeros((self.model.n_x, th.size))
        X[0], X[self.model.n_q] = th, omega
        Y = np.array(self.model.outputs.map(th.size)(X, p, np.zeros((2, th.size))))
        names = self.model.output_names
        gas = Y[names.index("gas_torque_Nm")].mean()
        friction = Y[names.index("friction_power_W")].mean() / omega
        return float(gas - friction)

    # -- solve -----------------------------------------------------------------------
    def solve(self, op: OperatingPoint, params: np.ndarray | None = None,
              warm: PeriodicSolution | np.ndarray | None = None) -> PeriodicSolution:
        """Periodic steady state at ``op``; warm-started from ``warm`` if given."""
        p = self.model.p0 if params is None else np.asarray(params, float)
        mode = "speed" if op.is_speed else "load"
        rf, resf = self.mode(mode)
        target = CYCLE / op.speed_rad_s if op.is_speed else op.load_torque_Nm
        if warm is None:
            w0 = self.initial_guess(op, p)
        else:
            w0 = np.array(warm.raw if isinstance(warm, PeriodicSolution) else warm, float)
            if w0.shape != (self.n_w,):
                raise ValueError("warm start: from a solver with a different mesh")
            if isinstance(warm, PeriodicSolution) and warm.operating_point.is_speed != (
                    op.is_speed):
                w0 = w0.copy()
                w0[-1] = warm.period if not op.is_speed else warm.load_torque
        t0 = _time.perf_counter()
        w = np.array(rf(w0, np.concatenate([p, [target]]))).ravel()
        elapsed = _time.perf_counter() - t0
        stats = rf.stats()
        res = float(np.max(np.abs(np.array(resf(w, p, target)))))
        ok = bool(stats.get("success", False)) and np.all(np.isfinite(w)) and res < 1e3 * (
            self.tol)
        omega = w[:-1].reshape(-1, self.nz)[:, self._iw]
        if ok and np.any(omega <= 0):
            ok, msg = False, "crank speed reached zero or reversed within the cycle"
        else:
            # CasADi's Newton also stops early, with an empty status, once its step is
            # below abstolStep (1e-12): the iteration stalled, max_iter was not reached.
            status = stats.get("return_status") or (
                "no convergence within max_iter"
                if stats.get("iter_count", 0) >= self.max_iter
                else "stalled: Newton step below 1e-12")
            msg = "converged" if ok else (
                f"Newton stopped ({status}) with scaled residual {res:.2e} > tolerance "
                f"{self.tol:.0e}")
        return self._package(w, p, op, ok, msg, stats.get("iter_count", -1), res, elapsed)

    def _package(self, w, p, op, ok, msg, iters, res, elapsed) -> PeriodicSolution:
        Z = w[:-1].reshape(-1, self.nz)  # rows: all nodes (starts and collocation points)
        node_states = np.column_stack([self.theta_nodes, Z[:, :-1]])
        if op.is_speed:
            load, period = w[-1], CYCLE / op.speed_rad_s
        else:
            load, period = op.load_torque_Nm, w[-1]
        weights = self.sample_weights
        theta = self.sample_theta
        n = theta.size
        with np.errstate(all="ignore"):
            states = self.to_samples(node_states)
            states[:, 0] = theta
            t = self.to_samples(Z[:, -1:])[:, 0]
            # Outputs evaluated at each interpolated sample state, so that every row
            # of the table is consistent with its own state.
            if getattr(self, "_outputs_map", None) is None:
                self._outputs_map = self.model.outputs.map(n)  # built once, reused
            outs = np.array(self._outputs_map(
                states.T, p, np.vstack([np.full(n, load), np.zeros(n)])
            )).T if np.all(np.isfinite(states)) else np.full(
                (n, len(self.model.output_names)), np.nan)
        outputs = pd.DataFrame(outs, columns=self.model.output_names)
        return PeriodicSolution(
            converged=ok, message=msg, method=self.method, operating_point=op,
            theta=theta, weights=weights, states=states, outputs=outputs, time=t,
            period=float(period), load_torque=float(load), params=p, iterations=int(iters),
            residual=res, solve_time=elapsed, raw=w,
            settings={"n_intervals": self.N, "degree": self.d, "scheme": self.scheme,
                      "tol": self.tol, "samples_per_interval": len(theta) // self.N})


def _z_scale(model: EngineModel) -> np.ndarray:
    """Typical magnitudes of z = (phi, y, [x], theta_dot, phi_dot, y_dot, [x_dot], t)."""
    lat = [1e-4] if model.lateral else []
    return np.array([1e-3, 1e-4, *lat, 300.0, 0.1, 0.01, *([0.01] if lat else []), 0.04])


def _triplet(rows: list, cols: list, vals: list, n_rows: int, n_cols: int) -> ca.DM:
    """Sparse DM from triplets, summing duplicates."""
    dense = np.zeros((n_rows, n_cols))
    np.add.at(dense, (rows, cols), vals)
    return ca.sparsify(ca.DM(dense))
