"""The sweep plan: which points, in which chunks, with which inputs.

A plan is pure data, fixed before any solve: the engine (as self-contained TOML
text), the varied engine keys, the list of points (one row of input values and a
speed each) and the *chunks*. A chunk is a short run of neighbouring points solved
in order, each warm-started from the previous converged one; chunks are the unit of
parallel work. Because the chunks depend only on the plan, a serial run, ``--jobs N``
and a Dask cluster solve exactly the same sequences and give identical tables.

Point order (the ``point`` column): speed is the outermost dimension, then the
``--vary`` keys in the order given, the last one fastest (row-major, like
:func:`itertools.product`). Grid chunks are the lines of the grid along that fastest
key (along the speed when nothing is varied), split into pieces of at most
:data:`MAX_CHUNK` points. A Latin hypercube sample is ordered, at each speed, along a
greedy nearest-neighbour path through the sample, then cut into pieces the same way.

Size: a plan of more than :data:`MAX_POINTS` points is refused (a typo such as
``--speed-rpm 800:5000:1000000`` would otherwise run for days) unless
``allow_large=True`` (``--allow-large``), which allows up to
:data:`HARD_MAX_POINTS`. The count is checked before any value is made.
"""

from __future__ import annotations

import hashlib
import json
import math
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mountopt.description.engine import Engine, EngineError, engine_to_toml, load_engine
from mountopt.description.sections import parse_key, sections
from mountopt.errors import MountoptInputError
from mountopt.infra.grids import parse_values
from mountopt.solvers.periodic.collocation import (
    DEFAULT_DEGREE,
    DEFAULT_INTERVALS,
    DEFAULT_SAMPLES_PER_INTERVAL,
    DEFAULT_SCHEME,
)

#: Longest chunk (points solved in sequence by one worker).
MAX_CHUNK = 25
#: Largest plan without ``allow_large`` (``--allow-large``): about 25 min on 2 cores
#: with the JIT (benchmarks/sweep.py: ~65 points/s with --jobs 2), hours without.
MAX_POINTS = 100_000
#: Largest plan at all: its sidecar (every point's values) is ~0.5 GB here.
HARD_MAX_POINTS = 10_000_000
#: Columns before the metric columns, after the input columns.
STATUS_COLUMNS = ("converged", "message", "iterations", "solve_time_s")
#: Plan format version, stored in the sidecar ``<out>.plan.json``.
PLAN_FORMAT = "mountopt-sweep/1"
#: Collocation settings every sweep uses (part of the plan hash).
SOLVER_SETTINGS = {"method": "collocation", "n_intervals": DEFAULT_INTERVALS,
                   "degree": DEFAULT_DEGREE, "scheme": DEFAULT_SCHEME, "tol": 1e-10,
                   "samples_per_interval": DEFAULT_SAMPLES_PER_INTERVAL}


