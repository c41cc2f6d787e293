"""Shared helpers of the Karabulut (2012) figure studies.

Every study script imports this module (``import common`` with the script's folder on
``sys.path``). Model, solver, periodic solutions and the start-up run are built once per
process and cached, so ``run_all.py`` computes the shared start-up transient only once.

Plots use matplotlib's Agg canvas directly (``Figure`` + ``FigureCanvasAgg``): no pyplot,
no display, no global backend switch.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cache, partial
from pathlib import Path

import numpy as np
import pandas as pd

from mountopt.description.engine import load_engine
from mountopt.metrics import compute_metrics
from mountopt.model import build_model, paper, system
from mountopt.solvers.periodic import CYCLE, CollocationSolver, OperatingPoint
from mountopt.solvers.periodic.continuation import continuation
from mountopt.solvers.simulate import Simulator, simulate_startup

REPO = Path(__file__).resolve().parents[2]
DEFAULT_OUT = REPO / "results" / "karabulut2012"

RPM = 30 / np.pi  # rad/s -> r/min
K_PAPER = 250000.0  # N/m, Table 2 mount stiffness
TARGET_RPM = 3000.0  # the paper's steady running speed
#: The start-up run applies the load when the crank speed first passes this (rad/s).
LOAD_SPEED = TARGET_RPM / RPM
#: Crank rotation (rad) the start-up run covers: the paper's figures reach ~570 rad.
RUN_ANGLE = 600.0
#: Window of crank rotation (rad) read as "steady running" in the transient: the
#: paper's insets of Figures 7, 9-12 sit at 502-570 rad.
STEADY_WINDOW = (502.65, 570.0)
#: Gas pressure and crankcase pressure off: the block driven by inertia forces only.
GAS_OFF = {"gas.file": None, "gas.a": [0.0, 0.0], "gas.b": [0.0],
           "operation.crankcase_pressure": 0.0}


#: A reading of the paper's garbled eqs (19) and (23): (crank_inertia,
#: counterweight_speed) of :func:`mountopt.model.paper.equations`; None: the model's.
Reading = tuple[str, str] | None
MODEL_READING = ("absolute", "relative")


# -- models and solvers (cached) ------------------------------------------------------
@contextmanager
def paper_reading(reading: Reading) -> Iterator[None]:
    """Build ``paper``-formulation models with another reading of eqs (19) and (23).

    ``build_model`` looks the formulation up in ``system.FORMULATIONS`` when called;
    this swaps the paper entry for the duration of the ``with`` block only.
    """
    if reading is None or tuple(reading) == MODEL_READING:
        yield
        return
    crank_inertia, counterweight_speed = reading
    saved = system.FORMULATIONS["paper"]
    system.FORMULATIONS["paper"] = partial(paper.equations, crank_inertia=crank_inertia,
                                           counterweight_speed=counterweight_speed)
    try:
        yield
    finally:
        system.FORMULATIONS["paper"] = saved


def _freeze(overrides: dict | None) -> tuple:
    return tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                        for k, v in (overrides or {}).items()))


def _thaw(frozen: tuple) -> dict:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in frozen}


def _norm(reading: Reading) -> Reading:
    return None if reading is None or tuple(reading) == MODEL_READING else tuple(reading)


@cache
def _model(frozen: tuple, reading: Reading = None):
    with paper_reading(reading):
        return build_model(load_engine(None, _thaw(frozen)))


def model(overrides: dict | None = None, reading: Reading = None):
    """The built-in engine's model with ``{engine key: value}`` overrides (cached);
    ``reading``: another reading of the paper's eqs (19) and (23) (:func:`paper_reading`)."""
    return _model(_freeze(overrides), _norm(reading))


@cache
def _solver(frozen: tuple, reading: Reading = None) -> CollocationSolver:
    return CollocationSolver(_model(frozen, reading))


def solver(overrides: dict | None = None, reading: Reading = None) -> CollocationSolver:
    """Collocation solver (default mesh) for ``model(overrides, reading)`` (cached)."""
    return _solver(_freeze(overrides), _norm(reading))


