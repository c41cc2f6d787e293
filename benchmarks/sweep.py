"""Benchmark of ``mountopt sweep``: mounts.k x mounts.c grids at 3000 r/min.

Run as ``python benchmarks/sweep.py`` (3-5 minutes on 2 cores; ``--quick`` skips the
10 000-point run). Writes ``results/benchmarks/sweep.csv`` (one row per run, written
as each run finishes, each with the 1-minute load average at its start) and prints a
summary. Every run goes through :func:`mountopt.runs.sweep.sweep` as the CLI does (plan,
workers started fresh, table written), mounts.k 1e5..1e6 log-spaced x mounts.c
500..5000:

* 400 points, ``jobs=2``, JIT on, first run: an empty compile cache (every worker
  compiles or waits for the other's compile);
* 100, 400, 1600 and 10 000 points, ``jobs=2``, JIT on, cache filled; 100 and 400
  serial; 400 with ``jobs=2`` and JIT off, for reference;
* wall time, points per second, median Newton time and iterations per point, the
  peak resident memory (VmHWM, sampled from ``/proc``) of this process (plan,
  recorder, the returned table: grows with the points by design) and of the largest
  worker (must stay flat), and a linear fit ``t = a + b n`` of the ``jobs=2`` JIT runs (start-up
  and cost per point; the cost is linear if the fit's residuals are small).

Targets (issue 12): 400 points with ``jobs=2`` <= 3 s (cache filled) and <= 8 s on a
first run; 10 000 points <= 60 s; cost linear in the points; memory flat.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import threading
import time
from datetime import date
from pathlib import Path

import numpy as np
import pandas as pd

from mountopt.runs.sweep import runner as sweep_runner
from mountopt.runs.sweep import sweep

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks" / "sweep.csv"
RPM = 3000.0
TARGET_400_S, TARGET_400_FIRST_S, TARGET_10K_S = 3.0, 8.0, 60.0


def grid(n: int) -> dict[str, np.ndarray]:
    side = int(round(np.sqrt(n)))
    return {"mounts.k": np.geomspace(1e5, 1e6, side),
            "mounts.c": np.linspace(500.0, 5000.0, side)}


class PeakMemory:
    """Peak resident memory (VmHWM) of this process and every descendant, sampled."""

    def __init__(self):
        self.peak: dict[int, int] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _descendants(self) -> list[int]:
        parents = {}
        for d in os.listdir("/proc"):
            if d.isdigit():
                try:
                    with open(f"/proc/{d}/stat") as f:
                        parents[int(d)] = int(f.read().rsplit(")", 1)[1].split()[1])
                except (OSError, IndexError, ValueError):
                    pass
        mine, todo = {os.getpid()}, [os.getpid()]
        while todo:
            p = todo.pop()
            for c, pp in parents.items():
                if pp == p and c not in mine:
                    mine.add(c)
                    todo.append(c)
        return sorted(mine)

    def _sample(self) -> None:
        for pid in self._descendants():
            try:
                with open(f"/proc/{pid}/status") as f:
                    for line in f:
                        if line.startswith("VmHWM:"):
                            kb = int(line.split()[1])
                            self.peak[pid] = max(self.peak.get(pid, 0), kb)
            except OSError:
                pass

    def _run(self) -> None:
        while not self._stop.wait(0.25):
            self._sample()

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._sample()
        self._stop.set()
        self._thread.join()

    @property
    def main_mb(self) -> float:
        """This process: the plan, the recorder and the returned table."""
        return self.peak.get(os.getpid(), 0) / 1024

    @property
    def worker_mb(self) -> float:
        """The largest other process (a worker; the forkserver is smaller)."""
        return max((v for k, v in self.peak.items() if k != os.getpid()), default=0) / 1024


def run(n: int, jobs: int, jit: bool, case: str) -> dict:
    sweep_runner._SOLVERS.clear()  # every run starts cold, like a new CLI process
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp, PeakMemory() as mem:
        t0 = time.perf_counter()
        df = sweep(None, grid(n), speeds_rpm=[RPM], jobs=jobs, jit=jit,
                   out=Path(tmp) / "sweep.csv")
        wall = time.perf_counter() - t0
    sweep_runner._SOLVERS.clear()
    stats = df.attrs["sweep"]
    return {"case": case, "points": len(df), "jobs": jobs, "jit": jit, "wall_s": wall,
            "points_per_s": len(df) / wall, "solved": stats["solved"],
            "failed": stats["failed"], "median_solve_s": float(df["solve_time_s"].median()),
            "median_iterations": float(df["iterations"].median()),
            "peak_rss_main_mb": mem.main_mb, "peak_rss_worker_mb": mem.worker_mb,
            "load_avg_1min": load}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the 10 000-point run")
    args = parser.parse_args()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    common = {"date": str(date.today()), "machine": platform.machine(),
              "cpus": os.cpu_count()}
    rows: list[dict] = []

    def record(row: dict) -> None:
        rows.append(row)
        pd.DataFrame([{**common, **r} for r in rows]).to_csv(OUT, index=False)
        print(f"{row['case']:34s} {row['points']:6d} pts: {row['wall_s']:7.2f} s "
              f"({row['points_per_s']:6.0f}/s, median Newton "
              f"{row['median_solve_s'] * 1e3:.1f} ms, {row['median_iterations']:.0f} it., "
              f"peak RSS main {row['peak_rss_main_mb']:.0f} MB, worker "
              f"{row['peak_rss_worker_mb']:.0f} MB, load {row['load_avg_1min']:.2f})",
              flush=True)

    old = os.environ.get("MOUNTOPT_CACHE")
    with tempfile.TemporaryDirectory(prefix="mountopt_cache_") as cache:
        os.environ["MOUNTOPT_CACHE"] = cache  # empty: the first run compiles
        try:
            record(run(400, 2, True, "first run (empty cache), jobs=2"))
            sizes = [100, 400, 1600] + ([] if args.quick else [10_000])
            for n in sizes:
                record(run(n, 2, True, "jobs=2, jit"))
            for n in (100, 400):
                record(run(n, 1, True, "serial, jit"))
            record(run(400, 2, False, "jobs=2, no jit"))
        finally:
            if old is None:
                os.environ.pop("MOUNTOPT_CACHE", None)
            else:
                os.environ["MOUNTOPT_CACHE"] = old
    series = [r for r in rows if r["case"] == "jobs=2, jit"]
    n = np.array([r["points"] for r in series], float)
    t = np.array([r["wall_s"] for r in series])
    b, a = np.polyfit(n, t, 1)
    worst = float(np.max(np.abs(t - (a + b * n)) / t))
    print(f"linear fit (jobs=2, jit): {a:.2f} s + {b * 1e3:.2f} ms per point; largest "
          f"relative deviation {worst:.2f}")
    for r in rows:
        r["fit_startup_s"], r["fit_per_point_s"], r["fit_worst_rel"] = a, b, worst
    verdicts = []

    def verdict(label, value, target):
        ok = value <= target
        verdicts.append({"case": f"target: {label} <= {target:g} s", "points": 0,
                         "wall_s": value, "note": f"{'PASS' if ok else 'MISS'}, factor "
                         f"{value / target:.2f}", "load_avg_1min": os.getloadavg()[0]})
        print(f"{'PASS' if ok else 'MISS'}: {label}: {value:.2f} s vs {target:g} s "
              f"(factor {value / target:.2f})")

    def wall(case, points):
        return next(r["wall_s"] for r in rows if r["case"] == case and r["points"] == points)

    verdict("400 points, jobs=2, cache filled", wall("jobs=2, jit", 400), TARGET_400_S)
    verdict("400 points, jobs=2, first run", wall("first run (empty cache), jobs=2", 400),
            TARGET_400_FIRST_S)
    if not args.quick:
        verdict("10 000 points, jobs=2", wall("jobs=2, jit", 10_000), TARGET_10K_S)
    rows.extend(verdicts)
    pd.DataFrame([{**common, **r} for r in rows]).to_csv(OUT, index=False)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
