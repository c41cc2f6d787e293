"""Balance: the crank train's free forces and moments against the textbook results
(issue 13, "What must be shown"; formulas and source in docs/model.md section 13.7).

With the block held and the crank at constant speed w, each piston's inertia force
along its own cylinder axis is ``m_p R w^2 (cos th_i + A_2 cos 2 th_i + A_4 ...)``
(th_i its crank angle from its own axis). The textbook results (Taylor, *The
Internal-Combustion Engine in Theory and Practice*, vol. 2, ch. 8) are the sums of
these over the cylinders, F1 = m_p R w^2 and F2 = A_2 F1, moments about the middle of
the cylinder row, ``a`` the cylinder spacing. ``A_2`` is the exact second-order
Fourier coefficient of the piston acceleration (lambda + lambda^3/4 + 15 lambda^5/128
+ ...), computed here by an FFT of the closed-form acceleration -- not the model's
code, and not the truncated lambda.

The model's side: ``model.free_loads(theta, w, p)``, the crank train's force and
moment on the held block from its momentum (-dP/dt, -dH/dt), sampled over a
revolution and Fourier analysed. Counterweights and conrod inertia off.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.model import build_model
from spatial_engines import builtin_data, engine_from

W = 300.0
SPACING = 0.09
N = 256  # samples per revolution: harmonics up to 128; A_k ~ lambda^(k-1) is < 1e-30 there
BASE = {"counterweights.mass": 0.0, "masses.conrod_inertia": 0.0,
        "geometry.cylinder_spacing": SPACING}
SQ2, SQ3 = math.sqrt(2), math.sqrt(3)

# layout -> {(quantity, order): amplitude in units of F_order (forces) or a F_order
# (moments about the row's middle)}; components not listed are zero.
TEXTBOOK = {
    "inline-2-360": {("Fz", 1): 2, ("Fz", 2): 2},
    "inline-2-180": {("My", 1): 1, ("Fz", 2): 2},
    "inline-2-270": {("Fz", 1): SQ2, ("My", 1): 1 / SQ2, ("My", 2): 1},
    "inline-3": {("My", 1): SQ3, ("My", 2): SQ3},
    "inline-4": {("Fz", 2): 4},
    "inline-6": {},
    # primary force: rotating, constant magnitude F1 (y and z components F1 each);
    # secondary force sqrt(2) F2 horizontal; couples from the rods' axial offset a
    "v-twin-90": {("Fy", 1): 1, ("Fz", 1): 1, ("My", 1): 0.5, ("Mz", 1): 0.5,
                  ("Fy", 2): SQ2, ("My", 2): 1 / SQ2},
    "boxer-2": {("Mz", 1): 1, ("Mz", 2): 1},
}
QUANTITIES = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")


def exact_a2(lam: float) -> float:
    """Second-order Fourier coefficient of -s''(theta) / R, by an FFT of the exact
    piston acceleration (test_crank_layouts.py's closed form)."""
    n = 4096
    th = 2 * np.pi * np.arange(n) / n
    s2 = np.sin(th) ** 2
    a = np.cos(th) + (lam * np.cos(2 * th) + lam**3 * s2**2) / (1 - lam**2 * s2) ** 1.5
    return float(2 * np.fft.rfft(a)[2].real / n)


def free_harmonics(model, p) -> dict:
    """{(quantity, order): amplitude} of the held block's free loads, moments about the
    middle of the cylinder row."""
    theta = 2 * np.pi * np.arange(N) / N
    F, M = (np.array(v) for v in model.free_loads.map(N)(theta, W, p))
    x_mid = np.mean([v for k, v in zip(model.param_keys, p, strict=True)
                     if k == "geometry.cylinder_spacing"]) * (len(model.cylinder_names) - 1) / 2
    M = M - np.cross([x_mid, 0, 0], F.T).T  # about the row's middle
    out = {}
    for row, name in zip(np.vstack([F, M]), QUANTITIES, strict=True):
        c = np.fft.rfft(row) / N
        out[(name, 0)] = abs(c[0])
        for k in (1, 2):
            out[(name, k)] = 2 * abs(c[k])
    return out


def layout_model(layout: str, extra: dict | None = None):
    engine = load_engine("karabulut2012-spatial", {**BASE, "geometry.layout": layout,
                                                   **(extra or {})})
    return engine, build_model(engine)


def test_exact_second_order_coefficient_is_the_series():
    """The FFT coefficient is the issue's series, and 2 % off the truncated lambda."""
    lam = 0.034 / 0.118
    a2 = exact_a2(lam)
    series = lam + lam**3 / 4 + 15 * lam**5 / 128
    assert abs(a2 - series) < 2 * lam**7  # next term 35 lambda^7 / 512 ~ 1.2e-5
    assert abs(a2 / lam - 1) > 0.02


@pytest.mark.parametrize("layout", list(TEXTBOOK))
def test_free_forces_and_moments_match_textbook(layout):
    engine, model = layout_model(layout)
    R, l, m_p = (engine.geometry.crank_radius, engine.geometry.conrod_length,
                 engine.masses.reciprocating)
    F1 = m_p * R * W**2
    F = {1: F1, 2: exact_a2(R / l) * F1}
    got = free_harmonics(model, model.p0)
    worst = 0.0
    for name in QUANTITIES:
        for k in (1, 2):
            scale = F[k] * (SPACING if name.startswith("M") and name != "Mx" else 1)
            want = TEXTBOOK[layout].get((name, k), 0.0) * scale
            if name == "Mx":
                continue  # the roll moment is the inertia torque (periodic tests)
            err = abs(got[(name, k)] - want) / (F[k] * (SPACING if name[0] == "M" else 1))
            # Round-off: the free loads are differences of O(F1) terms evaluated in
            # double precision (relative 1e-15 each); 1e-9 is the tolerance.
            worst = max(worst, err)
            assert err < 1e-9, (layout, name, k, got[(name, k)], want)
    print(f"{layout}: largest error {worst:.2e} of F_k (forces) / a F_k (moments)")


def test_first_order_force_points_up_at_tdc():
    """Sign: the in-phase twin's primary force on the block is upward at TDC (the
    decelerating pistons pull the block up) and its mean force is zero."""
    _, model = layout_model("inline-2-360")
    F, _ = model.free_loads(0.0, W, model.p0)
    assert float(F[2]) > 0
    assert free_harmonics(model, model.p0)[("Fz", 0)] < 1e-9 * float(F[2])


def test_lanchester_pair_cancels_inline4_second_order_force(tmp_path):
    """Two shafts at +-2 w with m r = m_p R A_2 / 2 each, unbalances down at TDC
    (phase pi), cancel the in-line four's 4 F2 vertical force; the sideways components
    of the pair cancel each other."""
    plain_engine, plain = layout_model("inline-4")
    g, m_p = plain_engine.geometry, plain_engine.masses.reciprocating
    a2 = exact_a2(g.crank_radius / g.conrod_length)
    F2 = a2 * m_p * g.crank_radius * W**2
    radius = 0.03
    mass = m_p * g.crank_radius * a2 / 2 / radius
    data = builtin_data("karabulut2012-spatial")
    data["balance_shaft"] = [
        {"ratio": r, "x": 0.135, "y": y, "z": -0.12, "mass": mass, "radius": radius,
         "phase": math.pi} for r, y in ((2, 0.06), (-2, -0.06))]
    engine = engine_from(tmp_path, data, {**BASE, "geometry.layout": "inline-4"})
    model = build_model(engine)
    before = free_harmonics(plain, plain.p0)
    after = free_harmonics(model, model.p0)
    assert abs(before[("Fz", 2)] - 4 * F2) < 1e-9 * F2  # what there is to cancel
    print(f"second-order vertical force: {before[('Fz', 2)]:.6g} N without, "
          f"{after[('Fz', 2)]:.3e} N with the pair")
    assert after[("Fz", 2)] < 1e-9 * 4 * F2
    assert after[("Fy", 2)] < 1e-9 * 4 * F2
