"""Benchmark of ``mountopt sweep``: mounts.k x mounts.c grids at 3000 r/min.

Run as ``python benchmarks/sweep.py`` (10-20 minutes on 2 cores; ``--quick`` skips
the serial 400-point and the 1600-point runs). Writes
``results/benchmarks/sweep.csv`` (one row per run, appended as each run finishes)
and prints a summary. Measured:

* the one-off cost per worker: model + CollocationSolver build, jit off and on (with
  jit the C compile happens in the solver build);
* 10 x 10, 20 x 20 and 40 x 40 sweeps (100, 400, 1600 points; mounts.k
  1e5..1e6 log-spaced, mounts.c 500..5000) serial and with ``jobs=2``, jit off and on:
  wall time (plan to finished table, as the CLI does it, each run starting with cold
  workers), points per second, and the cost per point from a linear fit
  ``t = a + b n`` over the sizes run (``a``: start-up and compile, ``b``: per point);
* runs projected to take more than ``MAX_RUN_S`` are not run; their time is the
  projection from the fit of the smaller sizes (``projected`` = True).

Targets: the 400-point sweep in <= 10 s with ``jobs=2``; cost linear in the number
of points. Timings on a shared machine are noisy; the load average at the start of
each run is recorded.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import tempfile
import time
from datetime import date
from pathlib import Path

import numpy as np
import pandas as pd

from mountopt.engine import load_engine
from mountopt.sweep import runner as sweep_runner
from mountopt.sweep import sweep

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks" / "sweep.csv"
RPM = 3000.0
MAX_RUN_S = 300.0
TARGET_400_JOBS2_S = 10.0


def grid(n_side: int) -> dict[str, np.ndarray]:
    return {"mounts.k": np.geomspace(1e5, 1e6, n_side),
            "mounts.c": np.linspace(500.0, 5000.0, n_side)}


def cpu_seconds() -> float:
    """CPU time of this process and its waited-for children (the C compiler), s."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def build_cost(jit: bool) -> tuple[float, float]:
    """(wall, CPU) seconds to build the model and the collocation solver, fresh cache."""
    sweep_runner._SOLVERS.clear()
    engine = load_engine()
    from mountopt.engine import engine_to_toml

    t0, c0 = time.perf_counter(), cpu_seconds()
    sweep_runner.cached_solver(engine, engine_to_toml(engine) + "#bench", jit)
    seconds, cpu = time.perf_counter() - t0, cpu_seconds() - c0
    sweep_runner._SOLVERS.clear()
    return seconds, cpu


def run(n_side: int, jobs: int, jit: bool) -> dict:
    sweep_runner._SOLVERS.clear()  # every run starts cold, like a new CLI process
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), cpu_seconds()
        df = sweep(None, grid(n_side), speeds_rpm=[RPM], jobs=jobs, jit=jit,
                   out=Path(tmp) / "sweep.csv")
        wall, cpu = time.perf_counter() - t0, cpu_seconds() - c0
    stats = df.attrs["sweep"]
    n = n_side * n_side
    return {"points": n, "jobs": jobs, "jit": jit, "wall_s": wall, "points_per_s": n / wall,
            "solved": stats["solved"], "failed": stats["failed"],
            "median_solve_s": float(df["solve_time_s"].median()),
            "median_iterations": float(df["iterations"].median()),
            "projected": False, "load_avg_1min": load,
            # worker processes' CPU is not visible here: only serial runs have it
            "cpu_s": cpu if jobs == 1 else float("nan")}


