"""Slider-crank kinematics in the block frame (pure CasADi expressions).

Block frame: origin at the crank centre, ``v`` along the cylinder axis (up), ``u``
to the right, viewed from the front; the crank turns counter-clockwise. The crank
angle ``theta`` of a cylinder is measured from the upward cylinder axis, so the pin
sits at ``R (-sin theta, cos theta)`` and ``theta = 0`` is top dead centre.
"""

from __future__ import annotations

import casadi as ca

Expr = ca.SX | ca.MX


def conrod_angle(theta: Expr, R: Expr, l: Expr) -> Expr:
    """Conrod obliquity beta (rad): ``l sin(beta) = R sin(theta)``; beta > 0 after TDC."""
    return ca.asin(R * ca.sin(theta) / l)


def gudgeon_height(theta: Expr, R: Expr, l: Expr) -> Expr:
    """Distance s (m) from crank centre to gudgeon pin: ``R cos(theta) + l cos(beta)``."""
    return R * ca.cos(theta) + ca.sqrt(l**2 - (R * ca.sin(theta)) ** 2)


def piston_displacement(theta: Expr, R: Expr, l: Expr) -> Expr:
    """Piston travel below top dead centre (m): ``R + l - s``."""
    return R + l - gudgeon_height(theta, R, l)


def gudgeon_height_derivative(theta: Expr, R: Expr, l: Expr) -> Expr:
    """ds/dtheta (m/rad) = -R sin(theta) (1 + R cos(theta) / (l cos(beta)))."""
    lcb = ca.sqrt(l**2 - (R * ca.sin(theta)) ** 2)
    return -R * ca.sin(theta) * (1 + R * ca.cos(theta) / lcb)
