"""Energy: with dissipation, gas and load off the spatial model conserves the total
mechanical energy (issue 13, "What must be shown").

The layout has every coupling present: an offset centre of mass with products of
inertia (inline4-transverse), an inclined torque rod and a mount turned about all
three axes, counterweights off their throws' planes, a Lanchester balance-shaft pair
with shaft inertia, a spinning crank and flywheel; the initial state has large block
rotations (50 mrad) and rates, so that the exact rotation terms and the gyroscopic
coupling matter.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mountopt.model import build_model
from spatial_engines import LOSSLESS, builtin_data, engine_from, lossless


def coupled_engine(tmp_path):
    data = lossless(builtin_data("inline4-transverse"))
    data["mount"][1].update({"rx": 0.3, "ry": -0.2, "rz": 0.5})  # turned every way
    data["counterweight"] = [
        {"cylinder": "1", "mass": 0.3, "radius": 0.05, "angle": 2.9, "x": -0.02},
        {"cylinder": "1", "mass": 0.2, "radius": 0.04, "angle": 3.4, "x": 0.02},
        {"cylinder": "3", "mass": 0.4, "radius": 0.045, "angle": 3.0},
    ]
    data["balance_shaft"] = [
        {"ratio": 2, "x": 0.14, "y": 0.08, "z": -0.10, "mass": 0.5, "radius": 0.03,
         "phase": 1.0, "inertia": 0.001},
        {"ratio": -2, "x": 0.14, "y": -0.08, "z": -0.10, "mass": 0.5, "radius": 0.03,
         "phase": -1.0, "inertia": 0.001},
    ]
    return engine_from(tmp_path, data, LOSSLESS)


def test_energy_conserved_with_every_coupling(tmp_path):
    model = build_model(coupled_engine(tmp_path))
    x = ca.SX.sym("x", model.n_x)
    rhs = model.dynamics(x, model.p0, [0.0, 0.0])
    omega = 300.0
    t_end = 10 * 2 * np.pi / omega  # ten crank revolutions
    grid = list(np.linspace(0, t_end, 401)[1:])
    intg = ca.integrator("I", "cvodes", {"x": x, "ode": rhs}, 0.0, grid,
                         {"reltol": 1e-12, "abstol": 1e-13, "max_num_steps": 10**6})
    x0 = np.array([0.3, 1e-3, -2e-3, 1.5e-3, 0.05, -0.03, 0.04,
                   omega, 0.05, -0.04, 0.03, 2.0, -1.5, 1.0])
    X = np.hstack([x0[:, None], np.array(intg(x0=x0)["xf"])])
    E = np.array(model.energy.map(X.shape[1])(X, model.p0)).ravel()
    drift = np.max(np.abs(E - E[0])) / E[0]
    print(f"E0 = {E[0]:.6g} J, max |E - E0| / E0 = {drift:.3e}")
    # The block moves: its share of the energy is not negligible (the test could fail).
    assert np.ptp(X[4:7], axis=1).min() > 1e-3
    # CVODES at rtol 1e-12 keeps the local error ~1e-12 of the state; over the ~1e4
    # steps of ten revolutions the energy error stays far below 1e-8 (measured 1e-10
    # or less), so the 1e-6 has a wide margin and any missing term of the
    # equations (a wrong gyroscopic or rotation term changes the energy at the 1e-3
    # level with these rates) fails it.
    assert drift < 1e-6


def test_energy_not_conserved_with_a_dropped_term(tmp_path):
    """The check can fail: the same run with the crank's spin left out of the
    equations' kinetic energy (I_CR counted once too little) but kept in the energy
    drifts by far more than the tolerance."""
    eng = coupled_engine(tmp_path)
    model = build_model(eng)
    wrong = build_model(eng.with_values({"masses.crank_flywheel_inertia": 0.1}))
    x = ca.SX.sym("x", model.n_x)
    rhs = wrong.dynamics(x, wrong.p0, [0.0, 0.0])
    intg = ca.integrator("I", "cvodes", {"x": x, "ode": rhs}, 0.0,
                         list(np.linspace(0, 0.05, 51)[1:]),
                         {"reltol": 1e-10, "abstol": 1e-12})
    x0 = np.array([0.3, 1e-3, -2e-3, 1.5e-3, 0.05, -0.03, 0.04,
                   300.0, 0.05, -0.04, 0.03, 2.0, -1.5, 1.0])
    X = np.hstack([x0[:, None], np.array(intg(x0=x0)["xf"])])
    E = np.array(model.energy.map(X.shape[1])(X, model.p0)).ravel()
    assert np.max(np.abs(E - E[0])) / E[0] > 1e-4


def test_equations_are_lagrange_of_the_exact_energy(tmp_path):
    """The model's accelerations satisfy Lagrange's equations written from its own
    exact energy (T = E(q, q') - E(q, 0), V = E(q, 0)) by symbolic differentiation:
    the projected Newton-Euler evaluation (model/spatial/inertia.py) is the same
    equations. Lossless, so Q = 0; random states with large rotations and rates."""
    model = build_model(coupled_engine(tmp_path))
    n = model.n_q
    x = ca.SX.sym("x", model.n_x)
    q, qd = x[:n], x[n:]
    E = model.energy(x, model.p0)
    V = model.energy(ca.vertcat(q, ca.DM.zeros(n)), model.p0)
    T = E - V
    p_mom = ca.gradient(T, qd)
    qdd = model.dynamics(x, model.p0, [0.0, 0.0])[n:]
    res = ca.jacobian(p_mom, qd) @ qdd + ca.jtimes(p_mom, q, qd) - ca.gradient(T, q) \
        + ca.gradient(V, q)
    f = ca.Function("r", [x], [res, ca.jacobian(p_mom, qd) @ qdd])
    rng = np.random.default_rng(1)
    for _ in range(5):
        x0 = np.concatenate([[rng.uniform(0, 4 * np.pi)], rng.normal(0, 2e-3, 3),
                             rng.normal(0, 0.05, 3), [rng.uniform(100, 600)],
                             rng.normal(0, 0.05, 3), rng.normal(0, 2.0, 3)])
        r, inertia = (np.array(v).ravel() for v in f(x0))
        # Round-off of O(|M qdd|) terms: relative 1e-15 per operation, ~1e-12 overall.
        assert np.max(np.abs(r)) < 1e-9 * np.max(np.abs(inertia)), (r, inertia)
