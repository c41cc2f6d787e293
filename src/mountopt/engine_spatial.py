"""The spatial engine sections: powertrain, cylinder table, counterweights, balance
shafts and mounts (``model.dof = "spatial"``, issue 13).

Sections (TOML; documented key by key in docs/engine_format.md, "Spatial engines"):

* ``[powertrain]``: ``mass``, ``centre_of_mass = [x, y, z]``, ``inertia`` (3 x 3
  tensor about the centre of mass, engine axes);
* ``[[cylinder]]``: ``x``, ``bank_angle``, ``pin_angle``, ``firing_angle`` (and
  optional per-cylinder geometry and masses), or the shorthand ``geometry.layout``
  with ``geometry.cylinder_spacing`` (:data:`LAYOUTS`); an explicit table wins;
* ``[[counterweight]]``: per throw, ``cylinder``, ``mass``, ``radius``, ``angle``,
  ``x`` (a throw without entries gets the planar ``[counterweights]`` one);
* ``[[balance_shaft]]``: rotating unbalances geared to the crank;
* ``[[mount]]``: ``name``, ``x, y, z``, ``k_u, k_v, k_w``, ``c_u, c_v, c_w``,
  ``rx, ry, rz``.

Engine keys of these sections have three parts: ``mount.<name>.<key>``,
``cylinder.<name>.<key>``, ``counterweight.<name>.<key>``,
``balance_shaft.<name>.<key>``, and for the powertrain's vector and tensor entries
``powertrain.centre_of_mass.x`` and ``powertrain.inertia.xy`` (setting ``xy`` sets
the symmetric pair). Frame: docs/model.md, "Spatial model".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError, model_validator

from . import mount_keys
from .schema import meaning_of, quantity, range_of, type_error_text, unit_of

if TYPE_CHECKING:
    from .engine import Engine

PI = math.pi
_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, validate_assignment=True,
                     strict=True)
_AXES = ("x", "y", "z")
#: Independent entries of the symmetric inertia tensor, as engine-key suffixes.
INERTIA_ENTRIES = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2),
                   "yz": (1, 2)}
#: Planar-only keys: not used (and refused) with ``model.dof = "spatial"``.
PLANAR_ONLY = ("masses.block_mass", "masses.block_roll_inertia",
               "geometry.crank_pin_angle", "geometry.firing_interval")


# -- layouts -----------------------------------------------------------------------
@dataclass(frozen=True)
class Layout:
    """A standard cylinder table: per cylinder the pin lag behind pin 1, the firing
    crank angle, the bank angle (rad) and the axial position in cylinder spacings."""

    description: str
    firing_order: str
    pins: tuple[float, ...]
    firings: tuple[float, ...]
    banks: tuple[float, ...]
    positions: tuple[float, ...]

    @property
    def n(self) -> int:
        return len(self.pins)


def _inline(description: str, order: str, pins: tuple, firings: tuple) -> Layout:
    n = len(pins)
    return Layout(description, order, pins, firings, (0.0,) * n, tuple(float(i) for i in
                                                                          range(n)))


#: The ``geometry.layout`` shorthands (docs/engine_format.md lists them with sketches).
LAYOUTS: dict[str, Layout] = {
    "inline-2-360": _inline("in-line twin, pins in phase, even firing", "1-2 (360/360)",
                            (0.0, 0.0), (0.0, 2 * PI)),
    "inline-2-180": _inline("in-line twin, pins opposite", "1-2 (180/540)",
                            (0.0, PI), (0.0, PI)),
    "inline-2-270": _inline("in-line twin, pins 270 deg apart", "1-2 (270/450)",
                            (0.0, 1.5 * PI), (0.0, 1.5 * PI)),
    "inline-3": _inline("in-line three, pins 120 deg apart", "1-2-3 (240 each)",
                        (0.0, 4 * PI / 3, 2 * PI / 3), (0.0, 4 * PI / 3, 8 * PI / 3)),
    "inline-4": _inline("in-line four, flat-plane crank", "1-3-4-2 (180 each)",
                        (0.0, PI, PI, 0.0), (0.0, 3 * PI, PI, 2 * PI)),
    "inline-6": _inline("in-line six, mirror-symmetric crank", "1-5-3-6-2-4 (120 each)",
                        (0.0, 2 * PI / 3, 4 * PI / 3, 4 * PI / 3, 2 * PI / 3, 0.0),
                        (0.0, 8 * PI / 3, 4 * PI / 3, 10 * PI / 3, 2 * PI / 3, 2 * PI)),
    "v-twin-90": Layout("90 deg V-twin, one shared crank pin, banks at -45 and +45 deg",
                        "2-1 (270/450): cylinder 1 fires 270 deg after cylinder 2",
                        (0.0, 0.0), (7 * PI / 4, PI / 4), (-PI / 4, PI / 4), (0.0, 1.0)),
    "boxer-2": Layout("flat twin, opposed cylinders, pins opposite", "1-2 (360/360)",
                      (0.0, PI), (1.5 * PI, 3.5 * PI), (-PI / 2, PI / 2), (0.0, 1.0)),
}


# -- sections ----------------------------------------------------------------------
class _Entry(BaseModel):
    model_config = _STRICT

    @model_validator(mode="before")
    @classmethod
    def _no_bool(cls, data: Any) -> Any:
        # pydantic reads true as 1.0 for a float field; an engine value never is one.
        if isinstance(data, dict):
            for name, value in data.items():
                field = cls.model_fields.get(name)
                if field is not None and isinstance(value, bool) and field.annotation not in (
                        bool, bool | None):
                    raise ValueError(f"{name} = {str(value).lower()}: must be a number, "
                                     "not a boolean")
        return data


def _unit_vector_check(name: str, values: list, lo: float, hi: float, unit: str) -> None:
    if len(values) != 3:
        raise ValueError(f"{name} has {len(values)} entries: must be [x, y, z]")
    for axis, v in zip(_AXES, values, strict=True):
        if not lo <= v <= hi:
            raise ValueError(f"{name}.{axis} = {v!r}: must be within {lo:g} .. {hi:g} {unit}")


class Powertrain(_Entry):
    """The block and everything rigidly fixed to it (docs/model.md, "Spatial model")."""

    mass: float = quantity(unit="kg", meaning="mass of the block and everything rigidly "
                           "fixed to it, crankshaft, flywheel and counterweights included "
                           "(Table 2's m_e); without pistons and balance-shaft unbalances",
                           gt=0, le=1e4)
    centre_of_mass: list[float] = quantity(
        unit="m", meaning="[x, y, z] of that mass's centre, engine frame")
    inertia: list[list[float]] = quantity(
        unit="kg m^2", meaning="3 x 3 inertia tensor about the centre of mass in engine "
        "axes (off-diagonal entries: minus the products of inertia), counterweights as "
        "points on the crank axis; without the inertia about the crank axis of what spins "
        "(masses.crank_flywheel_inertia)")

    @model_validator(mode="after")
    def _check(self) -> Powertrain:
        _unit_vector_check("powertrain.centre_of_mass", self.centre_of_mass, -5.0, 5.0, "m")
        I = self.inertia
        if len(I) != 3 or any(len(row) != 3 for row in I):
            raise ValueError("powertrain.inertia: must be a 3 x 3 table [[xx, xy, xz], "
                             "[xy, yy, yz], [xz, yz, zz]]")
        for i in range(3):
            for j in range(3):
                if abs(I[i][j]) > 1e4:
                    raise ValueError(f"powertrain.inertia[{i}][{j}] = {I[i][j]!r}: must be "
                                     "within -1e4 .. 1e4 kg m^2")
        A = np.array(I, float)
        scale = max(np.max(np.abs(A)), 1e-300)
        for i, j in ((0, 1), (0, 2), (1, 2)):
            if abs(A[i, j] - A[j, i]) > 1e-9 * scale:
                raise ValueError(
                    f"powertrain.inertia: not symmetric, [{i}][{j}] = {A[i, j]!r} but "
                    f"[{j}][{i}] = {A[j, i]!r} (an inertia tensor is symmetric)")
        lam = np.linalg.eigvalsh(A)
        moments = ", ".join(f"{v:.6g}" for v in lam)
        if lam[0] <= 1e-12 * scale:
            raise ValueError(f"powertrain.inertia: not positive definite (principal moments "
                             f"{moments} kg m^2): every principal moment must be > 0")
        if lam[0] + lam[1] < lam[2] * (1 - 1e-12):
            raise ValueError(
                f"powertrain.inertia: principal moments {moments} kg m^2 violate the "
                "triangle inequality I1 + I2 >= I3 (no rigid body has them)")
        return self


class CylinderEntry(_Entry):
    """One cylinder: axial position, bank, pin and firing angle; optional overrides."""

    name: str | None = quantity(None, unit="-", meaning="used in engine keys and outputs "
                                "(default: its position 1, 2, ...)")
    x: float = quantity(unit="m", meaning="axial position of the cylinder axis along the "
                        "crank axis (0: cylinder 1's throw)", ge=-5.0, le=5.0)
    bank_angle: float = quantity(0.0, unit="rad", meaning="cylinder axis rotated about +x "
                                 "from +z", ge=-PI, le=PI)
    pin_angle: float = quantity(0.0, unit="rad", meaning="lag of this cylinder's crank "
                                "pin behind pin 1 (the pin points up at theta = pin_angle)",
                                ge=-4 * PI, le=4 * PI)
    firing_angle: float = quantity(unit="rad", meaning="crank angle theta of this "
                                   "cylinder's firing top dead centre", ge=0.0, le=4 * PI)
    crank_radius: float | None = quantity(None, unit="m", meaning="override of "
                                          "geometry.crank_radius", gt=0, le=0.5)
    conrod_length: float | None = quantity(None, unit="m", meaning="override of "
                                           "geometry.conrod_length", gt=0, le=2.0)
    bore: float | None = quantity(None, unit="m", meaning="override of geometry.bore",
                                  gt=0, le=1.0)
    reciprocating: float | None = quantity(None, unit="kg", meaning="override of "
                                           "masses.reciprocating", gt=0, le=50.0)
    conrod_inertia: float | None = quantity(None, unit="kg m^2", meaning="override of "
                                            "masses.conrod_inertia", ge=0, le=1.0)


class CounterweightEntry(_Entry):
    """A counterweight on one throw (point mass on the crankshaft)."""

    name: str | None = quantity(None, unit="-", meaning="used in engine keys (default: "
                                "its position 1, 2, ...)")
    cylinder: str = quantity(unit="-", meaning="name of the cylinder whose throw carries "
                             "it")
    mass: float = quantity(unit="kg", meaning="counterweight mass", ge=0, le=50.0)
    radius: float = quantity(unit="m", meaning="distance of its mass centre from the crank "
                             "axis", ge=0, le=0.5)
    angle: float = quantity(PI, unit="rad", meaning="from the throw's crank pin in the "
                            "direction of rotation (pi: opposite the pin)",
                            ge=-4 * PI, le=4 * PI)
    x: float | None = quantity(None, unit="m", meaning="axial position (default: the "
                               "throw's cylinder x)", ge=-5.0, le=5.0)


class BalanceShaftEntry(_Entry):
    """A rotating unbalance on a shaft parallel to the crank axis, geared to the crank."""

    name: str | None = quantity(None, unit="-", meaning="used in engine keys (default: "
                                "its position 1, 2, ...)")
    ratio: Literal[-2, -1, 1, 2] = quantity(unit="-", meaning="shaft speed / crank speed: "
                                            "1 or 2 with the crank, -1 or -2 against it")
    x: float = quantity(unit="m", meaning="axial position of the unbalance", ge=-5, le=5)
    y: float = quantity(unit="m", meaning="shaft axis position", ge=-5, le=5)
    z: float = quantity(unit="m", meaning="shaft axis position", ge=-5, le=5)
    mass: float = quantity(unit="kg", meaning="unbalance mass", ge=0, le=50.0)
    radius: float = quantity(unit="m", meaning="unbalance radius", ge=0, le=0.5)
    phase: float = quantity(0.0, unit="rad", meaning="angle of the unbalance from +z about "
                            "+x at theta = 0", ge=-4 * PI, le=4 * PI)
    inertia: float = quantity(0.0, unit="kg m^2", meaning="shaft's inertia about its own "
                              "axis (spins with it)", ge=0, le=1.0)


class MountEntry(_Entry):
    """A mount: a linear spring-damper between a block point and the ground."""

    name: str = quantity(unit="-", meaning="mount name, used in engine keys and outputs")
    x: float = quantity(unit="m", meaning="mount point (elastic centre of the mount), "
                        "engine frame", ge=-5, le=5)
    y: float = quantity(unit="m", meaning="mount point, engine frame", ge=-5, le=5)
    z: float = quantity(unit="m", meaning="mount point, engine frame", ge=-5, le=5)
    k_u: float = quantity(unit="N/m", meaning="rate along the mount's local u axis",
                          ge=0, le=1e9)
    k_v: float = quantity(unit="N/m", meaning="rate along local v", ge=0, le=1e9)
    k_w: float = quantity(unit="N/m", meaning="rate along local w", ge=0, le=1e9)
    c_u: float = quantity(unit="N s/m", meaning="damping along local u", ge=0, le=1e7)
    c_v: float = quantity(unit="N s/m", meaning="damping along local v", ge=0, le=1e7)
    c_w: float = quantity(unit="N s/m", meaning="damping along local w", ge=0, le=1e7)
    rx: float = quantity(0.0, unit="rad", meaning="orientation: local axes = R global "
                         "axes, R = Rz(rz) Ry(ry) Rx(rx)", ge=-2 * PI, le=2 * PI)
    ry: float = quantity(0.0, unit="rad", meaning="orientation (see rx)", ge=-2 * PI,
                         le=2 * PI)
    rz: float = quantity(0.0, unit="rad", meaning="orientation (see rx)", ge=-2 * PI,
                         le=2 * PI)


# Mount models per local direction (issue 15): model_w, k1_w .. (mount_keys.py).
MountEntry = mount_keys.extend(MountEntry, ("_u", "_v", "_w"), spatial=True)

LIST_SECTIONS: dict[str, type[_Entry]] = {
    "cylinder": CylinderEntry, "counterweight": CounterweightEntry,
    "balance_shaft": BalanceShaftEntry, "mount": MountEntry,
}
SECTION_CLASSES: dict[str, type[BaseModel]] = {"powertrain": Powertrain, **LIST_SECTIONS}
SPATIAL_SECTIONS = tuple(SECTION_CLASSES)


# -- validation ---------------------------------------------------------------------
def _entry_error(section: str, name: str, err: ValidationError) -> str:
    e = err.errors()[0]
    msg = e["msg"].removeprefix("Value error, ")
    loc = ".".join(str(x) for x in e["loc"])
    if not loc and msg.startswith(f"{section}."):  # names its key already (mount models)
        return msg
    if not loc:  # an entry-level validator: the message starts with its field name
        if msg.split(" ", 1)[0] in LIST_SECTIONS[section].model_fields:
            return f"{section}.{name}.{msg}"
        return f"{section}.{name}: {msg}"
    value = e.get("input")
    key = f"{section}.{name}.{loc}"
    if e["type"] == "missing":
        return f"{key}: missing; a required key (docs/engine_format.md)"
    typed = type_error_text(e["type"], value)
    if typed is not None:
        return f"{key} = {value!r}: {typed}"
    field = LIST_SECTIONS[section].model_fields.get(str(e["loc"][0]))
    if e["type"] in ("greater_than", "greater_than_equal", "less_than", "less_than_equal") \
            and field is not None:
        unit = unit_of(field)
        unit = "" if unit in ("", "-") else f" {unit}"
        return (f"{key} = {value!r}: outside the plausible range {range_of(field)}{unit} "
                f"({meaning_of(field)})")
    return f"{key} = {value!r}: {msg[:1].lower() + msg[1:]}"


def prepare(data: Any) -> Any:
    """Engine-level ``before`` step: name unnamed list entries by position (1, 2, ...),
    check each entry on its own so that errors name it (``mount.A.k_u = -1: ...``)."""
    if not isinstance(data, dict):
        return data
    data = dict(data)
    for section, cls in LIST_SECTIONS.items():
        body = data.get(section)
        if body is None:
            continue
        if not isinstance(body, list) or not all(isinstance(e, dict) for e in body):
            raise ValueError(f"[[{section}]]: must be a list of tables ([[{section}]] in "
                             "TOML)")
        if not body:
            # An empty table is a slip, not "none": leave the section out for that.
            raise ValueError(f"{section} = []: an empty [[{section}]] table; give at least "
                             f"one [[{section}]] entry or leave the key out")
        entries, seen = [], set()
        for i, entry in enumerate(body):
            entry = dict(entry)
            if section != "mount":
                entry.setdefault("name", str(i + 1))
            name = entry.get("name")
            label = str(name) if name is not None else f"[{i}]"
            if not isinstance(name, str) or not name or "." in name:
                raise ValueError(f"{section}[{i}].name = {name!r}: must be a non-empty "
                                 "string without dots (it is part of engine keys)")
            if name in seen:
                raise ValueError(f"{section}.{name}: name given twice; each {section} "
                                 "needs its own name")
            seen.add(name)
            try:
                cls.model_validate(entry)
            except ValidationError as err:
                raise ValueError(_entry_error(section, label, err)) from None
            entries.append(entry)
        data[section] = entries
    model = data.get("model")
    if isinstance(model, dict) and model.get("dof") == "spatial":
        # The spatial model has one (energy-consistent) formulation: the default.
        model = dict(model)
        model.setdefault("formulation", "consistent")
        data["model"] = model
    return data


def check(engine: Engine) -> None:
    """Engine-level checks of the spatial description (or its absence for planar).

    Raises ``ValueError`` with the one-line message (pydantic turns it into the
    :class:`~mountopt.engine.EngineError` that :func:`~mountopt.engine.load_engine`
    raises).
    """
    spatial = engine.model.dof == "spatial"
    given = [s for s in SPATIAL_SECTIONS if getattr(engine, s) is not None]
    geo = engine.geometry
    if not spatial:
        if given:
            raise ValueError(f"[{given[0]}]: only with model.dof = \"spatial\" (the planar "
                             "model has no use for it)")
        for key in ("geometry.layout", "geometry.cylinder_spacing"):
            if _get_plain(engine, key) is not None:
                raise ValueError(f"{key}: only with model.dof = \"spatial\"")
        if engine.mounts is None:
            raise ValueError("[mounts]: missing; a required section with model.dof = "
                             "\"planar\" (docs/engine_format.md)")
        for key in PLANAR_ONLY:
            if _get_plain(engine, key) is None:
                raise ValueError(f"{key}: missing; a required key with model.dof = "
                                 "\"planar\" (docs/engine_format.md)")
        return
    if engine.model.formulation == "paper":
        raise ValueError("model.formulation = \"paper\": not with model.dof = \"spatial\" "
                         "(the paper's equations are planar); use \"consistent\"")
    if engine.model.lateral:
        raise ValueError("model.lateral = true: only with model.dof = \"planar\" (the "
                         "spatial model always has lateral motion)")
    if engine.mounts is not None:
        raise ValueError("[mounts]: the planar mounts section is not used with model.dof "
                         "= \"spatial\"; describe each mount as a [[mount]] table")
    for key in PLANAR_ONLY:
        if _get_plain(engine, key) is not None:
            raise ValueError(f"{key}: not used with model.dof = \"spatial\" (the "
                             "powertrain section and the cylinder table replace it)")
    if engine.powertrain is None:
        raise ValueError("[powertrain]: missing; a required section with model.dof = "
                         "\"spatial\" (mass, centre_of_mass, inertia; docs/engine_format.md)")
    if not engine.mount:
        raise ValueError("[[mount]]: missing; a required table with model.dof = \"spatial\" "
                         "(docs/engine_format.md)")
    if geo.layout is not None and geo.layout not in LAYOUTS:
        raise ValueError(f"geometry.layout = {geo.layout!r}: unknown layout; allowed: "
                         + ", ".join(LAYOUTS))
    if engine.cylinder is None:
        if geo.layout is None:
            raise ValueError("[[cylinder]]: missing; give a cylinder table or "
                             "geometry.layout with geometry.cylinder_spacing")
        if geo.cylinder_spacing is None:
            raise ValueError(f"geometry.cylinder_spacing: required with geometry.layout = "
                             f"{geo.layout!r}")
    cyls = cylinder_table(engine)
    _check_cylinders(engine, cyls)
    names = [c["name"] for c in cyls]
    for cw in engine.counterweight or []:
        if cw.cylinder not in names:
            raise ValueError(f"counterweight.{cw.name}.cylinder = {cw.cylinder!r}: no such "
                             "cylinder; cylinders: " + ", ".join(names))
    _check_mount_set(engine)
    _check_mass_split(engine, cyls)


def counterweight_table(engine: Engine, cyls: list[dict] | None = None) -> list[tuple]:
    """``(mass, radius, x)`` of every counterweight: a throw's ``[[counterweight]]``
    entries, or the ``[counterweights]`` one at the cylinder's x."""
    cyls = cylinder_table(engine) if cyls is None else cyls
    out, covered = [], set()
    x_of = {c["name"]: c["x"] for c in cyls}
    for cw in engine.counterweight or []:
        covered.add(cw.cylinder)
        out.append((cw.mass, cw.radius, x_of[cw.cylinder] if cw.x is None else cw.x))
    cw0 = engine.counterweights
    out += [(cw0.mass, cw0.radius, c["x"]) for c in cyls if c["name"] not in covered]
    return out


