"""The mount models' internal states in the engine models (issue 15).

A model's state vector is ``x = (q, q', s)``: the mechanical states of the model
contract, then the internal states ``s`` of every mount direction that is not
Kelvin-Voigt, mount by mount, direction by direction (:class:`MountStates`). Each such
direction adds the force ``-F_extra(d, s)`` of :mod:`.mount_models` on the block along
its axis (the main spring ``k`` and damper ``c`` stay where they were: potential and
dissipation), and ``s' = rhs(d, d', s)``. With every mount Kelvin-Voigt there are no
internal states and nothing here enters the model.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from mountopt.description.engine import Engine
from mountopt.model.mount_keys import (
    planar_model,
    planar_parameter_keys,
    spatial_models,
    spatial_parameter_keys,
)
from mountopt.model.mount_models import MountModel
from mountopt.model.signals import Signal

#: Scale (solver scaling) of an internal state by unit: mm-like deflections, rates.
STATE_SCALE = {"m": 1e-4, "m/s": 0.01}


@dataclass(frozen=True)
class MountDirection:
    """One non-Kelvin-Voigt mount direction: ``label`` (``"a"``, ``"engine_w"``), its
    model, the engine key of each model parameter and where its states sit in ``s``."""

    label: str
    title: str
    model: MountModel
    keys: dict[str, str]
    offset: int

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + self.model.n_states)


@dataclass(frozen=True)
class MountStates:
    """The internal states of an engine's mounts (possibly none)."""

    directions: tuple[MountDirection, ...]

    @property
    def n(self) -> int:
        return sum(d.model.n_states for d in self.directions)

    def names(self) -> list[str]:
        """State names (model ``state_names`` entries)."""
        return [f"mount_{d.label}_{s}" for d in self.directions
                for s in d.model.state_names()]

    def signals(self) -> list[Signal]:
        out = []
        for d in self.directions:
            for s, unit in zip(d.model.state_names(), d.model.state_units(), strict=True):
                col = f"mount_{d.label}_{s}_" + ("m_s" if unit == "m/s" else "m")
                out.append(Signal(col, unit, f"{d.title} internal state {s}"))
        return out

    def scale(self) -> np.ndarray:
        return np.array([STATE_SCALE[u] for d in self.directions
                         for u in d.model.state_units()])

    def parameters(self, d: MountDirection, P) -> dict:
        return {name: P[key] for name, key in d.keys.items()}


@dataclass(frozen=True)
class EngineMountDirection:
    """One mount direction of an engine: its label, model and parameter values."""

    mount: str
    direction: str
    model: MountModel
    parameters: dict[str, float]

    def stiffness(self, frequency_hz: np.ndarray) -> np.ndarray:
        return self.model.stiffness(2 * np.pi * np.asarray(frequency_hz, float),
                                    self.parameters)


def mount_states(engine: Engine) -> MountStates:
    """The internal states of an engine's mounts, whatever its body (the body kind's
    :func:`planar_states` or :func:`spatial_states`)."""
    return engine.parts.body.mount_states(engine)


def planar_states(engine: Engine) -> MountStates:
    """Internal states of a planar engine's mounts A and B (vertical direction)."""
    model = planar_model(engine)
    if model.kind == "kelvin-voigt":
        return MountStates(())
    keys = planar_parameter_keys(model)
    dirs = []
    for i, side in enumerate("ab"):
        dirs.append(MountDirection(side, f"mount {side.upper()}", model,
                                   {n: k[i] for n, k in keys.items()}, i * model.n_states))
    return MountStates(tuple(dirs))


def spatial_states(engine: Engine) -> MountStates:
    """Internal states of a spatial engine's mount directions (u, v, w)."""
    dirs, offset = [], 0
    for (name, axis), model in spatial_models(engine).items():
        if model.kind == "kelvin-voigt":
            continue
        dirs.append(MountDirection(f"{name}_{axis}", f"mount {name} ({axis})", model,
                                   spatial_parameter_keys(name, axis, model), offset))
        offset += model.n_states
    return MountStates(tuple(dirs))


def direction_terms(ms: MountStates, d: MountDirection, P, s, deflection, rate
                    ) -> tuple[ca.SX, list, ca.SX]:
    """``(force on the block along the axis, s', stored energy beyond 1/2 k d^2)`` of one
    direction with deflection ``deflection`` and its rate (m, m/s)."""
    par = ms.parameters(d, P)
    z = [s[i] for i in range(d.slice.start, d.slice.stop)]
    force = -d.model.extra_force(deflection, z, par)
    energy = d.model.stored_energy(deflection, z, par) - 0.5 * par["k"] * deflection**2
    return force, d.model.rhs(deflection, rate, z, par), energy


def static_extra(ms: MountStates, P) -> dict[str, ca.SX]:
    """``{label: K(0) - k}`` of every direction (N/m): the static rate the states add
    (the held-crank matrices and the static position use ``k`` plus this)."""
    return {d.label: d.model.static_extra_stiffness(ms.parameters(d, P))
            for d in ms.directions}