@dataclass
class SweepPlan:
    """Everything that fixes a sweep's table, before any solve.

    Attributes
    ----------
    engine
        The base engine, rebuilt from ``engine_toml`` (gas coefficients inline), so
        workers on other machines need no files.
    engine_toml
        Self-contained TOML text of the base engine (also the workers' cache key).
    keys
        Varied engine keys (input columns, in order).
    values
        (n_points, len(keys)) input values of every point.
    speeds_rpm
        (n_points,) mean crank speed of every point, r/min.
    chunks
        Point indices of each chunk, in solve order; together every point once.
    sample
        ``"grid"`` or ``"lhs:N:seed"``.
    spectra
        Whether the engine-order spectra are metric columns too.
    """

    engine: Engine
    engine_toml: str
    keys: list[str]
    values: np.ndarray
    speeds_rpm: np.ndarray
    chunks: list[list[int]]
    sample: str = "grid"
    spectra: bool = False
    log_keys: list[str] = field(default_factory=list)

    @property
    def n_points(self) -> int:
        return len(self.speeds_rpm)

    @property
    def input_columns(self) -> list[str]:
        return [*self.keys, "speed_rpm"]

    @property
    def columns(self) -> list[str]:
        """Every column of the table, in order."""
        return ["point", *self.input_columns, *STATUS_COLUMNS,
                *metric_columns(self.engine, self.spectra)]

    def inputs(self, point: int) -> dict[str, float]:
        """``{engine key: value, "speed_rpm": value}`` of one point."""
        row = {k: float(v) for k, v in zip(self.keys, self.values[point], strict=True)}
        row["speed_rpm"] = float(self.speeds_rpm[point])
        return row

    def describe(self) -> dict[str, Any]:
        """The plan as JSON-able data (what the sidecar stores and the hash covers)."""
        return {
            "format": PLAN_FORMAT,
            "engine_toml": self.engine_toml,
            "keys": self.keys,
            "log_keys": self.log_keys,
            "sample": self.sample,
            "spectra": self.spectra,
            "solver": SOLVER_SETTINGS,
            "model_code": model_code_hash(),
            "columns": self.columns,
            "values": [[float(v) for v in row] for row in self.values],
            "speeds_rpm": [float(v) for v in self.speeds_rpm],
            "chunks": self.chunks,
        }

    def part_hashes(self) -> dict[str, str]:
        """A hash of each part of the plan (to say *what* differs on a resume)."""
        d = self.describe()
        parts = {"engine": d["engine_toml"], "inputs": [d["keys"], d["values"]],
                 "speeds": d["speeds_rpm"], "sampling": [d["sample"], d["chunks"]],
                 "columns": [d["columns"], d["spectra"]],
                 "solver": [d["solver"], d["format"]], "model code": d["model_code"]}
        return {k: _hash(v) for k, v in parts.items()}

    def plan_hash(self) -> str:
        return _hash(self.part_hashes())


