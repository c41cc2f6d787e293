"""Engine descriptions: load, validate, override and export.

An engine is a TOML file with the sections ``[engine] [model] [mounts] [geometry]
[masses] [counterweights] [friction] [gas] [operation]`` (documented key by key in
``docs/engine_format.md``). The paper's engine ships as the built-in ``karabulut2012``.

Every value is addressed by its *engine key* ``section.key`` (``mounts.k``,
``geometry.conrod_length``); the CLI's ``--set``, sweeps, the optimiser and result
tables all use these keys. Validation rejects unknown keys, non-finite numbers, values
outside their physical range and inconsistent combinations, with a one-line
:class:`EngineError` that names the field, the value and what is allowed.
"""

from __future__ import annotations

import csv
import difflib
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic.fields import FieldInfo

from . import engine_spatial, mount_keys
from .engine_spatial import (
    BalanceShaftEntry,
    CounterweightEntry,
    CylinderEntry,
    MountEntry,
    Powertrain,
)
from .errors import MountoptInputError
from .schema import meaning_of, quantity, range_of, type_error_text, unit_of

BUILTIN_ENGINES = ("karabulut2012", "karabulut2012-spatial", "inline4-transverse")
DEFAULT_ENGINE = "karabulut2012"


class EngineError(MountoptInputError):
    """A bad engine description or override; the message is one line for the user."""


_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, validate_assignment=True,
                     strict=True)


class _Section(BaseModel):
    model_config = _STRICT


class EngineInfo(_Section):
    name: str = quantity("unnamed", unit="-", meaning="name shown in reports and figure "
                         "titles")
    description: str = quantity("", unit="-", meaning="free text")
    citation: str = quantity("", unit="-", meaning="where the values come from")


class ModelOptions(_Section):
    formulation: Literal["paper", "consistent"] = quantity(
        "paper", unit="-", meaning="equations of motion: the paper's eqs (5)-(23) or the "
        "Lagrangian (energy-consistent) derivation")
    friction_smoothing: float = quantity(
        1e-3, unit="-", gt=0, le=1, meaning="regularisation eps of the dry-friction sgn() "
        "and |.| (exact as eps -> 0)")
    side_force_iterations: int = quantity(
        3, unit="-", ge=0, le=20, meaning="fixed-point sweeps of the skirt friction -> "
        "side force -> accelerations loop")
    lateral: bool = quantity(False, unit="-", meaning="lateral block translation as a "
                             "fourth degree of freedom (not in the paper)")
    # spatial model (issue 13, engine_spatial.py): "planar" is today's model
    dof: Literal["planar", "spatial"] = quantity(
        "planar", unit="-", meaning="planar: the paper's model (roll, bounce[, lateral]); "
        "spatial: six block degrees of freedom on [[mount]] tables")


# Plausible ranges (docs/engine_format.md): wide enough for any road-vehicle or small
# industrial engine and for the modelling devices the physics checks use (a block or
# crank of 1e9 kg / kg m^2 held still by its own inertia, lateral mounts of 1e10 N/m as
# a rigid limit), finite so that a typing error (1e300 N/m) is refused, not solved.
_K = {"gt": 0, "le": 1e12}      # N/m: a rubber mount is 1e4..1e7
_C = {"ge": 0, "le": 1e8}       # N s/m
_HEAVY = {"gt": 0, "le": 1e10}  # kg, kg m^2