def _check_mass_split(engine: Engine, cyls: list[dict]) -> None:
    """The powertrain and I_CR include the counterweights (Table 2's reading,
    docs/model.md section 13.3): what is left of them must be a physical body."""
    cws = counterweight_table(engine, cyls)
    m_u = sum(m for m, _, _ in cws)
    pt = engine.powertrain
    if pt.mass <= m_u:
        raise ValueError(f"powertrain.mass = {pt.mass:g}: must exceed the counterweights' "
                         f"mass {m_u:g} kg, which it includes (Table 2's reading)")
    J = sum(m * r**2 for m, r, _ in cws)
    I_cr = engine.masses.crank_flywheel_inertia
    if I_cr <= J:
        raise ValueError(f"masses.crank_flywheel_inertia = {I_cr:g}: must exceed the "
                         f"counterweights' inertia about the crank axis {J:.6g} kg m^2, "
                         "which it includes (Table 2's reading)")
    c = np.array(pt.centre_of_mass, float)
    rest = pt.mass - m_u
    c_b = (pt.mass * c - sum(m * np.array([x, 0, 0]) for m, _, x in cws)) / rest
    I = np.array(pt.inertia, float)
    for m, _, x in cws:
        d = np.array([x, 0, 0]) - c
        I = I - m * (d @ d * np.eye(3) - np.outer(d, d))
    d = c_b - c
    I = I - rest * (d @ d * np.eye(3) - np.outer(d, d))
    if np.linalg.eigvalsh(I)[0] <= 0:
        raise ValueError("powertrain.inertia: not positive definite once the "
                         "counterweights it includes (on the crank axis) are taken out; "
                         "the tensor is too small for the counterweights' mass and spread")


