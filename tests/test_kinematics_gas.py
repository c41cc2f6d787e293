"""Slider-crank kinematics and the gas-pressure series against closed forms.

Kinematics: the CasADi expressions of ``mountopt.model.kinematics`` (and the per-cylinder
derivatives of ``mountopt.model.cylinders``) are evaluated with numbers and compared with
the textbook closed forms, with ``lam = R / l`` and ``x = R + l - s`` the piston travel
below top dead centre:

    dx/dt   = R w sin(th) (1 + lam cos(th) / sqrt(1 - lam^2 sin^2 th))
    d2x/dt2 = R w^2 [cos(th) + (lam cos(2 th) + lam^3 sin^4 th) / (1 - lam^2 sin^2 th)^1.5]

(constant crank speed w), and with central finite differences whose tolerance is
computed from the step and the derivative bounds (truncation + round-off).

Gas: the Fourier series of Table 1 (``gas.py``) in Pa, checked against the features of
the trace listed in READING_THE_PAPER.md, and the model's cylinder 2 pressure against
cylinder 1's shifted by ``geometry.firing_interval``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.model.cylinders import cylinders
from mountopt.model.gas import gas_pressure, piston_area
from mountopt.model.kinematics import (
    conrod_angle,
    gudgeon_height,
    gudgeon_height_derivative,
    piston_displacement,
)
from mountopt.model.params import Params
from mountopt.model.pressure import gas_coefficients
from mountopt.model.system import build_model

EPS_MACH = np.finfo(float).eps
ENGINE = load_engine()
R0 = ENGINE.geometry.crank_radius  # 0.034 m
L0 = ENGINE.geometry.conrod_length  # 0.118 m
# The built-in geometry (lam = 0.288) and a short conrod (lam = 0.45) to make the
# higher harmonics (lam^3 terms) matter.
GEOMETRIES = [(R0, L0), (0.045, 0.10)]
THETA = np.linspace(-2 * np.pi, 4 * np.pi, 1201)  # several revolutions, both signs


# -- helpers -----------------------------------------------------------------------
def _kinematics_functions(R: float, l: float) -> ca.Function:
    """x, dx/dth, d2x/dth2, d3x/dth3, d4x/dth4, s, ds/dth (module), beta by CasADi AD."""
    th = ca.SX.sym("th")
    x = piston_displacement(th, R, l)
    derivs = [x]
    for _ in range(4):
        derivs.append(ca.jacobian(derivs[-1], th))
    out = derivs + [gudgeon_height(th, R, l), gudgeon_height_derivative(th, R, l),
                    conrod_angle(th, R, l)]
    return ca.Function("kin", [th], out).map(len(THETA))


def _evaluate(R: float, l: float, theta: np.ndarray = THETA) -> list[np.ndarray]:
    f = _kinematics_functions(R, l)
    return [np.array(v).ravel() for v in f(theta.reshape(1, -1))]


def _closed_velocity(th, R, l, w=1.0):
    lam = R / l
    return R * w * np.sin(th) * (1 + lam * np.cos(th) / np.sqrt(1 - lam**2 * np.sin(th) ** 2))


def _closed_acceleration(th, R, l, w=1.0):
    lam = R / l
    d = 1 - lam**2 * np.sin(th) ** 2
    return R * w**2 * (np.cos(th) + (lam * np.cos(2 * th) + lam**3 * np.sin(th) ** 4)
                       / d**1.5)


# -- kinematics --------------------------------------------------------------------
@pytest.mark.parametrize("R,l", GEOMETRIES)
def test_displacement_and_conrod_angle_closed_form(R, l):
    x, *_, s, _, beta = _evaluate(R, l)
    lam = R / l
    # Closed form of the travel: R (1 - cos th) + l (1 - sqrt(1 - lam^2 sin^2 th)).
    x_closed = R * (1 - np.cos(THETA)) + l * (1 - np.sqrt(1 - lam**2 * np.sin(THETA) ** 2))
    # Both are a few flops on O(R + l) numbers: agreement to a few ulp of R + l.
    tol = 16 * EPS_MACH * (R + l)
    np.testing.assert_allclose(x, x_closed, rtol=0, atol=tol)
    np.testing.assert_allclose(x, R + l - s, rtol=0, atol=tol)
    # TDC at th = 0 (x = 0), BDC at th = pi (x = 2R).
    x_tdc, x_bdc = (float(piston_displacement(t, R, l)) for t in (0.0, np.pi))
    assert abs(x_tdc) <= tol
    assert abs(x_bdc - 2 * R) <= tol
    # Conrod obliquity: l sin(beta) = R sin(theta), beta > 0 just after TDC.
    np.testing.assert_allclose(l * np.sin(beta), R * np.sin(THETA), rtol=0, atol=tol)
    assert float(conrod_angle(0.1, R, l)) > 0


@pytest.mark.parametrize("R,l", GEOMETRIES)
def test_velocity_closed_form_ad_and_finite_difference(R, l):
    x, dx, d2x, d3x, _, _, ds_module, _ = _evaluate(R, l)
    v_closed = _closed_velocity(THETA, R, l)  # dx/dt at w = 1 rad/s, i.e. dx/dth
    # AD derivative and the module's hand-written ds/dth against the closed form:
    # identical formulas up to rearrangement, so a few ulp of R.
    tol_exact = 64 * EPS_MACH * R
    np.testing.assert_allclose(dx, v_closed, rtol=0, atol=tol_exact)
    np.testing.assert_allclose(-ds_module, v_closed, rtol=0, atol=tol_exact)
    # Central difference, step h: truncation h^2/6 max|x'''|, round-off (each x value
    # carries an absolute error of a few ulp of R + l) 2 u / (2h) = u / h.
    # h = 2e-5 balances the two: tol_fd ~ 1e-9 R (measured error ~ 1.5e-10 R).
    h = 2e-5
    x_p, x_m = (_evaluate(R, l, THETA + d)[0] for d in (h, -h))
    fd = (x_p - x_m) / (2 * h)
    u = 8 * EPS_MACH * (R + l)
    tol_fd = 2 * (h**2 / 6 * np.max(np.abs(d3x)) + u / h)  # factor 2: safety
    assert tol_fd < 2e-9 * R  # the check stays meaningful
    np.testing.assert_allclose(fd, v_closed, rtol=0, atol=tol_fd)
    # Velocity scales with the crank speed: dx/dt = dx/dth * w.
    w = 314.159
    np.testing.assert_allclose(dx * w, _closed_velocity(THETA, R, l, w), rtol=0,
                               atol=tol_exact * w)


@pytest.mark.parametrize("R,l", GEOMETRIES)
def test_acceleration_closed_form_ad_and_finite_difference(R, l):
    x, _, d2x, _, d4x, *_ = _evaluate(R, l)
    a_closed = _closed_acceleration(THETA, R, l)  # d2x/dt2 at w = 1 rad/s
    # AD second derivative vs the closed form (a different but exact rearrangement):
    # agreement to round-off, O(100 ulp) of R w^2 (the lam^3 / d^1.5 term is summed).
    np.testing.assert_allclose(d2x, a_closed, rtol=0, atol=256 * EPS_MACH * R)
    # Second central difference: truncation h^2/12 max|x''''|, round-off 4 u / h^2.
    # h = 5e-4 balances the two: tol_fd ~ 3e-7 R (measured error ~ 5e-8 R).
    h = 5e-4
    x_p, x_m = (_evaluate(R, l, THETA + d)[0] for d in (h, -h))
    fd2 = (x_p - 2 * x + x_m) / h**2
    u = 8 * EPS_MACH * (R + l)
    tol_fd = 2 * (h**2 / 12 * np.max(np.abs(d4x)) + 4 * u / h**2)
    assert tol_fd < 5e-7 * R  # the check stays meaningful
    np.testing.assert_allclose(fd2, a_closed, rtol=0, atol=tol_fd)
    # Top dead centre: R w^2 (1 + lam); bottom: -R w^2 (1 - lam).
    lam = R / l
    w = 250.0
    acc = _closed_acceleration(np.array([0.0, np.pi]), R, l, w)
    np.testing.assert_allclose(acc, [R * w**2 * (1 + lam), -R * w**2 * (1 - lam)],
                               rtol=1e-14)


def _cylinder_function(engine, keys):
    """(theta, theta_dot, theta_ddot, p) -> per-cylinder kinematics and gas force."""
    th, thd, thdd = ca.SX.sym("th"), ca.SX.sym("thd"), ca.SX.sym("thdd")
    p = ca.SX.sym("p", len(keys))
    gas_a, gas_b = gas_coefficients(engine)
    cyls = cylinders(th, thd, thdd, Params(keys, p), gas_a, gas_b)
    out = []
    for c in cyls:
        out += [c.s, c.ds, c.beta, c.dbeta, c.s_dot, c.beta_dot, c.beta_ddot, c.gas_force]
    return ca.Function("cyl", [th, thd, thdd, p], out)


@pytest.mark.parametrize("pin,firing", [(2 * np.pi, 2 * np.pi), (np.pi, 3 * np.pi)])
def test_cylinder_time_derivatives_and_pin_lag(pin, firing):
    """cylinders(): s, s_dot, beta_dot, beta_ddot of both cylinders against closed forms."""
    engine = load_engine(None, {"geometry.crank_pin_angle": pin,
                                "geometry.firing_interval": firing})
    model = build_model(engine)
    f = _cylinder_function(engine, model.param_keys)
    R, l = engine.geometry.crank_radius, engine.geometry.conrod_length
    lam = R / l
    w, alpha = 280.0, -1500.0  # crank speed and acceleration
    for th in np.linspace(-1.0, 13.0, 29):
        vals = [float(v) for v in f(th, w, alpha, model.p0)]
        for i, lag in enumerate([0.0, pin]):
            s, ds, beta, dbeta, s_dot, beta_dot, beta_ddot, _ = vals[8 * i:8 * i + 8]
            t = th - lag
            d = 1 - lam**2 * np.sin(t) ** 2
            b1 = lam * np.cos(t) / np.sqrt(d)  # dbeta/dth
            b2 = -lam * np.sin(t) * (1 - lam**2) / d**1.5  # d2beta/dth2
            # Round-off only (same formulas rearranged): 1e-12 relative to the scale.
            assert s == pytest.approx(R + l - float(piston_displacement(t, R, l)),
                                      abs=1e-15)
            assert ds == pytest.approx(-_closed_velocity(t, R, l), abs=1e-14)
            assert s_dot == pytest.approx(-_closed_velocity(t, R, l, w), abs=1e-12)
            assert beta == pytest.approx(np.arcsin(lam * np.sin(t)), abs=1e-15)
            assert dbeta == pytest.approx(b1, abs=1e-14)
            assert beta_dot == pytest.approx(b1 * w, abs=1e-12)
            assert beta_ddot == pytest.approx(b1 * alpha + b2 * w**2, abs=1e-9)


# -- gas pressure --------------------------------------------------------------------
GAS_A, GAS_B = gas_coefficients(ENGINE)  # Pa
BAR = 1e5


def _p(theta):
    return gas_pressure(np.asarray(theta, float), GAS_A, GAS_B)


def test_gas_series_numpy_and_casadi_agree():
    th = ca.SX.sym("th")
    f = ca.Function("p", [th], [gas_pressure(th, GAS_A, GAS_B)])
    grid = np.linspace(0, 4 * np.pi, 97)
    # Same 41-term sum in a different evaluation order: round-off ~ 1e-14 of the
    # largest coefficient (~1e6 Pa).
    np.testing.assert_allclose(np.array(f(grid.reshape(1, -1))).ravel(), _p(grid),
                               rtol=0, atol=1e-7)
    # Units: the CSV is in kPa, gas_coefficients() returns Pa.
    assert GAS_A[0] == pytest.approx(1349.818e3)


def _dp(theta, order):
    """d^order p / dth^order of the series (Pa/rad^order), term by term."""
    out = 0.0
    for k in range(1, len(GAS_A)):
        w = k / 2
        # d^n/dth^n cos(w th) = w^n cos(w th + n pi/2), same for sin.
        out = out + w**order * (GAS_A[k] * np.cos(w * theta + order * np.pi / 2)
                                + GAS_B[k - 1] * np.sin(w * theta + order * np.pi / 2))
    return out


def test_gas_peak_after_firing_tdc():
    grid = np.linspace(0, 4 * np.pi, 80001)
    at = grid[int(np.argmax(_p(grid)))]
    for _ in range(20):  # Newton on dp/dth = 0 from the grid maximum
        at -= _dp(at, 1) / _dp(at, 2)
    assert abs(_dp(at, 1)) < 1e-6 * np.max(np.abs(_dp(grid, 1)))
    assert _dp(at, 2) < 0  # a maximum
    assert _p(at) >= np.max(_p(grid))  # the global one
    peak, at = float(_p(at)) / BAR, np.degrees(at)
    # Measured: 60.546 bar at 7.646 deg after firing TDC. The notes quote "about
    # 60.5 bar at about 7.6 deg": half a unit of the quoted last digit.
    assert 0 < at < 15
    assert abs(peak - 60.5) <= 0.05
    assert abs(at - 7.6) <= 0.05


def test_gas_expansion_above_compression_at_equal_volume():
    # Equal volume at th and 4 pi - th (same piston position): expansion stroke
    # (0..180 deg) above compression stroke (540..720 deg).
    th = np.radians(np.arange(5.0, 176.0, 1.0))
    expansion, compression = _p(th), _p(4 * np.pi - th)
    assert np.all(expansion > compression)
    assert _p(np.radians(60)) / BAR == pytest.approx(12.93, abs=0.01)
    assert _p(4 * np.pi - np.radians(60)) / BAR == pytest.approx(4.59, abs=0.01)


def test_gas_exchange_pressure_near_atmospheric():
    # Exhaust stroke after blow-down (which lasts to about 240 deg: 2.99 bar at 200,
    # 1.28 bar at 240 deg) and the whole intake stroke to BDC at 540 deg. The truncated
    # 20-harmonic series ripples: measured 0.574 .. 1.329 bar on [250, 540] deg.
    th = np.radians(np.linspace(250, 540, 2901))
    p = _p(th) / BAR
    assert p.min() > 0.55
    assert p.max() < 1.35
    # and it is sub-atmospheric for part of the intake stroke, above it at exhaust TDC
    assert p.min() < 1.01325 < p.max()


def test_gas_cycle_mean():
    # A trig polynomial of degree 20 in th/2 is integrated exactly by the N-point
    # rectangle rule on a 4 pi period for N > 20: the mean equals A_0 / 2 to round-off.
    n = 64
    th = 4 * np.pi * np.arange(n) / n
    mean = np.mean(_p(th))
    assert mean == pytest.approx(GAS_A[0] / 2, rel=1e-13)
    # Measured 6.749 bar; the notes quote "about 6.7 bar".
    assert 6.65 <= mean / BAR < 6.75


@pytest.mark.parametrize("pin,firing", [(2 * np.pi, 2 * np.pi), (np.pi, 3 * np.pi)])
def test_cylinder_two_pressure_is_shifted_cylinder_one(pin, firing):
    engine = load_engine(None, {"geometry.crank_pin_angle": pin,
                                "geometry.firing_interval": firing})
    model = build_model(engine)
    f = _cylinder_function(engine, model.param_keys)
    area = float(piston_area(engine.geometry.bore))
    p_cc = engine.operation.crankcase_pressure
    R, l = engine.geometry.crank_radius, engine.geometry.conrod_length
    th = np.linspace(-0.5, 4 * np.pi + 0.5, 73)
    g1, g2, torque = [], [], []
    for t in th:
        vals = [float(v) for v in f(t, 100.0, 0.0, model.p0)]
        g1.append(vals[7])
        g2.append(vals[15])
        x = np.zeros(6)
        x[0], x[3] = t, 100.0
        y = np.array(model.outputs(x, model.p0, [0.0, 0.0])).ravel()
        torque.append(y[model.output_names.index("gas_torque_Nm")])
    g1, g2, torque = map(np.array, (g1, g2, torque))
    # Round-off of a ~6e6 Pa sum times the area (~6e-3 m^2): ~1e-8 N; tolerance 1e-6 N.
    np.testing.assert_allclose(g1, (_p(th) - p_cc) * area, rtol=0, atol=1e-6)
    np.testing.assert_allclose(g2, (_p(th - firing) - p_cc) * area, rtol=0, atol=1e-6)
    # Gas torque on the crank: -F_i ds_i/dth summed, with cylinder 2's pin lagging.
    expected = (g1 * _closed_velocity(th, R, l) + g2 * _closed_velocity(th - pin, R, l))
    np.testing.assert_allclose(torque, expected, rtol=0, atol=1e-7)
    # The same shift through the parameter vector (firing_interval is a model
    # parameter, not baked in): moving it by 4 pi (one cycle) changes nothing. The
    # engine format allows 0..4 pi only, so the shifted value bypasses its check.
    p_shift = model.params({"geometry.firing_interval": firing + 4 * np.pi},
                           validate=False)
    vals = [float(v) for v in f(1.234, 100.0, 0.0, p_shift)]
    assert vals[15] == pytest.approx(float((_p(1.234 - firing) - p_cc) * area), abs=1e-6)
