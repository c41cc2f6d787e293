"""Friction elements: regularised sign and absolute value, piston and bearing friction.

The dry-friction terms ``sgn(v)`` and ``|N|`` are replaced by smooth approximations
with one dimensionless regularisation parameter ``eps`` (engine key
``model.friction_smoothing``): ``sgn(v) ~ tanh(v / (eps V_REF))`` and
``|N| ~ sqrt(N^2 + (eps N_REF)^2)``. Both tend to the exact functions as eps -> 0.
"""

from __future__ import annotations

import casadi as ca

from mountopt.model.kinematics import Expr

V_REF = 1.0  # m/s: sliding-speed scale of the sign regularisation
N_REF = 1000.0  # N: side-force scale of the absolute-value regularisation


def smooth_sign(v: Expr, eps: Expr) -> Expr:
    """Regularised sgn(v) for a sliding speed v (m/s)."""
    return ca.tanh(v / (eps * V_REF))


def smooth_abs(x: Expr, eps: Expr) -> Expr:
    """Regularised |x| for a force x (N)."""
    return ca.sqrt(x**2 + (eps * N_REF) ** 2)


def piston_friction(sliding_speed: Expr, side_force: Expr, C_P: Expr, F_ring: Expr,
                    C_o: Expr, eps: Expr) -> Expr:
    """Friction force on a piston along the cylinder axis (N, +up), opposing sliding.

    ``-(C_P v + (F + C_o |N|) sgn(v))``: hydrodynamic shear plus ring and skirt dry
    friction (the skirt part proportional to the side force N), paper eqs (13)-(14).
    """
    dry = F_ring + C_o * smooth_abs(side_force, eps)
    return -(C_P * sliding_speed + dry * smooth_sign(sliding_speed, eps))
