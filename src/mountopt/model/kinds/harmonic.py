"""Prescribed harmonic loads: a source without a crank train (``[source] kind =
"harmonic"``), for rigid-body mount studies and measured load spectra.

Each ``[[excitation]]`` row is a force and a moment varying harmonically with the phase
angle ``theta`` (rad), at an order per revolution of it: frequency = ``order`` x speed,
so that ``mountopt periodic --speed-rpm N`` answers at ``order`` x N / 60 Hz:

    F(theta) = force cos(order theta + phase),   M(theta) = moment cos(order theta + phase)

``force`` (N) and ``moment`` (N m) along the powertrain's axes at rest, the force
acting at ``point`` (m, the powertrain frame; default its centre of mass). The point
moves with the powertrain (``t + rho x point``, linearised as the mounts' points are):
the generalised forces on the block are ``F`` and ``point x F + M``, exactly linear, so
on linear mounts the steady state is the linear response ``(K - w^2 M + i w C)^-1 Q``
of each order (tests/test_harmonic_source.py; docs/model.md section 15). The phase
angle has a unit inertia of its own, coupled to nothing: the load torque (the solvers'
unknown at a given speed) holds it at constant speed with zero mean, and the block
carries no reaction of it. The powertrain needs only ``[powertrain]`` and its
``[[mount]]`` tables; no cylinders, no counterweights, no gas.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from pydantic import model_validator

from mountopt.description.kinds import Parts, Source, register_kind
from mountopt.description.schema import SectionModel, quantity
from mountopt.description.sections import Section

if TYPE_CHECKING:
    from mountopt.description.engine import Engine

#: Highest order (the metrics' order spectra and the excitation analysis run to 10).
MAX_ORDER = 10.0
_LOAD = 1e6  # N, N m: plausible, finite


class Excitation(SectionModel):
    """One harmonic load (see the module doc)."""

    name: str | None = quantity(None, unit="-", meaning="used in engine keys and outputs "
                                "(default: its position 1, 2, ...)")
    order: float = quantity(unit="-", meaning="harmonics per revolution of the phase "
                            "angle (frequency = order x speed); a multiple of 0.5",
                            gt=0, le=MAX_ORDER)
    force: list[float] = quantity([0.0, 0.0, 0.0], unit="N", meaning="amplitude [fx, fy, "
                                  "fz] along the powertrain's axes", shape="vector")
    moment: list[float] = quantity([0.0, 0.0, 0.0], unit="N m", meaning="amplitude [mx, "
                                   "my, mz] about the powertrain's axes", shape="vector")
    point: list[float] | None = quantity(None, unit="m", meaning="where the force acts, "
                                         "powertrain frame (default: its centre of mass)",
                                         shape="vector")
    phase: float = quantity(0.0, unit="rad", meaning="F = force cos(order theta + phase)",
                            ge=-4 * math.pi, le=4 * math.pi)

    @model_validator(mode="after")
    def _check(self) -> Excitation:
        for field, bound in (("force", _LOAD), ("moment", _LOAD), ("point", 5.0)):
            values = getattr(self, field)
            if values is None:
                continue
            if len(values) != 3:
                raise ValueError(f"{field} has {len(values)} entries: must be [x, y, z]")
            for axis, v in zip("xyz", values, strict=True):
                if not -bound <= v <= bound:
                    raise ValueError(f"{field}.{axis} = {v!r}: must be within "
                                     f"-{bound:g} .. {bound:g}")
        if abs(2 * self.order - round(2 * self.order)) > 1e-9:
            raise ValueError(f"order = {self.order!r}: must be a multiple of 0.5 (the "
                             "periodic solve's cycle is two revolutions of the phase)")
        return self


class Harmonic(Source):
    """Prescribed harmonic forces and moments (see the module doc)."""

    name = "harmonic"
    summary = "prescribed harmonic forces and moments at orders of the phase speed"
    bodies = ("spatial",)
    default_body = "spatial"
    sections = (Section("excitation", Excitation, table=True, owner=name, order=15),)

    def check(self, engine: Engine, parts: Parts) -> None:
        if not engine.excitation:
            raise ValueError("[[excitation]]: missing; a required table with [source] kind "
                             "= \"harmonic\" (docs/engine_format.md)")

    # -- what the rigid body asks of its source (model/spatial/parts.py) ----------------
    def spatial_terms(self, engine: Engine, P, q, qd, qdd, w_b, u):
        """The loads' generalised forces; the phase's unit inertia; the loads as outputs."""
        import casadi as ca

        from mountopt.model.spatial.frame import cross
        from mountopt.model.spatial.inertia import point as point_mass
        from mountopt.model.spatial.parts import SourceTerms

        n_q = q.numel()
        theta = q[0]
        # A unit inertia on the phase, fixed to the ground (no coupling to the block).
        rotor = point_mass(1.0, ca.vertcat(ca.cos(theta), ca.sin(theta), 0), q, qd)
        F_tot, M_tot = ca.SX.zeros(3), ca.SX.zeros(3)
        for name, e in self._rows(engine):
            wave = ca.cos(P[f"excitation.{name}.order"] * theta + P[f"excitation.{name}.phase"])
            F = ca.vertcat(*[P[f"excitation.{name}.force.{a}"] for a in "xyz"]) * wave
            M = ca.vertcat(*[P[f"excitation.{name}.moment.{a}"] for a in "xyz"]) * wave
            if e.point is None:
                r = ca.vertcat(*[P[f"powertrain.centre_of_mass.{a}"] for a in "xyz"])
            else:
                r = ca.vertcat(*[P[f"excitation.{name}.point.{a}"] for a in "xyz"])
            F_tot += F
            M_tot += M + cross(r, F)
        on = ca.SX.zeros(n_q)
        on[0] = u[1] - u[0]  # start-up moment and load torque act on the phase only
        on[1:4] = F_tot
        on[4:7] = M_tot
        out_F, out_M = F_tot, M_tot

        def outputs(acc) -> dict:
            out = {f"excitation_force_{a}_N": out_F[i] for i, a in enumerate("xyz")}
            out.update({f"excitation_moment_{a}_Nm": out_M[i] for i, a in enumerate("xyz")})
            return out

        signals, vectors = self.spatial_signals(engine)
        return SourceTerms(points=[rotor], spins=[], kinetic_energy=0.5 * qd[0] ** 2,
                           forces=[on], outputs=outputs, signals=signals, vectors=vectors,
                           drive=None, reaction=None)

    def spatial_signals(self, engine: Engine) -> tuple[list, list]:
        """The loads' sum about the origin: force and moment vectors."""
        from mountopt.model.spatial.signals import load_signals

        return load_signals((("excitation_force", "N", "excitation force", "force"),
                             ("excitation_moment", "Nm", "excitation moment about the "
                              "origin", "moment")))

    def drawing(self, engine: Engine) -> list:
        """``[(name, point, point)]``: where each load acts (a marker)."""
        com = np.array(engine.powertrain.centre_of_mass, float)
        return [(f"load {name}", p, p) for name, p in (
            (name, com if e.point is None else np.array(e.point, float))
            for name, e in self._rows(engine))]

    @staticmethod
    def _rows(engine: Engine) -> list:
        return [(e.name, e) for e in engine.excitation]


HARMONIC = register_kind(Harmonic())
