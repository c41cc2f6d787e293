"""Convergence of the collocation mesh: degree x scheme x n_intervals at two speeds.

Run as ``python studies/convergence/mesh_study.py`` (about 4 minutes on 2 cores).
Writes ``results/convergence/mesh_study.csv`` and ``results/convergence/mesh_study.png``
and prints the recommended default mesh.

For degree 2, 3, 4, Radau and Legendre points and n_intervals 15 ... 240, the
periodic steady state at 3000 and 1200 r/min (speed given) is solved cold with the
jit-off model. Metrics: load torque, speed fluctuation (max - min) / mean, mount A
force amplitude and transmitted force amplitude ((max - min) / 2), and the state at
theta = 0 (max over the states of the error relative to that state's largest
magnitude over the cycle). Each amplitude-type metric is evaluated two ways:

* ``dense``: the collocation polynomials evaluated on a uniform grid of DENSE points
  over the cycle, the extremes refined by a parabola through the extreme sample and
  its neighbours. This is the discretisation error of the collocation solution.
* ``sampled``: what :func:`mountopt.metrics.compute_metrics` reports, i.e. max/min
  over the solution's own samples (the collocation points). Adds the error of
  sampling the extremes, O((k delta)^2) for a harmonic of order k and sample gap
  delta, which does not shrink with the degree.

Reference: 960 intervals, degree 4, Legendre (dense). It is cross-checked against
ShootingSolver with CVODES rtol 1e-12 reporting DENSE uniform samples (same refinement).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from mountopt.description.engine import load_engine
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint, ShootingSolver
from mountopt.solvers.periodic.solution import CYCLE

ROOT = Path(__file__).resolve().parents[2]
OUT_DIR = ROOT / "results" / "convergence"
SPEEDS_RPM = (3000.0, 1200.0)
DEGREES = (2, 3, 4)
SCHEMES = ("radau", "legendre")
INTERVALS = (15, 30, 60, 120, 240)
REFERENCE = (960, 4, "legendre")
DENSE = 7680  # uniform evaluation points per cycle (divisible by every n_intervals)
TOL = 1e-6  # relative error aimed at in every metric
METRICS = ("load_torque", "speed_fluctuation", "mount_a_amplitude",
           "transmitted_amplitude")
SAMPLED_KEYS = {"load_torque": "load_torque_Nm", "speed_fluctuation": "speed_fluctuation",
                "mount_a_amplitude": "mount_a_force_amplitude_N",
                "transmitted_amplitude": "transmitted_force_amplitude_N"}


def refined_extremes(v: np.ndarray) -> tuple[float, float]:
    """(max, min) of a uniformly sampled periodic signal, each refined by a parabola."""
    out = []
    for sign in (1.0, -1.0):
        u = sign * v
        i = int(np.argmax(u))
        a, b, c = u[i - 1], u[i], u[(i + 1) % len(u)]
        den = a - 2 * b + c
        out.append(sign * (b - (a - c) ** 2 / (8 * den) if den < 0 else b))
    return out[0], out[1]


def dense_states(solver: CollocationSolver, w: np.ndarray, theta: np.ndarray
                 ) -> np.ndarray:
    """Collocation polynomials (start node + collocation points) evaluated at theta."""
    N, d, h = solver.N, solver.d, solver.h
    Z = w[:-1].reshape(N, d + 1, 6)
    nodes = np.concatenate([[0.0], solver.tau.ravel()])
    k = np.minimum((theta // h).astype(int), N - 1)
    tau = theta / h - k
    L = np.ones((theta.size, d + 1))
    for j in range(d + 1):
        for m in range(d + 1):
            if m != j:
                L[:, j] *= (tau - nodes[m]) / (nodes[j] - nodes[m])
    return np.einsum("nj,njs->ns", L, Z[k])


def dense_metrics(model, theta, Z, load, mean_speed) -> dict:
    """Metrics from states (phi, y, omega, ...) on a uniform grid over the cycle."""
    X = np.vstack([theta, Z[:, :5].T])
    U = np.vstack([np.full(theta.size, load), np.zeros(theta.size)])
    Y = np.array(model.outputs.map(theta.size)(X, model.p0, U))
    names = model.output_names
    om_max, om_min = refined_extremes(Z[:, 2])
    out = {"load_torque": load, "speed_fluctuation": (om_max - om_min) / mean_speed}
    for key, col in (("mount_a_amplitude", "mount_a_force_N"),
                     ("transmitted_amplitude", "transmitted_force_N")):
        hi, lo = refined_extremes(Y[names.index(col)])
        out[key] = (hi - lo) / 2
    return out


def collocation_case(model, op, N, d, scheme, repeats):
    t0 = time.perf_counter()
    solver = CollocationSolver(model, n_intervals=N, degree=d, scheme=scheme)
    t_build = time.perf_counter() - t0
    times, sol = [], None
    for _ in range(repeats):
        sol = solver.solve(op)
        times.append(sol.solve_time)
    theta = np.arange(DENSE) * CYCLE / DENSE
    row = {"n_intervals": N, "degree": d, "scheme": scheme,
           "n_unknowns": solver.n_w, "converged": sol.converged,
           "iterations": sol.iterations, "build_time_s": t_build,
           "solve_time_s": float(np.median(times))}
    if not sol.converged:
        return row, None
    Z = dense_states(solver, sol.raw, theta)
    dense = dense_metrics(model, theta, Z, sol.load_torque, sol.mean_speed)
    sampled = compute_metrics(sol, spectra=False)
    for m in METRICS:
        row[f"{m}"] = dense[m]
        row[f"{m}_sampled"] = sampled[SAMPLED_KEYS[m]]
    row["z0"] = Z[0, :5]
    return row, Z


def run_study(degrees, repeats) -> pd.DataFrame:
    """Solve every case at every speed; one row per case plus the reference checks."""
    model = build_model(load_engine())
    rows, checks = [], []
    for rpm in SPEEDS_RPM:
        op = OperatingPoint.from_rpm(rpm)
        print(f"\n== {rpm:g} r/min: reference {REFERENCE} ==", flush=True)
        ref, Zref = collocation_case(model, op, *REFERENCE, repeats=1)
        if Zref is None:
            raise RuntimeError(f"reference did not converge at {rpm:g} r/min")
        scale = np.max(np.abs(Zref[:, :5]), axis=0)
        print(f"  load torque {ref['load_torque']:.10g} N m, solve {ref['solve_time_s']:.2f} s")
        # Independent check of the reference: shooting, tight CVODES tolerances.
        shooter = ShootingSolver(model, n_samples=DENSE, rtol=1e-12, atol=1e-14, tol=1e-9)
        t0 = time.perf_counter()
        ssol = shooter.solve(op, warm=np.concatenate([ref["z0"], [ref["load_torque"]]]))
        t_sh = time.perf_counter() - t0
        sh = dense_metrics(model, shooter.theta, ssol.states[:, 1:], ssol.load_torque,
                           ssol.mean_speed)
        check = {"rpm": rpm, "scheme": "shooting-check", "converged": ssol.converged,
                 "solve_time_s": t_sh}
        for m in METRICS:
            check[f"err_{m}"] = abs(sh[m] - ref[m]) / abs(ref[m])
        check["err_z0"] = float(np.max(np.abs(ssol.states[0, 1:6] - ref["z0"]) / scale))
        checks.append(check)
        print("  reference vs shooting (rtol 1e-12), relative: " + ", ".join(
            f"{m} {check['err_' + m]:.1e}" for m in (*METRICS, "z0")), flush=True)
        for scheme in SCHEMES:
            for d in degrees:
                for N in INTERVALS:
                    row, Z = collocation_case(model, op, N, d, scheme, repeats)
                    row["rpm"] = rpm
                    if Z is not None:
                        for m in METRICS:
                            row[f"err_{m}"] = abs(row[m] - ref[m]) / abs(ref[m])
                            row[f"err_{m}_sampled"] = abs(
                                row[f"{m}_sampled"] - ref[m]) / abs(ref[m])
                        row["err_z0"] = float(np.max(np.abs(row["z0"] - ref["z0"]) / scale))
                        row["err_max"] = max(row[f"err_{m}"] for m in METRICS)
                        row["err_max_sampled"] = max(row[f"err_{m}_sampled"] for m in METRICS)
                    row.pop("z0", None)
                    rows.append(row)
                    print(f"  {scheme:8s} d={d} N={N:3d}: "
                          + ("NOT CONVERGED" if Z is None else
                             f"max err {row['err_max']:.1e} (sampled "
                             f"{row['err_max_sampled']:.1e}), z0 {row['err_z0']:.1e}, "
                             f"{row['solve_time_s'] * 1e3:.0f} ms"), flush=True)
    df = pd.DataFrame(rows + checks)
    cols = ["rpm", "scheme", "degree", "n_intervals", "n_unknowns", "converged",
            "iterations", "solve_time_s", "build_time_s"]
    return df[cols + [c for c in df.columns if c not in cols]]


def recommend(df: pd.DataFrame) -> None:
    """Print the worst case over the speeds and the cheapest mesh meeting TOL."""
    for _, c in df[df.scheme == "shooting-check"].iterrows():
        print(f"reference check at {c.rpm:g} r/min (|shooting - reference| / reference): "
              + ", ".join(f"{m} {c['err_' + m]:.1e}" for m in (*METRICS, "z0")))
    cases = df[df.scheme != "shooting-check"].astype(
        {"degree": int, "n_intervals": int, "n_unknowns": int})
    worst = cases.groupby(["scheme", "degree", "n_intervals"]).agg(
        err_max=("err_max", "max"), err_max_sampled=("err_max_sampled", "max"),
        err_z0=("err_z0", "max"), n_unknowns=("n_unknowns", "first"),
        solve_time_s=("solve_time_s", "mean"), converged=("converged", "all")).reset_index()
    worst = worst.sort_values(["n_unknowns", "solve_time_s"])
    print("\nworst case over both speeds (relative errors; dense / as reported):")
    print(worst.to_string(index=False, float_format=lambda v: f"{v:.2e}"))
    # Fewest unknowns with every dense metric error < TOL at every speed.
    ok = worst[worst.converged & (worst.err_max < TOL)]
    if ok.empty:
        print(f"\nno mesh reaches {TOL:g} in every metric at both speeds")
        return
    best = ok.iloc[0]
    print(f"\nrecommended default: n_intervals={int(best.n_intervals)}, degree={int(best.degree)}, "
          f"scheme={best.scheme}: max relative error {best.err_max:.1e} (dense), "
          f"{best.err_max_sampled:.1e} (sampled metrics), state {best.err_z0:.1e}, "
          f"{int(best.n_unknowns)} unknowns, {best.solve_time_s * 1e3:.0f} ms cold (jit off)")


def plot(df: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    cases = df[(df.scheme != "shooting-check") & (df.converged == True)]  # noqa: E712
    degrees = sorted(cases.degree.dropna().unique().astype(int))
    fig, axes = plt.subplots(len(SPEEDS_RPM), len(METRICS) + 1, figsize=(19, 7.5),
                             squeeze=False)
    colors = {2: "tab:blue", 3: "tab:orange", 4: "tab:green"}
    for i, rpm in enumerate(SPEEDS_RPM):
        sub = cases[cases.rpm == rpm]
        for j, m in enumerate((*METRICS, "cost")):
            ax = axes[i, j]
            for scheme in SCHEMES:
                for d in degrees:
                    s = sub[(sub.scheme == scheme) & (sub.degree == d)].sort_values(
                        "n_intervals")
                    style = "-o" if scheme == "radau" else "--s"
                    if m == "cost":
                        ax.loglog(s.n_unknowns, s.err_max, style, color=colors[d], ms=4,
                                  label=f"{scheme} d={d}")
                        continue
                    ax.loglog(s.n_intervals, s[f"err_{m}"], style, color=colors[d], ms=4,
                              label=f"{scheme} d={d}")
                    if scheme == "radau" and d == 3:
                        ax.loglog(s.n_intervals, s[f"err_{m}_sampled"], ":x", color="gray",
                                  ms=4, label="radau d=3, as sampled")
            ax.axhline(TOL, color="k", lw=0.8, ls=":")
            ax.grid(True, which="both", alpha=0.3)
            if m == "cost":
                ax.set_title(f"max of the 4 errors vs unknowns, {rpm:g} r/min", fontsize=9)
                ax.set_xlabel("unknowns (solve cost ~ unknowns)")
                ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            else:
                ax.set_title(f"{m.replace('_', ' ')}, {rpm:g} r/min", fontsize=9)
                ax.set_xlabel("n_intervals")
                ax.set_xticks(INTERVALS)
                ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
                ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            if j == 0:
                ax.set_ylabel("relative error vs reference")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"Collocation mesh convergence (reference {REFERENCE[0]} intervals, "
                 f"degree {REFERENCE[1]}, {REFERENCE[2]}; dense evaluation, gray: as "
                 "sampled by compute_metrics)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2, help="solves per case (median)")
    ap.add_argument("--quick", action="store_true", help="degree 3 only (smoke test)")
    ap.add_argument("--plot-only", action="store_true",
                    help="re-plot and re-recommend from the existing CSV")
    ap.add_argument("--out", type=Path, default=OUT_DIR,
                    help=f"output directory (default {OUT_DIR}); give another for --quick")
    args = ap.parse_args(argv)
    out_dir = args.out
    csv = out_dir / "mesh_study.csv"
    if args.plot_only:
        df = pd.read_csv(csv)
    else:
        df = run_study((3,) if args.quick else DEGREES, args.repeats)
        out_dir.mkdir(parents=True, exist_ok=True)
        df.to_csv(csv, index=False)
    recommend(df)
    plot(df, out_dir / "mesh_study.png")
    print(f"\nwrote {csv}, {out_dir / 'mesh_study.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
