"""Design optimisation of mounts, counterweights and flywheel (IPOPT via CasADi)."""

from .design import ALIASES, DEFAULT_BOUNDS, DesignVariable
from .problem import OptimizationResult, OptimizationSpec, optimize

__all__ = ["ALIASES", "DEFAULT_BOUNDS", "DesignVariable", "OptimizationResult",
           "OptimizationSpec", "optimize"]
