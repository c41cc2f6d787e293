"""Benchmark of the design optimiser (IPOPT through CasADi) on the built-in engine.

Run as ``python benchmarks/optimize.py`` (under a minute on 2 cores when idle;
``--alternatives`` adds two case-c variants, ``--cases`` picks a subset, ``--jit`` uses
compiled derivative code). Prints a table and writes
``results/benchmarks/optimize.csv`` (one row per run). Target ``min-mount-force``
(amplitude of F_A + F_B, normalised by its baseline value), the default constraints
unless stated:

* (a) ``k, c`` free at 3000 r/min, run with the JIT off and on (``--jit``: on only)
  -- target 1 s with the JIT (issue 12: its targets are "JIT on unless stated"), 2 s
  without (the earlier target);
* (b) five variables ``k, c, cw_mass, cw_angle, flywheel`` at 3000 r/min -- target 5 s;
* (c) the five variables at 1200, 2000, 3000, 4000 r/min (``aggregate="max"``) --
  target 20 s; with ``--alternatives`` also with ``aggregate="sum"`` and with a
  30-interval mesh, the two usual remedies when a multi-speed problem converges poorly
  (the committed CSV is from a run with ``--alternatives``);
* (d) the constraint-free one-speed problem (no fluctuation, static, isolation or
  damping-ratio constraints; box k in [5e4, 1e6] N/m, c in [1e2, 5e3] N s/m), IPOPT
  against Nelder-Mead (``scipy.optimize.minimize``) over (log k, log c) with the box as
  its bounds, each objective evaluation a periodic solve (the same CollocationSolver
  and mesh, warm-started from the last converged solution) and ``compute_metrics``.
  Counted: periodic solves and wall time until Nelder-Mead's best value is within
  1e-4 (relative) of the IPOPT objective. Target: IPOPT >= 20x faster.

Every IPOPT run is split into *build* (``DesignProblem(...)``: model, collocation
solver, baseline periodic solves, the NLP and its derivative functions), *solve*
(``.run()``: IPOPT, itself split into Lagrangian-Hessian evaluations, constraint-
Jacobian evaluations and the rest -- MUMPS and IPOPT's own work -- from CasADi's
stats) and *check* (``.result()``: the independent periodic re-solve at the optimum).
Wall and CPU (process) time are both recorded: the machine is shared, and the CPU time
is the fairer measure when other jobs compete for the cores. PASS/MISS is judged on
wall time (what a user waits), the factor being measured / target (> 1 = slower).

Every case is capped by IPOPT's ``max_iter`` (``--max-iter``, 100; ``--max-iter-multi``,
100, for the multi-speed case) and an unconverged run is reported as such, with no
optimum.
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
from timing import derived_files

from mountopt.description.engine import load_engine
from mountopt.design.problem import DesignProblem, OptimizationSpec
from mountopt.infra.compiled import cache_dir
from mountopt.metrics import compute_metrics, force_metric_name
from mountopt.model import build_model
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint
from mountopt.solvers.periodic.continuation import continuation

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks" / "optimize.csv"
FIVE = ["k", "c", "cw_mass", "cw_angle", "flywheel"]
SPEEDS = [1200.0, 2000.0, 3000.0, 4000.0]
#: a: 1 s with the JIT (issue 12: "JIT on unless stated"), 2 s without (the earlier
#: target); b, c: JIT as run.
TARGETS = {"a": 2.0, "a-jit": 1.0, "b": 5.0, "c": 20.0}
TARGET_RATIO = 20.0
NM_REL_TOL = 1e-4
NM_MAX_EVALS = 300
NM_MAX_WALL = 240.0  # s
FREE_BOX = {"mounts.k": (5.0e4, 1.0e6), "mounts.c": (100.0, 5000.0)}
UNCONSTRAINED = dict(max_fluctuation=None, max_static_roll=None, max_static_bounce=None,
                     isolation=False, damping_ratio=None)


def code_version() -> str:
    """Git commit of the code measured (``+dirty`` if src/ has uncommitted changes)."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root,
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "src"], cwd=root,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


