"""Pareto fronts by the epsilon-constraint method (IPOPT, warm-started walk).

Two objectives f1, f2: the two single-objective optima are the ends of the front;
between them, ``min f1 subject to f2 <= eps`` for eps stepping from f2 at the f1
optimum down to the f2 optimum, each solve warm-started (primal and dual) from its
neighbour, in one NLP built once (eps is an NLP parameter). Three objectives: a grid
of (eps2, eps3). Every row is written to the CSV as it is solved; re-running the same
command skips the rows already there.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from .engine import Engine, engine_to_toml
from .optimize.problem import FORCE_METRICS, DesignProblem, OptimizationSpec

OBJECTIVE_ALIASES = {
    "block-amplitude": "top_displacement_amplitude_m",
    "speed-fluctuation": "speed_fluctuation",
}


def objective_metric(name: str, force_metric: str = "amplitude") -> str:
    """Metric key of an objective name (``mount-force``, ``block-amplitude``, ...)."""
    if name == "mount-force":
        return FORCE_METRICS[force_metric]
    return OBJECTIVE_ALIASES.get(name, name)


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
    if points < 2:
        raise ValueError(f"--points {points}: must be >= 2")
    names = [objective_metric(o, spec.force_metric) for o in objectives]
    recorder = _Recorder(out, engine, names, spec, points)
    first, *rest = names
    # One NLP per objective for the ends; the front's NLP carries the eps parameters.
    anchors = {}
    for name in names:
        sub = _spec(spec, target=f"min:{name}", constraints=[])
        problem = DesignProblem(engine, sub, n_intervals)
        run = problem.run()
        anchors[name] = (problem, run, problem.result(run))
    front_spec = _spec(spec, target=f"min:{first}",
                       constraints=[(n, "<=", 0.0) for n in rest])
    front = DesignProblem(engine, front_spec, n_intervals, warm_start=True)
    eps_grid = _epsilon_grid(anchors, rest, points)
    bar = _bar(progress, len(eps_grid) + len(names))
    point = 0
    for name in names:
        if not recorder.done(point):
            _, _, res = anchors[name]
            recorder.add(_row(point, f"optimum of {name}", {}, res, names))
        point += 1
        bar()
    warm = None
    start = front.transfer(anchors[first][1]) if anchors[first][1]["success"] else None
    for eps in eps_grid:
        if not recorder.done(point):
            run = front.run(x0=start, constraint_values=eps, warm=warm)
            if not run["success"]:  # a cold start from the baseline design
                run = front.run(constraint_values=eps)
            res = front.result(run)
            recorder.add(_row(point, "front", dict(zip(rest, eps, strict=True)), res, names))
            if run["success"]:
                warm = run
                start = None
        point += 1
        bar()
    bar(close=True)
    return recorder.finish(names)


def _spec(spec: OptimizationSpec, **changes) -> OptimizationSpec:
    data = asdict(spec)
    data.update(changes, starts=1)
    return OptimizationSpec(**data)


def _epsilon_grid(anchors: dict, rest: list[str], points: int) -> list[np.ndarray]:
    """Epsilon values between the anchors: for f2 (and f3), from its value at the f1
    optimum (loosest) to its own optimum (tightest), ends excluded (they are the
    anchors)."""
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
    n_inner = points - len(anchors)
    if len(rest) == 1:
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
    """Append rows to the CSV as they come; resume from an existing file."""

    def __init__(self, out, engine: Engine, names, spec: OptimizationSpec, points: int):
        self.rows: dict[int, dict] = {}
        self.path = Path(out) if out is not None else None
        if self.path is None:
            return
        if self.path.suffix.lower() != ".csv":
            raise ValueError(f"--out {str(out)!r}: must end with .csv")
        key = json.dumps({"engine": engine_to_toml(engine), "objectives": names,
                          "spec": asdict(spec), "points": points}, sort_keys=True,
                         default=str)
        self.hash = hashlib.sha256(key.encode()).hexdigest()[:16]
        self.sidecar = self.path.with_name(self.path.name + ".pareto.json")
        if self.path.exists() and self.sidecar.exists():
            stored = json.loads(self.sidecar.read_text())
            if stored.get("hash") != self.hash:
                raise ValueError(f"--out {str(out)!r}: holds a different Pareto run; "
                                 "remove it or choose another file")
            try:
                done = pd.read_csv(self.path)
            except pd.errors.EmptyDataError:
                done = pd.DataFrame()
            for rec in done.to_dict("records"):
                if not (isinstance(rec.get("point"), float) and math.isnan(rec["point"])):
                    self.rows[int(rec["point"])] = rec
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.sidecar.write_text(json.dumps({"hash": self.hash, "objectives": names}))
        self.columns = None

    def done(self, point: int) -> bool:
        return point in self.rows

    def add(self, row: dict) -> None:
        self.rows[row["point"]] = row
        if self.path is None:
            return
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

    def _rewrite(self) -> None:
        df = pd.DataFrame([self.rows[k] for k in sorted(self.rows)])
        df.to_csv(self.path, index=False)

    def finish(self, names: list[str]) -> pd.DataFrame:
        df = pd.DataFrame([self.rows[k] for k in sorted(self.rows)])
        df["converged"] = df["converged"].map(
            lambda v: v if isinstance(v, bool) else str(v).lower() == "true")
        df = flag_dominated(df, names)
        if self.path is not None:
            df.to_csv(self.path, index=False)
        return df


def _bar(enabled: bool, total: int):
    if not enabled:
        return lambda close=False: None
    from tqdm import tqdm

    bar = tqdm(total=total, unit="pt", desc="pareto", leave=False)

    def step(close=False):
        bar.close() if close else bar.update(1)
    return step
