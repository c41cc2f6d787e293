"""The optimiser's fast paths give the same derivatives and optimum as the generic ones.

* structured derivatives (:mod:`mountopt.optimize.structured`): the constraint Jacobian
  and the Lagrangian Hessian equal CasADi's generic MX derivatives of the same NLP at a
  random point (random multipliers), for one and two speeds, five design variables,
  both formulations and the lateral model;
* the compiled per-point code (if a C compiler is present) gives the same values.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from mountopt.engine import load_engine
from mountopt.optimize.problem import DesignProblem, OptimizationSpec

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
