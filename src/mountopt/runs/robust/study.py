"""A tolerance study: the sample run through the sweep machinery, then its statistics.

Point 0 of the table is the nominal design; points 1..n are the sample (``lhs``,
``sobol`` or ``corners``, :mod:`.sampling`), mapped from the factors' unit variables
to engine values by :meth:`ToleranceSet.values`. The table is a sweep table (resumable,
``--jobs``, Dask, one row per point, written as it goes); the statistics and Sobol'
indices are computed from it afterwards, so an interrupted run resumes and a finished
one can be analysed again without a solve.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mountopt.errors import NotConvergedError
from mountopt.runs.robust.analysis import sobol_indices, statistics
from mountopt.runs.robust.sampling import sample
from mountopt.runs.robust.tolerances import ToleranceSet
from mountopt.runs.sweep import sweep

#: Metrics summarised on screen unless ``metrics`` says otherwise (all are in the table
#: and in the JSON): objective aliases of :mod:`mountopt.metrics`, resolved per model.
DEFAULT_METRICS = (("mount-force", "amplitude"), ("mount-force", "rms"),
                   ("mount-force", "max-mount"), ("block-amplitude", "amplitude"),
                   ("speed-fluctuation", "amplitude"), ("static-roll", "amplitude"))


def default_metrics(available) -> list[str]:
    """:data:`DEFAULT_METRICS` as metric names of a model (those it has)."""
    from mountopt.metrics import objective_metric

    names = [objective_metric(a, fm, available) for a, fm in DEFAULT_METRICS]
    return list(dict.fromkeys(n for n in names if n in available))


@dataclass
class RobustnessResult:
    """A finished tolerance study.

    ``table``: one row per point (point 0 nominal); ``unit``: the factors' unit
    variables of points 1..n; ``summary``: metric -> statistics; ``sobol``: metric ->
    factor -> indices (``--method sobol`` only).
    """

    tolerances: ToleranceSet
    method: str
    table: pd.DataFrame
    unit: np.ndarray
    summary: dict[str, dict[str, float]]
    sobol: dict[str, dict[str, dict[str, float]]] | None = None
    failed: int = 0
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "samples": int(len(self.table) - 1), "method": self.method,
            "converged": int(len(self.table) - 1 - self.failed), "failed": self.failed,
            "factors": {f.name: list(f.keys) for f in self.tolerances.factors},
            "tolerances": {k: t.text for k, t in self.tolerances.tolerances.items()},
            "metrics": self.summary,
        }
        if self.sobol is not None:
            out["sobol"] = self.sobol
        return out


def robustness(tolerances: ToleranceSet, method: str = "lhs", n: int | None = 256,
               seed: int = 0, speeds_rpm: list[float] | None = None,
               out: str | Path | None = None, jobs: int = 1, scheduler: Any = None,
               progress: bool = False, jit: bool | str = "auto",
               retry_failed: bool = False) -> RobustnessResult:
    """Run the tolerance study and summarise it (see the module docstring).

    Statistics per metric over the converged samples; with ``sobol``, first- and
    total-order indices per factor (which need every sample converged). Several
    ``speeds_rpm`` make the speed a dimension of the table; the summary is then over
    every (sample, speed) pair, worst cases included.
    """
    ts = tolerances
    names = ts.factor_names
    unit = sample(method, len(names), n, seed, names)
    values = np.vstack([[ts.nominal[k] for k in ts.keys], ts.values(unit)])
    label = f"robust:{method}:{len(unit)}:{seed}"
    table = sweep(ts.engine, {k: values[:, i] for i, k in enumerate(ts.keys)},
                  speeds_rpm=speeds_rpm, sample=("points", label), jobs=jobs,
                  scheduler=scheduler, out=out, progress=progress, jit=jit,
                  retry_failed=retry_failed)
    n_points = len(values)
    table = table.sort_values("point").reset_index(drop=True)
    is_nominal = (table["point"] % n_points) == 0
    metric_cols = list(table.columns[table.columns.get_loc("solve_time_s") + 1:])
    nominal = table[is_nominal]
    if not nominal["converged"].astype(bool).all():
        raise NotConvergedError("the nominal design's periodic solve did not converge: "
                                f"{nominal['message'].iloc[0]}")
    samples = table[~is_nominal]
    ok = samples["converged"].astype(bool).to_numpy()
    summary = {}
    for col in metric_cols:
        summary[col] = statistics(samples[col].to_numpy(float)[ok],
                                  float(nominal[col].max()))
    result = RobustnessResult(ts, method, table, unit, summary, failed=int((~ok).sum()))
    if method == "sobol":
        result.sobol = {}
        for col in metric_cols:
            y = samples[col].to_numpy(float)
            if len(nominal) > 1:  # several speeds: the worst over the speeds per sample
                y = samples.groupby(samples["point"] % n_points)[col].max().to_numpy(float)
            result.sobol[col] = sobol_indices(names, y, seed=seed)
    if result.failed:
        result.notes.append(f"{result.failed} of {len(samples)} samples did not converge "
                            "and are left out of the statistics")
    return result
