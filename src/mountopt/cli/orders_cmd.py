"""``mountopt orders``: order map of an output over a crank-speed range.

Solves the periodic steady state at each speed by continuation and writes one row per
speed (overall level and the amplitude of engine orders 0.5..10; columns in
:mod:`mountopt.runs.orders`) to ``--out``, and the order-map figure to ``--plot``. Speeds
that did not converge are rows with ``converged`` false and empty values; the command
then exits with status 1, after writing.
"""

from __future__ import annotations

import click
import numpy as np

from mountopt.api import make_solver
from mountopt.cli import NotConverged, main
from mountopt.cli.common import (
    Choice,
    Integer,
    OutputFile,
    engine_options,
    plot_path,
    resolve_engine,
    speeds_option,
    warn_at_speeds,
)
from mountopt.errors import MountoptInputError
from mountopt.infra.progress import compiling_notice
from mountopt.model import build_model, engine_signals
from mountopt.runs.orders import (
    DEFAULT_QUANTITY,
    block_modes,
    columns,
    default_quantity,
    order_map,
    quantities,
)
from mountopt.runs.sweep.runner import JIT_CHOICES, resolve_jit

DEFAULT_SPEEDS = "800:5000:43"


@main.command()
@click.option("--speed-rpm", default=DEFAULT_SPEEDS, show_default=True,
              metavar="A:B:N|A,B,...", help="Mean crank speeds, r/min (solved in order).")
@click.option("--quantity", default=None, metavar="NAME",
              help="Output whose orders are mapped: a force, moment or "
              "motion of the model (transmitted_force, mount_a_force, roll, ...; a spatial "
              "engine's: transmitted_force_z, mount_<name>_force_x, block_rx, ...) "
              f"[default: {DEFAULT_QUANTITY}; a spatial engine's: {DEFAULT_QUANTITY}_z].")
@click.option("--out", type=OutputFile(), default=None, metavar="FILE.csv",
              help="CSV with one row per speed.")
@click.option("--plot", type=plot_path(), default=None, metavar="FILE.png",
              help="Figure of the order map (frequency and order views, overall level).")
@click.option("--intervals", type=Integer(4, 2000), default=None,
              help="Collocation mesh intervals, 4..2000 (default from docs/periodic.md).")
@click.option("--degree", type=Integer(1, 9), default=None,
              help="Collocation polynomial degree, 1..9.")
@click.option("--jit", type=Choice(JIT_CHOICES), default="off", show_default=True,
              is_flag=False, flag_value="on",
              help="Compile the model to C first (5-15 s once, cached afterwards; ~10x "
                   "faster solves; auto: for 150+ speeds; --jit alone: on).")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="Progress bar on stderr.")
@engine_options
def orders(speed_rpm, quantity, out, plot, intervals, degree, jit, progress, engine_source,
           assignments):
    """Order map: engine-order amplitudes of an output against crank speed."""
    engine = resolve_engine(engine_source, assignments)
    speeds = speeds_option(speed_rpm, engine)
    signals, _ = engine_signals(engine)
    quantity = default_quantity(signals) if quantity is None else quantity
    if quantity not in quantities(signals):
        hint = engine.parts.body.quantity_hint(engine, quantity)
        raise MountoptInputError(f"--quantity = {quantity}: one of "
                                 + ", ".join(quantities(signals)) + hint)
    warn_at_speeds(engine, speeds)
    options = {k: v for k, v in (("n_intervals", intervals), ("degree", degree))
               if v is not None}
    use_jit = resolve_jit(jit, len(speeds))
    with compiling_notice("orders", enabled=progress and use_jit):
        model = build_model(engine, jit=use_jit)
        solver = make_solver(model, "collocation", **options)
    table = order_map(solver, speeds, quantity, progress=progress)
    modes = block_modes(model)
    if out:
        table.to_csv(out, index=False)
    if plot:
        from mountopt.plotting.orders import plot_order_map

        plot_order_map(table, plot, quantity, natural_hz=modes)
    _summary(table, quantity, modes, model.signals)
    if out:
        click.echo(f"wrote {out}")
    if plot:
        click.echo(f"wrote {plot}")
    failed = table[~table["converged"]]
    if len(failed):
        raise NotConverged(f"{len(failed)} of {len(table)} speeds did not converge: "
                           + "; ".join(f"{r.speed_rpm:.6g} r/min: {r.message}"
                                       for r in failed.itertuples()))


def _summary(table, quantity: str, modes, signals) -> None:
    """A short readable account: range, the largest level, the block's modes."""
    cols = columns(quantity, signals)
    unit = table.attrs["unit"]
    ok = table[table["converged"]]
    click.echo(f"order map of {quantity} ({unit}) at {len(table)} speeds "
               f"{table['speed_rpm'].min():.6g}..{table['speed_rpm'].max():.6g} r/min, "
               f"{len(ok)} converged")
    click.echo("block natural frequencies: " + ", ".join(f"{n} {hz:.4g} Hz"
                                                         for n, hz in modes))
    if len(ok):
        i = ok[cols["rms"]].idxmax()
        orders = table.attrs["orders"]
        amps = ok.loc[i, [c for c in table.columns if c.startswith(f"{quantity}_order_")]]
        j = int(np.argmax(amps.to_numpy(float)))
        click.echo(f"largest overall level: RMS {ok.loc[i, cols['rms']]:.5g} {unit} at "
                   f"{ok.loc[i, 'speed_rpm']:.6g} r/min (dominant order {orders[j]:g}, "
                   f"amplitude {amps.iloc[j]:.5g} {unit})")
