"""Crankshaft counterweights: one point mass per cylinder, opposite (by default) its pin."""

from __future__ import annotations

import casadi as ca

from mountopt.model.kinematics import Expr


def counterweight_position(theta_i: Expr, radius: Expr, angle: Expr) -> Expr:
    """Block-frame position (m) of cylinder i's counterweight, as a (u, v) column.

    ``angle`` is measured from the crank pin in the direction of rotation (pi: opposite).
    """
    a = theta_i + angle
    return ca.vertcat(-radius * ca.sin(a), radius * ca.cos(a))


def counterweight_vertical_force(theta_abs_i: Expr, mass: Expr, radius: Expr,
                                 angle: Expr, speed: Expr) -> Expr:
    """Vertical centrifugal force (N, +up) of one counterweight turning at ``speed``.

    The paper's term ``cos(V) m_u omega^2 R_u`` of eq (23); ``theta_abs_i`` is the pin's
    angle from the vertical (crank angle plus block roll).
    """
    return mass * radius * speed**2 * ca.cos(theta_abs_i + angle)


def counterweight_lateral_force(theta_abs_i: Expr, mass: Expr, radius: Expr,
                                angle: Expr, speed: Expr) -> Expr:
    """Horizontal centrifugal force (N, +right) of one counterweight."""
    return -mass * radius * speed**2 * ca.sin(theta_abs_i + angle)
