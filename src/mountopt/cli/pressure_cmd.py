"""``mountopt pressure fit``: an engine description from measured pressure traces.

Reads crank-angle traces (format in ``docs/pressure.md``), fits the Fourier series
of the cylinder pressure to each, and writes the base engine (``--engine``, every
``--set`` applied) with its ``[gas]`` replaced by the fitted coefficients, inline in
kPa: one trace without ``--speed-rpm`` gives the single series (``gas.a``/``gas.b``);
traces with ``--speed-rpm`` (and ``--load``) give a ``[[gas.traces]]`` table that the
model interpolates in crank speed and load. The written file is loaded back and
checked to reproduce the fits before the command reports success. Bad input is a
one-line error with exit status 2.
"""

from __future__ import annotations

import math
from pathlib import Path

import click
import numpy as np

from mountopt.cli import main
from mountopt.cli.common import (
    InputFile,
    Integer,
    OutputFile,
    check_in_range,
    engine_options,
    plot_path,
    resolve_engine,
)
from mountopt.cli.engine_cmd import write_text
from mountopt.description.engine import EngineError, engine_to_toml, load_engine
from mountopt.design.pressure_fit import (
    DEFAULT_HARMONICS,
    engine_with_fit,
    engine_with_traces,
    fit_fourier,
    read_trace,
)
from mountopt.errors import MountoptInputError
from mountopt.model.gas import gas_pressure
from mountopt.model.pressure import gas_coefficients, gas_traces

#: The reloaded engine's pressure must equal the fit to this, relative to the peak
#: (the coefficients pass through decimal text in kPa: a few ulp each).
ROUND_TRIP_RTOL = 1e-12
#: Most harmonics a fit may have (the paper's Table 1 has 20; a trace sampled every
#: 0.5 deg resolves up to 719).
MAX_HARMONICS = 200


@main.group()
def pressure() -> None:
    """Cylinder pressure from measurements."""


@pressure.command()
@click.argument("traces", nargs=-1, required=True, type=InputFile(), metavar="TRACE...")
@click.option("--harmonics", type=Integer(1, MAX_HARMONICS), default=DEFAULT_HARMONICS,
              show_default=True,
              help=f"Number N of harmonics, 1..{MAX_HARMONICS} (2N+1 coefficients "
                   "A_0..A_N, B_1..B_N).")
@click.option("--speed-rpm", "speeds", default=None, metavar="S1,S2,...",
              help="Crank speed (r/min) of each trace, in order: writes a [[gas.traces]] "
                   "table (needed for several traces).")
@click.option("--load", "loads", default=None, metavar="L1,L2,...",
              help="Load label of each trace (e.g. fraction of full load; default 1 each).")
@click.option("--out", required=True, type=OutputFile(), metavar="FILE.toml",
              help="Engine TOML to write: the base engine with the fitted [gas].")
@click.option("--plot", type=plot_path(), default=None, metavar="FILE.png",
              help="Figure of the trace and the fit over the cycle (several traces: one "
                   "file each, FILE_<speed>rpm_load<load>.png).")
