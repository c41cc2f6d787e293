"""``mountopt pressure fit``: an engine description from a measured pressure trace.

Reads a crank-angle trace (format in ``docs/pressure.md``), fits the Fourier series
of the cylinder pressure, and writes the base engine (``--engine``, every ``--set``
applied) with its ``[gas]`` replaced by the fitted coefficients, inline in kPa. The
written file is loaded back and checked to reproduce the fit before the command
reports success. A bad trace is a one-line error with exit status 2.
"""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from ..engine import engine_to_toml, load_engine
from ..model.gas import gas_pressure
from ..pressure import DEFAULT_HARMONICS, engine_with_fit, fit_fourier, read_trace
from . import main
from .common import engine_options, resolve_engine
from .engine_cmd import write_text

#: The reloaded engine's pressure must equal the fit to this, relative to the peak
#: (the coefficients pass through decimal text in kPa: a few ulp each).
ROUND_TRIP_RTOL = 1e-12


@main.group()
def pressure() -> None:
    """Cylinder pressure from measurements."""


@pressure.command()
@click.argument("trace", type=click.Path(dir_okay=False))
@click.option("--harmonics", type=int, default=DEFAULT_HARMONICS, show_default=True,
              help="Number N of harmonics (2N+1 coefficients A_0..A_N, B_1..B_N).")
@click.option("--out", required=True, type=click.Path(dir_okay=False), metavar="FILE.toml",
              help="Engine TOML to write: the base engine with the fitted [gas].")
@click.option("--plot", type=click.Path(dir_okay=False), default=None, metavar="FILE.png",
              help="PNG of the trace and the fit over the cycle.")
@engine_options
def fit(trace, harmonics, out, plot, engine_source, assignments):
    """Fit the pressure series to TRACE (CSV: crank_angle_deg, pressure_<unit>)."""
    base = resolve_engine(engine_source, assignments)
    if plot and not Path(plot).resolve().parent.is_dir():
        raise ValueError(f"--plot {plot!r}: the directory does not exist")
    theta, p = read_trace(trace)
    try:
        a, b, err, theta_used, p_used = fit_fourier(theta, p, harmonics)
    except ValueError as e:
        raise ValueError(f"trace {trace}: {e}") from None
    note = (f"cylinder pressure fitted to {Path(trace).name} ({harmonics} harmonics, "
            f"RMS error {err.rms_pa / 1e3:.3g} kPa)")
    engine = engine_with_fit(base, a, b, note)
    write_text(out, engine_to_toml(engine), "--out")
    _check_written(out, a, b, err.peak_pa)
    click.echo(f"fitted {harmonics} harmonics to {theta_used.size} samples of {trace} "
               f"({theta[0]:g} to {theta[-1]:g} deg)")
    click.echo(f"fit error: {err.summary()}")
    click.echo(f"wrote {out} (engine {base.engine.name!r} with [gas] inline in kPa)")
    if plot:
        from ..plotting.pressure import plot_pressure_fit

        try:
            plot_pressure_fit(theta, p, a, b, plot)
        except OSError as err:
            raise ValueError(f"--plot {plot!r}: cannot write the file "
                             f"({err.strerror or err})") from None
        click.echo(f"wrote {plot}")


def _check_written(out: str, a: np.ndarray, b: np.ndarray, peak: float) -> None:
    """The written engine loads and its pressure equals the fit (else: an error)."""
    a2, b2 = load_engine(out).gas_coefficients()
    th = np.linspace(0, 4 * np.pi, 1441)
    dev = np.max(np.abs(gas_pressure(th, a2, b2) - gas_pressure(th, a, b))) if (
        a2.shape == a.shape and b2.shape == b.shape) else np.inf
    if not dev <= ROUND_TRIP_RTOL * peak:
        raise ValueError(f"--out {out}: the written engine's pressure differs from the fit "
                         f"by {dev:.3g} Pa (internal error)")
