"""Options shared by the subcommands: engine selection and ``--set`` overrides."""

from __future__ import annotations

import json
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
    """The engine named on the command line with every ``--set`` applied."""
    overrides = dict(parse_assignment(a) for a in assignments)
    return load_engine(engine_source, overrides)


def echo_json(data: dict) -> None:
    click.echo(json.dumps(data, indent=2, allow_nan=False))