def _check_cylinders(engine: Engine, cyls: list[dict]) -> None:
    g = engine.geometry
    for c in cyls:
        # Name the keys the two values come from: the cylinder's own or geometry's.
        own_r, own_l = c.get("crank_radius") is not None, c.get("conrod_length") is not None
        R = c["crank_radius"] if own_r else g.crank_radius
        l = c["conrod_length"] if own_l else g.conrod_length
        if l <= R:
            r_key = f"cylinder.{c['name']}.crank_radius" if own_r else "geometry.crank_radius"
            l_key = (f"cylinder.{c['name']}.conrod_length" if own_l
                     else "geometry.conrod_length")
            raise ValueError(f"{r_key} = {R:g}: must be less than {l_key} = {l:g} m "
                             f"(cylinder {c['name']}'s crank radius and conrod length)")
        # A cylinder fires at its own top dead centre: where its pin points along its
        # axis, theta = pin_angle + bank_angle (mod 2 pi).
        d = (c["firing_angle"] - c["pin_angle"] - c["bank_angle"]) / (2 * PI)
        if abs(d - round(d)) > 1e-9:
            raise ValueError(
                f"cylinder.{c['name']}.firing_angle = {c['firing_angle']:.6g}: must equal "
                f"pin_angle + bank_angle = {c['pin_angle'] + c['bank_angle']:.6g} modulo "
                "2 pi (a cylinder fires at its own top dead centre)")
    for i, a in enumerate(cyls):
        for b in cyls[:i]:
            if abs(math.remainder(a["firing_angle"] - b["firing_angle"], 4 * PI)) < 1e-9:
                raise ValueError(
                    f"cylinder.{a['name']}.firing_angle = {a['firing_angle']:.6g}: collides "
                    f"with cylinder.{b['name']}.firing_angle = {b['firing_angle']:.6g} "
                    "(modulo 4 pi); each cylinder fires at its own crank angle")