@cache
def _periodic(frozen: tuple, rpm: float, reading: Reading = None):
    return _solver(frozen, reading).solve(OperatingPoint.from_rpm(rpm)).require_converged()


def periodic(rpm: float = TARGET_RPM, overrides: dict | None = None,
             reading: Reading = None):
    """Converged periodic steady state at ``rpm`` (load torque = what holds the speed)."""
    return _periodic(_freeze(overrides), float(rpm), _norm(reading))


def sweep(rpms, overrides: dict | None = None, start_rpm: float = TARGET_RPM) -> list:
    """Periodic solutions at ``rpms`` by continuation outward from ``start_rpm``.

    Returns the solutions in the order of ``rpms`` (unconverged ones included, flagged).
    Cached: the same sweep asked for twice in one process is solved once.
    """
    return list(_sweep(tuple(float(r) for r in rpms), _freeze(overrides), float(start_rpm)))


@cache
def _sweep(rpms: tuple, frozen: tuple, start_rpm: float) -> tuple:
    overrides = _thaw(frozen)
    s = solver(overrides)
    up = sorted(r for r in rpms if r >= start_rpm)
    down = sorted((r for r in rpms if r < start_rpm), reverse=True)
    out = {}
    for branch in (up, down):
        prev = periodic(start_rpm, overrides)
        for r in branch:
            # Warm start from the neighbour; on failure let continuation() bridge the step
            # (halving it) from the last converged point.
            op = OperatingPoint.from_rpm(r)
            sol = s.solve(op, warm=prev)
            if not sol.converged:
                sol = list(continuation(
                    s, [OperatingPoint(speed_rad_s=prev.mean_speed), op]))[-1]
            out[r] = sol
            if sol.converged:
                prev = sol
    return tuple(out[r] for r in rpms)


# -- the paper's start-up run ---------------------------------------------------------
@dataclass
class StartupRun:
    """The start-up transient of Figures 7, 9, 10 and 13 (and its settings)."""

    table: pd.DataFrame
    load_torque: float
    load_at_s: float
    load_at_angle: float
    startup_end_s: float
    elapsed_s: float
    free: pd.DataFrame  # the unloaded run-up (1 s) used to time the load

    def steady(self, window: tuple[float, float] = STEADY_WINDOW) -> pd.DataFrame:
        """Rows with the crank angle inside ``window`` (rad): the steady-running part."""
        a = self.table["crank_angle_rad"]
        return self.table[(a >= window[0]) & (a <= window[1])]


#: CVODES tolerances (relative, absolute) of the start-up run: the Simulator's defaults.
#: :func:`transient_tolerances` tightens them, for an a-posteriori estimate of the run's
#: global error (tests/test_studies_karabulut2012.py).
TRANSIENT_TOLERANCES = (1e-8, 1e-10)


@contextmanager
def transient_tolerances(rtol: float, atol: float) -> Iterator[None]:
    """Run the start-up transients at other CVODES tolerances inside the ``with`` block
    (the cached runs are dropped on entry and exit; periodic solutions are kept: they do
    not depend on CVODES)."""
    global TRANSIENT_TOLERANCES
    saved = TRANSIENT_TOLERANCES
    TRANSIENT_TOLERANCES = (float(rtol), float(atol))
    _simulator.cache_clear()
    _startup_run.cache_clear()
    try:
        yield
    finally:
        TRANSIENT_TOLERANCES = saved
        _simulator.cache_clear()
        _startup_run.cache_clear()


@cache
def _simulator(reading: Reading = None) -> Simulator:
    rtol, atol = TRANSIENT_TOLERANCES
    return Simulator(model(reading=reading), rtol=rtol, atol=atol)


def startup_run(load_torque: float | None = None, reading: Reading = None) -> StartupRun:
    """The start-up run of the paper's Figures 7, 9, 10 and 13 (cached; see
    :func:`_startup_run`), with the model's or another ``reading`` of eqs (19), (23)."""
    return _startup_run(None if load_torque is None else float(load_torque), _norm(reading))


