"""Benchmark of mount-system design (issue 14), run as ``python benchmarks/mount_system.py``.

Prints a table with PASS/MISS against the targets and writes
``results/benchmarks/mount_system.csv`` (the load average at start is recorded: the
machine is shared, timings are noisy).

* (a) decoupling of nine rates and six angles (rx, ry of each mount) on the three
  mounts of inline4-transverse, ``--target decouple`` (maximise the smallest
  dominant kinetic-energy share of the six modes): build + solve + independent
  checks, target 2 s;
* (b) the combined design of studies/mount_system_design (nine rates; frequency
  window 5..16 Hz, ke:rx and ke:z >= 0.75, static limits 10 mm and 0.03 rad under
  gravity, 150 N m full torque and a 3 g bump; minimum RMS of the vertical
  transmitted force, worst of 850 and 6000 r/min), target 30 s;
* (c) problem (a) by scipy's differential evolution on the same objective (the
  numeric modes of the held matrices, assigned to directions as the NLP's labels),
  stopped when it reaches mountopt's optimum to 1e-4 in share or after
  ``--de-max`` seconds: mountopt must be >= 20x faster.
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

from mountopt.description.engine import load_engine
from mountopt.design.modal_nlp import modal_values
from mountopt.design.mount_design import MountDesignProblem, combined_design
from mountopt.design.mount_rows import MountSystemSpec
from mountopt.design.mount_variables import tied_parameters
from mountopt.design.problem import OptimizationSpec
from mountopt.model.spatial.static import LoadCase

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks" / "mount_system.csv"
FREE15 = ["mount.*.k_?", "mount.*.rx", "mount.*.ry"]
TARGETS = {"decouple": 2.0, "combined": 30.0, "speedup": 20.0}
FORCE = "transmitted_force_z_rms_N"


def combined_spec() -> MountSystemSpec:
    return MountSystemSpec(
        frequency_window=(5.0, 16.0), constraints=[("ke", "rx", ">=", 0.75),
                                                   ("ke", "z", ">=", 0.75)],
        torque_Nm=150.0, load_cases=[LoadCase("bump", (0.0, 0.0, -3.0))],
        max_deflection=(0.01,) * 3, max_rotation=0.03, speeds_rpm=[850.0, 6000.0])


def force_spec() -> OptimizationSpec:
    """The periodic part of the combined design: the target at 850 and 6000 r/min, the
    practitioners' defaults off (the window and static limits replace them)."""
    return OptimizationSpec(target=f"min:{FORCE}", speeds_rpm=[850.0, 6000.0],
                            max_fluctuation=None, isolation=False, damping_ratio=None,
                            max_static_roll=None, max_static_bounce=None, jit=False)


