"""The collocation Newton solver's structured parts against CasADi's generic ones.

* The Jacobian Newton factorises, assembled from per-point blocks (mountopt.solvers.periodic.
  pointwise) plus the constant affine part, equals CasADi's own AD Jacobian of the
  whole residual expression to 1e-12 relative, at random points, for the planar model
  with and without lateral motion, speed and load modes; and the blocks Newton
  scatters into its stage matrices equal the blocks of that generic Jacobian.
* A solve gives the same answer as CasADi's Newton rootfinder on the generic
  residual (the former method), to the solver tolerance.
* Compiled per-point code gives the same residual and Jacobian as interpreted code.
* Outputs are evaluated only when read, and only those asked for; a non-finite
  output read later turns the solution to not converged.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.errors import NotConvergedError
from mountopt.infra.compiled import find_compiler
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

RPM = 3000.0


@pytest.fixture(scope="module", params=[False, True], ids=["planar", "lateral"])
def model(request):
    return build_model(load_engine(None, {"model.lateral": request.param}))


@pytest.fixture(scope="module")
def solver(model):
    return CollocationSolver(model, n_intervals=12)


def _generic_jacobian(solver, mode, w, p, target):
    """CasADi's AD Jacobian of the whole MX residual expression (no structure used)."""
    ws = ca.MX.sym("w", solver.n_w)
    g = solver.residual_expression(mode, ws, ca.DM(p), target)
    return np.array(ca.densify(ca.Function("generic_jac", [ws], [ca.jacobian(g, ws)])(w)))


def _random_point(solver, model, rng):
    """A cold-start guess with every unknown perturbed by 5 % of its typical size and
    randomly perturbed parameters: a point away from any solution."""
    op = OperatingPoint.from_rpm(RPM * (0.8 + 0.4 * rng.random()))
    w = solver.initial_guess(op, model.p0)
    w = w + 0.05 * solver.variable_scale() * rng.standard_normal(w.size)
    p = model.p0 * (1 + 0.1 * rng.uniform(-1, 1, model.p0.size))
    return op, w, p


@pytest.mark.parametrize("mode", ["speed", "load"])
def test_structured_jacobian_equals_generic(model, solver, mode):
    rng = np.random.default_rng(7)
    for _ in range(3):
        op, w, p = _random_point(solver, model, rng)
        target = 4 * np.pi / op.speed_rad_s if mode == "speed" else 30.0 + 10 * rng.random()
        generic = _generic_jacobian(solver, mode, w, p, target)
        structured = solver.jacobian_matrix(mode, w, p, target).toarray()
        scale = np.max(np.abs(generic))
        assert np.max(np.abs(structured - generic)) <= 1e-12 * scale
        # What Newton factorises: its own scatter into the blocks of the linear algebra.
        system = solver._system(mode)
        system.set_parameters(p, target)
        newton_blocks = system.blocks(w)
        generic_blocks = solver.structured.blocks_from_matrix(generic)
        for name in ("M", "L", "G", "E0", "E", "F", "H", "anchor"):
            a, b = getattr(newton_blocks, name), getattr(generic_blocks, name)
            assert np.max(np.abs(a - b), initial=0.0) <= 1e-12 * scale, name


def _assert_same_as_rootfinder(model, solver, rpm: float):
    """Newton's solution equals CasADi's rootfinder's (from the same guess) to 1e-8 of
    each unknown's typical size; the Newton solution."""
    op = OperatingPoint.from_rpm(rpm)
    sol = solver.solve(op).require_converged()
    rf = solver.mode("speed")[0]
    w0 = solver.initial_guess(op, model.p0)
    ref = np.array(rf(w0, np.concatenate([model.p0, [4 * np.pi / op.speed_rad_s]]))).ravel()
    assert rf.stats()["success"]
    assert np.max(np.abs(sol.raw - ref) / solver.variable_scale()) < 1e-8
    return sol


def test_solve_equals_casadi_rootfinder(model, solver):
    """The Newton solve and CasADi's rootfinder on the generic residual (the former
    method) both stop at scaled residual <= 1e-10, with converging iterations: their
    solutions agree to far better than the 1e-8 (relative to each unknown's typical
    size) asserted."""
    sol = _assert_same_as_rootfinder(model, solver, RPM)
    assert sol.residual <= solver.tol


@pytest.mark.parametrize("rpm", [1200.0, 3000.0])
@pytest.mark.parametrize("n_intervals,degree,scheme", [(15, 2, "radau"), (30, 3, "radau"),
                                                       (30, 4, "legendre")])
def test_same_answer_as_the_former_solver_on_other_meshes(n_intervals, degree, scheme, rpm):
    """The mesh study's meshes and speeds: the new Newton and CasADi's rootfinder (the
    former method) solve the same equations to the same tolerance, so the
    discretisation errors of docs/periodic.md section 6 are unchanged. Both iterations
    converge quadratically near the end; asserted 1e-8 of each unknown's size."""
    model = build_model(load_engine())
    solver = CollocationSolver(model, n_intervals=n_intervals, degree=degree, scheme=scheme)
    _assert_same_as_rootfinder(model, solver, rpm)


