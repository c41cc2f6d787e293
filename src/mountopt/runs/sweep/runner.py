"""Solving a sweep's chunks: in this process, in local processes, or on Dask.

A chunk is solved in order, each point warm-started from the previous converged
point of the same chunk (the first point, and any point whose warm start fails, from
the solver's own cold guess). Every worker builds the model and the collocation
solver once per engine (a module-level cache keyed by the engine's TOML text and the
JIT flag) and reuses them for every chunk it is given; only the parameter vector
changes between points. All three runners call the same :func:`solve_points`, so
they give the same rows, bit for bit:

* every chunk is solved with one BLAS thread (:func:`threadpoolctl.threadpool_limits`).
  The Newton solution does not depend on BLAS, but the interpolation of the node
  values to the reporting samples is a dense matrix product, whose last bits depend
  on how many threads OpenBLAS splits it over. A Dask worker runs with
  ``OPENBLAS_NUM_THREADS=1`` (its nanny sets it), this process with one thread per
  core, so without the pin a Dask table differed from the serial one by an ulp in a
  few metrics.
* Ctrl-C stops a run within one Newton iteration and records nothing for the point
  being solved. CasADi turns an interrupt inside a solve into a ``RuntimeError``
  ("KeyboardInterrupt"); :func:`_attempt` turns it back, so the interrupted point is
  not taken for a solver failure.
* Local worker processes ignore Ctrl-C (the parent stops them) and exit on their own
  as soon as their parent dies, even by SIGKILL (:func:`_worker_init`).
"""

from __future__ import annotations

import atexit
import contextlib
import gc
import multiprocessing
import multiprocessing.connection
import multiprocessing.util
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

from mountopt.description.engine import Engine
from mountopt.errors import MountoptInputError
from mountopt.metrics import compute_metrics, model_metrics
from mountopt.model import EngineModel, build_model
from mountopt.runs.sweep.plan import SOLVER_SETTINGS, SweepPlan, metric_columns
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint, PeriodicSolution

#: ``jit="auto"`` compiles the model when a sweep has at least this many points.
#: Measured (benchmarks/sweep.py, 2 cores): a JIT build costs ~15-17 s of CPU per
#: worker and cuts a point from ~0.225 s to ~0.029 s of CPU, so it pays from ~85
#: points per worker: 150 is about break-even with 2 workers and a clear gain
#: serially. The rule depends on the plan only (not on --jobs), so the table never
#: depends on how it was run. See docs/sweeps.md, "Performance".
JIT_MIN_POINTS = 50

#: Engines whose model and solver a worker keeps (oldest dropped first).
MAX_CACHED_ENGINES = 4

#: Called with finished rows and whether they complete their chunk.
RecordFn = Callable[[list[dict], bool], None]

#: Seconds between a worker's checks that its parent is alive (without a sentinel).
PARENT_POLL_S = 0.25

#: ``--jit`` values, the same for every command.
JIT_CHOICES = ("auto", "on", "off")


@dataclass(frozen=True)
class ChunkTask:
    """One chunk of a plan, self-contained and picklable (sent to workers)."""

    engine: Engine
    engine_toml: str
    jit: bool
    keys: tuple[str, ...]
    points: tuple[int, ...]
    values: tuple[tuple[float, ...], ...]
    speeds_rpm: tuple[float, ...]
    spectra: bool


def make_tasks(plan: SweepPlan, chunks: Sequence[int], jit: bool) -> list[ChunkTask]:
    """Tasks for the chunks numbered ``chunks`` of ``plan``."""
    tasks = []
    for c in chunks:
        pts = plan.chunks[c]
        tasks.append(ChunkTask(
            engine=plan.engine, engine_toml=plan.engine_toml, jit=jit,
            keys=tuple(plan.keys), points=tuple(pts),
            values=tuple(tuple(float(v) for v in plan.values[i]) for i in pts),
            speeds_rpm=tuple(float(plan.speeds_rpm[i]) for i in pts),
            spectra=plan.spectra))
    return tasks


def resolve_jit(jit: bool | str, n_points: int) -> bool:
    """The JIT decision: ``True``/``False`` (or ``"on"``/``"off"``) as given, ``"auto"``
    when the run has at least :data:`JIT_MIN_POINTS` periodic solves."""
    if jit == "auto":
        return n_points >= JIT_MIN_POINTS
    if isinstance(jit, bool):
        return jit
    if jit in ("on", "off"):
        return jit == "on"
    raise MountoptInputError(f"--jit = {jit!r}: must be one of {', '.join(JIT_CHOICES)} "
                             "(or True/False)")


# -- worker side ---------------------------------------------------------------------------
_SOLVERS: dict[tuple[str, bool], tuple[EngineModel, CollocationSolver]] = {}
_JIT_DIRS: list[str] = []


