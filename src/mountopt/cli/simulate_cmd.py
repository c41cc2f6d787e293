"""``mountopt simulate``: the paper's start-up run to a CSV table, a summary and a plot."""

from __future__ import annotations

import math

import click

from mountopt.cli import NotConverged, main
from mountopt.cli.common import Number, OutputFile, engine_options, plot_path, resolve_engine
from mountopt.errors import MountoptInputError
from mountopt.model import build_model
from mountopt.solvers.simulate import SimulationResult, simulate_startup

SUMMARY_WINDOW_S = 0.1
#: Longest simulated time accepted (s): one hour of engine time at the paper's step.
MAX_T_END_S = 3600.0


@main.command()
@engine_options
@click.option("--t-end", "t_end", type=Number("s", gt=0, le=MAX_T_END_S), default=3.0,
              show_default=True, metavar="S", help="End time of the run (s).")
@click.option("--load-torque", "load_torque", type=Number("N m", ge=0, le=1e5),
              default=None, metavar="NM",
              help="Load torque M_Q (N m) [default: operation.paper_load_torque].")
@click.option("--load-at", "load_at", type=Number("s", ge=0, le=MAX_T_END_S), default=None,
              metavar="S", help="Time the load is applied (s) [default: t-end / 2].")
@click.option("--dt-out", "dt_out", type=Number("s", gt=0, le=1.0), default=None,
              metavar="S", help="Output interval (s) [default: operation.paper_time_step].")
@click.option("--out", "out", required=True, metavar="FILE.csv", type=OutputFile(),
              help="CSV file for the time histories (one row per output time).")
@click.option("--plot", "plot", default=None, metavar="FILE.png", type=plot_path(),
              help="Also save a figure of the run.")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="Progress bar (engine time simulated) on stderr.")
def simulate(engine_source: str | None, assignments: tuple[str, ...], t_end: float,
             load_torque: float | None, load_at: float | None, dt_out: float | None,
             out: str, plot: str | None, progress: bool = True) -> None:
    """Simulate start-up from rest, unloaded run-up, then a constant load.

    If the engine stalls (the crank speed falls to zero, e.g. under too large a load)
    the table and plot end there and the command exits with status 1.
    """
    eng = resolve_engine(engine_source, assignments)
    load_torque = eng.operation.paper_load_torque if load_torque is None else load_torque
    dt_out = eng.operation.paper_time_step if dt_out is None else dt_out
    check_options(t_end, load_torque, load_at, dt_out)
    result = simulate_startup(build_model(eng), t_end=t_end, load_torque=load_torque,
                              load_at=load_at, dt_out=dt_out, progress=progress)
    result.table.to_csv(out, index=False)
    if result.stalled_at_s is None:
        click.echo(format_summary(transient_summary(result)))
    click.echo(f"wrote {out}")
    if plot is not None:
        from mountopt.plotting.transient import plot_transient

        plot_transient(result.table, plot, title=f"{eng.engine.name}: start-up",
                       startup_end_s=result.startup_end_s, load_at_s=result.load_at_s,
                       roles=result.roles)
        click.echo(f"wrote {plot}")
    if result.stalled_at_s is not None:
        raise NotConverged(f"{result.message}; the table ends there (no running state "
                           "to summarise)")


def check_options(t_end: float, load_torque: float, load_at: float | None,
                  dt_out: float) -> None:
    """Raise a one-line error naming the first bad option, its value and the range
    (the options that depend on each other; each alone is checked by its type)."""
    if not dt_out <= t_end:
        raise MountoptInputError(f"--dt-out = {dt_out}: must be > 0 s and <= --t-end = "
                                 f"{t_end}")
    if load_at is not None and not load_at <= t_end:
        raise MountoptInputError(f"--load-at = {load_at}: must lie in [0, --t-end = "
                                 f"{t_end}] s")
    if not (math.isfinite(load_torque) and load_torque >= 0):  # the engine's default
        raise MountoptInputError(f"--load-torque = {load_torque}: must be a finite torque "
                                 ">= 0 N m")


def transient_summary(result: SimulationResult, window: float = SUMMARY_WINDOW_S
                      ) -> dict[str, float]:
    """Mean and half range ((max - min) / 2) of the main outputs over the last ``window`` s.

    Keys carry their units: ``crank_speed_mean_rad_s``, ``crank_speed_mean_rpm``,
    ``roll_mean_rad``, ``roll_half_range_rad``, ``bounce_mean_mm``,
    ``bounce_half_range_mm``, ``force_mean_N``, ``force_half_range_N`` (of the model's
    ``force`` role, column ``force_column``: mount A's force in the planar model),
    plus ``startup_end_s``, ``window_start_s`` and ``t_end_s``.
    """
    table = result.table
    t_end = float(table["time_s"].iloc[-1])
    last = table[table["time_s"] >= t_end - window - 1e-12]

    def mean(col: str, scale: float = 1.0) -> float:
        return float(last[col].mean() * scale)

    def half(col: str, scale: float = 1.0) -> float:
        return float((last[col].max() - last[col].min()) / 2 * scale)

    speed = mean("crank_speed_rad_s")
    roles = result.roles or {"roll": "roll_rad", "bounce": "bounce_m",
                             "force": "mount_a_force_N"}
    roll, bounce, force = roles["roll"], roles["bounce"], roles["force"]
    return {
        "startup_end_s": float(result.startup_end_s),
        "window_start_s": float(last["time_s"].iloc[0]),
        "t_end_s": t_end,
        "crank_speed_mean_rad_s": speed,
        "crank_speed_mean_rpm": speed * 60 / (2 * math.pi),
        "roll_mean_rad": mean(roll),
        "roll_half_range_rad": half(roll),
        "bounce_mean_mm": mean(bounce, 1e3),
        "bounce_half_range_mm": half(bounce, 1e3),
        "force_column": force,
        "force_label": (result.labels or {}).get("force", force),
        "force_mean_N": mean(force),
        "force_half_range_N": half(force),
    }


def format_summary(s: dict[str, float]) -> str:
    """The summary of :func:`transient_summary` as a few lines of text."""
    return "\n".join([
        f"start-up moment ended at t = {s['startup_end_s']:.4f} s",
        f"over t = {s['window_start_s']:.3f} .. {s['t_end_s']:.3f} s "
        "(mean, half range (max - min)/2):",
        f"  crank speed    {s['crank_speed_mean_rad_s']:.2f} rad/s "
        f"= {s['crank_speed_mean_rpm']:.0f} r/min",
        f"  block roll     {s['roll_mean_rad']:.3e} rad, "
        f"+/- {s['roll_half_range_rad']:.3e} rad",
        f"  block bounce   {s['bounce_mean_mm']:.4f} mm, "
        f"+/- {s['bounce_half_range_mm']:.4f} mm",
        f"  {s['force_label']} ({s['force_column']})  {s['force_mean_N']:.1f} N, "
        f"+/- {s['force_half_range_N']:.1f} N",
    ])
