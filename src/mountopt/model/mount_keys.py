"""Engine keys of the mount models (issue 15): which model each mount direction uses
and its parameters, for the planar ``[mounts]`` section and the spatial ``[[mount]]``
tables.

Planar: ``mounts.model = "kelvin-voigt" | "maxwell" | "hydraulic"`` for the vertical
direction of both mounts A and B (B keeps its own ``k_b``, ``c_b``; the model's other
parameters are shared), parameters ``mounts.k1`` .. ``mounts.tau5``,
``mounts.piston_area``, ... Spatial: per mount and local direction,
``mount.<name>.model_w`` with ``mount.<name>.k1_w``, ``mount.<name>.piston_area_w``, ...
The rubber's ``k``/``c`` (``mounts.k``, ``mount.<name>.k_w``) are every model's main
spring and parallel damper. docs/engine_format.md, "Mount models".
"""

from __future__ import annotations

from typing import Any, Literal

from mountopt.description.schema import quantity
from mountopt.model.mount_models import (  # the physics defines its parameters
    DECOUPLER_PARAMETERS,
    HYDRAULIC_PARAMETERS,
    MAX_BRANCHES,
    MountModel,
    branch_parameters,
)

ModelName = Literal["kelvin-voigt", "maxwell", "hydraulic"]
#: Plausible ranges of the model parameters (docs/engine_format.md).
_RANGES = {
    "k": {"ge": 0, "le": 1e9}, "tau": {"gt": 0, "le": 100.0},
    "piston_area": {"gt": 0, "le": 1.0}, "compliance_upper": {"gt": 0, "le": 1e-3},
    "compliance_lower": {"gt": 0, "le": 1e-3}, "track_inertance": {"gt": 0, "le": 1e12},
    "track_resistance": {"ge": 0, "le": 1e14}, "decoupler_inertance": {"gt": 0, "le": 1e12},
    "decoupler_resistance": {"ge": 0, "le": 1e14}, "decoupler_gap": {"gt": 0, "le": 1e-3},
    "decoupler_stiffness": {"ge": 0, "le": 1e20},
}
MAXWELL_NAMES = tuple(s[0] for s in branch_parameters(MAX_BRANCHES))
HYDRAULIC_NAMES = tuple(s[0] for s in HYDRAULIC_PARAMETERS)
DECOUPLER_NAMES = tuple(s[0] for s in DECOUPLER_PARAMETERS)
PARAMETER_NAMES = MAXWELL_NAMES + HYDRAULIC_NAMES + DECOUPLER_NAMES
SPATIAL_DIRECTIONS = ("u", "v", "w")


def _specs() -> dict[str, tuple[str, str]]:
    out = {}
    for name, unit, meaning in (branch_parameters(MAX_BRANCHES) + HYDRAULIC_PARAMETERS
                                + DECOUPLER_PARAMETERS):
        out[name] = (unit, meaning)
    return out


def model_fields(suffixes: tuple[str, ...]) -> dict[str, Any]:
    """pydantic field definitions ``name -> (type, Field)`` of the mount-model keys, one
    set per suffix (``("",)`` planar; ``("_u", "_v", "_w")`` spatial)."""
    fields: dict[str, Any] = {}
    specs = _specs()
    for suf in suffixes:
        where = f" (local {suf[1:]})" if suf else " (vertical, mounts A and B)"
        fields[f"model{suf}"] = (ModelName, quantity(
            "kelvin-voigt", unit="-", meaning="mount model" + where + ": kelvin-voigt "
            "(spring k and damper c), maxwell (k, c and Prony branches k1/tau1 ..) or "
            "hydraulic (k, c and the fluid path)"))
        for name, (unit, meaning) in specs.items():
            rng = _RANGES["k" if name[0] == "k" and name[1:].isdigit() else
                          "tau" if name.startswith("tau") else name]
            fields[f"{name}{suf}"] = (float | None, quantity(
                None, unit=unit, meaning=meaning + where, **rng))
    return fields


