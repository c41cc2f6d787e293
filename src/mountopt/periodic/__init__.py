"""Periodic steady state of the engine over one 4-stroke cycle."""

from .collocation import CollocationSolver
from .solution import CYCLE, NotConvergedError, OperatingPoint, PeriodicSolution

__all__ = ["CYCLE", "CollocationSolver", "NotConvergedError", "OperatingPoint",
           "PeriodicSolution"]
