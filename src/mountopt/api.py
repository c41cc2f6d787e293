"""Convenience entry points: one call from an engine to a periodic solution."""

from __future__ import annotations

from typing import Any

from mountopt.description.engine import Engine, load_engine
from mountopt.errors import MountoptInputError
from mountopt.model import EngineModel, build_model
from mountopt.solvers.periodic import METHODS, OperatingPoint, PeriodicSolution


def make_solver(model: EngineModel, method: str = "collocation", **options: Any):
    """A periodic solver from the registry (``collocation`` or ``shooting``)."""
    if method not in METHODS:
        raise MountoptInputError(f"method = {method!r}: must be one of " + ", ".join(METHODS))
    return METHODS[method](model, **options)


def solve_periodic(engine: Engine | str | None = None, speed_rpm: float | None = None,
                   load_torque: float | None = None, method: str = "collocation",
                   overrides: dict[str, Any] | None = None, **options: Any
                   ) -> PeriodicSolution:
    """Periodic steady state of an engine at a speed (r/min) or a load torque (N m).

    With neither given, the engine's ``operation.speed_rpm`` is used.
    """
    if not isinstance(engine, Engine):
        engine = load_engine(engine, overrides)
    elif overrides:
        engine = engine.with_values(overrides)
    if speed_rpm is not None and load_torque is not None:
        raise MountoptInputError("give either speed_rpm or load_torque, not both")
    if load_torque is not None:
        op = OperatingPoint(load_torque_Nm=load_torque)
    else:
        op = OperatingPoint.from_rpm(engine.operation.speed_rpm if speed_rpm is None
                                     else speed_rpm)
    solver = make_solver(build_model(engine), method, **options)
    return solver.solve(op)
