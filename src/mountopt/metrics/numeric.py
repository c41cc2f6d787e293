"""The numeric cycle context: metrics of a solved periodic steady state."""

from __future__ import annotations

import numpy as np

from mountopt.metrics.reductions import Amplitude, fourier
from mountopt.metrics.registry import ORDERS, lookup, metrics_for
from mountopt.solvers.periodic.solution import PeriodicSolution

#: Status fields of every metrics dict (before the numbers).
STATUS_FIELDS = ("converged", "status", "message", "method")


class NumericCycle:
    """The cycle context (:mod:`mountopt.metrics.reductions`) of a solution.

    Static values come from the solution's ``static_state`` (its model's).
    """

    ops = np
    tiny = 0.0

    def __init__(self, sol: PeriodicSolution):
        self.sol = sol
        self._signals: dict[str, np.ndarray] = {}
        self._cache: dict[str, float] = {}
        self.time = np.asarray(sol.time, float)
        self.period = float(sol.period)
        self.load_torque = float(sol.load_torque)
        self.mean_speed = float(sol.mean_speed)
        self._w_t = sol.dt_weights

    def signal(self, column: str) -> np.ndarray:
        if column not in self._signals:
            self._signals[column] = self.sol.column(column)
        return self._signals[column]

    def mean(self, values: np.ndarray, tag: str = "") -> float:
        return float(np.sum(self._w_t * values) / self.period)

    def max(self, values: np.ndarray, tag: str = "") -> float:
        return float(np.max(values))

    def maximum(self, values: list, tag: str = "") -> float:
        return float(max(values))

    @staticmethod
    def concat(*parts: np.ndarray) -> np.ndarray:
        return np.concatenate(parts)

    def value(self, metric) -> float:
        """A registry metric's value (the symbolic context's method of that name)."""
        return float(metric.value(self))

    def square(self, metric) -> float:
        return float(metric.square(self))

    def static(self, column: str) -> float:
        q = np.array(self.sol.static_state(self.sol.params, self.load_torque)).ravel()
        return float(q[1 + self.sol.state_columns.index(column)])


def compute_metrics(sol: PeriodicSolution, spectra: bool = True,
                    names: list[str] | None = None) -> dict:
    """Scalar metrics of a periodic solution as a flat dict (SI units).

    The metrics are those of the registry available for the solution's signals
    (:func:`mountopt.metrics.registry.metrics_for`): all of them, or only ``names``
    (in that order). ``spectra`` False leaves out the engine-order spectra.

    An unconverged solution gives only the status fields (``converged``, ``status``,
    ``message``, ``method``) and no numbers: its values are never passed off as
    results. A metric that comes out non-finite marks the whole result not converged.
    """
    out: dict = {"converged": bool(sol.converged), "status": sol.status,
                 "message": sol.message, "method": sol.method}
    if not sol.converged:
        return out
    chosen = metrics_for(sol.signals, sol.vectors, spectra=spectra or names is not None)
    if names is not None:
        chosen = {n: lookup(n, chosen) for n in names}
    ctx = NumericCycle(sol)
    with np.errstate(all="ignore"):
        values = {n: float(m.value(ctx)) for n, m in chosen.items()}
    bad = [n for n, v in values.items() if not np.isfinite(v)]
    if bad:
        return {**out, "converged": False, "status": "non_finite",
                "message": f"the solution holds non-finite values (metrics {', '.join(bad[:3])})"}
    out.update(values)
    return out


class _ArrayCycle:
    """A cycle context over bare arrays (max/min reductions only: no time base)."""

    ops = np

    def __init__(self, values: np.ndarray):
        self._v = np.asarray(values, float)

    def signal(self, column: str) -> np.ndarray:
        return self._v

    def max(self, values: np.ndarray, tag: str = "") -> float:
        return float(np.max(values))

    @staticmethod
    def concat(*parts: np.ndarray) -> np.ndarray:
        return np.concatenate(parts)


def amplitude(values: np.ndarray) -> float:
    """(max - min) / 2 of a sampled signal: the registry's ``Amplitude`` reduction on a
    bare array."""
    return float(Amplitude("values").value(_ArrayCycle(values)))


def order_spectrum(sol: PeriodicSolution, values: np.ndarray,
                   orders: np.ndarray = ORDERS) -> np.ndarray:
    """Amplitude of each engine order of a cycle-periodic signal (signal units):
    ``2 |c_n|`` with ``c_n = (1/T) integral_0^T v e^{-2 pi i n t/T} dt``, n = 2 order,
    by the solution's own quadrature in crank angle (the registry's ``Order``
    reduction, :func:`mountopt.metrics.reductions.fourier`)."""
    c = NumericCycle(sol)
    v = np.asarray(values, float)
    return np.array([2 * np.hypot(*fourier(c, v, float(o))) for o in orders])
