"""Samples of a tolerance study, in the factors' unit variables q in [0, 1].

``lhs``
    Latin hypercube of ``n`` points (scipy.stats.qmc, seeded): for statistics.
``sobol``
    Saltelli's scheme for first- and total-order Sobol indices (SALib): ``n`` base
    samples give ``n (d + 2)`` points, d the number of factors; ``n`` a power of 2.
``corners``
    The 2^d corners of the tolerance box (every factor at either end of its range;
    normal tolerances at their +-3 sigma truncation): for worst cases.
"""

from __future__ import annotations

import itertools

import numpy as np

from mountopt.errors import MountoptInputError

METHODS = ("lhs", "sobol", "corners")
#: More corners than this need --allow-large (2^12 solves).
MAX_CORNER_FACTORS = 12


def salib_problem(names: list[str]) -> dict:
    """SALib's problem description over the unit variables."""
    return {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}


def sample(method: str, n_factors: int, n: int | None, seed: int = 0,
           names: list[str] | None = None) -> np.ndarray:
    """Unit variables (rows: points, columns: factors) of ``method``."""
    if method not in METHODS:
        raise MountoptInputError(f"--method {method}: must be one of " + ", ".join(METHODS))
    if n_factors < 1:
        raise MountoptInputError("tolerances: at least one factor")
    if method == "corners":
        if n_factors > MAX_CORNER_FACTORS:
            raise MountoptInputError(
                f"--method corners: {n_factors} factors give 2^{n_factors} corners; at most "
                f"{MAX_CORNER_FACTORS} factors (group correlated keys with "
                "--tolerance-group, or use --method lhs)")
        return np.array(list(itertools.product([0.0, 1.0], repeat=n_factors)))
    if n is None or not (isinstance(n, int | np.integer) and n >= 2):
        raise MountoptInputError(f"--samples {n}: an integer >= 2")
    if method == "lhs":
        from scipy.stats import qmc

        return qmc.LatinHypercube(d=n_factors, seed=seed).random(int(n))
    if n & (n - 1):
        raise MountoptInputError(f"--samples {n}: Sobol' sampling needs a power of 2 "
                                 "(e.g. 256, 1024)")
    from SALib.sample import sobol as saltelli

    names = names or [f"f{i}" for i in range(n_factors)]
    return saltelli.sample(salib_problem(names), int(n), calc_second_order=False, seed=seed)