class Mounts(_Section):
    k: float = quantity(unit="N/m", meaning="vertical stiffness of one mount (A; B too "
                        "unless k_b)", **_K)
    c: float = quantity(unit="N s/m", meaning="vertical damping of one mount (A; B too "
                        "unless c_b)", **_C)
    spacing: float = quantity(unit="m", gt=0, le=5, meaning="distance between mounts A "
                              "and B (D)")
    k_b: float | None = quantity(None, unit="N/m", meaning="mount B stiffness if not k",
                                 **_K)
    c_b: float | None = quantity(None, unit="N s/m", meaning="mount B damping if not c",
                                 **_C)
    k_lateral: float = quantity(250000.0, unit="N/m", meaning="lateral stiffness of mount "
                                "A (B too unless k_lateral_b); with model.lateral", **_K)
    c_lateral: float = quantity(2000.0, unit="N s/m", meaning="lateral damping of mount A "
                                "(B too unless c_lateral_b); with model.lateral", **_C)
    k_lateral_b: float | None = quantity(None, unit="N/m", meaning="mount B lateral "
                                         "stiffness if not k_lateral", **_K)
    c_lateral_b: float | None = quantity(None, unit="N s/m", meaning="mount B lateral "
                                         "damping if not c_lateral", **_C)
    height: float = quantity(0.0, unit="m", ge=-2.0, le=2.0,
                             meaning="height of both mounts above the crank centre: the "
                                     "lateral forces' moment arm (0: the paper)")


# Mount models (issue 15): mounts.model, mounts.k1 .. (mount_keys.py).
Mounts = mount_keys.extend(Mounts, ("",), spatial=False)


class Geometry(_Section):
    crank_radius: float = quantity(unit="m", gt=0, le=0.5, meaning="crank radius (R)")
    conrod_length: float = quantity(unit="m", gt=0, le=2.0, meaning="connecting-rod "
                                    "length, big end to gudgeon pin (l)")
    bore: float = quantity(unit="m", gt=0, le=1.0, meaning="piston diameter")
    # crank_pin_angle, firing_interval: planar model only (required there, checked in
    # engine_spatial.check); the spatial model has its cylinder table instead.
    crank_pin_angle: float | None = quantity(None, unit="rad", ge=0, le=4 * math.pi,
                                             meaning="angle by which crank pin 2 lags pin 1 "
                                                     "(eta); planar model")
    firing_interval: float | None = quantity(None, unit="rad", ge=0, le=4 * math.pi,
                                             meaning="crank angle by which cylinder 2 fires "
                                                     "after cylinder 1; planar model")
    cylinder_top_height: float = quantity(0.30, unit="m", gt=0, le=5.0,
                                          meaning="crank centre to cylinder top (top-of-"
                                                  "block displacement outputs)")
    # spatial model only (engine_spatial.LAYOUTS): the cylinder table as a shorthand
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
            return self  # spatial engine (or missing: engine_spatial.check says so)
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
    # planar model only (spatial: [powertrain]); required there (engine_spatial.check)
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


_GAS_SCALE = {"Pa": 1.0, "kPa": 1e3, "bar": 1e5}
#: Plausible largest absolute value of a pressure coefficient (Pa): 10 000 bar.
GAS_COEFFICIENT_MAX_PA = 1e9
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


def _check_series(where: str, file: str | None, a: list | None, b: list | None) -> None:
    """``file`` xor inline ``a``/``b``, with len(b) = len(a) - 1 (``where``: key prefix)."""
    if (file is None) == (a is None):
        raise ValueError(f"{where}: give either {where}.file or the inline {where}.a "
                         f"and {where}.b")
    if a is not None and (b is None or len(b) != len(a) - 1 or len(a) < 2):
        raise ValueError(
            f"{where}.b has {0 if b is None else len(b)} values: must have "
            f"len({where}.a) - 1 = {len(a) - 1} (A_0..A_n and B_1..B_n)"
        )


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
            _check_series("gas", self.file, self.a, self.b)
            _check_magnitude("gas", self.a, self.b, self.unit)
            return self
        if self.file is not None or self.a is not None or self.b is not None:
            given = [f"gas.{n}" for n in ("file", "a", "b") if getattr(self, n) is not None]
            raise ValueError(f"gas.traces: given together with {', '.join(given)}: give "
                             "either one series (gas.file or gas.a/gas.b) or gas.traces")
        if not self.traces:
            raise ValueError("gas.traces = []: must list at least one trace")
        seen: dict[tuple[float, float], int] = {}
        for i, tr in enumerate(self.traces):
            _check_series(f"gas.traces[{i}]", tr.file, tr.a, tr.b)
            _check_magnitude(f"gas.traces[{i}]", tr.a, tr.b, self.unit)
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


