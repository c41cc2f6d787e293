"""``mountopt pareto``: Pareto fronts of two or three metrics (epsilon-constraint)."""

from __future__ import annotations

import click

from mountopt.cli import main
from mountopt.cli.common import (
    Integer,
    OutputFile,
    build_spec,
    check_metric,
    optimiser_metrics,
    optimization_options,
    plot_path,
    resolve_engine,
    warn_at_speeds,
)
from mountopt.errors import MountoptInputError
from mountopt.metrics import OBJECTIVE_ALIASES, objective_metric
from mountopt.runs.pareto import pareto_front

#: The objective names besides the metric names (``mount-force`` follows --force-metric).
OBJECTIVE_NAMES = ("mount-force", *OBJECTIVE_ALIASES)
DEFAULT_POINTS = 25


@main.command("pareto")
@click.option("--objectives", default="mount-force,static-roll", show_default=True,
              help="Two or three of " + ", ".join(OBJECTIVE_NAMES) + " or any metric "
                   "name; the first is minimised, the others bounded.")
@optimization_options
@click.option("--points", type=Integer(1, 10000), default=DEFAULT_POINTS, show_default=True,
              help="Points on the front, the single-objective ends included (>= the "
                   "number of objectives).")
@click.option("--out", type=OutputFile([".csv", ".parquet"]), required=True,
              metavar="FILE.csv|FILE.parquet",
              help="CSV or Parquet, written row by row; re-running resumes.")
@click.option("--jobs", type=Integer(1, 256), default=1, show_default=True,
              help="Processes for the front: its walk cut into this many warm-started "
                   "chains (at least 4 points each).")
@click.option("--retry-failed", is_flag=True,
              help="On a resume, solve the points recorded as failed again.")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="Progress bar on stderr.")
@click.option("--plot", type=plot_path(), default=None, metavar="FILE.png",
              help="Figure of the front (the first two objectives) with the ends and the "
                   "baseline design.")
def pareto_cmd(objectives, points, out, jobs, retry_failed, progress, plot, **shared):
    """Trade-off front between transmitted force, static roll, block motion and speed
    fluctuation. (--jit defaults to auto here, i.e. on: a front solves many NLPs.)"""
    from mountopt.cli.requests import check_bound_keys, refuse_unread, speed_count

    # No option given that the front does not read (as for `mountopt optimize`).
    ctx = click.get_current_context()
    reasons = {}
    if "mount-force" not in [o.strip() for o in objectives.split(",")]:
        reasons["force_metric"] = ("only with the objective mount-force (it measures that "
                                   "objective; --objectives " + objectives + ")")
    if speed_count(shared["speed_rpm"]) < 2:
        reasons["aggregate"] = "only with several --speed-rpm (it combines their objectives)"
    refuse_unread(ctx, reasons)
    check_bound_keys(shared["bounds"])
    engine = resolve_engine(shared["engine_source"], shared["assignments"])
    spec = build_spec(engine, shared)
    source = click.get_current_context().get_parameter_source("jit")
    if shared["jit"] == "auto" or source == click.core.ParameterSource.DEFAULT:
        spec.jit = True  # a front repays the compile: auto, the default here
    names = check_objectives(objectives, points, spec.force_metric, optimiser_metrics(engine))
    warn_at_speeds(engine, spec.speeds_rpm)
    df = pareto_front(engine, names, spec, points=points, out=out,
                      n_intervals=shared["intervals"], progress=progress,
                      retry_failed=retry_failed, jobs=jobs)
    ok = df[df["converged"]]
    click.echo(f"{len(df)} points: {int((df['pareto_rank'] == 0).sum())} on the front, "
               f"{int((df['pareto_rank'] == 1).sum())} dominated, "
               f"{int((df['pareto_rank'] == -1).sum())} failed; written to {out}")
    if df.attrs.get("collapsed"):
        click.echo(f"mountopt: note: {df.attrs['collapsed']}")
    cols = [c for c in df.columns if c.startswith("objective_")]
    if len(ok):
        click.echo(ok[["point", "role", *cols, *[v for v in df.columns if "." in v
                                                 and not v.startswith("epsilon")]]]
                   .to_string(index=False, float_format="%.5g"))
    if plot:
        from mountopt.plotting.pareto import plot_pareto

        plot_pareto(df, plot)


def check_objectives(text: str, points: int, force_metric: str, allowed: list[str]
                     ) -> list[str]:
    """The ``--objectives`` names, checked: two or three different known metrics, and
    ``--points`` at least their number."""
    names = [o.strip() for o in text.split(",")]
    if len(names) not in (2, 3) or not all(names):
        raise MountoptInputError(f"--objectives {text}: give two or three metrics, e.g. "
                                 "mount-force,block-amplitude")
    for name in names:
        if name not in OBJECTIVE_NAMES:
            check_metric(name, allowed + list(OBJECTIVE_NAMES), "--objectives", text)
    metrics = [objective_metric(n, force_metric, allowed) for n in names]
    if len(set(metrics)) != len(metrics):
        raise MountoptInputError(f"--objectives {text}: names the same metric twice; give "
                                 "two or three different metrics")
    if points < len(names):
        raise MountoptInputError(f"--points {points}: must be >= {len(names)} (one point "
                                 "per single-objective optimum at least)")
    return names