def direction_model(values: dict[str, Any], suffix: str, label: str) -> MountModel:
    """The :class:`MountModel` of one direction from a section's values
    (``{field: value}``), or ValueError (one line, naming ``label + field``) for a
    parameter that does not belong to the chosen model or one that is missing."""
    kind = values.get(f"model{suffix}") or "kelvin-voigt"

    def given(name: str) -> bool:
        return values.get(f"{name}{suffix}") is not None

    allowed: set[str] = set()
    model = MountModel()
    if kind == "maxwell":
        n = 0
        while n < MAX_BRANCHES and given(f"k{n + 1}"):
            n += 1
        if n == 0:
            raise ValueError(f"{label}k1{suffix}: missing; {label}model{suffix} = "
                             f"\"maxwell\" needs at least one branch k1{suffix}, "
                             f"tau1{suffix}")
        for i in range(1, n + 1):
            if not given(f"tau{i}"):
                raise ValueError(f"{label}tau{i}{suffix}: missing; Maxwell branch {i} needs "
                                 f"k{i}{suffix} and tau{i}{suffix}")
        allowed = {f"{s}{i}" for s in ("k", "tau") for i in range(1, n + 1)}
        model = MountModel("maxwell", n)
    elif kind == "hydraulic":
        for name in HYDRAULIC_NAMES:
            if not given(name):
                raise ValueError(f"{label}{name}{suffix}: missing; a required key with "
                                 f"{label}model{suffix} = \"hydraulic\"")
        dec = [given(n) for n in DECOUPLER_NAMES]
        if any(dec) and not all(dec):
            miss = DECOUPLER_NAMES[dec.index(False)]
            raise ValueError(f"{label}{miss}{suffix}: missing; a decoupler needs all of "
                             + ", ".join(n + suffix for n in DECOUPLER_NAMES))
        allowed = set(HYDRAULIC_NAMES) | (set(DECOUPLER_NAMES) if all(dec) else set())
        model = MountModel("hydraulic", decoupler=all(dec))
    for name in PARAMETER_NAMES:
        if given(name) and name not in allowed:
            raise ValueError(f"{label}{name}{suffix} = {values[name + suffix]!r}: not used "
                             f"with {label}model{suffix} = \"{kind}\""
                             + (" (Maxwell branches are numbered 1, 2, .. without gaps)"
                                if kind == "maxwell" and name in MAXWELL_NAMES else ""))
    return model


def check_section(section: Any, suffixes: tuple[str, ...], label: str) -> None:
    """Validate every direction of a pydantic section (``[mounts]`` or a ``[[mount]]``
    entry); ValueError with a one-line message."""
    values = section.model_dump()
    for suf in suffixes:
        direction_model(values, suf, label)


def planar_model(engine) -> MountModel:
    """The vertical mount model of a planar engine (mounts A and B)."""
    return direction_model(engine.mounts.model_dump(), "", "mounts.")


def planar_parameter_keys(model: MountModel) -> dict[str, tuple[str, str]]:
    """``{model parameter: (engine key of A, of B)}``."""
    keys = {}
    for name in model.parameter_names():
        a = f"mounts.{name}"
        keys[name] = (a, f"mounts.{name}_b" if name in ("k", "c") else a)
    return keys


def spatial_models(engine) -> dict[tuple[str, str], MountModel]:
    """``{(mount name, direction): model}`` of every spatial mount direction."""
    out = {}
    for m in engine.mount or []:
        values = m.model_dump()
        for d in SPATIAL_DIRECTIONS:
            out[(m.name, d)] = direction_model(values, f"_{d}", f"mount.{m.name}.")
    return out


def spatial_parameter_keys(name: str, direction: str, model: MountModel) -> dict[str, str]:
    """``{model parameter: engine key}`` of one spatial mount direction."""
    return {p: f"mount.{name}.{p}_{direction}" for p in model.parameter_names()}


def extend(cls: type, suffixes: tuple[str, ...], spatial: bool) -> type:
    """``cls`` (the ``[mounts]`` section or a ``[[mount]]`` entry) with the mount-model
    fields appended (after its own, so listings keep their order) and their check."""
    from pydantic import model_validator

    fields = model_fields(suffixes)

    def _check_models(self):
        check_section(self, suffixes, f"mount.{self.name}." if spatial else "mounts.")
        return self

    namespace = {"__annotations__": {n: t for n, (t, _) in fields.items()},
                 **{n: f for n, (_, f) in fields.items()},
                 "_check_models": model_validator(mode="after")(_check_models),
                 "__module__": cls.__module__, "__qualname__": cls.__qualname__,
                 "__doc__": cls.__doc__}
    return type(cls.__name__, (cls,), namespace)


#: String-valued keys of a spatial mount (``--set mount.A.model_w=hydraulic``).
SPATIAL_STRING_KEYS = tuple(f"model_{d}" for d in SPATIAL_DIRECTIONS)