def de_objective(pb: MountDesignProblem):
    """The NLP's objective as a numeric function of the unit design (1 - the smallest
    share of each mode in its baseline direction, modes matched to the baseline's
    labels by the largest share in that direction's assignment)."""
    from scipy.optimize import linear_sum_assignment

    s = ca.MX.sym("s", len(pb.variables))
    p = tied_parameters(pb.keys, pb.variables, s, pb.follow)
    M, _, K = pb.held(0.0, p)
    mk = ca.Function("mk", [s], [M, K])
    labels = pb.base.labels

    def f(u: np.ndarray) -> float:
        Mn, Kn = (np.array(a) for a in mk(u))
        try:
            L = np.linalg.cholesky(0.5 * (Mn + Mn.T))
        except np.linalg.LinAlgError:
            return 1.0
        Li = np.linalg.inv(L)
        _, w = np.linalg.eigh(Li @ (0.5 * (Kn + Kn.T)) @ Li.T)
        E = np.array(modal_values(Mn, Kn, Li.T @ w)["energy"])
        # Each direction's mode: the assignment of directions to modes (as the labels).
        rows, cols = linear_sum_assignment(-E)
        return 1.0 - float(min(E[r, c] for r, c in zip(rows, cols, strict=True)
                               if r in labels))

    return f


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--intervals", type=int, default=20)
    ap.add_argument("--de-max", type=float, default=300.0)
    args = ap.parse_args()
    rows = []

    def row(quantity, setting, value, unit, note=""):
        rows.append({"quantity": quantity, "setting": setting, "value": value,
                     "unit": unit, "note": note})
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        print(f"{quantity:<42} {setting:<22} {shown:>12} {unit:<5} {note}")

    row("machine", "", f"{os.cpu_count()} cores, {platform.machine()}", "",
        f"{date.today()}, casadi {ca.__version__}, python {sys.version.split()[0]}")
    row("load average at start", "", os.getloadavg()[0], "")
    engine = load_engine("inline4-transverse")

    # (a) decoupling, 15 variables
    times, res = [], None
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        res = MountDesignProblem(engine, MountSystemSpec(decouple=True), FREE15).solve()
        times.append(time.perf_counter() - t0)
    t_a = float(np.median(times))
    share = 1 - res.objective_optimum
    row("(a) decouple 9 rates + 6 angles", "build+solve+check", t_a, "s",
        f"{res.iterations} it., smallest share {100 * (1 - res.objective_baseline):.2f} -> "
        f"{100 * share:.3f} %, converged {res.converged}")
    row("target (a) <= 2 s", "", "PASS" if t_a <= TARGETS["decouple"] else "MISS", "")

    # (c) the same problem by differential evolution
    from scipy.optimize import differential_evolution

    pb = MountDesignProblem(engine, MountSystemSpec(decouple=True), FREE15)
    f = de_objective(pb)
    goal = res.objective_optimum + 1e-4
    state = {"best": 1.0, "n": 0, "t_reach": None}
    t0 = time.perf_counter()

    def counted(u):
        state["n"] += 1
        v = f(u)
        if v < state["best"]:
            state["best"] = v
            if v <= goal and state["t_reach"] is None:
                state["t_reach"] = time.perf_counter() - t0
        return v

    def stop(*_a, **_k):
        return state["t_reach"] is not None or time.perf_counter() - t0 > args.de_max

    differential_evolution(counted, [(0.0, 1.0)] * len(pb.variables), seed=0, tol=0,
                           maxiter=100000, polish=False, callback=stop)
    t_de = state["t_reach"] if state["t_reach"] is not None else time.perf_counter() - t0
    reached = state["t_reach"] is not None
    row("(c) differential evolution, same problem", "scipy, seed 0", t_de, "s",
        f"{state['n']} evaluations, best share {100 * (1 - state['best']):.3f} %, "
        + ("reached mountopt's optimum" if reached else
           f"stopped at {args.de_max:g} s without reaching it (ratio is a lower bound)"))
    ratio = t_de / t_a
    row("speed-up mountopt vs DE", "", ratio, "x")
    row("target speed-up >= 20x", "", "PASS" if ratio >= TARGETS["speedup"] else "MISS", "")

    # (b) combined design
    t0 = time.perf_counter()
    rb = combined_design(engine, combined_spec(), force_spec(), intervals=args.intervals)
    t_b = time.perf_counter() - t0
    note = f"{rb.iterations} it., converged {rb.converged}"
    if rb.converged:
        m0, m1 = rb.periodic.metrics_baseline, rb.periodic.metrics_optimum
        note += ", force " + ", ".join(
            f"{rpm:g} r/min {a[FORCE]:.2f} -> {b[FORCE]:.2f} N"
            for rpm, a, b in zip(rb.periodic.speeds_rpm, m0, m1, strict=True))
    row("(b) combined design", f"{args.intervals} intervals", t_b, "s", note)
    row("target (b) <= 30 s", "", "PASS" if t_b <= TARGETS["combined"] and rb.converged
        else "MISS", "")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(args.out, index=False)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
