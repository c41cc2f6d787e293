"""Mount stiffness and damping: k x c sweeps and the force / block-motion Pareto front.

1. Sweeps of ``mounts.k`` (1e5..1e6 N/m, 12 log-spaced values) and ``mounts.c``
   (500..5000 N s/m, 10 values) around the paper's design (k = 250 000 N/m,
   c = 2000 N s/m; the ranges of its Figure 11) at 3000 and 1200 r/min, periodic
   steady states on the default mesh (``mountopt.runs.sweep.sweep``). Each row is also
   checked against the optimiser's default practitioner constraints (static roll
   <= 0.01 rad, static bounce <= 1 mm, natural frequencies <= order 1 / sqrt 2,
   damping ratios 0.05..0.5, speed fluctuation <= the paper design's times
   ``BASELINE_MARGIN``): columns
   ``static_roll_rad``, ``natural_frequency_max_Hz``, ``damping_ratio_roll``,
   ``damping_ratio_bounce``, ``feasible`` (all but the fluctuation bound) and
   ``fluctuation_ok``. Contour maps of the transmitted force F_A + F_B, mount A's
   force and the cylinder-top motion, with the paper design, the best grid points and
   the infeasible region.
2. The two single-objective optima at 3000 r/min (k, c free, all default
   constraints): minimum transmitted force and minimum cylinder-top motion. They are
   the same design -- the front is a single point.
3. The Pareto front of transmitted force against cylinder-top motion at 1200 r/min
   (``mountopt.runs.pareto.pareto_front``, 25 points), where there is a trade-off: order 1
   (20 Hz) lies above the natural frequencies (isolation), so damping lowers the block
   motion a little and raises the transmitted force a lot. The speed-fluctuation
   bound is dropped there (the mounts change the fluctuation by less than 3e-4
   relative; README.md); the two ends with the bound are reported (``fluctuation_*``).

    python studies/mount_sweeps/run.py [OUTDIR] [--quick]

Writes to ``results/mount_sweeps/`` (or OUTDIR): ``sweep.csv``, ``best_points.csv``,
``sweep_3000rpm.png``, ``sweep_1200rpm.png``, ``optima_3000rpm.csv``,
``pareto_1200rpm.csv`` (+ sidecar), ``pareto_1200rpm.png``, ``summary.csv``.
``--quick`` (the tests): a 3 x 3 grid (and the paper design), 3 front points, 12
collocation intervals for the NLPs, no fluctuation check.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from mountopt.description.engine import load_engine
from mountopt.design import OptimizationSpec, optimize
from mountopt.design.problem import lowest_excitation_order
from mountopt.model import build_model
from mountopt.model.modal import damping_ratios, natural_frequencies, static_deflection
from mountopt.model.params import Params

try:  # "baseline" fluctuation limit: the baseline's value times this margin
    from mountopt.design.problem import BASELINE_MARGIN
except ImportError:  # before the margin was introduced: the value itself
    BASELINE_MARGIN = 1.0
from mountopt.runs.pareto import pareto_front
from mountopt.runs.sweep import sweep

REPO = Path(__file__).resolve().parents[2]
DEFAULT_OUT = REPO / "results" / "mount_sweeps"

F = "transmitted_force_amplitude_N"
FA = "mount_a_force_amplitude_N"
B = "top_displacement_amplitude_m"
METRICS = {F: ("F_A + F_B amplitude", "N", 1.0), FA: ("mount A force amplitude", "N", 1.0),
           B: ("cylinder-top displacement amplitude", "mm", 1e3)}
PAPER = {"mounts.k": 250000.0, "mounts.c": 2000.0}
SPEEDS = (3000.0, 1200.0)
FRONT_RPM = 1200.0
FRONT_POINTS = 25
QUICK_INTERVALS = 12  # collocation intervals of the NLPs with --quick (default: 60)


def grid(quick: bool) -> dict[str, np.ndarray]:
    if quick:
        return {"mounts.k": np.geomspace(1e5, 1e6, 3), "mounts.c": np.linspace(500, 5000, 3)}
    return {"mounts.k": np.geomspace(1e5, 1e6, 12), "mounts.c": np.linspace(500.0, 5000.0, 10)}


def front_spec(**changes) -> OptimizationSpec:
    """The front's problem: ``mountopt pareto --speed-rpm 1200 --max-fluctuation none``."""
    return OptimizationSpec(**{"speeds_rpm": [FRONT_RPM], "max_fluctuation": None, **changes})


