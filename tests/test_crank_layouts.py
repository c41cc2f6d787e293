"""Crank layouts: free vertical inertia forces against textbook balance results.

(Gas-force phasing by the firing interval is tested in test_kinematics_gas.py.)

Two in-line cylinders with pins ``eta`` apart (pin 2 lagging) have the free vertical
force ``m_p sum_i a(theta - eta_i)``. With the exact piston acceleration a(theta), whose
first harmonic is exactly R w^2 cos(theta) and whose odd harmonics above the first
vanish, the textbook results are (A_1 = m_p R w^2, A_2 = second harmonic of m_p a):

=========  ===============  ===========================
layout     first order      second order
=========  ===============  ===========================
360 deg    2 A_1            2 A_2
180 deg    0                2 A_2 (plus a primary rocking couple, not in a planar model)
270 deg    sqrt(2) A_1      |1 + e^{-3 pi i}| A_2 = 0
=========  ===============  ===========================

The force is measured on the model itself: block and crank made very heavy (1e9) so
that the block stays at rest and the crank speed constant, gas, friction and
counterweights off; then m_e * y'' is the mechanism's force on the block to ~1e-9.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mountopt.cli.common import layout_warnings
from mountopt.description.engine import load_engine
from mountopt.model import build_model

HEAVY = 1e9
W = 300.0  # rad/s
LAYOUTS = {  # name -> (crank_pin_angle, firing_interval)
    "360": (2 * math.pi, 2 * math.pi),
    "180": (math.pi, math.pi),
    "270": (1.5 * math.pi, 1.5 * math.pi),
}


def free_force_harmonics(pin: float, firing: float, formulation: str) -> np.ndarray:
    engine = load_engine(None, {
        "geometry.crank_pin_angle": pin, "geometry.firing_interval": firing,
        "gas.file": None, "gas.a": [0.0, 0.0], "gas.b": [0.0],
        "operation.crankcase_pressure": 0.0, "counterweights.mass": 0.0,
        "masses.block_mass": HEAVY, "masses.block_roll_inertia": HEAVY,
        "masses.crank_flywheel_inertia": HEAVY, "masses.conrod_inertia": 0.0,
        "friction.piston_hydrodynamic": 0.0, "friction.piston_dry_coefficient": 0.0,
        "friction.ring_dry_force": 0.0, "friction.main_bearings": 0.0,
        "friction.big_end_bearing": 0.0, "model.formulation": formulation,
    })
    model = build_model(engine)
    n = 256
    theta = 2 * np.pi * np.arange(n) / n
    X = np.vstack([theta, np.zeros((2, n)), np.full(n, W), np.zeros((2, n))])
    Y = np.array(model.outputs.map(n)(X, model.p0, np.zeros((2, n))))
    force = HEAVY * Y[model.output_names.index("y_ddot")]
    c = np.fft.rfft(force) / n
    return 2 * np.abs(c[:4])


def textbook_harmonics(eta: float) -> np.ndarray:
    """(0, first, second, third) order amplitudes of m_p sum_i a(theta - eta_i)."""
    e = load_engine()
    R, l, m_p = e.geometry.crank_radius, e.geometry.conrod_length, e.masses.reciprocating
    lam = R / l
    n = 4096
    th = 2 * np.pi * np.arange(n) / n
    s2 = np.sin(th) ** 2
    # Acceleration of the piston towards the crank (closed form), sign: force on block.
    a = R * W**2 * (np.cos(th) + (lam * np.cos(2 * th) + lam**3 * s2**2)
                    / (1 - lam**2 * s2) ** 1.5)
    c = np.fft.rfft(m_p * a) / n
    phase = np.exp(-1j * np.arange(c.size) * eta)
    return 2 * np.abs((c * (1 + phase))[:4])


@pytest.mark.parametrize("formulation", ["paper", "consistent"])
@pytest.mark.parametrize("layout", list(LAYOUTS))
def test_free_forces_match_textbook(layout, formulation):
    pin, firing = LAYOUTS[layout]
    got = free_force_harmonics(pin, firing, formulation)
    want = textbook_harmonics(pin)
    e = load_engine()
    A1 = e.masses.reciprocating * e.geometry.crank_radius * W**2
    # The heavy block and crank leave relative errors ~ m_p / 1e9; FFT of a smooth
    # periodic signal with 256 points is exact to round-off for these low orders.
    assert got[1:3] == pytest.approx(want[1:3], abs=1e-7 * A1)
    expected_first = {"360": 2 * A1, "180": 0.0, "270": math.sqrt(2) * A1}[layout]
    assert got[1] == pytest.approx(expected_first, abs=1e-7 * A1)
    if layout == "270":
        assert got[2] < 1e-7 * A1  # secondaries cancel
    else:
        assert got[2] == pytest.approx(want[2], rel=1e-7)  # 2 A_2


def test_layout_warning_only_where_it_matters():
    assert layout_warnings(load_engine()) == []
    warn = layout_warnings(load_engine(None, {"geometry.crank_pin_angle": math.pi,
                                              "geometry.firing_interval": math.pi}))
    assert len(warn) == 1 and "rocking couple" in warn[0]
