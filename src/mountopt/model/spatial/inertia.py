"""The inertia side of Lagrange's equations, ``d/dt dT/dq' - dT/dq = M(q) q'' + h(q, q')``,
evaluated body by body in the projected Newton-Euler form (Kane's equations).

For a point mass at ``r(q)``: ``T = 1/2 m |J q'|^2`` with ``J = dr/dq`` gives exactly
``m J^T (J q'' + c)``, ``c = (dJ/dt) q'``. For a rigid body whose angular velocity in
block axes is ``W(q) q'`` and whose inertia ``I`` is constant in block axes (the
powertrain itself, and the bodies spinning about axes parallel to the crank: axially
symmetric), ``T = 1/2 w^T I w`` gives ``W^T (I w' + w_b x I w)`` with ``w_b`` the
block's angular velocity (Euler's equation in block axes). These are the Lagrange
terms written out: ``tests/test_spatial_energy.py`` checks them against the
derivatives of the model's exact kinetic energy. Differentiating T twice symbolically
gives the same equations at about three times the evaluation cost.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from mountopt.model.spatial.frame import Expr, cross


@dataclass
class Point:
    """A point mass: position Jacobian ``J`` (3 x n) and ``c = (dJ/dt) q'``; its
    absolute acceleration is ``J q'' + c``."""

    mass: Expr
    r: Expr
    J: Expr
    c: Expr

    def acceleration(self, qdd: Expr) -> Expr:
        return self.J @ qdd + self.c


@dataclass
class Spin:
    """A body with inertia ``diag(I, 0, 0)`` in block axes (``I`` about an axis parallel
    to the crank; its inertia about the other axes is in the powertrain) turning at
    ``rate`` about it: its angular velocity in block axes is ``w_b + (rate - w_x) e_x``."""

    inertia: Expr
    rate: Expr


def point(mass: Expr, r: Expr, q: Expr, qd: Expr) -> Point:
    J = ca.jacobian(r, q)
    return Point(mass, r, J, ca.jtimes(J @ qd, q, qd))


def generalised_inertia(points: list[Point], spins: list[Spin], w_b: Expr,
                        inertia_b: Expr, q: Expr, qd: Expr) -> tuple[Expr, Expr]:
    """``(M, h)`` with ``d/dt dT/dq' - dT/dq = M q'' + h`` for the point masses, the
    powertrain's rotation (``inertia_b`` about its centre of mass, angular velocity
    ``w_b`` in block axes; its translation is one of ``points``) and the spins."""
    n = q.numel()
    M, h = ca.SX.zeros(n, n), ca.SX.zeros(n)
    for pt in points:
        M += pt.mass * (pt.J.T @ pt.J)
        h += pt.mass * (pt.J.T @ pt.c)
    W = ca.jacobian(w_b, qd)
    Iw = inertia_b @ w_b
    M += W.T @ inertia_b @ W
    h += W.T @ (inertia_b @ ca.jtimes(w_b, q, qd) + cross(w_b, Iw))
    for s in spins:
        Ws = ca.jacobian(s.rate, qd)  # 1 x n: the spin's rate about the block's x axis
        # w = w_b + (rate - w_x) e_x, I w = (I rate, 0, 0); Euler in block axes:
        # W_w^T (I w' + w_b x I w). Only the x row of I w' is nonzero, and
        # (w_b x I rate e_x) = I rate (0, w_z, -w_y).
        Ww = W + ca.vertcat(Ws - W[0, :], ca.SX.zeros(2, n))
        torque = ca.vertcat(s.inertia * ca.jtimes(s.rate, q, qd),
                            s.inertia * s.rate * w_b[2], -s.inertia * s.rate * w_b[1])
        M += s.inertia * (Ws.T @ Ws)
        h += Ww.T @ torque
    return M, h
