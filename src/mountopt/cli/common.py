"""Options shared by the subcommands: engine selection and ``--set`` overrides."""

from __future__ import annotations

import json
import math
from collections.abc import Callable

import click

from ..engine import Engine, load_engine, parse_assignment


def engine_options(f: Callable) -> Callable:
    """Add ``--engine FILE|NAME`` and repeatable ``--set section.key=value``."""
    f = click.option("--set", "assignments", multiple=True, metavar="SECTION.KEY=VALUE",
                     help="Override one engine value (repeatable), e.g. mounts.k=5e5.")(f)
    f = click.option("--engine", "engine_source", default=None, metavar="FILE|NAME",
                     help="Engine TOML file or built-in name (default karabulut2012).")(f)
    return f


def resolve_engine(engine_source: str | None, assignments: tuple[str, ...]) -> Engine:
    """The engine named on the command line with every ``--set`` applied.

    Warnings about what the model cannot represent for this engine go to stderr.
    """
    overrides = dict(parse_assignment(a) for a in assignments)
    engine = load_engine(engine_source, overrides)
    for text in layout_warnings(engine):
        click.echo(f"mountopt: warning: {text}", err=True)
    return engine


def layout_warnings(engine: Engine) -> list[str]:
    """What the planar model leaves out for this crank layout (docs/model.md)."""
    pin = engine.geometry.crank_pin_angle
    if pin is None or abs(math.remainder(pin, 2 * math.pi)) < 1e-9:  # None: spatial
        return []
    return [f"geometry.crank_pin_angle = {pin:.6g} rad: the pins are not in phase, so "
            "the two cylinders' inertia forces form a rocking couple about the lateral "
            "axis (their axial offset); the planar model does not include it"]


def echo_json(data: dict) -> None:
    click.echo(json.dumps(data, indent=2, allow_nan=False))
