"""The on-disk cache of compiled Functions (mountopt.infra.compiled, folder from
mountopt.infra.cache): a hit needs no compiler, a changed Function misses, and a cached
library evaluates bit for bit like a freshly compiled one and like interpreted code to
rounding."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from mountopt.infra import compiled
from mountopt.infra.cache import cache_dir

CC = compiled.find_compiler()
pytestmark = pytest.mark.skipif(CC is None, reason="needs a C compiler")


def _function(factor: float) -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function("cache_probe", [x], [factor * ca.sin(x) * x[0]])


def test_cache_folder_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("MOUNTOPT_CACHE", str(tmp_path / "c"))
    assert cache_dir() == tmp_path / "c"
    monkeypatch.delenv("MOUNTOPT_CACHE")
    assert cache_dir() == Path.home() / ".cache" / "mountopt"


def test_hit_needs_no_compiler_and_a_changed_function_misses(tmp_path, monkeypatch):
    monkeypatch.setenv("MOUNTOPT_CACHE", str(tmp_path / "cache"))
    x = np.array([0.3, -1.2, 2.0])
    (first,), n = compiled.compile_functions([_function(2.0)])
    assert n == 1
    value = np.array(first(x)).ravel()
    # A "compiler" that always fails, with the real one's name (the name is part of
    # the key): the same Function can load only from the cache.
    fail = tmp_path / "bin" / Path(CC).name
    fail.parent.mkdir()
    fail.write_text("#!/bin/sh\nexit 1\n")
    fail.chmod(0o755)
    monkeypatch.setenv("CC", str(fail))
    monkeypatch.setattr(compiled.shutil, "which", lambda name: str(fail) if name else None)
    (again,), n = compiled.compile_functions([_function(2.0)])
    assert n == 0 and np.array_equal(np.array(again(x)).ravel(), value)
    assert len(list((tmp_path / "cache").glob("cache_probe_*.so"))) == 1
    # Another Function: a miss, so the failing compiler's error.
    with pytest.raises(compiled.CompileError, match="failed"):
        compiled.compile_functions([_function(3.0)])
    funcs, notice = compiled.maybe_compiled([_function(3.0)], True)
    assert notice and funcs[0].is_a("SXFunction"), "falls back to interpreted code"
    np.testing.assert_allclose(np.array(funcs[0](x)).ravel(), 3.0 * np.sin(x) * x[0])


def test_compiled_equals_interpreted(tmp_path, monkeypatch):
    monkeypatch.setenv("MOUNTOPT_CACHE", str(tmp_path))
    f = _function(1.5)
    (g,), _ = compiled.compile_functions([f])
    x = np.random.default_rng(0).standard_normal(3)
    np.testing.assert_allclose(np.array(g(x)).ravel(), np.array(f(x)).ravel(),
                               rtol=1e-14, atol=1e-15)
    # The in-place evaluator gives the same numbers without conversions.
    b = compiled.Bound(g)
    b.bind(0, x.copy())
    assert np.array_equal(b()[0], np.array(g(x)).ravel())
    with pytest.raises(ValueError, match="C-contiguous float64"):
        b.bind(0, np.zeros(4))
