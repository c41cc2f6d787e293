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
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from . import engine_spatial
from .engine_spatial import (
    BalanceShaftEntry,
    CounterweightEntry,
    CylinderEntry,
    MountEntry,
    Powertrain,
)
from .errors import MountoptInputError

BUILTIN_ENGINES = ("karabulut2012", "karabulut2012-spatial", "inline4-transverse")
DEFAULT_ENGINE = "karabulut2012"


class EngineError(MountoptInputError):
    """A bad engine description or override; the message is one line for the user."""


_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False, validate_assignment=True)


class _Section(BaseModel):
    model_config = _STRICT


class EngineInfo(_Section):
    name: str = "unnamed"
    description: str = ""
    citation: str = ""


class ModelOptions(_Section):
    formulation: Literal["paper", "consistent"] = "paper"
    friction_smoothing: float = Field(1e-3, gt=0, le=1)
    side_force_iterations: int = Field(3, ge=0, le=20)
    lateral: bool = False
    # spatial model (issue 13, engine_spatial.py): "planar" is today's model
    dof: Literal["planar", "spatial"] = "planar"


class Mounts(_Section):
    k: float = Field(gt=0, description="N/m, stiffness of one mount (A; B too unless k_b)")
    c: float = Field(ge=0, description="N s/m, damping of one mount (A; B too unless c_b)")
    spacing: float = Field(gt=0, description="m, distance between mounts A and B (D)")
    k_b: float | None = Field(None, gt=0, description="N/m, mount B stiffness if not k")
    c_b: float | None = Field(None, ge=0, description="N s/m, mount B damping if not c")
    k_lateral: float = Field(250000.0, gt=0,
                             description="N/m, lateral stiffness of mount A (B too unless "
                                         "k_lateral_b); used when model.lateral")
    c_lateral: float = Field(2000.0, ge=0,
                             description="N s/m, lateral damping of mount A (B too unless "
                                         "c_lateral_b); used when model.lateral")
    k_lateral_b: float | None = Field(None, gt=0, description="N/m, mount B lateral stiffness")
    c_lateral_b: float | None = Field(None, ge=0, description="N s/m, mount B lateral damping")
    height: float = Field(0.0, ge=-2.0, le=2.0,
                          description="m, height of both mounts above the crank centre: the "
                                      "lateral forces' moment arm about it (0: the paper)")


class Geometry(_Section):
    crank_radius: float = Field(gt=0)
    conrod_length: float = Field(gt=0)
    bore: float = Field(gt=0)
    # crank_pin_angle, firing_interval: planar model only (required there, checked in
    # engine_spatial.check); the spatial model has its cylinder table instead.
    crank_pin_angle: float | None = Field(None, ge=0, le=4 * math.pi)
    firing_interval: float | None = Field(None, ge=0, le=4 * math.pi)
    cylinder_top_height: float = Field(0.30, gt=0)
    # spatial model only (engine_spatial.LAYOUTS): the cylinder table as a shorthand
    layout: str | None = Field(None, description="standard cylinder table, e.g. inline-4")
    cylinder_spacing: float | None = Field(None, gt=0, le=1.0,
                                           description="m, axial distance between "
                                                       "neighbouring cylinders (layout)")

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
    reciprocating: float = Field(gt=0)
    conrod_inertia: float = Field(ge=0)
    crank_flywheel_inertia: float = Field(gt=0)
    # planar model only (spatial: [powertrain]); required there (engine_spatial.check)
    block_roll_inertia: float | None = Field(None, gt=0)
    block_mass: float | None = Field(None, gt=0)


class Counterweights(_Section):
    mass: float = Field(ge=0)
    radius: float = Field(ge=0)
    angle: float = Field(math.pi, ge=-4 * math.pi, le=4 * math.pi)


class Friction(_Section):
    piston_hydrodynamic: float = Field(ge=0)
    piston_dry_coefficient: float = Field(ge=0)
    ring_dry_force: float = Field(ge=0)
    main_bearings: float = Field(ge=0)
    big_end_bearing: float = Field(ge=0)