def _check_magnitude(where: str, a: list | None, b: list | None, unit: str) -> None:
    """Every coefficient within the plausible GAS_COEFFICIENT_MAX_PA (raises ValueError
    naming ``<where>.a[i]``)."""
    limit = GAS_COEFFICIENT_MAX_PA / _GAS_SCALE[unit]
    for part, values in (("a", a), ("b", b)):
        for i, v in enumerate(values or []):
            if abs(v) > limit:
                raise ValueError(
                    f"{where}.{part}[{i}] = {v!r}: must be within +/- {limit:g} {unit} "
                    f"(plausible pressure coefficients, {GAS_COEFFICIENT_MAX_PA:g} Pa)")


class Operation(_Section):
    crankcase_pressure: float = quantity(unit="Pa", ge=0, le=1e7, meaning="crankcase "
                                         "pressure under the pistons (p_CH)")
    startup_moment: float = quantity(unit="N m", ge=0, le=1e5, meaning="start-up moment, "
                                     "while the crank turns 0..startup_angle (M_S)")
    startup_angle: float = quantity(1.0, unit="rad", gt=0, le=100.0,
                                    meaning="crank rotation over which startup_moment acts")
    paper_time_step: float = quantity(2e-4, unit="s", gt=0, le=1.0,
                                      meaning="the paper's fixed step; mountopt simulate's "
                                              "default output interval")
    paper_load_torque: float = quantity(35.0, unit="N m", ge=0, le=1e5,
                                        meaning="load at steady running near 3000 r/min; "
                                                "mountopt simulate's default load")
    speed_rpm: float = quantity(3000.0, unit="r/min", meaning="default operating speed of "
                                "periodic, optimize, sweep", **_SPEED_RPM)


class GasGrid(NamedTuple):
    """Pressure series (Pa, absolute) on a full grid of crank speeds and loads: plain
    data, from which the model builds its :class:`mountopt.model.gas.GasTable`.

    ``speeds_rpm`` (m,) and ``loads`` (n,) strictly increasing; ``a`` (m, n, N+1) holds
    A_0..A_N and ``b`` (m, n, N) B_1..B_N of the trace at (speed i, load j), series
    with fewer harmonics padded with zeros. The single ``[gas]`` series is a 1 x 1
    grid at (``operation.speed_rpm``, ``gas.load``), used at every speed and load.
    """

    speeds_rpm: np.ndarray
    loads: np.ndarray
    a: np.ndarray
    b: np.ndarray


