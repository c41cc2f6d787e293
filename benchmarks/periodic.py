"""Benchmark of the periodic steady-state solvers at 3000 r/min (built-in engine).

Run as ``python benchmarks/periodic.py`` (1-2 minutes on 2 cores). Prints a
table and writes ``results/benchmarks/periodic.csv``. Measured:

* model build time (jit off / on) and CollocationSolver build time (with jit on the
  C compile happens here, when the solver first asks for the dynamics' derivatives);
* collocation solve time, cold (from ``initial_guess``) and warm-started (from the
  solution at the same point, and from the 2950 r/min solution as in a continuation
  step), jit off and on: medians of several repeats, both the Newton time
  (``sol.solve_time``) and the wall time of ``solve()`` (adds the residual check and
  the evaluation of the outputs at every sample);
* shooting (CVODES + Newton), cold and warm;
* the transient alternative: from the block at its static position under the load
  and the crank at the target mean speed (constant), integrate with the same load
  torque, cycle by cycle in crank angle (CVODES, the tolerances of ShootingSolver),
  until the state at theta = 4 pi k is within 1e-6 of the periodic solution's state
  at theta = 0 (per state, relative to that state's largest magnitude over the
  cycle). Reference: the shooting solution (same integrator tolerances; the
  collocation mesh error is reported separately);
* targets: warm collocation <= 10 ms, cold <= 100 ms, >= 100x faster than the
  transient. A missed target is followed by a breakdown of the Newton solve
  (Jacobian evaluation, residual evaluation, sparse LU, output packaging).

Options: ``--n-intervals``, ``--degree``, ``--scheme`` benchmark another collocation
mesh (default: the solver's defaults); ``--out`` another CSV.

Timings on a shared machine are noisy; medians are reported and the load average at
start is written to the CSV.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

import casadi as ca
import numpy as np
import pandas as pd

from mountopt.engine import load_engine
from mountopt.model import build_model
from mountopt.periodic import CollocationSolver, OperatingPoint, ShootingSolver
from mountopt.periodic.solution import CYCLE

RPM = 3000.0
NEIGHBOUR_RPM = 2950.0
SETTLE_TOL = 1e-6
MAX_CYCLES = 4000  # cap of the transient (about 160 s of engine time at 3000 r/min)
MAX_TRANSIENT_WALL = 150.0  # s
TARGET_WARM, TARGET_COLD, TARGET_RATIO = 0.010, 0.100, 100.0
OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks" / "periodic.csv"


def timed(f, repeats: int = 1):
    """(median wall time, last result) of ``repeats`` calls of ``f``."""
    times, res = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = f()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), res


def median_solve(solver, op, warm, repeats):
    """Medians of the wall time and of sol.solve_time over ``repeats`` solves."""
    walls, newton, sol = [], [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        sol = solver.solve(op, warm=warm)
        walls.append(time.perf_counter() - t0)
        newton.append(sol.solve_time)
        if not sol.converged:
            raise RuntimeError(f"benchmark solve did not converge: {sol.message}")
    return float(np.median(walls)), float(np.median(newton)), sol


class Table:
    def __init__(self):
        self.rows = []

    def add(self, quantity, setting, value, unit, repeats=1, note=""):
        self.rows.append({"quantity": quantity, "setting": setting, "value": value,
                          "unit": unit, "repeats": repeats, "note": note})
        v = f"{value:.4g}" if isinstance(value, float) else str(value)
        print(f"  {quantity:<34} {setting:<22} {v:>12} {unit:<8} {note}", flush=True)


def collocation_parts(model, solver, sol, op):
    """Time the parts of one Newton solve: Jacobian, residual, LU, packaging."""
    rf, resf = solver.mode("speed")
    jac = rf.get_function("jac_g_x")
    target = CYCLE / op.speed_rad_s
    w, p = sol.raw, model.p0
    pt = np.concatenate([p, [target]])
    t_jac, out = timed(lambda: jac(w, pt), 7)
    J = next(o for o in (out if isinstance(out, (list, tuple)) else [out])
             if isinstance(o, ca.DM) and o.shape == (solver.n_w, solver.n_w))
    t_res, _ = timed(lambda: resf(w, p, target), 7)
    ls = ca.Linsol("ls", "csparse", J.sparsity())
    rhs = np.ones(solver.n_w)
    ls.sfact(J)  # symbolic analysis once, as in the Newton solver

    def lu():
        ls.nfact(J)
        return ls.solve(J, rhs)

    t_lu, _ = timed(lu, 7)
    t_pack, _ = timed(lambda: solver._package(w, p, op, True, "", 1, 0.0, 0.0), 7)
    return {"jacobian": t_jac, "residual": t_res, "lu": t_lu, "package": t_pack,
            "nnz": J.nnz()}


def explain(tab, label, parts, wall, newton, iters):
    """Attribute a solve's time to its parts (CasADi's Newton: one Jacobian+residual
    evaluation per iteration, one LU per iteration that takes a step)."""
    n_lu = max(iters - 1, 0)
    jac, lu = iters * parts["jacobian"], n_lu * parts["lu"]
    share = newton / max(jac + lu, 1e-12)  # split the measured Newton time pro rata
    est = {"Jacobian evaluation": jac * share,
           "sparse LU (CSparse)": lu * share,
           "residual check + outputs": wall - newton}
    total = sum(est.values())
    print(f"    breakdown of {label} ({iters} Newton iterations = {iters} Jacobian "
          f"evaluations + {n_lu} LU; wall {wall * 1e3:.1f} ms, Newton {newton * 1e3:.1f} ms):")
    for k, v in est.items():
        print(f"      {k:<28} {v * 1e3:8.1f} ms  ({100 * v / max(total, 1e-12):4.0f} %)")
    limiting = max(est, key=est.get)
    print(f"    -> limited by: {limiting}")
    tab.add(f"limiting part: {label}", "", limiting, "", note=f"{est[limiting] * 1e3:.1f} ms")


def crank_angle_integrator(model, rtol, atol):
    """CVODES over one cycle in crank angle; states (phi, y, omega, phi', y', t)."""
    theta = ca.SX.sym("theta")
    z = ca.SX.sym("z", 6)
    pl = ca.SX.sym("pl", len(model.p0) + 1)
    xdot = model.dynamics(ca.vertcat(theta, z[:5]), pl[:-1], ca.vertcat(pl[-1], 0))
    rhs = ca.vertcat(xdot[1:], 1) / z[2]
    return ca.integrator("transient_cycle", "cvodes",
                         {"t": theta, "x": z, "p": pl, "ode": rhs}, 0.0, CYCLE,
                         {"reltol": rtol, "abstol": atol, "max_num_steps": 100000})


def settle(model, ref, load, omega0, rtol, atol, extra_refs=()):
    """Cycles and wall time of a transient to within SETTLE_TOL of ``ref``."""
    F = crank_angle_integrator(model, rtol, atol)
    p = model.p0
    keys = model.param_keys
    k, D = p[keys.index("mounts.k")], p[keys.index("mounts.spacing")]
    z = np.array([-load / (2 * k * (D / 2) ** 2), 0.0, omega0, 0.0, 0.0, 0.0])
    z_ref = ref.states[0, 1:6]
    scale = np.max(np.abs(ref.states[:, 1:6]), axis=0)
    pl = np.concatenate([p, [load]])
    history, t_sim = [], 0.0
    extra_best = [np.inf] * len(extra_refs)
    t0 = time.perf_counter()
    reached = False
    err = np.abs(z[:5] - z_ref) / scale
    history.append((0, err.max()))
    cycles = 0
    while cycles < MAX_CYCLES and time.perf_counter() - t0 < MAX_TRANSIENT_WALL:
        zf = np.array(F(x0=z, p=pl)["xf"]).ravel()
        cycles += 1
        t_sim += zf[5]
        z = np.concatenate([zf[:5], [0.0]])
        err = np.abs(z[:5] - z_ref) / scale
        history.append((cycles, err.max()))
        for i, e in enumerate(extra_refs):
            extra_best[i] = min(extra_best[i], float(np.max(np.abs(z[:5] - e) / scale)))
        if err.max() < SETTLE_TOL:
            reached = True
            break
    wall = time.perf_counter() - t0
    return {"cycles": cycles, "wall": wall, "sim_time": t_sim, "reached": reached,
            "error": float(err.max()), "history": history, "extra_best": extra_best}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Benchmark of the periodic solvers.")
    ap.add_argument("--n-intervals", type=int, help="collocation mesh (default: solver's)")
    ap.add_argument("--degree", type=int, help="collocation degree (default: solver's)")
    ap.add_argument("--scheme", choices=("radau", "legendre"), help="(default: solver's)")
    ap.add_argument("--out", type=Path, default=OUT, help=f"CSV (default {OUT})")
    args = ap.parse_args(argv)
    mesh = {k: v for k, v in (("n_intervals", args.n_intervals), ("degree", args.degree),
                              ("scheme", args.scheme)) if v is not None}
    out = args.out.resolve()
    # CasADi's JIT writes its C sources and objects to the working directory.
    with tempfile.TemporaryDirectory(prefix="mountopt_bench_") as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            return run(mesh, out)
        finally:
            os.chdir(cwd)


def run(mesh: dict, out: Path) -> int:
    load_avg = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"mountopt periodic benchmark, {date.today()}, {platform.node()}, "
          f"{os.cpu_count()} cores, casadi {ca.__version__}, load average {load_avg:.2f}")
    tab = Table()
    tab.add("machine", "", f"{os.cpu_count()} cores, {platform.processor() or platform.machine()}",
            "", note=f"{date.today()}, casadi {ca.__version__}, python {platform.python_version()}")
    tab.add("load average at start", "", float(load_avg), "")
    engine = load_engine()
    op = OperatingPoint.from_rpm(RPM)
    op_n = OperatingPoint.from_rpm(NEIGHBOUR_RPM)
    results = {}

    defaults = dict(zip(("n_intervals", "degree", "scheme"),
                        CollocationSolver.__init__.__defaults__[:3], strict=True))
    mesh = {**defaults, **mesh}
    mesh_label = f"{mesh['n_intervals']} x {mesh['degree']} {mesh['scheme']}"
    print(f"\n[collocation, mesh {mesh_label} (n_intervals x degree scheme)]")
    tab.add("collocation mesh", "", mesh_label, "",
            note="solver default" if mesh == defaults else "")
    for jit in (False, True):
        tag = f"jit {'on' if jit else 'off'}"
        t_model, model = timed(lambda jit=jit: build_model(engine, jit=jit),
                               1 if jit else 5)
        tab.add("model build", tag, t_model, "s", 1 if jit else 5)
        t_solver, solver = timed(lambda model=model: CollocationSolver(model, **mesh))
        tab.add("CollocationSolver build", tag, t_solver, "s",
                note="includes the C compile" if jit else "")
        t_first, sol = timed(lambda solver=solver: solver.solve(op))
        tab.add("first solve (cold)", tag, t_first, "s",
                note="after build; any lazy set-up")
        reps_cold, reps_warm = 5, 15
        wall_c, newton_c, sol = median_solve(solver, op, None, reps_cold)
        tab.add("collocation cold solve (wall)", tag, wall_c, "s", reps_cold,
                f"{sol.iterations} Newton iterations")
        tab.add("collocation cold solve (Newton)", tag, newton_c, "s", reps_cold)
        wall_w, newton_w, sol_w = median_solve(solver, op, sol, reps_warm)
        tab.add("collocation warm, same point (wall)", tag, wall_w, "s", reps_warm,
                f"{sol_w.iterations} Newton iterations")
        tab.add("collocation warm, same point (Newton)", tag, newton_w, "s", reps_warm)
        sol_n = solver.solve(op_n, warm=sol).require_converged()
        wall_n, newton_n, sol_nn = median_solve(solver, op, sol_n, reps_warm)
        tab.add(f"collocation warm from {NEIGHBOUR_RPM:g} (wall)", tag, wall_n, "s",
                reps_warm, f"{sol_nn.iterations} Newton iterations")
        tab.add(f"collocation warm from {NEIGHBOUR_RPM:g} (Newton)", tag, newton_n, "s",
                reps_warm)
        results[jit] = dict(model=model, solver=solver, sol=sol, cold=(wall_c, newton_c,
                            sol.iterations), warm=(wall_w, newton_w, sol_w.iterations),
                            neighbour=(wall_n, newton_n, sol_nn.iterations))
    model = results[False]["model"]
    sol_c = results[False]["sol"]
    tab.add("load torque (collocation)", "", sol_c.load_torque, "N m")

    print("\n[shooting]")
    t_sh, shooter = timed(lambda: ShootingSolver(model))
    tab.add("ShootingSolver build", "jit off", t_sh, "s")
    t_cold_sh, sol_s = timed(lambda: shooter.solve(op))
    sol_s.require_converged()
    tab.add("shooting cold solve (wall)", "", t_cold_sh, "s", 1,
            f"{sol_s.iterations} Newton iterations")
    wall_ws, newton_ws, sol_ws = median_solve(shooter, op, sol_s, 2)
    tab.add("shooting warm, same point (wall)", "", wall_ws, "s", 2,
            f"{sol_ws.iterations} Newton iterations")
    tab.add("load torque (shooting)", "", sol_s.load_torque, "N m")
    z0_coll = sol_c.raw[:-1].reshape(-1, 6)[0, :5]  # collocation state at theta = 0
    scale = np.max(np.abs(sol_s.states[:, 1:6]), axis=0)
    dz = float(np.max(np.abs(z0_coll - sol_s.states[0, 1:6]) / scale))
    tab.add("collocation vs shooting, z(0)", "max rel.", dz, "",
            note="per state, relative to its cycle maximum")
    tab.add("collocation vs shooting, load", "rel.",
            abs(sol_c.load_torque - sol_s.load_torque) / abs(sol_s.load_torque), "")

    print(f"\n[transient to within {SETTLE_TOL:g} of the periodic solution; start: block "
          "static under the load, crank speed = target mean speed]")
    tr = settle(model, sol_s, sol_s.load_torque, op.speed_rad_s, shooter.rtol,
                shooter.atol, extra_refs=(z0_coll,))
    note = "reached" if tr["reached"] else (
        f"NOT reached within the cap ({MAX_CYCLES} cycles / {MAX_TRANSIENT_WALL:g} s); "
        f"error {tr['error']:.2e}")
    tab.add("transient: cycles to settle", "CVODES rtol 1e-10", tr["cycles"], "cycles",
            note=note)
    tab.add("transient: engine time to settle", "", tr["sim_time"], "s")
    tab.add("transient: wall time to settle", "", tr["wall"], "s")
    tab.add("transient: wall time per cycle", "", tr["wall"] / max(tr["cycles"], 1), "s")
    for c, e in tr["history"]:
        if c in (0, 100, 200, 400, 800) or c == tr["cycles"]:
            print(f"    cycle {c:5d}: max relative state error {e:.2e}")
    hist = np.array(tr["history"])
    sel = (hist[:, 1] < 1e-2) & (hist[:, 1] > 1e-5)
    if sel.sum() > 10:  # decay rate of the slow (crank-speed) mode
        rate = -np.polyfit(hist[sel, 0], np.log(hist[sel, 1]), 1)[0]
        tab.add("transient: slow-mode decay", "e-folding", 1 / rate, "cycles")
    tab.add("transient: closest to collocation z(0)", "", tr["extra_best"][0], "",
            note="floor set by the collocation mesh error")

    print("\n[targets]")
    verdicts = []
    for jit in (False, True):
        tag = f"jit {'on' if jit else 'off'}"
        r = results[jit]
        for label, (wall, newton, iters), target in (
                ("warm (same point)", r["warm"], TARGET_WARM),
                (f"warm (from {NEIGHBOUR_RPM:g})", r["neighbour"], TARGET_WARM),
                ("cold", r["cold"], TARGET_COLD)):
            ok = wall <= target
            factor = wall / target
            text = (f"{'PASS' if ok else 'MISS'}: collocation {label}, {tag}: "
                    f"{wall * 1e3:.1f} ms wall ({newton * 1e3:.1f} ms Newton) vs target "
                    f"{target * 1e3:.0f} ms -> factor {factor:.2f}")
            print("  " + text)
            tab.add(f"target {label} <= {target * 1e3:.0f} ms", tag,
                    "PASS" if ok else "MISS", "", note=f"factor {factor:.2f}")
            verdicts.append((ok, jit, label, wall, newton, iters))
        ratio = tr["wall"] / r["warm"][0]
        ratio_n = tr["wall"] / r["neighbour"][0]
        ok = ratio >= TARGET_RATIO and tr["reached"]
        pre = "" if tr["reached"] else ">= "
        print(f"  {'PASS' if ok else 'MISS'}: transient / warm collocation, {tag}: "
              f"{pre}{ratio:.0f}x (from {NEIGHBOUR_RPM:g}: {pre}{ratio_n:.0f}x) vs target "
              f"{TARGET_RATIO:.0f}x -> factor {ratio / TARGET_RATIO:.1f}")
        tab.add("ratio transient / warm collocation", tag, float(ratio), "x",
                note=f"from {NEIGHBOUR_RPM:g}: {ratio_n:.0f}x")
        tab.add(f"target ratio >= {TARGET_RATIO:.0f}x", tag, "PASS" if ok else "MISS", "",
                note=f"factor {ratio / TARGET_RATIO:.1f}")

    if not all(v[0] for v in verdicts):
        print("\n[profile of the collocation solve]")
        for jit in (False, True):
            tag = f"jit {'on' if jit else 'off'}"
            r = results[jit]
            parts = collocation_parts(r["model"], r["solver"], r["sol"], op)
            print(f"  {tag}: Jacobian {parts['nnz']} nonzeros, n_w = {r['solver'].n_w}")
            tab.add("Jacobian evaluation", tag, parts["jacobian"], "s", 7,
                    f"{parts['nnz']} nonzeros")
            tab.add("residual evaluation", tag, parts["residual"], "s", 7)
            tab.add("sparse LU, numeric + solve (CSparse)", tag, parts["lu"], "s", 7)
            tab.add("outputs/packaging", tag, parts["package"], "s", 7)
            for ok, j, label, wall, newton, iters in verdicts:
                if j == jit and not ok:
                    explain(tab, f"{label}, {tag}", parts, wall, newton, iters)

    out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(tab.rows).to_csv(out, index=False)
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
