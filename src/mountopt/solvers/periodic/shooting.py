"""Periodic steady state by single shooting in crank angle (CVODES + Newton).

The second, independent method: the same crank-angle formulation as collocation,
but the cycle is integrated by CVODES (variable order BDF, error-controlled) and the
periodicity conditions z(4 pi) = z(0), t(4 pi) = T are solved by Newton's method with
CVODES forward sensitivities for the Jacobian.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mountopt.errors import MountoptInputError
from mountopt.model import EngineModel
from mountopt.solvers.periodic.base import PeriodicSolver, SolveStep
from mountopt.solvers.periodic.solution import CYCLE, OperatingPoint, PeriodicSolution

DEFAULT_SAMPLES = 720


class ShootingSolver(PeriodicSolver):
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
                 rtol: float = 1e-11, atol: float = 1e-13, tol: float = 1e-8,
                 max_iter: int = 30):
        if not (isinstance(n_samples, int | np.integer) and n_samples >= 8):
            raise MountoptInputError(f"n_samples = {n_samples}: an integer >= 8")
        for name, v in (("rtol", rtol), ("atol", atol), ("tol", tol)):
            if not (np.isfinite(v) and v > 0):
                raise MountoptInputError(f"{name} = {v}: a finite number > 0")
        if not (isinstance(max_iter, int | np.integer) and max_iter >= 1):
            raise MountoptInputError(f"max_iter = {max_iter}: an integer >= 1")
        super().__init__(model)
        self.n_samples, self.tol = int(n_samples), float(tol)
        self.rtol, self.atol, self.max_iter = float(rtol), float(atol), int(max_iter)
        theta = ca.SX.sym("theta")
        # z = (states after theta, time), the layout of the base class.
        nz, nm, iw = self.nz, self.time_row, self.speed_row
        self._nm = nm
        z = ca.SX.sym("z", nz)
        pl = ca.SX.sym("pl", len(model.p0) + 1)  # parameters, load torque
        x = ca.vertcat(theta, z[:nm])
        nu = model.dynamics.size1_in(2)
        xdot = model.dynamics(x, pl[:-1], ca.vertcat(pl[-1], ca.SX.zeros(nu - 1)))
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
        scale = ca.DM(self.z_scale[:nm])
        for mode in ("speed", "load"):
            load = unknown if mode == "speed" else target
            zf = self._cycle(x0=ca.vertcat(z0, 0), p=ca.vertcat(p, load))["xf"]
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

    @property
    def settings(self) -> dict:
        return {"n_samples": self.n_samples, "rtol": self.rtol, "atol": self.atol,
                "tol": self.tol}

    def initial_guess(self, op: OperatingPoint, p: np.ndarray) -> np.ndarray:
        """z at theta = 0 without time (block static under the load, constant speed),
        then the load torque in speed mode."""
        z, load, _ = self.guess(op, p)
        return np.concatenate([z[:self._nm], [load]]) if op.is_speed else z[:self._nm]

    def warm_start(self, warm, op: OperatingPoint) -> np.ndarray:
        """A previous solution's state at theta = 0 (and its load, speed given), or
        the raw unknowns of this mode."""
        if isinstance(warm, PeriodicSolution):
            z0 = warm.states[0, 1:]
            return np.concatenate([z0, [warm.load_torque]]) if op.is_speed else z0
        return np.asarray(warm, float)

    def _iterate(self, op: OperatingPoint, p: np.ndarray, mode: str, w0: np.ndarray,
                 warm) -> SolveStep:
        rf, defect = self._modes[mode]
        target = CYCLE / op.speed_rad_s if op.is_speed else op.load_torque_Nm
        details: dict = {"residual": np.inf, "tol": self.tol, "max_iter": self.max_iter}
        try:
            w = np.array(rf(w0, np.concatenate([p, [target]]))).ravel()
            stats = rf.stats()
            with np.errstate(all="ignore"):
                res = float(np.max(np.abs(np.array(defect(w, p, target)))))
            details["residual"] = res
            iters = int(stats.get("iter_count", -1))
            # Converged means the scaled periodicity defect is below tol; CVODES' own
            # error (rtol) bounds how far below that Newton can push it.
            if np.isfinite(res) and res <= self.tol:
                status = "converged"
            elif stats.get("return_status"):
                status, details["detail"] = "newton_failed", stats["return_status"]
            elif iters >= self.max_iter:
                status = "max_iter"
            else:
                status, details["detail"] = "stalled", "its step fell below 1e-12"
        except RuntimeError as err:  # the integrator itself failed
            w, res, iters = w0 * np.nan, np.inf, -1
            status, details = "integration_failed", {"detail": str(err).splitlines()[-1]}
        return SolveStep(w, status, details, iters, res)

    def _result(self, op: OperatingPoint, p: np.ndarray, step: SolveStep,
                outputs: list[str] | None) -> PeriodicSolution:
        w = step.w
        load = w[self._nm] if op.is_speed else op.load_torque_Nm
        return self._package(w[:self._nm], p, load, op, step.status, step.details,
                             step.iterations, step.residual, step.elapsed, w, outputs)

    def _package(self, z0, p, load, op, status, details, iters, res, elapsed, w,
                 outputs=None):
        n = self.n_samples
        Z, period = np.full((n, self._nm + 1), np.nan), np.nan
        if np.all(np.isfinite(z0)) and np.isfinite(load):
            x0, pl = np.concatenate([z0, [0.0]]), np.concatenate([p, [load]])
            try:
                Z = np.vstack([x0, np.array(self._grid(x0=x0, p=pl)["xf"]).T])
                period = float(np.array(self._cycle(x0=x0, p=pl)["xf"])[self._nm, 0])
            except RuntimeError as err:
                if status == "converged":
                    status = "integration_failed"
                    details = {"detail": str(err).splitlines()[-1]}
        states = np.column_stack([self.theta, Z[:, :self._nm]])
        return self.package(
            op, p, status=status, details=details, theta=self.theta,
            weights=np.full(n, CYCLE / n), states=states, time=Z[:, -1], period=period,
            load=load, raw=w, iterations=iters, residual=res, elapsed=elapsed,
            outputs=outputs)