class Engine(BaseModel):
    """A validated engine description (all values SI unless the key says otherwise)."""

    model_config = _STRICT
    engine: EngineInfo = EngineInfo()
    model: ModelOptions = ModelOptions()
    mounts: Mounts | None = None  # planar model only (engine_spatial.check)
    geometry: Geometry
    masses: Masses
    counterweights: Counterweights
    friction: Friction
    gas: Gas
    operation: Operation
    # -- spatial model (issue 13): sections and checks in engine_spatial.py ---------
    powertrain: Powertrain | None = None
    cylinder: list[CylinderEntry] | None = None
    counterweight: list[CounterweightEntry] | None = None
    balance_shaft: list[BalanceShaftEntry] | None = None
    mount: list[MountEntry] | None = None
    #: Production tolerances (docs/engine_format.md, "[tolerances]"): ``{engine key or
    #: wildcard: spec}`` (``"+-15%"``, ``"normal:5%"``, ...) and a ``groups`` table
    #: ``{name: pattern}``; read by ``mountopt robust`` and ``optimize --robust`` when
    #: no ``--tolerance`` is given.
    tolerances: dict[str, Any] | None = None
    # Directory that a relative gas.file is resolved against (not part of the file).
    source_dir: str | None = Field(None, exclude=True)

    @field_validator("tolerances")
    @classmethod
    def _tolerance_table(cls, value: Any) -> Any:
        if value is None:
            return value
        for key, spec in value.items():
            if key == "groups":
                if not isinstance(spec, dict) or not all(
                        isinstance(k, str) and isinstance(v, str) for k, v in spec.items()):
                    raise ValueError("tolerances.groups: must be a table of NAME = "
                                     "\"PATTERN\" strings, e.g. rubber = \"mounts.k*\"")
            elif not isinstance(spec, str):
                raise ValueError(f"tolerances.{key} = {spec!r}: must be a string such as "
                                 "\"+-15%\", \"+-0.01\", \"normal:5%\" or \"uniform:LO:HI\"")
        return value

    @model_validator(mode="before")
    @classmethod
    def _spatial_entries(cls, data: Any) -> Any:
        return engine_spatial.prepare(data)

    @model_validator(mode="after")
    def _spatial_check(self) -> Engine:
        engine_spatial.check(self)
        return self

    # -- access by engine key ------------------------------------------------------
    def get(self, key: str) -> Any:
        section, name = _split_key(key)
        if section in engine_spatial.SPATIAL_SECTIONS:
            return engine_spatial.get_value(self, section, name)
        return getattr(getattr(self, section), name)

    def with_values(self, values: dict[str, Any]) -> Engine:
        """A copy with ``{"section.key": value}`` applied and the result re-validated."""
        data = self.to_dict()
        for key, value in values.items():
            _set_value(data, key, value)
        return _validate(data, self.source_dir)

    def to_dict(self) -> dict[str, Any]:
        """Every section given (absent optional sections, e.g. the spatial ones of a
        planar engine, left out), as plain data."""
        return {k: v for k, v in self.model_dump(exclude={"source_dir"}).items()
                if v is not None}

    # -- derived data --------------------------------------------------------------
    def gas_coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """(A_0..A_n, B_1..B_n) of the pressure series in **Pa** (absolute).

        With ``gas.traces``: the series interpolated (bilinearly, held at the nearest
        trace outside the grid, as the model does) at ``operation.speed_rpm`` and
        ``gas.load``: the steady pressure at the default operating point; the model
        itself interpolates at the instantaneous crank speed (:meth:`gas_grid`).
        """
        if self.gas.traces is None:
            scale = _GAS_SCALE[self.gas.unit]
            if self.gas.a is not None:
                a, b = np.asarray(self.gas.a, float), np.asarray(self.gas.b, float)
            else:
                a, b = _read_gas_csv(self.gas.file, self.source_dir, unit=self.gas.unit)
            return a * scale, b * scale
        grid = self.gas_grid()
        ws = _hat(self.operation.speed_rpm, grid.speeds_rpm)
        wl = _hat(self.gas.load, grid.loads)
        return (np.einsum("i,j,ijk->k", ws, wl, grid.a),
                np.einsum("i,j,ijk->k", ws, wl, grid.b))

    def gas_traces(self) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
        """``(speed_rpm, load, a, b)`` of each of ``gas.traces`` (Pa), in file order."""
        scale = _GAS_SCALE[self.gas.unit]
        out = []
        for i, tr in enumerate(self.gas.traces or []):
            if tr.a is not None:
                a, b = np.asarray(tr.a, float), np.asarray(tr.b, float)
            else:
                a, b = _read_gas_csv(tr.file, self.source_dir, f"gas.traces[{i}].file",
                                     self.gas.unit)
            out.append((tr.speed_rpm, tr.load, a * scale, b * scale))
        return out

    def gas_grid(self) -> GasGrid:
        """The pressure series on its (speed, load) grid (Pa), 1 x 1 for the single
        series; the model's ``GasTable.from_engine`` builds on it.

        Traces with fewer harmonics than the longest one are padded with zeros.
        """
        if self.gas.traces is None:
            a, b = self.gas_coefficients()
            return GasGrid(np.array([self.operation.speed_rpm]), np.array([self.gas.load]),
                           a[None, None, :], b[None, None, :])
        traces = self.gas_traces()
        speeds = sorted({t[0] for t in traces})
        loads = sorted({t[1] for t in traces})
        n = max(len(t[2]) for t in traces)
        a = np.zeros((len(speeds), len(loads), n))
        b = np.zeros((len(speeds), len(loads), n - 1))
        for s, v, ta, tb in traces:
            i, j = speeds.index(s), loads.index(v)
            a[i, j, :len(ta)] = ta
            b[i, j, :len(tb)] = tb
        return GasGrid(np.array(speeds), np.array(loads), a, b)

    def numeric_keys(self) -> list[str]:
        """Engine keys of every numeric (float) value, in a fixed order."""
        keys = []
        for section in NUMERIC_SECTIONS:
            if getattr(self, section) is None:  # [mounts] of a spatial engine
                continue
            for name, field in _SECTION_CLASSES[section].model_fields.items():
                if field.annotation in (float, float | None) and (
                    self.get(f"{section}.{name}") is not None
                ):
                    keys.append(f"{section}.{name}")
        return keys + engine_spatial.numeric_keys(self)


