"""Pareto fronts by the epsilon-constraint method (IPOPT, warm-started walk).

Two objectives f1, f2: the two single-objective optima are the ends of the front;
between them, ``min f1 subject to f2 <= eps`` for eps between f2 at the f1 optimum
(point 2, loosest) and the f2 optimum (last point, tightest), in one NLP built once
(eps is an NLP parameter). The walk starts at the f2 optimum's end and loosens eps
step by step, so that every solution is feasible for the next eps; each solve is
warm-started (primal and dual) from its neighbour. A point without a converged
neighbour (the first, one after a failure, the first one left on a resume) starts
from the f2 optimum with IPOPT's cold-start options (the same NLP)
(the warm-start options -- small barrier parameter, tiny bound push -- make IPOPT
declare a problem infeasible from a primal-only start), then from the baseline.
Three objectives: a grid of (eps2, eps3) walked in snake order from the f1 optimum's
(loosest) corner. The user's own ``spec.constraints`` hold at the ends and on the
front. Every row is recorded as it is solved by the sweep recorder
(:mod:`mountopt.runs.sweep.recorder`: CSV or Parquet, the plan and its hash in
``<out>.plan.json``, a torn last line dropped, the table locked for the run);
re-running the same command skips the rows already there (``retry_failed``: except
the failed ones).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from mountopt.description.engine import Engine, engine_to_toml
from mountopt.design.design import resolve_free
from mountopt.design.problem import DesignProblem, OptimizationSpec
from mountopt.errors import MountoptInputError, NotConvergedError
from mountopt.infra.progress import Progress, progress_bar
from mountopt.metrics import objective_metric
from mountopt.runs.pareto_chains import ChainWorkers, solve_chain, split
from mountopt.runs.sweep.plan import metric_columns, model_code_hash
from mountopt.runs.sweep.recorder import MemoryRecorder, TableSpec, open_recorder, parse_bool
from mountopt.solvers.periodic.collocation import DEFAULT_INTERVALS

#: Fewest front points still to solve per chain when the walk is cut (``jobs``): below
#: it the cold start of a chain costs more than its share of the walk saves.
MIN_CHAIN = 4
#: Plan format version, stored in the sidecar ``<out>.plan.json``.
PLAN_FORMAT = "mountopt-pareto/1"


def pareto_front(engine: Engine, objectives: list[str], spec: OptimizationSpec,
                 points: int = 25, out: str | Path | None = None,
                 n_intervals: int | None = None, progress: bool = False, *,
                 retry_failed: bool = False, jobs: int = 1) -> pd.DataFrame:
    """The Pareto front of two or three metrics; one row per point.

    ``spec`` supplies the free variables, bounds, speeds and the practitioner
    constraints (its target is ignored). Columns: ``point``, ``role`` (``optimum of
    <metric>`` at the ends, ``front`` between), ``epsilon_*``, ``converged``,
    ``status``, ``iterations``, each objective, each design variable, the baseline's
    objectives, every metric, ``dominated``, ``pareto_rank`` (0 on the front, 1
    dominated, -1 failed). ``out`` (``.csv`` or ``.parquet``) is written row by row
    and resumed by the same call; ``retry_failed`` solves its failed rows again;
    ``progress`` shows a bar on stderr. ``jobs``: processes for the front (its walk cut
    into that many warm-started chains, :mod:`mountopt.runs.pareto_chains`; at least
    :data:`MIN_CHAIN` points each, else fewer chains); the rows agree with one
    process's to IPOPT's tolerance.
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int | np.integer) or jobs < 1:
        raise MountoptInputError(f"--jobs {jobs}: must be an integer >= 1")
    if len(objectives) not in (2, 3) or len(set(objectives)) != len(objectives):
        raise MountoptInputError(f"--objectives {','.join(objectives)}: give two or three "
                         "different metrics, e.g. mount-force,block-amplitude")
    if points < len(objectives):
        raise MountoptInputError(f"--points {points}: must be >= {len(objectives)} (one point per "
                         "single-objective optimum at least)")
    from mountopt.metrics import metrics_for
    from mountopt.model import engine_signals

    available = metrics_for(*engine_signals(engine))
    names = [objective_metric(o, spec.force_metric, available) for o in objectives]
    if len(set(names)) != len(names):
        raise MountoptInputError(f"--objectives {','.join(objectives)}: name the same metric twice")
    recorder = _open_recorder(out, engine, names, spec, points, n_intervals, retry_failed)
    try:
        with progress_bar(points, "pareto", enabled=progress, initial=len(recorder.rows),
                          compiling=spec.jit and len(recorder.rows) < points) as bar:
            return _walk(engine, names, spec, points, n_intervals, recorder, bar, int(jobs))
    finally:
        recorder.close()  # the lock, also on an error


