"""The metric registry: one declaration, the same value everywhere.

* A metric registered alone (nothing else edited) appears in ``periodic --json``, as a
  sweep column, as an optimiser target and as a Pareto objective, with the same value
  everywhere.
* Every registered metric's symbolic value (the design NLP's expression, direct
  max/min) equals its numeric value (``compute_metrics``) at the baseline and at a
  random design.

Tolerances. The symbolic and numeric evaluations perform the same arithmetic on the
same samples (interpolated states, outputs at those states, the same quadrature), in
a different order: they differ by rounding, ~1e-15 relative to the size of the
terms. A metric that cancels (the mean of a momentum-balanced force, the half orders
that an in-phase twin does not excite) is compared against the size of its signal,
not its own near-zero value. 1e-8 (the issue's bound) leaves a margin of 1e6 on the
rounding. Between the CLI, the sweep, the optimiser and Pareto the metric is the
same function of the same solution (the optimiser's value is a periodic re-solve at
the baseline design, converged to the Newton tolerance 1e-10 scaled): 1e-9.
"""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.design.expressions import SymbolicCycle
from mountopt.metrics import Metric, compute_metrics, metrics_for, register, unregister
from mountopt.metrics.reductions import Order
from mountopt.model import build_model
from mountopt.runs.sweep import sweep
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

NEW = "mount_a_third_order_N"
RPM = 3000.0


def cli(*args: str):
    try:  # click < 8.2 mixes stderr into the output unless told not to
        runner = CliRunner(mix_stderr=False)
    except TypeError:
        runner = CliRunner()
    return runner.invoke(main, list(args))


@pytest.fixture
def third_order():
    """Mount A's force, engine order 3, registered alone (and removed afterwards)."""
    metric = register(Metric(NEW, "N", "mount A force, 3rd order",
                             Order("mount_a_force_N", 3.0)))
    yield metric
    unregister(NEW)


def test_a_metric_registered_alone_is_found_everywhere(third_order, tmp_path):
    # periodic --json
    res = cli("periodic", "--speed-rpm", f"{RPM:g}", "--json")
    assert res.exit_code == 0, res.output
    direct = json.loads(res.output)[NEW]
    assert direct > 1.0  # a real order of the mount force (N), not a zero
    # a sweep column (one point, serial: the registry lives in this process)
    table = sweep(None, {"mounts.k": [250000.0]}, speeds_rpm=[RPM], out=tmp_path / "s.csv")
    assert NEW in table.columns
    assert table[NEW].iloc[0] == pytest.approx(direct, rel=1e-9)
    assert NEW in pd.read_csv(tmp_path / "s.csv").columns
    # an optimiser target: the baseline value it reports is the same metric
    res = cli("optimize", "--target", f"min:{NEW}", "--speed-rpm", f"{RPM:g}", "--json",
              "--intervals", "60")
    assert res.exit_code == 0, res.output + res.stderr
    data = json.loads(res.output)
    assert data["objective_metrics"] == [NEW]
    assert data["metrics_baseline"][0][NEW] == pytest.approx(direct, rel=1e-9)
    assert data["metrics_optimum"][0][NEW] < direct
    # a Pareto objective
    out = tmp_path / "front.csv"
    res = cli("pareto", "--objectives", f"mount-force,{NEW}", "--points", "3",
              "--speed-rpm", f"{RPM:g}", "--out", str(out))
    assert res.exit_code == 0, res.output + res.stderr
    front = pd.read_csv(out)
    assert f"objective_{NEW}" in front.columns
    assert front[f"baseline_objective_{NEW}"].iloc[0] == pytest.approx(direct, rel=1e-9)


def test_unregistered_metric_is_gone(third_order):
    engine = build_model(load_engine())
    assert NEW in metrics_for(engine.signals, engine.vectors)
    unregister(NEW)
    assert NEW not in metrics_for(engine.signals, engine.vectors)


def _symbolic_values(solver: CollocationSolver, sol, names: list[str]) -> dict:
    """The NLP expressions of ``names`` (direct max/min) evaluated at a solution."""
    w, p = ca.MX.sym("w", solver.n_w), ca.MX.sym("p", len(solver.model.p0))
    cycle = SymbolicCycle(solver, w, p, sol.period, None, "t")
    available = metrics_for(solver.model.signals, solver.model.vectors)
    f = ca.Function("m", [w, p], [ca.vertcat(*[cycle.value(available[n]) for n in names])])
    return dict(zip(names, np.array(f(sol.raw, sol.params)).ravel(), strict=True))


def _scale(sol, metric: Metric, value: float) -> float:
    """Size of the terms behind a metric: its value, or its signals' largest sample."""
    sizes = [abs(value)] + [float(np.max(np.abs(sol.column(c)))) for c in metric.signals]
    return max(*sizes, np.finfo(float).tiny)


@pytest.mark.parametrize("lateral", [False, True], ids=["planar", "lateral"])
def test_symbolic_equals_numeric_for_every_metric(lateral):
    engine = load_engine(None, {"model.lateral": lateral})
    model = build_model(engine)
    solver = CollocationSolver(model)
    available = metrics_for(model.signals, model.vectors)
    assert len(available) > 100
    rng = np.random.default_rng(7)
    designs = [{}, {"mounts.k": float(rng.uniform(1.5e5, 4e5)),
                    "mounts.c": float(rng.uniform(500, 4000)),
                    "counterweights.mass": float(rng.uniform(0.3, 0.9)),
                    "masses.crank_flywheel_inertia": float(rng.uniform(0.05, 0.15))}]
    for design in designs:
        sol = solver.solve(OperatingPoint.from_rpm(RPM), params=model.params(design))
        assert sol.converged, sol.message
        numeric = compute_metrics(sol)
        symbolic = _symbolic_values(solver, sol, list(available))
        errors = {n: abs(symbolic[n] - numeric[n]) / _scale(sol, m, numeric[n])
                  for n, m in available.items()}
        assert all(np.isfinite(list(errors.values())))
        worst = max(errors, key=errors.get)
        assert errors[worst] < 1e-8, (worst, errors[worst], symbolic[worst], numeric[worst])
