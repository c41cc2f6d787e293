"""``mountopt robust``: how far the design's metrics spread under production tolerances."""

from __future__ import annotations

import click

from mountopt.cli import main
from mountopt.cli.common import (
    Choice,
    Integer,
    OutputFile,
    echo_json,
    engine_metrics,
    engine_options,
    plot_path,
    resolve_engine,
    speeds_option,
)
from mountopt.errors import MountoptInputError
from mountopt.runs.robust import METHODS, parse_groups, parse_tolerance, resolve_tolerances
from mountopt.runs.robust.study import default_metrics, robustness


def tolerance_options(f):
    """``--tolerance`` and ``--tolerance-group`` (shared with ``optimize --robust``)."""
    f = click.option("--tolerance-group", "groups", multiple=True, metavar="NAME=PATTERN",
                     help="Toleranced keys matching PATTERN vary together, as one factor "
                          "(e.g. rubber=mounts.k* for temperature); repeatable.")(f)
    f = click.option("--tolerance", "tolerances", multiple=True, metavar="KEY=SPEC",
                     help="A toleranced engine value (repeatable; KEY may be a wildcard "
                          "over the numeric keys): +-15% (relative), +-0.01 (absolute), "
                          "normal:SIGMA[%] (truncated at 3 sigma) or uniform:LO:HI; "
                          "default: the engine file's [tolerances] table.")(f)
    return f


def resolve_tolerance_options(engine, tolerances, groups):
    """The :class:`~mountopt.runs.robust.ToleranceSet` of the options (or of the engine's
    own ``[tolerances]`` table when none is given)."""
    specs = [parse_tolerance(t) for t in tolerances]
    table = getattr(engine, "tolerances", None)
    if not specs and table:
        specs = [parse_tolerance(f"{k}={v}", "[tolerances]")
                 for k, v in table.items() if k != "groups"]
        if not groups and isinstance(table.get("groups"), dict):
            groups = [f"{k}={v}" for k, v in table["groups"].items()]
    if not specs:
        raise MountoptInputError("--tolerance: give at least one, e.g. --tolerance "
                                 "mounts.k=+-15% (or a [tolerances] table in the engine file)")
    return resolve_tolerances(engine, specs, parse_groups(groups))


@main.command("robust")
@tolerance_options
@click.option("--method", type=Choice(list(METHODS)), default="lhs", show_default=True,
              help="lhs: Latin hypercube (statistics); sobol: Saltelli sample and Sobol' "
                   "indices; corners: every corner of the tolerance box (worst case).")
@click.option("--samples", type=Integer(2, 1_000_000), default=256, show_default=True,
              help="Sample size (sobol: base samples, a power of 2, giving N (d + 2) "
                   "solves; not with corners, which solves every corner).")
@click.option("--seed", type=Integer(0), default=0, show_default=True,
              help="Random seed of the sample (lhs, sobol; not with corners).")
@click.option("--speed-rpm", default=None, metavar="RPM[,RPM...]",
              help="Mean crank speed(s), r/min (default operation.speed_rpm).")
@click.option("--metrics", default=None, metavar="NAME[,NAME...]",
              help="Metrics printed (all are in the table and --json) [default: the "
                   "transmitted force's amplitude, RMS and largest mount amplitude, the "
                   "block amplitude, the speed fluctuation, the static roll].")
@click.option("--jobs", type=Integer(1, 256), default=1, show_default=True,
              help="Local worker processes.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Dask scheduler, e.g. tcp://10.0.0.5:8786 (instead of --jobs).")
@click.option("--jit", type=Choice(["auto", "on", "off"]), default="auto", show_default=True,
              is_flag=False, flag_value="on",
              help="Compile the model in each worker (auto: for 150+ points).")
@click.option("--out", required=True, type=OutputFile([".csv", ".parquet"]), metavar="FILE",
              help="Table of every sample (point 0: nominal), written as it goes; the "
                   "same command resumes.")
