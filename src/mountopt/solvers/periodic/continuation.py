"""Walking a sequence of operating points, each solve warm-started from the last."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np

from mountopt.solvers.periodic.solution import OperatingPoint, PeriodicSolution


def continuation(solver, points: Iterable[OperatingPoint],
                 params: np.ndarray | None = None, max_halvings: int = 4
                 ) -> Iterator[PeriodicSolution]:
    """Solve ``points`` in order, seeding each solve with the previous solution.

    If a step fails from the previous solution, it is retried through intermediate
    points (the step halved up to ``max_halvings`` times) before it is reported as
    not converged; a failed point never seeds the next one.
    """
    prev: PeriodicSolution | None = None
    older: PeriodicSolution | None = None
    for op in points:
        guess = _secant(older, prev, op)
        sol = solver.solve(op, params=params, warm=guess if guess is not None else prev)
        if not sol.converged and guess is not None:
            sol = solver.solve(op, params=params, warm=prev)
        if not sol.converged and prev is not None:
            sol = _bridge(solver, prev, op, params, max_halvings) or sol
        if not sol.converged and prev is not None:
            cold = solver.solve(op, params=params)
            sol = cold if cold.converged else sol
        yield sol
        if sol.converged:
            older, prev = prev, sol


def _secant(older: PeriodicSolution | None, prev: PeriodicSolution | None,
            op: OperatingPoint) -> np.ndarray | None:
    """Linear extrapolation of the unknowns from the last two solutions (a secant
    predictor), for solvers whose unknowns are a fixed-length vector."""
    if older is None or prev is None or older.raw is None or prev.raw is None:
        return None
    if older.raw.shape != prev.raw.shape or not (
            older.operating_point.is_speed == prev.operating_point.is_speed == op.is_speed):
        return None
    if op.is_speed:
        s0, s1, s2 = older.mean_speed, prev.mean_speed, op.speed_rad_s
    else:
        s0, s1, s2 = older.load_torque, prev.load_torque, op.load_torque_Nm
    if s1 == s0:
        return None
    return prev.raw + (prev.raw - older.raw) * (s2 - s1) / (s1 - s0)


def _bridge(solver, prev, op, params, depth):
    """Reach ``op`` from ``prev`` through midpoints (speed or load)."""
    if depth == 0 or prev.operating_point.is_speed != op.is_speed:
        return None
    if op.is_speed:
        mid = OperatingPoint(speed_rad_s=0.5 * (prev.mean_speed + op.speed_rad_s))
    else:
        mid = OperatingPoint(load_torque_Nm=0.5 * (prev.load_torque + op.load_torque_Nm))
    half = solver.solve(mid, params=params, warm=prev)
    if not half.converged:
        half = _bridge(solver, prev, mid, params, depth - 1)
        if half is None:
            return None
    sol = solver.solve(op, params=params, warm=half)
    return sol if sol.converged else _bridge(solver, half, op, params, depth - 1)
