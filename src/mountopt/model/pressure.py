"""The cylinder pressure as the engine description gives it, as numbers: the series'
units and plausible size, the CSV files of coefficients, and the (speed x load) grid
of traces with its interpolation weights. :class:`mountopt.model.gas.GasTable` builds
the model's expressions from the grid; the crank-train kind's ``[gas]`` schema
(:mod:`mountopt.model.kinds.crank_train`) checks with :func:`check_series` and
:func:`check_magnitude`."""

from __future__ import annotations

import csv
import math
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from mountopt.description.files import read_text_file
from mountopt.errors import EngineError

if TYPE_CHECKING:
    from mountopt.description.engine import Engine

GAS_SCALE = {"Pa": 1.0, "kPa": 1e3, "bar": 1e5}
#: Plausible largest absolute value of a pressure coefficient (Pa): 10 000 bar.
GAS_COEFFICIENT_MAX_PA = 1e9



def check_series(where: str, file: str | None, a: list | None, b: list | None) -> None:
    """``file`` xor inline ``a``/``b``, with len(b) = len(a) - 1 (``where``: key prefix)."""
    if (file is None) == (a is None):
        raise ValueError(f"{where}: give either {where}.file or the inline {where}.a "
                         f"and {where}.b")
    if a is not None and (b is None or len(b) != len(a) - 1 or len(a) < 2):
        raise ValueError(
            f"{where}.b has {0 if b is None else len(b)} values: must have "
            f"len({where}.a) - 1 = {len(a) - 1} (A_0..A_n and B_1..B_n)"
        )


def check_magnitude(where: str, a: list | None, b: list | None, unit: str) -> None:
    """Every coefficient within the plausible GAS_COEFFICIENT_MAX_PA (raises ValueError
    naming ``<where>.a[i]``)."""
    limit = GAS_COEFFICIENT_MAX_PA / GAS_SCALE[unit]
    for part, values in (("a", a), ("b", b)):
        for i, v in enumerate(values or []):
            if abs(v) > limit:
                raise ValueError(
                    f"{where}.{part}[{i}] = {v!r}: must be within +/- {limit:g} {unit} "
                    f"(plausible pressure coefficients, {GAS_COEFFICIENT_MAX_PA:g} Pa)")


class GasGrid(NamedTuple):
    """Pressure series (Pa, absolute) on a full grid of crank speeds and loads: plain
    data, from which the model builds its :class:`mountopt.model.gas.GasTable`.

    ``speeds_rpm`` (m,) and ``loads`` (n,) strictly increasing; ``a`` (m, n, N+1) holds
    A_0..A_N and ``b`` (m, n, N) B_1..B_N of the trace at (speed i, load j), series
    with fewer harmonics padded with zeros. The single ``[gas]`` series is a 1 x 1
    grid at (``operation.speed_rpm``, ``gas.load``), used at every speed and load.
    """

    speeds_rpm: np.ndarray
    loads: np.ndarray
    a: np.ndarray
    b: np.ndarray

# -- the series of an engine ---------------------------------------------------------
def gas_coefficients(engine: Engine) -> tuple[np.ndarray, np.ndarray]:
    """(A_0..A_n, B_1..B_n) of the pressure series in **Pa** (absolute).

    With ``gas.traces``: the series interpolated (bilinearly, held at the nearest
    trace outside the grid, as the model does) at ``operation.speed_rpm`` and
    ``gas.load``: the steady pressure at the default operating point; the model
    itself interpolates at the instantaneous crank speed (:func:`gas_grid`).
    """
    if engine.gas.traces is None:
        scale = GAS_SCALE[engine.gas.unit]
        if engine.gas.a is not None:
            a, b = np.asarray(engine.gas.a, float), np.asarray(engine.gas.b, float)
        else:
            a, b = _read_gas_csv(engine.gas.file, engine.source_dir, unit=engine.gas.unit)
        return a * scale, b * scale
    grid = gas_grid(engine)
    ws = _hat(engine.operation.speed_rpm, grid.speeds_rpm)
    wl = _hat(engine.gas.load, grid.loads)
    return (np.einsum("i,j,ijk->k", ws, wl, grid.a),
            np.einsum("i,j,ijk->k", ws, wl, grid.b))

def gas_traces(engine: Engine) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
    """``(speed_rpm, load, a, b)`` of each of ``gas.traces`` (Pa), in file order."""
    scale = GAS_SCALE[engine.gas.unit]
    out = []
    for i, tr in enumerate(engine.gas.traces or []):
        if tr.a is not None:
            a, b = np.asarray(tr.a, float), np.asarray(tr.b, float)
        else:
            a, b = _read_gas_csv(tr.file, engine.source_dir, f"gas.traces[{i}].file",
                                 engine.gas.unit)
        out.append((tr.speed_rpm, tr.load, a * scale, b * scale))
    return out

