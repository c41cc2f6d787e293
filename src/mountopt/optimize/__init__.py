"""Design optimisation of mounts, counterweights and flywheel (IPOPT via CasADi)."""

from mountopt.optimize.design import ALIASES, DEFAULT_BOUNDS, DesignVariable
from mountopt.optimize.problem import OptimizationResult, OptimizationSpec, optimize

__all__ = ["ALIASES", "DEFAULT_BOUNDS", "DesignVariable", "OptimizationResult",
           "OptimizationSpec", "optimize"]