def _check_mount_set(engine: Engine) -> None:
    """The mounts must hold every rigid-body motion: K (6 x 6) positive definite, and
    not ill-conditioned beyond what a physical mount set gives.

    With the rotations scaled by the mounts' spread L, the softest direction of the
    scaled K must have at least ``1e-7`` of the stiffest one's eigenvalue
    (docs/engine_format.md, "Mounts"): per-direction rates of real mounts span about
    1e3 N/m (a torque rod's soft directions) to 1e7 N/m, every block direction is held
    by rubber mounts of at least ~1e4 N/m, and a layout whose mounts lie at least a
    tenth of L off any line keeps its rotational stiffness within 1e-2 of k L^2: a
    physical set of up to four mounts is above ~1e4 / (4 * 1e7) * 1e-2 = 2.5e-6,
    25 times the bound. Below it the
    mounts in effect leave a motion free (e.g. two of three mounts at 1e-3 N/m: 2.6e-9,
    and a static deflection of hundreds of km).
    """
    K = mount_stiffness_matrix(engine)
    # Rotations scaled by the mounts' spread, so translations and rotations compare.
    pos = np.array([[m.x, m.y, m.z] for m in engine.mount])
    L = max(float(np.max(np.linalg.norm(pos - pos.mean(0), axis=1))), 1e-3)
    S = np.diag([1, 1, 1, 1 / L, 1 / L, 1 / L])
    Ks = S @ K @ S
    lam, vec = np.linalg.eigh(Ks)
    v = vec[:, 0]
    names = ("x", "y", "z", "rx", "ry", "rz")
    dominant = names[int(np.argmax(np.abs(v)))]
    if lam[-1] <= 0 or lam[0] < 1e-9 * lam[-1]:
        raise ValueError(
            f"[[mount]]: the {len(engine.mount)} mount(s) leave a rigid-body motion without "
            f"stiffness (mostly {dominant}); need at least three mounts not on one line, "
            "with nonzero rates holding every direction")
    if lam[0] < 1e-7 * lam[-1]:
        rates = [(float(getattr(m, f"k_{a}")), f"mount.{m.name}.k_{a}")
                 for m in engine.mount for a in "uvw"]
        rates = [(k, key) for k, key in rates if k > 0]
        (k_lo, key_lo), (k_hi, key_hi) = min(rates), max(rates)
        raise ValueError(
            f"[[mount]]: the mount set's stiffness is ill-conditioned: its softest "
            f"rigid-body motion (mostly {dominant}) has {lam[0] / lam[-1]:.2g} of the "
            f"stiffest one's stiffness (rotations scaled by the mounts' spread "
            f"{L:.3g} m); must be at least 1e-7 (physical mount sets: above ~2.5e-6); "
            f"softest rate {key_lo} = {k_lo:g} N/m, stiffest {key_hi} = {k_hi:g} N/m")


