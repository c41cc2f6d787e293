"""Per-cylinder quantities shared by both formulations.

Cylinder 1's pin is at crank angle ``theta``; cylinder 2's pin lags it by
``geometry.crank_pin_angle`` and it fires ``geometry.firing_interval`` later.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from mountopt.model.gas import RPM_PER_RAD_S, GasTable, gas_pressure, piston_area
from mountopt.model.kinematics import Expr, conrod_angle, gudgeon_height
from mountopt.model.params import Params


@dataclass
class Cylinder:
    """Kinematics and gas load of one cylinder at the current state.

    Attributes (SI): ``theta`` pin angle from the upward axis; ``beta`` conrod
    obliquity; ``s`` gudgeon-pin height above the crank centre; ``ds``, ``dbeta``
    derivatives w.r.t. theta; ``s_dot``/``beta_dot``/``beta_ddot`` time derivatives;
    ``gas_force`` net pressure force on the crown, (p - p_crankcase) A, downward (N).
    """

    theta: Expr
    beta: Expr
    s: Expr
    ds: Expr
    dbeta: Expr
    s_dot: Expr
    beta_dot: Expr
    beta_ddot: Expr
    gas_force: Expr
    cylinder_force: Expr
    crankcase_force: Expr


def cylinders(theta: ca.SX, theta_dot: Expr, theta_ddot: Expr, P: Params,
              gas: GasTable | np.ndarray, gas_b: np.ndarray | None = None
              ) -> list[Cylinder]:
    """Both cylinders; ``theta`` must be a symbolic primitive (derivatives taken).

    ``gas`` is the engine's :class:`~mountopt.model.gas.GasTable`
    (``GasTable.from_engine(engine)``), or the coefficients ``gas_a, gas_b`` of one series (Pa).
    A table of several traces is interpolated at the instantaneous crank speed
    ``theta_dot`` (in r/min) and at ``P["gas.load"]``: both cylinders see the
    same interpolated series, each at its own firing phase.
    """
    gas_a, gas_b = gas_series(theta_dot, P, gas, gas_b)
    R, l = P["geometry.crank_radius"], P["geometry.conrod_length"]
    area = piston_area(P["geometry.bore"])
    lags = [0.0, P["geometry.crank_pin_angle"]]
    firing = [0.0, P["geometry.firing_interval"]]
    return [cylinder(theta, theta_dot, theta_ddot, lag, fire, R, l, area,
                     P["operation.crankcase_pressure"], gas_a, gas_b)
            for lag, fire in zip(lags, firing, strict=True)]


def gas_series(theta_dot: Expr, P: Params, gas: GasTable | np.ndarray,
               gas_b: np.ndarray | None = None) -> tuple:
    """The pressure series' coefficients (Pa) at the crank speed ``theta_dot`` (rad/s):
    one series as is, a table of traces interpolated at the speed and ``gas.load``."""
    if gas_b is not None:
        return np.asarray(gas), gas_b
    if gas.single:
        return gas.a[0, 0], gas.b[0, 0]
    return gas.coefficients(theta_dot * RPM_PER_RAD_S, P["gas.load"])


def cylinder(theta: ca.SX, theta_dot: Expr, theta_ddot: Expr, lag: Expr, fire: Expr,
             R: Expr, l: Expr, area: Expr, p_crankcase: Expr, gas_a, gas_b) -> Cylinder:
    """One cylinder whose crank angle (from its own axis) is ``theta - lag`` (rad) and
    which fires at ``theta = fire``; ``theta`` a symbolic primitive.

    ``R``, ``l`` crank radius and conrod length (m), ``area`` piston area (m^2),
    ``p_crankcase`` (Pa), ``gas_a``/``gas_b`` the pressure series (Pa).
    """
    th = theta - lag
    beta = conrod_angle(th, R, l)
    s = gudgeon_height(th, R, l)
    ds = ca.jacobian(s, theta)
    dbeta = ca.jacobian(beta, theta)
    d2beta = ca.jacobian(dbeta, theta)
    p_cyl = gas_pressure(theta - fire, gas_a, gas_b)
    f_cyl = p_cyl * area
    f_cc = p_crankcase * area
    return Cylinder(
        theta=th, beta=beta, s=s, ds=ds, dbeta=dbeta,
        s_dot=ds * theta_dot, beta_dot=dbeta * theta_dot,
        beta_ddot=dbeta * theta_ddot + d2beta * theta_dot**2,
        gas_force=f_cyl - f_cc, cylinder_force=f_cyl, crankcase_force=f_cc,
    )
