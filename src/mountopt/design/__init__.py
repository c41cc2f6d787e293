"""Design optimisation of mounts, counterweights and flywheel (IPOPT via CasADi)."""

from mountopt.design.design import ALIASES, DEFAULT_BOUNDS, DesignVariable
from mountopt.design.problem import OptimizationResult, OptimizationSpec, optimize

__all__ = ["ALIASES", "DEFAULT_BOUNDS", "DesignVariable", "OptimizationResult",
           "OptimizationSpec", "optimize"]
