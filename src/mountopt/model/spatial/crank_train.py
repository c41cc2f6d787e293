"""The crank train of the spatial model: pistons, conrods, crankshaft, counterweights
and balance shafts, each at its own axial position and bank angle.

Every body is written in block axes as a function of the crank angle ``theta`` and
carried by the block's exact motion ``r = t + A(rho) r_B``. Per cylinder the planar
building blocks are reused (:func:`mountopt.model.cylinders.cylinder` for the slider
crank and gas, :func:`~mountopt.model.counterweights.counterweight_position`,
:func:`~mountopt.model.friction.piston_friction`) in the cylinder's own plane (axes
e_u, e_v of :func:`~.frame.cylinder_axes`); the conrod is, as in the planar model, a
massless link carrying the rotary inertia I_B about an axis parallel to the crank.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca

from ..counterweights import counterweight_position
from ..cylinders import Cylinder, cylinder, gas_series
from ..friction import piston_friction
from .frame import Expr, cross, cylinder_axes, radial, rotation
from .layout import BalanceShaftSpec, CounterweightSpec, CylinderSpec


@dataclass
class CrankTrain:
    """The crank train at the current state (all expressions).

    ``cyls``: planar per-cylinder kinematics and gas (:class:`Cylinder`) with their
    ``specs``; ``pistons``/``weights``/``unbalances``: absolute positions (m) of the
    point masses with their ``masses``; ``spins``: (inertia, rate about the block's x)
    of the bodies spinning about axes parallel to the crank (crank and flywheel, rods,
    balance shafts).
    """

    specs: list[CylinderSpec]
    cyls: list[Cylinder]
    points: list[tuple[Expr, Expr]]  # (mass, absolute position) of every point mass
    pistons: list[Expr]
    axes: list[tuple[Expr, Expr]]  # (e_u, e_v) of each cylinder in absolute axes
    spins: list[tuple[Expr, Expr]]


def build(q: Expr, qd: Expr, qdd: Expr, w_x: Expr, specs: list[CylinderSpec],
          weights: list[CounterweightSpec], shafts: list[BalanceShaftSpec],
          P: Mapping[str, Expr], gas) -> CrankTrain:
    """Positions and spins of every moving body; ``w_x`` is the block's angular velocity
    about its own x axis (body axes), ``gas`` the engine's gas table."""
    theta, t = q[0], q[1:4]
    A = rotation(q[4], q[5], q[6])
    gas_a, gas_b = gas_series(qd[0], P, gas)
    p_cc = P["operation.crankcase_pressure"]
    cyls, pistons, axes, points, spins = [], [], [], [], []
    spins.append((P["masses.crank_flywheel_inertia"], w_x + qd[0]))
    for s in specs:
        c = cylinder(theta, qd[0], qdd[0], s.lag + s.bank, s.firing, s.R, s.l, s.area, p_cc,
                     gas_a, gas_b)
        e_u, e_v = cylinder_axes(s.bank)
        r_p = t + A @ (ca.vertcat(s.x, 0, 0) + c.s * e_v)
        cyls.append(c)
        pistons.append(r_p)
        axes.append((A @ e_u, A @ e_v))
        points.append((s.m_p, r_p))
        spins.append((s.I_B, w_x - c.beta_dot))  # the rod's absolute angle: phi - beta
    for cw in weights:
        s, c = specs[cw.throw], cyls[cw.throw]
        e_u, e_v = cylinder_axes(s.bank)
        uv = counterweight_position(c.theta, cw.radius, cw.angle)
        points.append((cw.mass, t + A @ (ca.vertcat(cw.x, 0, 0) + uv[0] * e_u + uv[1] * e_v)))
    for b in shafts:
        r_b = ca.vertcat(b.x, b.y, b.z) + b.radius * radial(b.ratio * theta + b.phase)
        points.append((b.mass, t + A @ r_b))
        spins.append((b.inertia, w_x + b.ratio * qd[0]))
    return CrankTrain(specs, cyls, points, pistons, axes, spins)


def kinetic_energy(ct: CrankTrain, q: Expr, qd: Expr) -> Expr:
    """Kinetic energy (J) of the crank train's moving parts, exact."""
    T = 0
    for m, r in ct.points:
        T += 0.5 * m * ca.sumsqr(ca.jtimes(r, q, qd))
    for inertia, rate in ct.spins:
        T += 0.5 * inertia * rate**2
    return T


def momenta(ct: CrankTrain, q: Expr, qd: Expr) -> tuple[Expr, Expr]:
    """Linear momentum (N s) and angular momentum about the fixed origin (N m s) of the
    crank train's moving parts (the spinning bodies about the block's x axis)."""
    e_x = rotation(q[4], q[5], q[6])[:, 0]
    Pm, H = ca.DM.zeros(3), ca.DM.zeros(3)
    for m, r in ct.points:
        v = ca.jtimes(r, q, qd)
        Pm += m * v
        H += m * cross(r, v)
    for inertia, rate in ct.spins:
        H += inertia * rate * e_x
    return Pm, H


def time_derivative(e: Expr, q: Expr, qd: Expr, qdd: Expr) -> Expr:
    """d/dt of an expression of (q, q') along the motion (q'' symbolic)."""
    return ca.jtimes(e, q, qd) + ca.jtimes(e, qd, qdd)


def piston_frictions(ct: CrankTrain, sides: list, P: Mapping[str, Expr]) -> list:
    """Axial friction (N, +v on the piston) of each piston for side forces ``sides``."""
    return [piston_friction(c.s_dot, n, P["friction.piston_hydrodynamic"],
                            P["friction.ring_dry_force"], P["friction.piston_dry_coefficient"],
                            P["model.friction_smoothing"])
            for c, n in zip(ct.cyls, sides, strict=True)]


def internal_forces(ct: CrankTrain, qd: Expr, P: Mapping[str, Expr]) -> Expr:
    """Generalised force on theta (N m) of everything between block and crank train
    except the piston friction: gas, big-end and main-bearing friction (as the planar
    consistent formulation, docs/model.md section 5.2)."""
    Q = -P["friction.main_bearings"] * qd[0]
    for c in ct.cyls:
        rel = qd[0] + c.beta_dot  # crank relative to conrod
        Q += -c.gas_force * c.ds - P["friction.big_end_bearing"] * rel * (1 + c.dbeta)
    return Q


def side_force(c: Cylinder, spec: CylinderSpec, a_p: Expr, axes: tuple[Expr, Expr],
               rod_acc: Expr, friction: Expr, big_end: Expr, w: Expr) -> Expr:
    """Liner's normal force on the piston along +u (N), by Newton-Euler for piston and
    rod in the cylinder's plane (docs/model.md section 5.4, the planar formula).

    ``a_p`` absolute piston acceleration, ``axes`` = (e_u, e_v) absolute, ``rod_acc``
    the rod's angular acceleration about the crank-axis direction, ``w`` the crank's
    rate relative to the rod, ``big_end`` = C_km.
    """
    e_u, e_v = axes
    f_perp = (big_end * w - spec.I_B * rod_acc) / spec.l
    f_rod = (spec.m_p * ca.dot(a_p, e_v) + c.gas_force - friction - f_perp * ca.sin(c.beta)
             ) / ca.cos(c.beta)
    return spec.m_p * ca.dot(a_p, e_u) - f_rod * ca.sin(c.beta) + f_perp * ca.cos(c.beta)