def _hat(x: float, nodes: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation weights of ``x`` on ``nodes``, clamped at the ends
    (the weights of each node's hat function; ``[1]`` for a single node)."""
    eye = np.eye(len(nodes))
    return np.array([np.interp(x, nodes, eye[i]) for i in range(len(nodes))])


NUMERIC_SECTIONS = (
    "model", "mounts", "geometry", "masses", "counterweights", "friction", "gas",
    "operation",
)
_SECTION_CLASSES: dict[str, type[BaseModel]] = {
    name: (Mounts if name == "mounts" else field.annotation)
    for name, field in Engine.model_fields.items()
    if name not in ("source_dir", "tolerances")
    and name not in engine_spatial.SPATIAL_SECTIONS
} | engine_spatial.SECTION_CLASSES
#: The pydantic class of every section, by section name (spatial ones included).
SECTION_CLASSES = _SECTION_CLASSES


def field_info(key: str) -> FieldInfo:
    """The schema field of an engine key (``"mounts.k"``; ``"gas.traces.speed_rpm"``
    for a field of a trace): unit, meaning and range via :mod:`mountopt.schema`."""
    parts = key.split(".")
    if parts[:2] == ["gas", "traces"] and len(parts) == 3:
        return GasTrace.model_fields[parts[2]]
    section, name = _split_key(key)
    _check_known(section, name)
    if section in engine_spatial.SPATIAL_SECTIONS:  # mount.<name>.k_u, powertrain.inertia.xy
        return engine_spatial.field_of(section, name)
    return _SECTION_CLASSES[section].model_fields[name]


def describe(key: str) -> str:
    """``"unit; allowed range; meaning"`` of an engine key, for listings and comments."""
    f = field_info(key)
    parts = [unit_of(f) or "-"]
    if range_of(f):
        parts.append(range_of(f))
    parts.append(meaning_of(f))
    return "; ".join(parts)


def _split_key(key: str) -> tuple[str, str]:
    """(section, rest): ``rest`` is ``key`` for two-part keys, ``name.key`` (or
    ``centre_of_mass.x``) for the spatial sections' three-part keys."""
    parts = key.split(".")
    if parts[0] in engine_spatial.SPATIAL_SECTIONS and len(parts) >= 2 and all(parts):
        return parts[0], ".".join(parts[1:])
    if len(parts) != 2 or not all(parts):
        raise EngineError(f"engine key {key!r}: must be 'section.key', e.g. 'mounts.k'")
    return parts[0], parts[1]


def _set_value(data: dict, key: str, value: Any) -> None:
    """Apply ``key = value`` to raw engine data (in place), checking the key."""
    section, name = _split_key(key)
    _check_known(section, name)
    # numpy numbers (sweep plans, design vectors) as the plain values the strict schema
    # reads; a numpy integer is not a Python int.
    if isinstance(value, np.generic):
        value = value.item()
    elif isinstance(value, np.ndarray):
        value = value.tolist()
    if section in engine_spatial.SPATIAL_SECTIONS:
        engine_spatial.set_value(data, section, name, value)
    else:
        data.setdefault(section, {})[name] = value


def _check_known(section: str, name: str) -> None:
    if section in engine_spatial.SPATIAL_SECTIONS:
        engine_spatial.check_key(section, name)
        return
    if section not in _SECTION_CLASSES:
        raise EngineError(
            f"{section}.{name}: unknown section {section!r}; allowed: "
            + ", ".join(_SECTION_CLASSES)
        )
    fields = _SECTION_CLASSES[section].model_fields
    if name not in fields:
        near = difflib.get_close_matches(name, list(fields), n=1)
        hint = f" (did you mean {section}.{near[0]}?)" if near else ""
        raise EngineError(
            f"{section}.{name}: unknown key{hint}; keys of [{section}]: " + ", ".join(fields)
        )


_RANGE_ERRORS = {"greater_than", "greater_than_equal", "less_than", "less_than_equal"}


def _field_at(loc: tuple) -> FieldInfo | None:
    """The schema field at a pydantic error location, e.g. ('gas', 'traces', 0, 'load')."""
    cls: Any = Engine
    field = None
    for part in loc:
        if isinstance(part, int):
            continue
        fields = getattr(cls, "model_fields", None)
        if not fields or part not in fields:
            return None
        field = fields[part]
        cls = field.annotation
        args = [a for a in getattr(cls, "__args__", ()) if a is not type(None)]
        while args and not hasattr(cls, "model_fields"):  # list[GasTrace] | None
            cls = args[0]
            args = [a for a in getattr(cls, "__args__", ()) if a is not type(None)]
    return field


def _format_error(err: ValidationError, data: dict) -> str:
    e = err.errors()[0]
    # List positions as indices: gas.traces[0].speed_rpm, as our own validators write.
    loc = "".join(f"[{x}]" if isinstance(x, int) else f".{x}" for x in e["loc"]).lstrip(".")
    msg = e["msg"].removeprefix("Value error, ")
    if msg.startswith(loc.split(".")[0]) or not loc:
        return msg  # our own validators already name the field
    value = e.get("input")
    if e["type"] == "missing":
        what = "section" if "." not in loc else "key"
        name = f"[{loc}]" if what == "section" else loc
        return f"{name}: missing; a required {what} (docs/engine_format.md)"
    if isinstance(value, dict):
        return f"[{loc}]: {msg}"
    typed = type_error_text(e["type"], value)
    if typed is not None:
        return f"{loc} = {_shown(value)}: {typed}"
    field = _field_at(e["loc"])
    if e["type"] in _RANGE_ERRORS and field is not None:
        unit = unit_of(field)
        unit = "" if unit in ("", "-") else f" {unit}"
        return (f"{loc} = {value!r}: outside the plausible range {range_of(field)}{unit} "
                f"({meaning_of(field)})")
    return f"{loc} = {value!r}: {msg[:1].lower() + msg[1:]}"


def _shown(value: Any) -> str:
    """A value as an error message quotes it: TOML-like, cut at 60 characters."""
    text = toml_value(value) if isinstance(value, bool | str | list | dict) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _validate(data: dict, source_dir: str | None) -> Engine:
    for section, body in data.items():
        if section in _SECTION_CLASSES and isinstance(body, dict):
            for name in body:
                _check_known(section, name)
        elif section not in _SECTION_CLASSES and section != "tolerances":
            raise EngineError(f"[{section}]: unknown section; allowed: "
                              + ", ".join([*_SECTION_CLASSES, "tolerances"]))
        if section in _SECTION_CLASSES and isinstance(body, dict):
            fields = _SECTION_CLASSES[section].model_fields
            for name, value in body.items():
                kind = fields[name].annotation
                if isinstance(value, bool) and kind is not bool:
                    raise EngineError(f"{section}.{name} = {str(value).lower()}: must be "
                                      "a number, not a boolean")
                if kind is bool and not isinstance(value, bool):
                    raise EngineError(f"{section}.{name} = {value!r}: must be true or false")
    try:
        engine = Engine.model_validate({**data, "source_dir": source_dir})
    except ValidationError as err:
        raise EngineError(_format_error(err, data)) from None
    engine.gas_grid()  # fail now, not inside a solve, on a bad pressure file
    return engine


def read_text_file(path: Path, what: str,
                   error: type[MountoptInputError] = EngineError) -> str:
    """The UTF-8 text of a regular file, without a leading byte-order mark (Excel's
    "CSV UTF-8" writes one); an ``error`` naming ``what`` (e.g. ``"engine = 'x.toml'"``)
    if it is missing, a directory, not a regular file, unreadable or not UTF-8 (with
    the byte offset of the first bad byte). Line ends are kept (CRLF too: the
    readers split with ``str.splitlines``, TOML allows both)."""
    if path.is_dir():
        raise error(f"{what}: is a directory, not a file")
    if not path.exists():
        raise error(f"{what}: no such file")
    if not path.is_file():
        raise error(f"{what}: not a regular file")
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise error(f"{what}: cannot be read ({err.strerror or err})") from None
    try:
        return raw.decode("utf-8-sig")  # a leading BOM (EF BB BF) is dropped
    except UnicodeDecodeError as err:
        raise error(f"{what}: not UTF-8 text (byte 0x{raw[err.start]:02x} at byte "
                    f"offset {err.start})") from None


def _read_gas_csv(name: str, source_dir: str | None, key: str = "gas.file",
                  unit: str = "kPa") -> tuple[np.ndarray, np.ndarray]:
    path = Path(name)
    if not path.is_absolute() and source_dir is not None:
        path = Path(source_dir) / path
    where = f"{key} = {name!r}"
    if not path.exists() and not path.is_symlink():
        builtin = resources.files("mountopt.data") / Path(name).name
        if not builtin.is_file():
            raise EngineError(f"{where}: file not found")
        text = builtin.read_text()
    else:
        text = read_text_file(path, where)
    rows = list(csv.DictReader(text.splitlines()))
    need = {"k", "A_k", "B_k"}
    if not rows or not need <= set(rows[0]):
        have = sorted(str(h) for h in rows[0]) if rows else []
        raise EngineError(f"{where}: columns {have}: must have columns k, A_k, B_k")
    try:
        k = [int(r["k"]) for r in rows]
        a = [float(r["A_k"]) for r in rows]
        b = [float(r["B_k"]) if (r["B_k"] or "").strip() else 0.0 for r in rows]
    except (ValueError, TypeError) as err:
        raise EngineError(f"{where}: non-numeric or missing entry ({err})") from None
    if k != list(range(len(k))):
        raise EngineError(f"{where}: column k must run 0, 1, 2, ... in order")
    if not all(math.isfinite(v) for v in a + b):
        raise EngineError(f"{where}: coefficients must be finite numbers")
    try:
        _check_magnitude(key, a, b[1:], unit)
    except ValueError as err:
        raise EngineError(f"{where}: {err}") from None
    return np.array(a), np.array(b[1:])


# -- public loaders ----------------------------------------------------------------
def load_engine(source: str | Path | None = None, overrides: dict[str, Any] | None = None
                ) -> Engine:
    """Load a built-in engine by name or a TOML file by path, then apply overrides.

    Parameters
    ----------
    source
        ``None`` or a built-in name (``"karabulut2012"``) or a path to a TOML file.
    overrides
        ``{"section.key": value}`` applied before validation.
    """
    if source is None or str(source) in BUILTIN_ENGINES:
        name = DEFAULT_ENGINE if source is None else str(source)
        text = (resources.files("mountopt.data") / f"{name}.toml").read_text()
        source_dir = None
        label = name
    else:
        path = Path(source)
        label = f"engine = {str(source)!r}"
        if not path.exists() and not path.is_symlink():
            raise EngineError(f"{label}: no such file; built-in engines: "
                              + ", ".join(BUILTIN_ENGINES))
        text = read_text_file(path, label)
        source_dir, label = str(path.parent.resolve()), f"engine file {path}"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise EngineError(f"{label}: not valid TOML ({err})") from None
    if not data:
        raise EngineError(f"{label}: empty (no sections); an engine file needs at least "
                          "[geometry], [masses], [counterweights], [friction], [gas] and "
                          "[operation] (docs/engine_format.md; `mountopt engine export` "
                          "writes a complete one to start from)")
    for key, value in (overrides or {}).items():
        _set_value(data, key, value)
    return _validate(data, source_dir)


def parse_assignment(text: str) -> tuple[str, Any]:
    """Parse a ``--set`` argument ``section.key=value`` (value read as a TOML value)."""
    if "=" not in text:
        raise EngineError(f"--set {text!r}: must be section.key=value, e.g. mounts.k=5e5")
    key, raw = (s.strip() for s in text.split("=", 1))
    section, name = _split_key(key)
    _check_known(section, name)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word: left as a string for the field's own validation
    if raw.lower() in ("nan", "+nan", "-nan", "inf", "+inf", "-inf"):
        raise EngineError(f"{key} = {raw}: must be a finite number")
    return key, value


def toml_value(value: Any) -> str:
    """One engine value written as a TOML value (``(unset)`` for ``None``)."""
    if value is None:
        return "(unset)"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        import tomli_w

        return tomli_w.dumps({"v": value}).strip().removeprefix("v = ")
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):  # an inline table, unset entries left out
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()
                               if v is not None) + "}"
    if isinstance(value, float | np.floating):
        return repr(float(value))
    return repr(value)


