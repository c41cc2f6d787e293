"""``mountopt engine``: show, export and list the keys of an engine description.

``show`` prints the resolved engine (file or built-in, every ``--set`` applied) as
TOML, each key commented with its unit, plausible range and meaning; ``export``
writes that text to a file that :func:`mountopt.description.engine.load_engine` reads back to
identical values; ``keys`` lists every engine key with its current value, unit,
range and meaning, i.e. everything ``--set section.key=value`` accepts.
"""

from __future__ import annotations

from pathlib import Path

import click

from mountopt.cli import main
from mountopt.cli.common import OutputFile, engine_options, resolve_engine
from mountopt.description.engine import Engine, engine_to_toml, field_info, toml_value
from mountopt.description.schema import meaning_of, range_of, unit_of
from mountopt.errors import MountoptInputError

#: Header of ``mountopt engine keys`` (a TOML comment, like the columns after ``#``).
KEY_HEADER = ("# key = value", "unit", "allowed", "meaning")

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
    """List every engine key = value, with its unit, plausible range and meaning."""
    click.echo(format_key_table(key_table(resolve_engine(engine_source, assignments))))


def key_table(eng: Engine) -> list[tuple[str, str, str, str, str]]:
    """``(key, value as TOML text, unit, allowed range, meaning)`` for every field of
    ``eng``, in file order (``-`` for no unit or no range).

    Unset optional values (``mounts.k_b`` when mount B follows mount A, the unused one
    of ``gas.file`` / ``gas.a``) are shown as ``(unset)``.
    """
    rows = []
    for section, body in eng.to_dict().items():
        # spatial [[mount]] etc.: one key per entry and field, section.<name>.key
        entries = [(f"{section}.{e['name']}.", e) for e in body] if isinstance(
            body, list) else [(f"{section}.", body)]
        for prefix, values in entries:
            for name, value in values.items():
                if isinstance(body, list) and name == "name":
                    continue
                key = prefix + name
                f = field_info(key)
                rows.append((key, toml_value(value), unit_of(f) or "-", range_of(f) or "-",
                             meaning_of(f)))
    return rows


def format_key_table(rows: list[tuple[str, ...]]) -> str:
    """One line per key, ``key = value`` (what ``--set`` accepts) and then, as an aligned
    TOML comment, the columns unit, allowed range and meaning (two spaces apart).
    A value longer than 48 characters (a list) pushes its comment to the right."""
    head = [f"{k} = {v}" for k, v, *_ in rows]
    w0 = max(len(KEY_HEADER[0]), *(len(h) for h in head if len(h) <= 48))
    w1 = max(len(KEY_HEADER[1]), *(len(r[2]) for r in rows))
    w2 = max(len(KEY_HEADER[2]), *(len(r[3]) for r in rows))
    lines = [f"{KEY_HEADER[0]:<{w0}}  # {KEY_HEADER[1]:<{w1}}  {KEY_HEADER[2]:<{w2}}  "
             f"{KEY_HEADER[3]}"]
    for h, (_, _, unit, allowed, meaning) in zip(head, rows, strict=True):
        lines.append(f"{h:<{w0}}  # {unit:<{w1}}  {allowed:<{w2}}  {meaning}")
    return "\n".join(lines)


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
