"""Designs that survive production: tolerances, samples, statistics, Sobol' indices."""

from mountopt.runs.robust.analysis import sobol_indices, statistics
from mountopt.runs.robust.sampling import METHODS, sample
from mountopt.runs.robust.tolerances import (
    Factor,
    Tolerance,
    ToleranceSet,
    parse_groups,
    parse_tolerance,
    resolve_tolerances,
)

__all__ = ["METHODS", "Factor", "Tolerance", "ToleranceSet", "parse_groups",
           "parse_tolerance", "resolve_tolerances", "sample", "sobol_indices", "statistics"]
