"""Pareto fronts by the epsilon-constraint method (IPOPT, warm-started walk).

Two objectives f1, f2: the two single-objective optima are the ends of the front;
between them, ``min f1 subject to f2 <= eps`` for eps between f2 at the f1 optimum
(point 2, loosest) and the f2 optimum (last point, tightest), in one NLP built once
(eps is an NLP parameter). The walk starts at the f2 optimum's end and loosens eps
step by step, so that every solution is feasible for the next eps; each solve is
warm-started (primal and dual) from its neighbour. A point without a converged
neighbour (the first, one after a failure, the first one left on a resume) starts
from the f2 optimum in a second copy of the NLP with IPOPT's cold-start options
(the warm-start options -- small barrier parameter, tiny bound push -- make IPOPT
declare a problem infeasible from a primal-only start), then from the baseline.
Three objectives: a grid of (eps2, eps3) walked in snake order from the f1 optimum's
(loosest) corner. The user's own ``spec.constraints`` hold at the ends and on the
front. Every row is written to the CSV as it is solved; re-running the same command
skips the rows already there.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from .engine import Engine, engine_to_toml
from .metrics import objective_metric
from .optimize.problem import DesignProblem, OptimizationSpec
from .periodic.collocation import DEFAULT_INTERVALS

#: Read floats back bit for bit (pandas < 3 needs the round-trip parser).
_EXACT_FLOATS = {} if int(pd.__version__.split(".")[0]) >= 3 else {
    "float_precision": "round_trip"}

def pareto_front(engine: Engine, objectives: list[str], spec: OptimizationSpec,
                 points: int = 25, out: str | Path | None = None,
                 n_intervals: int | None = None, progress: bool = False) -> pd.DataFrame:
    """The Pareto front of two or three metrics; one row per point.

    ``spec`` supplies the free variables, bounds, speeds and the practitioner
    constraints (its target is ignored). Columns: ``point``, ``role`` (``optimum of
    <metric>`` at the ends, ``front`` between), ``epsilon_*``, each objective, each
    design variable, every metric, ``converged``, ``status``, ``iterations``,
    ``dominated``, ``pareto_rank`` (0 on the front, 1 dominated, -1 failed).
    """
    if len(objectives) not in (2, 3) or len(set(objectives)) != len(objectives):
        raise ValueError(f"--objectives {','.join(objectives)}: give two or three "
                         "different metrics, e.g. mount-force,block-amplitude")
    if points < len(objectives):
        raise ValueError(f"--points {points}: must be >= {len(objectives)} (one point per "
                         "single-objective optimum at least)")
    names = [objective_metric(o, spec.force_metric) for o in objectives]
    if len(set(names)) != len(names):
        raise ValueError(f"--objectives {','.join(objectives)}: name the same metric twice")
    recorder = _Recorder(out, engine, names, spec, points, n_intervals)
    first, *rest = names
    user = list(spec.constraints)  # the user's constraints hold everywhere
    user_values = np.array([v for _, _, v in user], float)
    n_end = len(names)
    ends = [recorder.rows.get(i) for i in range(n_end)]
    resumed = all(r is not None and _true(r["converged"]) for r in ends)
    anchors = {}
    if resumed:  # ends recorded: the eps grid from their rows, no anchor NLP solves
        ranges = [(float(ends[0][f"objective_{n}"]), float(ends[1 + j][f"objective_{n}"]))
                  for j, n in enumerate(rest)]
    else:  # one NLP per objective for the ends
        for name in names:
            sub = _spec(spec, target=f"min:{name}")
            try:
                problem = DesignProblem(engine, sub, n_intervals)
            except ValueError as err:  # name it as the option the user gave
                if not str(err).startswith("--target: unknown metric"):
                    raise
                raise ValueError(f"--objectives: unknown metric {name!r}; use "
                                 "mount-force, block-amplitude, speed-fluctuation or a "
                                 "metric name of docs/metrics.md") from None
            run = problem.run()
            anchors[name] = (problem, run, problem.result(run))
        ranges = _ranges(anchors, rest)
    collapsed = collapse_note(names, ranges)
    eps_grid = [] if collapsed else _epsilon_grid(ranges, points - n_end)
    bar = _bar(progress, len(eps_grid) + n_end)
    for point, name in enumerate(names):
        if not recorder.done(point):
            _, _, res = anchors[name]
            recorder.add(_row(point, f"optimum of {name}", {}, res, names))
        bar()
    todo = [i for i in range(len(eps_grid)) if not recorder.done(n_end + i)]
    if not todo:
        bar(close=True)
        df = recorder.finish(names)
        df.attrs["collapsed"] = collapsed
        return df
    # The front's NLP carries the eps parameters (after the user's constraint values);
    # a second copy with IPOPT's cold-start options for points without a neighbour.
    front_spec = _spec(spec, target=f"min:{first}",
                       constraints=user + [(n, "<=", 0.0) for n in rest])
    front = DesignProblem(engine, front_spec, n_intervals, warm_start=True)
    cold = DesignProblem(engine, front_spec, n_intervals)
    # Walk order: from the end whose optimum is feasible for every eps (two objectives:
    # the f2 optimum, eps loosening); three objectives: from the f1 optimum's corner.
    order = list(range(len(eps_grid)))
    origin = 0
    if len(rest) == 1:
        order.reverse()
        origin = 1
    if resumed:
        origin_x = cold.start_at({v.key: float(ends[origin][v.key]) for v in cold.variables})
    else:
        origin_run = anchors[names[origin]][1]
        origin_x = cold.transfer(origin_run) if origin_run.success else None
    warm = None
    for i in order:
        point, eps = len(names) + i, eps_grid[i]
        if recorder.done(point):
            warm = None  # the neighbour's solution is not stored
            bar()
            continue
        values = np.concatenate([user_values, eps])
        attempts = []  # (NLP, start): the first that converges is kept
        if warm is not None:
            attempts += [(front, {"warm": warm}), (cold, {"x0": warm.x})]
        if origin_x is not None:
            attempts.append((cold, {"x0": origin_x}))
        attempts.append((cold, {"x0": None}))  # the baseline design
        iterations = 0
        for problem, start in attempts:
            run = problem.run(constraint_values=values, **start)
            iterations += run.iterations
            if run.success:
                break
        res = problem.result(run)
        res.iterations = iterations  # all attempts
        recorder.add(_row(point, "front", dict(zip(rest, eps, strict=True)), res, names))
        warm = run if run.success else None
        bar()
    bar(close=True)
    df = recorder.finish(names)
    df.attrs["collapsed"] = None
    return df


def _spec(spec: OptimizationSpec, **changes) -> OptimizationSpec:
    data = asdict(spec)
    data.update(changes, starts=1)
    return OptimizationSpec(**data)


def _true(value) -> bool:
    return value if isinstance(value, bool) else str(value).lower() == "true"


def _ranges(anchors: dict, rest: list[str]) -> list[tuple[float, float]]:
    """(loosest, tightest) eps of f2 (and f3): its value at the f1 optimum and at its
    own optimum (worst over the speeds, as in the rows' ``objective_*``)."""
    first = next(iter(anchors))
    ranges = []
    for name in rest:
        at_first = anchors[first][2]
        own = anchors[name][2]
        if not (at_first.converged and own.converged):
            raise ValueError(f"pareto: the single-objective optimum of "
                             f"{first if not at_first.converged else name} did not converge")
        hi = max(m[name] for m in at_first.metrics_optimum)
        lo = max(m[name] for m in own.metrics_optimum)
        ranges.append((hi, lo))
    return ranges


#: Objectives that differ by less than this (relative) between the single-objective
#: optima have no trade-off: IPOPT stops at 1e-8 on baseline-normalised objectives and
#: the periodic re-solves agree to ~1e-7, so 1e-5 is a factor 100 above the noise.
COLLAPSE_RTOL = 1e-5


def collapse_note(names: list[str], ranges: list[tuple[float, float]]) -> str | None:
    """A one-line note if the front collapses to a point (every other objective is as
    good at the first one's optimum as at its own): the objectives do not conflict."""
    if all(abs(hi - lo) <= COLLAPSE_RTOL * max(abs(hi), abs(lo), 1e-300)
           for hi, lo in ranges):
        return (f"the front collapses to a point: {', '.join(names)} are minimised by the "
                "same design (no trade-off here; e.g. above the block resonances soft "
                "mounts reduce force and motion alike); only the single-objective optima "
                "are reported")
    return None


def _epsilon_grid(ranges: list[tuple[float, float]], n_inner: int) -> list[np.ndarray]:
    """Epsilon values between the anchors: for f2 (and f3), from its value at the f1
    optimum (loosest) to its own optimum (tightest), ends excluded (they are the
    anchors)."""
    if len(ranges) == 1:
        hi, lo = ranges[0]
        return [np.array([v]) for v in np.linspace(hi, lo, n_inner + 2)[1:-1]]
    side = max(2, int(math.ceil(math.sqrt(max(n_inner, 1)))))
    g2 = np.linspace(ranges[0][0], ranges[0][1], side)
    g3 = np.linspace(ranges[1][0], ranges[1][1], side)
    grid = []
    for i, e2 in enumerate(g2):  # snake order keeps neighbours adjacent
        for e3 in (g3 if i % 2 == 0 else g3[::-1]):
            grid.append(np.array([e2, e3]))
    return grid


def _row(point: int, role: str, eps: dict, res, names: list[str]) -> dict:
    row = {"point": point, "role": role}
    for name in names[1:]:
        row[f"epsilon_{name}"] = eps.get(name)
    ok = res.converged
    row.update({"converged": ok, "status": res.status, "iterations": res.iterations})
    metrics = _worst(res.metrics_optimum) if ok else {}
    for name in names:
        row[f"objective_{name}"] = metrics.get(name)
    for v in res.variables:
        row[v.key] = res.design[v.key] if ok else None
    base = _worst(res.metrics_baseline)
    for name in names:
        row[f"baseline_objective_{name}"] = base[name]
    for k, val in metrics.items():
        if isinstance(val, float) and "_order_" not in k:
            row[k] = val
    return row


def _worst(metrics: list[dict]) -> dict:
    """Metrics over several speeds: the worst (largest) value of each."""
    out = {}
    for k in metrics[0]:
        vals = [m[k] for m in metrics]
        out[k] = max(vals) if isinstance(vals[0], float) else vals[0]
    return out


def flag_dominated(df: pd.DataFrame, names: list[str], rtol: float = 1e-6) -> pd.DataFrame:
    """``dominated`` and ``pareto_rank`` columns (0 front, 1 dominated, -1 failed)."""
    cols = [f"objective_{n}" for n in names]
    ok = df["converged"].astype(bool).to_numpy()
    F = df[cols].to_numpy(float)
    dominated = np.zeros(len(df), bool)
    for i in np.flatnonzero(ok):
        for j in np.flatnonzero(ok):
            tol = rtol * np.maximum(np.abs(F[i]), 1e-30)
            if j != i and np.all(F[j] <= F[i] + tol) and np.any(F[j] < F[i] - tol):
                dominated[i] = True
                break
    df = df.copy()
    df["dominated"] = dominated & ok
    df["pareto_rank"] = np.where(~ok, -1, np.where(dominated, 1, 0))
    return df


class _Recorder:
    """Append rows to the CSV as they come; resume from an existing file.

    Nothing is written before the first row (a run refused for a bad objective leaves
    no files); a last line cut short by a kill is dropped (that point is solved again);
    full rewrites go to a temporary file renamed over the table.
    """

    def __init__(self, out, engine: Engine, names, spec: OptimizationSpec, points: int,
                 n_intervals: int | None = None):
        self.rows: dict[int, dict] = {}
        self.names = names
        self.path = Path(out) if out is not None else None
        if self.path is None:
            return
        if self.path.suffix.lower() != ".csv":
            raise ValueError(f"--out {str(out)!r}: must end with .csv")
        key = json.dumps({"engine": engine_to_toml(engine), "objectives": names,
                          "spec": {**asdict(spec), "free": spec.free_names},
                          "points": points,
                          "n_intervals": n_intervals or DEFAULT_INTERVALS},
                         sort_keys=True,
                         default=str)
        self.hash = hashlib.sha256(key.encode()).hexdigest()[:16]
        self.sidecar = self.path.with_name(self.path.name + ".pareto.json")
        self.started = False
        if self.path.exists() and not self.sidecar.exists():
            raise ValueError(f"--out {str(out)!r}: exists without its "
                             f"{self.sidecar.name}; remove it or choose another file")
        if self.path.exists():
            stored = json.loads(self.sidecar.read_text())
            if stored.get("hash") != self.hash:
                raise ValueError(f"--out {str(out)!r}: holds a different Pareto run; "
                                 "remove it or choose another file")
            text = self.path.read_text()
            if text and not text.endswith("\n"):  # a row cut short by a kill
                text = text[:text.rfind("\n") + 1]
                self._replace(text)
            if text.strip():
                done = pd.read_csv(io.StringIO(text), **_EXACT_FLOATS)
                for rec in done.to_dict("records"):
                    if not (isinstance(rec.get("point"), float) and math.isnan(rec["point"])):
                        self.rows[int(rec["point"])] = rec

    def done(self, point: int) -> bool:
        return point in self.rows

    def _start(self) -> None:
        if not self.started:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.sidecar.write_text(json.dumps({"hash": self.hash,
                                                "objectives": self.names}))
            self.started = True

    def add(self, row: dict) -> None:
        self.rows[row["point"]] = row
        if self.path is None:
            return
        self._start()
        new_file = not self.path.exists() or self.path.stat().st_size == 0
        cols = list(row)
        if not new_file:
            with open(self.path) as fh:
                header = next(csv.reader(fh), None)
            if header and header != cols:  # keep one header; rewrite in full
                self._rewrite()
                return
        with open(self.path, "a", newline="") as fh:
            w = csv.writer(fh, lineterminator="\n")
            if new_file:
                w.writerow(cols)
            w.writerow(["" if row[c] is None else row[c] for c in cols])
            fh.flush()
            os.fsync(fh.fileno())

    def _replace(self, text: str) -> None:
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(text)
        os.replace(tmp, self.path)

    def _rewrite(self, df: pd.DataFrame | None = None) -> None:
        if df is None:
            df = pd.DataFrame([self.rows[k] for k in sorted(self.rows)])
        self._replace(df.to_csv(index=False))

    def finish(self, names: list[str]) -> pd.DataFrame:
        df = pd.DataFrame([self.rows[k] for k in sorted(self.rows)])
        df["converged"] = df["converged"].map(_true)
        df = flag_dominated(df, names)
        if self.path is not None:
            self._start()
            self._rewrite(df)
        return df


def _bar(enabled: bool, total: int):
    if not enabled:
        return lambda close=False: None
    from tqdm import tqdm

    bar = tqdm(total=total, unit="pt", desc="pareto", leave=False)

    def step(close=False):
        bar.close() if close else bar.update(1)
    return step
