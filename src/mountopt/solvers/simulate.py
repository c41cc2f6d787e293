"""Transient simulation with SUNDIALS CVODES: the paper's start-up scenario and more.

Scenario (Karabulut 2012, Figure 7): from rest with cylinder 1 at firing TDC, the
start-up moment acts while the crank turns ``0..operation.startup_angle`` rad; the
engine then runs up unloaded until friction balances the gas work; from ``load_at``
seconds a constant load torque is applied.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pandas as pd

from mountopt.errors import MountoptInputError, NotConvergedError
from mountopt.infra.progress import progress_bar
from mountopt.model import EngineModel


@dataclass
class SimulationResult:
    """Time histories of a transient run; ``table`` has one row per output time.

    ``stalled_at_s``: time (s) at which the crank speed fell to zero after the start-up
    (the load or the friction stopped the engine); the run ends there, ``success`` is
    False and ``message`` says so. ``None`` if the engine kept running.
    """

    table: pd.DataFrame
    startup_end_s: float
    load_torque_Nm: float
    load_at_s: float
    success: bool = True
    message: str = ""
    settings: dict = field(default_factory=dict)
    stalled_at_s: float | None = None
    #: The model's coordinate and output roles (``roll``, ``bounce``, ``force``: the
    #: table columns a summary and a plot show; ``EngineModel.roles``).
    roles: dict = field(default_factory=dict)
    #: Words for each role's column (``Signal.label``: ``"mount A force"``).
    labels: dict = field(default_factory=dict)


class Simulator:
    """CVODES integrators for one model, built once and reused.

    Parameters
    ----------
    model
        The built engine model.
    rtol, atol
        CVODES relative and absolute tolerances.
    """

    def __init__(self, model: EngineModel, rtol: float = 1e-8, atol: float = 1e-10):
        self.model = model
        self.rtol, self.atol = rtol, atol
        x = ca.SX.sym("x", model.n_x)
        pu = ca.SX.sym("pu", len(model.p0) + 2)
        dt = ca.SX.sym("dt")
        f = model.dynamics(x, pu[:-2], pu[-2:])
        opts = {"reltol": rtol, "abstol": atol, "max_num_steps": 200000}
        # Unit-interval integrator with the duration as parameter: any step length
        # without rebuilding, and the duration differentiable for event location.
        self._step = ca.integrator("step", "cvodes",
                                   {"x": x, "p": ca.vertcat(pu, dt), "ode": dt * f},
                                   0.0, 1.0, opts)
        self._grid_cache: dict[int, ca.Function] = {}
        self._x, self._pu, self._f = x, pu, f

    def _grid(self, n: int) -> ca.Function:
        """Integrator over [0, 1] reporting n equally spaced outputs, duration as p."""
        if n not in self._grid_cache:
            dt = ca.SX.sym("dt")
            opts = {"reltol": self.rtol, "abstol": self.atol, "max_num_steps": 500000}
            self._grid_cache[n] = ca.integrator(
                "grid", "cvodes",
                {"x": self._x, "p": ca.vertcat(self._pu, dt), "ode": dt * self._f},
                0.0, list(np.linspace(0, 1, n + 1)[1:]), opts)
        return self._grid_cache[n]

    def advance(self, x0: np.ndarray, duration: float, p: np.ndarray, u: np.ndarray,
                n_out: int) -> np.ndarray:
        """States at ``n_out`` equal steps over ``duration`` s (shape (n_out, n_x))."""
        pu = np.concatenate([p, u])
        res = self._grid(n_out)(x0=x0, p=np.concatenate([pu, [duration]]))
        return np.array(res["xf"]).T

    def until_angle(self, x0: np.ndarray, angle: float, p: np.ndarray, u: np.ndarray,
                    dt: float) -> tuple[list[float], list[np.ndarray]]:
        """Integrate in steps of ``dt`` until the crank angle reaches ``angle``.

        Returns the times and states of every step, the last one exactly at ``angle``
        (located by bisection on the last step's length).
        """
        t, x = 0.0, np.asarray(x0, float)
        times, states = [], []
        pu = np.concatenate([p, u])
        while True:
            x_new = np.array(self._step(x0=x, p=np.concatenate([pu, [dt]]))["xf"]).ravel()
            if x_new[0] >= angle:
                break
            t, x = t + dt, x_new
            times.append(t)
            states.append(x)
            if t > 60:
                raise NotConvergedError(
                    f"the crank did not reach the start-up angle {angle:g} rad in 60 s: "
                    "the start-up moment cannot turn the engine over")
        lo, hi = 0.0, dt  # secant/bisection on the step length
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            xm = np.array(self._step(x0=x, p=np.concatenate([pu, [mid]]))["xf"]).ravel()
            lo, hi = (mid, hi) if xm[0] < angle else (lo, mid)
            if hi - lo < 1e-13:
                break
        xe = np.array(self._step(x0=x, p=np.concatenate([pu, [hi]]))["xf"]).ravel()
        return times + [t + hi], states + [xe]

    def outputs(self, states: np.ndarray, p: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Model outputs at each state row (shape (n, n_outputs))."""
        f = self.model.outputs.map(states.shape[0])
        u_rep = np.repeat(np.atleast_2d(u), states.shape[0], axis=0)
        return np.array(f(states.T, p, u_rep.T)).T


def simulate_startup(model: EngineModel, t_end: float = 3.0, load_torque: float = 0.0,
                     load_at: float | None = None, dt_out: float = 2e-4,
                     params: np.ndarray | None = None, progress: bool = False,
                     rtol: float = 1e-8, atol: float = 1e-10,
                     simulator: Simulator | None = None) -> SimulationResult:
    """The paper's start-up run: start-up moment, unloaded run-up, then a load.

    Parameters
    ----------
    t_end
        End time (s).
    load_torque
        External load torque M_Q (N m) applied from ``load_at``.
    load_at
        Time (s) the load is applied; default ``t_end / 2``.
    dt_out
        Output interval (s); default the paper's step 1/5000 s.

    Returns
    -------
    SimulationResult
        With ``stalled_at_s`` set (and the table ending there) if the crank speed
        falls to zero after the start-up: the engine stalled, e.g. under a load torque
        larger than it can carry; its motion after that is not an engine running.
    """
    if not (t_end > 0 and dt_out > 0):
        raise MountoptInputError(f"t_end = {t_end}, dt_out = {dt_out}: both must be > 0")
    load_at = t_end / 2 if load_at is None else load_at
    if not 0 <= load_at <= t_end:
        raise MountoptInputError(f"load_at = {load_at}: must lie in [0, t_end = {t_end}]")
    sim = simulator or Simulator(model, rtol, atol)
    p = model.p0 if params is None else np.asarray(params, float)
    e = model.engine
    ms = e.operation.startup_moment
    x0 = np.zeros(model.n_x)
    t_up, x_up = sim.until_angle(x0, e.operation.startup_angle, p, np.array([0.0, ms]),
                                 dt_out)
    t_s, x_s = t_up[-1], x_up[-1]
    if t_s >= t_end:
        raise MountoptInputError(f"--t-end = {t_end}: shorter than the start-up phase "
                                 f"({t_s:.3f} s)")
    times, states = [np.array([0.0] + t_up)], [np.vstack([x0] + x_up)]
    loads = [np.zeros(len(t_up) + 1)]
    n_up = len(t_up) + 1
    segments = [(t_s, max(load_at, t_s), 0.0), (max(load_at, t_s), t_end, load_torque)]
    chunk = 0.05  # s per integrator call, so a progress bar can move
    iterator = _progress(segments, t_end - t_s, progress)
    x = x_s
    speed = model.n_q  # the crank speed (the model contract)
    stalled_at = None
    for t0, t1, m_q in segments:
        t = t0
        while t1 - t > 1e-12 and stalled_at is None:
            dur = min(chunk, t1 - t)
            n = max(1, int(round(dur / dt_out)))
            xs = sim.advance(x, dur, p, np.array([m_q, 0.0]), n)
            ts = t + dur * np.arange(1, n + 1) / n
            stopped = np.flatnonzero(xs[:, speed] <= 0.0)
            if stopped.size:  # stalled: keep the rows up to the first at rest, stop
                k = int(stopped[0]) + 1
                xs, ts, n = xs[:k], ts[:k], k
                stalled_at = float(ts[-1])
            times.append(ts)
            states.append(xs)
            loads.append(np.full(n, m_q))
            x, t = xs[-1], t + dur
            iterator(dur)
    iterator(None)
    time = np.concatenate(times)
    X = np.vstack(states)
    M_q = np.concatenate([np.asarray(v, float) for v in loads])
    # The start-up moment acts on the rows before the crank passes startup_angle.
    Y = np.vstack([sim.outputs(X[:n_up - 1], p, np.array([0.0, ms])),
                   _outputs_blocks(sim, X[n_up - 1:], p, M_q[n_up - 1:])])
    table = pd.DataFrame({"time_s": time})
    table["crank_angle_rad"] = X[:, 0]
    for i, column in enumerate(model.state_columns):
        table[column] = X[:, i + 1]
    table["load_torque_Nm"] = M_q
    for j, name in enumerate(model.output_names):
        table[name] = Y[:, j]
    message = "" if stalled_at is None else (
        f"the engine stalled at t = {stalled_at:.4g} s: the crank speed fell to 0 "
        f"(load torque {load_torque:g} N m from t = {load_at:g} s)")
    return SimulationResult(table=table, startup_end_s=t_s, load_torque_Nm=load_torque,
                            load_at_s=load_at, success=stalled_at is None, message=message,
                            settings={"rtol": rtol, "atol": atol, "dt_out": dt_out,
                                      "states": model.state_names},
                            stalled_at_s=stalled_at, roles=dict(model.roles),
                            labels={role: model.signal(col).label
                                    for role, col in model.roles.items()})


def _outputs_blocks(sim: Simulator, X: np.ndarray, p: np.ndarray, M_q: np.ndarray
                    ) -> np.ndarray:
    out = []
    for value in np.unique(M_q):
        idx = np.flatnonzero(M_q == value)
        out.append((idx, sim.outputs(X[idx], p, np.array([value, 0.0]))))
    Y = np.empty((len(M_q), out[0][1].shape[1]))
    for idx, block in out:
        Y[idx] = block
    return Y


def _progress(segments, total: float, enabled: bool):
    """Bar of simulated engine time (s, shown rounded to 0.01 s); ``step(None)`` closes."""
    bar = progress_bar(total, "simulate", enabled=enabled, engine_time=True)

    def step(dt):
        if dt is None:
            bar.close()
        else:
            bar.update(dt)
    return step
