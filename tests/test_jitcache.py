"""The JIT compiler cache (mountopt.jitcache): a hit needs no compiler, a changed
source misses, and a cached JIT model evaluates bit for bit like a freshly compiled one."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from mountopt import jitcache

CC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="needs a C compiler")


def _compile(cc, src, obj):
    return jitcache.main(["3.x", cc, "-O1", "-fPIC", "-c", str(src), "-o", str(obj)])


def test_hit_needs_no_compiler_and_a_changed_source_misses(tmp_path, monkeypatch):
    monkeypatch.setenv("MOUNTOPT_CACHE", str(tmp_path / "cache"))
    # A "compiler" that always fails, with the real one's name (the name is part of
    # the cache key): it can succeed only through the cache.
    fail = tmp_path / "bin" / Path(CC).name
    fail.parent.mkdir()
    fail.write_text("#!/bin/sh\nexit 1\n")
    fail.chmod(0o755)
    fail = str(fail)
    src, obj = tmp_path / "f.c", tmp_path / "f.o"
    src.write_text("double f(double x) { return 2 * x; }\n")
    assert _compile(CC, src, obj) == 0
    first = obj.read_bytes()
    obj.unlink()
    # Same source: served from the cache, the "compiler" (false) is never run.
    assert _compile(fail, src, obj) == 0 and obj.read_bytes() == first
    assert len(list((tmp_path / "cache" / "jit").glob("*.o"))) == 1
    # Another source (or other flags): a miss, so the failing compiler's status.
    src.write_text("double f(double x) { return 3 * x; }\n")
    assert _compile(fail, src, obj) != 0
    # Not a "-c SRC -o OBJ" call (a link): passed straight through.
    assert jitcache.main(["3.x", fail, "-shared", str(obj), "-o", "x.so"]) != 0


@pytest.mark.slow
def test_cached_jit_model_is_identical(tmp_path, monkeypatch):
    from mountopt.engine import load_engine
    from mountopt.model import build_model

    monkeypatch.setenv("MOUNTOPT_CACHE", str(tmp_path / "cache"))
    rng = np.random.default_rng(0)
    x = np.array([0.3, -4e-3, 1e-5, 310.0, 0.2, 1e-3]) * (1 + 0.1 * rng.random(6))
    values = []
    for _ in range(2):
        m = build_model(load_engine(), jit=True)
        values.append(np.array(m.dynamics(x, m.p0, [35.0, 0.0])).ravel())
    objects = list((tmp_path / "cache" / "jit").glob("*.o"))
    assert objects, "the JIT went through the cache"
    m = build_model(load_engine(), jit=True)  # a third build adds nothing
    assert sorted((tmp_path / "cache" / "jit").glob("*.o")) == sorted(objects)
    assert np.array_equal(values[0], values[1])
    interpreted = np.array(build_model(load_engine()).dynamics(x, m.p0, [35.0, 0.0])).ravel()
    np.testing.assert_allclose(values[0], interpreted, rtol=1e-12, atol=1e-9)
