"""``mountopt pareto``: Pareto fronts of two or three metrics (epsilon-constraint)."""

from __future__ import annotations

import click

from ..grids import parse_values
from ..optimize import OptimizationSpec
from ..optimize.design import parse_bound
from ..optimize.problem import FORCE_METRICS
from ..pareto import pareto_front
from ..pressure import warn_outside_traces
from ..sweep.runner import JIT_CHOICES
from . import main
from .common import engine_options, resolve_engine
from .optimize_cmd import _limit, _parse_constraint


@main.command("pareto")
@click.option("--objectives", default="mount-force,block-amplitude", show_default=True,
              help="Two or three of mount-force, block-amplitude, speed-fluctuation or any "
                   "metric name; the first is minimised, the others bounded.")
@click.option("--force-metric", type=click.Choice(list(FORCE_METRICS)), default="amplitude",
              show_default=True)
@click.option("--free", default="k,c", show_default=True, help="Design variables.")
@click.option("--bound", "bounds", multiple=True, metavar="KEY=LO:HI")
@click.option("--speed-rpm", default=None, metavar="RPM[,RPM...]")
@click.option("--aggregate", type=click.Choice(["max", "sum"]), default="max",
              show_default=True)
@click.option("--max-fluctuation", default=None)
@click.option("--max-static-roll", default=None)
@click.option("--max-static-bounce", default=None)
@click.option("--isolation/--no-isolation", default=True, show_default=True)
@click.option("--damping-ratio", default="0.05:0.5", show_default=True)
@click.option("--constraint", "constraints", multiple=True, metavar="NAME<=VALUE",
              help="Bound any metric at every point of the front (repeatable), e.g. "
                   "speed_fluctuation<=0.05.")
@click.option("--points", type=int, default=25, show_default=True)
@click.option("--intervals", type=int, default=None, help="Collocation mesh intervals.")
@click.option("--jit", type=click.Choice(JIT_CHOICES), default="off", show_default=True,
              is_flag=False, flag_value="on",
              help="Compile the per-point derivative code with the C compiler (cached on "
                   "disk: a few seconds once, then faster solves; auto: on, a front "
                   "repays it; --jit alone: on).")
@click.option("--out", type=click.Path(dir_okay=False), required=True,
              help="CSV or Parquet, written row by row; re-running resumes.")
@click.option("--retry-failed", is_flag=True,
              help="On a resume, solve the points recorded as failed again.")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="Progress bar on stderr.")
@click.option("--plot", type=click.Path(dir_okay=False), default=None)
@engine_options
def pareto_cmd(objectives, force_metric, free, bounds, speed_rpm, aggregate, max_fluctuation,
               max_static_roll, max_static_bounce, isolation, damping_ratio, constraints,
               points, intervals, jit, out, retry_failed, progress, plot, engine_source,
               assignments):
    """Trade-off front between transmitted force, block motion and speed fluctuation."""
    engine = resolve_engine(engine_source, assignments)
    speeds = (parse_values(speed_rpm, "--speed-rpm", positive=True).tolist()
              if speed_rpm else [engine.operation.speed_rpm])
    warn_outside_traces(engine, speeds)
    zeta = None
    if damping_ratio.lower() != "none":
        lo, hi = parse_values(damping_ratio.replace(":", ","), "--damping-ratio")
        zeta = (float(lo), float(hi))
    spec = OptimizationSpec(
        force_metric=force_metric, free=free.split(","),
        bounds=dict(parse_bound(b) for b in bounds), speeds_rpm=speeds, aggregate=aggregate,
        max_fluctuation=_limit(max_fluctuation, "--max-fluctuation", "baseline"),
        max_static_roll=_limit(max_static_roll, "--max-static-roll", 0.01),
        max_static_bounce=_limit(max_static_bounce, "--max-static-bounce", 1e-3),
        isolation=isolation, damping_ratio=zeta,
        constraints=[_parse_constraint(c) for c in constraints], jit=jit != "off")
    names = [o.strip() for o in objectives.split(",")]
    df = pareto_front(engine, names, spec, points=points, out=out, n_intervals=intervals,
                      progress=progress, retry_failed=retry_failed)
    ok = df[df["converged"]]
    click.echo(f"{len(df)} points: {int((df['pareto_rank'] == 0).sum())} on the front, "
               f"{int((df['pareto_rank'] == 1).sum())} dominated, "
               f"{int((df['pareto_rank'] == -1).sum())} failed; written to {out}")
    cols = [c for c in df.columns if c.startswith("objective_")]
    if len(ok):
        click.echo(ok[["point", "role", *cols, *[v for v in df.columns if "." in v
                                                 and not v.startswith("epsilon")]]]
                   .to_string(index=False, float_format="%.5g"))
    if plot:
        from ..plotting.pareto import plot_pareto

        plot_pareto(df, plot)
