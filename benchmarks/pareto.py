"""Benchmark of ``mountopt.runs.pareto.pareto_front``: a 25-point force / block-motion front.

The setting of ``studies/mount_sweeps`` (``mountopt pareto --speed-rpm 1200
--max-fluctuation none --points 25``: k and c free in their default bounds, the
default constraints but the speed-fluctuation bound, the default 60-interval mesh).
Run as ``python benchmarks/pareto.py`` (a few minutes; ``--points N`` and
``--intervals N`` for a smaller run, ``--expand`` to also time the same front with
CasADi's ``expand`` option, i.e. the NLP's functions rewritten as SX expressions,
``--jit`` with the compiled per-point derivative code, ``--jobs N`` also the front cut
into N chains on N processes, ``mountopt pareto --jobs N``). NLP builds load their
derived Functions from ``mountopt.infra.fncache`` when the same problem was built before (the
first run after a code change derives them: about 0.3 s more per build).

Every NLP build, IPOPT solve (with CasADi's per-function timings) and recorded row is
timed by wrapping ``DesignProblem`` and the front's recorder; nothing in the library
is changed. With several chains only this process's builds and solves are timed (the
workers' are not seen), and the front's time is the wall time after the ends.
Writes ``results/benchmarks/pareto.csv``: one row per NLP build (``kind = build``),
per IPOPT solve (``solve``), per front point (``point``: the wall time from the
previous row to this one -- every attempt, the periodic re-solve and the CSV write,
less any NLP build in between) and one ``total`` row per run, with the verdict against
the target (a 25-point front in <= 10 s on this machine, issue 12); ``t`` is
the time of an event from the start of the run, s.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from contextlib import contextmanager
from datetime import date
from pathlib import Path

import casadi as ca
import numpy as np
import pandas as pd

import mountopt.design.problem as problem_mod
import mountopt.runs.pareto as pareto
from mountopt.description.engine import load_engine
from mountopt.design import OptimizationSpec
from mountopt.runs.sweep.recorder import FileRecorder

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks" / "pareto.csv"
TARGET_S = 10.0
RPM = 1200.0
STATS = ("t_wall_nlp_hess_l", "t_wall_nlp_jac_g", "t_wall_nlp_g",
         "t_wall_nlp_f", "t_wall_nlp_grad_f", "n_call_nlp_hess_l", "n_call_nlp_jac_g")


def spec(jit: bool = False) -> OptimizationSpec:
    return OptimizationSpec(speeds_rpm=[RPM], max_fluctuation=None, jit=jit)


@contextmanager
def instrumented(events: list[dict], expand: bool):
    """Time DesignProblem builds and runs and the recorder's rows (patched, restored)."""
    base = pareto.DesignProblem
    t0 = time.perf_counter()

    class Timed(base):
        def __init__(self, engine, spec, n_intervals=None, solver=None):
            start = time.perf_counter()
            super().__init__(engine, spec, n_intervals, solver=solver)
            self.role = ("front, cold-start options" if len(spec.constraints) else
                         f"anchor {spec.target}")
            events.append({"kind": "build", "role": self.role, "t": start - t0,
                           "load_avg_1min": os.getloadavg()[0],
                           "wall_s": time.perf_counter() - start, "nx": len(self.x0),
                           "ng": len(self.lbg)})

        def with_warm_start(self, warm_start=True):
            other = super().with_warm_start(warm_start)
            other.role = ("front, warm-start options" if warm_start else
                          "front, cold-start options")
            return other

        def run(self, x0=None, constraint_values=None, warm=None):
            start = time.perf_counter()
            out = super().run(x0=x0, constraint_values=constraint_values, warm=warm)
            st = self.nlpsol.stats()
            events.append({"kind": "solve", "role": self.role, "t": start - t0,
                           "load_avg_1min": os.getloadavg()[0],
                           "wall_s": time.perf_counter() - start,
                           "iterations": out.iterations, "success": out.success,
                           "status": out.status, "warm": warm is not None,
                           **{k: st.get(k) for k in STATS}})
            return out

    add = FileRecorder.add

    def timed_add(self, rows, chunk_done=True):
        new = add(self, rows, chunk_done)
        for row in new:
            events.append({"kind": "row", "point": row["point"], "role": row["role"],
                           "load_avg_1min": os.getloadavg()[0],
                           "t": time.perf_counter() - t0, "iterations": row["iterations"],
                           "converged": row["converged"]})
        return new

    nlpsol = ca.nlpsol

    def expanded(name, solver, nlp, opts):
        return nlpsol(name, solver, nlp, {**opts, "expand": True})

    pareto.DesignProblem = Timed
    FileRecorder.add = timed_add
    if expand:
        problem_mod.ca.nlpsol = expanded
    try:
        yield
    finally:
        pareto.DesignProblem = base
        FileRecorder.add = add
        problem_mod.ca.nlpsol = nlpsol


