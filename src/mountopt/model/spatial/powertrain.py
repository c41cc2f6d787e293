"""The powertrain body: the block and everything rigidly fixed to it, as one rigid body
with six degrees of freedom (translation ``t`` of the frame origin, attitude
``Rz(rz) Ry(ry) Rx(rx)``), written exactly for the kinetic energy.

Table 2 is read as the planar consistent model reads it (docs/model.md section 5.1):
the engine body's mass m_e includes the counterweights, and so do ``powertrain.mass``,
``.centre_of_mass`` and ``.inertia`` here, each counterweight counted as its mass on the
crank axis at its axial position (its mean position over a revolution; the planar
model's crank centre); the model takes those point masses out of the body
(:func:`body`) and carries the counterweights as the moving bodies they are.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca

from mountopt.model.spatial.frame import Expr, body_angular_velocity, rotation


@dataclass
class Body:
    """Mass (kg), centre of mass (m, engine frame at rest) and inertia tensor about it
    (kg m^2, engine axes)."""

    mass: Expr
    centre: Expr
    inertia: Expr


def inertia_tensor(P: Mapping[str, Expr]) -> Expr:
    """3 x 3 inertia tensor (kg m^2) of ``[powertrain]`` about its centre of mass."""
    e = {k: P[f"powertrain.inertia.{k}"] for k in ("xx", "yy", "zz", "xy", "xz", "yz")}
    return ca.vertcat(ca.horzcat(e["xx"], e["xy"], e["xz"]),
                      ca.horzcat(e["xy"], e["yy"], e["yz"]),
                      ca.horzcat(e["xz"], e["yz"], e["zz"]))


def described(P: Mapping[str, Expr]) -> Body:
    """The powertrain as ``[powertrain]`` describes it."""
    return Body(P["powertrain.mass"],
                ca.vertcat(*[P[f"powertrain.centre_of_mass.{a}"] for a in "xyz"]),
                inertia_tensor(P))


def _steiner(m: Expr, d: Expr) -> Expr:
    """Inertia (about a point) of a point mass ``m`` at offset ``d`` from it."""
    return m * (ca.dot(d, d) * ca.DM.eye(3) - d @ d.T)


def body(P: Mapping[str, Expr], axis_masses: list[tuple[Expr, Expr]]) -> Body:
    """The powertrain without the point masses ``(m_j, x_j)`` on the crank axis that its
    description includes (the counterweights): mass ``M - sum m_j``, centre and inertia
    by the parallel-axis theorem."""
    total = described(P)
    if not axis_masses:
        return total
    points = [(m, ca.vertcat(x, 0, 0)) for m, x in axis_masses]
    mass = total.mass - sum(m for m, _ in points)
    centre = (total.mass * total.centre - sum(m * r for m, r in points)) / mass
    inertia = total.inertia - sum(_steiner(m, r - total.centre) for m, r in points) \
        - _steiner(mass, centre - total.centre)
    return Body(mass, centre, inertia)


def kinetic_energy(q: Expr, qd: Expr, b: Body) -> Expr:
    """``1/2 m |v_G|^2 + 1/2 w^T I_G w`` (J), exact in the attitude.

    ``q = (theta, t_x, t_y, t_z, r_x, r_y, r_z)``; ``w`` the body-axes angular velocity.
    """
    t, r = q[1:4], q[4:7]
    r_G = t + rotation(r[0], r[1], r[2]) @ b.centre
    v_G = ca.jtimes(r_G, q, qd)
    w = body_angular_velocity(r, qd[4:7])
    return 0.5 * b.mass * ca.sumsqr(v_G) + 0.5 * ca.dot(w, b.inertia @ w)


def centre_point(q: Expr, qd: Expr, b: Body):
    """The body's translation as a point mass at its centre (:class:`~.inertia.Point`)."""
    from mountopt.model.spatial.inertia import point

    r_G = q[1:4] + rotation(q[4], q[5], q[6]) @ b.centre
    return point(b.mass, r_G, q, qd)