def _walk(engine: Engine, names: list[str], spec: OptimizationSpec, points: int,
          n_intervals: int | None, recorder: MemoryRecorder, bar: Progress, jobs: int = 1
          ) -> pd.DataFrame:
    """The ends, then the front's walk (see the module docstring), recorded row by row;
    with ``jobs > 1`` the front in that many chains (:mod:`mountopt.runs.pareto_chains`),
    whose worker processes build the front NLP while the ends are solved."""
    first, *rest = names
    n_end = len(names)
    # The front's NLP carries the eps parameters (after the user's constraint values).
    front_spec = _spec(spec, target=f"min:{first}",
                       constraints=list(spec.constraints) + [(n, "<=", 0.0) for n in rest])
    n_todo = sum(not recorder.done(n_end + i) for i in range(points - n_end))
    workers = None
    if jobs > 1 and n_todo >= 2 * MIN_CHAIN:
        n_chains = min(jobs, n_todo // MIN_CHAIN)
        workers = ChainWorkers(n_chains - 1, engine, front_spec, n_intervals,
                               functools.partial(_front_row, names=names))
    try:
        return _walk_front(engine, names, spec, points, n_intervals, recorder, bar,
                           front_spec, workers)
    finally:
        if workers is not None:
            workers.close()


def _front_row(point: int, eps: dict, res, names: list[str]) -> dict:
    return _row(point, "front", eps, res, names)


def _walk_front(engine: Engine, names: list[str], spec: OptimizationSpec, points: int,
                n_intervals: int | None, recorder: MemoryRecorder, bar: Progress,
                front_spec: OptimizationSpec, workers: ChainWorkers | None) -> pd.DataFrame:
    complete = (lambda df: flag_dominated(df, names))  # noqa: E731
    rest = names[1:]
    user_values = np.array([v for _, _, v in spec.constraints], float)
    n_end = len(names)
    shared = None
    ends = [recorder.rows.get(i) for i in range(n_end)]
    resumed = all(r is not None and parse_bool(r["converged"]) for r in ends)
    anchors = {}
    if resumed:  # ends recorded: the eps grid from their rows, no anchor NLP solves
        ranges = [(float(ends[0][f"objective_{n}"]), float(ends[1 + j][f"objective_{n}"]))
                  for j, n in enumerate(rest)]
    else:  # one NLP per objective for the ends
        for name in names:
            problem = DesignProblem(engine, _spec(spec, target=f"min:{name}"), n_intervals,
                                    solver=shared)
            shared = problem.solver  # one model and collocation solver for every NLP
            anchors[name] = (problem, problem.run())
        # An end that IPOPT did not solve from the baseline is tried again from each
        # other end's optimum (a flat objective, such as a block amplitude far above
        # resonance, can leave IPOPT creeping at "acceptable" from one start and
        # converging from another); it stays not converged if none succeeds.
        for name, (problem, run) in anchors.items():
            iterations = run.iterations
            for other, (_, other_run) in anchors.items():
                if run.success or other == name or not other_run.success:
                    continue
                run = problem.run(x0=problem.transfer(other_run))
                iterations += run.iterations
            run.iterations = iterations
            anchors[name] = (problem, run)
        anchors = {n: (pb, run, pb.result(run)) for n, (pb, run) in anchors.items()}
        ranges = _ranges(anchors, rest)
    for point, name in enumerate(names):
        if not recorder.done(point):
            _, _, res = anchors[name]
            recorder.add([_row(point, f"optimum of {name}", {}, res, names)])
            bar.update()
    collapsed = collapse_note(names, [recorder.rows[i] for i in range(n_end)])
    eps_grid = [] if collapsed else _epsilon_grid(ranges, points - n_end)
    bar.set_total(len(eps_grid) + n_end)
    todo = [i for i in range(len(eps_grid)) if not recorder.done(n_end + i)]
    if not todo:
        bar.close()
        df = recorder.finish(complete)
        df.attrs["collapsed"] = collapsed
        return df
    cold = DesignProblem(engine, front_spec, n_intervals, solver=shared)
    front = cold.with_warm_start()  # the same NLP, built once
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
    done = set(recorder.done_points)
    jobs = 1 + (len(workers.procs) if workers is not None else 0)
    chains = split(order, done, n_end, jobs)

    def record(rows: list[dict]) -> None:
        for _ in recorder.add(rows):
            bar.update()

    def emit(point: int, eps: dict, res) -> None:
        record([_front_row(point, eps, res, names)])
        if workers is not None:
            record(workers.poll())  # the other chains' rows as they come

    if workers is not None:
        workers.start([(rest, eps_grid, c, n_end, done, user_values, origin_x)
                       for c in chains[1:]] + [None] * (jobs - len(chains)))
    solve_chain(cold, front, rest, eps_grid, chains[0], n_end, done, user_values, origin_x,
                emit)
    if workers is not None:
        workers.finish(record)
    bar.close()
    df = recorder.finish(complete)
    df.attrs["collapsed"] = None
    df.attrs["chains"] = len(chains)
    return df


def _spec(spec: OptimizationSpec, **changes) -> OptimizationSpec:
    data = asdict(spec)
    data.update(changes, starts=1)
    return OptimizationSpec(**data)


def _ranges(anchors: dict, rest: list[str]) -> list[tuple[float, float]]:
    """(loosest, tightest) eps of f2 (and f3): its value at the f1 optimum and at its
    own optimum (worst over the speeds, as in the rows' ``objective_*``)."""
    first = next(iter(anchors))
    ranges = []
    for name in rest:
        at_first = anchors[first][2]
        own = anchors[name][2]
        if not (at_first.converged and own.converged):
            bad = first if not at_first.converged else name
            raise NotConvergedError(f"pareto: the single-objective optimum of {bad} did not "
                                    f"converge ({(at_first if bad == first else own).message})")
        hi = max(m[name] for m in at_first.metrics_optimum)
        lo = max(m[name] for m in own.metrics_optimum)
        ranges.append((hi, lo))
    return ranges


#: A front whose objectives each change by less than this (relative) between the
#: single-objective optima is no trade-off worth a front: the difference is below what
#: a design review acts on and below the model's own accuracy against the paper (a few
#: per cent, docs/validation.md); the solvers' noise (IPOPT 1e-8, periodic re-solves
#: ~1e-7, sampled extremes ~1e-4) is far smaller still.
COLLAPSE_RTOL = 1e-2


def collapse_note(names: list[str], ends: list[dict]) -> str | None:
    """A one-line note if the front collapses to a point: every objective is within
    :data:`COLLAPSE_RTOL` of its own optimum at every single-objective optimum."""
    spreads = []
    for j, name in enumerate(names):
        own = float(ends[j][f"objective_{name}"])
        worst = max(float(e[f"objective_{name}"]) for e in ends)
        spreads.append((worst - own) / max(abs(own), 1e-300))
    if max(spreads) < COLLAPSE_RTOL:
        change = ", ".join(f"{n} by {100 * s:.2g} %" for n, s in zip(names, spreads,
                                                                     strict=True))
        return (f"the front collapses to a point: between the single-objective optima "
                f"{change} (< {100 * COLLAPSE_RTOL:g} %): the objectives do not conflict "
                "here (e.g. above the block resonances soft mounts reduce force and motion "
                "alike); only the optima are reported")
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


def table_spec(engine: Engine, names: list[str], spec: OptimizationSpec, points: int,
               n_intervals: int | None = None) -> TableSpec:
    """The front's table for the sweep recorder: its columns (fixed before any solve)
    and the hash of everything that fixes its rows."""
    variables, _ = resolve_free(spec.free_names, engine, spec.bounds)
    columns = ["point", "role", *[f"epsilon_{n}" for n in names[1:]], "converged",
               "status", "iterations", *[f"objective_{n}" for n in names],
               *[v.key for v in variables], *[f"baseline_objective_{n}" for n in names]]
    columns += [m for m in metric_columns(engine) if m not in columns]
    columns += ["dominated", "pareto_rank"]
    parts = {"engine": engine_to_toml(engine), "objectives": names,
             # jit left out: compiled code gives the rows to rounding, so a table
             # resumes with or without it
             "spec": {**{k: v for k, v in asdict(spec).items() if k != "jit"},
                      "free": spec.free_names},
             "points": points, "n_intervals": n_intervals or DEFAULT_INTERVALS,
             "model code": model_code_hash()}
    part_hashes = {k: _hash(v) for k, v in parts.items()}
    n_rows = len(names) + len(_epsilon_grid([(1.0, 0.0)] * (len(names) - 1),
                                            points - len(names)))
    return TableSpec(
        columns=columns, plan_hash=_hash(parts), part_hashes=part_hashes,
        description={"format": PLAN_FORMAT, "objectives": names, "points": points,
                     "n_intervals": parts["n_intervals"], "columns": columns},
        n_points=n_rows, kind="Pareto run",
        int_columns=("point", "iterations", "pareto_rank"),
        bool_columns=("converged", "dominated"), str_columns=("role", "status"),
        derived=("dominated", "pareto_rank"), lazy=True)


def _hash(obj) -> str:
    text = json.dumps(obj, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _open_recorder(out, engine: Engine, names: list[str], spec: OptimizationSpec,
                   points: int, n_intervals: int | None, retry_failed: bool
                   ) -> MemoryRecorder:
    """The recorder of a front: nothing is written before the first row, so a run
    refused for a bad objective leaves no files."""
    return open_recorder(table_spec(engine, names, spec, points, n_intervals), out,
                         retry_failed=retry_failed)