def mount_axes(rx: float, ry: float, rz: float) -> np.ndarray:
    """R = Rz(rz) Ry(ry) Rx(rx): its columns are the mount's local axes u, v, w."""
    cx, sx, cy, sy, cz, sz = (math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry),
                              math.cos(rz), math.sin(rz))
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def mount_stiffness_matrix(engine: Engine) -> np.ndarray:
    """6 x 6 stiffness (N/m, N, N m/rad) of the mounts in (t, rotation) about the origin.

    Numeric twin of the model's mount potential (:mod:`mountopt.model.spatial.mounts`),
    used only to validate the input; the model builds its own from the same formula.
    """
    K = np.zeros((6, 6))
    for m in engine.mount:
        R = mount_axes(m.rx, m.ry, m.rz)
        Kg = R @ np.diag([m.k_u, m.k_v, m.k_w]) @ R.T
        r = np.array([m.x, m.y, m.z])
        A = np.hstack([np.eye(3), -_skew(r)])  # d = t + rho x r = t - [r]x rho
        K += A.T @ Kg @ A
    return K


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


# -- cylinders -----------------------------------------------------------------------
def cylinder_table(engine: Engine) -> list[dict]:
    """The cylinders as dicts (name, x, bank_angle, pin_angle, firing_angle, overrides;
    ``spacings``: x in cylinder spacings for a layout, else None): the explicit table,
    or the one ``geometry.layout`` generates."""
    if engine.cylinder is not None:
        return [{**c.model_dump(), "spacings": None} for c in engine.cylinder]
    lay = LAYOUTS[engine.geometry.layout]
    s = engine.geometry.cylinder_spacing
    return [{"name": str(i + 1), "x": lay.positions[i] * s, "bank_angle": lay.banks[i],
             "pin_angle": lay.pins[i], "firing_angle": lay.firings[i],
             "spacings": lay.positions[i]} for i in range(lay.n)]