def model_code_hash() -> str:
    """Hash of the source of everything that computes a row (model, periodic solvers,
    metrics): a table written by other code is not resumed as if it were this one's
    (its rows would silently stay the old numbers)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for sub in ("model", "periodic", "metrics"):
        for path in sorted((root / sub).rglob("*.py")):
            h.update(path.relative_to(root).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _hash(obj: Any) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# -- keys -------------------------------------------------------------------------------
def sweepable_keys(engine: Engine | None = None) -> list[str]:
    """Engine keys of every numeric (float) value a sweep can vary, in file order.

    Includes optional values (``mounts.k_b``) even when the engine leaves them unset,
    and ``engine``'s own numeric keys (a spatial engine's ``mount.<name>.k_u``, ...);
    ``operation.speed_rpm`` is excluded: the speed is its own dimension.
    """
    keys = []
    for sec in sections().values():
        if sec.table or (engine is not None and getattr(engine, sec.name) is None):
            continue  # entries of [[tables]] come with the engine's own keys
        for name, fld in sec.schema.model_fields.items():
            if fld.annotation in (float, float | None):
                keys.append(f"{sec.name}.{name}")
    if engine is not None:
        keys += [k for k in engine.numeric_keys() if k not in keys]
    keys.remove("operation.speed_rpm")
    return keys


def check_key(key: str, option: str = "--vary", engine: Engine | None = None) -> str:
    """``key`` if a sweep of ``engine`` can vary it, else a one-line
    :class:`EngineError`."""
    allowed = sweepable_keys(engine)
    if key in allowed:
        return key
    listing = "numeric keys: " + ", ".join(allowed)
    if key == "operation.speed_rpm":
        raise EngineError(f"{option} {key}: the speed is its own dimension; use "
                          "--speed-rpm (speeds_rpm= in Python)")
    try:
        parse_key(key)
    except EngineError:
        pass
    else:
        raise EngineError(f"{option} {key}: not a numeric engine value (sweeps vary "
                          f"real numbers); {listing}")
    raise EngineError(f"{option} {key}: unknown engine key; {listing}")


# -- building a plan -----------------------------------------------------------------------
def parse_sample(text: str | None, seed: int | None) -> tuple[str, int, int] | None:
    """``--sample`` text (``full`` or ``lhs:N``) as ``None`` or ``("lhs", N, seed)``."""
    if text is None or text.strip() in ("", "full", "grid"):
        if seed is not None:
            raise MountoptInputError("--seed: only with --sample lhs:N")
        return None
    kind, _, count = text.strip().partition(":")
    if kind != "lhs":
        raise MountoptInputError(f"--sample = {text!r}: must be 'full' or 'lhs:N', e.g. lhs:200")
    try:
        n = int(count)
    except ValueError:
        raise MountoptInputError(f"--sample = {text!r}: N must be a whole number >= 1, "
                         "e.g. lhs:200") from None
    if n < 1:
        raise MountoptInputError(f"--sample = {text!r}: N must be >= 1")
    return ("lhs", n, 0 if seed is None else int(seed))


def make_plan(engine: Engine, vary: Mapping[str, Sequence[float] | np.ndarray | str],
              speeds_rpm: Sequence[float] | np.ndarray | None = None,
              sample: tuple[str, int, int] | None = None,
              log: Sequence[str] = (), spectra: bool = False,
              allow_large: bool = False, progress: bool = False) -> SweepPlan:
    """Validate a sweep and fix its points and chunks.

    Parameters
    ----------
    engine
        Base engine; every point is this engine with the point's values applied.
    vary
        ``{engine key: values}``; values are a sequence of numbers or a grid text
        (``"1e5:1e6:19"``, ``"1e5,2e5"``, parsed with :func:`mountopt.infra.grids.parse_values`).
        With ``sample`` the values only give each key's range (min to max).
    speeds_rpm
        Mean crank speeds, r/min (default ``operation.speed_rpm``); a full-factorial
        extra dimension, also with a Latin hypercube sample.
    sample
        ``None`` (full factorial), ``("lhs", n, seed)``, or ``("points", label)``: the
        points themselves, ``vary`` giving each key one value per point (a tolerance
        study's sample, :mod:`mountopt.runs.robust`; ``label`` names the sample in the plan).
    log
        Keys whose grid text is logarithmic (and sampled log-uniformly with ``lhs``).
    spectra
        Add the engine-order spectra to the metric columns.
    allow_large
        Allow up to :data:`HARD_MAX_POINTS` points instead of :data:`MAX_POINTS`.
    progress
        Show a progress bar while a large plan's values are checked (about 0.4 ms
        per distinct value or combination).

    Raises
    ------
    MountoptInputError
        One line naming the key or option: unknown or non-numeric key, bad grid, too
        many points, or a value (combination) the engine rejects, e.g. a negative
        stiffness (:class:`~mountopt.description.engine.EngineError`).
    """
    limit = point_limit(allow_large)
    over = limit_hint(allow_large)
    log = list(log)
    for key in log:
        check_key(key, "--log", engine)
        if key not in vary:
            raise MountoptInputError(f"--log {key}: not one of the --vary keys")
    keys, grids = [], []
    for key, spec in vary.items():
        check_key(key, engine=engine)
        if isinstance(spec, str):
            vals = parse_values(spec, f"--vary {key}", log=key in log, max_count=limit,
                                over=over)
        else:
            vals = np.asarray(spec, dtype=float).ravel()
            if vals.size == 0:
                raise MountoptInputError(f"--vary {key}: no values")
            if not np.all(np.isfinite(vals)):
                raise MountoptInputError(f"--vary {key}: every value must be a finite number")
        keys.append(key)
        grids.append(vals)
    if speeds_rpm is None:
        speeds = np.array([float(engine.operation.speed_rpm)])
    elif isinstance(speeds_rpm, str):
        speeds = parse_values(speeds_rpm, "--speed-rpm", positive=True, max_count=limit,
                              over=over)
    else:
        speeds = np.asarray(speeds_rpm, dtype=float).ravel()
    if speeds.size == 0 or not np.all(np.isfinite(speeds)) or np.any(speeds <= 0):
        raise MountoptInputError("--speed-rpm: every speed must be a finite number > 0 r/min")
    explicit = isinstance(sample, (tuple, list)) and len(sample) == 2 and sample[0] == "points"
    n_inner = math.prod(len(g) for g in grids) if sample is None else (
        len(grids[0]) if explicit and grids else
        sample[1] if isinstance(sample, (tuple, list)) and len(sample) == 3
        and isinstance(sample[1], (int, np.integer)) else 1)
    check_size(n_inner * len(speeds), allow_large, [len(g) for g in grids], len(speeds),
               sample is not None)
    base = _self_contained(engine, keys, grids)
    if sample is None:
        inner, inner_chunks = _full_factorial(grids)
        sample_text = "grid"
    elif explicit:
        if not keys or len({len(g) for g in grids}) != 1:
            raise MountoptInputError("sample points: one value per point for every key")
        inner = np.column_stack(grids)
        span = np.ptp(inner, axis=0)
        unit = (inner - inner.min(axis=0)) / np.where(span > 0, span, 1.0)
        inner_chunks = _split(_nearest_neighbour_path(unit))
        sample_text = str(sample[1])
    else:
        if not (isinstance(sample, (tuple, list)) and len(sample) == 3
                and sample[0] == "lhs" and isinstance(sample[1], (int, np.integer))
                and sample[1] >= 1 and isinstance(sample[2], (int, np.integer))):
            raise MountoptInputError(f"sample = {sample!r}: must be None or ('lhs', N, seed) "
                             "with whole numbers N >= 1 and seed")
        kind, n, seed = sample
        if not keys:
            raise MountoptInputError("--sample lhs: needs at least one --vary key")
        inner, inner_chunks = _latin_hypercube(grids, [k in log for k in keys], n, seed)
        sample_text = f"lhs:{n}:{seed}"
    _validate_points(base, keys, inner, progress)
    m = len(inner)
    values = np.tile(inner, (len(speeds), 1))
    point_speeds = np.repeat(speeds, m)
    if keys:
        chunks = [[s * m + i for i in c] for s in range(len(speeds)) for c in inner_chunks]
    else:  # nothing varied: one continuation along the speeds
        chunks = _split(list(range(len(speeds))))
    return SweepPlan(engine=base, engine_toml=engine_to_toml(base), keys=keys,
                     values=values, speeds_rpm=point_speeds, chunks=chunks,
                     sample=sample_text, spectra=bool(spectra), log_keys=log)


def point_limit(allow_large: bool = False) -> int:
    """Most points a plan may have (:data:`MAX_POINTS`, or with ``allow_large``
    :data:`HARD_MAX_POINTS`)."""
    return HARD_MAX_POINTS if allow_large else MAX_POINTS


def limit_hint(allow_large: bool) -> str:
    """What to do about a plan over :func:`point_limit` (appended to the message)."""
    return ("; split the sweep" if allow_large else
            " (the limit of a sweep; --allow-large goes past it, to "
            f"{HARD_MAX_POINTS:,} points)")


def check_size(n_points: int, allow_large: bool = False, grid: Sequence[int] = (),
               n_speeds: int = 1, sampled: bool = False) -> None:
    """Refuse a plan of more than :func:`point_limit` points, naming its factors."""
    limit = point_limit(allow_large)
    if n_points <= limit:
        return
    dims = (["lhs sample"] if sampled else [str(n) for n in grid]) + (
        [f"{n_speeds} speeds"] if n_speeds > 1 else [])
    raise MountoptInputError(
        f"sweep of {n_points:,} points ({' x '.join(dims) or '1'}) is more than "
        f"{limit:,}{limit_hint(allow_large)}")


def _self_contained(engine: Engine, keys: list[str], grids: list[np.ndarray]) -> Engine:
    """The engine re-read from its exported TOML (gas inline, no files needed).

    An optional key the engine leaves unset (``mounts.k_b``) is set to its first
    value so that the model has it as a parameter.
    """
    unset = {k: float(g[0]) for k, g in zip(keys, grids, strict=True)
             if engine.get(k) is None}
    if unset:
        engine = engine.with_values(unset)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "engine.toml"
        path.write_text(engine_to_toml(engine))
        return load_engine(path)


#: Checks of plan values before a progress bar is worth showing.
_CHECKS_SHOWN = 2000


def _validate_points(base: Engine, keys: list[str], inner: np.ndarray,
                     progress: bool = False) -> None:
    """Apply every point's values to the engine, so bad values fail before any solve."""
    from mountopt.infra.progress import progress_bar

    singles = [np.unique(inner[:, j]) for j in range(len(keys))]
    combos = np.unique(inner, axis=0) if len(keys) > 1 else np.zeros((0, len(keys)))
    n_checks = sum(len(u) for u in singles) + len(combos)
    with progress_bar(n_checks, "sweep: checking values", unit="value",
                      enabled=progress and n_checks >= _CHECKS_SHOWN) as bar:
        for key, values in zip(keys, singles, strict=True):  # each key alone first:
            for v in values:                                 # the clearest message
                try:
                    base.with_values({key: float(v)})
                except EngineError as err:
                    raise EngineError(f"--vary {key}: {err}") from None
                bar.update()
        for row in combos:
            point = {k: float(v) for k, v in zip(keys, row, strict=True)}
            try:
                base.with_values(point)
            except EngineError as err:
                where = ", ".join(f"{k}={v:.6g}" for k, v in point.items())
                raise EngineError(f"--vary: the point {where}: {err}") from None
            bar.update()


