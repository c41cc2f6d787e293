"""Figures at the edge: matplotlib is imported only inside the plotting functions.

Shared layout rules: a legend sits beside its axes, never over the curves
(:func:`legend_beside`); a title is wrapped to the figure's width, never cut off
(:func:`wrap_title`).
"""

from __future__ import annotations

import re
import textwrap
from typing import Any


def legend_beside(ax: Any, **kw: Any) -> Any:
    """The legend of ``ax`` to the right of it, outside the plotting area (constrained
    layout makes room for it)."""
    kw.setdefault("fontsize", 8)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kw)


def wrap_title(text: str, width_in: float, fontsize: float = 12.0) -> str:
    """``text`` broken into lines that fit ``width_in`` inches at ``fontsize`` points
    (an average character is about 0.55 em wide)."""
    chars = max(20, int(width_in * 72 / (0.55 * fontsize)))
    return "\n".join(textwrap.wrap(text, chars)) or text


#: Axis labels of the table columns that are neither metrics nor engine keys.
COLUMN_LABELS = {"speed_rpm": "mean crank speed (r/min)"}


def axis_label(column: str) -> str:
    """Words and unit for a table column: a metric's from the metric registry
    (``transmitted force amplitude (N)``), an engine key's from the engine schema
    (``mounts.k: stiffness ... (N/m)``), never a bare key where either knows better.
    A Pareto column ``objective_<metric>`` is labelled as its metric."""
    from mountopt.description.engine import EngineError, field_info
    from mountopt.description.schema import meaning_of, unit_of
    from mountopt.metrics import metrics_for
    from mountopt.model.signals import planar_signals

    if column in COLUMN_LABELS:
        return COLUMN_LABELS[column]
    name = column.removeprefix("objective_").removeprefix("baseline_objective_")
    states, outputs, vectors = planar_signals(True)
    metric = metrics_for([*states, *outputs], vectors).get(name)
    if metric is not None:
        return metric.axis_label
    try:
        f = field_info(column)
    except EngineError:
        return column
    unit = unit_of(f)
    meaning = re.split(r"[,;(]", meaning_of(f))[0].strip()
    return f"{column}: {meaning}" + (f" ({unit})" if unit and unit != "-" else "")
