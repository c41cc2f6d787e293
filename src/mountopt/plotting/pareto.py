"""Plot of a Pareto table: the front, dominated and failed points, the ends marked."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from mountopt.plotting import axis_label, legend_beside


def plot_pareto(df: pd.DataFrame, path: str | Path, baseline: dict | None = None) -> None:
    """Save a PNG of the first two objectives of a ``mountopt pareto`` table.

    The single-objective optima (rows ``optimum of ...``) and, if given, the baseline
    (paper) design's objective values are marked.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    cols = [c for c in df.columns if c.startswith("objective_")][:2]
    fig = Figure(figsize=(8.5, 5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    front = df[df["pareto_rank"] == 0].sort_values(cols[0])
    dom = df[df["pareto_rank"] == 1]
    ax.plot(front[cols[0]], front[cols[1]], "o-", label="Pareto front")
    if len(dom):
        ax.plot(dom[cols[0]], dom[cols[1]], "x", color="grey", label="dominated")
    ends = df[df["role"].astype(str).str.startswith("optimum")]
    ax.plot(ends[cols[0]], ends[cols[1]], "s", ms=9, mfc="none", color="C3",
            label="single-objective optima")
    base = baseline
    if base is None and "baseline_" + cols[0] in df.columns:
        base = {c: df["baseline_" + c].iloc[0] for c in cols}
    if base:
        ax.plot(base[cols[0]], base[cols[1]], "*", ms=14, color="k", label="paper design")
    failed = int((df["pareto_rank"] == -1).sum())
    ax.set_xlabel(axis_label(cols[0]))
    ax.set_ylabel(axis_label(cols[1]))
    ax.set_title("Pareto front" + (f" ({failed} failed points)" if failed else ""))
    ax.grid(alpha=0.3)
    legend_beside(ax)
    fig.savefig(path, dpi=110)
