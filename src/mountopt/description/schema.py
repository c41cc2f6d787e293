"""How an engine field is declared: its unit, its meaning and its plausible range.

Every physical value of the engine description is a pydantic field made by
:func:`quantity`; the unit and meaning travel with the schema, so ``mountopt engine
keys`` / ``engine export`` print them and error messages quote the allowed range.
The ranges are *plausible* ranges for a road-vehicle powertrain (wide, but finite:
a stiffness of 1e300 N/m is a typing error, not an engine), documented in
docs/engine_format.md.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator
from pydantic.fields import FieldInfo

#: Shapes of array-valued fields that have one engine key per entry
#: (:mod:`mountopt.description.sections`): a 3-vector ``[x, y, z]`` and a symmetric
#: 3 x 3 tensor.
SHAPES = ("vector", "tensor")


def quantity(default: Any = ..., *, unit: str, meaning: str, gt: float | None = None,
             ge: float | None = None, lt: float | None = None, le: float | None = None,
             shape: str | None = None, **kw: Any) -> Any:
    """A pydantic ``Field`` carrying ``unit`` (SI symbol, ``"-"`` if dimensionless),
    ``meaning`` (one line) and its plausible range (``gt``/``ge``/``lt``/``le``);
    ``shape`` (one of :data:`SHAPES`) for a vector or tensor of numbers."""
    extra: dict[str, Any] = {"unit": unit}
    if shape is not None:
        if shape not in SHAPES:
            raise ValueError(f"shape {shape!r}: one of {SHAPES}")
        extra["shape"] = shape
    return Field(default, gt=gt, ge=ge, lt=lt, le=le, description=meaning,
                 json_schema_extra=extra, **kw)


def shape_of(field: FieldInfo) -> str | None:
    """``"vector"``, ``"tensor"`` or None (a scalar or a plain list)."""
    extra = field.json_schema_extra
    return extra.get("shape") if isinstance(extra, dict) else None


def unit_of(field: FieldInfo) -> str:
    """The unit a field was declared with (``""`` if none)."""
    extra = field.json_schema_extra
    return str(extra.get("unit", "")) if isinstance(extra, dict) else ""


def meaning_of(field: FieldInfo) -> str:
    """The one-line meaning a field was declared with (``""`` if none)."""
    return field.description or ""


def range_of(field: FieldInfo) -> str:
    """The allowed range as text, e.g. ``"> 0 and <= 1e+09"`` (``""`` if unbounded)."""
    parts = []
    for meta in field.metadata:
        for attr, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
            v = getattr(meta, attr, None)
            if v is not None:
                parts.append(f"{sym} {v:g}")
    return " and ".join(parts)


def _kind(value: Any) -> str:
    """What a TOML value is, in the words of an error message."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an empty array" if not value else "an array"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, int | float):
        return "a number"
    return f"a {type(value).__name__}"


#: What a value of each strict pydantic type error must be.
_EXPECTED = {"float_type": "a number", "int_type": "a whole number",
             "int_from_float": "a whole number", "bool_type": "true or false",
             "string_type": "a string", "list_type": "an array",
             "literal_error": None, "model_type": "a table", "dict_type": "a table",
             "model_attributes_type": "a table"}


def type_error_text(error_type: str, value: Any) -> str | None:
    """``"must be a number, not a string ..."`` for a pydantic type error (strict mode:
    a TOML string is never read as a number), or None for other errors."""
    expected = _EXPECTED.get(error_type)
    if expected is None:
        return None
    hint = ""
    if expected == "a number" and isinstance(value, str):
        hint = " (write the number without quotes)"
    if error_type in ("int_from_float", "int_type") and isinstance(value, float):
        return f"must be a whole number, not {value!r}"
    return f"must be {expected}, not {_kind(value)}{hint}"


class SectionModel(BaseModel):
    """Base of every engine-file section (and of one entry of a ``[[section]]`` list):
    unknown keys refused, no NaN or inf, strict types (a TOML string, boolean or array
    is never read as a number), and a boolean refused for any field that is not one
    (pydantic reads ``true`` as 1 for a ``Literal[1, 2]``)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, validate_assignment=True,
                              strict=True)

    @model_validator(mode="before")
    @classmethod
    def _no_bool(cls, data: Any) -> Any:
        if isinstance(data, dict):
            for name, value in data.items():
                field = cls.model_fields.get(name)
                if field is not None and isinstance(value, bool) and field.annotation not in (
                        bool, bool | None):
                    raise ValueError(f"{name} = {str(value).lower()}: must be a number, "
                                     "not a boolean")
        return data
