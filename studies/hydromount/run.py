"""Hydraulic mounts tuned for idle against the best Kelvin-Voigt mounts (issue 15).

The paper's engine (``karabulut2012``, planar) at idle, 1000 r/min (the twin fires
every revolution: order 1 at 16.7 Hz, order 2 at 33.3 Hz carry the transmitted force).
Five designs of its two mounts A and B, each judged by the amplitude of the
transmitted force F_A + F_B at idle, 3000 and 6000 r/min:

* ``paper``: the paper's rubber mounts, Kelvin-Voigt k = 250 kN/m, c = 2000 N s/m;
* ``kelvin-voigt idle``: the best Kelvin-Voigt mounts for idle, ``mountopt.design``
  over k and c (target min-mount-force at 1000 r/min);
* ``hydraulic idle``: both mounts hydraulic (piston area 5e-3 m^2, lower compliance
  1e-8 m^5/N as the example hydromount), the optimiser choosing k, c, the upper
  chamber compliance C_1 and the inertia track's inertance I_i and resistance R_i
  (within a plausible hydromount's bounds: R_i >= 1e7 N s/m^5, below which the loss
  angle peaks above 80 deg). The objective is multimodal in the track (the notch and
  the resonance of the fluid path can sit on either idle order), so a coarse grid over
  (C_1, I_i, R_i) at the Kelvin-Voigt optimum's k picks the start and IPOPT tunes all
  five from there;
* ``kelvin-voigt idle+6000`` and ``hydraulic idle+6000``: the same, minimising the worst
  of the forces at 1000 and 6000 r/min (each relative to its start design's,
  ``aggregate = "max"``): a design that must also isolate at top speed.

Both optimisations under the same constraint: static roll under the idle load at most
0.01 rad (the mounts must still hold the engine; the hydromount's static rate is
k + A_p^2/(C_1 + C_2)); the other default constraints (speed fluctuation, isolation,
damping ratios) are off, since the point is the transmitted force at idle.

Writes to ``out_dir`` (default ``results/hydromount``): ``summary.csv`` (one row per
design and speed: force amplitude N, % of the paper's, orders 1 and 2), ``designs.json``
(the designs, the optimisers' status, the grid's best), ``hydromount.png`` (dynamic
stiffness and loss angle of the designs with the idle orders marked, and the forces).

``python studies/hydromount/run.py [OUT_DIR] [--quick]``; ``--quick``: the idle designs
only, a 24-interval mesh, a small grid and at most 40 IPOPT iterations (for the tests).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from mountopt.description.engine import load_engine
from mountopt.design import OptimizationSpec, optimize
from mountopt.design.mount_fit import engine_mount_directions
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

ROOT = Path(__file__).resolve().parents[2]
OUT_DIR = ROOT / "results" / "hydromount"
IDLE_RPM = 1000.0
SPEEDS_RPM = (IDLE_RPM, 3000.0, 6000.0)
HYDRAULIC = {"mounts.model": "hydraulic", "mounts.piston_area": 5e-3,
             "mounts.compliance_upper": 8e-11, "mounts.compliance_lower": 1e-8,
             "mounts.track_inertance": 2e6, "mounts.track_resistance": 1.2e8}
BOUNDS = {"mounts.compliance_upper": (2e-11, 1e-9), "mounts.track_inertance": (1e5, 2e7),
          "mounts.track_resistance": (1e7, 1e9)}
#: The speeds each pair of designs is optimised for.
CASES = {"idle": [IDLE_RPM], "idle+6000": [IDLE_RPM, 6000.0]}
#: The constraint both designs share; everything else off (module doc).
COMMON = dict(max_fluctuation=None, max_static_bounce=None, isolation=False,
              damping_ratio=None, max_static_roll=0.01, aggregate="max")
FORCE = "transmitted_force_amplitude_N"


def _grid(engine, quick: bool, n_intervals: int, refs: dict[str, dict[float, float]],
          cases: dict[str, list[float]]) -> dict[str, tuple[dict, float]]:
    """For each case, the (C_1, I_i, R_i) of a log grid at the engine's k, c with the
    smallest worst force relative to ``refs[case][speed]`` over its speeds."""
    model = build_model(engine)
    solver = CollocationSolver(model, n_intervals=n_intervals)
    speeds = sorted({s for v in cases.values() for s in v})
    shape = (2, 5, 3) if quick else (4, 12, 5)
    best: dict[str, tuple[dict, float]] = {c: ({}, np.inf) for c in cases}
    for C1 in np.geomspace(*BOUNDS["mounts.compliance_upper"], shape[0]):
        for I in np.geomspace(*BOUNDS["mounts.track_inertance"], shape[1]):
            for R in np.geomspace(*BOUNDS["mounts.track_resistance"], shape[2]):
                values = {"mounts.compliance_upper": float(C1),
                          "mounts.track_inertance": float(I),
                          "mounts.track_resistance": float(R)}
                p = model.params(values, validate=False)
                f = {}
                for rpm in speeds:
                    sol = solver.solve(OperatingPoint.from_rpm(rpm), p)
                    f[rpm] = compute_metrics(sol)[FORCE] if sol.converged else np.inf
                for case, case_speeds in cases.items():
                    score = max(f[r] / refs[case][r] for r in case_speeds)
                    if score < best[case][1]:
                        best[case] = (values, score)
    return best


def _run_info(result, engine, speeds) -> dict:
    keys = ["mounts.k", "mounts.c"] + ([*BOUNDS] if engine.mounts.model == "hydraulic"
                                       else [])
    return {"converged": result.converged, "status": result.status,
            "iterations": result.iterations, "speeds_rpm": list(speeds),
            "design": {k: float(engine.get(k)) for k in keys},
            "constraints": result.constraint_report}


def _forces(engine, n_intervals: int) -> list[dict]:
    """Transmitted force at each review speed (periodic collocation, the same mesh)."""
    model = build_model(engine)
    solver = CollocationSolver(model, n_intervals=n_intervals)
    rows = []
    for rpm in SPEEDS_RPM:
        m = compute_metrics(solver.solve(OperatingPoint.from_rpm(rpm)).require_converged())
        rows.append({"speed_rpm": rpm, "force_amplitude_N": m[FORCE],
                     "order_1_N": m["transmitted_force_order_1"],
                     "order_2_N": m["transmitted_force_order_2"]})
    return rows


def main(out_dir: str | Path = OUT_DIR, quick: bool = False) -> dict:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n_int = 24 if quick else 60
    max_iter = 40 if quick else 300
    t0 = time.time()
    paper = load_engine()
    designs, info = {"paper": paper}, {"idle_rpm": IDLE_RPM, "n_intervals": n_int,
                                       "quick": quick, "bounds": BOUNDS}
    cases = {"idle": CASES["idle"]} if quick else CASES
    kv_runs = {}
    for case, speeds in cases.items():
        kv = optimize(paper, OptimizationSpec(free=["k", "c"], speeds_rpm=speeds,
                                              max_iter=max_iter, **COMMON),
                      n_intervals=n_int)
        if not kv.converged:
            raise RuntimeError(f"Kelvin-Voigt optimisation ({case}): {kv.message}")
        kv_runs[case] = kv
        designs[f"kelvin-voigt {case}"] = kv.engine_optimum
        info[f"kelvin-voigt {case}"] = _run_info(kv, kv.engine_optimum, speeds)
    # The grid starts at the idle Kelvin-Voigt optimum's k, the smallest damper.
    hyd_base = kv_runs["idle"].engine_optimum.with_values({**HYDRAULIC, "mounts.c": 50.0})
    refs = {case: {r: m[FORCE] for r, m in zip(cases[case], kv_runs[case].metrics_optimum,
                                               strict=True)} for case in cases}
    starts = _grid(hyd_base, quick, n_int, refs, cases)
    for case, speeds in cases.items():
        start = hyd_base.with_values(starts[case][0])
        hyd = optimize(start, OptimizationSpec(
            free=["k", "c", *BOUNDS], bounds=dict(BOUNDS), speeds_rpm=speeds,
            max_iter=max_iter, **COMMON), n_intervals=n_int)
        engine = hyd.engine_optimum if hyd.converged else start
        designs[f"hydraulic {case}"] = engine
        info[f"hydraulic {case}"] = {**_run_info(hyd, engine, speeds),
                                     "grid_start": starts[case][0],
                                     "grid_score": starts[case][1]}
    info["fixed"] = {k: HYDRAULIC[k] for k in ("mounts.piston_area",
                                                "mounts.compliance_lower")}
    forces = {name: _forces(e, n_int) for name, e in designs.items()}
    rows = []
    for name, fr in forces.items():
        for r, ref in zip(fr, forces["paper"], strict=True):
            rows.append({"design": name, **r, "percent_of_paper":
                         100 * r["force_amplitude_N"] / ref["force_amplitude_N"],
                         "n_intervals": n_int})
    summary = pd.DataFrame(rows)
    csv = out / "summary.csv"
    summary.to_csv(csv, index=False)
    info["seconds"] = time.time() - t0
    js = out / "designs.json"
    js.write_text(json.dumps(info, indent=2, default=float))
    png = out / "hydromount.png"
    _plot(designs, summary, png)
    print(summary.to_string(index=False))
    print(f"wrote {csv}, {js}, {png} ({info['seconds']:.0f} s)")
    return {"csv": str(csv), "json": str(js), "png": str(png), "summary": summary,
            "info": info}


def _plot(designs: dict, summary: pd.DataFrame, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 7), layout="constrained")
    FigureCanvasAgg(fig)
    ax_k, ax_f = fig.subplots(1, 2, width_ratios=(3, 2))
    ax_d = ax_k.twinx()
    f = np.geomspace(1, 500, 400)
    for i, (name, eng) in enumerate(designs.items()):
        d = engine_mount_directions(eng)[0]
        K = d.stiffness(f)
        ax_k.loglog(f, np.abs(K), color=f"C{i}", lw=1.5, label=f"{name} |K|")
        ax_d.semilogx(f, np.degrees(np.angle(K)), color=f"C{i}", lw=1.0, ls=":")
    for order in (1, 2):
        ax_k.axvline(order * IDLE_RPM / 60, color="0.5", ls="--", lw=0.8)
        ax_k.annotate(f"order {order} at idle", (order * IDLE_RPM / 60, 0.02),
                      xycoords=("data", "axes fraction"), rotation=90, fontsize=8)
    ax_k.set_xlabel("frequency (Hz)")
    ax_k.set_ylabel("dynamic stiffness |K| of one mount (N/m), solid")
    ax_d.set_ylabel("loss angle (deg), dotted")
    ax_k.legend(loc="lower left", fontsize=8)
    names = list(designs)
    width = 0.8 / len(names)
    for i, name in enumerate(names):
        s = summary[summary["design"] == name]
        x = np.arange(len(SPEEDS_RPM)) + (i - (len(names) - 1) / 2) * width
        ax_f.bar(x, s["force_amplitude_N"], width, color=f"C{i}", label=name)
    ax_f.set_yscale("log")
    ax_f.set_xticks(np.arange(len(SPEEDS_RPM)), [f"{r:g} r/min" for r in SPEEDS_RPM])
    ax_f.set_ylabel("transmitted force F_A + F_B amplitude (N)")
    ax_f.legend(fontsize=8)
    fig.suptitle("Hydraulic mounts tuned for idle vs the best Kelvin-Voigt mounts "
                 "(karabulut2012)")
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", nargs="?", default=str(OUT_DIR))
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    main(a.out_dir, a.quick)
    sys.exit(0)
