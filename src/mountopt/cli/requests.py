"""What one request of a command reads, checked before any work: options given on the
command line that it does not read (refused, naming the option and what it needs),
each ``--speed-rpm`` value and each ``--bound`` key once."""

from __future__ import annotations

from collections.abc import Iterable

import click
from click.core import ParameterSource

from mountopt.cli.common import grid
from mountopt.errors import MountoptInputError


def option_text(param: click.Parameter) -> str:
    return max(param.opts, key=len)


def shown(param: click.Parameter, value) -> str:
    """An option as the command line gave it: ``--no-isolation``, ``--seed = 3``."""
    if isinstance(param, click.Option) and param.is_flag:
        if value is False and param.secondary_opts:
            return max(param.secondary_opts, key=len)
        return option_text(param)
    if isinstance(value, tuple):
        value = value[0] if len(value) == 1 else ", ".join(str(v) for v in value)
    if isinstance(value, float):
        value = f"{value:g}"
    return f"{option_text(param)} = {value}"


def refuse_unread(ctx: click.Context, reasons: dict[str, str]) -> None:
    """One-line :class:`MountoptInputError` for the first option given on the command
    line that the request does not read (``reasons``: :func:`unread_reasons`)."""
    for p in ctx.command.params:
        if p.name in reasons and ctx.get_parameter_source(p.name) == ParameterSource.COMMANDLINE:
            raise MountoptInputError(f"{shown(p, ctx.params.get(p.name))}: {reasons[p.name]}")


def speed_count(text: str | None) -> int:
    """How many ``--speed-rpm`` values (1: the engine's own speed); each once."""
    if text is None:
        return 1
    values = grid(text, "--speed-rpm", key="operation.speed_rpm", positive=True).tolist()
    twice = sorted({v for v in values if values.count(v) > 1})
    if twice:
        raise MountoptInputError(f"--speed-rpm = {text}: names {twice[0]:g} r/min twice; "
                                 "give each speed once")
    return len(values)


def check_bound_keys(texts: Iterable[str]) -> None:
    """One-line error if two ``--bound`` give the same key (an alias and its key
    count as one): the later one would silently win."""
    from mountopt.design import ALIASES

    seen: dict[str, str] = {}
    for text in texts:
        key = text.partition("=")[0].strip()
        key = ALIASES.get(key, key)
        if key in seen:
            raise MountoptInputError(f"--bound {text}: {key} has a bound already "
                                     f"(--bound {seen[key]}); give each key one bound")
        seen[key] = text
