"""The front of an epsilon-constraint walk, solved as one chain or as several in parallel.

A chain is a run of consecutive front points in walk order, each IPOPT solve
warm-started from the previous converged one (:func:`solve_chain`). One chain is the
serial walk of :mod:`mountopt.runs.pareto`. With ``jobs > 1`` the walk is cut into ``jobs``
contiguous chains: the first is solved in this process, the others each in a worker
process (:class:`ChainWorkers`, ``spawn`` start method: no state shared with this
process but the arguments), which builds the same front NLP while this process solves
the ends, then solves its chain and sends each row back as soon as it is solved; this
process records every row (one writer, the table's lock). A chain's first point has no
neighbour and starts cold from the walk's origin (as a serial walk does after a failed
point), so a cut costs one cold start (about two warm solves); the rows agree with the
serial walk's to IPOPT's tolerance (tests/test_pareto.py).

Workers ignore SIGINT (the parent stops them on Ctrl-C) and die with their parent on
Linux (``PR_SET_PDEATHSIG``); elsewhere they notice a dead parent before their next
point. A worker that fails reports its traceback, which is raised here as a bug; the
rows recorded so far stay, and re-running resumes.
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
import queue
import signal
import sys
import traceback
from collections.abc import Callable

import numpy as np

from mountopt.description.engine import Engine
from mountopt.design.problem import DesignProblem, OptimizationSpec

#: A row builder: (point, eps dict, OptimizationResult) -> the table row.
RowFn = Callable[[int, dict, object], dict]


def solve_chain(cold: DesignProblem, front: DesignProblem, rest: list[str],
                eps_grid: list[np.ndarray], segment: list[int], first_point: int,
                done: set[int], user_values: np.ndarray, origin_x: np.ndarray | None,
                emit: Callable[[int, dict, object], None]) -> None:
    """Solve the front points ``segment`` (indices into ``eps_grid``, in walk order).

    Point ``first_point + i`` bounds the ``rest`` objectives by ``eps_grid[i]``; the
    starts tried in turn: the previous point's solution with IPOPT's warm-start options
    (``front``) and without (``cold``), the walk's origin ``origin_x``, the baseline
    design; the first that converges is kept. Points in ``done`` are skipped (the chain
    restarts cold after them). ``emit(point, eps, result)`` is called per point.
    """
    warm = None
    for i in segment:
        point, eps = first_point + i, eps_grid[i]
        if point in done:
            warm = None  # the neighbour's solution is not stored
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
        emit(point, dict(zip(rest, eps, strict=True)), res)
        warm = run if run.success else None


def split(order: list[int], done: set[int], first_point: int, jobs: int) -> list[list[int]]:
    """``order`` cut into at most ``jobs`` contiguous chains with about equal numbers of
    points still to solve (none empty of work)."""
    todo = [i for i in order if first_point + i not in done]
    n = max(1, min(jobs, len(todo)))
    bounds = [round(k * len(todo) / n) for k in range(n + 1)]
    cuts = [todo[b] for b in bounds[1:-1]]
    chains, cur = [], []
    for i in order:
        if cuts and i == cuts[0]:
            chains.append(cur)
            cur = []
            cuts.pop(0)
        cur.append(i)
    chains.append(cur)
    return chains


def _die_with_parent() -> None:
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


def _worker(engine: Engine, spec: OptimizationSpec, n_intervals: int | None,
            row_fn: RowFn, tasks, results) -> None:
    """A worker process: build the front NLP, wait for a chain, solve it, send rows."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    _die_with_parent()
    parent = os.getppid()
    try:
        cold = DesignProblem(engine, spec, n_intervals)
        front = cold.with_warm_start()
        job = tasks.get()
        if job is None:
            return
        rest, eps_grid, segment, first_point, done, user_values, origin_x = job
        if origin_x is not None and origin_x.size != cold.x0.size:
            raise RuntimeError("bug: the worker's front NLP differs from the parent's")

        def emit(point, eps, res):
            results.put(("row", row_fn(point, eps, res)))
            if os.getppid() != parent:  # the parent died: stop
                raise SystemExit(0)

        solve_chain(cold, front, rest, eps_grid, segment, first_point, done, user_values,
                    origin_x, emit)
        results.put(("done", None))
    except SystemExit:
        raise
    except BaseException:
        results.put(("error", traceback.format_exc()))


class ChainWorkers:
    """``n`` worker processes, each building the front NLP of ``spec`` at once (while
    the parent solves the ends); :meth:`start` gives each its chain, :meth:`poll`
    returns the rows sent so far, :meth:`finish` waits for all; :meth:`close` stops
    them (also on an error or Ctrl-C)."""

    def __init__(self, n: int, engine: Engine, spec: OptimizationSpec,
                 n_intervals: int | None, row_fn: RowFn):
        ctx = mp.get_context("spawn")
        self.results = ctx.Queue()
        self.tasks = [ctx.Queue() for _ in range(n)]
        self.procs = [ctx.Process(target=_worker, daemon=True, name=f"mountopt-pareto-{k}",
                                  args=(engine, spec, n_intervals, row_fn, t, self.results))
                      for k, t in enumerate(self.tasks)]
        for p in self.procs:
            p.start()
        self.running = 0

    def start(self, jobs: list[tuple | None]) -> None:
        """One job per worker (``None``: nothing to do, the worker exits)."""
        for t, job in zip(self.tasks, jobs, strict=True):
            t.put(job)
        self.running = sum(j is not None for j in jobs)

    def poll(self, timeout: float | None = None) -> list[dict]:
        """The rows the workers sent (waiting up to ``timeout`` s for the first)."""
        rows = []
        block = timeout is not None
        while True:
            try:
                kind, value = self.results.get(block=block, timeout=timeout)
            except queue.Empty:
                return rows
            block = False
            if kind == "row":
                rows.append(value)
            elif kind == "done":
                self.running -= 1
            else:
                raise RuntimeError(f"bug: a Pareto worker failed:\n{value}")

    def finish(self, record: Callable[[list[dict]], None]) -> None:
        """Record rows until every worker has finished its chain."""
        while self.running > 0:
            rows = self.poll(timeout=0.5)
            record(rows)
            if not rows and self.running > 0 and not any(p.is_alive() for p in self.procs):
                record(self.poll())
                if self.running > 0:
                    codes = ", ".join(str(p.exitcode) for p in self.procs)
                    raise RuntimeError(f"a Pareto worker process died (exit codes {codes});"
                                       " the rows solved so far are recorded: re-run the "
                                       "same command to resume")

    def close(self) -> None:
        for p in self.procs:
            if p.is_alive():
                p.terminate()
        for p in self.procs:
            p.join(timeout=5)
            if p.is_alive():
                p.kill()
                p.join()
        for q in (self.results, *self.tasks):
            q.cancel_join_thread()  # a dead reader must not block this process's exit
            q.close()