def run(points: int, n_intervals: int | None, expand: bool, jit: bool = False,
        jobs: int = 1) -> list[dict]:
    events: list[dict] = []
    engine = load_engine()
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp, instrumented(events, expand):
        t0 = time.perf_counter()
        df = pareto.pareto_front(engine, ["mount-force", "block-amplitude"], spec(jit),
                                 points=points, out=Path(tmp) / "front.csv",
                                 n_intervals=n_intervals, jobs=jobs)
        total = time.perf_counter() - t0
    chains = int(df.attrs.get("chains", 1))  # the chains the walk was cut into
    case = (f"{points} points, {n_intervals or 60} intervals" + (", expand" if expand else "")
            + (", jit" if jit else "") + (f", jobs {jobs}" if jobs > 1 else ""))
    rows = []
    for e in events:
        rows.append({"case": case, **e})
    # per front point: from the previous recorded row to this one, less NLP builds
    builds = [e for e in events if e["kind"] == "build"]
    last_t = None
    for e in events:
        if e["kind"] != "row" or chains > 1:  # other chains' rows arrive in batches
            continue
        if e["role"] != "front":
            last_t = e["t"]
            continue
        built = sum(b["wall_s"] for b in builds if last_t <= b["t"] < e["t"])
        rows.append({"case": case, "kind": "point", "point": e["point"], "role": "front",
                     "t": e["t"], "wall_s": e["t"] - last_t - built,
                     "iterations": e["iterations"], "success": e["converged"],
                     "load_avg_1min": e["load_avg_1min"]})
        last_t = e["t"]
    solves = [e for e in events if e["kind"] == "solve"]
    anchors = [e for e in solves if e["role"].startswith("anchor")]
    front_pts = [r for r in rows if r["kind"] == "point"]
    front_solves = [e for e in solves if not e["role"].startswith("anchor")]
    ipopt = sum(e["wall_s"] for e in solves)  # whole nlpsol calls
    hess = sum(e["t_wall_nlp_hess_l"] or 0 for e in solves)
    jac = sum(e["t_wall_nlp_jac_g"] or 0 for e in solves)
    n_hess = sum(e["n_call_nlp_hess_l"] or 0 for e in solves)
    n_jac = sum(e["n_call_nlp_jac_g"] or 0 for e in solves)
    summary = {
        "case": case, "kind": "total", "role": "pareto_front", "wall_s": total,
        "points": points, "converged_points": int(df["converged"].sum()),
        "on_front": int((df["pareto_rank"] == 0).sum()),
        "builds": len(builds), "build_s": sum(e["wall_s"] for e in builds),
        "anchor_solve_s": sum(e["wall_s"] for e in anchors),
        "anchor_iterations": sum(e["iterations"] for e in anchors),
        "jobs": jobs, "chains": chains,
        # the front: everything after the ends (all chains, the NLP build included)
        "front_s": (sum(r["wall_s"] for r in front_pts) if chains == 1 else
                    total - max(e["t"] for e in events if e["kind"] == "row"
                                and e["role"] != "front") if front_solves else None),
        "per_point_s": float(np.mean([r["wall_s"] for r in front_pts])) if front_pts else None,
        "per_point_s_median": (float(np.median([r["wall_s"] for r in front_pts]))
                               if front_pts else None),
        "iterations_per_point": (float(np.mean([r["iterations"] for r in front_pts]))
                                 if front_pts else None),
        "iterations_per_point_median": (float(np.median([r["iterations"] for r in front_pts]))
                                        if front_pts else None),
        "front_solves": len(front_solves),
        "front_retries": len(front_solves) - len(front_pts),
        "ipopt_s": ipopt, "hess_s": hess, "jac_s": jac,
        "hess_ms_per_call": 1e3 * hess / n_hess if n_hess else None,
        "jac_ms_per_call": 1e3 * jac / n_jac if n_jac else None,
        "hess_jac_share_of_ipopt": (hess + jac) / ipopt if ipopt else None,
        # issue 12's targets are "JIT on unless stated" (mountopt pareto's default)
        "load_avg_1min": load, "target_s": TARGET_S if jit else None,
        "verdict": ("PASS" if total <= TARGET_S else "MISS") if jit else "-",
    }
    rows.append(summary)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=25)
    parser.add_argument("--intervals", type=int, default=None)
    parser.add_argument("--expand", action="store_true",
                        help="also time the front with CasADi expand=True (SX functions)")
    parser.add_argument("--jit", action="store_true",
                        help="also time the front with compiled per-point derivatives "
                             "(OptimizationSpec.jit; the compiled code is cached on disk)")
    parser.add_argument("--jobs", type=int, default=1,
                        help="also time the front (with --jit: the jit front) cut into this "
                             "many chains on as many processes (mountopt.runs.pareto_chains)")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    common = {"date": str(date.today()), "machine": platform.machine(),
              "cpus": os.cpu_count(), "casadi": ca.__version__}
    rows: list[dict] = []
    variants = [(False, False, 1)] + ([(True, False, 1)] if args.expand else []) + (
        [(False, True, 1)] if args.jit else [])
    if args.jobs > 1:
        variants.append((False, args.jit, args.jobs))
    for expand, jit, jobs in variants:
        rows += run(args.points, args.intervals, expand, jit, jobs)
        pd.DataFrame([{**common, **r} for r in rows]).to_csv(args.out, index=False)
        s = rows[-1]
        verdict = (f"{s['verdict']} the {TARGET_S:.0f} s target" if s["target_s"] else
                   "no target: the targets are with the JIT")
        print(f"{s['case']}: {s['wall_s']:.1f} s total ({verdict}; load "
              f"{s['load_avg_1min']:.1f})\n"
              f"  NLP builds {s['build_s']:.1f} s ({s['builds']} NLPs in this process); "
              f"anchors {s['anchor_solve_s']:.1f} s "
              f"({s['anchor_iterations']} IPOPT iterations); front {s['front_s']:.1f} s for "
              f"{s['points'] - 2} points", end="", flush=True)
        if s["chains"] == 1:
            print(f" = {s['per_point_s']:.2f} s per point (median "
                  f"{s['per_point_s_median']:.2f} s), {s['iterations_per_point']:.1f} IPOPT "
                  f"iterations per point (median {s['iterations_per_point_median']:.0f}), "
                  f"{s['front_retries']} retries")
        else:
            print(f" in {s['chains']} chains ({s['front_solves']} IPOPT solves in this "
                  "process's chain)")
        print(f"  IPOPT in this process {s['ipopt_s']:.1f} s, of which Hessian "
              f"{s['hess_s']:.1f} s ({s['hess_ms_per_call']:.0f} ms/call) and Jacobian "
              f"{s['jac_s']:.1f} s ({s['jac_ms_per_call']:.0f} ms/call): "
              f"{100 * s['hess_jac_share_of_ipopt']:.0f} %; {s['converged_points']}/"
              f"{s['points']} converged, {s['on_front']} on the front", flush=True)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
