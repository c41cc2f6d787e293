"""Mount models with internal states (issue 15, item 1): closed forms against the
periodic forced response of their own ODEs, the standard linear solid, the hydraulic
loss-angle peak, and energy.

The forced responses come from the project's collocation solver on a one-mount rig
(:mod:`mountopt.solvers.mount_rig`): the drive is one sinusoid per 4 pi cycle, resolved
by 20 intervals of degree-4 Gauss-Legendre polynomials to ~1e-11 (the Newton tolerance
1e-10 on residuals scaled to the states' size), well inside the asserted 1e-7.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from mountopt.model.mount_models import (
    MountModel,
    fluid_resonance,
    hydraulic_loss_peak,
    loss_angle_deg,
    parse_model,
    smooth_dead_zone,
)
from mountopt.solvers.mount_rig import build_rig, rig_stiffness
from mountopt.solvers.periodic import CollocationSolver

#: A hydromount tuned near 10 Hz (values of the synthetic example datasheet).
HYDRAULIC = dict(k=2e5, c=20.0, piston_area=5e-3, compliance_upper=8e-11,
                 compliance_lower=1e-8, track_inertance=2e6, track_resistance=1.2e8)
DECOUPLER = dict(decoupler_inertance=1e5, decoupler_resistance=2e7, decoupler_gap=2e-6,
                 decoupler_stiffness=1e13)
MAXWELL2 = dict(k=3e5, c=50.0, k1=1e5, tau1=2e-3, k2=5e4, tau2=2e-4)
CASES = {
    "kelvin-voigt": (MountModel(), dict(k=2e5, c=300.0)),
    "maxwell:1": (MountModel("maxwell", 1), dict(k=3e5, c=0.0, k1=2e5, tau1=1e-3)),
    "maxwell:2": (MountModel("maxwell", 2), MAXWELL2),
    "hydraulic": (MountModel("hydraulic"), HYDRAULIC),
    "hydraulic+decoupler": (MountModel("hydraulic", decoupler=True),
                            {**HYDRAULIC, **DECOUPLER}),
}
FREQUENCIES_HZ = np.geomspace(1.0, 500.0, 10)


def _vector(model: MountModel, par: dict) -> np.ndarray:
    return np.array([par[n] for n in model.parameter_names()])


@pytest.mark.parametrize("case", list(CASES))
def test_periodic_response_equals_closed_form(case):
    """K(i omega) from the periodic forced response equals the closed form to 1e-7 at
    ten frequencies 1..500 Hz. The decoupler is nonlinear (its smoothed free gap), the
    closed form its linearisation about rest: driven at 1 um (stroke 5e-9 m^3 against
    the 2e-6 m^3 gap) the dead zone's cubic term is (stroke / gap)^2 ~ 6e-6 of its
    linear one, itself ~4 % of the chamber stiffness: ~3e-7 of the fluid path, below
    1e-7 of K. (At 0.1 mm the stroke is a quarter of the gap and K differs by 7e-5.)"""
    model, par = CASES[case]
    amplitude = 1e-6 if model.decoupler else 1e-4
    solver = CollocationSolver(build_rig(model, amplitude=amplitude), n_intervals=20)
    K = rig_stiffness(solver, FREQUENCIES_HZ, _vector(model, par))
    K_closed = model.stiffness(2 * np.pi * FREQUENCIES_HZ, par)
    assert np.max(np.abs(K / K_closed - 1)) < 1e-7


def test_one_branch_maxwell_is_the_standard_linear_solid():
    """Maxwell with one branch (and no parallel damper) is Zener's standard linear
    solid: K = (E_R + i w tau E_U) / (1 + i w tau), E_R = k, E_U = k + k_1, whose loss
    tangent peaks at w tau = sqrt(E_R / E_U) with tan(delta) = (E_U - E_R) /
    (2 sqrt(E_R E_U))."""
    model, par = CASES["maxwell:1"]
    w = 2 * np.pi * np.geomspace(0.1, 5000, 200)
    E_R, E_U, tau = par["k"], par["k"] + par["k1"], par["tau1"]
    sls = (E_R + 1j * w * tau * E_U) / (1 + 1j * w * tau)
    K = model.stiffness(w, par)
    assert np.max(np.abs(K / sls - 1)) < 1e-14
    w_peak = np.sqrt(E_R / E_U) / tau
    tan_peak = (E_U - E_R) / (2 * np.sqrt(E_R * E_U))
    Kp = model.stiffness(np.array([w_peak * (1 - 1e-3), w_peak, w_peak * (1 + 1e-3)]), par)
    tan = Kp.imag / Kp.real
    assert tan[1] == pytest.approx(tan_peak, rel=1e-13)
    assert tan[1] > tan[0] and tan[1] > tan[2]


def _state_space_stiffness(model: MountModel, par: dict):
    """``omega -> (K, dK/domega)`` of the model's own ODE linearised about rest (CasADi
    Jacobians of rhs and force), independent of the closed form."""
    n = model.n_states
    x, v, s = ca.SX.sym("x"), ca.SX.sym("v"), ca.SX.sym("s", n)
    z = [s[i] for i in range(n)]
    rhs, F = ca.vertcat(*model.rhs(x, v, z, par)), model.force(x, v, z, par)
    f = ca.Function("lin", [x, v, s], [ca.jacobian(rhs, s), ca.jacobian(rhs, x),
                                       ca.jacobian(rhs, v), ca.jacobian(F, s),
                                       ca.jacobian(F, x), ca.jacobian(F, v)])
    A, bx, bv, cs, kx, cv = (np.array(m, float) for m in f(0, 0, np.zeros(n)))
    bx, bv, cs = bx.ravel(), bv.ravel(), cs.ravel()

    def K(w: float):
        M = 1j * w * np.eye(n) - A
        S = np.linalg.solve(M, bx + 1j * w * bv)
        dS = np.linalg.solve(M, 1j * bv - 1j * S)
        return (kx[0, 0] + 1j * w * cv[0, 0] + cs @ S, 1j * cv[0, 0] + cs @ dS)
    return K


def test_hydraulic_loss_angle_peak_matches_closed_form():
    """The loss angle of the hydraulic ODE (its state-space response, not the closed
    form) peaks where the closed form says, to 1e-6 (the peak is found as the root of
    d(delta)/d(omega) = Im(K'/K), to machine precision by brentq). c = 0: the closed
    form of the peak holds for the fluid path on the main spring alone."""
    par = {**HYDRAULIC, "c": 0.0}
    K = _state_space_stiffness(MountModel("hydraulic"), par)
    w_closed = hydraulic_loss_peak(par)

    def slope(w):
        k, dk = K(w)
        return (dk / k).imag

    w_peak = brentq(slope, 0.5 * w_closed, 2 * w_closed, xtol=1e-14, rtol=1e-15)
    assert abs(w_peak / w_closed - 1) < 1e-6
    # The peak lies near the blocked mount's fluid resonance (a check on the numbers).
    assert 0.5 < w_peak / fluid_resonance(par) < 1.5
    # ... and is the largest loss angle over 1..500 Hz.
    w = 2 * np.pi * np.geomspace(1, 500, 400)
    delta = loss_angle_deg(MountModel("hydraulic").stiffness(w, par))
    assert np.max(delta) <= loss_angle_deg(np.array([K(w_peak)[0]]))[0] + 1e-9


@pytest.mark.parametrize("case", ["maxwell:2", "hydraulic+decoupler"])
def test_internal_states_only_dissipate(case):
    """Excitation off: (a) with the deflection held (x = v = 0) the stored energy's rate
    along the internal states' own dynamics is minus the dissipation, <= 0, at random
    states (to rounding); (b) a mass released on the mount loses energy monotonically
    (LSODA at rtol 1e-10: any increase above 1e-9 of E0 would be a source). The power
    balance holds to 1e-8: CasADi differentiates the decoupler's closing potential into
    the plain dead-zone form, whose rounding (eps_mach g k_d ~ 4e-9 Pa) differs from the
    cancellation-free closing pressure of the dynamics by ~1e-10 of the dissipation."""
    model, par = CASES[case]
    n = model.n_states
    x, v, s = ca.SX.sym("x"), ca.SX.sym("v"), ca.SX.sym("s", n)
    z = [s[i] for i in range(n)]
    E = model.stored_energy(x, z, par)
    rhs = ca.vertcat(*model.rhs(x, v, z, par))
    power = ca.jacobian(E, s) @ rhs + ca.jacobian(E, x) * v  # dE/dt
    balance = ca.Function("b", [x, v, s], [power, model.force(x, v, z, par) * v
                                           - model.dissipation(x, v, z, par),
                                           model.dissipation(x, v, z, par)])
    rng = np.random.default_rng(1)
    for _ in range(20):
        st = rng.normal(0, 1e-4, n)
        if model.decoupler:
            st[2] = rng.uniform(-3, 3) * par["decoupler_gap"] / par["piston_area"]
        p_held, _, diss = (float(e) for e in balance(0, 0, st))
        assert diss >= 0
        assert p_held == pytest.approx(-diss, rel=1e-8, abs=1e-18)
        xr, vr = rng.normal(0, 1e-4), rng.normal(0, 1e-2)
        p1, p2, _ = (float(e) for e in balance(xr, vr, st))
        assert p1 == pytest.approx(p2, rel=1e-9, abs=1e-15)

    mass = 20.0
    f = ca.Function("f", [ca.vertcat(x, v, s)], [ca.vertcat(
        v, -model.force(x, v, z, par) / mass, rhs)])
    e = ca.Function("e", [ca.vertcat(x, v, s)], [E + 0.5 * mass * v**2])
    sol = solve_ivp(lambda t, y: np.array(f(y)).ravel(), (0, 0.5),
                    np.concatenate([[2e-3, 0.0], np.zeros(n)]), method="LSODA",
                    rtol=1e-10, atol=1e-14, t_eval=np.linspace(0, 0.5, 400))
    energy = np.array([float(e(y)) for y in sol.y.T])
    assert np.all(np.diff(energy) <= 1e-9 * energy[0])
    assert energy[-1] < 0.5 * energy[0]  # and it does dissipate


def test_smooth_dead_zone_and_parse():
    g = 1e-6
    s = np.array([-3e-6, -1e-6 * 0.5, 0.0, 0.5e-6, 3e-6])
    dz = np.array([float(smooth_dead_zone(v, g)) for v in s])
    assert dz == pytest.approx([-2e-6, 0, 0, 0, 2e-6], abs=2e-9)
    assert parse_model("maxwell:3") == MountModel("maxwell", 3)
    assert parse_model("hydraulic").kind == "hydraulic"
    for bad in ("maxwell:0", "maxwell:6", "maxwell", "spring"):
        with pytest.raises(ValueError):
            parse_model(bad)