def gas_grid(engine: Engine) -> GasGrid:
    """The pressure series on its (speed, load) grid (Pa), 1 x 1 for the single
    series; the model's ``GasTable.from_engine`` builds on it.

    Traces with fewer harmonics than the longest one are padded with zeros.
    """
    if engine.gas.traces is None:
        a, b = gas_coefficients(engine)
        return GasGrid(np.array([engine.operation.speed_rpm]), np.array([engine.gas.load]),
                       a[None, None, :], b[None, None, :])
    traces = gas_traces(engine)
    speeds = sorted({t[0] for t in traces})
    loads = sorted({t[1] for t in traces})
    n = max(len(t[2]) for t in traces)
    a = np.zeros((len(speeds), len(loads), n))
    b = np.zeros((len(speeds), len(loads), n - 1))
    for s, v, ta, tb in traces:
        i, j = speeds.index(s), loads.index(v)
        a[i, j, :len(ta)] = ta
        b[i, j, :len(tb)] = tb
    return GasGrid(np.array(speeds), np.array(loads), a, b)


def _hat(x: float, nodes: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation weights of ``x`` on ``nodes``, clamped at the ends
    (the weights of each node's hat function; ``[1]`` for a single node)."""
    eye = np.eye(len(nodes))
    return np.array([np.interp(x, nodes, eye[i]) for i in range(len(nodes))])

def _read_gas_csv(name: str, source_dir: str | None, key: str = "gas.file",
                  unit: str = "kPa") -> tuple[np.ndarray, np.ndarray]:
    path = Path(name)
    if not path.is_absolute() and source_dir is not None:
        path = Path(source_dir) / path
    where = f"{key} = {name!r}"
    if not path.exists() and not path.is_symlink():
        builtin = resources.files("mountopt.data") / Path(name).name
        if not builtin.is_file():
            raise EngineError(f"{where}: file not found")
        text = builtin.read_text()
    else:
        text = read_text_file(path, where)
    rows = list(csv.DictReader(text.splitlines()))
    need = {"k", "A_k", "B_k"}
    if not rows or not need <= set(rows[0]):
        have = sorted(str(h) for h in rows[0]) if rows else []
        raise EngineError(f"{where}: columns {have}: must have columns k, A_k, B_k")
    try:
        k = [int(r["k"]) for r in rows]
        a = [float(r["A_k"]) for r in rows]
        b = [float(r["B_k"]) if (r["B_k"] or "").strip() else 0.0 for r in rows]
    except (ValueError, TypeError) as err:
        raise EngineError(f"{where}: non-numeric or missing entry ({err})") from None
    if k != list(range(len(k))):
        raise EngineError(f"{where}: column k must run 0, 1, 2, ... in order")
    if not all(math.isfinite(v) for v in a + b):
        raise EngineError(f"{where}: coefficients must be finite numbers")
    try:
        check_magnitude(key, a, b[1:], unit)
    except ValueError as err:
        raise EngineError(f"{where}: {err}") from None
    return np.array(a), np.array(b[1:])


def trace_range_warning(engine, speeds_rpm) -> str | None:
    """One line if an operating speed (r/min) or ``gas.load`` lies outside the range
    of the engine's ``gas.traces`` (the pressure is then held at the nearest trace);
    ``None`` if all lie inside, or for an engine with one series (no range).

    The crank-train kind's speed warning (``speed_warnings``): CLI commands print it as
    ``mountopt: warning: <text>`` on stderr (:func:`mountopt.cli.common.warn_at_speeds`).
    """
    if engine.gas.traces is None:
        return None
    speeds = sorted({t.speed_rpm for t in engine.gas.traces})
    loads = sorted({t.load for t in engine.gas.traces})
    lo, hi = speeds[0], speeds[-1]
    outside = [float(s) for s in np.atleast_1d(np.asarray(speeds_rpm, float))
               if s < lo or s > hi]
    parts = []
    if outside:
        listed = ", ".join(f"{s:g}" for s in outside[:5]) + (", ..." if len(outside) > 5
                                                             else "")
        span = f"{lo:g} r/min" if lo == hi else f"{lo:g} .. {hi:g} r/min"
        parts.append(f"speed {listed} r/min outside the pressure traces' {span}")
    load = engine.gas.load
    if load < loads[0] or load > loads[-1]:
        span = f"{loads[0]:g}" if loads[0] == loads[-1] else f"{loads[0]:g} .. {loads[-1]:g}"
        parts.append(f"gas.load = {load:g} outside the traces' loads {span}")
    if not parts:
        return None
    return "; ".join(parts) + ": the cylinder pressure is held at the nearest trace"
