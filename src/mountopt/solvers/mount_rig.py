"""A single mount on a test rig: a model the periodic solvers take, and its dynamic
stiffness from their solutions.

The rig drives one mount direction with the deflection ``d = a sin(theta / 2)``: the
"crank angle" theta is the drive's phase (twice it, so one drive period is the
solvers' 4 pi cycle) and the "crank speed" theta' = 2 omega is held constant by a
unit inertia on which only the (unknown, at a solution zero) load torque acts. The
states are ``(theta, theta', s)`` with ``s`` the mount model's internal states; the
outputs are the mount's resisting force ``F`` and the deflection ``d``. The first
harmonics of F and d over a cycle give the mount's dynamic stiffness
``K(i omega) = F_1 / d_1`` as the periodic forced response of its ODE (the check of
the closed forms of :mod:`.mount_models` in tests/test_mount_models.py; the solver's
collocation error, not a formula, is then what separates the two).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mountopt.description.engine import load_engine
from mountopt.model.mount_models import MountModel
from mountopt.model.signals import Signal
from mountopt.model.system import EngineModel


def build_rig(model: MountModel, amplitude: float = 1e-4) -> EngineModel:
    """The rig model of ``model``: parameters ``p`` in ``model.parameter_names()``
    order, drive amplitude ``amplitude`` (m). Outputs ``mount_force_N`` (resisting
    force), ``deflection_m``."""
    names = model.parameter_names()
    n_s = model.n_states
    x = ca.SX.sym("x", 2 + n_s)
    p = ca.SX.sym("p", len(names))
    u = ca.SX.sym("u", 2)
    par = dict(zip(names, ca.vertsplit(p), strict=True))
    theta, omega2 = x[0], x[1]
    s = [x[2 + i] for i in range(n_s)]
    d = amplitude * ca.sin(theta / 2)
    v = amplitude * ca.cos(theta / 2) * omega2 / 2
    xdot = ca.vertcat(omega2, -u[0], *model.rhs(d, v, s, par))
    y = ca.vertcat(model.force(d, v, s, par), d)
    dynamics = ca.Function("dynamics", [x, p, u], [xdot], ["x", "p", "u"], ["xdot"])
    outputs = ca.Function("outputs", [x, p, u], [y], ["x", "p", "u"], ["y"])
    pp, load = ca.SX.sym("p", len(names)), ca.SX.sym("load")
    static = ca.Function("static_state", [pp, load], [ca.DM.zeros(1)], ["p", "load"], ["q"])
    signals = [Signal("drive_speed_rad_s", "rad/s", "drive phase rate", "crank_speed",
                      "crank_speed")]
    signals += [Signal(f"mount_{n}_" + ("m_s" if un == "m/s" else "m"), un, n)
                for n, un in zip(model.state_names(), model.state_units(), strict=True)]
    signals += [Signal("mount_force_N", "N", "mount force", "force", "mount_force"),
                Signal("deflection_m", "m", "mount deflection")]
    scale = np.array([1.0, 300.0] + [1e-4 if un == "m" else 0.01
                                     for un in model.state_units()])
    return EngineModel(engine=load_engine(), param_keys=names, p0=np.zeros(len(names)),
                       dynamics=dynamics, outputs=outputs,
                       output_names=["mount_force_N", "deflection_m"], drive=None,
                       state_names=("theta", "theta_dot", *model.state_names()),
                       n_internal=n_s, signals=signals, static_state=static,
                       state_scale=scale)


def first_harmonic(sol, name: str) -> complex:
    """``(1/2pi) int g(theta) e^{-i theta/2} dtheta`` over the cycle (the drive's
    frequency) by the solution's quadrature weights."""
    g = sol.column(name)
    return complex(np.sum(sol.weights * g * np.exp(-0.5j * sol.theta)) / (2 * np.pi))


def rig_stiffness(solver, frequencies_hz, params: np.ndarray) -> np.ndarray:
    """Dynamic stiffness (N/m, complex) of the rig's mount from periodic solves at each
    drive frequency (Hz); ``solver`` a periodic solver on :func:`build_rig`'s model.
    Raises NotConvergedError if a solve fails."""
    from mountopt.solvers.periodic import OperatingPoint

    out = []
    for f in np.atleast_1d(frequencies_hz):
        sol = solver.solve(OperatingPoint(speed_rad_s=4 * np.pi * float(f)),
                           params).require_converged()
        out.append(first_harmonic(sol, "mount_force_N") / first_harmonic(sol, "deflection_m"))
    return np.array(out)