def _split(line: list[int]) -> list[list[int]]:
    """A line of points cut into near-equal chunks of at most MAX_CHUNK."""
    pieces = max(1, math.ceil(len(line) / MAX_CHUNK))
    return [list(map(int, c)) for c in np.array_split(np.array(line, int), pieces)]


def _full_factorial(grids: list[np.ndarray]) -> tuple[np.ndarray, list[list[int]]]:
    if not grids:
        return np.zeros((1, 0)), [[0]]
    shape = [len(g) for g in grids]
    idx = np.indices(shape).reshape(len(shape), -1).T  # row-major, last fastest
    values = np.column_stack([g[idx[:, j]] for j, g in enumerate(grids)])
    n_line = shape[-1]
    chunks = []
    for start in range(0, len(values), n_line):
        chunks.extend(_split(list(range(start, start + n_line))))
    return values, chunks


def _latin_hypercube(grids: list[np.ndarray], logs: list[bool], n: int, seed: int
                     ) -> tuple[np.ndarray, list[list[int]]]:
    """``n`` points in the box spanned by each grid's min and max (log-uniform if log)."""
    rng = np.random.default_rng(seed)
    d = len(grids)
    unit = np.empty((n, d))
    for j in range(d):
        unit[:, j] = (rng.permutation(n) + rng.random(n)) / n
    values = np.empty((n, d))
    for j, (g, lg) in enumerate(zip(grids, logs, strict=True)):
        lo, hi = float(np.min(g)), float(np.max(g))
        if lg and lo <= 0:
            raise MountoptInputError(f"--log: a log-uniform sample needs values > 0, got {lo:g}")
        if lg:
            values[:, j] = np.exp(np.log(lo) + unit[:, j] * (np.log(hi) - np.log(lo)))
        else:
            values[:, j] = lo + unit[:, j] * (hi - lo)
    return values, _split(_nearest_neighbour_path(unit))


def _nearest_neighbour_path(unit: np.ndarray) -> list[int]:
    """Greedy tour from point 0, always to the nearest unvisited point (unit cube)."""
    n = len(unit)
    left = np.ones(n, bool)
    order = [0]
    left[0] = False
    for _ in range(n - 1):
        dist = np.sum((unit - unit[order[-1]]) ** 2, axis=1)
        dist[~left] = np.inf
        nxt = int(np.argmin(dist))
        order.append(nxt)
        left[nxt] = False
    return order


# -- metric columns ------------------------------------------------------------------------


def metric_columns(engine: Engine, spectra: bool = False) -> list[str]:
    """Names of the metric columns of ``engine``'s model: the registry's metrics of its
    signals (known without building it), spectra included if asked for, in the
    registry's order (:func:`mountopt.metrics.metrics_for`)."""
    from mountopt.metrics import metrics_for
    from mountopt.model import engine_signals

    signals, vectors = engine_signals(engine)
    return list(metrics_for(signals, vectors, spectra=spectra))
