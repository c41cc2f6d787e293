"""Measured cylinder pressure: read a crank-angle trace and fit the engine's series.

A trace is a CSV file (format in ``docs/pressure.md``) with a header row naming a
crank-angle column ``crank_angle_deg`` (degrees, ``0`` = firing top dead centre of
cylinder 1, one 4-stroke cycle = 720 deg) and one pressure column
``pressure_<unit>`` with ``<unit>`` one of :data:`PRESSURE_UNITS` (absolute
pressure). :func:`fit_fourier` fits the series the model uses
(:func:`mountopt.model.gas.gas_pressure`)::

    p(theta) = A_0/2 + sum_{k=1..N} A_k cos(k theta/2) + B_k sin(k theta/2)

by linear least squares on the samples. Every problem with a trace is a
:class:`~mountopt.errors.MountoptInputError` with a one-line message that names it.

Several traces measured at different crank speeds and loads make a table
(``[[gas.traces]]``, :func:`engine_with_traces`) that the model interpolates;
:func:`mountopt.model.pressure.trace_range_warning` says when an operating speed lies
outside it.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from mountopt.description.files import read_text_file
from mountopt.errors import MountoptInputError, finite_cell
from mountopt.model.gas import gas_pressure

#: Accepted pressure units of the ``pressure_<unit>`` column (factor to Pa).
PRESSURE_UNITS = {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5}
ANGLE_COLUMN = "crank_angle_deg"
PRESSURE_PREFIX = "pressure_"
CYCLE_DEG = 720.0
#: Angle tolerance (deg) of the span checks: a trace may span up to 720 + this, and a
#: last sample within this of ``first + 720`` is the next cycle's first one (dropped).
SPAN_TOL_DEG = 1e-3
DEFAULT_HARMONICS = 20


@dataclass(frozen=True)
class FitError:
    """How well the series reproduces the trace at its samples.

    ``rms_pa``/``max_abs_pa``: RMS and largest absolute residual (Pa);
    ``rms_rel``/``max_rel``: the same divided by the trace's peak pressure;
    ``worst_angle_deg``: crank angle of the largest residual.
    """

    rms_pa: float
    max_abs_pa: float
    peak_pa: float
    worst_angle_deg: float

    @property
    def rms_rel(self) -> float:
        return self.rms_pa / self.peak_pa

    @property
    def max_rel(self) -> float:
        return self.max_abs_pa / self.peak_pa

    def summary(self) -> str:
        """One line: RMS and max error in kPa and % of the peak."""
        return (f"RMS {self.rms_pa / 1e3:.4g} kPa ({100 * self.rms_rel:.3g} % of the "
                f"peak {self.peak_pa / 1e5:.4g} bar), max {self.max_abs_pa / 1e3:.4g} kPa "
                f"({100 * self.max_rel:.3g} %) at {self.worst_angle_deg:.6g} deg")


class FourierFit(NamedTuple):
    """Result of :func:`fit_fourier`: ``a`` (A_0..A_N, Pa), ``b`` (B_1..B_N, Pa),
    ``error`` (:class:`FitError`) and the samples actually used."""

    a: np.ndarray
    b: np.ndarray
    error: FitError
    theta_deg: np.ndarray
    p_pa: np.ndarray


def read_trace(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(crank angle in deg, absolute pressure in Pa) of a trace CSV, validated.

    Lines starting with ``#`` are comments; columns other than the angle and the
    pressure are ignored. Raises :class:`~mountopt.errors.MountoptInputError` (one
    line, starting ``trace PATH:``) for a missing, unreadable or non-UTF-8 file, a bad
    header, non-numeric, empty or non-finite entries, and for the checks of
    :func:`check_trace`.
    """
    path = Path(path)
    where = f"trace {path}"
    text = read_text_file(path, where, MountoptInputError)
    lines = [(i + 1, line) for i, line in enumerate(text.splitlines())
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise MountoptInputError(f"{where}: empty (needs a header row and samples)")
    header_line, header_text = lines[0]
    header = [h.strip() for h in next(csv.reader([header_text]))]
    i_angle, i_p, scale = _columns(header, where)
    theta, p = [], []
    for lineno, line in lines[1:]:
        row = next(csv.reader([line]))
        values = []
        for i, name in ((i_angle, header[i_angle]), (i_p, header[i_p])):
            cell = row[i].strip() if i < len(row) else ""
            if not cell:
                raise MountoptInputError(f"{where}: line {lineno}: empty {name}")
            values.append(finite_cell(cell, f"{where}: line {lineno}: {name}"))
        theta.append(values[0])
        p.append(values[1] * scale)
    if not theta:
        raise MountoptInputError(f"{where}: no samples below the header (line {header_line})")
    theta_deg, p_pa = np.array(theta), np.array(p)
    try:
        check_trace(theta_deg, p_pa)
    except MountoptInputError as err:
        raise MountoptInputError(f"{where}: {err}") from None
    return theta_deg, p_pa


def _columns(header: list[str], where: str) -> tuple[int, int, float]:
    """Indices of the angle and pressure columns and the pressure unit's factor."""
    if ANGLE_COLUMN not in header:
        other = [h for h in header if h.startswith("crank_angle")]
        hint = (f" (found {other[0]!r}: angles must be in degrees)" if other else "")
        raise MountoptInputError(f"{where}: no column {ANGLE_COLUMN!r} in the header "
                         f"{header}{hint}")
    if header.count(ANGLE_COLUMN) > 1:
        raise MountoptInputError(f"{where}: column {ANGLE_COLUMN!r} appears twice")
    allowed = ", ".join(PRESSURE_UNITS)
    pcols = [i for i, h in enumerate(header) if h.startswith(PRESSURE_PREFIX)]
    if not pcols:
        raise MountoptInputError(f"{where}: no pressure column in the header {header}: needs one "
                         f"'pressure_<unit>' column, unit one of {allowed}")
    if len(pcols) > 1:
        raise MountoptInputError(f"{where}: {len(pcols)} pressure columns "
                         f"{[header[i] for i in pcols]}: give exactly one")
    name = header[pcols[0]]
    unit = name.removeprefix(PRESSURE_PREFIX)
    if unit not in PRESSURE_UNITS:
        raise MountoptInputError(f"{where}: pressure column {name!r}: unknown unit {unit!r}; "
                         f"allowed: {allowed} (case as written)")
    return header.index(ANGLE_COLUMN), pcols[0], PRESSURE_UNITS[unit]


def check_trace(theta_deg: np.ndarray, p_pa: np.ndarray) -> None:
    """Raise :class:`MountoptInputError` unless the samples are one cycle of absolute
    pressure.

    Checks, in this order: equal lengths and at least two samples, finite values,
    strictly increasing angle, pressure > 0 (absolute), span ``last - first`` at
    most ``720 + SPAN_TOL_DEG`` and at least ``720 - h - SPAN_TOL_DEG`` with ``h`` the
    largest spacing between consecutive samples (the gap that closes the cycle may
    not be wider than the widest gap inside the trace).
    """
    theta_deg = np.asarray(theta_deg, float)
    p_pa = np.asarray(p_pa, float)
    if theta_deg.ndim != 1 or theta_deg.shape != p_pa.shape:
        raise MountoptInputError(f"angle and pressure: {theta_deg.shape} and {p_pa.shape} samples: "
                         "must be two 1-D arrays of equal length")
    if theta_deg.size < 2:
        raise MountoptInputError(f"{theta_deg.size} sample(s): a trace needs samples over a "
                         "full cycle")
    for name, v in (("crank angle", theta_deg), ("pressure", p_pa)):
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise MountoptInputError(f"{name} at sample {bad[0] + 1} is {v[bad[0]]}: must be a "
                             "finite number")
    step = np.diff(theta_deg)
    if np.any(step <= 0):
        i = int(np.flatnonzero(step <= 0)[0])
        raise MountoptInputError(f"crank angle not strictly increasing: sample {i + 2} "
                         f"({theta_deg[i + 1]:g} deg) follows {theta_deg[i]:g} deg")
    if np.any(p_pa <= 0):
        i = int(np.flatnonzero(p_pa <= 0)[0])
        raise MountoptInputError(f"pressure at {theta_deg[i]:g} deg is {p_pa[i]:g} Pa: must be "
                         "> 0 (absolute pressure; add the ambient pressure to a gauge "
                         "trace)")
    span = theta_deg[-1] - theta_deg[0]
    if span > CYCLE_DEG + SPAN_TOL_DEG:
        raise MountoptInputError(f"crank angle spans {span:g} deg ({theta_deg[0]:g} to "
                         f"{theta_deg[-1]:g}): more than one cycle of 720 deg")
    h = float(step.max())
    if span < CYCLE_DEG - h - SPAN_TOL_DEG:
        raise MountoptInputError(f"crank angle spans only {span:g} deg ({theta_deg[0]:g} to "
                         f"{theta_deg[-1]:g}): a full cycle needs at least 720 deg minus "
                         f"one sample spacing ({CYCLE_DEG - h:g} deg)")


def one_cycle(theta_deg: np.ndarray, p_pa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The samples of one cycle, each angle once: a last sample at ``first + 720``
    (within SPAN_TOL_DEG) repeats the first one's crank position and is dropped."""
    if theta_deg[-1] - theta_deg[0] >= CYCLE_DEG - SPAN_TOL_DEG:
        return theta_deg[:-1], p_pa[:-1]
    return theta_deg, p_pa


def basis(theta_deg: np.ndarray, harmonics: int) -> np.ndarray:
    """Least-squares matrix: columns 1/2, cos(k th/2) (k=1..N), sin(k th/2) (k=1..N)."""
    th = np.radians(np.asarray(theta_deg, float))
    k = np.arange(1, harmonics + 1)
    arg = np.outer(th / 2, k)
    return np.hstack([np.full((th.size, 1), 0.5), np.cos(arg), np.sin(arg)])


def fit_fourier(theta_deg: np.ndarray, p_pa: np.ndarray,
                harmonics: int = DEFAULT_HARMONICS) -> FourierFit:
    """Least-squares fit of the 4 pi-periodic pressure series to a trace.

    Parameters
    ----------
    theta_deg
        Crank angles (deg), strictly increasing, one cycle (see :func:`check_trace`);
        theta = 0 is the firing TDC of cylinder 1 (the series' origin).
    p_pa
        Absolute pressure (Pa) at those angles.
    harmonics
        N: the fit has 2N + 1 coefficients A_0..A_N, B_1..B_N and needs more samples
        than that (after dropping a repeated end point) and no gap between
        neighbouring samples, including the one that closes the cycle, of 360/N deg
        or more (the N-th harmonic's half period).

    Returns
    -------
    FourierFit
        ``a`` (A_0..A_N) and ``b`` (B_1..B_N) in Pa, ``error`` (:class:`FitError` at
        the samples), and the samples used. ``a, b, error, *_ = fit_fourier(...)``.
    """
    if isinstance(harmonics, bool) or not isinstance(harmonics, int | np.integer) or (
            harmonics < 1):
        raise MountoptInputError(f"harmonics = {harmonics!r}: must be a whole number >= 1")
    theta_deg = np.asarray(theta_deg, float)
    p_pa = np.asarray(p_pa, float)
    check_trace(theta_deg, p_pa)
    th, p = one_cycle(theta_deg, p_pa)
    n_coef = 2 * harmonics + 1
    if th.size <= n_coef:
        raise MountoptInputError(f"{th.size} samples in the cycle: too few for {harmonics} "
                         f"harmonics, which need more than 2N+1 = {n_coef}")
    gaps = np.append(np.diff(th), th[0] + CYCLE_DEG - th[-1])
    limit = 360.0 / harmonics
    if gaps.max() >= limit:
        i = int(np.argmax(gaps))
        raise MountoptInputError(f"gap of {gaps[i]:g} deg between samples after {th[i]:g} deg: "
                         f"too wide for {harmonics} harmonics, which need gaps < 360/N = "
                         f"{limit:g} deg")
    A = basis(th, harmonics)
    coef, _, rank, sv = np.linalg.lstsq(A, p, rcond=None)
    if rank < n_coef or sv[-1] < 1e-8 * sv[0]:
        raise MountoptInputError(f"the samples do not determine {harmonics} harmonics (least-"
                         f"squares matrix of rank {rank} of {n_coef}, condition "
                         f"{sv[0] / max(sv[-1], 1e-300):.3g}); use fewer harmonics")
    a = coef[:harmonics + 1]
    b = coef[harmonics + 1:]
    return FourierFit(a, b, fit_error(th, p, a, b), th, p)


def fit_error(theta_deg: np.ndarray, p_pa: np.ndarray, a: np.ndarray, b: np.ndarray
              ) -> FitError:
    """Error of the series (a, b) (Pa) against samples, evaluated with the model's own
    :func:`~mountopt.model.gas.gas_pressure`."""
    r = gas_pressure(np.radians(np.asarray(theta_deg, float)), a, b) - p_pa
    i = int(np.argmax(np.abs(r)))
    return FitError(rms_pa=float(np.sqrt(np.mean(r**2))), max_abs_pa=float(abs(r[i])),
                    peak_pa=float(np.max(p_pa)), worst_angle_deg=float(theta_deg[i]))


def engine_with_fit(engine, a: np.ndarray, b: np.ndarray, note: str = ""):
    """A copy of ``engine`` with its ``[gas]`` replaced by (a, b) (Pa) inline in kPa."""
    values = {"gas.file": None, "gas.unit": "kPa", "gas.a": [float(v) for v in a / 1e3],
              "gas.b": [float(v) for v in b / 1e3], "gas.traces": None}
    if note:
        desc = engine.engine.description
        values["engine.description"] = f"{desc}; {note}" if desc else note
    return engine.with_values(values)


def engine_with_traces(engine, traces, note: str = ""):
    """A copy of ``engine`` with its ``[gas]`` replaced by a table of traces.

    ``traces``: ``(speed_rpm, load, a, b)`` per trace, ``a``/``b`` in Pa, written inline
    in kPa as ``[[gas.traces]]``; they must form a full (speed x load) grid (else an
    :class:`~mountopt.description.engine.EngineError` naming the trace). ``gas.load`` keeps the
    base engine's value.
    """
    table = [{"speed_rpm": float(speed), "load": float(load),
              "a": [float(v) for v in np.asarray(a) / 1e3],
              "b": [float(v) for v in np.asarray(b) / 1e3]}
             for speed, load, a, b in traces]
    values = {"gas.file": None, "gas.a": None, "gas.b": None, "gas.unit": "kPa",
              "gas.traces": table}
    if note:
        desc = engine.engine.description
        values["engine.description"] = f"{desc}; {note}" if desc else note
    return engine.with_values(values)
