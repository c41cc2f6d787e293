"""Periodic steady state of the engine over one 4-stroke cycle.

Every method keeps to the contract of :mod:`.base` (``PeriodicSolver``); ``METHODS``
is the registry the CLI and the tests iterate over, ``MESSAGES`` the fixed table of
reasons a solve ends.
"""

from mountopt.errors import NotConvergedError
from mountopt.solvers.periodic.base import PeriodicSolver
from mountopt.solvers.periodic.collocation import CollocationLayout, CollocationSolver
from mountopt.solvers.periodic.shooting import ShootingSolver
from mountopt.solvers.periodic.solution import CYCLE, MESSAGES, OperatingPoint, PeriodicSolution

__all__ = ["CYCLE", "MESSAGES", "METHODS", "CollocationLayout", "CollocationSolver",
           "NotConvergedError", "OperatingPoint", "PeriodicSolution", "PeriodicSolver",
           "ShootingSolver"]

#: Periodic methods by name (the CLI and tests iterate over this registry).
METHODS: dict[str, type[PeriodicSolver]] = {"collocation": CollocationSolver,
                                            "shooting": ShootingSolver}