@cache
def _startup_run(load_torque: float | None, reading: Reading) -> StartupRun:
    """Start-up moment 50 N m for 0..1 rad, unloaded run-up, then the load.

    The load (default: the periodic solver's load torque for 3000 r/min, 35.54 N m;
    the paper quotes 35 N m) is applied when the crank speed first exceeds
    ``LOAD_SPEED`` (314.16 rad/s), found from an unloaded run first. The run covers
    ``RUN_ANGLE`` rad of crank rotation at the paper's output step 1/5000 s.
    """
    t0 = time.perf_counter()
    m, sim = model(reading=reading), _simulator(reading)
    load = (periodic(TARGET_RPM, reading=reading).load_torque if load_torque is None
            else float(load_torque))
    free = simulate_startup(m, t_end=1.0, load_torque=0.0, load_at=1.0, simulator=sim)
    tb = free.table
    i = int(np.argmax(tb["crank_speed_rad_s"].to_numpy() > LOAD_SPEED))
    if tb["crank_speed_rad_s"].iloc[i] <= LOAD_SPEED:
        raise RuntimeError("the unloaded run-up did not reach 3000 r/min within 1 s")
    load_at, angle_at = float(tb["time_s"].iloc[i]), float(tb["crank_angle_rad"].iloc[i])
    t_end = load_at + (RUN_ANGLE - angle_at) / LOAD_SPEED + 0.05
    run = simulate_startup(m, t_end=t_end, load_torque=load, load_at=load_at, simulator=sim)
    return StartupRun(table=run.table, load_torque=load, load_at_s=load_at,
                      load_at_angle=angle_at, startup_end_s=run.startup_end_s,
                      elapsed_s=time.perf_counter() - t0, free=tb)


# -- periodic helpers -----------------------------------------------------------------
def tiled(sol, cycles: int = 3) -> pd.DataFrame:
    """The periodic samples repeated over ``cycles`` cycles (crank angle continued)."""
    s = sol.samples()
    parts = []
    for j in range(cycles):
        p = s.copy()
        p["crank_angle_rad"] = p["crank_angle_rad"] + j * CYCLE
        p["time_s"] = p["time_s"] + j * sol.period
        parts.append(p)
    return pd.concat(parts, ignore_index=True)


def at_crank_angle(sol, column: str, angle: np.ndarray) -> np.ndarray:
    """A periodic signal evaluated at (any) crank angles by periodic interpolation."""
    s = sol.samples()
    th = s["crank_angle_rad"].to_numpy()
    v = s[column].to_numpy()
    return np.interp(np.mod(angle, CYCLE), th, v, period=CYCLE)


def metrics(sol) -> dict:
    return compute_metrics(sol, spectra=True)


def half_and_ptp(values) -> tuple[float, float]:
    """((max - min) / 2, max - min) of a signal."""
    ptp = float(np.ptp(np.asarray(values)))
    return ptp / 2, ptp


# -- output ---------------------------------------------------------------------------
def figure(nrows: int = 1, ncols: int = 1, size=(8, 5), **kw):
    """A Figure on an Agg canvas and its axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, **kw)


def out_dir(path: str | Path | None) -> Path:
    d = DEFAULT_OUT if path is None else Path(path)
    d.mkdir(parents=True, exist_ok=True)
    return d


def save(fig, table: pd.DataFrame, outdir: Path, stem: str, dpi: int = 120
         ) -> dict[str, Path]:
    """Write ``<stem>.png`` and ``<stem>.csv`` into ``outdir``; return their paths."""
    png, csv = outdir / f"{stem}.png", outdir / f"{stem}.csv"
    fig.savefig(png, dpi=dpi)
    table.to_csv(csv, index=False, float_format="%.10g")
    return {"png": png, "csv": csv}


def cli(main, description: str):
    """Command line of a study script: ``[OUTDIR] [--quick]``."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("outdir", nargs="?", default=None,
                    help=f"output directory (default {DEFAULT_OUT.relative_to(REPO)})")
    ap.add_argument("--quick", action="store_true", help="fewer points (for tests)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    res = main(args.outdir, quick=args.quick)
    for key, value in res.get("summary", {}).items():
        print(f"{key}: {value:.6g}" if isinstance(value, float) else f"{key}: {value}")
    for kind in ("png", "csv"):
        if kind in res:
            print(f"wrote {res[kind]}")
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return res