_GAS_SCALE = {"Pa": 1.0, "kPa": 1e3, "bar": 1e5}


class GasTrace(_Section):
    """One cylinder-pressure series of a ``[[gas.traces]]`` table, measured at a crank
    speed and load: ``file`` (CSV ``k, A_k, B_k``) or inline ``a``/``b``, in ``gas.unit``."""

    speed_rpm: float = Field(gt=0, description="r/min, crank speed of the trace")
    load: float = Field(1.0, description="dimensionless load label (e.g. fraction of "
                                         "full load) of the trace")
    file: str | None = None
    a: list[float] | None = None
    b: list[float] | None = None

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

    file: str | None = None
    unit: Literal["Pa", "kPa", "bar"] = "kPa"
    a: list[float] | None = None
    b: list[float] | None = None
    load: float = Field(1.0, description="load condition the engine runs at (same "
                                         "label as the traces' load); used with traces")
    traces: list[GasTrace] | None = None

    @model_validator(mode="after")
    def _check(self) -> Gas:
        if self.traces is None:
            if (self.file is None) == (self.a is None):
                raise ValueError("gas: give either gas.file, the inline gas.a and gas.b, "
                                 "or a table of gas.traces")
            _check_series("gas", self.file, self.a, self.b)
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


class Operation(_Section):
    crankcase_pressure: float = Field(ge=0)
    startup_moment: float = Field(ge=0)
    startup_angle: float = Field(1.0, gt=0)
    paper_time_step: float = Field(2e-4, gt=0)
    paper_load_torque: float = Field(35.0, ge=0)
    speed_rpm: float = Field(3000.0, gt=0)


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
    # Directory that a relative gas.file is resolved against (not part of the file).
    source_dir: str | None = Field(None, exclude=True)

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

        With ``gas.traces``: the series interpolated at ``operation.speed_rpm`` and
        ``gas.load`` (the steady pressure at the default operating point; the model
        itself interpolates at the instantaneous crank speed, :meth:`gas_table`).
        """
        if self.gas.traces is None:
            scale = _GAS_SCALE[self.gas.unit]
            if self.gas.a is not None:
                a, b = np.asarray(self.gas.a, float), np.asarray(self.gas.b, float)
            else:
                a, b = _read_gas_csv(self.gas.file, self.source_dir)
            return a * scale, b * scale
        return self.gas_table().coefficients(self.operation.speed_rpm, self.gas.load)

    def gas_traces(self) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
        """``(speed_rpm, load, a, b)`` of each of ``gas.traces`` (Pa), in file order."""
        scale = _GAS_SCALE[self.gas.unit]
        out = []
        for i, tr in enumerate(self.gas.traces or []):
            if tr.a is not None:
                a, b = np.asarray(tr.a, float), np.asarray(tr.b, float)
            else:
                a, b = _read_gas_csv(tr.file, self.source_dir, f"gas.traces[{i}].file")
            out.append((tr.speed_rpm, tr.load, a * scale, b * scale))
        return out

    def gas_table(self):
        """The pressure series on its (speed, load) grid: a
        :class:`mountopt.model.gas.GasTable` (Pa), 1 x 1 for the single series.

        Traces with fewer harmonics than the longest one are padded with zeros.
        """
        from .model.gas import GasTable

        if self.gas.traces is None:
            a, b = self.gas_coefficients()
            return GasTable(np.array([self.operation.speed_rpm]), np.array([self.gas.load]),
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
        return GasTable(np.array(speeds), np.array(loads), a, b)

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


NUMERIC_SECTIONS = (
    "model", "mounts", "geometry", "masses", "counterweights", "friction", "gas",
    "operation",
)
_SECTION_CLASSES: dict[str, type[BaseModel]] = {
    name: (Mounts if name == "mounts" else field.annotation)
    for name, field in Engine.model_fields.items()
    if name != "source_dir" and name not in engine_spatial.SPATIAL_SECTIONS
} | engine_spatial.SECTION_CLASSES
#: The pydantic class of every section, by section name (spatial ones included).
SECTION_CLASSES = _SECTION_CLASSES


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
        raise EngineError(
            f"{section}.{name}: unknown key; keys of [{section}]: " + ", ".join(fields)
        )


def _format_error(err: ValidationError, data: dict) -> str:
    e = err.errors()[0]
    # List positions as indices: gas.traces[0].speed_rpm, as our own validators write.
    loc = "".join(f"[{x}]" if isinstance(x, int) else f".{x}" for x in e["loc"]).lstrip(".")
    msg = e["msg"].removeprefix("Value error, ")
    if msg.startswith(loc.split(".")[0]) or not loc:
        return msg  # our own validators already name the field
    value = e.get("input")
    if isinstance(value, dict):
        return f"[{loc}]: {msg}"
    return f"{loc} = {value!r}: {msg[:1].lower() + msg[1:]}"


def _validate(data: dict, source_dir: str | None) -> Engine:
    for section, body in data.items():
        if section in _SECTION_CLASSES and isinstance(body, dict):
            for name in body:
                _check_known(section, name)
        elif section not in _SECTION_CLASSES:
            raise EngineError(f"[{section}]: unknown section; allowed: "
                              + ", ".join(_SECTION_CLASSES))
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
    engine.gas_coefficients()  # fail now, not inside a solve, on a bad pressure file
    return engine


def _read_gas_csv(name: str, source_dir: str | None, key: str = "gas.file"
                  ) -> tuple[np.ndarray, np.ndarray]:
    path = Path(name)
    if not path.is_absolute() and source_dir is not None:
        path = Path(source_dir) / path
    if not path.exists():
        builtin = resources.files("mountopt.data") / Path(name).name
        if not builtin.is_file():
            raise EngineError(f"{key} = {name!r}: file not found")
        text = builtin.read_text()
    else:
        text = path.read_text()
    rows = list(csv.DictReader(text.splitlines()))
    need = {"k", "A_k", "B_k"}
    if not rows or not need <= set(rows[0]):
        have = sorted(rows[0]) if rows else []
        raise EngineError(
            f"{key} = {name!r}: columns {have}: must have columns k, A_k, B_k"
        )
    try:
        k = [int(r["k"]) for r in rows]
        a = [float(r["A_k"]) for r in rows]
        b = [float(r["B_k"]) if r["B_k"].strip() else 0.0 for r in rows]
    except ValueError as err:
        raise EngineError(f"{key} = {name!r}: non-numeric entry ({err})") from None
    if k != list(range(len(k))):
        raise EngineError(f"{key} = {name!r}: column k must run 0, 1, 2, ... in order")
    if not all(math.isfinite(v) for v in a + b):
        raise EngineError(f"{key} = {name!r}: coefficients must be finite numbers")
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
        if not path.is_file():
            raise EngineError(
                f"engine = {str(source)!r}: no such file; built-in engines: "
                + ", ".join(BUILTIN_ENGINES)
            )
        text, source_dir, label = path.read_text(), str(path.parent.resolve()), str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise EngineError(f"engine file {label}: not valid TOML ({err})") from None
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


def engine_to_toml(engine: Engine) -> str:
    """The resolved engine as an editable, self-contained TOML text."""
    import tomli_w

    data = engine.to_dict()
    scale = _GAS_SCALE[engine.gas.unit]
    if engine.gas.traces is None:
        a, b = engine.gas_coefficients()
        data["gas"] = {"unit": engine.gas.unit, "a": list(a / scale), "b": list(b / scale)}
        if engine.gas.load != Gas.model_fields["load"].default:
            data["gas"]["load"] = engine.gas.load  # unused by one series, kept anyway
    else:
        data["gas"] = {"unit": engine.gas.unit, "load": engine.gas.load, "traces": [
            {"speed_rpm": s, "load": v, "a": list(a / scale), "b": list(b / scale)}
            for s, v, a, b in engine.gas_traces()]}
    data = engine_spatial.strip_unset(data)
    header = (
        f"# mountopt engine description, exported from {engine.engine.name!r}.\n"
        "# SI units; every key is documented in docs/engine_format.md.\n"
    )
    return header + tomli_w.dumps(data)
