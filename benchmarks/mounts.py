"""Benchmark of the mount models with internal states (issue 15).

Run as ``python benchmarks/mounts.py`` (under a minute on 2 cores). Prints a table and
writes ``results/benchmarks/mounts.csv``. Measured (medians of repeats; the load average
at start is written too, timings on a shared machine are noisy):

* periodic: collocation at 3000 r/min, cold (from the solver's guess) and warm (from the
  solution at the same point), with hydraulic mounts on every mount direction that
  carries the block's weight against Kelvin-Voigt mounts, for the planar karabulut2012
  (both mounts) and inline4-transverse (every mount's w direction); target: hydraulic
  at most 2x Kelvin-Voigt;
* datasheet fit: ``fit_mount`` on the two example datasheets (maxwell:3 and hydraulic,
  40 points each); target under 1 s.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd
from timing import Table, median_time

from mountopt.description.engine import load_engine
from mountopt.design.mount_fit import fit_mount, read_datasheet
from mountopt.model import build_model
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "benchmarks" / "mounts.csv"
OP = OperatingPoint.from_rpm(3000.0)
TARGET_RATIO, TARGET_FIT_S = 2.0, 1.0
HYD = {"piston_area": 5e-3, "compliance_upper": 8e-11, "compliance_lower": 1e-8,
       "track_inertance": 2e6, "track_resistance": 1.2e8}


def hydraulic(engine):
    """``engine`` with every vertical (planar) or w (spatial) mount direction hydraulic."""
    if engine.model.dof == "planar":
        return engine.with_values({"mounts.model": "hydraulic",
                                   **{f"mounts.{k}": v for k, v in HYD.items()}})
    values = {}
    for m in engine.mount:
        values[f"mount.{m.name}.model_w"] = "hydraulic"
        values.update({f"mount.{m.name}.{k}_w": v for k, v in HYD.items()})
    return engine.with_values(values)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    table = Table(widths=(40, 34))
    row, rows = table.add, table.rows
    table.machine()
    for name in ("karabulut2012", "inline4-transverse"):
        base = load_engine(name)
        times = {}
        for label, eng in (("kelvin-voigt", base), ("hydraulic", hydraulic(base))):
            model = build_model(eng)
            solver = CollocationSolver(model)
            sol = solver.solve(OP).require_converged()  # first solve: builds, not timed
            cold = median_time(lambda s=solver: s.solve(OP).require_converged(), args.repeats)
            warm = median_time(lambda s=solver, w=sol: s.solve(OP, warm=w).require_converged(),
                               args.repeats)
            times[label] = (cold, warm)
            note = f"{model.n_x} states ({model.n_internal} internal), {sol.iterations} Newton"
            row("periodic cold", f"{name}, {label}", cold, "s", args.repeats, note)
            row("periodic warm", f"{name}, {label}", warm, "s", args.repeats)
        for i, kind in enumerate(("cold", "warm")):
            ratio = times["hydraulic"][i] / times["kelvin-voigt"][i]
            row(f"hydraulic / kelvin-voigt, {kind}", name, ratio, "x", args.repeats,
                f"target <= {TARGET_RATIO:g}x: "
                + ("PASS" if ratio <= TARGET_RATIO else "MISS"))
    for sheet_name, model in (("synthetic_rubber_mount.csv", "maxwell:3"),
                              ("synthetic_hydromount.csv", "hydraulic")):
        sheet = read_datasheet(ROOT / "examples" / sheet_name)
        fit_mount(sheet, model)  # imports scipy, not timed
        t = median_time(lambda s=sheet, m=model: fit_mount(s, m), args.repeats)
        row("datasheet fit", f"{model} ({sheet_name})", t, "s", args.repeats,
            f"target < {TARGET_FIT_S:g} s: " + ("PASS" if t < TARGET_FIT_S else "MISS"))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(args.out, index=False)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
