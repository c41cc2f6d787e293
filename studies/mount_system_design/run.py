"""Mount-system design of the built-in inline4-transverse on three mounts (issue 14,
item 5). Writes to results/mount_system_design/.

Four designs, the nine rates k_u, k_v, k_w of the three mounts free (0.2..5 x):

1. ``baseline``: the engine file;
2. ``decoupling``: the classic problem, ``--target decouple`` (the smallest dominant
   kinetic-energy share of the six modes, maximised) with every mode in 5..16 Hz;
3. ``force``: minimum RMS of the vertical transmitted force, worst of idle
   (850 r/min) and 6000 r/min, nothing else;
4. ``combined``: the force target with the frequency window, ke:rx and ke:z >= 0.75,
   and static limits (10 mm per mount axis, 0.03 rad) under gravity, the 150 N m
   full-torque reaction and a 3 g bump, in one NLP.

For every design (``designs.csv``, ``<design>.toml``, ``<design>_modes.png`` the
kinetic-energy heat map): the six frequencies and the share of each mode in its own
direction (modes assigned to directions at that design, as the labels of
docs/optimize.md 8.2), the static deflections of the three load cases, and the
transmitted force at both speeds (periodic re-solve), in N and % of the baseline.

Run: ``python studies/mount_system_design/run.py [--quick] [--out DIR]``
(``--quick``: 12 collocation intervals instead of 30).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment

from mountopt.description.engine import engine_to_toml, load_engine
from mountopt.design.mount_design import MountDesignProblem, combined_design
from mountopt.design.mount_rows import MountSystemSpec
from mountopt.design.problem import OptimizationSpec
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.model.modes import DIRECTIONS, engine_modes
from mountopt.model.spatial.static import LoadCase, static_cases
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "mount_system_design"
SPEEDS = [850.0, 6000.0]
FORCE = "transmitted_force_z_rms_N"
REPORTED = ("transmitted_force_z_rms_N", "transmitted_force_vector_amplitude_N",
            "transmitted_moment_vector_amplitude_Nm")
CASES = [LoadCase("gravity", (0.0, 0.0, -1.0)), LoadCase("full torque", (0.0, 0.0, -1.0), 150.0),
         LoadCase("bump", (0.0, 0.0, -3.0))]
WINDOW = (5.0, 16.0)


def combined_spec() -> MountSystemSpec:
    return MountSystemSpec(frequency_window=WINDOW,
                           constraints=[("ke", "rx", ">=", 0.75), ("ke", "z", ">=", 0.75)],
                           torque_Nm=150.0, load_cases=[CASES[2]],
                           max_deflection=(0.01,) * 3, max_rotation=0.03, speeds_rpm=SPEEDS)


def force_spec() -> OptimizationSpec:
    """The periodic part of the force designs: the target at SPEEDS, the defaults of
    docs/optimize.md section 3 off (the window and static limits replace them)."""
    return OptimizationSpec(target=f"min:{FORCE}", speeds_rpm=list(SPEEDS),
                            max_fluctuation=None, isolation=False, damping_ratio=None,
                            max_static_roll=None, max_static_bounce=None, jit=False)


def describe(name: str, engine, solver_of) -> dict:
    """Frequencies, own-direction shares, static deflections, forces of a design."""
    m = engine_modes(engine)
    E = m.kinetic_energy_percent
    rows, cols = linear_sum_assignment(-E)
    row: dict = {"design": name}
    for r, c in sorted(zip(rows, cols, strict=True)):
        d = DIRECTIONS[r]
        row[f"f_{d}_Hz"] = m.frequencies_hz[c]
        row[f"ke_{d}_percent"] = E[r, c]
    row["tra_angle_deg"] = m.roll_axis_angle_deg
    for res in static_cases(engine, CASES):
        tag = res.case.name.replace(" ", "_")
        row[f"{tag}_max_deflection_mm"] = 1e3 * max(
            float(np.max(np.abs(d["deflection_local_m"]))) for d in res.mounts.values())
        row[f"{tag}_max_rotation_mrad"] = 1e3 * float(np.max(np.abs(res.block[3:])))
    model, solver = solver_of()
    values = {k: engine.get(k) for k in model.param_keys if k.startswith("mount.")}
    for rpm in SPEEDS:
        sol = solver.solve(OperatingPoint.from_rpm(rpm), params=model.params(values))
        if not sol.converged:
            raise RuntimeError(f"{name}: periodic solve at {rpm:g} r/min failed")
        mt = compute_metrics(sol)
        for k in REPORTED:
            row[f"{k}@{rpm:g}"] = mt[k]
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    n = 12 if args.quick else 30
    args.out.mkdir(parents=True, exist_ok=True)
    base = load_engine("inline4-transverse")
    cache: dict = {}

    def solver_of():
        if "s" not in cache:
            model = build_model(base)
            cache["s"] = (model, CollocationSolver(model, n_intervals=n))
        return cache["s"]

    designs, notes = {"baseline": base}, {}
    t0 = time.perf_counter()
    dec = MountDesignProblem(base, MountSystemSpec(decouple=True, frequency_window=WINDOW,
                                                   speeds_rpm=SPEEDS)).solve()
    notes["decoupling"] = {"converged": dec.converged, "iterations": dec.iterations,
                           "time_s": time.perf_counter() - t0, "design": dec.design}
    if dec.converged:
        designs["decoupling"] = dec.engine_optimum
    for name, spec in (("force", MountSystemSpec(speeds_rpm=SPEEDS)),
                       ("combined", combined_spec())):
        t0 = time.perf_counter()
        res = combined_design(base, spec, force_spec(), intervals=n)
        notes[name] = {"converged": res.converged, "iterations": res.iterations,
                       "time_s": time.perf_counter() - t0, "message": res.message,
                       "design": res.design if res.converged else None}
        if res.converged:
            designs[name] = res.engine_optimum
    table = pd.DataFrame([describe(k, e, solver_of) for k, e in designs.items()])
    for rpm in SPEEDS:
        for k in REPORTED:
            col = f"{k}@{rpm:g}"
            b = table.loc[table["design"] == "baseline", col].iloc[0]
            table[f"{col} (%)"] = 100 * table[col] / b
    table.to_csv(args.out / "designs.csv", index=False)
    (args.out / "runs.json").write_text(json.dumps(notes, indent=2, default=float))
    from mountopt.plotting.modes import plot_modes

    for k, e in designs.items():
        (args.out / f"{k}.toml").write_text(engine_to_toml(e))
        plot_modes(engine_modes(e), args.out / f"{k}_modes.png", title=f"{k} design")
    with pd.option_context("display.width", 200, "display.max_columns", 50):
        print(table.T.to_string(header=False))
    print(json.dumps({k: {kk: v for kk, v in d.items() if kk != "design"}
                      for k, d in notes.items()}, indent=1, default=float))
    return 0 if len(designs) == 4 else 1


if __name__ == "__main__":
    sys.exit(main())
