"""Benchmark of the periodic steady-state solvers at 3000 r/min (built-in engine).

Run as ``python benchmarks/periodic.py`` (about a minute on 2 cores). Prints a table
and writes ``results/benchmarks/periodic.csv`` (every row with the 1-minute load
average when it was taken). Measured:

* first run: model + solver build, first solve and every metric (all outputs), JIT
  on, with an *empty* compile cache, and again with the cache filled: the difference
  is the compile (target <= 3 s);
* collocation solves, JIT on and off: cold (from ``initial_guess``), warm from the
  solution at the same point, warm from the 2950 r/min solution as in a continuation
  step (that solution just computed, so its factorisation is reused), and warm from
  it with a fresh Jacobian (``neighbour, fresh J``: the solution is not the solver's
  last one). Medians of several repeats: the wall time of ``solve()`` and the Newton
  time (``sol.solve_time``), with the work counts (residual evaluations, Jacobians);
* the **floor** of each solve: its residual evaluations times the time of one
  residual, its Jacobians times (one Jacobian evaluation + one factorisation), its
  steps times one back-substitution, all measured in isolation; and the ratio of the
  solve to it (what the Python loop, the guess and the packaging add). Also the
  issue's plain-Newton floor: iterations x (residual + Jacobian + factorisation);
* the parts in isolation, and the former generic path for comparison (CasADi's AD
  Jacobian of the whole residual and CSparse's LU);
* shooting (CVODES + Newton), cold and warm, and the transient alternative: from the
  block at its static position under the load and the crank at the target mean speed,
  integrate cycle by cycle in crank angle (CVODES, ShootingSolver's tolerances) until
  the state at theta = 4 pi k is within 1e-6 of the periodic solution's state at
  theta = 0 (per state, relative to its largest magnitude over the cycle);
* targets (issue 12): JIT on: warm (same point) <= 3 ms, warm from a 50 r/min
  neighbour <= 8 ms, cold <= 15 ms; JIT off: warm <= 15 ms; transient / warm >= 2000x;
  first-run compile <= 3 s.

Options: ``--n-intervals``, ``--degree``, ``--scheme`` (another mesh), ``--out``,
``--no-transient`` (skip shooting and the transient, ~40 s). Timings on a shared
machine are noisy; medians are reported with the load average.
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
from timing import Table, load_avg, median_time

from mountopt.description.engine import load_engine
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint, ShootingSolver
from mountopt.solvers.periodic.solution import CYCLE

RPM = 3000.0
NEIGHBOUR_RPM = 2950.0
SETTLE_TOL = 1e-6
MAX_CYCLES = 4000  # cap of the transient (about 160 s of engine time at 3000 r/min)
MAX_TRANSIENT_WALL = 150.0  # s
TARGETS = {("warm", True): 0.003, ("neighbour", True): 0.008, ("cold", True): 0.015,
           ("warm", False): 0.015}
TARGET_RATIO = 2000.0
TARGET_FIRST_RUN = 3.0
OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks" / "periodic.csv"


def first_run(engine, mesh) -> dict:
    """Wall time of what ``mountopt periodic`` does with JIT (build, solve, every
    metric), with an empty compile cache and then with the filled one."""
    out = {}
    old = os.environ.get("MOUNTOPT_CACHE")
    with tempfile.TemporaryDirectory(prefix="mountopt_cache_") as tmp:
        os.environ["MOUNTOPT_CACHE"] = tmp
        try:
            for label in ("empty cache", "filled cache"):
                t0 = time.perf_counter()
                model = build_model(engine, jit=True)
                solver = CollocationSolver(model, **mesh)
                sol = solver.solve(OperatingPoint.from_rpm(RPM)).require_converged()
                m = compute_metrics(sol)
                out[label] = time.perf_counter() - t0
                assert m["converged"] and solver.jit_notice is None, solver.jit_notice
            out["libraries"] = sorted(p.name.rsplit("_", 1)[0] for p in Path(tmp).glob("*.so"))
        finally:
            if old is None:
                os.environ.pop("MOUNTOPT_CACHE", None)
            else:
                os.environ["MOUNTOPT_CACHE"] = old
    return out


def solve_series(solver, op, warm, repeats, before=None):
    """Medians of wall and Newton time of ``solver.solve(op, warm=warm)``; ``before``
    (a callable returning a fresh warm start) is run before each timed solve."""
    walls, newton, stats, sol = [], [], [], None
    for _ in range(repeats):
        start = before() if before is not None else warm
        t0 = time.perf_counter()
        sol = solver.solve(op, warm=start)
        walls.append(time.perf_counter() - t0)
        newton.append(sol.solve_time)
        stats.append(dict(solver.last_stats))
        if not sol.converged:
            raise RuntimeError(f"benchmark solve did not converge: {sol.message}")
    mid = int(np.argsort(walls)[len(walls) // 2])
    return {"wall": float(np.median(walls)), "newton": float(np.median(newton)),
            "stats": stats[mid], "sol": sol}


def parts(solver, sol, op, repeats=15) -> dict:
    """The parts of a Newton solve, each in isolation (medians)."""
    p, target = sol.params, CYCLE / op.speed_rad_s
    system = solver._system("speed")
    system.set_parameters(p, target)
    w = sol.raw
    out = {"residual": median_time(lambda: system.residual(w), repeats),
           "jacobian": median_time(lambda: system.blocks(w), repeats)}
    blocks = system.blocks(w)
    out["factorisation"] = median_time(lambda: solver.structured.factor(blocks), repeats)
    fac = solver.structured.factor(blocks)
    R = np.array(system.residual(w), float)
    out["step"] = median_time(lambda: fac.solve(R), repeats)
    out["packaging"] = median_time(
        lambda: solver._package(w, p, op, "converged", {}, 1, 0.0, 0.0), repeats)

    def all_outputs():
        s = solver._package(w, p, op, "converged", {}, 1, 0.0, 0.0)
        return s.outputs

    out["all outputs"] = median_time(all_outputs, repeats) - out["packaging"]
    out["initial guess"] = median_time(lambda: solver.initial_guess(op, p), repeats)
    return out


def generic_parts(solver, sol, op, repeats=7) -> dict:
    """The former path: CasADi's AD Jacobian of the whole residual (with the residual,
    as its rootfinder evaluates them) and CSparse's LU (numeric factorisation + solve)."""
    rf, _ = solver.mode("speed")
    jac = rf.get_function("jac_g_x")
    pt = np.concatenate([sol.params, [CYCLE / op.speed_rad_s]])
    out = jac(sol.raw, pt)
    J = next(o for o in (out if isinstance(out, (list, tuple)) else [out])
             if isinstance(o, ca.DM) and o.shape == (solver.n_w, solver.n_w))
    t_jac = median_time(lambda: jac(sol.raw, pt), repeats)
    ls = ca.Linsol("ls", "csparse", J.sparsity())
    ls.sfact(J)
    rhs = np.ones(solver.n_w)

    def lu():
        ls.nfact(J)
        return ls.solve(J, rhs)

    return {"generic Jacobian + residual": t_jac, "CSparse LU": median_time(lu, repeats),
            "nnz": J.nnz()}


