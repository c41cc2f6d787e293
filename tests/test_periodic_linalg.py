"""The structured factorisation of the collocation Jacobian (mountopt.solvers.periodic.linalg).

It must solve every system with the solver's sparsity as accurately as a dense LU
with partial pivoting. Accuracy is measured by the normwise backward error
``eta(x) = |J x - b| / (|J| |x| + |b|)`` (infinity norms), the quantity a stable
solver keeps at a modest multiple of the machine epsilon whatever the conditioning;
the forward error is then bounded by cond(J) eta, so it is compared with the dense
LU's too. Matrices: random values on the solver's sparsity pattern (speed and load
modes, several meshes and seeds), the Jacobian at a cold start and the
ill-conditioned one at 100 r/min (cond ~1e14, where the crank nearly stops).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from mountopt.description.engine import load_engine
from mountopt.model import build_model
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint
from mountopt.solvers.periodic.linalg import SingularJacobian, StructuredSolver

EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def model():
    return build_model(load_engine())


def _backward_error(J, x, b):
    r = J @ x - b
    return np.max(np.abs(r)) / (np.max(np.sum(np.abs(J), axis=1)) * np.max(np.abs(x))
                                + np.max(np.abs(b)))


def _structured_solve(solver: CollocationSolver, J: np.ndarray, b: np.ndarray):
    s = solver.structured
    return s.factor(s.blocks_from_matrix(J)).solve(b)


def _check(solver, J, rng, backward_factor=20.0):
    """Solve ``J x = J x_true`` both ways; the structured solve's backward error within
    ``backward_factor`` of dense LU's (or of n eps, a rounding error of one row's
    product), its forward error within 10 times that of dense LU or of the bound
    cond(J) eta that its backward error implies."""
    x_true = rng.standard_normal(J.shape[0])
    b = J @ x_true
    x_s = _structured_solve(solver, J, b)
    x_d = scipy.linalg.lu_solve(scipy.linalg.lu_factor(J), b)
    eta_s, eta_d = _backward_error(J, x_s, b), _backward_error(J, x_d, b)
    assert eta_s <= backward_factor * max(eta_d, J.shape[0] * EPS), (eta_s, eta_d)
    err_s = np.max(np.abs(x_s - x_true)) / np.max(np.abs(x_true))
    err_d = np.max(np.abs(x_d - x_true)) / np.max(np.abs(x_true))
    cond = np.linalg.cond(J, p=np.inf)
    assert cond < 1e15, "a test matrix too ill-conditioned to compare anything on"
    assert err_s <= 10 * max(err_d, cond * eta_s), (err_s, err_d, cond)


@pytest.mark.parametrize("n_intervals,degree,scheme,spread", [
    (8, 4, "legendre", None), (9, 3, "radau", None), (60, 4, "legendre", 0.1)])
@pytest.mark.parametrize("mode", ["speed", "load"])
def test_random_values_on_the_solver_sparsity(model, n_intervals, degree, scheme, spread,
                                              mode):
    """Random values on every structural nonzero of the Jacobian (an odd N too: the
    folded ordering has an unpaired middle block). On short meshes the values are
    standard normal; on the default mesh each entry of a real Jacobian is multiplied
    by a random factor in [1 - spread, 1 + spread] (standard normal values there
    describe a violently unstable "dynamics" whose cycle matrix has a condition
    number beyond 1e19: nothing can be compared on it)."""
    solver = CollocationSolver(model, n_intervals=n_intervals, degree=degree, scheme=scheme)
    op = OperatingPoint.from_rpm(3000.0)
    w0 = solver.initial_guess(op, model.p0)
    target = 4 * np.pi / op.speed_rad_s if mode == "speed" else 35.0
    pattern = solver.jacobian_matrix(mode, w0, model.p0, target).tocoo()
    for seed in range(3):
        rng = np.random.default_rng(seed)
        J = np.zeros(pattern.shape)
        if spread is None:
            J[pattern.row, pattern.col] = rng.standard_normal(pattern.nnz)
        else:
            J[pattern.row, pattern.col] = pattern.data * rng.uniform(
                1 - spread, 1 + spread, pattern.nnz)
        _check(solver, J, rng)


@pytest.mark.parametrize("rpm", [3000.0, 1200.0, 100.0])
def test_the_solver_jacobians(model, rpm):
    """The Jacobians Newton meets: a cold start at 3000 and 1200 r/min, and the nearly
    singular one at 100 r/min (the crank nearly stops over compression)."""
    solver = CollocationSolver(model, n_intervals=24)
    op = OperatingPoint.from_rpm(rpm)
    w0 = solver.initial_guess(op, model.p0)
    J = solver.jacobian_matrix("speed", w0, model.p0, 4 * np.pi / op.speed_rad_s).toarray()
    _check(solver, J, np.random.default_rng(4))


def test_blocks_outside_the_structure_are_rejected(model):
    solver = CollocationSolver(model, n_intervals=8)
    w0 = solver.initial_guess(OperatingPoint.from_rpm(3000.0), model.p0)
    J = solver.jacobian_matrix("speed", w0, model.p0, 0.04).toarray()
    lay = solver.layout
    J[0, lay.node(3 * (lay.degree + 1)).start] = 1.0  # interval 0 coupled to interval 3
    with pytest.raises(ValueError, match="outside the collocation structure"):
        solver.structured.blocks_from_matrix(J)


def test_singular_matrix_raises(model):
    solver = CollocationSolver(model, n_intervals=8)
    w0 = solver.initial_guess(OperatingPoint.from_rpm(3000.0), model.p0)
    J = solver.jacobian_matrix("speed", w0, model.p0, 0.04).toarray()
    J[-1, :] = 0.0  # the time anchor removed: time is defined up to a constant
    with pytest.raises(SingularJacobian):
        _structured_solve(solver, J, np.ones(J.shape[0]))


def test_folded_band_covers_every_block():
    """Every continuity block couples block columns within the band, for small and odd
    N (the structure check raises otherwise)."""
    for n in (4, 5, 7, 60):
        s = StructuredSolver(n, 2, 3)
        assert sorted(s.pos) == list(range(n))
