"""The periodic-solver contract, and what every periodic method shares.

A *periodic solver* finds the cycle-periodic steady state of a model over one
4-stroke cycle (4 pi of crank angle). Every method (``METHODS`` in
:mod:`mountopt.periodic`) is a subclass of :class:`PeriodicSolver` and keeps to this
contract:

Construction
    ``Solver(model, **options)``: ``model`` is a built
    :class:`~mountopt.model.EngineModel` (see its docstring for the model contract);
    options are method-specific and validated at once (bad values raise
    :class:`~mountopt.errors.MountoptInputError`). Everything that does not depend on
    the parameter values is built here, once.

``solve(op, params=None, warm=None) -> PeriodicSolution``
    ``op`` an :class:`OperatingPoint` (mean speed given and load torque unknown, or
    the reverse); ``params`` the model's parameter vector (default ``model.p0``);
    ``warm`` a previous :class:`PeriodicSolution` of the *same* solver (or its
    ``raw`` unknowns) to start from. A solve never raises because it failed: it
    returns a solution with ``converged`` False, ``status`` a key of
    :data:`MESSAGES` and ``message`` the filled-in text. A converged solution has a
    positive crank speed at every node and sample and only finite numbers.

Attributes
    ``method`` (the registry name), ``model``, ``settings`` (the options that
    determine the result, stored with every solution and in sweep plans).

Shared here: the initial guess (constant speed, the block at its static position
under the load from ``model.static_guess``, the load from the mean gas and friction
torques), the scaling of the unknowns (``model.state_scale``), and the packaging of a
result (outputs at the samples, the finiteness and crank-direction checks, the status
message).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..model import EngineModel
from .solution import CYCLE, OperatingPoint, PeriodicSolution

#: Typical cycle time (s) used to scale the time unknowns (3000 r/min).
TIME_SCALE = 0.04
#: Crank speed (rad/s) assumed by the initial guess of a load-given solve.
GUESS_SPEED = 300.0

#: Why a periodic solve ended: status -> message template (filled from ``details``).
MESSAGES = {
    "converged": "converged",
    "max_iter": ("Newton did not converge within {max_iter} iterations (scaled residual "
                 "{residual:.2e} > tolerance {tol:.0e})"),
    "stalled": ("Newton stalled: its step fell below 1e-12 with scaled residual "
                "{residual:.2e} > tolerance {tol:.0e}"),
    "newton_failed": ("Newton stopped ({detail}) with scaled residual {residual:.2e} > "
                      "tolerance {tol:.0e}"),
    "integration_failed": "the integrator failed: {detail}",
    "non_finite": "the solution holds non-finite values ({detail})",
    "reversed": ("the crank speed falls to {omega_min:.3g} rad/s within the cycle: the "
                 "crank stops or turns backwards, so the engine has no running steady "
                 "state at this operating point"),
}


def status_message(status: str, **details) -> str:
    """The message of ``status`` (a key of :data:`MESSAGES`) with its details."""
    return MESSAGES[status].format(**details)


class PeriodicSolver:
    """Base class of the periodic methods (the contract is the module docstring)."""

    method = ""

    def __init__(self, model: EngineModel):
        if model.state_scale is None or model.static_state is None or not model.signals:
            raise TypeError("model lacks signals/state_scale/static_state (the model "
                            "contract, mountopt.model.EngineModel)")
        self.model = model
        self._outputs_maps: dict[int, object] = {}

    # -- layout shared by the crank-angle formulations ---------------------------------
    @property
    def nz(self) -> int:
        """Unknowns per crank angle: the states after the crank angle, then time."""
        return self.model.n_x

    @property
    def speed_row(self) -> int:
        """Row of the crank speed in z."""
        return self.model.n_q - 1

    @property
    def time_row(self) -> int:
        """Row of the time in z (the last)."""
        return self.model.n_x - 1

    @property
    def z_scale(self) -> np.ndarray:
        """Typical magnitude of each entry of z (states after theta, then time)."""
        return np.concatenate([np.asarray(self.model.state_scale, float)[1:], [TIME_SCALE]])

    @property
    def settings(self) -> dict:
        raise NotImplementedError

    def solve(self, op: OperatingPoint, params: np.ndarray | None = None,
              warm: PeriodicSolution | np.ndarray | None = None) -> PeriodicSolution:
        raise NotImplementedError

    # -- the initial guess --------------------------------------------------------------
    def load_guess(self, p: np.ndarray, omega: float) -> float:
        """Mean gas torque minus mean friction torque at constant speed ``omega`` (N m),
        with the block at rest: the load that holds that speed, to first order."""
        th = np.linspace(0, CYCLE, 721)[:-1]
        X = np.zeros((self.model.n_x, th.size))
        X[0], X[self.model.n_q] = th, omega
        nu = self.model.outputs.size1_in(2)
        Y = np.array(self.model.outputs.map(th.size)(X, p, np.zeros((nu, th.size))))
        names = self.model.output_names
        gas = Y[names.index("gas_torque_Nm")].mean()
        friction = Y[names.index("friction_power_W")].mean() / omega
        return float(gas - friction)

    def guess(self, op: OperatingPoint, p: np.ndarray) -> tuple[np.ndarray, float, float]:
        """``(z0, load, omega)``: z at theta = 0 (block at its static position under the
        load, constant crank speed, t = 0), the load torque (N m) and the speed (rad/s)."""
        omega = op.speed_rad_s if op.is_speed else GUESS_SPEED
        load = self.load_guess(p, omega) if op.is_speed else op.load_torque_Nm
        q = np.array(self.model.static_state(p, load), float).ravel()
        n_q = self.model.n_q
        z = np.zeros(self.nz)
        z[:n_q - 1] = q[1:]
        z[self.speed_row] = omega
        return z, float(load), float(omega)

    # -- packaging ----------------------------------------------------------------------
    def outputs_at(self, states: np.ndarray, p: np.ndarray, load: float) -> np.ndarray:
        """Model outputs (n, n_outputs) at sample states (n, n_x) under ``load``."""
        n = states.shape[0]
        fmap = self._outputs_maps.get(n)
        if fmap is None:
            fmap = self._outputs_maps[n] = self.model.outputs.map(n)
        nu = self.model.outputs.size1_in(2)
        U = np.zeros((nu, n))
        U[0] = load
        return np.array(fmap(states.T, p, U)).T

    def package(self, op: OperatingPoint, p: np.ndarray, *, status: str, details: dict,
                theta: np.ndarray, weights: np.ndarray, states: np.ndarray,
                time: np.ndarray, period: float, load: float, raw: np.ndarray | None,
                iterations: int, residual: float, elapsed: float,
                node_speeds: np.ndarray | None = None) -> PeriodicSolution:
        """A :class:`PeriodicSolution` from a method's result, with the checks that make
        ``converged`` honest: the crank speed positive at every node (``node_speeds``)
        and sample, every state, time and output finite."""
        with np.errstate(all="ignore"):
            finite = bool(np.all(np.isfinite(states)) and np.all(np.isfinite(time))
                          and np.isfinite(period) and np.isfinite(load))
            outs = (self.outputs_at(states, p, load) if finite else
                    np.full((len(theta), len(self.model.output_names)), np.nan))
        if status == "converged":
            speeds = states[:, self.model.n_q]
            if node_speeds is not None:
                speeds = np.concatenate([speeds, np.asarray(node_speeds, float)])
            if not finite:
                status, details = "non_finite", {"detail": "states or time"}
            elif np.min(speeds) <= 0:
                status, details = "reversed", {"omega_min": float(np.min(speeds))}
            elif not np.all(np.isfinite(outs)):
                bad = [n for n, col in zip(self.model.output_names, outs.T, strict=True)
                       if not np.all(np.isfinite(col))]
                status, details = "non_finite", {"detail": "outputs " + ", ".join(bad[:3])}
        return PeriodicSolution(
            converged=status == "converged", status=status,
            message=status_message(status, **details), method=self.method,
            operating_point=op, theta=theta, weights=weights, states=states,
            outputs=pd.DataFrame(outs, columns=self.model.output_names), time=time,
            period=float(period), load_torque=float(load), params=p,
            iterations=int(iterations), residual=float(residual), solve_time=elapsed,
            raw=raw, settings=self.settings, signals=self.model.signals,
            vectors=self.model.vectors, static_state=self.model.static_state)
