"""``mountopt engine draw``: the powertrain in three views (front, side, top), to check
positions and mount orientations at a glance (:mod:`mountopt.plotting.geometry`)."""

from __future__ import annotations

import click

from mountopt.cli.common import engine_options, plot_path, resolve_engine
from mountopt.cli.engine_cmd import engine
from mountopt.errors import MountoptInputError


@engine.command()
@click.option("--out", type=plot_path(), default="geometry.png", show_default=True,
              metavar="FILE.png", help="Image to write (PNG, PDF, SVG, ...).")
@engine_options
def draw(out, engine_source, assignments):
    """Draw the powertrain, its cylinders, mounts and torque roll axis (PNG)."""
    from mountopt.plotting.geometry import plot_geometry

    eng = resolve_engine(engine_source, assignments)
    try:
        plot_geometry(eng, out)
    except OSError as err:
        raise MountoptInputError(f"--out = {out}: cannot write the file "
                                 f"({err.strerror or err})") from None
    click.echo(f"wrote {out}")