def floor_of(stats: dict, pt: dict) -> tuple[float, float]:
    """(floor of this solve's work, the plain-Newton floor of its iterations)."""
    n_res, n_jac = stats["residuals"], stats["jacobians"]
    steps = max(n_res - 1, 0)
    floor = n_res * pt["residual"] + n_jac * (pt["jacobian"] + pt["factorisation"]) \
        + steps * pt["step"]
    plain = stats["iterations"] * (pt["residual"] + pt["jacobian"] + pt["factorisation"])
    return floor, plain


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


def settle(model, ref, load, omega0, rtol, atol):
    """Cycles and wall time of a transient to within SETTLE_TOL of ``ref``."""
    F = crank_angle_integrator(model, rtol, atol)
    p = model.p0
    keys = model.param_keys
    k, D = p[keys.index("mounts.k")], p[keys.index("mounts.spacing")]
    z = np.array([-load / (2 * k * (D / 2) ** 2), 0.0, omega0, 0.0, 0.0, 0.0])
    z_ref = ref.states[0, 1:6]
    scale = np.max(np.abs(ref.states[:, 1:6]), axis=0)
    pl = np.concatenate([p, [load]])
    t0, cycles, t_sim, reached = time.perf_counter(), 0, 0.0, False
    err = np.abs(z[:5] - z_ref) / scale
    while cycles < MAX_CYCLES and time.perf_counter() - t0 < MAX_TRANSIENT_WALL:
        zf = np.array(F(x0=z, p=pl)["xf"]).ravel()
        cycles += 1
        t_sim += zf[5]
        z = np.concatenate([zf[:5], [0.0]])
        err = np.abs(z[:5] - z_ref) / scale
        if err.max() < SETTLE_TOL:
            reached = True
            break
    return {"cycles": cycles, "wall": time.perf_counter() - t0, "sim_time": t_sim,
            "reached": reached, "error": float(err.max())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Benchmark of the periodic solvers.")
    ap.add_argument("--n-intervals", type=int, help="collocation mesh (default: solver's)")
    ap.add_argument("--degree", type=int, help="collocation degree (default: solver's)")
    ap.add_argument("--scheme", choices=("radau", "legendre"), help="(default: solver's)")
    ap.add_argument("--no-transient", action="store_true",
                    help="skip shooting and the transient run")
    ap.add_argument("--out", type=Path, default=OUT, help=f"CSV (default {OUT})")
    args = ap.parse_args(argv)
    mesh = {k: v for k, v in (("n_intervals", args.n_intervals), ("degree", args.degree),
                              ("scheme", args.scheme)) if v is not None}
    return run(mesh, args.out.resolve(), not args.no_transient)


def run(mesh: dict, out: Path, transient: bool) -> int:
    print(f"mountopt periodic benchmark, {date.today()}, {platform.node()}, "
          f"{os.cpu_count()} cores, casadi {ca.__version__}, load average {load_avg():.2f}")
    tab = Table()
    tab.add("machine", "", f"{os.cpu_count()} cores, {platform.machine()}", "",
            note=f"{date.today()}, casadi {ca.__version__}, python {platform.python_version()}")
    engine = load_engine()
    op, op_n = OperatingPoint.from_rpm(RPM), OperatingPoint.from_rpm(NEIGHBOUR_RPM)
    defaults = dict(zip(("n_intervals", "degree", "scheme"),
                        CollocationSolver.__init__.__defaults__[:3], strict=True))
    mesh = {**defaults, **mesh}
    label = f"{mesh['n_intervals']} x {mesh['degree']} {mesh['scheme']}"
    tab.add("collocation mesh", "", label, "", note="solver default" if mesh == defaults else "")

    print("\n[first run: build, solve, every metric; JIT, empty compile cache]")
    fr = first_run(engine, mesh)
    compile_s = fr["empty cache"] - fr["filled cache"]
    tab.add("first run, empty cache", "jit on", fr["empty cache"], "s",
            note="build model + solver, solve, compute_metrics (all outputs)")
    tab.add("same, filled cache", "jit on", fr["filled cache"], "s")
    tab.add("compile (difference)", "jit on", compile_s, "s",
            note="libraries: " + ", ".join(fr["libraries"]))

    results, floors = {}, {}
    for jit in (True, False):
        tag = f"jit {'on' if jit else 'off'}"
        print(f"\n[collocation, mesh {label}, {tag}]")
        model = build_model(engine, jit=jit)
        t0 = time.perf_counter()
        solver = CollocationSolver(model, **mesh)
        tab.add("CollocationSolver build", tag, time.perf_counter() - t0, "s")
        t0 = time.perf_counter()
        sol = solver.solve(op).require_converged()
        tab.add("first solve (cold; compiles/loads on first use)", tag,
                time.perf_counter() - t0, "s")
        reps = 15 if jit else 7
        res = {"cold": solve_series(solver, op, None, reps)}
        sol = res["cold"]["sol"]
        res["warm"] = solve_series(solver, op, sol, reps)
        sol_n = solver.solve(op_n, warm=sol).require_converged()
        res["neighbour"] = solve_series(
            solver, op, None, reps,
            before=lambda solver=solver, sol=sol: solver.solve(op_n, warm=sol))
        res["neighbour, fresh J"] = solve_series(solver, op, sol_n, reps)
        pt = parts(solver, sol, op)
        for key, r in res.items():
            st = r["stats"]
            floor, plain = floor_of(st, pt)
            floors[(key, jit)] = (floor, plain)
            tab.add(f"{key} (wall)", tag, r["wall"], "s", reps,
                    f"{st['iterations']} iterations: {st['residuals']} residuals, "
                    f"{st['jacobians']} Jacobians"
                    + (", factorisation reused" if st["reused_factorisation"] else ""))
            tab.add(f"{key} (Newton)", tag, r["newton"], "s", reps)
            tab.add(f"{key}: floor", tag, floor, "s",
                    note=f"ratio wall/floor {r['wall'] / floor:.2f}, Newton/floor "
                         f"{r['newton'] / floor:.2f}")
            tab.add(f"{key}: plain-Newton floor", tag, plain, "s",
                    note=f"{st['iterations']} x (residual + Jacobian + factorisation)")
        for k, v in pt.items():
            tab.add(f"part: {k}", tag, v, "s", 15)
        gp = generic_parts(solver, sol, op)
        tab.add("former: generic Jacobian + residual", tag, gp["generic Jacobian + residual"],
                "s", 7, f"{gp['nnz']} nonzeros; now {pt['jacobian'] * 1e3:.2f} ms + "
                f"{pt['residual'] * 1e3:.2f} ms")
        tab.add("former: CSparse LU (factor + solve)", tag, gp["CSparse LU"], "s", 7,
                f"now {pt['factorisation'] * 1e3:.2f} ms + {pt['step'] * 1e3:.2f} ms")
        results[jit] = res
        if not jit:
            model_plain, sol_plain = model, sol
    tab.add("load torque (collocation)", "", results[False]["cold"]["sol"].load_torque, "N m")

    tr = None
    if transient:
        print("\n[shooting]")
        shooter = ShootingSolver(model_plain)
        t0 = time.perf_counter()
        sol_s = shooter.solve(op).require_converged()
        tab.add("shooting cold solve (wall)", "", time.perf_counter() - t0, "s", 1,
                f"{sol_s.iterations} Newton iterations")
        tab.add("shooting warm, same point (wall)", "",
                median_time(lambda: shooter.solve(op, warm=sol_s), 2), "s", 2)
        z0 = sol_plain.raw[:-1].reshape(-1, 6)[0, :5]
        scale = np.max(np.abs(sol_s.states[:, 1:6]), axis=0)
        tab.add("collocation vs shooting, z(0)", "max rel.",
                float(np.max(np.abs(z0 - sol_s.states[0, 1:6]) / scale)), "")
        tab.add("collocation vs shooting, load", "rel.",
                abs(sol_plain.load_torque - sol_s.load_torque) / abs(sol_s.load_torque), "")
        print(f"\n[transient to within {SETTLE_TOL:g} of the periodic solution]")
        tr = settle(model_plain, sol_s, sol_s.load_torque, op.speed_rad_s, shooter.rtol,
                    shooter.atol)
        tab.add("transient: cycles to settle", "", tr["cycles"], "cycles",
                note="reached" if tr["reached"] else f"NOT reached, error {tr['error']:.1e}")
        tab.add("transient: engine time to settle", "", tr["sim_time"], "s")
        tab.add("transient: wall time to settle", "", tr["wall"], "s")

    print("\n[targets]")
    for (key, jit), target in TARGETS.items():
        tag = f"jit {'on' if jit else 'off'}"
        wall = results[jit][key]["wall"]
        floor = floors[(key, jit)][0]
        ok = wall <= target
        tab.add(f"target {key} <= {target * 1e3:.0f} ms", tag, "PASS" if ok else "MISS", "",
                note=f"{wall * 1e3:.2f} ms, factor {wall / target:.2f}; floor "
                     f"{floor * 1e3:.2f} ms (ratio {wall / floor:.2f})")
    ok = compile_s <= TARGET_FIRST_RUN
    tab.add(f"target first-run compile <= {TARGET_FIRST_RUN:g} s", "jit on",
            "PASS" if ok else "MISS", "",
            note=f"{compile_s:.2f} s, factor {compile_s / TARGET_FIRST_RUN:.2f}")
    if tr is not None:
        for key in ("warm", "neighbour", "cold"):
            ratio = tr["wall"] / results[True][key]["wall"]
            pre = "" if tr["reached"] else ">= "
            tab.add(f"ratio transient / {key}", "jit on", float(ratio), "x",
                    note=f"{pre}{ratio:.0f}x")
        ratio = tr["wall"] / results[True]["warm"]["wall"]
        ok = ratio >= TARGET_RATIO and tr["reached"]
        tab.add(f"target ratio transient / warm >= {TARGET_RATIO:.0f}x", "jit on",
                "PASS" if ok else "MISS", "", note=f"factor {ratio / TARGET_RATIO:.1f}")

    out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(tab.rows).to_csv(out, index=False)
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