@engine_options
def fit(traces, harmonics, speeds, loads, out, plot, engine_source, assignments):
    """Fit the pressure series to each TRACE (CSV: crank_angle_deg, pressure_<unit>)."""
    speed_list = _numbers(speeds, "--speed-rpm", len(traces), "gas.traces.speed_rpm")
    load_list = _numbers(loads, "--load", len(traces), "gas.traces.load")
    if speed_list is None:
        if len(traces) > 1:
            raise MountoptInputError(f"{len(traces)} traces: give --speed-rpm with the "
                                     "crank speed of each (e.g. --speed-rpm 2000,4000)")
        if load_list is not None:
            raise MountoptInputError("--load: needs --speed-rpm (a table of traces)")
    base = resolve_engine(engine_source, assignments)
    fits = []
    for trace in traces:
        theta, p = read_trace(trace)
        try:
            fits.append((theta, p, fit_fourier(theta, p, harmonics)))
        except MountoptInputError as e:
            raise MountoptInputError(f"trace {trace}: {e}") from None
    if speed_list is None:
        theta, p, (a, b, err, theta_used, _) = fits[0]
        note = (f"cylinder pressure fitted to {Path(traces[0]).name} ({harmonics} "
                f"harmonics, RMS error {err.rms_pa / 1e3:.3g} kPa)")
        engine = engine_with_fit(base, a, b, note)
        points = [None]
    else:
        load_list = load_list or [1.0] * len(traces)
        points = list(zip(speed_list, load_list, strict=True))
        names = ", ".join(f"{Path(t).name} ({s:g} r/min, load {v:g})"
                          for t, (s, v) in zip(traces, points, strict=True))
        note = f"cylinder pressure traces fitted to {names} ({harmonics} harmonics)"
        try:
            engine = engine_with_traces(
                base, [(s, v, f.a, f.b) for (s, v), (_, _, f) in
                       zip(points, fits, strict=True)], note)
        except EngineError as e:
            raise MountoptInputError(f"--speed-rpm {speeds}"
                             + (f" --load {loads}" if loads else "") + f": {e}") from None
    write_text(out, engine_to_toml(engine), "--out")
    _check_written(out, [(pt, f.a, f.b, f.error.peak_pa) for pt, (_, _, f) in
                         zip(points, fits, strict=True)])
    for trace, point, (theta, _, f) in zip(traces, points, fits, strict=True):
        at = "" if point is None else f" at {point[0]:g} r/min, load {point[1]:g}"
        click.echo(f"fitted {harmonics} harmonics to {f.theta_deg.size} samples of {trace} "
                   f"({theta[0]:g} to {theta[-1]:g} deg){at}")
        click.echo(f"fit error: {f.error.summary()}")
    what = ("[gas] inline in kPa" if points == [None] else
            f"[gas] as {len(traces)} traces inline in kPa")
    click.echo(f"wrote {out} (engine {base.engine.name!r} with {what})")
    if plot:
        from mountopt.plotting.pressure import plot_pressure_fit

        for point, (theta, p, f) in zip(points, fits, strict=True):
            if point is None:
                path, title = plot, None
            else:
                stem = Path(plot)
                path = str(stem.with_name(f"{stem.stem}_{point[0]:g}rpm_load{point[1]:g}"
                                          f"{stem.suffix or '.png'}"))
                title = f"cylinder pressure at {point[0]:g} r/min, load {point[1]:g}"
            plot_pressure_fit(theta, p, f.a, f.b, path, title=title)
            click.echo(f"wrote {path}")


def _numbers(text: str | None, option: str, count: int, key: str) -> list[float] | None:
    """A comma-separated list of ``count`` numbers inside the plausible range of the
    engine key ``key`` (None if not given)."""
    if text is None:
        return None
    values = []
    for item in text.split(","):
        try:
            v = float(item)
        except ValueError:
            raise MountoptInputError(f"{option} {text}: {item.strip()!r} is not a "
                                     "number") from None
        if not math.isfinite(v):
            raise MountoptInputError(f"{option} {text}: {item.strip()} must be a finite "
                                     "number")
        check_in_range(key, v, f"{option} {text}")
        values.append(v)
    if len(values) != count:
        raise MountoptInputError(f"{option} {text}: {len(values)} value(s) for {count} "
                                 "trace(s): give one per trace, in the order of the traces")
    return values


def _check_written(out: str, fits: list) -> None:
    """The written engine loads and its pressure equals each fit (else: an error).

    ``fits``: ``(point, a, b, peak)`` with ``point`` None for the single series or
    ``(speed_rpm, load)`` of a trace.
    """
    engine = load_engine(out)
    if fits[0][0] is None:
        written = {None: gas_coefficients(engine)}
    else:
        written = {(s, v): (a, b) for s, v, a, b in gas_traces(engine)}
    th = np.linspace(0, 4 * np.pi, 1441)
    for point, a, b, peak in fits:
        a2, b2 = written.get(point, (np.zeros(0), np.zeros(0)))
        dev = np.max(np.abs(gas_pressure(th, a2, b2) - gas_pressure(th, a, b))) if (
            a2.shape == a.shape and b2.shape == b.shape) else np.inf
        if not dev <= ROUND_TRIP_RTOL * peak:  # a bug, not the user's input
            raise RuntimeError(f"--out {out}: the written engine's pressure differs from the "
                             f"fit by {dev:.3g} Pa (internal error)")
