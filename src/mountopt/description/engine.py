"""Engine descriptions: load, validate, override and export.

An engine is a TOML file of sections, each declared by the kind of part that owns it
(:mod:`mountopt.description.kinds`; documented key by key in ``docs/engine_format.md``):
the description's own ``[engine] [model] [operation] [source]``, the crank train's
``[geometry] [masses] [counterweights] [friction] [gas]`` (and ``[[cylinder]]
[[counterweight]] [[balance_shaft]]``), the planar body's ``[mounts]``, the rigid
body's ``[powertrain] [[mount]]``, and those of any other registered kind. The paper's
engine ships as the built-in ``karabulut2012``.

Every value is addressed by its *engine key* (``mounts.k``, ``mount.engine.k_w``,
``powertrain.centre_of_mass.z``: one rule, :mod:`mountopt.description.sections`); the
CLI's ``--set``, sweeps, the optimiser and result tables all use these keys.
Validation rejects unknown keys, non-finite numbers, values outside their physical
range and inconsistent combinations, with a one-line :class:`EngineError` that names
the field, the value and what is allowed.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator
from pydantic.fields import FieldInfo

from mountopt.description.core import CORE, EngineInfo, ModelOptions, Operation, SourceChoice
from mountopt.description.files import read_text_file
from mountopt.description.kinds import Parts, owner_of, select
from mountopt.description.schema import meaning_of, range_of, type_error_text, unit_of
from mountopt.description.sections import (
    Section,
    entry_names,
    field_of,
    get_value,
    numeric_keys,
    parse_key,
    sections,
    set_value,
)
from mountopt.errors import EngineError

__all__ = ["BUILTIN_ENGINES", "DEFAULT_ENGINE", "Engine", "EngineError", "EngineInfo",
           "ModelOptions", "Operation", "SourceChoice", "describe", "engine_to_toml",
           "field_info", "load_engine", "parse_assignment", "toml_value"]

BUILTIN_ENGINES = ("karabulut2012", "karabulut2012-spatial", "inline4-transverse")
DEFAULT_ENGINE = "karabulut2012"

# -- the validated engine -------------------------------------------------------------
class Engine(BaseModel):
    """A validated engine description (all values SI unless the key says otherwise).

    Each section is an attribute (``engine.mounts.k``, ``engine.mount[0].k_w``); a
    declared section the engine does not have reads as None. ``parts`` are its kinds.
    """

    model_config = ConfigDict(extra="allow", strict=True)
    #: Production tolerances (docs/engine_format.md, "[tolerances]"): ``{engine key or
    #: wildcard: spec}`` (``"+-15%"``, ``"normal:5%"``, ...) and a ``groups`` table
    #: ``{name: pattern}``; read by ``mountopt robust`` and ``optimize --robust`` when
    #: no ``--tolerance`` is given.
    tolerances: dict[str, Any] | None = None
    # Directory that a relative gas.file is resolved against (not part of the file).
    source_dir: str | None = Field(None, exclude=True)
    _parts: Parts | None = PrivateAttr(None)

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

    def __getattr__(self, name: str) -> Any:
        try:
            return super().__getattr__(name)
        except AttributeError:
            if not name.startswith("_") and name in sections():
                return None  # a declared section this engine does not have
            raise

    @property
    def parts(self) -> Parts:
        """The kinds this engine is made of (body, source, receiver)."""
        if self._parts is None:
            self._parts = select(self.to_dict())
        return self._parts

    # -- access by engine key ------------------------------------------------------
    def get(self, key: str) -> Any:
        """The value of an engine key (None where unset)."""
        return get_value(self, key)

    def with_values(self, values: dict[str, Any]) -> Engine:
        """A copy with ``{"section.key": value}`` applied and the result re-validated."""
        data = self.to_dict()
        for key, value in values.items():
            _set_value(data, key, value)
        return _validate(data, self.source_dir)

    def to_dict(self) -> dict[str, Any]:
        """Every section given, in declaration order, as plain data (``tolerances``
        last)."""
        out = {}
        extra = self.__pydantic_extra__ or {}
        for name in sections():
            if name in extra and extra[name] is not None:
                body = extra[name]
                out[name] = ([e.model_dump() for e in body] if isinstance(body, list)
                             else body.model_dump())
        if self.tolerances is not None:
            out["tolerances"] = dict(self.tolerances)
        return out

    def numeric_keys(self) -> list[str]:
        """Engine keys of every numeric value, in a fixed order (the model's parameter
        vector): floats, vector components, tensor entries."""
        return numeric_keys(self)


def field_info(key: str) -> FieldInfo:
    """The schema field of an engine key (``"mounts.k"``; ``"gas.traces.speed_rpm"``
    for a field of a trace): unit, meaning and range via :mod:`mountopt.description.schema`."""
    parts = key.split(".")
    if parts[:2] == ["gas", "traces"] and len(parts) == 3:
        trace = sections()["gas"].schema.model_fields["traces"].annotation
        cls = next(a for a in trace.__args__ if a is not type(None)).__args__[0]
        if parts[2] not in cls.model_fields:
            raise EngineError(f"{key}: unknown key; keys of [[gas.traces]]: "
                              + ", ".join(cls.model_fields))
        return cls.model_fields[parts[2]]
    return field_of(key)


def describe(key: str) -> str:
    """``"unit; allowed range; meaning"`` of an engine key, for listings and comments."""
    f = field_info(key)
    parts = [unit_of(f) or "-"]
    if range_of(f):
        parts.append(range_of(f))
    parts.append(meaning_of(f))
    return "; ".join(parts)


def _set_value(data: dict, key: str, value: Any) -> None:
    """Apply ``key = value`` to raw engine data (in place), checking the key."""
    # numpy numbers (sweep plans, design vectors) as the plain values the strict schema
    # reads; a numpy integer is not a Python int.
    if isinstance(value, np.generic):
        value = value.item()
    elif isinstance(value, np.ndarray):
        value = value.tolist()
    set_value(data, key, value)


# -- validation -------------------------------------------------------------------------
_RANGE_ERRORS = {"greater_than", "greater_than_equal", "less_than", "less_than_equal"}


def _field_at(cls: Any, loc: tuple) -> FieldInfo | None:
    """The schema field at a pydantic error location inside a section, e.g.
    ('traces', 0, 'load') of ``[gas]``."""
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


def _shown(value: Any) -> str:
    """A value as an error message quotes it: TOML-like, cut at 60 characters."""
    text = toml_value(value) if isinstance(value, bool | str | list | dict) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _format_error(err: ValidationError, sec: Section, prefix: str) -> str:
    """One line for a section's (or an entry's) validation error; ``prefix`` is the key
    of the section or entry (``mounts``, ``mount.engine``)."""
    e = err.errors()[0]
    loc = "".join(f"[{x}]" if isinstance(x, int) else f".{x}" for x in e["loc"])
    key = prefix + loc
    msg = e["msg"].removeprefix("Value error, ")
    if not e["loc"]:  # a validator of the whole section or entry
        if msg.startswith(f"{sec.name}.") or msg.startswith(f"{sec.name}:") or msg.startswith(
                f"[{sec.name}]") or msg.startswith(f"{sec.name} "):
            return msg  # names its key already
        if msg.split(" ", 1)[0].split(".", 1)[0] in sec.schema.model_fields:
            return f"{prefix}.{msg}"  # names its field (or a component: force.z)
        return f"{prefix}: {msg}"
    value = e.get("input")
    if e["type"] == "missing":
        return f"{key}: missing; a required key (docs/engine_format.md)"
    typed = type_error_text(e["type"], value)
    if typed is not None:
        return f"{key} = {_shown(value)}: {typed}"
    if msg.startswith(sec.name):
        return msg
    field = _field_at(sec.schema, e["loc"])
    if e["type"] in _RANGE_ERRORS and field is not None:
        unit = unit_of(field)
        unit = "" if unit in ("", "-") else f" {unit}"
        return (f"{key} = {value!r}: outside the plausible range {range_of(field)}{unit} "
                f"({meaning_of(field)})")
    return f"{key} = {_shown(value)}: {msg[:1].lower() + msg[1:]}"


def _validate_body(sec: Section, body: Any) -> Any:
    """The validated section (one model, or a list of entries)."""
    name = sec.name
    if not sec.table:
        if not isinstance(body, dict):
            raise EngineError(f"[{name}]: must be a table of keys, not {_shown(body)}")
        fields = sec.schema.model_fields
        for key in body:
            if key not in fields:
                parse_key(f"{name}.{key}")  # the unknown-key message, with a hint
        try:
            return sec.schema.model_validate(body)
        except ValidationError as err:
            raise EngineError(_format_error(err, sec, name)) from None
    if not isinstance(body, list) or not all(isinstance(e, dict) for e in body):
        raise EngineError(f"[[{name}]]: must be a list of tables ([[{name}]] in TOML)")
    if not body:
        # An empty table is a slip, not "none": leave the section out for that.
        raise EngineError(f"{name} = []: an empty [[{name}]] table; give at least one "
                          f"[[{name}]] entry or leave the key out")
    out, seen = [], set()
    for i, (entry, label) in enumerate(zip(body, entry_names(sec, body), strict=True)):
        entry = dict(entry)
        if not sec.named:
            entry.setdefault("name", label)
        label = entry.get("name")
        if not isinstance(label, str) or not label or "." in label:
            raise EngineError(f"{name}[{i}].name = {label!r}: must be a non-empty string "
                              "without dots (it is part of engine keys)")
        if label in seen:
            raise EngineError(f"{name}.{label}: name given twice; each {name} needs its "
                              "own name")
        seen.add(label)
        try:
            out.append(sec.schema.model_validate(entry))
        except ValidationError as err:
            raise EngineError(_format_error(err, sec, f"{name}.{label}")) from None
    return out


def _validate(data: dict, source_dir: str | None) -> Engine:
    known = sections()
    for name in data:
        if name not in known and name != "tolerances":
            raise EngineError(f"[{name}]: unknown section; allowed: "
                              + ", ".join([*known, "tolerances"]))
    try:
        parts = select(data)
    except ValueError as err:
        raise EngineError(str(err)) from None
    model = data.get("model", {})
    if isinstance(model, dict):  # the body kind chosen, written down (exports, copies)
        data = {**data, "model": {**model, "dof": parts.body.name}}
    for kind in parts:
        data = kind.prepare(data)
    for name in data:
        owner = owner_of(name)
        if owner is not None and owner not in tuple(parts):
            where = (f"model.dof = \"{owner.name}\"" if owner.role == "body" else
                     f"[source] kind = \"{owner.name}\"" if owner.role == "source" else
                     f"the {owner.name} receiver")
            raise EngineError(f"[{name}]: only with {where} (this engine: "
                              f"{parts.words()})")
    values: dict[str, Any] = {}
    for name in known:
        if name in data:
            values[name] = _validate_body(known[name], data[name])
        elif name in CORE:
            values[name] = known[name].schema()
    try:
        engine = Engine.model_validate({**values, "tolerances": data.get("tolerances"),
                                        "source_dir": source_dir})
    except ValidationError as err:
        e = err.errors()[0]
        raise EngineError(e["msg"].removeprefix("Value error, ")) from None
    engine._parts = parts
    for kind in parts:
        try:
            kind.check(engine, parts)
        except EngineError:
            raise
        except ValueError as err:
            raise EngineError(str(err)) from None
    return engine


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
    parse_key(key)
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
    schema's); the text loads back (:func:`load_engine`) to identical values. A kind
    may export its section its own way (``Section.export``: the crank train writes the
    pressure series inline, whatever file it was read from).
    """
    data = engine.to_dict()
    subtables: list[tuple[str, dict]] = []
    for name, sec in sections().items():
        if name in data and sec.export is not None:
            data[name], more = sec.export(engine)
            subtables += more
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
        if isinstance(values, list):  # the [[mount]], [[cylinder]], ... tables
            for entry in values:
                lines += ["", f"[[{section}]]"]
                body(section, entry)
            continue
        lines += ["", f"[{section}]"]
        body(section, values)
    for header, values in subtables:
        lines += ["", f"[[{header}]]"]
        body(header, values)
    if tolerances:
        lines += ["", "[tolerances]                   # production tolerances "
                  "(docs/engine_format.md)"]
        lines += [f"{toml_value(k)} = {toml_value(v)}" for k, v in tolerances.items()
                  if k != "groups"]
        if tolerances.get("groups"):
            lines += ["", "[tolerances.groups]            # keys that vary together"]
            lines += [f"{k} = {toml_value(v)}" for k, v in tolerances["groups"].items()]
    return "\n".join(lines) + "\n"