class Clock:
    """Wall and CPU (this process) time of a block."""

    def __enter__(self):
        self.w0, self.c0 = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.w0
        self.cpu = time.process_time() - self.c0


def baseline_setup(engine, spec, n_intervals):
    """Wall/CPU time of the non-NLP part of the build (model, solver, baseline solves)."""
    with Clock() as ck:
        model = build_model(engine)
        solver = CollocationSolver(model, **({"n_intervals": n_intervals} if n_intervals
                                             else {}))
        sols = list(continuation(solver, [OperatingPoint.from_rpm(v)
                                          for v in spec.speeds_rpm]))
        for s in sols:
            compute_metrics(s)
    return ck


def run_ipopt(case, label, engine, spec, n_intervals=None):
    """Build, solve and check one design problem; a row of the table."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"\n[{case}] {label}: free {','.join(spec.free)}, speeds "
          f"{','.join(f'{v:g}' for v in spec.speeds_rpm)} r/min, aggregate {spec.aggregate}"
          f", mesh {n_intervals or 'default'}, max_iter {spec.max_iter} "
          f"(load average {load:.2f})", flush=True)
    pre = baseline_setup(engine, spec, n_intervals)
    before = derived_files()
    with Clock() as cb:
        problem = DesignProblem(engine, spec, n_intervals)
    derived = len(derived_files() - before)
    print(f"  derived Functions: {derived} derived now (0: all loaded from "
          "mountopt.infra.fncache)")
    if spec.jit:
        print(f"  jit: {problem.jit_compiled} Function(s) compiled now (0: all from the cache"
              f" in {cache_dir()})" + (f"; {problem.jit_notice}" if problem.jit_notice else ""))
    with Clock() as cs:
        run = problem.run()
    st = problem.nlpsol.stats()
    with Clock() as cc:
        result = problem.result(run)
    hess = st.get("t_wall_nlp_hess_l", float("nan"))
    jac = st.get("t_wall_nlp_jac_g", float("nan"))
    evals = sum(st.get(k, 0.0) for k in st if k.startswith("t_wall_nlp_"))
    metric = force_metric_name(spec.force_metric)
    row = {
        "case": case, "label": label, "method": "IPOPT",
        "free": ",".join(spec.free), "speeds_rpm": ",".join(f"{v:g}" for v in spec.speeds_rpm),
        "aggregate": spec.aggregate, "n_intervals": problem.solver.N,
        "nlp_variables": int(problem.x0.size), "nlp_constraints": int(problem.lbg.size),
        "max_iter": spec.max_iter, "status": run.status, "derived_now": derived,
        "converged": bool(result.converged), "iterations": run.iterations,
        "periodic_solves": np.nan,
        "build_wall_s": cb.wall, "build_cpu_s": cb.cpu,
        "build_baseline_part_wall_s": pre.wall,
        "build_nlp_part_wall_s": max(cb.wall - pre.wall, 0.0),
        "solve_wall_s": cs.wall, "solve_cpu_s": cs.cpu,
        "solve_hessian_wall_s": hess, "solve_jacobian_wall_s": jac,
        "solve_other_wall_s": cs.wall - evals,
        "check_wall_s": cc.wall,
        "total_wall_s": cb.wall + cs.wall + cc.wall,
        "total_cpu_s": cb.cpu + cs.cpu + cc.cpu,
        "objective": run.f if result.converged else np.nan,
        "objective_baseline": problem.base_objective,
        "force_baseline_N": ";".join(f"{m[metric]:.4g}" for m in result.metrics_baseline),
        "force_optimum_N": (";".join(f"{m[metric]:.4g}" for m in result.metrics_optimum)
                            if result.converged else ""),
        "design": (";".join(f"{k}={v:.6g}" for k, v in result.design.items())
                   if result.converged else ""),
        "load_average": load, "target": "", "verdict": "", "factor": np.nan, "note": "",
        "derivatives": problem.derivatives,
        "jit": ("off" if not spec.jit else "unavailable" if problem.jit_notice
                else "cold" if problem.jit_compiled else "warm"),
        "hessian_ms_per_call": 1e3 * hess / max(st.get("n_call_nlp_hess_l", 1), 1),
        "jacobian_ms_per_call": 1e3 * jac / max(st.get("n_call_nlp_jac_g", 1), 1),
        "load_average_end": os.getloadavg()[0] if hasattr(os, "getloadavg") else np.nan,
    }
    print(f"  IPOPT {run.status}, {run.iterations} iterations; NLP {row['nlp_variables']}"
          f" variables, {row['nlp_constraints']} constraints", flush=True)
    print(f"  build {cb.wall:6.2f} s wall ({cb.cpu:.2f} s CPU): baseline solves "
          f"{pre.wall:.2f} s + NLP construction {row['build_nlp_part_wall_s']:.2f} s")
    print(f"  solve {cs.wall:6.2f} s wall ({cs.cpu:.2f} s CPU): Hessian {hess:.2f} s "
          f"({st.get('n_call_nlp_hess_l', '?')} calls), Jacobian {jac:.2f} s "
          f"({st.get('n_call_nlp_jac_g', '?')} calls), IPOPT/MUMPS and the rest "
          f"{row['solve_other_wall_s']:.2f} s")
    print(f"  check {cc.wall:6.2f} s (periodic re-solve at the optimum)")
    if result.converged:
        print(f"  objective {run.f:.6g} (baseline 1); F_A + F_B amplitude "
              f"{row['force_baseline_N']} -> {row['force_optimum_N']} N; {row['design']}")
    else:
        print(f"  NOT CONVERGED ({result.message}): no optimum reported")
    return row, problem, run, result


def verdict(row, target):
    t = row["total_wall_s"]
    ok = bool(row["converged"]) and t <= target
    row.update(target=f"total <= {target:g} s", verdict="PASS" if ok else "MISS",
               factor=t / target)
    if not row["converged"]:
        row["note"] = "not converged: MISS whatever the time"
    return f"{'PASS' if ok else 'MISS'}: ({row['case']}) {row['label']}: {t:.1f} s wall " \
           f"({row['total_cpu_s']:.1f} s CPU) vs target {target:g} s -> factor " \
           f"{t / target:.2f}" + ("" if row["converged"] else " [not converged]")


def nelder_mead(engine, spec, f_ipopt, row_ipopt):
    """Nelder-Mead over (log k, log c) on periodic solves until it reaches ``f_ipopt``."""
    print("\n[d] Nelder-Mead over (log k, log c), box bounds, periodic solve per "
          "evaluation", flush=True)
    with Clock() as cset:
        model = build_model(engine)
        solver = CollocationSolver(model)
        op = OperatingPoint.from_rpm(spec.speeds_rpm[0])
        base_sol = solver.solve(op).require_converged()
        metric = force_metric_name(spec.force_metric)
        base = compute_metrics(base_sol, spectra=False)[metric]
    state = {"warm": base_sol, "n": 0, "failed": 0, "best": np.inf, "hit": None,
             "best_x": None}
    goal = f_ipopt * (1 + NM_REL_TOL)
    t0, c0 = time.perf_counter(), time.process_time()

    class Done(Exception):
        pass

    def f(z):
        if time.perf_counter() - t0 > NM_MAX_WALL:
            raise Done
        k, c = np.exp(z)
        sol = solver.solve(op, params=model.params({"mounts.k": k, "mounts.c": c}),
                           warm=state["warm"])
        state["n"] += 1
        if not sol.converged:
            state["failed"] += 1
            return 1e3
        state["warm"] = sol
        v = compute_metrics(sol, spectra=False)[metric] / base
        if v < state["best"]:
            state["best"], state["best_x"] = v, (k, c)
            if state["hit"] is None and v <= goal:
                state["hit"] = (state["n"], time.perf_counter() - t0)
                raise Done
        return v

    from scipy.optimize import minimize

    lo, hi = FREE_BOX["mounts.k"], FREE_BOX["mounts.c"]
    x0 = np.log([engine.get("mounts.k"), engine.get("mounts.c")])
    try:
        minimize(f, x0, method="Nelder-Mead", bounds=[np.log(lo), np.log(hi)],
                 options={"maxfev": NM_MAX_EVALS, "xatol": 1e-9, "fatol": 1e-12})
        why = "Nelder-Mead stopped (its own tolerances or maxfev)"
    except Done:
        why = "reached" if state["hit"] else f"wall-time cap {NM_MAX_WALL:g} s"
    elapsed = time.perf_counter() - t0
    cpu = time.process_time() - c0
    n_hit, t_hit = state["hit"] if state["hit"] else (state["n"], elapsed)
    reached = state["hit"] is not None
    t_nm = cset.wall + t_hit
    t_ip = row_ipopt["build_wall_s"] + row_ipopt["solve_wall_s"]
    ratio = t_nm / t_ip
    k, c = state["best_x"]
    print(f"  set-up (model, solver, baseline solve) {cset.wall:.2f} s; "
          f"{'reached' if reached else 'NOT reached'} objective <= {goal:.6g} after "
          f"{n_hit} periodic solves, {t_hit:.2f} s ({t_hit / max(n_hit, 1):.3f} s per "
          f"evaluation); best {state['best']:.6g} at k = {k:.6g}, c = {c:.6g}; "
          f"{state['failed']} failed solves; {why}")
    row = {
        "case": "d", "label": "constraint-free, k and c, 3000 r/min", "method": "Nelder-Mead",
        "free": "k,c", "speeds_rpm": f"{spec.speeds_rpm[0]:g}", "aggregate": "",
        "n_intervals": solver.N, "max_iter": NM_MAX_EVALS,
        "status": "reached IPOPT objective" if reached else why,
        "converged": reached, "iterations": np.nan, "periodic_solves": n_hit,
        "build_wall_s": cset.wall, "build_cpu_s": cset.cpu, "solve_wall_s": t_hit,
        "solve_cpu_s": cpu, "total_wall_s": t_nm, "total_cpu_s": cset.cpu + cpu,
        "objective": state["best"], "objective_baseline": 1.0,
        "design": f"mounts.k={k:.6g};mounts.c={c:.6g}",
        "load_average": os.getloadavg()[0] if hasattr(os, "getloadavg") else np.nan,
        "target": f"IPOPT >= {TARGET_RATIO:g}x faster (ratio NM / IPOPT build+solve)",
        "verdict": "PASS" if (reached and ratio >= TARGET_RATIO) else "MISS",
        "factor": ratio / TARGET_RATIO,
        "note": f"ratio {ratio:.3g}x (evaluations only vs IPOPT solve only: "
                f"{t_hit / row_ipopt['solve_wall_s']:.3g}x); failed solves "
                f"{state['failed']}",
    }
    return row, ratio, reached


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Benchmark of the design optimiser.")
    ap.add_argument("--cases", default="a,b,c,d", help="subset of a,b,c,d")
    ap.add_argument("--max-iter", type=int, default=100, help="IPOPT cap, one speed")
    ap.add_argument("--max-iter-multi", type=int, default=100, help="IPOPT cap, case c")
    ap.add_argument("--alternatives", action="store_true",
                    help="case c also with aggregate=sum and with 30 intervals (adds "
                         "about 4 minutes)")
    ap.add_argument("--jit", action="store_true",
                    help="compiled per-point derivative code (mountopt.infra.compiled; cache in "
                         "$MOUNTOPT_CACHE or ~/.cache/mountopt: the first run compiles, "
                         "'jit' column cold, later runs load it, warm)")
    ap.add_argument("--out", type=Path, default=OUT, help=f"CSV (default {OUT})")
    args = ap.parse_args(argv)
    cases = {c.strip() for c in args.cases.split(",") if c.strip()}
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    version = code_version()
    print(f"mountopt optimize benchmark, {date.today()}, {platform.node()}, "
          f"{os.cpu_count()} cores, casadi {ca.__version__}, code {version}, "
          f"load average {load:.2f}")
    engine = load_engine()
    rows, lines = [], []
    t_all = time.perf_counter()
    common = dict(target="min-mount-force", max_iter=args.max_iter, jit=args.jit)
    if "a" in cases:
        for jit in ([False, True] if not args.jit else [True]):
            row, *_ = run_ipopt("a", f"k and c, 3000 r/min, JIT {'on' if jit else 'off'}",
                                engine, OptimizationSpec(free=["k", "c"],
                                                         **{**common, "jit": jit}))
            lines.append(verdict(row, TARGETS["a-jit" if jit else "a"]))
            rows.append(row)
    if "b" in cases:
        row, *_ = run_ipopt("b", "five variables, 3000 r/min", engine,
                            OptimizationSpec(free=FIVE, **common))
        lines.append(verdict(row, TARGETS["b"]))
        rows.append(row)
    if "c" in cases:
        multi = dict(common, max_iter=args.max_iter_multi)
        variants = [("five variables, 4 speeds, max", {}, None)]
        if args.alternatives:
            variants += [("five variables, 4 speeds, sum", {"aggregate": "sum"}, None),
                         ("five variables, 4 speeds, max, 30 intervals", {}, 30)]
        for label, extra, ni in variants:
            spec = OptimizationSpec(free=FIVE, speeds_rpm=SPEEDS, **{**multi, **extra})
            row, *_ = run_ipopt("c", label, engine, spec, ni)
            lines.append(verdict(row, TARGETS["c"]))
            rows.append(row)
    if "d" in cases:
        spec = OptimizationSpec(free=["k", "c"], bounds=dict(FREE_BOX), **UNCONSTRAINED,
                                **common)
        row, problem, run, result = run_ipopt("d", "constraint-free, k and c, 3000 r/min",
                                              engine, spec)
        rows.append(row)
        if not result.converged:
            lines.append("MISS: (d) IPOPT did not converge on the constraint-free problem; "
                         "no comparison")
        else:
            metric = force_metric_name(spec.force_metric)
            f_check = result.metrics_optimum[0][metric] / result.metrics_baseline[0][metric]
            print(f"  objective check: IPOPT {run.f:.8g}, re-solved "
                  f"{f_check:.8g} (relative difference {abs(f_check / run.f - 1):.1e})")
            nm_row, ratio, reached = nelder_mead(engine, spec, run.f, row)
            rows.append(nm_row)
            ok = reached and ratio >= TARGET_RATIO
            who = (f"IPOPT {ratio:.2f}x faster" if ratio >= 1
                   else f"Nelder-Mead {1 / ratio:.2f}x faster")
            lines.append(f"{'PASS' if ok else 'MISS'}: (d) IPOPT vs Nelder-Mead: {who} "
                         f"(IPOPT {row['build_wall_s'] + row['solve_wall_s']:.1f} s build + "
                         f"solve, {row['iterations']} iterations; Nelder-Mead "
                         f"{nm_row['total_wall_s']:.1f} s, {nm_row['periodic_solves']} "
                         f"periodic solves{'' if reached else ', NOT reached'}) vs target "
                         f">= {TARGET_RATIO:g}x -> factor {ratio / TARGET_RATIO:.3f}")

    cols = ["case", "method", "label", "status", "iterations", "periodic_solves",
            "build_wall_s", "solve_wall_s", "total_wall_s", "objective"]
    table = pd.DataFrame(rows)
    table["code_version"] = version
    table["date"] = str(date.today())
    print("\n[summary]")
    with pd.option_context("display.width", 200, "display.max_columns", 20,
                           "display.float_format", "{:.4g}".format):
        print(table[[c for c in cols if c in table]].to_string(index=False))
    print("\n[targets]")
    for line in lines:
        print("  " + line)
    print(f"\nbenchmark wall time {time.perf_counter() - t_all:.0f} s")
    out = args.out.resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(out, index=False)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
