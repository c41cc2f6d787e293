"""Figures of a tolerance study: histograms of metrics, a tornado chart of Sobol' indices."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mountopt.plotting import axis_label, legend_beside, wrap_title


def plot_robustness(result, metrics: list[str], path: str | Path) -> None:
    """Histograms of ``metrics`` over the converged samples (nominal and worst case
    marked) and, for a Sobol' study, the first/total-order indices per factor."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = len(metrics)
    rows = n + (1 if result.sobol else 0)
    fig = Figure(figsize=(8.5, 2.6 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(rows, 1))
    samples = result.table[result.table["point"] % (len(result.unit) + 1) != 0]
    ok = samples["converged"].astype(bool)
    for ax, m in zip(axes, metrics, strict=False):
        v = samples.loc[ok, m].to_numpy(float)
        s = result.summary[m]
        ax.hist(v, bins=min(40, max(8, len(v) // 8)), color="C0", alpha=0.8)
        ax.axvline(s["nominal"], color="k", lw=1.5, label="nominal")
        ax.axvline(s["worst"], color="C3", lw=1.5, ls="--", label="worst case")
        ax.axvspan(s["p5"], s["p95"], color="C1", alpha=0.15, label="5-95 %")
        ax.set_xlabel(axis_label(m))
        ax.set_ylabel("samples")
        legend_beside(ax)
    if result.sobol:
        ax = axes[-1]
        m = metrics[0]
        idx = result.sobol[m]
        names = sorted(idx, key=lambda f: idx[f]["ST"])
        y = np.arange(len(names))
        ax.barh(y + 0.2, [idx[f]["ST"] for f in names], 0.4,
                xerr=[idx[f]["ST_conf"] for f in names], label="total order ST")
        ax.barh(y - 0.2, [idx[f]["S1"] for f in names], 0.4,
                xerr=[idx[f]["S1_conf"] for f in names], label="first order S1")
        ax.set_yticks(y, names)
        ax.set_xlabel(f"Sobol' index of {axis_label(m)}")
        legend_beside(ax)
    tols = ", ".join(f"{k} {t.text}" for k, t in result.tolerances.tolerances.items())
    fig.suptitle(wrap_title(f"{result.method}: {len(result.unit)} samples; {tols}", 8.5,
                            11), fontsize=11)
    fig.savefig(path, dpi=110)
