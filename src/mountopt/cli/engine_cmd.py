"""``mountopt engine``: show, export and list the keys of an engine description.

``show`` prints the resolved engine (file or built-in, every ``--set`` applied) as
TOML; ``export`` writes that text to a file that :func:`mountopt.engine.load_engine`
reads back to identical values; ``keys`` lists every engine key with its current
value, i.e. everything ``--set section.key=value`` accepts.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from ..engine import Engine, engine_to_toml
from . import main
from .common import engine_options, resolve_engine


@main.group()
def engine() -> None:
    """Show, export or list the keys of an engine description."""


@engine.command()
@engine_options
def show(engine_source: str | None, assignments: tuple[str, ...]) -> None:
    """Print the resolved engine description as TOML."""
    click.echo(engine_to_toml(resolve_engine(engine_source, assignments)), nl=False)


@engine.command()
@engine_options
@click.option("--out", "out", required=True, metavar="FILE",
              help="TOML file to write (overwritten if it exists).")
def export(engine_source: str | None, assignments: tuple[str, ...], out: str) -> None:
    """Write the resolved engine description to a self-contained TOML file."""
    text = engine_to_toml(resolve_engine(engine_source, assignments))
    write_text(out, text, "--out")
    click.echo(f"wrote {out}")


@engine.command()
@engine_options
def keys(engine_source: str | None, assignments: tuple[str, ...]) -> None:
    """List every engine key with its current value, one per line."""
    for key, value in engine_items(resolve_engine(engine_source, assignments)):
        click.echo(f"{key} = {value}")


def engine_items(eng: Engine) -> list[tuple[str, str]]:
    """``(section.key, value as TOML text)`` for every field of ``eng``, in file order.

    Unset optional values (``mounts.k_b`` when mount B follows mount A, the unused one
    of ``gas.file`` / ``gas.a``) are shown as ``(unset)``.
    """
    items = []
    for section, body in eng.to_dict().items():
        if isinstance(body, list):  # spatial [[mount]] etc.: section.<name>.key
            for entry in body:
                items += [(f"{section}.{entry['name']}.{name}", toml_value(value))
                          for name, value in entry.items() if name != "name"]
            continue
        for name, value in body.items():
            items.append((f"{section}.{name}", toml_value(value)))
    return items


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
    return repr(value)


def write_text(path: str, text: str, option: str) -> None:
    """Write ``text`` to ``path``; an OS error becomes a one-line ValueError."""
    try:
        Path(path).write_text(text)
    except OSError as err:
        raise ValueError(
            f"{option} {path!r}: cannot write the file ({err.strerror or err}); "
            "give a path in an existing, writable directory"
        ) from None
