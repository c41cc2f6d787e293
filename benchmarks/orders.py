"""Benchmark of the order map: 43 speeds 800..5000 r/min by continuation.

Run as ``python benchmarks/orders.py`` (about a minute on 2 cores). Prints a table
and writes ``results/benchmarks/orders.csv``. For the built-in engine and the
default collocation mesh, with the model's JIT off and on:

* set-up: model build, solver build (with JIT: the compile on first use) and one
  throw-away solve (with JIT on, the C compile happens here, once);
* the order map itself (:func:`mountopt.runs.orders.order_map`, transmitted force): wall
  time of the whole map (continuation from a cold start at 800 r/min, each later
  speed warm-started from the previous one, plus the spectrum of every solution),
  Newton iterations in total and per speed, and the number of converged speeds;
* a check that the map row at 3000 r/min equals the spectrum of a direct cold solve
  there (to 1e-7 of the largest amplitude; see tests/test_orders.py);
* target: the map (excluding the one-off set-up) in <= 5 s -> PASS/MISS per JIT
  setting; CPU time of the process is reported beside the wall time (the machine
  may be shared: CasADi runs on one core, so CPU time is the wall time without
  contention);
* for information (not the target, not what ``order_map`` does): the same speeds
  with a secant predictor (warm start extrapolated linearly from the last two
  solutions) instead of continuation's copy of the last solution, to show what a
  better predictor in ``periodic.continuation`` would save.

Options: ``--jit off|on|both`` (default both), ``--out`` another CSV. Timings on a
shared machine are noisy; the load average at start is written to the CSV.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from datetime import date
from pathlib import Path

import casadi as ca
import numpy as np
import pandas as pd

from mountopt.description.engine import load_engine
from mountopt.metrics import order_spectrum
from mountopt.model import build_model
from mountopt.runs.orders import order_columns, order_map, order_row
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

SPEEDS = np.linspace(800.0, 5000.0, 43)
TARGET_S = 5.0
CHECK_RPM = 3000.0
CHECK_RTOL = 1e-7
OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks" / "orders.csv"


class Table:
    def __init__(self):
        self.rows = []

    def add(self, quantity, setting, value, unit, note=""):
        self.rows.append({"quantity": quantity, "setting": setting, "value": value,
                          "unit": unit, "note": note, "load_avg_1min": os.getloadavg()[0]})
        v = f"{value:.4g}" if isinstance(value, float) else str(value)
        print(f"  {quantity:<40} {setting:<8} {v:>12} {unit:<6} {note}", flush=True)


def run_one(tab: Table, jit: bool) -> bool:
    tag = f"jit {'on' if jit else 'off'}"
    engine = load_engine()
    t0 = time.perf_counter()
    model = build_model(engine, jit=jit)
    solver = CollocationSolver(model)
    warm_up = solver.solve(OperatingPoint.from_rpm(SPEEDS[0])).require_converged()
    t_setup = time.perf_counter() - t0
    tab.add("set-up (build, first solve)", tag, t_setup, "s",
            "includes the C compile" if jit else "")
    del warm_up
    sols: list = []
    t0, c0 = time.perf_counter(), time.process_time()
    table = order_map(solver, SPEEDS, "transmitted_force", solutions=sols)
    t_map, c_map = time.perf_counter() - t0, time.process_time() - c0
    iters = np.array([s.iterations for s in sols])
    newton = sum(s.solve_time for s in sols)
    n_ok = int(table["converged"].sum())
    tab.add("order map, 43 speeds 800..5000 (wall)", tag, t_map, "s",
            f"{n_ok} of {len(SPEEDS)} converged")
    tab.add("  of which Newton (sum of solve_time)", tag, newton, "s",
            "bridging/retries included in the wall time only")
    tab.add("  CPU time of the process", tag, c_map, "s",
            "PASS" if c_map <= TARGET_S else "MISS")
    tab.add("  per speed (wall)", tag, t_map / len(SPEEDS), "s")
    tab.add("  Newton iterations, total", tag, int(iters.sum()), "",
            f"per speed: min {iters.min()}, median {np.median(iters):g}, max {iters.max()}")
    direct = solver.solve(OperatingPoint.from_rpm(CHECK_RPM)).require_converged()
    ref = order_spectrum(direct, direct.samples()["transmitted_force_N"].to_numpy())
    row = table.loc[np.isclose(table["speed_rpm"], CHECK_RPM),
                    order_columns("transmitted_force")].to_numpy(float)[0]
    dev = float(np.max(np.abs(row - ref)) / np.max(ref))
    tab.add(f"map vs direct cold solve at {CHECK_RPM:g}", tag, dev, "rel.",
            "PASS" if dev <= CHECK_RTOL else "MISS")
    ok = t_map <= TARGET_S and n_ok == len(SPEEDS)
    tab.add(f"target map <= {TARGET_S:g} s (wall)", tag, "PASS" if ok else "MISS", "",
            f"factor {t_map / TARGET_S:.2f}")
    t0, c0 = time.perf_counter(), time.process_time()
    s_iters, s_ok = secant_map(solver, SPEEDS)
    t_sec, c_sec = time.perf_counter() - t0, time.process_time() - c0
    tab.add("info: secant predictor (wall)", tag, t_sec, "s",
            f"{s_ok} of {len(SPEEDS)} converged; CPU {c_sec:.3g} s")
    tab.add("info: secant predictor, Newton iterations", tag, int(s_iters.sum()), "",
            f"per speed: min {s_iters.min()}, median {np.median(s_iters):g}, "
            f"max {s_iters.max()}")
    return ok


def secant_map(solver, speeds):
    """The speeds with warm starts extrapolated from the last two solutions (and the
    spectrum of each, as order_map computes). (iterations per speed, converged)."""
    prev = prev2 = None
    iters, n_ok = [], 0
    for rpm in speeds:
        op = OperatingPoint.from_rpm(rpm)
        if prev is not None and prev2 is not None:
            r = (op.speed_rad_s - prev.mean_speed) / (prev.mean_speed - prev2.mean_speed)
            warm = prev.raw + r * (prev.raw - prev2.raw)
        else:
            warm = prev
        sol = solver.solve(op, warm=warm)
        if not sol.converged:  # fall back to continuation's warm start
            sol = solver.solve(op, warm=prev)
        iters.append(sol.iterations)
        if sol.converged:
            order_row(sol, "transmitted_force")
            n_ok += 1
            prev, prev2 = sol, prev
    return np.array(iters), n_ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Benchmark of the order map.")
    ap.add_argument("--jit", choices=("off", "on", "both"), default="both")
    ap.add_argument("--out", type=Path, default=OUT, help=f"CSV (default {OUT})")
    args = ap.parse_args(argv)
    load_avg = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"mountopt order-map benchmark, {date.today()}, {platform.node()}, "
          f"{os.cpu_count()} cores, casadi {ca.__version__}, load average {load_avg:.2f}")
    tab = Table()
    tab.add("machine", "", f"{os.cpu_count()} cores, {platform.machine()}", "",
            f"{date.today()}, casadi {ca.__version__}, python {platform.python_version()}")
    tab.add("load average at start", "", float(load_avg), "")
    s = CollocationSolver.__init__.__defaults__
    tab.add("collocation mesh", "", f"{s[0]} x {s[1]} {s[2]}", "",
            "solver default (n_intervals x degree scheme)")
    for jit in {"off": (False,), "on": (True,), "both": (False, True)}[args.jit]:
        run_one(tab, jit)
    out = args.out.resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(tab.rows).to_csv(out, index=False)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