# -- engine keys ----------------------------------------------------------------------
def _float_fields(cls: type[BaseModel]) -> list[str]:
    return [n for n, f in cls.model_fields.items() if f.annotation in (float, float | None)]


def numeric_keys(engine: Engine) -> list[str]:
    """Engine keys of every numeric value of the spatial sections, in a fixed order."""
    keys: list[str] = []
    if engine.powertrain is not None:
        keys.append("powertrain.mass")
        keys += [f"powertrain.centre_of_mass.{a}" for a in _AXES]
        keys += [f"powertrain.inertia.{e}" for e in INERTIA_ENTRIES]
    for section, cls in LIST_SECTIONS.items():
        for entry in getattr(engine, section) or []:
            for name in _float_fields(cls):
                if getattr(entry, name) is not None:
                    keys.append(f"{section}.{entry.name}.{name}")
    return keys


def _error(msg: str) -> Exception:
    from .engine import EngineError  # engine.py imports this module

    return EngineError(msg)


def check_key(section: str, rest: str) -> None:
    """Raise EngineError unless ``section.rest`` can name a spatial engine value."""
    parts = rest.split(".")
    if section == "powertrain":
        fields = Powertrain.model_fields
        if parts[0] not in fields:
            raise _error(f"powertrain.{rest}: unknown key; keys of [powertrain]: "
                         + ", ".join(fields))
        if len(parts) == 1:
            return
        allowed = _AXES if parts[0] == "centre_of_mass" else tuple(INERTIA_ENTRIES)
        if parts[0] == "mass" or len(parts) != 2 or parts[1] not in allowed:
            raise _error(f"powertrain.{rest}: unknown key; "
                         + ("powertrain.mass has no entries" if parts[0] == "mass" else
                            f"entries of powertrain.{parts[0]}: " + ", ".join(allowed)))
        return
    cls = LIST_SECTIONS[section]
    if len(parts) == 1:  # a whole entry's field in a [[section]] table read from a file
        if parts[0] not in cls.model_fields:
            raise _error(f"{section}.{rest}: unknown key; keys of [[{section}]]: "
                         + ", ".join(cls.model_fields))
        return
    if len(parts) != 2 or not all(parts):
        raise _error(f"engine key {section}.{rest!r}: must be '{section}.<name>.<key>', "
                     f"e.g. '{section}.1.{_float_fields(cls)[0]}'")
    if parts[1] not in _float_fields(cls) and not (
            section == "mount" and parts[1] in mount_keys.SPATIAL_STRING_KEYS):
        raise _error(f"{section}.{rest}: unknown key; numeric keys of a {section}: "
                     + ", ".join(_float_fields(cls)))