def _release() -> None:
    """Free the cached solvers (CasADi then deletes its JIT files) and the JIT folders.

    Registered with atexit (this process) and as a multiprocessing finalizer (worker
    processes exit without running atexit handlers).
    """
    _SOLVERS.clear()
    gc.collect()
    while _JIT_DIRS:
        shutil.rmtree(_JIT_DIRS.pop(), ignore_errors=True)


_CLEANUP_PID: int | None = None


def _register_cleanup() -> None:
    """Arrange :func:`_release` at exit, once per process (worker processes clear
    the multiprocessing finalizers they inherit, so this runs where the dir is made)."""
    global _CLEANUP_PID
    if _CLEANUP_PID != os.getpid():
        atexit.register(_release)
        multiprocessing.util.Finalize(None, _release, exitpriority=10)
        _CLEANUP_PID = os.getpid()


def cached_solver(engine: Engine, engine_toml: str, jit: bool
                  ) -> tuple[EngineModel, CollocationSolver]:
    """This process's model and solver for an engine, built on first use."""
    key = (engine_toml, jit)
    if key not in _SOLVERS:
        while len(_SOLVERS) >= MAX_CACHED_ENGINES:  # a long-lived worker: drop the oldest
            _SOLVERS.pop(next(iter(_SOLVERS)))
        settings = {k: v for k, v in SOLVER_SETTINGS.items() if k != "method"}
        if jit:  # the C compiler's files go to a private folder, not the working one
            tmp = tempfile.mkdtemp(prefix="mountopt-jit-")
            _JIT_DIRS.append(tmp)
            _register_cleanup()
            with contextlib.chdir(tmp):
                model = build_model(engine, jit=True)
                solver = CollocationSolver(model, **settings)
        else:
            model = build_model(engine)
            solver = CollocationSolver(model, **settings)
        _SOLVERS[key] = (model, solver)
    return _SOLVERS[key]


def solve_points(task: ChunkTask) -> Iterator[dict[str, Any]]:
    """Solve a chunk in order, yielding one table row per point as it finishes.

    With one BLAS thread (see the module docstring), whichever process runs it.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield from _solve_points(task)


def _solve_points(task: ChunkTask) -> Iterator[dict[str, Any]]:
    model, solver = cached_solver(task.engine, task.engine_toml, task.jit)
    columns = metric_columns(task.engine, task.spectra)
    # Only the model outputs these columns read are evaluated (together, once a point).
    available = model_metrics(model)
    used = {s for name in columns for s in available[name].signals}
    outputs = [n for n in model.output_names if n in used]
    prev: PeriodicSolution | None = None
    for point, values, rpm in zip(task.points, task.values, task.speeds_rpm, strict=True):
        inputs = dict(zip(task.keys, values, strict=True))
        p = model.params(inputs, validate=False)  # the plan validated every point
        op = OperatingPoint.from_rpm(rpm)
        sol, iters, seconds, message = _attempt(solver, op, p, prev, outputs)
        if not (sol is not None and sol.converged) and prev is not None:
            cold, i2, s2, m2 = _attempt(solver, op, p, None, outputs)  # retry, cold guess
            iters, seconds = iters + i2, seconds + s2
            if cold is not None and (cold.converged or sol is None):
                sol, message = cold, m2
        # Exactly the table's columns; a non-finite metric marks the row not converged.
        metrics = (compute_metrics(sol, names=columns) if sol is not None
                   else {"converged": False})
        converged = bool(metrics["converged"])
        if sol is not None and sol.converged and not converged:
            message = metrics["message"]
        row: dict[str, Any] = {"point": point, **inputs, "speed_rpm": rpm,
                               "converged": converged, "message": message,
                               "iterations": iters, "solve_time_s": seconds}
        if converged:
            row.update({k: float(metrics[k]) for k in columns})
            prev = sol
        yield row


def _attempt(solver: CollocationSolver, op: OperatingPoint, p, warm, outputs=None
             ) -> tuple[PeriodicSolution | None, int, float, str]:
    """One solve: (solution or None, Newton iterations, seconds, one-line message).

    A solver exception becomes ``None`` with its text as the message, so one bad
    point is a row saying why, not the end of the sweep; but an interrupt (Ctrl-C)
    that CasADi reports as a ``RuntimeError`` is raised as the KeyboardInterrupt it is.
    """
    try:
        sol = solver.solve(op, params=p, warm=warm, outputs=outputs)
    except (RuntimeError, ValueError, ArithmeticError) as err:
        if _INTERRUPTED.is_set() or "KeyboardInterrupt" in str(err):
            raise KeyboardInterrupt from None
        return None, 0, 0.0, "solver error: " + " ".join(str(err).split())[:200]
    return sol, max(int(sol.iterations), 0), float(sol.solve_time), sol.message


def solve_chunk(task: ChunkTask) -> list[dict[str, Any]]:
    """Every row of a chunk (the unit of work sent to processes and Dask workers)."""
    return list(solve_points(task))


# -- interrupts and parent death -------------------------------------------------------
#: Set by :func:`interrupt_guard`'s SIGINT handler: a Ctrl-C arrived during the run.
_INTERRUPTED = threading.Event()


@contextlib.contextmanager
def interrupt_guard() -> Iterator[None]:
    """Note every SIGINT during the run (then raise KeyboardInterrupt as usual), so an
    interrupt that CasADi or the compiler turned into another error is still seen as
    one. Only in the main thread (elsewhere signals cannot be handled)."""
    _INTERRUPTED.clear()
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.getsignal(signal.SIGINT)
    if previous is None or previous == signal.SIG_IGN:  # not ours to handle
        yield
        return

    def on_sigint(signum, frame):
        _INTERRUPTED.set()
        if callable(previous) and previous is not on_sigint:
            previous(signum, frame)
        else:
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_sigint)
    try:
        yield
    except Exception:
        if _INTERRUPTED.is_set():  # e.g. the JIT compiler killed by the same Ctrl-C
            raise KeyboardInterrupt from None
        raise
    finally:
        signal.signal(signal.SIGINT, previous)


def _worker_init(parent_pid: int) -> None:
    """Set up a local worker process: ignore Ctrl-C (the parent stops the pool), clean
    up on SIGTERM, and exit as soon as the parent is gone.

    A pool worker blocks on its task queue, whose write end it holds itself, and the
    forkserver between it and the parent lives as long as any worker does, so neither
    would ever notice the parent's death. A daemon thread waits on the sentinel that
    multiprocessing gives each child (a pipe whose other end only the parent holds:
    it reads end-of-file the moment the parent dies, even while the parent is an
    unreaped zombie), else polls every :data:`PARENT_POLL_S` s.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_now)
    parent = multiprocessing.parent_process()
    sentinel = getattr(parent, "sentinel", None)

    def watch() -> None:
        if sentinel is not None:
            multiprocessing.connection.wait([sentinel])
        else:
            while _alive(parent_pid):
                threading.Event().wait(PARENT_POLL_S)
        _exit_now()

    threading.Thread(target=watch, name="mountopt-parent-watch", daemon=True).start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, PermissionError):  # gone, or the pid was reused
        return False
    return True