@click.option("--retry-failed", is_flag=True,
              help="On a resume, solve the samples recorded as not converged again.")
@click.option("--plot", type=plot_path(), default=None, metavar="FILE.png",
              help="Histograms of the printed metrics (and a tornado chart of the Sobol' "
                   "indices).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="Progress bar on stderr.")
@engine_options
def robust_cmd(tolerances, groups, method, samples, seed, speed_rpm, metrics, jobs, scheduler,
               jit, out, retry_failed, plot, as_json, progress, engine_source, assignments):
    """Tolerance study: Monte Carlo, corners or Sobol' indices of the metrics."""
    if scheduler is not None and jobs != 1:
        raise MountoptInputError("--jobs and --scheduler: give one, not both")
    ctx = click.get_current_context()
    if method == "corners":  # every corner, in order: no sample size, no random numbers
        for name, opt in (("samples", "--samples"), ("seed", "--seed")):
            if ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE:
                raise MountoptInputError(f"{opt} = {ctx.params[name]}: not used by --method "
                                         "corners (it solves every corner of the tolerance "
                                         "box); give it with --method lhs or sobol")
    names = None if metrics is None else parse_metric_list(metrics, "--metrics")
    from mountopt.cli.requests import speed_count

    speed_count(speed_rpm)  # each speed once
    engine = resolve_engine(engine_source, assignments)
    ts = resolve_tolerance_options(engine, tolerances, groups)
    available = engine_metrics(ts.engine)
    shown = default_metrics(available) if names is None else names
    for m in shown:
        if m not in available:
            from mountopt.metrics import lookup

            lookup(m, available, "--metrics")
    speeds = speeds_option(speed_rpm, engine)
    result = robustness(ts, method, samples, seed, speeds, out, jobs, scheduler, progress,
                        jit, retry_failed)
    if as_json:
        echo_json(result.to_dict())
    else:
        click.echo(format_summary(result, shown))
    if plot:
        from mountopt.plotting.robust import plot_robustness

        plot_robustness(result, shown, plot)


def parse_metric_list(text: str, option: str) -> list[str]:
    """``NAME[,NAME...]``: at least one name, none empty, none twice (the names are
    checked against the engine's metrics by the caller)."""
    names = [m.strip() for m in text.split(",")]
    if not any(names):
        raise MountoptInputError(f"{option} = {text!r}: give at least one metric name "
                                 "(docs/metrics.md), or leave the option out for the "
                                 "default list")
    if not all(names):
        raise MountoptInputError(f"{option} = {text!r}: an empty name in the list")
    twice = [m for i, m in enumerate(names) if m in names[:i]]
    if twice:
        raise MountoptInputError(f"{option} = {text!r}: names {twice[0]} twice")
    return names


def format_summary(result, shown: list[str]) -> str:
    """The readable summary: one row per metric, then the Sobol' indices."""
    n = len(result.table) - 1
    lines = [f"{result.method}: {n} samples ({n - result.failed} converged) of "
             f"{len(result.tolerances.factors)} factors: "
             + ", ".join(f"{k} {t.text}" for k, t in result.tolerances.tolerances.items())]
    lines += [*result.notes, ""]
    head = f"{'metric':<34}" + "".join(f"{h:>12}" for h in
                                      ("nominal", "mean", "std", "p5", "p95", "worst"))
    lines.append(head)
    for m in shown:
        s = result.summary[m]
        lines.append(f"{m:<34}" + "".join(f"{s[k]:>12.5g}" for k in
                                          ("nominal", "mean", "std", "p5", "p95", "worst")))
    if result.sobol:
        lines += ["", f"{'Sobol indices':<34}{'factor':<24}{'S1':>16}{'ST':>16}"]
        for m in shown:
            for f, s in result.sobol[m].items():
                lines.append(f"{m:<34}{f:<24}{s['S1']:>8.3f} +-{s['S1_conf']:<5.3f}"
                             f"{s['ST']:>8.3f} +-{s['ST_conf']:<5.3f}")
    return "\n".join(lines)
