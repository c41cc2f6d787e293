"""Order maps: engine-order amplitudes of an output against crank speed.

At each speed the periodic steady state is solved (continuation along the speed list,
:func:`mountopt.solvers.periodic.continuation.continuation`, each solve warm-started from the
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

from mountopt.errors import MountoptInputError
from mountopt.infra.progress import progress_bar
from mountopt.metrics import ORDERS, NumericCycle, metrics_for
from mountopt.metrics.reductions import RMS, Amplitude
from mountopt.model.signals import Signal, planar_signals
from mountopt.solvers.periodic import OperatingPoint, PeriodicSolution
from mountopt.solvers.periodic.continuation import continuation


def quantities(signals: list[Signal]) -> dict[str, str]:
    """Quantities an order map can take for a model with these signals: the signals it
    publishes with ``spectrum`` (stem -> unit suffix of its columns)."""
    return {s.stem: s.column[len(s.stem) + 1:] for s in signals if s.spectrum}


def _planar(lateral: bool) -> list[Signal]:
    states, outputs, _ = planar_signals(lateral)
    return [*outputs, *states]


#: Quantities of the planar model's order maps (with lateral motion); other models'
#: come from their own signals (:func:`quantities`).
QUANTITIES = quantities(_planar(True))
#: quantities that need the lateral degree of freedom
LATERAL_QUANTITIES = tuple(q for q in QUANTITIES if q not in quantities(_planar(False)))
DEFAULT_QUANTITY = "transmitted_force"


def default_quantity(signals: list[Signal]) -> str:
    """The quantity an order map shows unless told: the total transmitted force (the
    planar model's ``transmitted_force``; a spatial engine's vertical component
    ``transmitted_force_z``), else the first quantity the model publishes."""
    names = list(quantities(signals))
    for name in (DEFAULT_QUANTITY, f"{DEFAULT_QUANTITY}_z"):
        if name in names:
            return name
    return names[0]


def check_quantity(quantity: str, signals: list[Signal] | None = None) -> str:
    """``quantity`` if the model (``signals``; default the planar model) has it."""
    allowed = QUANTITIES if signals is None else quantities(signals)
    if quantity not in allowed:
        hint = (" (--set model.lateral=true)" if signals is not None
                and quantity in LATERAL_QUANTITIES else "")
        raise MountoptInputError(f"quantity = {quantity!r}: must be one of "
                                 + ", ".join(allowed) + hint)
    return quantity


def columns(quantity: str, signals: list[Signal] | None = None) -> dict[str, str]:
    """Names of the overall-level columns: ``{"rms": ..., "amplitude": ...}``."""
    allowed = QUANTITIES if signals is None else quantities(signals)
    unit = allowed[check_quantity(quantity, signals)]
    return {"rms": f"{quantity}_rms_{unit}", "amplitude": f"{quantity}_amplitude_{unit}"}


def order_columns(quantity: str) -> list[str]:
    """Names of the order-amplitude columns (the registry's order metrics of the
    quantity), in :data:`~mountopt.metrics.ORDERS` order."""
    return [f"{quantity}_order_{o:g}" for o in ORDERS]


def order_row(sol: PeriodicSolution, quantity: str) -> dict:
    """Overall level and order amplitudes of ``quantity`` in one periodic solution
    (the registry's RMS, amplitude and order reductions of its signal)."""
    cols = columns(quantity, sol.signals)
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
    signals = getattr(getattr(solver, "model", None), "signals", None)
    check_quantity(quantity, signals)
    speeds = [float(s) for s in speeds_rpm]
    ops = [OperatingPoint.from_rpm(s) for s in speeds]
    value_cols = ["load_torque_Nm", *columns(quantity, signals).values(),
                  *order_columns(quantity)]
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
    table.attrs.update(quantity=quantity, unit=quantities(signals)[quantity],
                       orders=ORDERS.copy())
    return table


def block_modes(model) -> list[tuple[str, float]]:
    """Undamped natural frequencies (Hz) of the block on its mounts, named by mode.

    Crank locked to the block. The planar model's modes are named "roll", "bounce" (or
    "lateral") after the coordinate with the largest share of their kinetic energy
    (:func:`mountopt.model.modal.named_modes`); a spatial model's after their dominant
    direction (x, y, z, rx, ry, rz; :func:`mountopt.model.modes.engine_modes`).
    """
    return model.engine.parts.body.named_modes(model)
