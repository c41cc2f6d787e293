"""The periodic steady state: one 4-stroke cycle (4 pi of crank angle).

Every periodic method returns a :class:`PeriodicSolution`; its samples are the
nodes of a quadrature rule in crank angle (``weights`` integrate over theta), so
time means and engine-order spectra are computed the same way for every method.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from mountopt.errors import NotConvergedError

CYCLE = 4 * np.pi  # rad of crank angle per 4-stroke cycle



#: Why a periodic solve ended: status -> message template (filled from ``details``).
MESSAGES = {
    "converged": "converged",
    "max_iter": ("Newton did not converge within {max_iter} iterations (scaled residual "
                 "{residual:.2e} > tolerance {tol:.0e})"),
    "stalled": ("Newton stalled ({detail}) with scaled residual {residual:.2e} > "
                "tolerance {tol:.0e}"),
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


@dataclass
class OperatingPoint:
    """Either a target mean crank speed (the load torque is then unknown) or a load.

    ``speed_rad_s``: cycle-averaged crank speed 4 pi / T_cycle (rad/s);
    ``load_torque_Nm``: external load on the crankshaft (N m).
    """

    speed_rad_s: float | None = None
    load_torque_Nm: float | None = None

    def __post_init__(self):
        if (self.speed_rad_s is None) == (self.load_torque_Nm is None):
            raise ValueError("operating point: give exactly one of speed or load torque")
        if self.speed_rad_s is not None and not (
                np.isfinite(self.speed_rad_s) and self.speed_rad_s > 0):
            raise ValueError(f"speed = {self.speed_rad_s} rad/s: must be a finite number > 0")
        if self.load_torque_Nm is not None and not np.isfinite(self.load_torque_Nm):
            raise ValueError(f"load torque = {self.load_torque_Nm} N m: must be finite")

    @classmethod
    def from_rpm(cls, rpm: float) -> OperatingPoint:
        if not (np.isfinite(rpm) and rpm > 0):
            raise ValueError(f"speed = {rpm} r/min: must be a finite number > 0")
        return cls(speed_rad_s=rpm * np.pi / 30)

    @property
    def is_speed(self) -> bool:
        return self.speed_rad_s is not None

    def label(self) -> str:
        if self.is_speed:
            return f"{self.speed_rad_s * 30 / np.pi:.6g} r/min"
        return f"load {self.load_torque_Nm:.6g} N m"


@dataclass
class PeriodicSolution:
    """A periodic steady state, or a failed attempt at one (``converged`` False).

    Attributes
    ----------
    theta
        Sample crank angles (rad) in [0, 4 pi), increasing.
    weights
        Quadrature weights in theta: ``sum(w * g) ~ integral_0^{4 pi} g dtheta``.
    states
        (n, 2 n_q) states at the samples in the model's order (``x`` of the model
        contract: crank angle first, crank speed at column n_q).
    outputs
        DataFrame of the model outputs at the samples (columns ``output_names``),
        evaluated on first use (:meth:`output` evaluates only what is read). A
        non-finite output found then turns the solution to not converged
        (``status`` "non_finite") before any value is returned.
    time
        Time (s) at the samples, t = 0 at theta = 0.
    period
        Cycle duration T (s); mean speed is 4 pi / T.
    load_torque
        Load torque M_Q (N m) of this steady state.
    """

    converged: bool
    message: str
    method: str
    operating_point: OperatingPoint
    theta: np.ndarray
    weights: np.ndarray
    states: np.ndarray
    time: np.ndarray
    period: float
    load_torque: float
    params: np.ndarray
    iterations: int = 0
    residual: float = float("nan")
    solve_time: float = 0.0
    raw: np.ndarray | None = None  # the method's own unknowns, for warm starts
    settings: dict = field(default_factory=dict)
    #: Why the solve ended: a key of :data:`mountopt.solvers.periodic.base.MESSAGES`.
    status: str = ""
    #: The model's signals and vectors (``model.signals``, ``model.vectors``): what
    #: the metrics of this solution are computed from.
    signals: list = field(default_factory=list, repr=False)
    vectors: list = field(default_factory=list, repr=False)
    #: The model's ``static_state`` Function ``(p, load) -> q`` (static metrics).
    static_state: object = field(default=None, repr=False)
    #: Names of the model outputs (columns of :attr:`outputs`).
    output_names: list[str] = field(default_factory=list, repr=False)
    #: ``names -> (n, len(names))`` values of those outputs at the samples: how the
    #: outputs are evaluated on first use (given by the solver).
    output_evaluator: Callable[[list[str]], np.ndarray] | None = field(
        default=None, repr=False, compare=False)
    #: Outputs evaluated together when any of them is first read (default: all).
    output_request: tuple[str, ...] | None = field(default=None, repr=False)
    _output_values: dict = field(default_factory=dict, init=False, repr=False,
                                 compare=False)
    #: Generalised coordinates of the model (states may hold the mounts' internal
    #: states after q'); None: half the state columns.
    coordinates: int | None = field(default=None, repr=False)

    @property
    def state_columns(self) -> list[str]:
        """Table column of each state after the crank angle."""
        return [s.column for s in self.signals[:self.states.shape[1] - 1]]

    @property
    def n_q(self) -> int:
        """Degrees of freedom of the model (crank angle included)."""
        return (self.coordinates if self.coordinates is not None
                else self.states.shape[1] // 2)

    @property
    def mean_speed(self) -> float:
        """Cycle-averaged crank speed 4 pi / T (rad/s)."""
        return CYCLE / self.period

    @property
    def dt_weights(self) -> np.ndarray:
        """Quadrature weights in time: ``sum(w_t g) ~ integral_0^T g dt``."""
        return self.weights / self.states[:, self.n_q]

    def time_mean(self, values: np.ndarray) -> float:
        return float(np.sum(self.dt_weights * values) / self.period)

    # -- outputs, evaluated on first use ------------------------------------------------
    def _evaluate(self, names: list[str]) -> None:
        todo = [n for n in names if n not in self._output_values]
        if not todo:
            return
        if self.output_evaluator is None:
            values = np.full((len(self.theta), len(todo)), np.nan)
        else:
            values = np.asarray(self.output_evaluator(todo), float)
        bad = [n for n, col in zip(todo, values.T, strict=True) if not np.all(np.isfinite(col))]
        for n, col in zip(todo, values.T, strict=True):
            self._output_values[n] = col
        if bad and self.converged:

            self.converged, self.status = False, "non_finite"
            self.message = status_message("non_finite", detail="outputs " + ", ".join(bad[:3]))

    def output(self, name: str) -> np.ndarray:
        """One model output at the samples (with the outputs requested with it)."""
        if name not in self.output_names:
            raise KeyError(f"{name}: not an output; outputs: " + ", ".join(self.output_names))
        if name not in self._output_values:
            group = list(self.output_request or self.output_names)
            self._evaluate(group if name in group else [name])
        return self._output_values[name]

    @property
    def outputs(self) -> pd.DataFrame:
        """All model outputs at the samples (columns ``output_names``)."""
        self._evaluate(self.output_names)
        return pd.DataFrame({n: self._output_values[n] for n in self.output_names},
                            columns=self.output_names)

    def samples(self) -> pd.DataFrame:
        """One row per sample: the ``--out`` table of ``mountopt periodic``."""
        if self._samples is None:
            cols = {"crank_angle_rad": self.theta, "time_s": self.time}
            cols.update({c: self.states[:, i + 1] for i, c in enumerate(self.state_columns)})
            self._samples = pd.concat([pd.DataFrame(cols),
                                       self.outputs.reset_index(drop=True)], axis=1)
        return self._samples

    def column(self, name: str) -> np.ndarray:
        """One sampled signal (a state, the time or an output) by its table column."""
        if name == "crank_angle_rad":
            return self.theta
        if name == "time_s":
            return self.time
        states = self.state_columns
        if name in states:
            return self.states[:, states.index(name) + 1]
        if name in self.output_names:
            return self.output(name)
        raise KeyError(f"{name}: not a column of this solution; columns: "
                       + ", ".join(["crank_angle_rad", "time_s", *states, *self.output_names]))

    _samples: pd.DataFrame | None = field(default=None, init=False, repr=False,
                                          compare=False)

    def require_converged(self) -> PeriodicSolution:
        if not self.converged:
            raise NotConvergedError(
                f"periodic solve ({self.method}, {self.operating_point.label()}) did not "
                f"converge: {self.message}")
        return self
