"""Benchmark of the spatial model (issue 13) beside the planar one, same run.

Run as ``python benchmarks/spatial.py`` (a few minutes on 2 cores). Prints a table and
writes ``results/benchmarks/spatial.csv``. Measured (medians of repeats; the load
average at start is written too -- timings on a shared machine are noisy):

* model build: inline4-transverse and karabulut2012-spatial (target 2 s), and the
  planar karabulut2012 (consistent) for comparison; dynamics instruction counts;
* modes: ``engine_modes`` per call with a built model (target 5 ms inside Python),
  and from the engine alone (builds the held-crank matrices, what ``mountopt modes``
  pays);
* periodic: collocation at 3000 r/min, cold (from the solver's guess) and warm (from
  the solution at the same point), jit off and on, for inline4-transverse (targets:
  warm 20 ms, cold 200 ms) and the planar consistent engine (the floors of a solve,
  residual, Jacobian blocks and factorisation, are in benchmarks/periodic.py).
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import pandas as pd
from timing import Table, median_time

from mountopt.description.engine import load_engine
from mountopt.model import build_model
from mountopt.model.modes import engine_modes
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks" / "spatial.csv"
TARGETS = {"build": 2.0, "modes": 0.005, "warm": 0.020, "cold": 0.200}
OP = OperatingPoint.from_rpm(3000.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    table = Table(widths=(45, 26))
    row, rows = table.add, table.rows
    table.machine()
    engines = {
        "inline4-transverse": load_engine("inline4-transverse"),
        "karabulut2012-spatial": load_engine("karabulut2012-spatial"),
        "karabulut2012 (planar consistent)": load_engine(None, {"model.formulation":
                                                                "consistent"}),
    }
    models = {}
    for name, eng in engines.items():
        t = median_time(lambda eng=eng: build_model(eng), args.repeats)
        models[name] = m = build_model(eng)
        note = f"dynamics {m.dynamics.n_instructions()} instructions, {m.n_q} DOF"
        row("model build", name, t, "s", args.repeats, note)
        if m.n_q == 7:
            row("target build <= 2 s", name, "PASS" if t <= TARGETS["build"] else "MISS", "")

    eng, model = engines["inline4-transverse"], models["inline4-transverse"]
    n = 200
    t = median_time(lambda: engine_modes(eng, model=model), n)
    row("modes per call, model built", "inline4-transverse", t, "s", n)
    row("target modes <= 5 ms", "", "PASS" if t <= TARGETS["modes"] else "MISS", "",
        note=f"factor {t / TARGETS['modes']:.2f}")
    t = median_time(lambda: engine_modes(eng), args.repeats)
    row("modes from the engine (held matrices built)", "inline4-transverse", t, "s",
        args.repeats, "what mountopt modes pays besides start-up")

    for name in ("inline4-transverse", "karabulut2012 (planar consistent)"):
        for jit in (False, True):
            setting = f"{name.split(' ')[0]}, jit {'on' if jit else 'off'}"
            m = build_model(engines[name], jit=jit) if jit else models[name]
            solver = CollocationSolver(m)
            first = solver.solve(OP)  # builds the rootfinder and its Jacobian
            assert first.converged, first.message
            cold = [solver.solve(OP) for _ in range(3)]
            t_cold = statistics.median(s.solve_time for s in cold)
            warm = [solver.solve(OP, warm=first) for _ in range(args.repeats)]
            t_warm = statistics.median(s.solve_time for s in warm)
            row("collocation cold solve (Newton)", setting, t_cold, "s", 3,
                f"{cold[0].iterations} Newton iterations, load {first.load_torque:.5g} N m")
            row("collocation warm solve (Newton)", setting, t_warm, "s", args.repeats,
                f"{warm[0].iterations} Newton iterations")
            if name.startswith("inline4"):
                row("target warm <= 20 ms", setting,
                    "PASS" if t_warm <= TARGETS["warm"] else "MISS", "",
                    note=f"factor {t_warm / TARGETS['warm']:.1f}")
                row("target cold <= 200 ms", setting,
                    "PASS" if t_cold <= TARGETS["cold"] else "MISS", "",
                    note=f"factor {t_cold / TARGETS['cold']:.1f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(args.out, index=False)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