def field_of(section: str, rest: str):
    """The schema field behind a spatial key (``rest`` after the section: ``A.k_u``,
    ``k_u`` for a table entry's own key, ``inertia.xy``)."""
    check_key(section, rest)
    parts = rest.split(".")
    cls = SECTION_CLASSES[section]
    name = parts[0] if section == "powertrain" or len(parts) == 1 else parts[1]
    return cls.model_fields[name]


def get_value(engine: Engine, section: str, rest: str) -> Any:
    """The value behind a spatial engine key (``rest``: the key after the section)."""
    check_key(section, rest)
    parts = rest.split(".")
    if section == "powertrain":
        pt = engine.powertrain
        if pt is None:
            raise _error(f"powertrain.{rest}: this engine has no [powertrain]")
        value = getattr(pt, parts[0])
        if len(parts) == 1:
            return value
        if parts[0] == "centre_of_mass":
            return value[_AXES.index(parts[1])]
        i, j = INERTIA_ENTRIES[parts[1]]
        return value[i][j]
    entry = _find(getattr(engine, section), section, parts[0], engine)
    return getattr(entry, parts[1])


def _find(entries: list | None, section: str, name: str, engine: Engine | None = None):
    for e in entries or []:
        if (e.name if not isinstance(e, dict) else e.get("name")) == name:
            return e
    names = [e.name if not isinstance(e, dict) else e.get("name") for e in entries or []]
    if not names and section == "cylinder" and engine is not None and (
            engine.geometry.layout is not None):
        raise _error(f"cylinder.{name}: the cylinders come from geometry.layout = "
                     f"{engine.geometry.layout!r}; give an explicit [[cylinder]] table to set "
                     "one of them")
    raise _error(f"{section}.{name}: no {section} named {name!r}; "
                 + (f"{section}s: " + ", ".join(names) if names else
                    f"this engine has no [[{section}]] table"))


