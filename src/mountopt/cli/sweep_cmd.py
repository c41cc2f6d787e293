"""``mountopt sweep``: periodic steady states over a grid of engine values, to a table."""

from __future__ import annotations

import sys

import click
import numpy as np

from mountopt.cli import main
from mountopt.cli.common import (
    Choice,
    Integer,
    OutputFile,
    engine_options,
    grid,
    input_errors,
    resolve_engine,
    speeds_option,
    warn_at_speeds,
)
from mountopt.errors import MountoptInputError
from mountopt.runs.sweep import parse_sample, sweep
from mountopt.runs.sweep.plan import check_key
from mountopt.runs.sweep.recorder import read_table
from mountopt.runs.sweep.runner import JIT_CHOICES


def parse_vary(text: str) -> tuple[str, str]:
    """``--vary KEY=GRID`` as ``(key, grid text)``."""
    key, sep, spec = text.partition("=")
    if not sep or not key.strip() or not spec.strip():
        raise MountoptInputError(f"--vary {text}: must be section.key=GRID, e.g. "
                                 "mounts.k=1e5:1e6:19 or mounts.c=500,1000,2000")
    return key.strip(), spec.strip()


@main.command("sweep")
@click.option("--vary", "varies", multiple=True, metavar="KEY=A:B:N|A,B,..",
              help="An engine value and its grid (repeatable): N values from A to B, or "
                   "a list, inside the key's plausible range. Full factorial over all "
                   "--vary.")
@click.option("--log", "log_keys", multiple=True, metavar="KEY",
              help="Space this key's A:B:N grid logarithmically (repeatable).")
@click.option("--speed-rpm", default=None, metavar="RPM|A:B:N|A,B",
              help="Mean crank speed(s), r/min, an extra dimension "
                   "(default operation.speed_rpm).")
@click.option("--sample", default=None, metavar="full|lhs:N",
              help="lhs:N: a Latin hypercube of N points in the --vary ranges instead of "
                   "the full factorial (at every speed).")
@click.option("--seed", type=Integer(0), default=None,
              help="Random seed of --sample lhs (default 0).")
@click.option("--jobs", type=Integer(1, 256), default=1, show_default=True,
              help="Local worker processes, 1..256.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Dask scheduler, e.g. tcp://10.0.0.5:8786 (instead of --jobs).")
@click.option("--spectra", is_flag=True,
              help="Also record engine-order spectra (orders 0.5..10) of forces and motions.")
@click.option("--jit", type=Choice(JIT_CHOICES), default="auto", show_default=True,
              is_flag=False, flag_value="on",
              help="Compile the model in each worker (auto: for sweeps of 150+ points; "
                   "--jit alone: on).")
@click.option("--out", required=True, type=OutputFile([".csv", ".parquet"]), metavar="FILE",
              help="Table to write, .csv or .parquet; an existing one of the same sweep "
                   "is resumed.")
@click.option("--retry-failed", is_flag=True,
              help="On a resume, solve the points recorded as not converged again.")
@click.option("--allow-large", is_flag=True,
              help="Allow more than 100,000 points (docs/sweeps.md, 'Size limit').")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="Progress bar on stderr.")
@engine_options
def sweep_cmd(varies, log_keys, speed_rpm, sample, seed, jobs, scheduler, spectra, jit,
              out, retry_failed, allow_large, progress, engine_source, assignments):
    """Sweep engine values (and speeds); one row per point in a CSV or Parquet table.

    Ctrl-C stops at once; the same command resumes (docs/sweeps.md).
    """
    if scheduler is not None and jobs != 1:
        raise MountoptInputError("--jobs and --scheduler: give one, not both (the "
                                 "cluster's workers are the jobs)")
    engine = resolve_engine(engine_source, assignments)
    vary: dict[str, str] = {}
    for text in varies:
        key, spec = parse_vary(text)
        if key in vary:
            raise MountoptInputError(f"--vary {key}: given twice")
        with input_errors():
            check_key(key, engine=engine)
        values = grid(spec, f"--vary {key}", key=key, log=key in log_keys,
                      allow_large=allow_large).tolist()
        _once(values, f"--vary {key} = {spec}")
        vary[key] = spec
    for key in log_keys:
        if key not in vary:
            raise MountoptInputError(f"--log {key}: not one of the --vary keys ("
                                     + (", ".join(vary) or "none given") + ")")
    speeds = None if speed_rpm is None else np.array(
        speeds_option(speed_rpm, engine, allow_large=allow_large))
    if speeds is not None:
        _once(speeds.tolist(), f"--speed-rpm = {speed_rpm}")
    with input_errors():
        sampling = parse_sample(sample, seed)
    for key in log_keys:  # a list is spaced as given; only lhs samples it log-uniformly
        if ":" not in vary[key] and sampling is None:
            raise MountoptInputError(f"--log {key}: the grid of {key} is the list "
                                     f"{vary[key]}, which --log does not change; it spaces "
                                     "an A:B:N grid (or an lhs:N sample) logarithmically")
    warn_at_speeds(engine, [engine.operation.speed_rpm] if speeds is None else speeds)
    try:
        df = sweep(engine, vary, speeds_rpm=speeds, sample=sampling,
                   jobs=jobs, scheduler=scheduler, out=out, progress=progress,
                   log=log_keys, spectra=spectra, jit=jit, retry_failed=retry_failed,
                   allow_large=allow_large)
    except KeyboardInterrupt:
        click.echo(f"mountopt: interrupted; {_rows_in(out)} run the same command to "
                   "resume", err=True)
        sys.exit(130)
    click.echo(format_summary(df.attrs["sweep"], out))


def _once(values: list[float], where: str) -> None:
    """One-line error if a grid or list names a value twice (a point solved twice)."""
    seen = set()
    for v in values:
        if v in seen:
            raise MountoptInputError(f"{where}: names {v:g} twice; give each value once")
        seen.add(v)


def _rows_in(out: str) -> str:
    """``N points are in FILE;`` (what an interrupted sweep kept), or nothing."""
    try:
        return f"{len(read_table(out))} points are in {out};"
    except Exception:  # noqa: BLE001 - only a message; the table is checked on resume
        return ""


def format_summary(stats: dict, out: str) -> str:
    """``sweep: N points: a solved, b not converged, c already in FILE; t s, r points/s``."""
    parts = [f"{stats['solved']} solved", f"{stats['failed']} not converged"]
    if stats["skipped"]:
        parts.append(f"{stats['skipped']} skipped (already in {out})")
    if stats.get("retried"):
        parts.append(f"{stats['retried']} failed before, solved again")
    return (f"sweep: {stats['points']} points: " + ", ".join(parts)
            + f"; {stats['elapsed_s']:.1f} s, {stats['points_per_s']:.2f} points/s "
            f"({stats['runner']}{', jit' if stats['jit'] else ''}); wrote {out}")