def _exit_now(*_: Any) -> None:
    """Leave at once (no queue flushing), removing this worker's JIT folders first."""
    with contextlib.suppress(Exception):
        while _JIT_DIRS:
            shutil.rmtree(_JIT_DIRS.pop(), ignore_errors=True)
    os._exit(1)


# -- runners -----------------------------------------------------------------------------
def run_serial(tasks: Sequence[ChunkTask], record: RecordFn) -> None:
    """Solve the chunks here, recording each row as it finishes."""
    with interrupt_guard():
        for task in tasks:
            last = len(task.points) - 1
            for i, row in enumerate(solve_points(task)):
                record([row], i == last)


def run_processes(tasks: Sequence[ChunkTask], jobs: int, record: RecordFn) -> None:
    """Solve the chunks in ``jobs`` local worker processes, recording each chunk.

    On any exception here (Ctrl-C included) the workers are terminated at once, not
    left to finish their chunks.
    """
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["mountopt.runs.sweep.runner"])
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_worker_init,
                               initargs=(os.getpid(),))
    try:
        with interrupt_guard():
            pending = {pool.submit(solve_chunk, t) for t in tasks}
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    record(fut.result(), True)
    except BaseException:
        # ProcessPoolExecutor has no public way to stop running work (3.14 adds
        # terminate_workers()); its process table is the one handle.
        for proc in list(getattr(pool, "_processes", {}).values()):
            with contextlib.suppress(Exception):
                proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()


def run_dask(tasks: Sequence[ChunkTask], scheduler: Any, record: RecordFn) -> None:
    """Solve the chunks on a Dask cluster (address ``tcp://host:8786`` or a Client)."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise MountoptInputError("--scheduler: needs dask[distributed] "
                                 "(pip install 'mountopt[dask]')") from None
    own = not isinstance(scheduler, Client)
    if own:
        try:
            client = Client(scheduler, timeout="20s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            msg = " ".join(str(err).split())[:200]
            raise MountoptInputError(f"--scheduler {scheduler}: cannot connect ({msg})"
                                     ) from None
    else:
        client = scheduler
    futures = []
    try:
        futures = client.map(solve_chunk, list(tasks), pure=False)
        with client.as_current():
            for fut in as_completed(futures):
                record(fut.result(), True)
    finally:
        client.cancel(futures)  # no-op for finished ones; frees the rest on an error
        if own:
            client.close()
