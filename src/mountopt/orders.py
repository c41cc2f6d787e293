"""Order maps: engine-order amplitudes of an output against crank speed.

At each speed the periodic steady state is solved (continuation along the speed list,
:func:`mountopt.periodic.continuation.continuation`, each solve warm-started from the
previous one), and the chosen output's cycle is reduced to

* its overall level: the RMS of the alternating part (value minus its time mean) and
  the amplitude (max - min) / 2, as in :mod:`mountopt.metrics`;
* the amplitude of each engine order 0.5, 1, ..., 10 (:data:`mountopt.metrics.ORDERS`)
  by :func:`mountopt.metrics.order_spectrum`, the function behind the spectra of a
  periodic solution: a row of the map *is* the spectrum of the periodic solution at
  that speed.

Order n at speed N (r/min) is the frequency n N / 60 Hz. Column names follow
:func:`mountopt.metrics.compute_metrics`: ``<quantity>_rms_<unit>``,
``<quantity>_amplitude_<unit>``, ``<quantity>_order_<n>`` (signal units).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd

from .errors import MountoptInputError
from .metrics import ORDERS, NumericCycle, metrics_for
from .metrics.reductions import RMS, Amplitude
from .model.signals import Signal, planar_signals
from .periodic import OperatingPoint, PeriodicSolution
from .periodic.continuation import continuation
from .progress import progress_bar


def _spectrum_signals(lateral: bool) -> dict[str, Signal]:
    states, outputs, _ = planar_signals(lateral)
    return {s.stem: s for s in [*outputs, *states] if s.spectrum}


#: Quantities of an order map of the planar model (signal stem -> unit suffix): the
#: signals the model publishes with ``spectrum`` (:mod:`mountopt.model.signals`).
QUANTITIES = {stem: s.column[len(stem) + 1:] for stem, s in _spectrum_signals(True).items()}
#: quantities that need the lateral degree of freedom
LATERAL_QUANTITIES = tuple(q for q in QUANTITIES if q not in _spectrum_signals(False))
DEFAULT_QUANTITY = "transmitted_force"


def check_quantity(quantity: str) -> str:
    if quantity not in QUANTITIES:
        raise MountoptInputError(f"quantity = {quantity!r}: must be one of "
                                 + ", ".join(QUANTITIES))
    return quantity


def columns(quantity: str) -> dict[str, str]:
    """Names of the overall-level columns: ``{"rms": ..., "amplitude": ...}``."""
    unit = QUANTITIES[check_quantity(quantity)]
    return {"rms": f"{quantity}_rms_{unit}", "amplitude": f"{quantity}_amplitude_{unit}"}


def order_columns(quantity: str) -> list[str]:
    """Names of the order-amplitude columns (the registry's order metrics of the
    quantity), in :data:`~mountopt.metrics.ORDERS` order."""
    return [f"{quantity}_order_{o:g}" for o in ORDERS]


def order_row(sol: PeriodicSolution, quantity: str) -> dict:
    """Overall level and order amplitudes of ``quantity`` in one periodic solution
    (the registry's RMS, amplitude and order reductions of its signal)."""
    cols = columns(quantity)
    signal = next(s for s in sol.signals if s.stem == quantity and s.spectrum)
    ctx = NumericCycle(sol)
    row = {cols["rms"]: float(RMS(signal.column).value(ctx)),
           cols["amplitude"]: float(Amplitude(signal.column).value(ctx))}
    spectra = metrics_for([signal])
    row.update({c: float(spectra[c].value(ctx)) for c in order_columns(quantity)})
    return row


def order_map(solver, speeds_rpm: Iterable[float], quantity: str = DEFAULT_QUANTITY,
              params: np.ndarray | None = None, solutions: list | None = None,
              progress: bool = False) -> pd.DataFrame:
    """Order map of ``quantity`` over ``speeds_rpm`` (r/min), one row per speed.

    Parameters
    ----------
    solver
        A periodic solver (``CollocationSolver`` or ``ShootingSolver``).
    speeds_rpm
        Mean crank speeds (r/min), solved in the order given (sorted lists make the
        continuation steps short).
    quantity
        One of :data:`QUANTITIES`.
    params
        Parameter vector (default: the model's own).
    solutions
        If a list is given, the periodic solutions are appended to it.
    progress
        Show a progress bar (speeds solved) on stderr.

    Returns
    -------
    DataFrame with columns ``speed_rpm``, ``converged``, ``load_torque_Nm``,
    ``<quantity>_rms_<unit>``, ``<quantity>_amplitude_<unit>``, one
    ``<quantity>_order_<n>`` per engine order and ``message``. A speed whose solve did
    not converge has ``converged`` False and NaN values (empty in a CSV).
    ``attrs``: ``quantity``, ``unit``, ``orders``.
    """
    check_quantity(quantity)
    if quantity in LATERAL_QUANTITIES and not solver.model.lateral:
        raise MountoptInputError(f"quantity = {quantity!r}: needs lateral block motion "
                                 "(--set model.lateral=true)")
    speeds = [float(s) for s in speeds_rpm]
    ops = [OperatingPoint.from_rpm(s) for s in speeds]
    value_cols = ["load_torque_Nm", *columns(quantity).values(), *order_columns(quantity)]
    rows = []
    bar = progress_bar(len(speeds), "orders", enabled=progress, unit="speed")
    for rpm, sol in zip(speeds, continuation(solver, ops, params=params), strict=True):
        bar.update()
        if solutions is not None:
            solutions.append(sol)
        row = {"speed_rpm": rpm, "converged": bool(sol.converged)}
        if sol.converged:
            row["load_torque_Nm"] = sol.load_torque
            row.update(order_row(sol, quantity))
        else:
            row.update(dict.fromkeys(value_cols, np.nan))
        row["message"] = sol.message
        rows.append(row)
    bar.close()
    table = pd.DataFrame(rows, columns=["speed_rpm", "converged", *value_cols, "message"])
    table.attrs.update(quantity=quantity, unit=QUANTITIES[quantity], orders=ORDERS.copy())
    return table


def block_modes(model) -> list[tuple[str, float]]:
    """Undamped natural frequencies (Hz) of the block on its mounts, named by mode.

    From :func:`mountopt.model.modal.named_modes` (crank locked to the block): each
    mode is named "roll", "bounce" (or "lateral", with ``model.lateral``) after the
    coordinate with the largest share of its kinetic energy.
    """
    from .model.modal import named_modes
    from .model.params import Params

    P = Params(model.param_keys, model.p0)
    return [(name, w / (2 * np.pi)) for name, w in
            named_modes(P, model.engine.model.formulation, model.lateral)]
