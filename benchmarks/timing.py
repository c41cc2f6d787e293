"""What the benchmark scripts share: the median of repeated timings and a table that
prints each row as it is measured and keeps it for the CSV.

The scripts run as ``python benchmarks/<name>.py``, so this module is imported from
the scripts' own folder.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from datetime import date

import casadi as ca


def load_avg() -> float:
    """The one-minute load average (NaN where the platform has none)."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


def derived_files() -> set[str]:
    """The files of the derived-Function cache (mountopt.infra.fncache) now: the difference
    before and after a build says how many derivations it ran (the rest it loaded)."""
    from mountopt.infra import fncache

    return {p.name for p in fncache.folder().glob("*.casadi.z")} if fncache.enabled() \
        else set()


def median_time(f, repeats: int) -> float:
    """Median wall time of ``repeats`` calls of ``f()``, s."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return float(statistics.median(times))


class Table:
    """Rows ``quantity, setting, value, unit, repeats, note, load_avg_1min``, each
    printed as it is added (column widths ``widths`` for quantity and setting)."""

    def __init__(self, widths: tuple[int, int] = (44, 10)):
        self.rows: list[dict] = []
        self.widths = widths

    def add(self, quantity, setting, value, unit, repeats=1, note=""):
        self.rows.append({"quantity": quantity, "setting": setting, "value": value,
                          "unit": unit, "repeats": repeats, "note": note,
                          "load_avg_1min": load_avg()})
        v = f"{value:.4g}" if isinstance(value, float) else str(value)
        wq, ws = self.widths
        print(f"  {quantity:<{wq}} {setting:<{ws}} {v:>11} {unit:<5} {note}", flush=True)

    def machine(self) -> None:
        """Rows saying what machine and software the numbers are from."""
        self.add("machine", "", f"{os.cpu_count()} cores, {platform.machine()}", "", 1,
                 f"{date.today()}, casadi {ca.__version__}, python {sys.version.split()[0]}")
        self.add("load average at start", "", load_avg(), "")
