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

from pydantic import Field
from pydantic.fields import FieldInfo


def quantity(default: Any = ..., *, unit: str, meaning: str, gt: float | None = None,
             ge: float | None = None, lt: float | None = None, le: float | None = None,
             **kw: Any) -> Any:
    """A pydantic ``Field`` carrying ``unit`` (SI symbol, ``"-"`` if dimensionless),
    ``meaning`` (one line) and its plausible range (``gt``/``ge``/``lt``/``le``)."""
    return Field(default, gt=gt, ge=ge, lt=lt, le=le, description=meaning,
                 json_schema_extra={"unit": unit}, **kw)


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
