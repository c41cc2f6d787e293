"""Benchmark of tolerance studies and robust design (issue 16), on the planar model.

Run as ``python benchmarks/robust.py`` (2-4 minutes on 2 cores). Prints a table and
writes ``results/benchmarks/robust.csv`` (one row per case, with the 1-minute load
average at its start). Cases and targets:

* ``lhs256``: ``mountopt robust`` with 256 Latin-hypercube samples of mounts.k and
  mounts.c +-15 % and masses.block_mass +-3 % at 3000 r/min, ``jobs=2``: <= 10 s;
* ``sobol1024``: Sobol' indices from 1024 base samples on two inputs (mounts.k and
  mounts.c +-15 %: 1024 x 4 = 4096 solves), ``jobs=2``: <= 60 s;
* ``robust_corners``: ``optimize --robust corners`` of the (k, c) design over the 2^4
  corners of mounts.k, mounts.c +-15 %, masses.block_mass +-3 % and
  masses.block_roll_inertia +-5 % (the default constraints in every corner): <= 20 s,
  by scenario selection (``optimize``'s way with more than four scenarios); beside it,
  for reference, the same problem with all 16 corners in one NLP.

Timings include the sweep workers' start-up and the compile cache being warm (a first
run compiles once, ~1-3 s, cached in $MOUNTOPT_CACHE or ~/.cache/mountopt).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from datetime import date
from pathlib import Path

import pandas as pd

from mountopt.description.engine import load_engine
from mountopt.design import OptimizationSpec
from mountopt.design.problem import DesignProblem, optimize
from mountopt.runs.robust import parse_tolerance, resolve_tolerances
from mountopt.runs.robust.design import scenarios
from mountopt.runs.robust.study import robustness

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks" / "robust.csv"
TARGETS = {"lhs256": 10.0, "sobol1024": 60.0, "robust_corners": 20.0}


def tolset(*specs: str):
    return resolve_tolerances(load_engine(), [parse_tolerance(s) for s in specs])


def case_lhs(tmp: Path) -> dict:
    ts = tolset("mounts.k=+-15%", "mounts.c=+-15%", "masses.block_mass=+-3%")
    t0 = time.perf_counter()
    res = robustness(ts, "lhs", 256, out=tmp / "lhs.csv", jobs=2, jit="on")
    wall = time.perf_counter() - t0
    s = res.summary["transmitted_force_amplitude_N"]
    return {"points": len(res.table), "failed": res.failed, "wall_s": wall,
            "detail": f"force amplitude {s['nominal']:.4g} N nominal, {s['p5']:.4g}.."
                      f"{s['p95']:.4g} N (5-95 %), worst {s['worst']:.4g} N"}


def case_sobol(tmp: Path) -> dict:
    ts = tolset("mounts.k=+-15%", "mounts.c=+-15%")
    t0 = time.perf_counter()
    res = robustness(ts, "sobol", 1024, out=tmp / "sobol.csv", jobs=2, jit="on")
    wall = time.perf_counter() - t0
    idx = res.sobol["transmitted_force_amplitude_N"]
    return {"points": len(res.table), "failed": res.failed, "wall_s": wall,
            "detail": "force amplitude S1/ST: " + ", ".join(
                f"{k} {v['S1']:.3f}+-{v['S1_conf']:.3f}/{v['ST']:.3f}" for k, v in idx.items())}


def _robust_spec():
    ts = tolset("mounts.k=+-15%", "mounts.c=+-15%", "masses.block_mass=+-3%",
                "masses.block_roll_inertia=+-5%")
    return ts, OptimizationSpec(scenarios=scenarios(ts, "corners"), follow=ts.ties)


def _robust_row(result, wall: float, how: str) -> dict:
    worst = result.worst_case("transmitted_force_amplitude_N") if result.converged else None
    design = {k: round(v, 2) for k, v in result.design.items()}
    return {"points": len(result.spec.scenarios), "failed": int(not result.converged),
            "wall_s": wall, "detail": f"{how}: {result.status}, {result.message}; design "
            f"{design}; worst-case force {worst if worst is None else round(worst, 3)} N"}


def case_robust() -> dict:
    """``optimize`` as the CLI runs it: scenario selection over the 16 corners."""
    ts, spec = _robust_spec()
    t0 = time.perf_counter()
    result = optimize(ts.engine, spec)
    return _robust_row(result, time.perf_counter() - t0,
                       f"scenario selection, active {result.active_scenarios}")


def case_robust_one_nlp() -> dict:
    """Reference: all 16 corners in one NLP (no target)."""
    ts, spec = _robust_spec()
    t0 = time.perf_counter()
    problem = DesignProblem(ts.engine, spec)
    build = time.perf_counter() - t0
    result = problem.result(problem.run())
    return _robust_row(result, time.perf_counter() - t0,
                       f"one NLP of 16 scenarios, {result.iterations} IPOPT iterations, "
                       f"build {build:.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, fn in (("lhs256", lambda: case_lhs(Path(tmp))),
                         ("sobol1024", lambda: case_sobol(Path(tmp))),
                         ("robust_corners", case_robust),
                         ("robust_corners_one_nlp", case_robust_one_nlp)):
            load = os.getloadavg()[0]
            row = {"case": name, **fn(), "target_s": TARGETS.get(name, float("nan")),
                   "load_avg_1min": load, "date": date.today().isoformat(),
                   "machine": platform.node(), "cpus": os.cpu_count()}
            row["verdict"] = ("-" if name not in TARGETS else
                              "PASS" if row["wall_s"] <= row["target_s"] else "MISS")
            row["factor"] = row["wall_s"] / row["target_s"]
            rows.append(row)
            print(f"{name:<16} {row['wall_s']:8.2f} s  (target {row['target_s']:g} s: "
                  f"{row['verdict']}, x{row['factor']:.2f}; load {load:.2f})  "
                  f"{row['detail']}", flush=True)
            pd.DataFrame(rows).to_csv(args.out, index=False)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
