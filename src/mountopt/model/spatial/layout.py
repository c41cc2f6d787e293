"""Where the spatial model's bodies sit: cylinders, counterweights, balance shafts and
mounts as expressions of the parameter vector (engine keys, docs/engine_format.md).

Every numeric engine value is a symbolic parameter, so positions, angles and rates
can be swept or optimised without rebuilding the model. A ``geometry.layout`` table
has fixed angles; its axial positions scale with ``geometry.cylinder_spacing``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from mountopt.description.engine import Engine
from mountopt.model.cylinder_table import cylinder_table
from mountopt.model.gas import piston_area
from mountopt.model.kinematics import Expr


@dataclass
class CylinderSpec:
    """One cylinder: ``x`` axial position (m), ``bank`` (rad about +x from +z), ``lag``
    of its pin behind pin 1 (rad), ``firing`` crank angle of its firing TDC (rad),
    crank radius ``R``, conrod length ``l`` (m), piston ``area`` (m^2), reciprocating
    mass ``m_p`` (kg), conrod inertia ``I_B`` (kg m^2)."""

    name: str
    x: Expr
    bank: Expr
    lag: Expr
    firing: Expr
    R: Expr
    l: Expr
    area: Expr
    m_p: Expr
    I_B: Expr


@dataclass
class CounterweightSpec:
    """A point mass ``mass`` (kg) at ``radius`` (m) from the crank axis, ``angle`` (rad)
    ahead of its throw's pin (cylinder index ``throw``), at axial position ``x`` (m)."""

    name: str
    throw: int
    mass: Expr
    radius: Expr
    angle: Expr
    x: Expr


@dataclass
class BalanceShaftSpec:
    """Unbalance ``mass`` at ``radius`` on a shaft at (``y``, ``z``), axial ``x``, turning
    at ``ratio`` times the crank (angle ``ratio theta + phase`` from +z); ``inertia``
    about its own axis."""

    name: str
    ratio: int
    x: Expr
    y: Expr
    z: Expr
    mass: Expr
    radius: Expr
    phase: Expr
    inertia: Expr


@dataclass
class MountSpec:
    """A mount at ``point`` (x, y, z) with rates ``k`` and dampings ``c`` along its local
    (u, v, w) and orientation ``angles`` (rx, ry, rz)."""

    name: str
    point: tuple[Expr, Expr, Expr]
    k: tuple[Expr, Expr, Expr]
    c: tuple[Expr, Expr, Expr]
    angles: tuple[Expr, Expr, Expr]


def cylinders(engine: Engine, P: Mapping[str, Expr]) -> list[CylinderSpec]:
    """The engine's cylinders (explicit table or ``geometry.layout``)."""
    out = []
    for c in cylinder_table(engine):
        n = c["name"]
        if c["spacings"] is None:  # explicit table: every value an engine key

            def key(field: str, default: str, n=n, c=c) -> Expr:
                return P[f"cylinder.{n}.{field}"] if c.get(field) is not None else P[default]

            x, bank = P[f"cylinder.{n}.x"], P[f"cylinder.{n}.bank_angle"]
            lag, fire = P[f"cylinder.{n}.pin_angle"], P[f"cylinder.{n}.firing_angle"]
        else:  # layout: fixed angles, positions in cylinder spacings

            def key(field: str, default: str) -> Expr:
                return P[default]

            x = c["spacings"] * P["geometry.cylinder_spacing"]
            bank, lag, fire = c["bank_angle"], c["pin_angle"], c["firing_angle"]
        out.append(CylinderSpec(
            name=n, x=x, bank=bank, lag=lag, firing=fire,
            R=key("crank_radius", "geometry.crank_radius"),
            l=key("conrod_length", "geometry.conrod_length"),
            area=piston_area(key("bore", "geometry.bore")),
            m_p=key("reciprocating", "masses.reciprocating"),
            I_B=key("conrod_inertia", "masses.conrod_inertia")))
    return out


def counterweights(engine: Engine, P: Mapping[str, Expr], cyls: list[CylinderSpec]
                   ) -> list[CounterweightSpec]:
    """Explicit ``[[counterweight]]`` entries; a throw without any gets the planar
    ``[counterweights]`` one (opposite its pin by default, at the cylinder's x)."""
    names = [c.name for c in cyls]
    out, covered = [], set()
    for cw in engine.counterweight or []:
        i = names.index(cw.cylinder)
        covered.add(i)
        pre = f"counterweight.{cw.name}."
        out.append(CounterweightSpec(
            name=cw.name, throw=i, mass=P[pre + "mass"], radius=P[pre + "radius"],
            angle=P[pre + "angle"], x=P[pre + "x"] if cw.x is not None else cyls[i].x))
    for i, c in enumerate(cyls):
        if i not in covered:
            out.append(CounterweightSpec(
                name=f"throw_{c.name}", throw=i, mass=P["counterweights.mass"],
                radius=P["counterweights.radius"], angle=P["counterweights.angle"], x=c.x))
    return out


def balance_shafts(engine: Engine, P: Mapping[str, Expr]) -> list[BalanceShaftSpec]:
    out = []
    for b in engine.balance_shaft or []:
        pre = f"balance_shaft.{b.name}."
        out.append(BalanceShaftSpec(
            name=b.name, ratio=b.ratio, x=P[pre + "x"], y=P[pre + "y"], z=P[pre + "z"],
            mass=P[pre + "mass"], radius=P[pre + "radius"], phase=P[pre + "phase"],
            inertia=P[pre + "inertia"]))
    return out


def mounts(engine: Engine, P: Mapping[str, Expr]) -> list[MountSpec]:
    out = []
    for m in engine.mount:
        pre = f"mount.{m.name}."
        out.append(MountSpec(
            name=m.name, point=tuple(P[pre + a] for a in "xyz"),
            k=tuple(P[pre + f"k_{a}"] for a in "uvw"),
            c=tuple(P[pre + f"c_{a}"] for a in "uvw"),
            angles=tuple(P[pre + f"r{a}"] for a in "xyz")))
    return out
