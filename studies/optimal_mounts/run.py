"""Optimal mounts, counterweight and flywheel for the paper's engine (design review).

Runs ``mountopt.design`` (target ``min-mount-force``: amplitude of F_A + F_B; the
default constraints: speed fluctuation no worse than the baseline's, static roll
<= 0.01 rad, static bounce <= 1 mm, block natural frequencies below the lowest
excitation / sqrt 2, roll and bounce damping ratios in [0.05, 0.5]) on the built-in
engine ``karabulut2012`` for

* three sets of design variables: mounts ``k, c``; plus the counterweight
  ``cw_mass, cw_angle``; plus the flywheel;
* one speed (3000 r/min) and the speed range 1200, 2000, 3000, 4000 r/min
  (``aggregate="max"``: the worst baseline-normalised force over the speeds).

A speed-range case that does not converge is retried, in this order, with
``aggregate="sum"``, with a 30-interval mesh, without the speed-fluctuation limit
(``max_fluctuation=None``; the fluctuation reached is reported) and with fewer speeds
(2000, 3000, 4000), stopping at the first that converges; every attempt is a row of
the summary, and an attempt that did not converge reports no design. Every converged
design is also re-solved (periodic, same mesh) at all four review speeds, so that a
one-speed optimum is judged off its design speed.

Writes to ``out_dir`` (default ``results/optimal_mounts``):

* ``summary.csv``: one row per attempt -- design values (baseline and optimum), the
  objective (baseline-normalised) baseline/optimum, the transmitted force amplitude
  (N) at each review speed baseline/optimum, with its engine orders 1 and 2, the
  speed fluctuation, the load torque and the static roll under it at each review
  speed (and whether the 0.01 rad limit holds at all of them), active constraints,
  variables at their bounds, converged, IPOPT iterations, time, code version;
* ``<case>.json``: ``OptimizationResult.to_dict()`` of each attempt (the CLI's ``--json``);
* ``<case>.png``: before/after mount forces and spectra (``plot_optimization``) of
  each converged attempt.

``python studies/optimal_mounts/run.py [OUT_DIR] [--quick]``; ``--quick`` runs the
first case only on a 30-interval mesh (for the tests, well under a minute).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from mountopt.description.engine import load_engine
from mountopt.design import OptimizationSpec, optimize
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.model.modal import static_deflection
from mountopt.model.params import Params
from mountopt.plotting.optimize import plot_optimization
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint
from mountopt.solvers.periodic.continuation import continuation

ROOT = Path(__file__).resolve().parents[2]
OUT_DIR = ROOT / "results" / "optimal_mounts"
REVIEW_SPEEDS = [1200.0, 2000.0, 3000.0, 4000.0]
FEWER_SPEEDS = [2000.0, 3000.0, 4000.0]
MOUNTS = ["k", "c"]
COUNTERWEIGHT = ["cw_mass", "cw_angle"]
FLYWHEEL = ["flywheel"]
MAX_ITER = 150
QUICK_INTERVALS = 30
#: the default static-roll limit of OptimizationSpec (rad), checked at every review speed
STATIC_ROLL_LIMIT = OptimizationSpec().max_static_roll
#: engine orders of F_A + F_B reported at every review speed
ORDERS_REPORTED = (1.0, 2.0)
#: short column names of the design variables (SI units)
COLUMN = {"mounts.k": "k_N_per_m", "mounts.c": "c_Ns_per_m",
          "counterweights.mass": "cw_mass_kg", "counterweights.angle": "cw_angle_rad",
          "masses.crank_flywheel_inertia": "flywheel_kgm2"}


@dataclass
class Case:
    name: str
    description: str
    free: list[str]
    speeds: list[float]
    aggregate: str = "max"
    n_intervals: int | None = None
    max_fluctuation: str | None = "baseline"
    fallback: list[dict] = field(default_factory=list)


def cases(quick: bool) -> list[Case]:
    sets = [("mounts", "mounts k, c", MOUNTS),
            ("mounts_cw", "mounts + counterweight", MOUNTS + COUNTERWEIGHT),
            ("mounts_cw_flywheel", "mounts + counterweight + flywheel",
             MOUNTS + COUNTERWEIGHT + FLYWHEEL)]
    out = [Case(f"{n}_3000", f"{d}, 3000 r/min", f, [3000.0]) for n, d, f in sets]
    retry = [{"aggregate": "sum", "tag": "sum"},
             {"n_intervals": QUICK_INTERVALS, "tag": f"{QUICK_INTERVALS}int"},
             {"max_fluctuation": None, "tag": "nofluct"},
             {"speeds": FEWER_SPEEDS, "tag": "2000-4000"}]
    out += [Case(f"{n}_range", f"{d}, 1200-4000 r/min", f, list(REVIEW_SPEEDS),
                 fallback=retry) for n, d, f in sets]
    if quick:
        return [Case(out[0].name, out[0].description, out[0].free, out[0].speeds,
                     n_intervals=QUICK_INTERVALS)]
    return out


def code_version() -> str:
    """Git commit of the code run (``+dirty`` if src/ has uncommitted changes)."""
    import subprocess

    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "src"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.bool_ | bool):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    return obj


_SOLVERS: dict = {}


def review(engine, design: dict | None, n_intervals: int | None) -> list[dict]:
    """Metrics of ``design`` (None: the baseline) at every review speed.

    One model and collocation solver per mesh (the design enters as parameters).
    """
    key = (id(engine), n_intervals)
    if key not in _SOLVERS:
        model = build_model(engine)
        _SOLVERS[key] = (engine, model, CollocationSolver(
            model, **({"n_intervals": n_intervals} if n_intervals else {})))
    _, model, solver = _SOLVERS[key]
    params = model.params(design) if design else None
    sols = continuation(solver, [OperatingPoint.from_rpm(v) for v in REVIEW_SPEEDS],
                        params=params)
    out = []
    for sol in sols:
        m = compute_metrics(sol)
        if sol.converged:  # the static roll under this speed's load torque (a constraint)
            phi, _ = static_deflection(Params(model.param_keys, sol.params), sol.load_torque)
            m["static_roll_rad"] = float(phi)
        out.append(m)
    return out


def at_bounds(result) -> list[str]:
    out = []
    for v in result.variables:
        u = v.to_unit(result.design[v.key])
        if u < 1e-6:
            out.append(f"{v.key} at lower bound {v.low:g}")
        elif u > 1 - 1e-6:
            out.append(f"{v.key} at upper bound {v.high:g}")
    return out


def run_attempt(engine, case: Case, name: str, speeds, aggregate, n_intervals,
                max_fluctuation, out_dir: Path, base_review: dict, version: str) -> dict:
    spec = OptimizationSpec(target="min-mount-force", free=list(case.free),
                            speeds_rpm=list(speeds), aggregate=aggregate, max_iter=MAX_ITER,
                            max_fluctuation=max_fluctuation)
    print(f"[{name}] {case.description}: free {','.join(case.free)}, speeds "
          f"{','.join(f'{v:g}' for v in speeds)}, aggregate {aggregate}, mesh "
          f"{n_intervals or 'default'}, fluctuation limit {max_fluctuation}", flush=True)
    t0 = time.perf_counter()
    result = optimize(engine, spec, n_intervals=n_intervals)
    elapsed = time.perf_counter() - t0
    data = result.to_dict()
    (out_dir / f"{name}.json").write_text(json.dumps(_jsonable(data), indent=2,
                                                     allow_nan=False))
    row = {"case": name, "description": case.description, "free": ",".join(case.free),
           "speeds_rpm": ",".join(f"{v:g}" for v in speeds), "aggregate": aggregate,
           "n_intervals": n_intervals or CollocationSolver.__init__.__defaults__[0],
           "max_fluctuation": max_fluctuation or "none",
           "converged": bool(result.converged), "status": result.status,
           "message": result.message, "iterations": result.iterations,
           "time_s": elapsed}
    ok = result.converged
    for v in result.variables:
        col = COLUMN.get(v.key, v.key)
        row[f"{col}_baseline"] = v.baseline
        row[f"{col}_optimum"] = result.design[v.key] if ok else np.nan
    row["objective_baseline"] = result.objective_baseline
    row["objective_optimum"] = result.objective_optimum if ok else np.nan
    nb = base_review[n_intervals]
    opt_review = review(engine, result.design, n_intervals) if ok else None
    for j, rpm in enumerate(REVIEW_SPEEDS):
        tag = f"{rpm:g}"
        fb = nb[j].get("transmitted_force_amplitude_N", np.nan)
        row[f"force_{tag}_baseline_N"] = fb
        if ok and opt_review[j].get("converged"):
            fo = opt_review[j]["transmitted_force_amplitude_N"]
            row[f"force_{tag}_optimum_N"] = fo
            row[f"force_{tag}_change_pct"] = 100 * (fo - fb) / fb
        else:
            row[f"force_{tag}_optimum_N"] = np.nan
            row[f"force_{tag}_change_pct"] = np.nan
    for order in ORDERS_REPORTED:
        for j, rpm in enumerate(REVIEW_SPEEDS):
            key, tag = f"transmitted_force_order_{order:g}", f"{rpm:g}"
            row[f"force_order{order:g}_{tag}_baseline_N"] = nb[j].get(key, np.nan)
            row[f"force_order{order:g}_{tag}_optimum_N"] = (
                opt_review[j].get(key, np.nan) if ok else np.nan)
    for j, rpm in enumerate(REVIEW_SPEEDS):
        tag = f"{rpm:g}"
        row[f"fluctuation_{tag}_baseline"] = nb[j].get("speed_fluctuation", np.nan)
        row[f"fluctuation_{tag}_optimum"] = (opt_review[j].get("speed_fluctuation", np.nan)
                                             if ok else np.nan)
        row[f"fluctuation_{tag}_change_pct"] = 100 * (
            row[f"fluctuation_{tag}_optimum"] / row[f"fluctuation_{tag}_baseline"] - 1)
    for j, rpm in enumerate(REVIEW_SPEEDS):
        tag = f"{rpm:g}"
        row[f"load_torque_{tag}_Nm"] = nb[j].get("load_torque_Nm", np.nan)
        row[f"static_roll_{tag}_baseline_rad"] = nb[j].get("static_roll_rad", np.nan)
        row[f"static_roll_{tag}_optimum_rad"] = (opt_review[j].get("static_roll_rad", np.nan)
                                                 if ok else np.nan)
    if ok:
        worst = max(abs(row[f"static_roll_{rpm:g}_optimum_rad"]) for rpm in REVIEW_SPEEDS)
        row["static_roll_limit_met_at_all_review_speeds"] = bool(
            worst <= STATIC_ROLL_LIMIT * (1 + 1e-6))
    else:
        row["static_roll_limit_met_at_all_review_speeds"] = np.nan
    row["active_constraints"] = ("; ".join(c["constraint"] for c in result.constraint_report
                                           if c["active"]) if ok else "")
    row["variables_at_bounds"] = "; ".join(at_bounds(result)) if ok else ""
    row["code_version"] = version
    if ok:
        plot_optimization(result, out_dir / f"{name}.png")
        forces = ", ".join(f"{m['transmitted_force_amplitude_N']:.1f}"
                           for m in result.metrics_optimum)
        print(f"  converged, {result.iterations} iterations, {elapsed:.1f} s; force "
              f"amplitude {forces} N; design "
              + ", ".join(f"{k} = {v:.5g}" for k, v in result.design.items()), flush=True)
    else:
        print(f"  NOT converged ({result.message}), {result.iterations} iterations, "
              f"{elapsed:.1f} s: no design reported", flush=True)
    return row


def main(out_dir=None, quick: bool = False) -> dict:
    """Run the cases; returns the summary path, per-case files and the summary rows."""
    out_dir = Path(out_dir) if out_dir is not None else OUT_DIR
    out_dir.mkdir(parents=True, exist_ok=True)
    engine = load_engine()
    version = code_version()  # the code imported by this run (read once, at its start)
    base_review: dict = {}
    rows = []
    for case in cases(quick):
        first = dict(speeds=case.speeds, aggregate=case.aggregate,
                     n_intervals=case.n_intervals, max_fluctuation=case.max_fluctuation)
        attempts = [dict(first, tag="")] + [{**first, **f} for f in case.fallback]
        for a in attempts:
            if a["n_intervals"] not in base_review:
                base_review[a["n_intervals"]] = review(engine, None, a["n_intervals"])
            name = case.name + (f"_{a['tag']}" if a["tag"] else "")
            row = run_attempt(engine, case, name, a["speeds"], a["aggregate"],
                              a["n_intervals"], a["max_fluctuation"], out_dir, base_review,
                              version)
            rows.append(row)
            pd.DataFrame(rows).to_csv(out_dir / "summary.csv", index=False)
            if row["converged"]:
                break
    summary = out_dir / "summary.csv"
    return {"csv": summary, "json": [out_dir / f"{r['case']}.json" for r in rows],
            "png": [out_dir / f"{r['case']}.png" for r in rows if r["converged"]],
            "summary": rows}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", nargs="?", default=None)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    main(args.out_dir, quick=args.quick)
    sys.exit(0)
