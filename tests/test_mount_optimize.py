"""Mount-model parameters as design variables (issue 15, item 4): the optimiser tunes a
hydromount's inertia track through the same NLP as any engine key."""

from __future__ import annotations

import numpy as np

from mountopt.description.engine import load_engine
from mountopt.design import OptimizationSpec, optimize
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

HYD = {"mounts.model": "hydraulic", "mounts.piston_area": 5e-3,
       "mounts.compliance_upper": 8e-11, "mounts.compliance_lower": 1e-8,
       "mounts.track_inertance": 2e6, "mounts.track_resistance": 2e7}


def test_track_inertance_optimum_beats_a_grid():
    """Minimum transmitted force at 1000 r/min over the track inertance (constraints
    off, 24 intervals for both): IPOPT's optimum is no worse than the best of a 41-point
    log grid over the bounds (to the NLP's tolerance, 1e-8 of the objective) and lies
    between the grid minimum's neighbours (the objective is smooth and unimodal there)."""
    engine = load_engine().with_values(HYD)
    lo, hi = 5e5, 2e7
    spec = OptimizationSpec(free=["mounts.track_inertance"],
                            bounds={"mounts.track_inertance": (lo, hi)},
                            speeds_rpm=[1000.0], max_fluctuation=None,
                            max_static_roll=None, max_static_bounce=None,
                            isolation=False, damping_ratio=None)
    result = optimize(engine, spec, n_intervals=24)
    assert result.converged
    best = result.metrics_optimum[0]["transmitted_force_amplitude_N"]
    assert best < result.metrics_baseline[0]["transmitted_force_amplitude_N"]
    model = build_model(engine)
    solver = CollocationSolver(model, n_intervals=24)
    grid = np.geomspace(lo, hi, 41)
    values = [compute_metrics(solver.solve(OperatingPoint.from_rpm(1000), model.params(
        {"mounts.track_inertance": v}, validate=False)))["transmitted_force_amplitude_N"]
        for v in grid]
    i = int(np.argmin(values))
    assert best <= values[i] * (1 + 1e-8)
    assert grid[max(i - 1, 0)] <= result.design["mounts.track_inertance"] <= grid[i + 1]
