"""Cylinder gas pressure from its Fourier series and the resulting piston forces.

An engine carries one series (used at every speed) or a table of series measured at
several crank speeds and loads (:class:`GasTable`); the model then interpolates the
coefficients piecewise-linearly in the *instantaneous* crank speed and in
``gas.load``, held constant beyond the table (``docs/pressure.md``, "Several traces").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from mountopt.model.kinematics import Expr
from mountopt.model.pressure import gas_grid

#: r/min per rad/s.
RPM_PER_RAD_S = 30.0 / math.pi


def gas_pressure(theta: Expr, a: np.ndarray, b: np.ndarray) -> Expr:
    """Absolute cylinder pressure (Pa) at crank angle ``theta`` (rad).

    ``p = a[0]/2 + sum_k a[k] cos(k theta/2) + b[k-1] sin(k theta/2)``; one 4-stroke
    cycle is 4 pi of crank angle and ``theta = 0`` is the cylinder's firing TDC.
    Works for CasADi expressions and numpy arrays alike (``a``, ``b`` may be CasADi
    expressions too, e.g. interpolated coefficients).
    """
    lib = np if isinstance(theta, np.ndarray | float | int) else ca
    p = a[0] / 2 + 0 * theta
    for k in range(1, len(a)):
        p = p + a[k] * lib.cos(k * theta / 2) + b[k - 1] * lib.sin(k * theta / 2)
    return p


def hat_weights(x: Expr, nodes: np.ndarray) -> list:
    """Piecewise-linear interpolation weights of ``x`` on strictly increasing ``nodes``.

    ``sum_i w_i f_i`` is the linear interpolant of values ``f_i`` at the nodes, held
    at the end values beyond them (clamped). With ``t_j = clip((x - x_j) / (x_{j+1} -
    x_j), 0, 1)``: ``w_0 = 1 - t_0``, ``w_i = t_{i-1} - t_i``, ``w_last = t_last``. The
    weights are non-negative, sum to 1, equal exactly 1 and 0 at a node, and are
    built from ``fmin``/``fmax`` only, so they work on numbers and on CasADi SX/MX
    expressions and are differentiable except at the nodes (kinks).
    """
    nodes = np.asarray(nodes, float)
    if nodes.size == 1:
        return [1.0 + 0 * x]
    numeric = isinstance(x, float | int | np.floating | np.ndarray)
    lo, hi = (np.minimum, np.maximum) if numeric else (ca.fmin, ca.fmax)
    t = [lo(hi((x - x0) / (x1 - x0), 0.0), 1.0)
         for x0, x1 in zip(nodes[:-1], nodes[1:], strict=True)]
    return [1 - t[0], *[t[i - 1] - t[i] for i in range(1, len(t))], t[-1]]


@dataclass(frozen=True)
class GasTable:
    """Pressure series (Pa) on a full grid of crank speeds and loads.

    ``speeds_rpm`` (m,) and ``loads`` (n,) strictly increasing; ``a`` (m, n, N+1) holds
    A_0..A_N and ``b`` (m, n, N) B_1..B_N of the trace at (speed i, load j), series
    with fewer harmonics padded with zeros. A 1 x 1 table (the single ``[gas]``
    series) is used at every speed and load.
    """

    speeds_rpm: np.ndarray
    loads: np.ndarray
    a: np.ndarray
    b: np.ndarray

    @classmethod
    def from_engine(cls, engine) -> GasTable:
        """The table of an engine description's pressure data
        (:func:`mountopt.model.pressure.gas_grid`, Pa)."""
        grid = gas_grid(engine)
        return cls(grid.speeds_rpm, grid.loads, grid.a, grid.b)

    @property
    def single(self) -> bool:
        """One series, independent of speed and load."""
        return self.a.shape[:2] == (1, 1)

    def weights(self, speed_rpm: Expr, load: Expr) -> list[list]:
        """Bilinear weights ``w[i][j]`` of the traces at a speed (r/min) and load."""
        ws = hat_weights(speed_rpm, self.speeds_rpm)
        wl = hat_weights(load, self.loads)
        return [[si * lj for lj in wl] for si in ws]

    def coefficients(self, speed_rpm: Expr, load: Expr) -> tuple[list, list]:
        """Interpolated (A_0..A_N, B_1..B_N) in Pa at a speed (r/min) and load.

        Numbers give numpy arrays; CasADi expressions give lists of expressions.
        """
        if self.single:
            return self.a[0, 0].copy(), self.b[0, 0].copy()
        w = self.weights(speed_rpm, load)
        pairs = [(w[i][j], i, j) for i in range(len(self.speeds_rpm))
                 for j in range(len(self.loads))]
        a = [sum(wij * self.a[i, j, k] for wij, i, j in pairs)
             for k in range(self.a.shape[2])]
        b = [sum(wij * self.b[i, j, k] for wij, i, j in pairs)
             for k in range(self.b.shape[2])]
        numeric = isinstance(speed_rpm, float | int | np.floating) and isinstance(
            load, float | int | np.floating)
        return (np.array(a, float), np.array(b, float)) if numeric else (a, b)

    def pressure(self, theta: Expr, speed_rpm: Expr, load: Expr) -> Expr:
        """Absolute pressure (Pa) at crank angle ``theta`` (rad, from firing TDC)."""
        a, b = self.coefficients(speed_rpm, load)
        return gas_pressure(theta, a, b)


def piston_area(bore: Expr) -> Expr:
    """Piston crown area (m^2)."""
    return np.pi * bore**2 / 4
