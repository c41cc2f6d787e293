"""The crank train, the source of the paper's engine and of every spatial engine.

Its sections (docs/engine_format.md): ``[geometry]``, ``[masses]``,
``[counterweights]``, ``[friction]``, ``[gas]`` (the cylinder pressure), and with the
spatial body the cylinder table ``[[cylinder]]`` (or the shorthand ``geometry.layout``
with ``geometry.cylinder_spacing``: :data:`LAYOUTS`), per-throw ``[[counterweight]]``
entries and ``[[balance_shaft]]`` unbalances. The planar body builds the paper's
two-cylinder crank train from the same sections (it is the one source it takes).

The equations are in :mod:`mountopt.model.cylinders`, :mod:`~mountopt.model.gas`,
:mod:`~mountopt.model.friction` (planar building blocks) and
:mod:`mountopt.model.spatial.crank_train` (the spatial crank train); this module holds
what the description says of the crank train and its checks.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from pydantic import field_validator, model_validator

from mountopt.description.kinds import Parts, Source, register_kind
from mountopt.description.schema import SectionModel as _Section
from mountopt.description.schema import quantity
from mountopt.description.sections import Section
from mountopt.model.cylinder_table import LAYOUTS, counterweight_table, cylinder_table
from mountopt.model.pressure import (
    GAS_SCALE,
    check_magnitude,
    check_series,
    gas_coefficients,
    gas_grid,
    gas_traces,
    trace_range_warning,
)

if TYPE_CHECKING:
    from mountopt.description.engine import Engine

PI = math.pi
_Entry = _Section
_HEAVY = {"gt": 0, "le": 1e10}  # kg, kg m^2
#: Planar-only keys: not used (and refused) with ``model.dof = "spatial"``.
PLANAR_ONLY = ("masses.block_mass", "masses.block_roll_inertia",
               "geometry.crank_pin_angle", "geometry.firing_interval")


# -- layouts -----------------------------------------------------------------------
# -- sections ------------------------------------------------------------------------
class Geometry(_Section):
    crank_radius: float = quantity(unit="m", gt=0, le=0.5, meaning="crank radius (R)")
    conrod_length: float = quantity(unit="m", gt=0, le=2.0, meaning="connecting-rod "
                                    "length, big end to gudgeon pin (l)")
    bore: float = quantity(unit="m", gt=0, le=1.0, meaning="piston diameter")
    # crank_pin_angle, firing_interval: planar model only (required there, checked in
    # the crank-train kind's check); the spatial model has its cylinder table instead.
    crank_pin_angle: float | None = quantity(None, unit="rad", ge=0, le=4 * math.pi,
                                             meaning="angle by which crank pin 2 lags pin 1 "
                                                     "(eta); planar model")
    firing_interval: float | None = quantity(None, unit="rad", ge=0, le=4 * math.pi,
                                             meaning="crank angle by which cylinder 2 fires "
                                                     "after cylinder 1; planar model")
    cylinder_top_height: float = quantity(0.30, unit="m", gt=0, le=5.0,
                                          meaning="crank centre to cylinder top (top-of-"
                                                  "block displacement outputs)")
    # spatial model only (LAYOUTS): the cylinder table as a shorthand
    layout: str | None = quantity(None, unit="-", meaning="standard cylinder table, e.g. "
                                  "inline-4 (spatial model)")
    cylinder_spacing: float | None = quantity(None, unit="m", gt=0, le=1.0,
                                              meaning="axial distance between neighbouring "
                                                      "cylinders of geometry.layout")

    @model_validator(mode="after")
    def _check(self) -> Geometry:
        if self.conrod_length <= self.crank_radius:
            raise ValueError(
                f"geometry.conrod_length = {self.conrod_length}: must be greater than "
                f"geometry.crank_radius = {self.crank_radius}"
            )
        if self.crank_pin_angle is None or self.firing_interval is None:
            return self  # spatial engine (or missing: the kind's check says so)
        # Cylinder 2 must be at top dead centre when it fires: its pin lags pin 1 by
        # crank_pin_angle, so firing_interval = crank_pin_angle (mod 2 pi).
        d = (self.firing_interval - self.crank_pin_angle) / (2 * math.pi)
        if abs(d - round(d)) > 1e-9:
            raise ValueError(
                f"geometry.firing_interval = {self.firing_interval}: must equal "
                f"geometry.crank_pin_angle = {self.crank_pin_angle} modulo 2 pi "
                "(cylinder 2 fires at its own top dead centre)"
            )
        return self


class Masses(_Section):
    reciprocating: float = quantity(unit="kg", gt=0, le=100.0, meaning="piston plus one "
                                    "third of the conrod, per cylinder (m_p)")
    conrod_inertia: float = quantity(unit="kg m^2", ge=0, le=10.0, meaning="conrod about "
                                     "the gudgeon pin (I_B)")
    crank_flywheel_inertia: float = quantity(unit="kg m^2", **_HEAVY,
                                             meaning="crankshaft plus flywheel (I_CR)")
    # planar model only (spatial: [powertrain]); required there (the kind's check)
    block_roll_inertia: float | None = quantity(None, unit="kg m^2", **_HEAVY,
                                                meaning="engine body about the crankshaft "
                                                        "centre (I_C); planar model")
    block_mass: float | None = quantity(None, unit="kg", **_HEAVY, meaning="total mass of "
                                        "the engine body (m_e); planar model")


class Counterweights(_Section):
    mass: float = quantity(unit="kg", ge=0, le=100.0, meaning="counterweight mass per "
                           "cylinder (m_u; 0: none)")
    radius: float = quantity(unit="m", ge=0, le=1.0, meaning="counterweight mass centre "
                             "to crankshaft centre (R_u)")
    angle: float = quantity(math.pi, unit="rad", ge=-4 * math.pi, le=4 * math.pi,
                            meaning="position from its crank pin in the direction of "
                                    "rotation (pi: opposite)")


class Friction(_Section):
    piston_hydrodynamic: float = quantity(unit="N s/m", ge=0, le=1e5,
                                          meaning="hydrodynamic friction constant of one "
                                                  "piston (C_P)")
    piston_dry_coefficient: float = quantity(unit="-", ge=0, le=1.0,
                                             meaning="dry friction coefficient of the "
                                                     "piston skirt (C_o)")
    ring_dry_force: float = quantity(unit="N", ge=0, le=1e5, meaning="dry friction force "
                                     "of the piston rings, per piston (F)")
    main_bearings: float = quantity(unit="N m s/rad", ge=0, le=100.0,
                                    meaning="hydrodynamic friction constant of all main "
                                            "journals and seals (C_m)")
    big_end_bearing: float = quantity(unit="N m s/rad", ge=0, le=100.0,
                                      meaning="hydrodynamic friction constant of one "
                                              "big-end bearing (C_km)")


_SPEED_RPM = {"gt": 0, "le": 30000.0}   # r/min
_LOAD = {"ge": -1e6, "le": 1e6}         # a label: any sensible scale, but finite


class GasTrace(_Section):
    """One cylinder-pressure series of a ``[[gas.traces]]`` table, measured at a crank
    speed and load: ``file`` (CSV ``k, A_k, B_k``) or inline ``a``/``b``, in ``gas.unit``."""

    speed_rpm: float = quantity(unit="r/min", meaning="crank speed of the trace",
                                **_SPEED_RPM)
    load: float = quantity(1.0, unit="-", meaning="load label of the trace (e.g. fraction "
                           "of full load)", **_LOAD)
    file: str | None = quantity(None, unit="-", meaning="CSV with columns k, A_k, B_k")
    a: list[float] | None = quantity(None, unit="gas.unit", meaning="inline A_0..A_n")
    b: list[float] | None = quantity(None, unit="gas.unit", meaning="inline B_1..B_n")

    @field_validator("speed_rpm", "load", mode="before")
    @classmethod
    def _no_bool(cls, value: Any) -> Any:
        if isinstance(value, bool):
            raise ValueError("must be a number, not a boolean")
        return value


class Gas(_Section):
    """Cylinder pressure as a Fourier series over one cycle (4 pi of crank angle).

    Either one series, ``file`` (CSV with columns ``k, A_k, B_k``) or inline ``a``
    (A_0..A_n) and ``b`` (B_1..B_n), used at every speed; or ``traces``, series
    measured at several crank speeds and loads forming a full (speed x load) grid,
    interpolated by the model at the instantaneous crank speed and at ``load``.
    ``p = A_0/2 + sum A_k cos(k theta/2) + B_k sin(k theta/2)``.
    """

    file: str | None = quantity(None, unit="-", meaning="CSV with columns k, A_k, B_k "
                                "(Table 1's layout)")
    unit: Literal["Pa", "kPa", "bar"] = quantity("kPa", unit="-", meaning="unit of the "
                                                 "coefficients (absolute pressure)")
    a: list[float] | None = quantity(None, unit="gas.unit", meaning="inline A_0..A_n")
    b: list[float] | None = quantity(None, unit="gas.unit", meaning="inline B_1..B_n")
    load: float = quantity(1.0, unit="-", meaning="load condition the engine runs at "
                           "(same scale as the traces' load)", **_LOAD)
    traces: list[GasTrace] | None = quantity(None, unit="-", meaning="series measured at "
                                             "several speeds and loads (a full grid)")

    @model_validator(mode="after")
    def _check(self) -> Gas:
        if self.traces is None:
            if (self.file is None) == (self.a is None):
                raise ValueError("gas: give either gas.file, the inline gas.a and gas.b, "
                                 "or a table of gas.traces")
            check_series("gas", self.file, self.a, self.b)
            check_magnitude("gas", self.a, self.b, self.unit)
            return self
        if self.file is not None or self.a is not None or self.b is not None:
            given = [f"gas.{n}" for n in ("file", "a", "b") if getattr(self, n) is not None]
            raise ValueError(f"gas.traces: given together with {', '.join(given)}: give "
                             "either one series (gas.file or gas.a/gas.b) or gas.traces")
        if not self.traces:
            raise ValueError("gas.traces = []: must list at least one trace")
        seen: dict[tuple[float, float], int] = {}
        for i, tr in enumerate(self.traces):
            check_series(f"gas.traces[{i}]", tr.file, tr.a, tr.b)
            check_magnitude(f"gas.traces[{i}]", tr.a, tr.b, self.unit)
            point = (tr.speed_rpm, tr.load)
            if point in seen:
                raise ValueError(
                    f"gas.traces[{i}]: speed_rpm = {tr.speed_rpm:g}, load = {tr.load:g} "
                    f"repeats gas.traces[{seen[point]}]: each (speed_rpm, load) at most once")
            seen[point] = i
        speeds = sorted({s for s, _ in seen})
        loads = sorted({v for _, v in seen})
        for s in speeds:
            for v in loads:
                if (s, v) not in seen:
                    raise ValueError(
                        f"gas.traces: no trace at speed_rpm = {s:g}, load = {v:g}: the "
                        "traces must form a full grid, every speed ("
                        + ", ".join(f"{x:g}" for x in speeds) + ") at every load ("
                        + ", ".join(f"{x:g}" for x in loads) + ")")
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




def _export_gas(engine: Engine) -> tuple[dict, list[tuple[str, dict]]]:
    """``[gas]`` as ``engine export`` writes it: the series inline in ``gas.unit``
    (whatever file it was read from), traces as ``[[gas.traces]]`` tables."""
    gas = engine.gas
    scale = GAS_SCALE[gas.unit]
    if gas.traces is None:
        a, b = gas_coefficients(engine)
        out = {"unit": gas.unit, "a": list(a / scale), "b": list(b / scale)}
        if gas.load != Gas.model_fields["load"].default:
            out["load"] = gas.load  # unused by one series, kept anyway
        return out, []
    traces = [("gas.traces", {"speed_rpm": s, "load": v, "a": list(a / scale),
                              "b": list(b / scale)})
              for s, v, a, b in gas_traces(engine)]
    return {"unit": gas.unit, "load": gas.load}, traces


# -- the kind ---------------------------------------------------------------------------
def _layout_entry(data: dict, name: str) -> str | None:
    geo = data.get("geometry") if isinstance(data.get("geometry"), dict) else {}
    if not data.get("cylinder") and geo.get("layout") is not None:
        return (f"cylinder.{name}: the cylinders come from geometry.layout = "
                f"{geo['layout']!r}; give an explicit [[cylinder]] table to set one of them")
    return None


def _plain(engine: Engine, key: str) -> Any:
    section, name = key.split(".")
    return getattr(getattr(engine, section), name)


#: Sections the crank train needs whatever the body.
REQUIRED = ("geometry", "masses", "counterweights", "friction", "gas")


class CrankTrain(Source):
    """Pistons, conrods, crankshaft and flywheel, counterweights, balance shafts; the
    cylinder pressure and the friction (docs/model.md sections 2-5, 13)."""

    name = "crank-train"
    summary = ("the crank train: pistons, conrods, crankshaft, counterweights, balance "
               "shafts, gas pressure and friction")
    bodies = ("planar", "spatial")
    default_body = "planar"
    sections = (
        Section("geometry", Geometry, owner=name, order=3),
        Section("masses", Masses, owner=name, order=4),
        Section("counterweights", Counterweights, owner=name, order=5),
        Section("friction", Friction, owner=name, order=6),
        Section("gas", Gas, owner=name, order=7, export=_export_gas),
        Section("cylinder", CylinderEntry, table=True, owner=name, order=11,
                missing_entry=_layout_entry),
        Section("counterweight", CounterweightEntry, table=True, owner=name, order=12),
        Section("balance_shaft", BalanceShaftEntry, table=True, owner=name, order=13),
    )

    def check(self, engine: Engine, parts: Parts) -> None:
        for name in REQUIRED:
            if getattr(engine, name) is None:
                raise ValueError(f"[{name}]: missing; a required section "
                                 "(docs/engine_format.md)")
        for key in ("operation.crankcase_pressure", "operation.startup_moment"):
            if _plain(engine, key) is None:
                raise ValueError(f"{key}: missing; a required key (docs/engine_format.md)")
        gas_grid(engine)  # fail now, not inside a solve, on a bad pressure file
        if parts.body.name == "planar":
            self._check_planar(engine)
        else:
            self._check_spatial(engine)

    @staticmethod
    def _check_planar(engine: Engine) -> None:
        for name in ("cylinder", "counterweight", "balance_shaft"):
            if getattr(engine, name) is not None:
                raise ValueError(f"[{name}]: only with model.dof = \"spatial\" (the planar "
                                 "model has no use for it)")
        for key in ("geometry.layout", "geometry.cylinder_spacing"):
            if _plain(engine, key) is not None:
                raise ValueError(f"{key}: only with model.dof = \"spatial\"")
        for key in PLANAR_ONLY:
            if _plain(engine, key) is None:
                raise ValueError(f"{key}: missing; a required key with model.dof = "
                                 "\"planar\" (docs/engine_format.md)")

    @staticmethod
    def _check_spatial(engine: Engine) -> None:
        geo = engine.geometry
        for key in PLANAR_ONLY:
            if _plain(engine, key) is not None:
                raise ValueError(f"{key}: not used with model.dof = \"spatial\" (the "
                                 "powertrain section and the cylinder table replace it)")
        if geo.layout is not None and geo.layout not in LAYOUTS:
            raise ValueError(f"geometry.layout = {geo.layout!r}: unknown layout; allowed: "
                             + ", ".join(LAYOUTS))
        if engine.cylinder is None:
            if geo.layout is None:
                raise ValueError("[[cylinder]]: missing; give a cylinder table or "
                                 "geometry.layout with geometry.cylinder_spacing")
            if geo.cylinder_spacing is None:
                raise ValueError(f"geometry.cylinder_spacing: required with "
                                 f"geometry.layout = {geo.layout!r}")
        cyls = cylinder_table(engine)
        _check_cylinders(engine, cyls)
        names = [c["name"] for c in cyls]
        for cw in engine.counterweight or []:
            if cw.cylinder not in names:
                raise ValueError(f"counterweight.{cw.name}.cylinder = {cw.cylinder!r}: no "
                                 "such cylinder; cylinders: " + ", ".join(names))
        if engine.powertrain is not None:
            _check_mass_split(engine, cyls)

    # -- what the rigid body asks of its source (model/spatial/parts.py) ----------------
    def spatial_terms(self, engine: Engine, P, q, qd, qdd, w_b, u):
        """The crank train's bodies, forces and outputs in the rigid-body model."""
        from mountopt.model.spatial.crank_train import source_terms

        return source_terms(engine, P, q, qd, qdd, w_b, u)

    def warnings(self, engine: Engine) -> list[str]:
        """The planar model's crank pins out of phase: a rocking couple it leaves out."""
        pin = engine.geometry.crank_pin_angle
        if engine.parts.body.six_dof or abs(math.remainder(pin, 2 * math.pi)) < 1e-9:
            return []
        return [f"geometry.crank_pin_angle = {pin:.6g} rad: the pins are not in phase, so "
                "the two cylinders' inertia forces form a rocking couple about the lateral "
                "axis (their axial offset); the planar model does not include it"]

    def speed_warnings(self, engine: Engine, speeds_rpm) -> list[str]:
        """Speeds (or ``gas.load``) outside the pressure traces: the pressure is held at
        the nearest trace (:func:`mountopt.model.pressure.trace_range_warning`)."""
        text = trace_range_warning(engine, speeds_rpm)
        return [text] if text else []

    def drawing(self, engine: Engine) -> list:
        """``[(name, base, top)]`` of each cylinder (the planar pair as one, ``1-2``)."""
        h = engine.geometry.cylinder_top_height
        if not engine.parts.body.six_dof:
            return [("1-2", np.zeros(3), np.array([0.0, 0.0, h]))]
        out = []
        for c in cylinder_table(engine):
            b = c["bank_angle"]
            axis = np.array([0.0, -math.sin(b), math.cos(b)])
            base = np.array([c["x"], 0.0, 0.0])
            out.append((c["name"], base, base + h * axis))
        return out

    def spatial_signals(self, engine: Engine) -> tuple[list, list]:
        """Its output signals and vectors, without building the model."""
        from mountopt.model.spatial.crank_train import crank_train_signals

        return crank_train_signals([c["name"] for c in cylinder_table(engine)])


CRANK_TRAIN = register_kind(CrankTrain())