def test_reused_factorisation_gives_the_same_answer(model, solver):
    """A warm start from the last solution begins with its factorisation (simplified
    Newton across solves); a warm start from an older one with a new Jacobian. Same
    solution to the tolerance either way."""
    near = solver.solve(OperatingPoint.from_rpm(RPM - 50.0)).require_converged()
    op = OperatingPoint.from_rpm(RPM)
    reused = solver.solve(op, warm=near).require_converged()
    assert solver.last_stats["reused_factorisation"]
    other = solver.solve(OperatingPoint.from_rpm(RPM + 100.0))
    fresh = solver.solve(op, warm=near).require_converged()
    assert other.converged and not solver.last_stats["reused_factorisation"]
    assert np.max(np.abs(reused.raw - fresh.raw) / solver.variable_scale()) < 1e-8


@pytest.mark.skipif(find_compiler() is None, reason="no C compiler")
def test_compiled_equals_interpreted(model, tmp_path, monkeypatch):
    monkeypatch.setenv("MOUNTOPT_CACHE", str(tmp_path))
    plain = CollocationSolver(model, n_intervals=12, jit=False)
    compiled = CollocationSolver(model, n_intervals=12, jit=True)
    rng = np.random.default_rng(3)
    op, w, p = _random_point(plain, model, rng)
    target = 4 * np.pi / op.speed_rad_s
    for s in (plain, compiled):
        s._system("speed").set_parameters(p, target)
    assert compiled.jit_notice is None, compiled.jit_notice
    assert list(tmp_path.glob("*.so")), "nothing compiled into the cache"
    a, b = plain._system("speed"), compiled._system("speed")
    r_a, r_b = a.residual(w).copy(), b.residual(w).copy()
    assert np.max(np.abs(r_a - r_b)) <= 1e-12 * np.max(np.abs(r_a))
    for name in ("M", "G"):
        x, y = getattr(a.blocks(w), name), getattr(b.blocks(w), name)
        assert np.max(np.abs(x - y)) <= 1e-12 * np.max(np.abs(x)), name
    sa, sb = plain.solve(op, params=p), compiled.solve(op, params=p)
    assert sa.converged and sb.converged
    assert np.max(np.abs(sa.raw - sb.raw) / plain.variable_scale()) < 1e-8
    cols = ["mount_a_force_N", "theta_ddot"]
    np.testing.assert_allclose(sb.outputs[cols].to_numpy(), sa.outputs[cols].to_numpy(),
                               rtol=1e-9, atol=1e-9 * np.max(np.abs(sa.outputs[cols])))


def test_outputs_only_when_read_and_only_those_asked_for(model, solver):
    calls = []
    op = OperatingPoint.from_rpm(RPM)
    sol = solver.solve(op, outputs=["mount_a_force_N", "mount_b_force_N"])
    inner = sol.output_evaluator

    def counting(names):
        calls.append(list(names))
        return inner(names)

    sol.output_evaluator = counting
    assert calls == [], "a solve evaluates no outputs"
    a = sol.column("mount_a_force_N")
    assert calls == [["mount_a_force_N", "mount_b_force_N"]]
    sol.column("mount_b_force_N")
    assert len(calls) == 1, "evaluated together, once"
    sol.column("gas_torque_Nm")  # not requested: evaluated alone
    assert calls[-1] == ["gas_torque_Nm"]
    # The values are the model's outputs at the sample states (independent evaluation).
    u = np.array([sol.load_torque, 0.0])
    direct = np.array([float(model.outputs(x, model.p0, u)[0]) for x in sol.states[::37]])
    np.testing.assert_allclose(a[::37], direct, rtol=1e-12, atol=1e-9)
    assert list(sol.outputs.columns) == model.output_names


def test_non_finite_output_read_later_is_not_converged(model, solver):
    sol = solver.solve(OperatingPoint.from_rpm(RPM))
    assert sol.converged
    inner = sol.output_evaluator

    def broken(names):
        values = inner(names)
        values[3, 0] = np.nan
        return values

    sol.output_evaluator = broken
    metrics = compute_metrics(sol, names=["mount_a_force_amplitude_N"])
    assert metrics["converged"] is False
    assert not sol.converged and sol.status == "non_finite"
    assert "outputs mount_a_force_N" in sol.message
    with pytest.raises(NotConvergedError, match="did not converge"):
        sol.require_converged()


def test_unknown_output_request_is_an_input_error(solver):
    from mountopt.errors import MountoptInputError

    with pytest.raises(MountoptInputError, match="outputs = 'no_such_output'"):
        solver.solve(OperatingPoint.from_rpm(RPM), outputs=["no_such_output"])