def engine_to_toml(engine: Engine) -> str:
    """The resolved engine as an editable, self-contained TOML text.

    Every key carries a comment with its unit, plausible range and meaning (the
    schema's); the text loads back (:func:`load_engine`) to identical values.
    """
    data = engine.to_dict()
    scale = _GAS_SCALE[engine.gas.unit]
    traces = None
    if engine.gas.traces is None:
        a, b = engine.gas_coefficients()
        data["gas"] = {"unit": engine.gas.unit, "a": list(a / scale), "b": list(b / scale)}
        if engine.gas.load != Gas.model_fields["load"].default:
            data["gas"]["load"] = engine.gas.load  # unused by one series, kept anyway
    else:
        data["gas"] = {"unit": engine.gas.unit, "load": engine.gas.load}
        traces = [{"speed_rpm": s, "load": v, "a": list(a / scale), "b": list(b / scale)}
                  for s, v, a, b in engine.gas_traces()]
    lines = [
        f"# mountopt engine description, exported from {engine.engine.name!r}.",
        "# SI units; every key is documented in docs/engine_format.md; each comment",
        "# gives the key's unit; plausible range; meaning.",
    ]

    def body(prefix: str, values: dict[str, Any]) -> None:
        items = [(k, toml_value(v)) for k, v in values.items() if v is not None]
        width = max((len(k) + len(t) for k, t in items if len(t) < 40), default=0) + 3
        for k, text in items:
            pad = " " * max(2, width - len(k) - len(text))
            lines.append(f"{k} = {text}{pad}# {describe(f'{prefix}.{k}')}")

    tolerances = data.pop("tolerances", None)
    for section, values in data.items():
        if values is None:
            continue
        if isinstance(values, list):  # the spatial [[mount]], [[cylinder]], ... tables
            for entry in values:
                lines += ["", f"[[{section}]]"]
                body(section, entry)
            continue
        lines += ["", f"[{section}]"]
        body(section, values)
    for trace in traces or []:
        lines += ["", "[[gas.traces]]"]
        body("gas.traces", trace)
    if tolerances:
        lines += ["", "[tolerances]                   # production tolerances "
                  "(docs/engine_format.md)"]
        lines += [f"{toml_value(k)} = {toml_value(v)}" for k, v in tolerances.items()
                  if k != "groups"]
        if tolerances.get("groups"):
            lines += ["", "[tolerances.groups]            # keys that vary together"]
            lines += [f"{k} = {toml_value(v)}" for k, v in tolerances["groups"].items()]
    return "\n".join(lines) + "\n"
