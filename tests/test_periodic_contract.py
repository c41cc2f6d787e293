"""The periodic-solver contract (mountopt.solvers.periodic.base), for every method in METHODS.

Same inputs, same result fields, same failure behaviour; and the collocation
residual's public structure (layout, point residual, affine part) checked against an
independent transcription of the collocation equations.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.errors import MountoptInputError, NotConvergedError
from mountopt.metrics import STATUS_FIELDS, compute_metrics
from mountopt.model import build_model
from mountopt.solvers.periodic import (
    CYCLE,
    MESSAGES,
    METHODS,
    CollocationSolver,
    OperatingPoint,
    PeriodicSolution,
    PeriodicSolver,
)

#: Light settings per method (the contract does not depend on the mesh).
OPTIONS = {"collocation": {"n_intervals": 24}, "shooting": {"n_samples": 240}}


@pytest.fixture(scope="module")
def model():
    return build_model(load_engine())


@pytest.fixture(scope="module")
def solved(model):
    """Each method at 3000 r/min (speed given) and at the load it finds (load given)."""
    out = {}
    for name, cls in METHODS.items():
        solver = cls(model, **OPTIONS[name])
        by_speed = solver.solve(OperatingPoint.from_rpm(3000.0))
        by_load = solver.solve(OperatingPoint(load_torque_Nm=by_speed.load_torque),
                               warm=by_speed)
        out[name] = (solver, by_speed, by_load)
    return out


def test_every_method_is_a_periodic_solver(model):
    assert set(METHODS) == {"collocation", "shooting"}
    for name, cls in METHODS.items():
        assert issubclass(cls, PeriodicSolver) and cls.method == name
        solver = cls(model, **OPTIONS[name])
        assert isinstance(solver.settings, dict) and solver.settings


@pytest.mark.parametrize("name", list(METHODS))
def test_same_result_fields(solved, name):
    solver, by_speed, by_load = solved[name]
    for sol in (by_speed, by_load):
        assert isinstance(sol, PeriodicSolution)
        assert sol.converged and sol.status == "converged" and sol.message == "converged"
        assert sol.method == name and sol.settings == solver.settings
        n = sol.theta.size
        assert sol.states.shape == (n, 6) and sol.weights.shape == (n,)
        assert sol.time.shape == (n,) and list(sol.outputs.columns) == solver.model.output_names
        assert sol.weights.sum() == pytest.approx(CYCLE, rel=1e-12)
        assert np.all(np.diff(sol.theta) > 0) and np.all(np.diff(sol.time) > 0)
    # Load given: the load is the input, the period the answer, the same state.
    assert by_load.load_torque == by_speed.load_torque
    assert by_load.period == pytest.approx(by_speed.period, rel=1e-6)
    names = {f.name for f in dataclasses.fields(by_speed)}
    other = solved["collocation" if name == "shooting" else "shooting"][1]
    assert names == {f.name for f in dataclasses.fields(other)}
    assert list(by_speed.samples().columns) == list(other.samples().columns)
    assert list(compute_metrics(by_speed)) == list(compute_metrics(other))


@pytest.mark.parametrize("name, rpm", [("collocation", 100.0), ("collocation", 200.0),
                                       ("shooting", 100.0)])
def test_same_failure_behaviour_crank_reverses(model, name, rpm):
    """Below idle the gas torque cannot carry the crank over compression: no running
    steady state. Every method says so, with a cause from MESSAGES, and no numbers.
    (Shooting at one of the speeds only: each of its failing Newton steps integrates
    the whole cycle, ~15 s.)"""
    sol = METHODS[name](model, **OPTIONS[name]).solve(OperatingPoint.from_rpm(rpm))
    assert sol.converged is False
    assert sol.status in MESSAGES and sol.status != "converged"
    assert sol.message and sol.message != "converged"
    metrics = compute_metrics(sol)
    assert set(metrics) == set(STATUS_FIELDS) and metrics["converged"] is False
    with pytest.raises(NotConvergedError, match="did not converge"):
        sol.require_converged()


def test_collocation_names_the_reversed_crank(model):
    sol = CollocationSolver(model, n_intervals=24).solve(OperatingPoint.from_rpm(100.0))
    assert sol.status == "reversed" and "crank" in sol.message
    assert np.min(sol.states[:, model.n_q]) < 0  # the state it found does turn backwards


@pytest.mark.parametrize("name", list(METHODS))
@pytest.mark.parametrize("bad", [{"tol": -1.0}, {"max_iter": 0}, {"tol": float("nan")}])
def test_bad_options_are_input_errors(model, name, bad):
    with pytest.raises(MountoptInputError):
        METHODS[name](model, **bad)


def _lagrange(nodes: np.ndarray, x: float) -> tuple[np.ndarray, np.ndarray]:
    """Values and derivatives at x of the Lagrange basis on ``nodes``."""
    n = nodes.size
    val, der = np.ones(n), np.zeros(n)
    for r in range(n):
        others = [m for m in range(n) if m != r]
        for m in others:
            val[r] *= (x - nodes[m]) / (nodes[r] - nodes[m])
        for q in others:
            term = 1.0 / (nodes[r] - nodes[q])
            for m in others:
                if m != q:
                    term *= (x - nodes[m]) / (nodes[r] - nodes[m])
            der[r] += term
    return val, der


@pytest.mark.parametrize("mode", ["speed", "load"])
def test_collocation_structure_is_the_collocation_equations(model, mode):
    """R(w) from the public pieces (A w + c target + placed point residuals) equals an
    independent transcription (Lagrange polynomials, the model's dynamics) at random
    unknowns: collocation d/dtheta z = [xdot[1:]; 1] / omega at every point,
    continuity and periodicity at every interval end, t(0) = 0 and t(4 pi) = T."""
    solver = CollocationSolver(model, n_intervals=8, degree=3)
    lay, nz, h = solver.layout, solver.nz, solver.h
    rng = np.random.default_rng(3)
    w = solver.initial_guess(OperatingPoint.from_rpm(3000.0), model.p0)
    w = w * (1 + 0.05 * rng.standard_normal(w.size))
    target = 0.04 if mode == "speed" else 35.0
    R = np.array(solver.residual(mode)(w, model.p0, target)).ravel()
    # The independent transcription.
    Z = lay.node_values(w)
    load, period = (w[-1], target) if mode == "speed" else (target, w[-1])
    nodes = np.concatenate([[0.0], solver.tau])
    scale = solver.residual_scale
    expect = np.zeros(solver.n_w)
    d = solver.d
    for k in range(solver.N):
        Zk = Z[k * (d + 1):(k + 1) * (d + 1)]
        for j in range(d):
            _, der = _lagrange(nodes, nodes[j + 1])
            theta = lay.theta_nodes[k * (d + 1) + 1 + j]
            z = Zk[j + 1]
            x = np.concatenate([[theta], z[:-1]])
            xdot = np.array(model.dynamics(x, model.p0, [load, 0.0])).ravel()
            f = np.concatenate([xdot[1:], [1.0]]) / z[solver.speed_row]
            row = (k * d + j) * nz
            expect[row:row + nz] = (der @ Zk - h * f) / scale
        val, _ = _lagrange(nodes, 1.0)
        nxt = Z[((k + 1) % solver.N) * (d + 1)].copy()
        if k == solver.N - 1:
            nxt[solver.time_row] += period
        row = lay.n_points * nz + k * nz
        expect[row:row + nz] = (val @ Zk - nxt) / scale
    expect[-1] = Z[0, solver.time_row] / scale[-1]
    np.testing.assert_allclose(R, expect, rtol=1e-10, atol=1e-10 * np.max(np.abs(expect)))
    # ... and the affine part alone is A w + c target (the point residuals removed).
    A, c = solver.affine(mode)
    phi = solver.point_residual()
    placed = np.zeros(solver.n_w)
    for i, (cols, rows) in enumerate(zip(lay.point_unknowns(), lay.point_rows(), strict=True)):
        theta = lay.theta_nodes[lay.col_idx[i]]
        placed[rows] = np.array(phi(w[cols], theta, load, model.p0)).ravel()
    affine = np.array(ca.mtimes(A, ca.DM(w)) + c * target).ravel()
    np.testing.assert_allclose(R - placed, affine, rtol=1e-12,
                               atol=1e-12 * np.max(np.abs(R)))