# -- 1. sweeps -----------------------------------------------------------------------
def add_constraints(df: pd.DataFrame, engine) -> pd.DataFrame:
    """The optimiser's default practitioner constraints, evaluated at each row."""
    model = build_model(engine)
    form = engine.model.formulation
    spec = OptimizationSpec()
    lo, hi = spec.damping_ratio
    order = lowest_excitation_order(engine)
    paper_fluct = {}
    for rpm in SPEEDS:
        at = df[(df["speed_rpm"] == rpm) & ~df["grid"]]
        paper_fluct[rpm] = float(at["speed_fluctuation"].iloc[0]) if len(at) else math.nan
    cols = {n: [] for n in ("static_roll_rad", "natural_frequency_max_Hz",
                            "damping_ratio_roll", "damping_ratio_bounce", "feasible",
                            "fluctuation_ok")}
    for _, row in df.iterrows():
        P = Params(model.param_keys, model.params({"mounts.k": row["mounts.k"],
                                                    "mounts.c": row["mounts.c"]}))
        ok = bool(row["converged"])
        roll, bounce = (static_deflection(P, row["load_torque_Nm"]) if ok
                        else (math.nan, math.nan))
        f_max = float(max(natural_frequencies(P, form))) / (2 * math.pi)
        z_roll, z_bounce = (float(z) for z in damping_ratios(P, form))
        f_lim = order * row["speed_rpm"] / 60 / math.sqrt(2)
        cols["static_roll_rad"].append(float(roll))
        cols["natural_frequency_max_Hz"].append(f_max)
        cols["damping_ratio_roll"].append(z_roll)
        cols["damping_ratio_bounce"].append(z_bounce)
        cols["feasible"].append(ok and abs(roll) <= spec.max_static_roll
                                and abs(bounce) <= spec.max_static_bounce and f_max <= f_lim
                                and lo <= z_roll <= hi and lo <= z_bounce <= hi)
        cols["fluctuation_ok"].append(
            ok and row["speed_fluctuation"] <= paper_fluct[row["speed_rpm"]] * BASELINE_MARGIN)
    out = df.copy()
    for name, vals in cols.items():
        out[name] = vals
    return out


def run_sweep(outdir: Path, engine, quick: bool) -> pd.DataFrame:
    """The k x c grid at both speeds, then the paper design (``grid`` False)."""
    df = sweep(engine, grid(quick), speeds_rpm=list(SPEEDS))
    paper = sweep(engine, {k: [v] for k, v in PAPER.items()}, speeds_rpm=list(SPEEDS))
    df["grid"], paper["grid"] = True, False
    paper["point"] += len(df)
    df = pd.concat([df, paper], ignore_index=True)
    df = add_constraints(df, engine)
    df.to_csv(outdir / "sweep.csv", index=False)  # the sweep's columns + constraints
    return df


def best_points(df: pd.DataFrame) -> list[dict]:
    """Per speed and metric: the paper design, the grid minimum, the feasible minimum."""
    rows = []
    for rpm in SPEEDS:
        d = df[(df["speed_rpm"] == rpm) & df["converged"]]
        paper = d[~d["grid"]]
        d = d[d["grid"]]
        for metric in METRICS:
            for label, sel in (("paper design", paper), ("grid minimum", d),
                               ("feasible grid minimum", d[d["feasible"]])):
                if not len(sel):
                    continue
                r = sel.loc[sel[metric].idxmin()]
                rows.append({"speed_rpm": rpm, "metric": metric, "point": label,
                             "mounts.k": r["mounts.k"], "mounts.c": r["mounts.c"],
                             "value": r[metric], "feasible": bool(r["feasible"])})
    return rows