def fit(rows: list[dict]) -> tuple[float, float] | None:
    """(a, b) of t = a + b n over measured rows, or None with fewer than two sizes."""
    meas = [r for r in rows if not r["projected"]]
    if len({r["points"] for r in meas}) < 2:
        return None
    n = np.array([r["points"] for r in meas], float)
    t = np.array([r["wall_s"] for r in meas])
    b, a = np.polyfit(n, t, 1)
    return float(a), float(b)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="skip the serial 400-point and all 1600-point runs")
    args = parser.parse_args()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    results: list[dict] = []
    common = {"date": str(date.today()), "machine": platform.machine(),
              "cpus": os.cpu_count()}

    def save() -> None:
        pd.DataFrame([{**common, **r} for r in results]).to_csv(OUT, index=False)

    build_cpu = {}
    for jit in (False, True):
        load = os.getloadavg()[0]
        cost, cpu = build_cost(jit)
        build_cpu[jit] = cpu
        results.append({"case": "build model + solver (one worker)", "points": 0,
                        "jobs": 1, "jit": jit, "wall_s": cost, "cpu_s": cpu,
                        "projected": False, "load_avg_1min": load})
        print(f"build, jit {'on ' if jit else 'off'}: {cost:6.1f} s ({cpu:.1f} s CPU)",
              flush=True)
        save()
    sides = [10, 20, 40]
    configs = [(1, False), (2, False), (2, True), (1, True)]
    for jobs, jit in configs:
        series: list[dict] = []
        for side in sides:
            n = side * side
            skip = args.quick and (n > 400 or (jobs == 1 and n > 100 and not jit))
            line = fit(series)
            guess = line[0] + line[1] * n if line else None
            case = f"{side}x{side} sweep, {'serial' if jobs == 1 else f'jobs={jobs}'}"
            if skip or (guess is not None and guess > MAX_RUN_S):
                if line is None:
                    continue
                row = {"points": n, "jobs": jobs, "jit": jit, "wall_s": guess,
                       "points_per_s": n / guess, "projected": True}
                print(f"{case:26s} jit {'on ' if jit else 'off'}: projected "
                      f"{guess:7.1f} s ({n / guess:5.1f} points/s)", flush=True)
            else:
                row = run(side, jobs, jit)
                print(f"{case:26s} jit {'on ' if jit else 'off'}: {row['wall_s']:7.1f} s "
                      f"({row['points_per_s']:5.1f} points/s, median solve "
                      f"{row['median_solve_s'] * 1e3:.0f} ms, load {row['load_avg_1min']:.1f})",
                      flush=True)
            row["case"] = case
            series.append(row)
            results.append(row)
            save()
        line = fit(series)
        if line:
            for row in series:
                row["fit_startup_s"], row["fit_per_point_s"] = line
            print(f"    linear fit: {line[0]:.1f} s + {line[1] * 1e3:.1f} ms per point",
                  flush=True)
            save()
    # On a shared machine the wall times mix in other users' load. From the serial
    # runs' CPU time: per-point CPU cost b (fit of cpu_s against points) and the
    # estimate for an idle machine with J free cores: build CPU + n b / J.
    for jit in (False, True):
        serial = [r for r in results if r["jobs"] == 1 and r["jit"] == jit
                  and r["points"] > 0 and not r["projected"]]
        if len({r["points"] for r in serial}) < 2:
            continue
        b, _ = np.polyfit([r["points"] for r in serial], [r["cpu_s"] for r in serial], 1)
        for r in results:
            if r["jit"] == jit and r["points"] > 0:
                r["cpu_per_point_s"] = float(b)
                r["idle_estimate_s"] = build_cpu[jit] + r["points"] * b / r["jobs"]
        print(f"CPU per point, jit {'on ' if jit else 'off'}: {b * 1e3:.0f} ms; idle "
              f"2-core estimate for 400 points, jobs=2: "
              f"{build_cpu[jit] + 400 * b / 2:.1f} s", flush=True)
    save()
    best = [r for r in results if r["points"] == 400 and r["jobs"] == 2]
    for r in best:
        verdict = "meets" if r["wall_s"] <= TARGET_400_JOBS2_S else "misses"
        print(f"400 points, jobs=2, jit {'on' if r['jit'] else 'off'}: {r['wall_s']:.1f} s "
              f"({verdict} the {TARGET_400_JOBS2_S:.0f} s target)")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
