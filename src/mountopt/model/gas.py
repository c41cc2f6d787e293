"""Cylinder gas pressure from its Fourier series and the resulting piston forces."""

from __future__ import annotations

import casadi as ca
import numpy as np

from .kinematics import Expr


def gas_pressure(theta: Expr, a: np.ndarray, b: np.ndarray) -> Expr:
    """Absolute cylinder pressure (Pa) at crank angle ``theta`` (rad).

    ``p = a[0]/2 + sum_k a[k] cos(k theta/2) + b[k-1] sin(k theta/2)``; one 4-stroke
    cycle is 4 pi of crank angle and ``theta = 0`` is the cylinder's firing TDC.
    Works for CasADi expressions and numpy arrays alike.
    """
    lib = np if isinstance(theta, np.ndarray | float | int) else ca
    p = a[0] / 2 + 0 * theta
    for k in range(1, len(a)):
        p = p + a[k] * lib.cos(k * theta / 2) + b[k - 1] * lib.sin(k * theta / 2)
    return p


def piston_area(bore: Expr) -> Expr:
    """Piston crown area (m^2)."""
    return np.pi * bore**2 / 4
