"""Periodic steady state by single shooting in crank angle (CVODES + Newton).

The second, independent method: the same crank-angle formulation as collocation,
but the cycle is integrated by CVODES (variable order BDF, error-controlled) and the
periodicity conditions z(4 pi) = z(0), t(4 pi) = T are solved by Newton's method with
CVODES forward sensitivities for the Jacobian.
"""

from __future__ import annotations

import time as _time

import casadi as ca
import numpy as np
import pandas as pd

from ..model import EngineModel
from .collocation import _z_scale
from .solution import CYCLE, OperatingPoint, PeriodicSolution

DEFAULT_SAMPLES = 720


class ShootingSolver:
    """Single-shooting solver for one model.

    Parameters
    ----------
    model
        Built engine model.
    n_samples
        Equally spaced crank angles over the cycle at which the solution is reported
        (periodic trapezoidal weights: spectrally accurate means and spectra).
    rtol, atol
        CVODES tolerances; ``tol`` the Newton tolerance on the periodicity defect.
    """

    method = "shooting"

    def __init__(self, model: EngineModel, n_samples: int = DEFAULT_SAMPLES,
                 rtol: float = 1e-10, atol: float = 1e-12, tol: float = 1e-8,
                 max_iter: int = 30):
        if n_samples < 8:
            raise ValueError(f"n_samples = {n_samples}: must be >= 8")
        self.model, self.n_samples, self.tol = model, n_samples, tol
        self.rtol, self.atol = rtol, atol
        theta = ca.SX.sym("theta")
        # z = (states without theta, time): phi, y, [x], omega, phi_dot, y_dot, [x_dot], t
        nz = model.n_x
        nm, iw = nz - 1, model.n_q - 1
        self._nm, self._iw = nm, iw
        z = ca.SX.sym("z", nz)
        pl = ca.SX.sym("pl", len(model.p0) + 1)  # parameters, load torque
        x = ca.vertcat(theta, z[:nm])
        xdot = model.dynamics(x, pl[:-1], ca.vertcat(pl[-1], 0))
        rhs = ca.vertcat(xdot[1:], 1) / z[iw]
        dae = {"t": theta, "x": z, "p": pl, "ode": rhs}
        opts = {"reltol": rtol, "abstol": atol, "max_num_steps": 100000}
        self._cycle = ca.integrator("cycle", "cvodes", dae, 0.0, CYCLE, opts)
        self.theta = np.linspace(0, CYCLE, n_samples, endpoint=False)
        self._grid = ca.integrator("grid", "cvodes", dae, 0.0, list(self.theta[1:]), opts)
        z0 = ca.MX.sym("z0", nm)
        unknown = ca.MX.sym("u")
        p = ca.MX.sym("p", len(model.p0))
        target = ca.MX.sym("target")
        self._modes = {}
        for mode in ("speed", "load"):
            load = unknown if mode == "speed" else target
            zf = self._cycle(x0=ca.vertcat(z0, 0), p=ca.vertcat(p, load))["xf"]
            scale = ca.DM(_z_scale(model)[:nm])
            if mode == "speed":
                w = ca.vertcat(z0, unknown)
                g = ca.vertcat((zf[:nm] - z0) / scale, (zf[nm] - target) / target)
            else:
                w = z0
                g = (zf[:nm] - z0) / scale
            rf = ca.rootfinder(f"shoot_{mode}", "newton",
                               {"x": w, "p": ca.vertcat(p, target), "g": g},
                               {"abstol": tol, "max_iter": max_iter,
                                "error_on_fail": False, "print_iteration": False})
            self._modes[mode] = (rf, ca.Function(f"defect_{mode}", [w, p, target], [g]))

    def initial_guess(self, op: OperatingPoint, p: np.ndarray) -> np.ndarray:
        from .collocation import CollocationSolver

        omega = op.speed_rad_s if op.is_speed else 300.0
        load = CollocationSolver._load_guess(self, p, omega) if op.is_speed else (
            op.load_torque_Nm)
        keys = self.model.param_keys
        phi0 = -load / (2 * p[keys.index("mounts.k")]
                        * (p[keys.index("mounts.spacing")] / 2) ** 2)
        z = [0.0] * self._nm
        z[0], z[self._iw] = phi0, omega
        return np.array(z + [load] if op.is_speed else z)

    def solve(self, op: OperatingPoint, params: np.ndarray | None = None,
              warm: PeriodicSolution | np.ndarray | None = None) -> PeriodicSolution:
        """Periodic steady state at ``op``; warm-started from ``warm`` if given."""
        p = self.model.p0 if params is None else np.asarray(params, float)
        mode = "speed" if op.is_speed else "load"
        rf, defect = self._modes[mode]
        target = CYCLE / op.speed_rad_s if op.is_speed else op.load_torque_Nm
        if warm is None:
            w0 = self.initial_guess(op, p)
        elif isinstance(warm, PeriodicSolution):
            z0 = warm.states[0, 1:]
            w0 = np.concatenate([z0, [warm.load_torque]]) if op.is_speed else z0
        else:
            w0 = np.asarray(warm, float)
        t0 = _time.perf_counter()
        try:
            w = np.array(rf(w0, np.concatenate([p, [target]]))).ravel()
            stats = rf.stats()
            res = float(np.max(np.abs(np.array(defect(w, p, target)))))
        except RuntimeError as err:  # the integrator itself failed
            w, stats, res = w0 * np.nan, {"return_status": str(err).splitlines()[-1]}, np.inf
        elapsed = _time.perf_counter() - t0
        # Converged means the scaled periodicity defect is below tol; CVODES' own
        # error (rtol) bounds how far below that Newton can push it.
        ok = bool(np.isfinite(res) and res <= self.tol)
        msg = "converged" if ok else (
            f"Newton stopped: {stats.get('return_status', 'failure')}, defect {res:.2e}")
        load = w[self._nm] if op.is_speed else op.load_torque_Nm
        return self._package(w[:self._nm], p, load, op, ok, msg, stats.get("iter_count", -1),
                             res, elapsed, w)

    def _package(self, z0, p, load, op, ok, msg, iters, res, elapsed, w):
        n = self.n_samples
        if np.all(np.isfinite(z0)):
            try:
                Z = np.array(self._grid(x0=np.concatenate([z0, [0.0]]),
                                        p=np.concatenate([p, [load]]))["xf"]).T
                Z = np.vstack([np.concatenate([z0, [0.0]]), Z])
                period = float(np.array(self._cycle(
                    x0=np.concatenate([z0, [0.0]]),
                    p=np.concatenate([p, [load]]))["xf"])[self._nm, 0])
            except RuntimeError as err:
                Z, period = np.full((n, self._nm + 1), np.nan), np.nan
                ok, msg = False, f"integration failed: {str(err).splitlines()[-1]}"
        else:
            Z, period = np.full((n, self._nm + 1), np.nan), np.nan
        states = np.column_stack([self.theta, Z[:, :self._nm]])
        if np.all(np.isfinite(states)):
            outs = np.array(self.model.outputs.map(n)(
                states.T, p, np.vstack([np.full(n, load), np.zeros(n)]))).T
        else:
            outs = np.full((n, len(self.model.output_names)), np.nan)
        return PeriodicSolution(
            converged=ok, message=msg, method=self.method, operating_point=op,
            theta=self.theta, weights=np.full(n, CYCLE / n), states=states,
            outputs=pd.DataFrame(outs, columns=self.model.output_names), time=Z[:, -1],
            period=period, load_torque=float(load), params=p, iterations=int(iters),
            residual=res, solve_time=elapsed, raw=w,
            settings={"n_samples": n, "rtol": self.rtol, "atol": self.atol, "tol": self.tol})
