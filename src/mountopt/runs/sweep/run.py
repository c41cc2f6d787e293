"""The sweep entry point: plan -> runner -> recorder, in one call."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mountopt.description.engine import Engine, load_engine
from mountopt.errors import MountoptInputError
from mountopt.infra.progress import progress_bar
from mountopt.runs.sweep.plan import make_plan
from mountopt.runs.sweep.recorder import open_recorder
from mountopt.runs.sweep.runner import make_tasks, resolve_jit, run_dask, run_processes, run_serial


def sweep(engine: Engine | str | Path | None,
          vary: Mapping[str, Sequence[float] | np.ndarray | str],
          speeds_rpm: Sequence[float] | np.ndarray | str | None = None,
          sample: tuple[str, int, int] | None = None,
          jobs: int = 1, scheduler: Any = None, out: str | Path | None = None,
          progress: bool = False, *, log: Sequence[str] = (), spectra: bool = False,
          jit: bool | str = "auto", retry_failed: bool = False,
          allow_large: bool = False) -> pd.DataFrame:
    """Periodic steady states over a grid or sample of engine values, as a table.

    Parameters
    ----------
    engine
        An :class:`~mountopt.description.engine.Engine`, a built-in name or a TOML path
        (``None``: the built-in engine).
    vary
        ``{engine key: values}``, e.g. ``{"mounts.k": np.geomspace(1e5, 1e6, 19)}``
        or grid text ``{"mounts.k": "1e5:1e6:19"}``. Full factorial unless ``sample``.
    speeds_rpm
        Mean crank speeds, r/min: an extra full-factorial dimension (default
        ``operation.speed_rpm``).
    sample
        ``("lhs", n, seed)``: a Latin hypercube of ``n`` points in the box spanned by
        each key's values (at every speed) instead of the full factorial.
    jobs
        Local worker processes (1: solve in this process).
    scheduler
        Dask scheduler address (``"tcp://host:8786"``) or a ``distributed.Client``.
    out
        ``.csv`` or ``.parquet`` file written row by row; an existing file of the
        same plan is resumed (see :mod:`mountopt.runs.sweep.recorder`). The file is locked
        for the run: a second sweep on it is refused.
    progress
        Show a progress bar (rate, time left) on stderr, from before the first solve;
        with the JIT, "compiling (first run, cached afterwards)" until the first row.
    log
        Keys whose grid text is logarithmic / sampled log-uniformly.
    spectra
        Also record the engine-order spectra of the forces and motions.
    jit
        Compile the model in each worker: ``True``/``"on"``, ``False``/``"off"`` or
        ``"auto"`` (when the sweep has at least
        :data:`mountopt.runs.sweep.runner.JIT_MIN_POINTS` points).
    retry_failed
        On a resume, solve the unconverged points of the existing table again
        (otherwise a recorded point, converged or not, is kept).
    allow_large
        Allow more than :data:`mountopt.runs.sweep.plan.MAX_POINTS` points.

    Returns
    -------
    pandas.DataFrame
        One row per point, sorted by ``point``: the inputs (engine keys and
        ``speed_rpm``), ``converged``, ``message``, ``iterations``, ``solve_time_s``
        and every metric of :func:`mountopt.metrics.compute_metrics` (missing for an
        unconverged point). ``df.attrs["sweep"]`` has the run's counts and timing.

    Raises
    ------
    MountoptInputError
        Bad input (one line): a key, grid, option, a plan above the size limit, an
        ``out`` holding another plan or locked by another run.
    KeyboardInterrupt
        Ctrl-C: the rows finished so far are in ``out``; the same call resumes.
    """
    if not isinstance(engine, Engine):
        engine = load_engine(engine)
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 1:
        raise MountoptInputError(f"--jobs = {jobs!r}: must be a whole number >= 1")
    if scheduler is not None and jobs != 1:
        raise MountoptInputError("--jobs and --scheduler: give one, not both (the "
                                 "cluster's workers are the jobs)")
    plan = make_plan(engine, vary, speeds_rpm, sample=sample, log=log, spectra=spectra,
                     allow_large=allow_large, progress=progress)
    use_jit = resolve_jit(jit, plan.n_points)
    recorder = open_recorder(plan, out, retry_failed=retry_failed)  # writes the plan
    stats = {"points": plan.n_points, "skipped": recorder.skipped, "solved": 0,
             "failed": 0, "retried": recorder.retried, "jit": use_jit,
             "runner": "dask" if scheduler is not None else (
                 f"processes ({jobs})" if jobs > 1 else "serial")}
    try:
        done = recorder.done_points
        todo = [i for i, c in enumerate(plan.chunks) if not set(c) <= done]
        tasks = make_tasks(plan, todo, use_jit)
        bar = progress_bar(plan.n_points, "sweep", enabled=progress,
                           initial=recorder.skipped, compiling=use_jit and bool(tasks))
    except BaseException:
        recorder.close()
        raise

    def record(rows: list[dict], chunk_done: bool) -> None:
        new = recorder.add(rows, chunk_done)
        for r in new:
            stats["solved" if r["converged"] else "failed"] += 1
        if new:
            bar.update(len(new))
            if stats["failed"]:
                bar.note(f"{stats['failed']} not converged")

    t0 = time.perf_counter()
    try:
        if scheduler is not None:
            run_dask(tasks, scheduler, record)
        elif jobs > 1 and tasks:
            run_processes(tasks, int(jobs), record)
        else:
            run_serial(tasks, record)
    except BaseException:
        bar.close(clear=True)
        recorder.close()
        raise
    bar.close()
    stats["elapsed_s"] = time.perf_counter() - t0
    new = stats["solved"] + stats["failed"]
    stats["points_per_s"] = new / stats["elapsed_s"] if stats["elapsed_s"] > 0 else 0.0
    df = recorder.finish()
    df.attrs["sweep"] = stats
    return df
