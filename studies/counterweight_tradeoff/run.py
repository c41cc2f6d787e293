"""Counterweight trade-off with lateral block motion: vertical against lateral force.

The paper balances the reciprocating masses' first-order vertical force with
counterweights m_u R_u = m_p R and notes that this creates an equal horizontal force
its 3-DOF model cannot see. With ``model.lateral = true`` (4th degree of freedom,
docs/model.md section 12) mountopt sees it. This study

1. sweeps the counterweight from 0 to 100 % of m_p R (``counterweights.mass``, 21
   values, ``mountopt.runs.sweep.sweep``: resumable CSV written row by row) at 3000 r/min
   for three engines: the paper formulation with the mounts at the crank centre's
   height (the paper's geometry, ``mounts.height = 0``), the consistent formulation,
   and the paper formulation with the mounts 0.1 m below the crank centre (roll then
   drives the lateral mounts too); and over 1200..4000 r/min for the first;
2. finds the optimum of two combined vertical-and-lateral criteria with the
   optimiser (IPOPT, ``counterweights.mass`` free, no other constraint):
   the RMS of the transmitted force vector, sqrt(RMS(F_v)^2 + RMS(F_l)^2), and its
   amplitude, max over the cycle of |F(t) - mean F| (docs/metrics.md);
3. writes ``sweep.csv`` (+ sidecar), ``optima.csv``, ``summary.json`` and
   ``tradeoff.png`` to ``results/counterweight_tradeoff/`` (or OUTDIR).

    python studies/counterweight_tradeoff/run.py [OUTDIR] [--quick]

``--quick`` (the tests): 6 counterweight values, one engine, one speed, 20
collocation intervals for the NLPs.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from mountopt.description.engine import load_engine
from mountopt.design import OptimizationSpec, optimize
from mountopt.runs.sweep import sweep

REPO = Path(__file__).resolve().parents[2]
DEFAULT_OUT = REPO / "results" / "counterweight_tradeoff"
SPEED = 3000.0
RANGE_SPEEDS = (1200.0, 2000.0, 3000.0, 4000.0)
#: engine variants: name -> overrides (all with lateral block motion)
ENGINES = {
    "paper": {"model.lateral": True},
    "consistent": {"model.lateral": True, "model.formulation": "consistent"},
    "paper_mounts_below": {"model.lateral": True, "mounts.height": -0.1},
}
CRITERIA = {
    "vector_rms": "transmitted_force_vector_rms_N",
    "vector_amplitude": "transmitted_force_vector_amplitude_N",
}
COLUMNS = ["transmitted_force_amplitude_N", "transmitted_lateral_force_amplitude_N",
           "transmitted_force_order_1", "transmitted_lateral_force_order_1",
           "transmitted_force_order_2", "transmitted_lateral_force_order_2",
           *CRITERIA.values(), "speed_fluctuation", "load_torque_Nm"]


def full_balance_mass(engine) -> float:
    """Counterweight mass (kg per cylinder) with m_u R_u = m_p R."""
    return engine.masses.reciprocating * engine.geometry.crank_radius / (
        engine.counterweights.radius)


def fractions(quick: bool) -> np.ndarray:
    return np.linspace(0.0, 1.0, 6 if quick else 21)


def run_sweeps(out_dir: Path, quick: bool) -> pd.DataFrame:
    frames = []
    names = ["paper"] if quick else list(ENGINES)
    for name in names:
        engine = load_engine(None, ENGINES[name])
        m_full = full_balance_mass(engine)
        speeds = [SPEED] if (quick or name != "paper") else list(RANGE_SPEEDS)
        df = sweep(engine, {"counterweights.mass": fractions(quick) * m_full},
                   speeds_rpm=speeds, out=out_dir / f"sweep_{name}.csv", spectra=True,
                   jit=False)
        df = df.copy()  # one block before the two inserts
        df.insert(0, "engine", name)
        df.insert(2, "balance_fraction", df["counterweights.mass"] / m_full)
        frames.append(df)
    table = pd.concat(frames, ignore_index=True)
    table.to_csv(out_dir / "sweep.csv", index=False)
    return table


def run_optima(out_dir: Path, quick: bool) -> pd.DataFrame:
    rows = []
    names = ["paper"] if quick else list(ENGINES)
    for name in names:
        engine = load_engine(None, ENGINES[name])
        m_full = full_balance_mass(engine)
        for tag, metric in CRITERIA.items():
            spec = OptimizationSpec(
                target=f"min:{metric}", free=["cw_mass"], speeds_rpm=[SPEED],
                bounds={"counterweights.mass": (0.0, m_full)},
                max_fluctuation=None, max_static_roll=None, max_static_bounce=None,
                isolation=False, damping_ratio=None)
            t0 = time.perf_counter()
            res = optimize(engine, spec, n_intervals=20 if quick else None)
            row = {"engine": name, "criterion": tag, "metric": metric,
                   "converged": res.converged, "status": res.status,
                   "iterations": res.iterations, "time_s": time.perf_counter() - t0}
            if res.converged:
                m_u = res.design["counterweights.mass"]
                row.update(counterweight_mass_kg=m_u, balance_fraction=m_u / m_full,
                           value_N=res.metrics_optimum[0][metric],
                           value_at_full_balance_N=res.metrics_baseline[0][metric])
            rows.append(row)
            pd.DataFrame(rows).to_csv(out_dir / "optima.csv", index=False)
    return pd.DataFrame(rows)


def grid_minima(table: pd.DataFrame) -> list[dict]:
    out = []
    for (name, rpm), g in table[table["converged"]].groupby(["engine", "speed_rpm"]):
        for tag, metric in CRITERIA.items():
            i = g[metric].idxmin()
            out.append({"engine": name, "speed_rpm": rpm, "criterion": tag,
                        "balance_fraction": float(g.loc[i, "balance_fraction"]),
                        "value_N": float(g.loc[i, metric])})
    return out


def plot(table: pd.DataFrame, optima: pd.DataFrame, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 4.2), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(1, 3)
    at = table[(table["speed_rpm"] == SPEED) & table["converged"]]
    for name, g in at.groupby("engine", sort=False):
        x = 100 * g["balance_fraction"]
        line, = ax1.plot(x, g["transmitted_force_amplitude_N"], "-", label=f"{name}: vertical")
        ax1.plot(x, g["transmitted_lateral_force_amplitude_N"], "--", color=line.get_color(),
                 label=f"{name}: lateral")
        ax2.plot(x, g[CRITERIA["vector_rms"]], "-", color=line.get_color(),
                 label=f"{name}: vector RMS")
        ax2.plot(x, g[CRITERIA["vector_amplitude"]], ":", color=line.get_color(),
                 label=f"{name}: vector amplitude")
        for _, o in optima[optima["engine"] == name].iterrows():
            if o.get("converged"):
                ax2.plot(100 * o["balance_fraction"], o["value_N"], "o",
                         color=line.get_color(), mfc="none", ms=8)
    ax1.set(xlabel="counterweight, % of m_p R", ylabel="force amplitude (N)",
            title=f"Transmitted force, {SPEED:.0f} r/min")
    ax2.set(xlabel="counterweight, % of m_p R", ylabel="N",
            title="Combined criteria (o: IPOPT optimum)")
    rng = table[(table["engine"] == "paper") & table["converged"]]
    for rpm, g in rng.groupby("speed_rpm"):
        ax3.plot(100 * g["balance_fraction"], g[CRITERIA["vector_rms"]], label=f"{rpm:.0f} r/min")
    ax3.set(xlabel="counterweight, % of m_p R", ylabel="vector RMS (N)",
            title="paper engine over the speed range")
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.savefig(path, dpi=120)


def main(out_dir=None, quick: bool = False) -> dict:
    out_dir = Path(out_dir) if out_dir is not None else DEFAULT_OUT
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    table = run_sweeps(out_dir, quick)
    t_sweep = time.perf_counter() - t0
    optima = run_optima(out_dir, quick)
    plot(table, optima, out_dir / "tradeoff.png")
    summary = {"quick": quick, "sweep_s": t_sweep,
               "total_s": time.perf_counter() - t0, "grid_minima": grid_minima(table),
               "optima": optima.to_dict(orient="records")}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    return {"table": table, "optima": optima, "summary": summary, "out_dir": out_dir}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", nargs="?", default=None)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    r = main(a.out_dir, a.quick)
    print(pd.DataFrame(r["summary"]["grid_minima"]).to_string(index=False))
    print(r["optima"].to_string(index=False))
