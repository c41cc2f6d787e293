"""The disk cache of derived symbolic Functions (mountopt.infra.fncache): a rebuilt NLP loads
its derivatives and gets bit for bit the same values and the same IPOPT run; the key
follows the sources; a damaged file is rebuilt, an unwritable folder tolerated, the
folder kept under its size limit, and the cache can be turned off."""

from __future__ import annotations

import os
import warnings

import casadi as ca
import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.design.problem import DesignProblem, OptimizationSpec
from mountopt.infra import fncache


def _source(factor: float) -> ca.Function:
    x = ca.SX.sym("x", 2)
    return ca.Function("src", [x], [factor * ca.sin(x[0]) * x[1]])


def _derive(src: ca.Function, calls: list) -> list:
    calls.append(1)
    x = ca.SX.sym("x", 2)
    J = ca.jacobian(src(x), x)
    return [ca.Function("d", [x], [J]), J.sparsity(), "note"]


def test_hit_is_the_same_function_and_key_follows_sources(tmp_path, monkeypatch):
    monkeypatch.setenv("MOUNTOPT_CACHE", str(tmp_path))
    calls: list = []
    first = fncache.cached("probe", [_source(2.0)], lambda: _derive(_source(2.0), calls))
    again = fncache.cached("probe", [_source(2.0)], lambda: _derive(_source(2.0), calls))
    assert len(calls) == 1, "the second call must load, not derive"
    assert isinstance(again[0], ca.Function) and again[1] == first[1] and again[2] == "note"
    x = np.array([0.7, -1.3])
    assert np.array_equal(np.array(again[0](x)), np.array(first[0](x)))
    np.testing.assert_allclose(np.array(again[0](x)).ravel(),
                               [2 * np.cos(0.7) * -1.3, 2 * np.sin(0.7)], rtol=1e-15)
    # Another constant in the source: another key, derived afresh.
    other = fncache.cached("probe", [_source(3.0)], lambda: _derive(_source(3.0), calls))
    assert len(calls) == 2
    np.testing.assert_allclose(np.array(other[0](x)).ravel()[1], 3 * np.sin(0.7), rtol=1e-15)
    assert len(list((tmp_path / "functions").glob("probe_*.casadi.z"))) == 2
    assert fncache.key_of("probe", [_source(2.0)]) == fncache.key_of("probe", [_source(2.0)])
    assert fncache.key_of("probe", [_source(2.0)]) != fncache.key_of("other", [_source(2.0)])


def test_damaged_file_is_rebuilt_and_off_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("MOUNTOPT_CACHE", str(tmp_path))
    calls: list = []
    fncache.cached("probe", [_source(2.0)], lambda: _derive(_source(2.0), calls))
    (path,) = (tmp_path / "functions").glob("probe_*.casadi.z")
    path.write_bytes(b"not a cache file")
    with pytest.warns(RuntimeWarning, match="unreadable"):
        out = fncache.cached("probe", [_source(2.0)], lambda: _derive(_source(2.0), calls))
    assert len(calls) == 2 and isinstance(out[0], ca.Function)
    assert fncache._load(path)[2] == "note", "rewritten"
    monkeypatch.setenv("MOUNTOPT_FUNCTION_CACHE", "bogus")
    with pytest.raises(fncache.MountoptInputError, match="MOUNTOPT_FUNCTION_CACHE=bogus"):
        fncache.cached("probe", [_source(2.0)], lambda: _derive(_source(2.0), calls))
    monkeypatch.setenv("MOUNTOPT_FUNCTION_CACHE", "off")
    monkeypatch.setenv("MOUNTOPT_CACHE", str(tmp_path / "off"))
    fncache.cached("probe", [_source(2.0)], lambda: _derive(_source(2.0), calls))
    assert len(calls) == 3 and not (tmp_path / "off").exists()


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="needs a POSIX user that file permissions apply to")
def test_unwritable_folder_is_tolerated(tmp_path, monkeypatch):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    monkeypatch.setenv("MOUNTOPT_CACHE", str(ro))
    with pytest.warns(RuntimeWarning, match="cannot write"):
        out = fncache.cached("probe", [_source(2.0)], lambda: _derive(_source(2.0), []))
    assert isinstance(out[0], ca.Function)


def test_least_recently_used_files_are_evicted(tmp_path):
    for i in range(5):
        p = tmp_path / f"f{i}.casadi.z"
        p.write_bytes(b"x" * 1000)
        os.utime(p, (1000 + i, 1000 + i))
    fncache._evict(tmp_path, max_bytes=2500)
    assert sorted(p.name for p in tmp_path.glob("*.casadi.z")) == ["f3.casadi.z",
                                                                   "f4.casadi.z"]


def test_rebuilt_design_problem_is_bit_for_bit_the_same(tmp_path, monkeypatch):
    """The NLP built with every derivative from the cache evaluates its Jacobian and
    Hessian exactly as the one that derived them, and IPOPT takes the same path."""
    monkeypatch.setenv("MOUNTOPT_CACHE", str(tmp_path))
    engine = load_engine()
    spec = OptimizationSpec(free=["k", "c"], max_iter=100)
    fresh = DesignProblem(engine, spec, n_intervals=12)
    names = sorted(p.name.split("_")[0] for p in (tmp_path / "functions").glob("*.casadi.z"))
    assert names == ["colloc", "newton", "nlp"], names
    def no_store(*args):
        raise AssertionError("derived again instead of loaded")

    monkeypatch.setattr(fncache, "_store", no_store)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no rebuild warnings: every file loads
        loaded = DesignProblem(engine, spec, n_intervals=12)
    monkeypatch.undo()
    rng = np.random.default_rng(3)
    x = fresh.x0 * (1 + 0.01 * rng.standard_normal(fresh.x0.size))
    lam = rng.standard_normal(fresh.lbg.size)
    for name, args in (("nlp_jac_g", (x, fresh.constraint_values)),
                       ("nlp_hess_l", (x, fresh.constraint_values, 1.0, lam))):
        a = fresh.nlpsol.get_function(name).call(list(args))
        b = loaded.nlpsol.get_function(name).call(list(args))
        for u, v in zip(a, b, strict=True):
            assert np.array_equal(np.array(u), np.array(v)), name
    r1, r2 = fresh.run(), loaded.run()
    assert r1.success and r1.iterations == r2.iterations and r1.f == r2.f
    assert np.array_equal(r1.x, r2.x)
