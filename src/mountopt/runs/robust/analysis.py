"""Statistics of a tolerance study and Sobol' sensitivity indices.

Statistics per metric over the converged samples: nominal value, mean, standard
deviation (ddof 1), 5th and 95th percentiles (linear interpolation) and the worst case
(the largest value: every metric of a tolerance study is one that a design wants
small). Sobol' indices by SALib's estimators (Saltelli 2010 for first order, Jansen
for total order) with bootstrap confidence intervals (``num_resamples``, 95 %).
"""

from __future__ import annotations

import numpy as np

from mountopt.errors import NotConvergedError
from mountopt.runs.robust.sampling import salib_problem


def statistics(values: np.ndarray, nominal: float) -> dict[str, float]:
    """``nominal``, ``mean``, ``std``, ``p5``, ``p95``, ``worst`` of finite ``values``."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise NotConvergedError("no converged sample: no statistics")
    return {"nominal": float(nominal), "mean": float(v.mean()),
            "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            "p5": float(np.percentile(v, 5)), "p95": float(np.percentile(v, 95)),
            "worst": float(v.max())}


def sobol_indices(names: list[str], values: np.ndarray, seed: int = 0,
                  num_resamples: int = 200) -> dict[str, dict[str, float]]:
    """First- and total-order indices per factor from a Saltelli sample's outputs:
    ``{factor: {"S1", "S1_conf", "ST", "ST_conf"}}`` (conf: half-width of the 95 %
    bootstrap interval). Every sample must have converged (Saltelli's estimators need
    the whole design)."""
    y = np.asarray(values, float)
    if not np.all(np.isfinite(y)):
        raise NotConvergedError(
            f"Sobol' indices: {int(np.sum(~np.isfinite(y)))} of {y.size} samples did not "
            "converge; the estimators need every sample")
    if np.ptp(y) <= 1e-12 * max(np.max(np.abs(y)), 1e-300):
        # A metric the tolerances do not move (e.g. a bounce that is zero by symmetry):
        # no variance to apportion; every index is zero.
        return {n: {"S1": 0.0, "S1_conf": 0.0, "ST": 0.0, "ST_conf": 0.0} for n in names}
    from SALib.analyze import sobol as sobol_analyze

    res = sobol_analyze.analyze(salib_problem(names), y, calc_second_order=False,
                                num_resamples=num_resamples, seed=seed)
    return {n: {"S1": float(res["S1"][i]), "S1_conf": float(res["S1_conf"][i]),
                "ST": float(res["ST"][i]), "ST_conf": float(res["ST_conf"][i])}
            for i, n in enumerate(names)}
