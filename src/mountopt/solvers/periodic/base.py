"""The periodic-solver contract, and what every periodic method shares.

A *periodic solver* finds the cycle-periodic steady state of a model over one
4-stroke cycle (4 pi of crank angle). Every method (``METHODS`` in
:mod:`mountopt.solvers.periodic`) is a subclass of :class:`PeriodicSolver` and keeps to this
contract:

Construction
    ``Solver(model, **options)``: ``model`` is a built
    :class:`~mountopt.model.EngineModel` (see its docstring for the model contract);
    options are method-specific and validated at once (bad values raise
    :class:`~mountopt.errors.MountoptInputError`). Everything that does not depend on
    the parameter values is built here, once (or on first use, once: compiled code).

``solve(op, params=None, warm=None, outputs=None) -> PeriodicSolution``
    The base class's, the same for every method (a template method, as
    ``scipy.integrate``'s ``OdeSolver.step`` calls ``_step_impl``): it checks the
    request, starts from the cold guess or converts ``warm`` (the method's
    ``warm_start``), times the method's ``_iterate`` and packages its
    :class:`SolveStep` (``_result``, through :meth:`PeriodicSolver.package`).
    ``op`` an :class:`OperatingPoint` (mean speed given and load torque unknown, or
    the reverse); ``params`` the model's parameter vector (default ``model.p0``);
    ``warm`` a previous :class:`PeriodicSolution` of the *same* solver (or its
    ``raw`` unknowns) to start from; ``outputs`` the names of the model outputs the
    caller will read (evaluated together on first use; default all of them). A
    solve never raises because it failed: it returns a solution with ``converged``
    False, ``status`` a key of :data:`MESSAGES` and ``message`` the filled-in text.
    A converged solution has a positive crank speed at every node and sample and
    only finite states, time, period and load.

Outputs
    A solution's outputs (``sol.outputs``, ``sol.column(name)``, ``sol.samples()``)
    are evaluated on first use, only those read (with the ``outputs`` requested
    together). A non-finite output found then turns the solution to not converged
    (``status`` "non_finite", the message naming the outputs) before any value is
    returned, so ``converged`` read after the values is the truth about them, and
    :func:`~mountopt.metrics.compute_metrics` marks such a result not converged.

Attributes
    ``method`` (the registry name), ``model``, ``settings`` (the options that
    determine the result, stored with every solution and in sweep plans), ``jit``
    (compile the Functions a solve evaluates: ``model.jit`` unless a method's option
    overrides it; results agree with interpreted code to rounding).

Shared here: the initial guess (constant speed, the block at its static position
under the load from ``model.static_state``, the load from the mean gas and friction
torques), the scaling of the unknowns (``model.state_scale``), the evaluation of
outputs (:mod:`.outputs`), and the packaging of a result (the finiteness and
crank-direction checks, the status message).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from mountopt.errors import MountoptInputError
from mountopt.model import EngineModel
from mountopt.solvers.periodic.outputs import OutputEvaluator
from mountopt.solvers.periodic.solution import (
    CYCLE,
    OperatingPoint,
    PeriodicSolution,
    status_message,
)

#: Typical cycle time (s) used to scale the time unknowns (3000 r/min).
TIME_SCALE = 0.04
#: Crank speed (rad/s) assumed by the initial guess of a load-given solve.
GUESS_SPEED = 300.0
#: Equally spaced crank angles over the cycle at which the load guess averages.
GUESS_SAMPLES = 720

@dataclass
class SolveStep:
    """What a method's iteration ends with: its unknowns ``w``, ``status`` (a key of
    :data:`MESSAGES`) and the ``details`` its message needs, Newton's ``iterations``
    and scaled ``residual``; ``elapsed`` (s, set by :meth:`PeriodicSolver.solve`);
    ``extra``: what the method keeps for its packaging."""

    w: np.ndarray
    status: str
    details: dict
    iterations: int
    residual: float
    elapsed: float = 0.0
    extra: dict = field(default_factory=dict)


class PeriodicSolver:
    """Base class of the periodic methods (the contract is the module docstring)."""

    method = ""

    def __init__(self, model: EngineModel):
        if model.state_scale is None or model.static_state is None or not model.signals:
            raise TypeError("model lacks signals/state_scale/static_state (the model "
                            "contract, mountopt.model.EngineModel)")
        self.model = model
        #: Compile the per-point and output Functions (:mod:`mountopt.infra.compiled`):
        #: ``model.jit`` unless a method's ``jit`` option says otherwise.
        self.jit = bool(getattr(model, "jit", False))
        self._outputs: OutputEvaluator | None = None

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
              warm: PeriodicSolution | np.ndarray | None = None,
              outputs: list[str] | None = None) -> PeriodicSolution:
        """The periodic steady state at ``op`` (the contract, module doc): the one solve
        of every method. Here: the checks of ``outputs`` and ``params``, the mode
        (speed or load given), the start (the cold :meth:`initial_guess`, or ``warm``
        converted by the method's :meth:`warm_start` between the modes), the timing,
        and the packaging's checks (:meth:`package`); the method's own steps are
        :meth:`_prepare`, :meth:`_iterate` and :meth:`_result`."""
        if outputs is not None:
            self.check_outputs(outputs)
        p = self.model.p0 if params is None else np.asarray(params, float)
        if p.shape != np.shape(self.model.p0):
            raise MountoptInputError(f"params: {p.size} values; the model has "
                                     f"{np.size(self.model.p0)} parameters")
        mode = "speed" if op.is_speed else "load"
        self._prepare(mode)
        w0 = self.initial_guess(op, p) if warm is None else self.warm_start(warm, op)
        t0 = time.perf_counter()
        step = self._iterate(op, p, mode, w0, warm)
        step.elapsed = time.perf_counter() - t0
        return self._result(op, p, step, outputs)

    # -- the method's steps (:meth:`solve` calls them in this order) -------------------
    def _prepare(self, mode: str) -> None:
        """Build what the mode's iteration needs (once; before the start is computed,
        so that the guess's evaluation is compiled with it)."""

    def warm_start(self, warm: PeriodicSolution | np.ndarray, op: OperatingPoint
                   ) -> np.ndarray:
        """The method's unknowns from a previous solution of this solver (or its raw
        unknowns), converted to ``op``'s mode."""
        raise NotImplementedError

    def _iterate(self, op: OperatingPoint, p: np.ndarray, mode: str, w0: np.ndarray,
                 warm) -> SolveStep:
        """Iterate from ``w0`` to the periodic unknowns (never raises for a failure: the
        step's ``status``, a key of :data:`MESSAGES`)."""
        raise NotImplementedError

    def _result(self, op: OperatingPoint, p: np.ndarray, step: SolveStep,
                outputs: list[str] | None) -> PeriodicSolution:
        """The :class:`PeriodicSolution` of a step (through :meth:`package`)."""
        raise NotImplementedError

    # -- the initial guess --------------------------------------------------------------
    def load_guess(self, p: np.ndarray, omega: float) -> float:
        """Mean driving torque minus mean loss torque at constant speed ``omega`` (N m),
        with the block at rest: the load that holds that speed, to first order (the
        model's ``drive`` outputs: gas torque and friction power for the crank train;
        0 for a model without a drive)."""
        if self.model.drive is None:
            return 0.0
        th = np.linspace(0, CYCLE, GUESS_SAMPLES + 1)[:-1]
        X = np.zeros((th.size, self.model.n_x))
        X[:, 0], X[:, self.model.n_q] = th, omega
        Y = self.output_evaluator(tuple(self.model.drive), X, p, 0.0)
        return float(Y[:, 0].mean() - Y[:, 1].mean() / omega)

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
    def check_outputs(self, outputs: list[str]) -> tuple[str, ...]:
        """``outputs`` as a tuple, or :class:`MountoptInputError` naming one that is not
        a model output."""
        unknown = [n for n in outputs if n not in self.model.output_names]
        if unknown:
            raise MountoptInputError(f"outputs = {unknown[0]!r}: not an output; outputs: "
                                     + ", ".join(self.model.output_names))
        return tuple(outputs)

    @property
    def output_evaluator(self) -> OutputEvaluator:
        """Evaluates model outputs at sample states (:mod:`.outputs`), compiled when the
        solver's JIT is on."""
        if self._outputs is None:
            self._outputs = OutputEvaluator(self.model, self.jit)
        return self._outputs

    def outputs_at(self, states: np.ndarray, p: np.ndarray, load: float,
                   names: list[str] | None = None) -> np.ndarray:
        """Model outputs (n, len(names)) at sample states (n, n_x) under ``load``
        (default: every output, in ``model.output_names`` order)."""
        return self.output_evaluator(tuple(names or self.model.output_names), states, p,
                                     load)

    def package(self, op: OperatingPoint, p: np.ndarray, *, status: str, details: dict,
                theta: np.ndarray, weights: np.ndarray, states: np.ndarray,
                time: np.ndarray, period: float, load: float, raw: np.ndarray | None,
                iterations: int, residual: float, elapsed: float,
                node_speeds: np.ndarray | None = None,
                outputs: list[str] | None = None) -> PeriodicSolution:
        """A :class:`PeriodicSolution` from a method's result, with the checks that make
        ``converged`` honest: the crank speed positive at every node (``node_speeds``)
        and sample, every state and the time finite. The outputs are evaluated on first
        use (``outputs``: the names evaluated together then; default all), and a
        non-finite one turns the solution to not converged then (:class:`PeriodicSolution`)."""
        with np.errstate(all="ignore"):
            finite = bool(np.all(np.isfinite(states)) and np.all(np.isfinite(time))
                          and np.isfinite(period) and np.isfinite(load))
        if status == "converged":
            speeds = states[:, self.model.n_q]
            if node_speeds is not None:
                speeds = np.concatenate([speeds, np.asarray(node_speeds, float)])
            if not finite:
                status, details = "non_finite", {"detail": "states or time"}
            elif np.min(speeds) <= 0:
                status, details = "reversed", {"omega_min": float(np.min(speeds))}
        evaluator = None
        if finite:
            evaluate, lazy_states, lazy_p, lazy_load = self.outputs_at, states, p, load

            def evaluator(names: list[str]) -> np.ndarray:
                return evaluate(lazy_states, lazy_p, lazy_load, names)

        names = list(self.model.output_names)
        request = None if outputs is None else self.check_outputs(outputs)
        return PeriodicSolution(
            converged=status == "converged", status=status,
            message=status_message(status, **details), method=self.method,
            operating_point=op, theta=theta, weights=weights, states=states,
            time=time, period=float(period), load_torque=float(load), params=p,
            iterations=int(iterations), residual=float(residual), solve_time=elapsed,
            raw=raw, settings=self.settings, signals=self.model.signals,
            vectors=self.model.vectors, static_state=self.model.static_state,
            output_names=names, output_evaluator=evaluator, output_request=request,
            coordinates=self.model.n_q)
