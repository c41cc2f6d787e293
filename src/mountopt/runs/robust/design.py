"""Robust design: the optimum of the worst case (or mean + K std) over tolerance
scenarios, set beside the nominal optimum and its own worst case."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mountopt.design.problem import (
    DesignProblem,
    OptimizationResult,
    OptimizationSpec,
    multistart,
    optimize,
)
from mountopt.metrics import compute_metrics
from mountopt.runs.robust.sampling import sample
from mountopt.runs.robust.tolerances import ToleranceSet


def scenarios(ts: ToleranceSet, method: str, n: int | None = None, seed: int = 0
              ) -> list[dict[str, tuple[str, float]]]:
    """Tolerance scenarios of a robust design: ``corners`` (2^d), or ``samples`` (a
    Latin hypercube of ``n``), as parameter changes (:meth:`ToleranceSet.scenario`)."""
    unit = sample("corners" if method == "corners" else "lhs", len(ts.factors), n, seed,
                  ts.factor_names)
    return [ts.scenario(v) for v in ts.values(unit)]


@dataclass
class RobustComparison:
    """The nominal and the robust optimum over the same scenarios.

    ``worst_nominal`` / ``worst_robust``: each objective metric's worst value over the
    scenarios x speeds at that design; ``violated_nominal``: the constraints the nominal
    optimum does not meet in some scenario (the robust one meets all, by construction).
    """

    nominal: OptimizationResult
    robust: OptimizationResult
    worst_nominal: dict[str, float] | None
    worst_robust: dict[str, float] | None
    violated_nominal: list[str]

    def to_dict(self) -> dict:
        return {"nominal": self.nominal.to_dict(), "robust": self.robust.to_dict(),
                "worst_case": {"nominal_optimum": self.worst_nominal,
                               "robust_optimum": self.worst_robust},
                "nominal_optimum_violates": self.violated_nominal}


def robust_design(engine, spec: OptimizationSpec, n_intervals: int | None = None,
                  progress=None) -> RobustComparison:
    """Optimise ``spec`` nominally (no scenarios) and robustly (``spec.scenarios``), and
    evaluate the nominal optimum in the robust problem's scenarios (its worst case and
    the constraints it breaks there)."""
    probe = DesignProblem(engine, replace(spec, scenarios=None, starts=1), n_intervals)
    nominal = multistart(probe) if spec.starts == 1 else optimize(
        engine, replace(spec, scenarios=None), n_intervals)
    worst_nominal, violated = None, []
    if nominal.converged:
        unit = np.array([v.to_unit(nominal.design[v.key]) for v in probe.variables])
        evals = [probe.evaluate_scenario(unit, sc) for sc in spec.scenarios or []]
        if all(e is not None for e in evals):
            worst_nominal = {m: max(compute_metrics(x, names=[m])[m] for e in evals
                                    for x in e["solutions"])
                             for m in nominal.objective_metrics}
            violated = [f"{label}, scenario {i}" for i, e in enumerate(evals)
                        for label in e["violations"]]
    robust = optimize(engine, spec, n_intervals, progress=progress)
    worst_robust = ({m: robust.worst_case(m) for m in robust.objective_metrics}
                    if robust.converged else None)
    return RobustComparison(nominal, robust, worst_nominal, worst_robust, violated)
