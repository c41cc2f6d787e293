"""Modes as NLP expressions (issue 14, "What must be shown"):

* the derivatives of frequencies, kinetic-energy shares and the torque-roll-axis
  angle w.r.t. mount keys (implicit function of the NLP's eigen-equations, CasADi)
  equal central finite differences of ``mountopt modes`` (``engine_modes``);
* a near-repeated pair (two modes 0.008 Hz apart at the baseline) neither makes the
  NLP fail nor swaps modes silently: every tracked mode is an eigenvector of the
  optimum's matrices and keeps its direction.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.design.modal_nlp import baseline_modes, modal_function
from mountopt.design.mount_design import design_mount_system
from mountopt.design.mount_rows import MountSystemSpec
from mountopt.model.modes import engine_modes
from mountopt.model.params import parameter_keys
from mountopt.model.spatial.assemble import build_held

KEYS = ["mount.engine.k_w", "mount.torque_rod.k_u", "mount.transmission.k_v",
        "mount.transmission.x", "mount.engine.z", "mount.torque_rod.ry",
        "mount.engine.rx"]
#: A near-repeated pair on inline4-transverse: with these two rates the rz and z
#: modes are 0.0083 Hz apart (8.2992 and 8.3075 Hz).
NEAR_REPEATED = {"mount.torque_rod.k_u": 14450.64, "mount.transmission.k_w": 213748.5}


@pytest.fixture(scope="module")
def inline4():
    engine = load_engine("inline4-transverse")
    held, p0 = build_held(engine)
    return engine, held, np.asarray(p0, float), parameter_keys(engine)


def _numeric(engine, model, p) -> np.ndarray:
    """Frequencies (Hz), shares (fractions, column-major) and the torque-roll-axis
    angle (rad) from ``mountopt modes`` (modes in order of frequency)."""
    m = engine_modes(engine, p, model=model)
    return np.concatenate([m.frequencies_hz, m.kinetic_energy_percent.ravel(order="F") / 100,
                           [np.radians(m.roll_axis_angle_deg)]])


def test_modal_derivatives_equal_central_differences(inline4):
    import casadi as ca

    engine, held, p0, keys = inline4
    M, _, K = (np.array(a) for a in held(0.0, p0))
    base = baseline_modes(M, K)
    f = modal_function(held, len(p0), base)
    p = ca.MX.sym("p", len(p0))
    fr, E, ang = f(p)
    J = np.array(ca.Function("J", [p], [ca.jacobian(ca.vertcat(fr, ca.vec(E), ang), p)])(p0))
    model = SimpleNamespace(held=held, p0=p0)
    # The NLP's values are those of `mountopt modes` (same quantities, to rounding).
    f0, E0, a0 = (np.array(v) for v in f(p0))
    values = np.concatenate([f0.ravel(), E0.ravel(order="F"), a0.ravel()])
    assert np.allclose(values, _numeric(engine, model, p0), rtol=0, atol=1e-11)
    worst = 0.0
    for key in KEYS:
        i = keys.index(key)
        # Relative step 1e-5: truncation O(h^2) ~1e-9 relative, rounding of the
        # eigen-solve (1e-15) / h ~1e-10; measured 1e-3/1e-4/1e-5 steps converge as h^2.
        h = 1e-5 * max(abs(p0[i]), 0.1)
        pp, pm = p0.copy(), p0.copy()
        pp[i] += h
        pm[i] -= h
        fd = (_numeric(engine, model, pp) - _numeric(engine, model, pm)) / (2 * h)
        an = J[:, i]
        # Relative to each derivative, with a floor of 1e-6 of the largest one of its
        # kind (shares that barely move are not meaningful relative numbers).
        for sl in (slice(0, 6), slice(6, 42), slice(42, 43)):
            floor = 1e-6 * max(np.max(np.abs(fd[sl])), 1e-300)
            err = np.abs(an[sl] - fd[sl]) / np.maximum(np.abs(fd[sl]), floor)
            worst = max(worst, float(np.max(err)))
            assert np.all(err < 1e-6), (key, sl, np.max(err))
    print("worst relative difference", worst)


def test_near_repeated_pair_neither_fails_nor_swaps_silently():
    engine = load_engine("inline4-transverse").with_values(NEAR_REPEATED)
    m0 = engine_modes(engine)
    gaps = np.diff(m0.frequencies_hz)
    assert np.min(gaps) < 0.01  # the premise: a pair within 0.01 Hz at the baseline
    res = design_mount_system(engine, MountSystemSpec(decouple=True))
    assert res.converged, res.message
    t = res.tracking
    assert res.tracking is not None and (4, 5) in _pairs(m0)
    for j in range(6):
        # Each tracked mode is an eigenvector of the optimum's own matrices (IPOPT's
        # constraint tolerance 1e-10 on order-one rows: ~1e-8 relative residual) ...
        assert t["residual"][j] < 1e-6
        # ... the same as the numeric one with its eigenvalue (distinct at the optimum)
        assert t["mac"][j] > 1 - 1e-6
        # ... and keeps the direction it was assigned at the baseline.
        assert t["dominant"][j] == res.labels[j]
    # The pair's frequency order may change (rz and z cross here); the report keeps
    # each mode under its baseline label, with its own frequency.
    rows = res.to_dict()["modes_optimum"]
    assert [r["label"] for r in rows] == res.labels
    assert np.allclose([r["frequency_hz"] for r in rows],
                       np.sort(res.modes_optimum.frequencies_hz)[t["match"]], rtol=1e-12)
    assert all(c["satisfied"] for c in res.check)


def _pairs(modes) -> list[tuple[int, int]]:
    f = modes.frequencies_hz
    return [(j + 1, j + 2) for j in range(len(f) - 1) if f[j + 1] - f[j] < 0.01]
