"""``mountopt engine``: show, export and list the keys of an engine description.

``show`` prints the resolved engine (file or built-in, every ``--set`` applied) as
TOML, each key commented with its unit, plausible range and meaning; ``export``
writes that text to a file that :func:`mountopt.engine.load_engine` reads back to
identical values; ``keys`` lists every engine key with its current value, unit,
range and meaning, i.e. everything ``--set section.key=value`` accepts.
"""

from __future__ import annotations

from pathlib import Path

import click

from ..engine import Engine, engine_to_toml, field_info, toml_value
from ..errors import MountoptInputError
from ..schema import meaning_of, range_of, unit_of
from . import main
from .common import OutputFile, engine_options, resolve_engine

#: Column headers of ``mountopt engine keys``.
KEY_COLUMNS = ("key", "value", "unit", "allowed", "meaning")


@main.group()
def engine() -> None:
    """Show, export or list the keys of an engine description."""


@engine.command()
@engine_options
def show(engine_source: str | None, assignments: tuple[str, ...]) -> None:
    """Print the resolved engine description as commented TOML."""
    click.echo(engine_to_toml(resolve_engine(engine_source, assignments)), nl=False)


@engine.command()
@engine_options
@click.option("--out", "out", required=True, metavar="FILE", type=OutputFile(),
              help="TOML file to write (overwritten if it exists).")
def export(engine_source: str | None, assignments: tuple[str, ...], out: str) -> None:
    """Write the resolved engine description to a self-contained TOML file."""
    text = engine_to_toml(resolve_engine(engine_source, assignments))
    write_text(out, text, "--out")
    click.echo(f"wrote {out}")


@engine.command()
@engine_options
def keys(engine_source: str | None, assignments: tuple[str, ...]) -> None:
    """List every engine key: value, unit, plausible range and meaning, one per line."""
    click.echo(format_key_table(key_table(resolve_engine(engine_source, assignments))))


def key_table(eng: Engine) -> list[tuple[str, str, str, str, str]]:
    """``(key, value as TOML text, unit, allowed range, meaning)`` for every field of
    ``eng``, in file order (``-`` for no unit or no range).

    Unset optional values (``mounts.k_b`` when mount B follows mount A, the unused one
    of ``gas.file`` / ``gas.a``) are shown as ``(unset)``.
    """
    rows = []
    for section, body in eng.to_dict().items():
        for name, value in body.items():
            key = f"{section}.{name}"
            f = field_info(key)
            rows.append((key, toml_value(value), unit_of(f) or "-", range_of(f) or "-",
                         meaning_of(f)))
    return rows


def format_key_table(rows: list[tuple[str, ...]]) -> str:
    """Aligned columns; a value longer than 24 characters (a list) pushes the rest."""
    widths = [max(len(KEY_COLUMNS[i]), *(min(len(r[i]), 24) for r in rows))
              for i in range(4)]
    lines = []
    for row in [KEY_COLUMNS, *rows]:
        cells = []
        for i, cell in enumerate(row[:4]):
            cells.append(cell.ljust(widths[i]))
        lines.append("  ".join(cells) + "  " + row[4])
    return "\n".join(line.rstrip() for line in lines)


def engine_items(eng: Engine) -> list[tuple[str, str]]:
    """``(section.key, value as TOML text)`` for every field of ``eng``, in file order."""
    return [(r[0], r[1]) for r in key_table(eng)]


def write_text(path: str, text: str, option: str) -> None:
    """Write ``text`` to ``path`` (checked beforehand by :class:`OutputFile`); an OS
    error that still happens (disk full) is one line naming the option."""
    try:
        Path(path).write_text(text)
    except OSError as err:
        raise MountoptInputError(
            f"{option} = {path}: cannot write the file ({err.strerror or err})") from None