def set_value(data: dict, section: str, rest: str, value: Any) -> None:
    """Apply one override ``section.rest = value`` to the raw engine data (in place)."""
    check_key(section, rest)
    parts = rest.split(".")
    if section == "powertrain":
        body = data.get("powertrain")
        if not isinstance(body, dict):
            raise _error(f"powertrain.{rest}: this engine has no [powertrain]")
        if len(parts) == 1:
            body[parts[0]] = value
            return
        target = body.get(parts[0])
        if parts[0] == "centre_of_mass":
            if not (isinstance(target, list) and len(target) == 3):
                raise _error("powertrain.centre_of_mass: must be [x, y, z] to set one entry")
            target = list(target)
            target[_AXES.index(parts[1])] = value
        else:
            if not (isinstance(target, list) and len(target) == 3):
                raise _error("powertrain.inertia: must be a 3 x 3 table to set one entry")
            target = [list(row) for row in target]
            i, j = INERTIA_ENTRIES[parts[1]]
            target[i][j] = value
            target[j][i] = value  # the tensor is symmetric: one key sets both
        body[parts[0]] = target
        return
    if len(parts) == 1:
        raise _error(f"{section}.{rest}: give the entry, '{section}.<name>.{rest}'")
    entries = data.get(section)
    if not entries and section == "cylinder" and isinstance(data.get("geometry"), dict) \
            and data["geometry"].get("layout") is not None:
        raise _error(f"cylinder.{parts[0]}: the cylinders come from geometry.layout = "
                     f"{data['geometry']['layout']!r}; give an explicit [[cylinder]] table "
                     "to set one of them")
    named = [dict(e) for e in entries or []]
    if section != "mount":
        for i, e in enumerate(named):
            e.setdefault("name", str(i + 1))
    entry = _find(named, section, parts[0])
    entry[parts[1]] = value
    data[section] = named


def strip_unset(data: dict) -> dict:
    """``data`` without unset (None) values, inside list sections too (for TOML)."""
    out = {}
    for section, body in data.items():
        if body is None:
            continue
        if isinstance(body, dict):
            out[section] = {k: v for k, v in body.items() if v is not None}
        elif isinstance(body, list):
            out[section] = [{k: v for k, v in e.items() if v is not None} for e in body]
        else:
            out[section] = body
    return out


def _get_plain(engine: Engine, key: str) -> Any:
    section, name = key.split(".")
    return getattr(getattr(engine, section), name)
