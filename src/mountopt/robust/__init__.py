"""Designs that survive production: tolerances, samples, statistics, Sobol' indices."""

from mountopt.robust.analysis import sobol_indices, statistics
from mountopt.robust.sampling import METHODS, sample
from mountopt.robust.tolerances import (
    Factor,
    Tolerance,
    ToleranceSet,
    parse_groups,
    parse_tolerance,
    resolve_tolerances,
)

__all__ = ["METHODS", "Factor", "Tolerance", "ToleranceSet", "parse_groups",
           "parse_tolerance", "resolve_tolerances", "sample", "sobol_indices", "statistics"]
