"""Periodic steady state of the engine over one 4-stroke cycle."""

from .collocation import CollocationSolver
from .shooting import ShootingSolver
from .solution import CYCLE, NotConvergedError, OperatingPoint, PeriodicSolution

__all__ = ["CYCLE", "CollocationSolver", "NotConvergedError", "OperatingPoint",
           "PeriodicSolution", "ShootingSolver", "METHODS"]

#: Periodic methods by name (the CLI and tests iterate over this registry).
METHODS = {"collocation": CollocationSolver, "shooting": ShootingSolver}
