"""The ``mountopt`` command line: a thin layer, one library call per subcommand.

Each subcommand lives in its own module (``engine_cmd``, ``simulate_cmd``, ...) and
registers itself on :data:`main`. User errors (bad engine values, bad options,
unconverged solves) print one line ``mountopt: error: ...`` and exit with status 2
(bad input) or 1 (a solve that did not converge); never a traceback.
"""

from __future__ import annotations

import importlib
import sys

import click

from ..engine import EngineError

SUBCOMMAND_MODULES = (
    "engine_cmd", "simulate_cmd", "periodic_cmd", "optimize_cmd", "sweep_cmd",
    "pareto_cmd", "plot_cmd", "pressure_cmd", "orders_cmd", "modes_cmd", "static_cmd",
    "draw_cmd",
)


class NotConverged(click.ClickException):
    """A solve that did not converge: exit status 1, message on one line."""

    exit_code = 1

    def show(self, file=None) -> None:
        click.echo(f"mountopt: error: {self.format_message()}", err=True)


class _Group(click.Group):
    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except (EngineError, ValueError, KeyError) as err:
            msg = err.args[0] if isinstance(err, KeyError) and err.args else str(err)
            click.echo(f"mountopt: error: {msg}", err=True)
            sys.exit(2)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="mountopt")
def main() -> None:
    """Design engine mounts, counterweights and flywheel from engine dynamics."""


for _name in SUBCOMMAND_MODULES:
    try:
        importlib.import_module(f"{__name__}.{_name}")
    except ModuleNotFoundError as _err:  # a subcommand not written yet
        if _err.name != f"{__name__}.{_name}":
            raise