def plot_sweep_maps(df: pd.DataFrame, rpm: float, path: Path, front: pd.DataFrame | None):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    d = df[(df["speed_rpm"] == rpm) & df["grid"]].sort_values(["mounts.c", "mounts.k"])
    ks, cs = np.unique(d["mounts.k"]), np.unique(d["mounts.c"])
    fig = Figure(figsize=(16, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(METRICS))
    feas = d["feasible"].to_numpy(float).reshape(len(cs), len(ks))
    for ax, (metric, (label, unit, scale)) in zip(axes, METRICS.items(), strict=True):
        z = d[metric].to_numpy(float).reshape(len(cs), len(ks)) * scale
        cf = ax.contourf(ks, cs, z, levels=14, cmap="viridis")
        ax.contour(ks, cs, z, levels=14, colors="k", linewidths=0.3, alpha=0.5)
        fig.colorbar(cf, ax=ax, label=f"{label} ({unit})")
        if 0 < feas.sum() < feas.size:
            ax.contourf(ks, cs, feas, levels=[-0.5, 0.5], colors="none", hatches=["//"])
            ax.contour(ks, cs, feas, levels=[0.5], colors="w", linewidths=1.2)
        ax.plot(PAPER["mounts.k"], PAPER["mounts.c"], "*", ms=14, color="r",
                label="paper design")
        best = d.loc[d[metric].idxmin()]
        ax.plot(best["mounts.k"], best["mounts.c"], "v", ms=9, color="orange",
                label="grid minimum")
        if d["feasible"].any():
            fb = d[d["feasible"]].loc[d[d["feasible"]][metric].idxmin()]
            ax.plot(fb["mounts.k"], fb["mounts.c"], "o", ms=9, mfc="none", mew=2, color="w",
                    label="feasible grid minimum")
        if front is not None and len(front):
            ax.plot(front["mounts.k"], front["mounts.c"], ".-", color="m", ms=4,
                    label="Pareto front designs")
        ax.set_xscale("log")
        ax.set_xlabel("mount stiffness k (N/m)")
        ax.set_ylabel("mount damping c (N s/m)")
        ax.set_title(label, fontsize=10)
        ax.set_xlim(ks[0], ks[-1])
        ax.set_ylim(cs[0], cs[-1])
    axes[0].legend(fontsize=7, loc="upper right")
    fig.suptitle(f"{rpm:.0f} r/min, periodic steady state; hatched: violates a default "
                 "constraint (static roll, isolation or damping ratio)", fontsize=10)
    fig.savefig(path, dpi=110)


# -- 2. and 3. optima and front -------------------------------------------------------
def optima_3000(engine, n_intervals: int | None) -> pd.DataFrame:
    """min force and min motion at 3000 r/min, every default constraint."""
    rows = []
    for metric in (F, B):
        t0 = time.perf_counter()
        res = optimize(engine, OptimizationSpec(target=f"min:{metric}", speeds_rpm=[3000.0]),
                       n_intervals=n_intervals)
        m = res.metrics_optimum[0] if res.converged else {}
        rows.append({"target": f"min:{metric}", "converged": res.converged,
                     "iterations": res.iterations, "solve_s": time.perf_counter() - t0,
                     **res.design, F: m.get(F), FA: m.get(FA), B: m.get(B),
                     "baseline_" + F: res.metrics_baseline[0][F],
                     "baseline_" + B: res.metrics_baseline[0][B],
                     "active": "; ".join(r["constraint"] for r in res.constraint_report
                                         if r["active"])})
    return pd.DataFrame(rows)


def fluctuation_check(engine, n_intervals: int | None) -> dict:
    """The 1200 r/min ends with the default speed-fluctuation bound (<= the paper
    design's, times ``BASELINE_MARGIN``)."""
    out = {}
    for tag, metric in (("force", F), ("motion", B)):
        t0 = time.perf_counter()
        res = optimize(engine, front_spec(target=f"min:{metric}", max_fluctuation="baseline"),
                       n_intervals=n_intervals)
        out[f"fluctuation_min_{tag}_converged"] = res.converged
        out[f"fluctuation_min_{tag}_status"] = res.status
        out[f"fluctuation_min_{tag}_iterations"] = res.iterations
        out[f"fluctuation_min_{tag}_solve_s"] = time.perf_counter() - t0
        if res.converged:
            m = res.metrics_optimum[0]
            out.update({f"fluctuation_min_{tag}_k": res.design["mounts.k"],
                        f"fluctuation_min_{tag}_c": res.design["mounts.c"],
                        f"fluctuation_min_{tag}_force_N": m[F],
                        f"fluctuation_min_{tag}_top_m": m[B]})
    return out


def main(out_dir=None, quick: bool = False) -> dict:
    outdir = Path(out_dir) if out_dir is not None else DEFAULT_OUT
    outdir.mkdir(parents=True, exist_ok=True)
    for name in ("pareto_1200rpm.csv", "pareto_1200rpm.csv.plan.json"):
        (outdir / name).unlink(missing_ok=True)  # a fresh run, not a resume
    engine = load_engine()
    n_nlp = QUICK_INTERVALS if quick else None  # NLP mesh (None: the default 60)
    timings = {}

    t0 = time.perf_counter()
    df = run_sweep(outdir, engine, quick)
    timings["sweep_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    opt3000 = optima_3000(engine, n_nlp)
    opt3000.to_csv(outdir / "optima_3000rpm.csv", index=False)
    timings["optima_3000_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    front = pareto_front(engine, ["mount-force", "block-amplitude"], front_spec(),
                         points=3 if quick else FRONT_POINTS,
                         out=outdir / "pareto_1200rpm.csv", n_intervals=n_nlp)
    timings["pareto_s"] = time.perf_counter() - t0
    from mountopt.plotting.pareto import plot_pareto

    plot_pareto(front, outdir / "pareto_1200rpm.png")
    ok_front = front[front["pareto_rank"] == 0].sort_values(f"objective_{F}")
    for rpm in SPEEDS:
        plot_sweep_maps(df, rpm, outdir / f"sweep_{rpm:.0f}rpm.png",
                        ok_front if rpm == FRONT_RPM else None)

    summary = {"quick": quick, "baseline_margin": BASELINE_MARGIN, **timings}
    best = best_points(df)
    pd.DataFrame(best).to_csv(outdir / "best_points.csv", index=False)
    for b in best:
        tag = f"{b['speed_rpm']:.0f}_{b['metric']}_{b['point'].replace(' ', '_')}"
        summary[tag] = b["value"]
        summary[tag + "_k"] = b["mounts.k"]
        summary[tag + "_c"] = b["mounts.c"]
    for rpm in SPEEDS:
        g = df[(df["speed_rpm"] == rpm) & df["grid"]]
        summary[f"feasible_fraction_{rpm:.0f}"] = float(g["feasible"].mean())
        summary[f"fluctuation_ok_fraction_{rpm:.0f}"] = float(g["fluctuation_ok"].mean())
        paper = df[(df["speed_rpm"] == rpm) & ~df["grid"]].iloc[0]
        summary[f"{rpm:.0f}_paper_speed_fluctuation"] = float(paper["speed_fluctuation"])
        summary[f"{rpm:.0f}_paper_static_roll_rad"] = float(paper["static_roll_rad"])
        summary[f"{rpm:.0f}_paper_natural_frequency_max_Hz"] = float(
            paper["natural_frequency_max_Hz"])
    for r in opt3000.to_dict("records"):
        tag = "opt3000_" + ("force" if r["target"] == f"min:{F}" else "motion")
        summary.update({f"{tag}_converged": r["converged"], f"{tag}_k": r["mounts.k"],
                        f"{tag}_c": r["mounts.c"], f"{tag}_force_N": r[F],
                        f"{tag}_top_m": r[B]})
    if opt3000["converged"].all():
        a, b = opt3000.iloc[0], opt3000.iloc[1]
        summary["opt3000_design_rel_diff"] = float(max(
            abs(a["mounts.k"] / b["mounts.k"] - 1), abs(a["mounts.c"] / b["mounts.c"] - 1)))
        summary["opt3000_force_N"] = float(a[F])
        summary["opt3000_top_m"] = float(a[B])
        summary["opt3000_baseline_force_N"] = float(a["baseline_" + F])
        summary["opt3000_baseline_top_m"] = float(a["baseline_" + B])
    summary.update({
        "front_points": len(front), "front_on_front": int((front["pareto_rank"] == 0).sum()),
        "front_failed": int((front["pareto_rank"] == -1).sum()),
        "front_force_min_N": float(ok_front[f"objective_{F}"].min()),
        "front_force_max_N": float(ok_front[f"objective_{F}"].max()),
        "front_top_min_m": float(ok_front[f"objective_{B}"].min()),
        "front_top_max_m": float(ok_front[f"objective_{B}"].max()),
        "front_k_min": float(ok_front["mounts.k"].min()),
        "front_k_max": float(ok_front["mounts.k"].max()),
        "front_c_min": float(ok_front["mounts.c"].min()),
        "front_c_max": float(ok_front["mounts.c"].max()),
        "front_baseline_force_N": float(front[f"baseline_objective_{F}"].iloc[0]),
        "front_baseline_top_m": float(front[f"baseline_objective_{B}"].iloc[0]),
        "front_iterations_median": float(front["iterations"].median()),
    })
    if not quick:
        t0 = time.perf_counter()
        summary.update(fluctuation_check(engine, n_nlp))
        summary["fluctuation_check_s"] = time.perf_counter() - t0
    pd.DataFrame([{"quantity": k, "value": v} for k, v in summary.items()]).to_csv(
        outdir / "summary.csv", index=False)
    files = {"sweep_csv": outdir / "sweep.csv", "best_csv": outdir / "best_points.csv",
             "sweep_png": [outdir / f"sweep_{r:.0f}rpm.png" for r in SPEEDS],
             "optima_csv": outdir / "optima_3000rpm.csv",
             "pareto_csv": outdir / "pareto_1200rpm.csv",
             "pareto_png": outdir / "pareto_1200rpm.png", "summary_csv": outdir / "summary.csv"}
    return {**files, "summary": summary}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("outdir", nargs="?", default=None)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    res = main(args.outdir, quick=args.quick)
    for key, value in res["summary"].items():
        print(f"{key:60s} {value}")
