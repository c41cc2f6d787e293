"""Physics checks of the assembled model (both formulations).

* energy conservation of the ``consistent`` formulation with every loss off, and the
  ``paper`` formulation's departure from it (a documented simplification);
* the power balance dE/dt = input power - dissipation with everything on;
* linearised natural frequencies of the block on its mounts against closed forms;
* counterweight cancellation of the first-order vertical inertia force;
* convergence of the friction regularisation as ``model.friction_smoothing`` -> 0;
* agreement of the two formulations where the paper's simplifications are exact.

Every tolerance is argued next to it from the numerics (integrator tolerance, round-off,
neglected terms of known relative size).
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.model import consistent
from mountopt.model.cylinders import cylinders
from mountopt.model.linearise import held_crank_state_matrix
from mountopt.model.params import Params
from mountopt.model.pressure import gas_coefficients
from mountopt.model.system import build_model
from mountopt.solvers.simulate import Simulator, simulate_startup

# Gas, crankcase pressure, friction and mount damping off: a conservative mechanism.
LOSSLESS = {
    "gas.file": None, "gas.a": [0.0, 0.0], "gas.b": [0.0],
    "operation.crankcase_pressure": 0.0, "mounts.c": 0.0,
    "friction.piston_hydrodynamic": 0.0, "friction.piston_dry_coefficient": 0.0,
    "friction.ring_dry_force": 0.0, "friction.main_bearings": 0.0,
    "friction.big_end_bearing": 0.0,
}
FORMS = ("consistent", "paper")
E0 = load_engine()
R, L = E0.geometry.crank_radius, E0.geometry.conrod_length
LAM = R / L
M_P = E0.masses.reciprocating


def _freeze(d: dict) -> tuple:
    return tuple(sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in d.items()))


@cache
def _model(form: str, frozen: tuple = ()):
    overrides = {k: list(v) if isinstance(v, tuple) else v for k, v in frozen}
    return build_model(load_engine(None, {**overrides, "model.formulation": form}))


def model(form: str, overrides: dict | None = None):
    return _model(form, _freeze(overrides or {}))


_MAPPED: dict = {}


def outputs_at(m, X: np.ndarray, p: np.ndarray, U: np.ndarray | None = None) -> dict:
    """Model outputs at the columns of X (6 x n), as {name: array(n)}."""
    n = X.shape[1]
    U = np.zeros((2, n)) if U is None else U
    if (id(m), n) not in _MAPPED:
        _MAPPED[id(m), n] = m.outputs.map(n)
    Y = np.array(_MAPPED[id(m), n](X, p, U))
    return {name: Y[i] for i, name in enumerate(m.output_names)}


def integrate(m, x0, t_end, n_out, rtol=1e-12, atol=1e-12):
    x = ca.SX.sym("x", 6)
    f = m.dynamics(x, m.p0, [0.0, 0.0])
    grid = list(np.linspace(0, t_end, n_out + 1)[1:])
    intg = ca.integrator("I", "cvodes", {"x": x, "ode": f}, 0.0, grid,
                         {"reltol": rtol, "abstol": atol, "max_num_steps": 10**6})
    return np.hstack([np.reshape(x0, (6, 1)), np.array(intg(x0=x0)["xf"])])


# -- 3. energy ---------------------------------------------------------------------
X0_ENERGY = np.array([0.3, 0.01, 1e-3, 300.0, 0.5, 0.05])  # some roll and bounce
T_TEN_REVS = 10 * 2 * np.pi / 300.0


def _energy_history(form: str) -> tuple[np.ndarray, float]:
    """Relative deviation (E(t) - E(0)) / E(0) of the exact mechanical energy."""
    m = model(form, LOSSLESS)
    X = integrate(m, X0_ENERGY, T_TEN_REVS, 400)
    judge = model("consistent", LOSSLESS)  # exact T + V of the mechanism
    E = np.array(judge.energy.map(X.shape[1])(X, judge.p0)).ravel()
    return (E - E[0]) / E[0], E[0]


def test_energy_conserved_consistent():
    dev, e0 = _energy_history("consistent")
    assert e0 > 3000  # ~3710 J, mostly crank kinetic energy
    # CVODES with rtol = atol = 1e-12 keeps each step's local error below ~1e-12 of the
    # state; over the ~6500 steps of ten revolutions the global error stays far below
    # 1e-8 relative, so 1e-6 leaves a wide margin. Measured: 2.5e-11.
    assert np.max(np.abs(dev)) < 1e-6


def test_paper_formulation_not_energy_conserving():
    """The paper's simplifications (roll inertia I_C only, crank inertia on the relative
    acceleration, neglected horizontal piston inertia) break energy conservation."""
    dev, _ = _energy_history("paper")
    # Measured: the exact energy oscillates by up to 1.22 % (not a secular drift) over
    # ten revolutions; the integration error is ~1e-11 (test above), so this is the model.
    worst = np.max(np.abs(dev))
    print(f"paper formulation: max |E - E0| / E0 = {worst:.3e}")
    assert worst > 1e-3


def test_power_balance_consistent():
    """dE/dt = gas power + start-up - load - mount damping - friction_power_W output."""
    overrides = {"mounts.k_b": 3.0e5, "mounts.c_b": 3000.0}
    m = model("consistent", overrides)
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 2)
    dE = ca.jtimes(m.energy(x, m.p0), x, m.dynamics(x, m.p0, u))
    f = ca.Function("f", [x, u], [dE, m.outputs(x, m.p0, u)])
    rng = np.random.default_rng(1)
    D, c_a, c_b = E0.mounts.spacing, E0.mounts.c, 3000.0
    for _ in range(20):
        xs = np.array([rng.uniform(0, 4 * np.pi), rng.uniform(-0.01, 0.01),
                       rng.uniform(-1e-3, 1e-3), rng.uniform(30, 400),
                       rng.uniform(-1, 1), rng.uniform(-0.1, 0.1)])
        us = rng.uniform(0, 50, 2)
        d, y = f(xs, us)
        o = dict(zip(m.output_names, np.array(y).ravel(), strict=True))
        # Mount A at u = -D/2 (the paper's eq 26), B at u = +D/2.
        v_a, v_b = xs[5] - D / 2 * xs[4], xs[5] + D / 2 * xs[4]
        power = (o["gas_torque_Nm"] * xs[3] + us[1] * xs[3] - us[0] * (xs[3] + xs[4])
                 - c_a * v_a**2 - c_b * v_b**2 - o["friction_power_W"])
        # Exact identity of the Lagrangian model: only round-off of terms up to ~1e5 W
        # (gas power) separates the two sides; measured < 1e-10 W.
        scale = abs(o["gas_torque_Nm"] * xs[3]) + abs(o["friction_power_W"]) + 1.0
        assert float(d) == pytest.approx(power, abs=1e-11 * scale)


# -- 4. natural frequencies ----------------------------------------------------------
def _held_crank_matrix(form: str, overrides: dict) -> np.ndarray:
    """4x4 state matrix of (phi, y, phi_dot, y_dot) about rest with the crank held
    (:func:`mountopt.model.linearise.held_crank_state_matrix`: the formulation's own
    residual with theta'' = 0 imposed)."""
    return held_crank_state_matrix(model(form, overrides))


def _closed_forms(form: str, engine) -> dict:
    k, D = engine.mounts.k, engine.mounts.spacing
    ms = engine.masses
    K_C, K_y = 2 * k * (D / 2) ** 2, 2 * k
    if form == "consistent":
        # Held crank at TDC: pistons at s = R + l on the axis, conrods and crank turning
        # with the block (rod rate = phi'). The counterweights are part of m_e and I_CR
        # (Table 2 as the paper states it), so they add nothing.
        I_roll = (ms.block_roll_inertia + ms.crank_flywheel_inertia
                  + 2 * ms.reciprocating * (R + L) ** 2 + 2 * ms.conrod_inertia)
        m_y = ms.block_mass + 2 * ms.reciprocating
    else:
        # Paper: roll (20) with I_C only; the piston inertia m_p a_p rides in the conrod
        # force of the bounce equation (23), the counterweight force is centrifugal
        # only (zero at rest).
        I_roll = ms.block_roll_inertia
        m_y = ms.block_mass + 2 * ms.reciprocating
    return {"roll": (K_C, I_roll), "bounce": (K_y, m_y)}


@pytest.mark.parametrize("form", FORMS)
def test_natural_frequencies_held_crank(form):
    eng = load_engine(None, {**LOSSLESS, "model.formulation": form})
    A = _held_crank_matrix(form, LOSSLESS)
    cf = _closed_forms(form, eng)
    w_roll = np.sqrt(cf["roll"][0] / cf["roll"][1])
    w_y = np.sqrt(cf["bounce"][0] / cf["bounce"][1])
    # Undamped and decoupled at TDC: eigenvalues +/- i w_roll, +/- i w_y. Eigenvalues of
    # a 4x4 with O(1e4) entries: round-off ~1e-12 relative; 1e-6 as the brief asks.
    ev = np.linalg.eigvals(A)
    assert np.max(np.abs(ev.real)) < 1e-9 * w_y
    w = np.sort(np.abs(ev.imag))
    np.testing.assert_allclose(w, np.sort([w_roll, w_roll, w_y, w_y]), rtol=1e-6)
    hz = {"consistent": (8.51336, 12.87533), "paper": (8.71728, 12.87533)}[form]
    # Built-in engine (Hz): consistent roll 8.5134 (I = 2.5163 kg m^2), bounce 12.8753
    # (76.4 kg, the same as the paper's now that m_e includes the counterweights);
    # paper roll 8.7173, bounce 12.8753.
    print(f"{form}: roll {w_roll / 2 / np.pi:.5f} Hz, bounce {w_y / 2 / np.pi:.5f} Hz")
    assert w_roll / 2 / np.pi == pytest.approx(hz[0], abs=1e-5)
    assert w_y / 2 / np.pi == pytest.approx(hz[1], abs=1e-5)


@pytest.mark.parametrize("form", FORMS)
def test_damped_eigenvalues_held_crank(form):
    """Mount damping (default c = 2000 N s/m): roll C_C = 2 c (D/2)^2, bounce C_y = 2 c."""
    overrides = {k: v for k, v in LOSSLESS.items() if k != "mounts.c"}
    eng = load_engine(None, {**overrides, "model.formulation": form})
    A = _held_crank_matrix(form, overrides)
    cf = _closed_forms(form, eng)
    c, D = eng.mounts.c, eng.mounts.spacing
    expected = []
    for (K, M), C in ((cf["roll"], 2 * c * (D / 2) ** 2), (cf["bounce"], 2 * c)):
        expected += list(np.roots([M, C, K]))  # M s^2 + C s + K = 0
    ev = np.linalg.eigvals(A)
    key = np.lexsort
    ev = ev[key((ev.imag, ev.real))]
    expected = np.array(expected)[key((np.imag(expected), np.real(expected)))]
    np.testing.assert_allclose(ev, expected, rtol=1e-9)


def test_consistent_mass_matrix_and_free_crank_modes():
    """Lagrangian route: M = d2T/dqd2 at rest, K = d2V/dq2; and the model's dynamics
    Jacobian (crank free) reproduces the free-crank roll mode of that M and K."""
    eng = load_engine(None, {**LOSSLESS, "model.formulation": "consistent"})
    m = model("consistent", LOSSLESS)
    P = Params(m.param_keys, ca.SX.sym("p", len(m.param_keys)))
    q, qd, qdd = ca.SX.sym("q", 3), ca.SX.sym("qd", 3), ca.SX.sym("qdd", 3)
    gas_a, gas_b = gas_coefficients(eng)
    cyls = cylinders(q[0], qd[0], qdd[0], P, gas_a, gas_b)
    _, _, internals = consistent.equations(q, qd, qdd, [ca.SX(0), ca.SX(0)], cyls, P,
                                           ca.SX(0), ca.SX(0))
    T, V = internals["kinetic_energy"], internals["potential_energy"]
    MK = ca.Function("MK", [q, P.vector], [ca.hessian(T, qd)[0], ca.hessian(V, q)[0]])
    M, K = (np.array(v) for v in MK(0, m.p0))
    ms = eng.masses
    I_B = ms.conrod_inertia
    # At TDC: beta' = lam, ds/dth = 0. I_CR and m_e include the counterweights (Table 2
    # as the paper states it): the crank minus its counterweights plus the
    # counterweights turning at th' + phi' is I_CR, and likewise m_e in the bounce.
    M_tt = ms.crank_flywheel_inertia + 2 * I_B * LAM**2
    M_tp = ms.crank_flywheel_inertia - 2 * I_B * LAM
    M_pp = (ms.block_roll_inertia + ms.crank_flywheel_inertia + 2 * M_P * (R + L) ** 2
            + 2 * I_B)
    M_yy = ms.block_mass + 2 * M_P
    expected = np.array([[M_tt, M_tp, 0], [M_tp, M_pp, 0], [0, 0, M_yy]])
    np.testing.assert_allclose(M, expected, rtol=1e-12, atol=1e-14)
    k, D = eng.mounts.k, eng.mounts.spacing
    np.testing.assert_allclose(K, np.diag([0, 2 * k * (D / 2) ** 2, 2 * k]), rtol=1e-12)
    # Free crank: Jacobian of the model's own dynamics at rest.
    x = ca.SX.sym("x", 6)
    A = np.array(ca.Function("A", [x], [ca.jacobian(m.dynamics(x, m.p0, [0, 0]), x)])(
        np.zeros(6)))
    w = np.sort(np.abs(np.linalg.eigvals(A).imag))
    w_roll_free = np.sqrt(K[1, 1] / (M_pp - M_tp**2 / M_tt))  # 8.6474 Hz
    w_y = np.sqrt(2 * k / M_yy)
    np.testing.assert_allclose(w, [0, 0, w_roll_free, w_roll_free, w_y, w_y],
                               rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("form", FORMS)
def test_crank_keeps_its_absolute_angle_when_nothing_drives_it(form):
    """Eq (19) on the crank's absolute acceleration (docs/validation.md, "Reading eqs
    (19) and (23)"): lossless, I_B = 0, at TDC (theta = 0, beta = 0: the rod force has no
    moment about the crank centre) and at rest relative to the block, no torque acts on
    the crank, so it keeps its absolute angle while the block rolls back on its mounts:
    theta'' = -phi'' (the reading I_CR theta'' would give theta'' = 0). In the consistent
    formulation the counterweights, which I_CR includes, ride on the bouncing crank
    centre: I_CR (theta'' + phi'') = sum m_u R_u sin(psi_i) y'' (docs/model.md, section
    6), 1.7e-7 of phi'' here. Both exact up to round-off (1e-12 of phi'')."""
    m = model(form, {**LOSSLESS, "masses.conrod_inertia": 0.0})
    phi = 0.01
    xdot = np.array(m.dynamics([0.0, phi, 0.0, 0.0, 0.0, 0.0], m.p0, [0.0, 0.0])).ravel()
    th_dd, phi_dd, y_dd = xdot[3], xdot[4], xdot[5]
    assert phi_dd < -10  # K_C phi / I_C = 30 rad/s^2 pulls the block back
    expected = 0.0
    if form == "consistent":
        cw = E0.counterweights
        expected = (2 * cw.mass * cw.radius * np.sin(cw.angle + phi) * y_dd
                    / E0.masses.crank_flywheel_inertia)
    assert abs(th_dd + phi_dd - expected) <= 1e-12 * abs(phi_dd)


# -- 5. counterweights -------------------------------------------------------------
# Block and crank made so heavy that the block stays at rest and the crank speed stays
# at the state's value; the mechanism's vertical force on the block is m_e y''.
HEAVY = {**LOSSLESS, "masses.block_mass": 1e9, "masses.block_roll_inertia": 1e9,
         "masses.crank_flywheel_inertia": 1e9}
N_FFT = 256
W_CRANK = 3000 * np.pi / 30


def _vertical_force(form: str, m_u: float) -> np.ndarray:
    """Vertical force (N, +up) of the mechanism on the block over one revolution.

    The force is evaluated at states (theta_k, 0, 0, w, 0, 0), so the crank speed is
    exactly w at every sample; theta'' is what the model computes there, |theta''| <
    3e-7 rad/s^2 with I_CR = 1e9, which changes the piston acceleration by R theta'' ~
    1e-8 m/s^2 against R w^2 ~ 3e3 m/s^2 (relative 3e-12). With the block mass 1e9 the
    block's own acceleration feeds back into the piston force at the relative level
    (2 m_p + 2 m_u) / m_e <= 2.8e-9.
    """
    m = model(form, {**HEAVY, "counterweights.mass": m_u})
    th = 2 * np.pi * np.arange(N_FFT) / N_FFT
    X = np.zeros((6, N_FFT))
    X[0], X[3] = th, W_CRANK
    o = outputs_at(m, X, m.p0)
    assert np.max(np.abs(o["theta_ddot"])) < 1e-6
    return 1e9 * o["y_ddot"]


def _harmonics(F: np.ndarray) -> np.ndarray:
    # Real amplitudes of cos(k th) (the force is even in th). The harmonics of the
    # slider-crank decay like lam^k: aliasing from k + 256 is nil.
    return np.real(np.fft.rfft(F)) * 2 / len(F)


@pytest.mark.parametrize("form", FORMS)
def test_counterweights_cancel_first_order_vertical_force(form):
    m_u = E0.counterweights.mass
    assert m_u * E0.counterweights.radius == pytest.approx(M_P * R)  # the paper's rule
    unit = M_P * R * W_CRANK**2  # first-order force of one cylinder, 2.35 kN
    th = 2 * np.pi * np.arange(N_FFT) / N_FFT
    d = 1 - LAM**2 * np.sin(th) ** 2
    piston = np.cos(th) + (LAM * np.cos(2 * th) + LAM**3 * np.sin(th) ** 4) / d**1.5
    for mass in (m_u, 0.0):
        F = _vertical_force(form, mass)
        c = _harmonics(F)
        # Whole waveform: both pistons' inertia (in phase) minus both counterweights'.
        closed = 2 * unit * piston - 2 * mass * E0.counterweights.radius * W_CRANK**2 * np.cos(th)
        # Relative deviation bounded by the block feedback 2.8e-9 (docstring): 1e-8.
        np.testing.assert_allclose(F, closed, rtol=0, atol=1e-8 * 2 * unit)
        if mass > 0:
            # m_u R_u = m_p R exactly: the first harmonic cancels except for the
            # feedback of a cancelled force (second order in 1e-9) and FFT round-off
            # (~1e-16 * 4.3 kN * sqrt(256)). Brief: < 1e-6 of m_p R w^2; measured
            # 5.5e-13 (consistent) and 6.9e-13 (paper); asserted 1e-9.
            print(f"{form}: first-order residual {abs(c[1]) / unit:.2e} m_p R w^2")
            assert abs(c[1]) < 1e-9 * unit
        else:
            # Without counterweights: 2 m_p R w^2 (two cylinders in phase), reduced by
            # the feedback factor m_e / (m_e + 2 m_p) = 1 - 1.4e-9; tolerance 1e-8.
            assert c[1] == pytest.approx(2 * unit, rel=1e-8)
        # Second order: 2 m_p R w^2 (lam + lam^3/4 + 15 lam^5/128 + ...), untouched by
        # the counterweights; the two-term series leaves 15/128 lam^4 + ... = 8.5e-4.
        assert c[2] == pytest.approx(2 * unit * (LAM + LAM**3 / 4), rel=1e-3)
        assert c[2] == pytest.approx(_harmonics(closed)[2], rel=1e-8)


# -- 6. friction regularisation ----------------------------------------------------
EPS_LIST = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
W_FRICTION = 200.0  # rad/s


def _graded_gauss(lo, hi, crossings, d0=1e-11, ratio=2.0, hmax=0.02, order=8):
    """Composite Gauss-Legendre nodes/weights graded geometrically towards crossings.

    Each panel next to a crossing is as wide as (ratio - 1) times its distance from it,
    down to 1e-11 rad; the regularised friction has its sharp layers there (width
    eps V_REF / |dv/dth| >= 1e-6 / 8.8 = 1.1e-7 rad at a dead centre), each spread
    over several panels of 8 Gauss points; elsewhere panels <= 0.02 rad resolve the gas
    harmonics (<= 10 per radian: 0.2 rad of phase per 8-point panel).
    The exact sgn() and |.| break exactly at panel boundaries, so every panel
    integrand is smooth.
    """
    bps = {lo, hi}
    for c in crossings:
        d = d0
        bps.add(c)
        while d < 0.5:
            bps.update(s for s in (c - d, c + d) if lo <= s <= hi)
            d *= ratio
    b = np.array(sorted(bps))
    fine = [b[0]]
    for a, z in zip(b[:-1], b[1:], strict=True):
        n = int(np.ceil((z - a) / hmax))
        fine.extend(a + (z - a) * np.arange(1, n + 1) / n)
    b = np.array(fine)
    xg, wg = np.polynomial.legendre.leggauss(order)
    mid, half = 0.5 * (b[1:] + b[:-1]), 0.5 * (b[1:] - b[:-1])
    return (mid[:, None] + half[:, None] * xg).ravel(), (half[:, None] * wg).ravel()


def _side_force_zeros(m, p) -> np.ndarray:
    """Crank angles in (0, 4 pi) where either piston's side force changes sign.

    The exact |N| has a kink there (and the regularised one a layer of width
    eps N_REF / |dN/dth|): such points become mesh crossings too. Sign changes on a
    grid of 4000 points (zeros of N lie > 0.1 rad apart), then 50 bisection steps.
    """
    keys = ("side_force_1_N", "side_force_2_N")

    def side(th):
        X = np.zeros((6, len(th)))
        X[0], X[3] = th, W_FRICTION
        o = outputs_at(m, X, p)
        return np.vstack([o[k] for k in keys])

    g = np.linspace(0, 4 * np.pi, 4001)[1:-1]
    n = side(g)
    brackets = [(g[i], g[i + 1], n[j, i], j) for j in range(2)
                for i in np.flatnonzero(np.sign(n[j, :-1]) != np.sign(n[j, 1:]))]
    lo, hi, n_lo, which = (np.array(v) for v in zip(*brackets, strict=True))
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        n_mid = side(mid)[which, np.arange(len(mid))]
        left = np.sign(n_mid) == np.sign(n_lo)
        lo, hi = np.where(left, mid, lo), np.where(left, hi, mid)
        n_lo = np.where(left, n_mid, n_lo)
    return 0.5 * (lo + hi)


@pytest.mark.slow
@pytest.mark.parametrize("form", FORMS)
def test_friction_smoothing_converges_to_exact(form):
    """Piston friction at a fixed crank speed over a cycle vs exact sgn() and |.|.

    Block at rest, crank at 200 rad/s, gas on. For each eps the model's friction force
    is compared with the exact ``-(C_P v + (F + C_o |N|) sgn v)`` computed with numpy
    from the same sliding speed and the model's own side force N, so the difference is
    the regularisation alone. Its cycle-mean L1 norm must fall monotonically and
    linearly: near each dead centre (v = 0, where also N = 0 in the paper formulation
    since N ~ tan beta) the tanh layer contributes (F + C_o |N_c|) 2 ln2 eps V_REF /
    |dv/dth|, with |dv/dth| = R w (1 +/- lam) at TDC/BDC; the |N| regularisation adds
    only O(eps^2 log eps).
    """
    m = model(form)
    eng = m.engine
    fr = eng.friction
    Xc = np.zeros((6, 4))
    Xc[0], Xc[3] = [0, np.pi, 2 * np.pi, 3 * np.pi], W_FRICTION
    slope = R * W_FRICTION * np.array([1 + LAM, 1 - LAM, 1 + LAM, 1 - LAM])
    rows = []
    for eps in EPS_LIST:
        p = m.params({"model.friction_smoothing": eps})
        kinks = [k * np.pi for k in range(5)]  # dead centres: v = 0
        kinks += list(_side_force_zeros(m, p))
        th, wt = _graded_gauss(0, 4 * np.pi, kinks)
        X = np.zeros((6, len(th)))
        X[0], X[3] = th, W_FRICTION
        v = -R * W_FRICTION * np.sin(th) * (1 + LAM * np.cos(th)
                                            / np.sqrt(1 - LAM**2 * np.sin(th) ** 2))
        o = outputs_at(m, X, p)
        oc = outputs_at(m, Xc, p)
        for j in (1, 2):
            f, n = o[f"piston_friction_{j}_N"], o[f"side_force_{j}_N"]
            exact = -(fr.piston_hydrodynamic * v
                      + (fr.ring_dry_force + fr.piston_dry_coefficient * np.abs(n))
                      * np.sign(v))
            l1 = wt @ np.abs(f - exact) / (4 * np.pi)
            power_err = wt @ (-(f - exact) * v) / (4 * np.pi)  # friction power error
            n_c = oc[f"side_force_{j}_N"]
            asym = 2 * np.log(2) * eps * np.sum(
                (fr.ring_dry_force + fr.piston_dry_coefficient * np.abs(n_c)) / slope
            ) / (4 * np.pi)
            rows.append((eps, j, l1, l1 / asym, power_err))
    print(f"\n{form}: eps, piston, L1 error (N), L1 / asymptote, friction power error (W)")
    for r in rows:
        eps, j, l1, ratio, perr = r
        print(f"  {eps:.0e}  {j}  {l1:.4e}  {ratio:.5f}  {perr:.3e}")
    for j in (1, 2):
        l1 = np.array([r[2] for r in rows if r[1] == j])
        ratio = np.array([r[3] for r in rows if r[1] == j])
        perr = np.array([abs(r[4]) for r in rows if r[1] == j])
        assert np.all(np.diff(l1) < 0)  # monotone
        # Linear once eps is small: decade ratios measured 10.14 and 10.02 (paper),
        # 10.10 and 10.01 (consistent) for eps <= 1e-4.
        assert np.all((l1[2:-1] / l1[3:] > 9) & (l1[2:-1] / l1[3:] < 11))
        # The asymptotic constant itself: L1 / asymptote measured 1.0021 / 1.0015
        # (paper / consistent, 1e-5) and 1.00025 / 1.00018 (1e-6); the next term falls
        # like eps log eps. The quadrature error is far below: refining the mesh (ratio
        # 1.2, hmax 0.004, 10-point Gauss) moves L1 by < 1.2e-5 relative at eps = 1e-2
        # and by < 6e-6 for eps <= 1e-4, against the 1e-3 tolerance below.
        assert abs(ratio[-2] - 1) < 1e-2 and abs(ratio[-1] - 1) < 1e-3
        # The cycle-mean friction power converges faster (O(eps^2): v (sgn v - tanh)
        # is even about a crossing), measured 2.4e-5 W at 1e-4, 3.1e-7 W at 1e-5 (paper).
        assert np.all(np.diff(perr) < 0)
        # and is negligible against the mean piston friction power (~200 W).
        assert perr[-1] < 1e-9 * np.mean(np.abs(exact * v))


@pytest.mark.slow
@pytest.mark.parametrize("form", FORMS)
def test_friction_smoothing_startup_converges(form):
    """0.2 s of the start-up scenario: the final state converges as eps -> 0.

    CVODES at rtol 1e-11 / atol 1e-13: repeating at rtol 1e-12 moves the finest
    (1e-5 vs 1e-6) differences by < 2 % (crank speed 0.3 %; at rtol 1e-10 up to 10 %),
    so the decade ratios below are physics, not integration noise. eps = 1e-2 is left
    out: it is outside the asymptotic range (the crank-angle difference 1e-2 -> 1e-3
    equals the 1e-3 -> 1e-4 one).
    """
    m = model(form)
    sim = Simulator(m, rtol=1e-11, atol=1e-13)
    cols = ["crank_angle_rad", "crank_speed_rad_s", "roll_rad", "bounce_m",
            "roll_rate_rad_s", "bounce_rate_m_s"]
    finals = []
    for eps in (1e-3, 1e-4, 1e-5, 1e-6):
        r = simulate_startup(m, t_end=0.2, load_torque=0.0, dt_out=5e-3, simulator=sim,
                             params=m.params({"model.friction_smoothing": eps}))
        assert r.table["time_s"].iloc[-1] == pytest.approx(0.2)
        finals.append(r.table[cols].to_numpy()[-1])
    diffs = np.abs(np.diff(np.array(finals), axis=0))
    print(f"\n{form}: |state(eps) - state(eps/10)| at t = 0.2 s, rows eps = 1e-3, 1e-4, "
          f"1e-5\n{diffs}\ndecade ratios\n{diffs[:-1] / diffs[1:]}")
    # Roughly linear in eps: every component's difference falls by 6.4 .. 8.3 per
    # decade from 1e-3 and by 8.6 .. 8.9 from 1e-4 (measured); asserted > 4.
    assert np.all(diffs[:-1] / diffs[1:] > 4)
    assert diffs[-1, 1] < 1e-6 * finals[-1][1]  # speed: 3e-6 of 173 rad/s


# -- 7. paper vs consistent --------------------------------------------------------
# Where the paper's simplifications are exact: no conrod inertia, no counterweight, no
# big-end friction, and a block too heavy to move (the paper neglects the horizontal
# piston inertia and couples crank and block only partially).
EXACT_PAPER = {"masses.conrod_inertia": 0.0, "counterweights.mass": 0.0,
               "friction.big_end_bearing": 0.0, "masses.block_mass": 1e9,
               "masses.block_roll_inertia": 1e9}


def _random_states(n=200, seed=0):
    rng = np.random.default_rng(seed)
    X = np.zeros((6, n))  # block at rest: phi = y = 0 and rates 0
    X[0] = rng.uniform(0, 4 * np.pi, n)
    X[3] = rng.uniform(10, 400, n)
    U = np.vstack([rng.uniform(0, 50, n), rng.uniform(0, 50, n)])
    return X, U


def _both(overrides):
    X, U = _random_states()
    return [outputs_at(model(f, overrides), X, model(f, overrides).p0, U) for f in FORMS]


def test_paper_equals_consistent_where_simplifications_are_exact():
    oc, op = _both(EXACT_PAPER)
    # The remaining differences are the block's motion: roll/bounce accelerations
    # ~F / 1e9 fed back through inertias I_CR, m_p (R + l)^2, m_p, i.e. relative
    # (I_CR + 2 m_p (R + l)^2) / I_C + 2 m_p / m_e ~ 1e-9 of the crank torque terms.
    # Tolerance 1e-8 of the largest |theta''| (5.1e3 rad/s^2); measured 8.2e-11.
    scale = np.max(np.abs(oc["theta_ddot"]))
    err = np.max(np.abs(op["theta_ddot"] - oc["theta_ddot"]))
    print(f"\nexact-paper setting: max |dtheta''| / max |theta''| = {err / scale:.2e}")
    assert err < 1e-8 * scale
    # Same side forces (sign included) and friction: measured 1.6e-11 relative.
    for key in ("side_force_1_N", "side_force_2_N", "piston_friction_1_N",
                "piston_friction_2_N"):
        assert np.max(np.abs(op[key] - oc[key])) < 1e-8 * np.max(np.abs(oc[key]))


def test_paper_vs_consistent_default_engine_differences():
    """Documents (prints) how far apart the formulations are on the built-in engine."""
    oc, op = _both({})
    report = {}
    for key in ("theta_ddot", "phi_ddot", "y_ddot", "side_force_1_N",
                "piston_friction_1_N"):
        scale = np.max(np.abs(oc[key]))
        report[key] = np.max(np.abs(op[key] - oc[key])) / scale
    print("\ndefault engine, max |paper - consistent| / max |consistent|:")
    for k, v in report.items():
        print(f"  {k:22s} {v:.3e}")
    # Measured: theta'' 6.3e-2, phi'' 0.46, y'' 5.9e-2, side force 0.31, friction 0.20.
    # Loose bounds (the values are model differences, not numerics): the paper's
    # crank acceleration is off by percent, not by orders of magnitude.
    assert 1e-3 < report["theta_ddot"] < 0.2
    assert report["phi_ddot"] > 0.1  # roll inertia I_C alone vs ~2.52 kg m^2 + coupling
