"""The optimiser's fast paths give the same derivatives and optimum as the generic ones.

* structured derivatives (:mod:`mountopt.design.structured`): the constraint Jacobian
  and the Lagrangian Hessian equal CasADi's generic MX derivatives of the same NLP at a
  random point (random multipliers), for one and two speeds, five design variables,
  both formulations and the lateral model;
* the compiled per-point code (if a C compiler is present) gives the same values.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.design.problem import DesignProblem, OptimizationSpec

FIVE = ["k", "c", "cw_mass", "cw_angle", "flywheel"]


def _derivatives(problem: DesignProblem, x: np.ndarray, lam: np.ndarray):
    S = problem.nlpsol
    p = problem.constraint_values
    J = np.array(S.get_function("nlp_jac_g")(x, p)[1].full())
    H = np.array(S.get_function("nlp_hess_l")(x, p, 1.0, lam).full())
    return J, np.triu(H)


@pytest.mark.slow
@pytest.mark.parametrize("overrides,speeds", [
    ({}, [3000.0]),
    ({"model.formulation": "consistent"}, [1200.0, 3000.0]),
    ({"model.lateral": True}, [3000.0]),
])
def test_structured_equals_generic(overrides, speeds):
    engine = load_engine(None, overrides)
    spec = OptimizationSpec(free=FIVE, speeds_rpm=speeds,
                            constraints=[("transmitted_force_rms_N", "<=", 1e3)])
    fast = DesignProblem(engine, spec, n_intervals=8)
    slow = DesignProblem(engine, spec, n_intervals=8, derivatives="generic")
    assert fast.derivatives == "structured" and slow.derivatives == "generic"
    rng = np.random.default_rng(1)
    x = fast.x0 + 0.02 * rng.standard_normal(fast.x0.size)
    lam = rng.standard_normal(fast.lbg.size)
    Jf, Hf = _derivatives(fast, x, lam)
    Js, Hs = _derivatives(slow, x, lam)
    assert np.max(np.abs(Jf - Js)) <= 1e-9 * np.max(np.abs(Js))
    assert np.max(np.abs(Hf - Hs)) <= 1e-9 * np.max(np.abs(Hs))


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None,
                    reason="no C compiler")
def test_compiled_equals_interpreted(tmp_path, monkeypatch):
    monkeypatch.setenv("MOUNTOPT_CACHE", str(tmp_path))
    engine = load_engine()
    spec = OptimizationSpec(free=FIVE)
    plain = DesignProblem(engine, spec, n_intervals=8)
    jit = DesignProblem(engine, spec, n_intervals=8, jit=True)
    assert jit.jit_notice is None, jit.jit_notice
    assert list(tmp_path.glob("*.so")), "nothing compiled into the cache"
    rng = np.random.default_rng(2)
    x = plain.x0 + 0.02 * rng.standard_normal(plain.x0.size)
    lam = rng.standard_normal(plain.lbg.size)
    for a, b in zip(_derivatives(plain, x, lam), _derivatives(jit, x, lam), strict=True):
        assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(a))
    # A second build loads the cached library instead of compiling.
    again = DesignProblem(engine, spec, n_intervals=8, jit=True)
    assert again.jit_notice is None and again.jit_compiled == 0


def test_shared_solver_and_warm_start_copy_reuse_one_build():
    """A Pareto walk's NLPs share one collocation solver, and its warm- and cold-start
    IPOPT instances one NLP build: the same optimum as separately built problems; a
    solver of another engine is refused."""
    engine = load_engine()
    spec = OptimizationSpec(free=["k", "c"], max_iter=100)
    alone = DesignProblem(engine, spec, n_intervals=12)
    other = DesignProblem(engine, OptimizationSpec(free=["k", "c"], max_iter=100,
                                                   target="min-block-amplitude"),
                          n_intervals=12)
    shared = DesignProblem(engine, spec, n_intervals=12, solver=other.solver)
    assert shared.solver is other.solver and shared.model is other.model
    r_alone, r_shared = alone.run(), shared.run()
    assert r_alone.success and r_shared.success
    # Same NLP: the periodic baselines agree to the Newton tolerance (1e-10), so the
    # optimum to IPOPT's (1e-8).
    np.testing.assert_allclose(r_shared.x[:2], r_alone.x[:2], rtol=1e-7, atol=1e-9)
    warm = shared.with_warm_start()
    assert warm.nlpsol is not shared.nlpsol and warm.x0 is shared.x0
    assert warm.warm_start and not shared.warm_start
    again = warm.run(warm=r_shared)
    assert again.success and again.iterations < r_shared.iterations
    np.testing.assert_allclose(again.x[:2], r_shared.x[:2], rtol=1e-7, atol=1e-9)
    with pytest.raises(ValueError, match="another engine"):
        DesignProblem(engine.with_values({"mounts.k": 3.0e5}), spec, n_intervals=12,
                      solver=other.solver)


def test_heap_setting_is_checked(monkeypatch):
    """MOUNTOPT_MALLOC: default leaves glibc alone, anything but tuned is refused."""
    from mountopt.infra import heap

    monkeypatch.setattr(heap, "_done", False)
    monkeypatch.setenv("MOUNTOPT_MALLOC", "default")
    assert heap.keep_freed_memory() is False
    monkeypatch.setenv("MOUNTOPT_MALLOC", "fast")
    with pytest.raises(heap.MountoptInputError, match="MOUNTOPT_MALLOC=fast"):
        heap.keep_freed_memory()
