"""The powertrain body: the block and everything rigidly fixed to it, as one rigid body
with six degrees of freedom (translation ``t`` of the frame origin, attitude
``Rz(rz) Ry(ry) Rx(rx)``), written exactly for the kinetic energy."""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca

from .frame import Expr, body_angular_velocity, rotation


def inertia_tensor(P: Mapping[str, Expr]) -> Expr:
    """3 x 3 inertia tensor (kg m^2) about the powertrain's centre of mass, engine axes."""
    e = {k: P[f"powertrain.inertia.{k}"] for k in ("xx", "yy", "zz", "xy", "xz", "yz")}
    return ca.vertcat(ca.horzcat(e["xx"], e["xy"], e["xz"]),
                      ca.horzcat(e["xy"], e["yy"], e["yz"]),
                      ca.horzcat(e["xz"], e["yz"], e["zz"]))


def centre_of_mass(P: Mapping[str, Expr]) -> Expr:
    """Centre of mass (m) of the powertrain body, engine frame (at rest)."""
    return ca.vertcat(*[P[f"powertrain.centre_of_mass.{a}"] for a in "xyz"])


def kinetic_energy(q: Expr, qd: Expr, P: Mapping[str, Expr]) -> Expr:
    """``1/2 m |v_G|^2 + 1/2 w^T I_G w`` (J), exact in the attitude.

    ``q = (theta, t_x, t_y, t_z, r_x, r_y, r_z)``; ``w`` the body-axes angular velocity.
    """
    t, r = q[1:4], q[4:7]
    r_G = t + rotation(r[0], r[1], r[2]) @ centre_of_mass(P)
    v_G = ca.jtimes(r_G, q, qd)
    w = body_angular_velocity(r, qd[4:7])
    return 0.5 * P["powertrain.mass"] * ca.sumsqr(v_G) + 0.5 * ca.dot(w, inertia_tensor(P) @ w)


def centre_point(q: Expr, qd: Expr, P: Mapping[str, Expr]):
    """The powertrain's translation as a point mass at its centre of mass
    (:class:`~.inertia.Point`)."""
    from .inertia import point

    r_G = q[1:4] + rotation(q[4], q[5], q[6]) @ centre_of_mass(P)
    return point(P["powertrain.mass"], r_G, q, qd)
