"""No result marked converged holds a NaN or an infinity, at the ends of every
documented input range (issue 11, "Non-finite results").

Every numeric engine key is set, alone, to each end of its plausible range (the schema
of docs/engine_format.md; an open end ``> 0`` is approached as 1e-9 of the nominal),
and the periodic steady state is solved on a coarse mesh. Many ends are not running
engines (a massless crank, a 1e12 N/m mount): the solve may fail, and then it must
say so; if it claims convergence, every state, output and metric is finite. The
solver's own checks are what is tested, so the solve is deliberately not helped.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mountopt.description.engine import EngineError, field_info, load_engine
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.runs.orders import order_map
from mountopt.runs.sweep import sweep
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

ENGINE = load_engine()
KEYS = [k for k in ENGINE.numeric_keys() if k != "operation.speed_rpm"]


def _ends(key: str) -> list[float]:
    nominal = float(ENGINE.get(key))
    ends = []
    for meta in field_info(key).metadata:
        for attr in ("ge", "le"):
            v = getattr(meta, attr, None)
            if v is not None:
                ends.append(float(v))
        for attr, sign in (("gt", 1.0), ("lt", -1.0)):
            v = getattr(meta, attr, None)
            if v is not None:  # an open end: approached, not reached
                ends.append(float(v) + sign * 1e-9 * max(abs(nominal), 1e-9))
    return [v for v in ends if math.isfinite(v)]


CASES = [(k, v) for k in KEYS for v in _ends(k)]


@pytest.fixture(scope="module")
def solver():
    return CollocationSolver(build_model(ENGINE), n_intervals=12, max_iter=15)


def test_every_key_has_a_finite_documented_range():
    bounded = {k for k, _ in CASES}
    assert len(CASES) > 60
    # Every physical value has both ends (flags and labels excepted).
    one_sided = [k for k in KEYS if len(_ends(k)) < 2 and k not in (
        "gas.load", "counterweights.angle")]
    assert not one_sided, one_sided
    assert bounded


@pytest.mark.slow
def test_converged_means_finite_at_every_range_end(solver):
    model = solver.model
    claimed = 0
    for key, value in CASES:
        try:
            p = model.params({key: value})
        except EngineError:
            continue  # refused as an input combination (one line, tested elsewhere)
        sol = solver.solve(OperatingPoint.from_rpm(3000.0), params=p)
        m = compute_metrics(sol)
        if sol.converged:
            claimed += 1
            assert np.all(np.isfinite(sol.states)), (key, value)
            assert np.all(np.isfinite(sol.outputs.to_numpy())), (key, value)
        if m["converged"]:
            numbers = [v for v in m.values() if isinstance(v, float)]
            assert numbers and all(math.isfinite(v) for v in numbers), (key, value)
        else:
            assert sol.message and set(m) == {"converged", "status", "message", "method"}
    assert claimed > len(CASES) // 3  # most ends are still running engines


@pytest.mark.slow
def test_sweep_and_order_rows_at_the_stiffness_ends(tmp_path, solver):
    lo, hi = _ends("mounts.k")
    table = sweep(None, {"mounts.k": [lo, hi]}, speeds_rpm=[3000.0], out=tmp_path / "s.csv")
    metric_cols = table.columns[table.columns.get_loc("solve_time_s") + 1:]
    ok = table["converged"].to_numpy(bool)
    assert np.all(np.isfinite(table.loc[ok, metric_cols].to_numpy(float)))
    assert table.loc[~ok, metric_cols].isna().all(axis=None)
    for k in (lo, hi):
        rows = order_map(solver, [3000.0], "transmitted_force",
                         params=solver.model.params({"mounts.k": k}))
        good = rows["converged"].to_numpy(bool)
        values = rows.drop(columns=["speed_rpm", "converged", "message"]).to_numpy(float)
        assert np.all(np.isfinite(values[good])) and np.all(np.isnan(values[~good]))
