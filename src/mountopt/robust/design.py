"""Robust design: the optimum of the worst case (or mean + K std) over tolerance
scenarios, set beside the nominal optimum and its own worst case."""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..metrics import compute_metrics
from ..optimize.problem import DesignProblem, OptimizationResult, OptimizationSpec, optimize
from .sampling import sample
from .tolerances import ToleranceSet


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
    nominal = optimize(engine, replace(spec, scenarios=None), n_intervals)
    problem = DesignProblem(engine, spec, n_intervals)
    worst_nominal, violated = None, []
    if nominal.converged:
        x = problem.start_at(nominal.design)
        if x is not None:
            unit = problem.layout.unit_design(x)
            sols = problem.solve_cases(unit)
            worst_nominal = {m: max(compute_metrics(sl, names=[m])[m] for sl in sols)
                             for m in nominal.objective_metrics}
            violated = [r["constraint"] for r in problem.violations(x)]
    runs = []
    for xs in problem.start_points():
        runs.append(problem.run(x0=xs))
        if progress is not None:
            progress.update(1)
    good = [r for r in runs if r.success]
    robust = problem.result(min(good, key=lambda r: r.f) if good else runs[0], runs)
    worst_robust = ({m: robust.worst_case(m) for m in robust.objective_metrics}
                    if robust.converged else None)
    return RobustComparison(nominal, robust, worst_nominal, worst_robust, violated)
