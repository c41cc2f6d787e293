"""Plots of a sweep table: a contour map of a metric over two inputs, or lines.

Unconverged points (``converged`` False) have no metric values; they are marked
with red crosses where they are, never interpolated over as if they were results.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from mountopt.plotting import axis_label, legend_beside


def input_columns(df: pd.DataFrame) -> list[str]:
    """The input columns of a sweep table: between ``point`` and ``converged``."""
    cols = list(df.columns)
    start = cols.index("point") + 1 if "point" in cols else 0
    end = cols.index("converged") if "converged" in cols else len(cols)
    return cols[start:end]


def varying_columns(df: pd.DataFrame) -> list[str]:
    """Input columns with more than one distinct value."""
    return [c for c in input_columns(df) if df[c].nunique() > 1]


def plot_sweep(df: pd.DataFrame, x: str, z: str, y: str | None = None,
               path: str | Path | None = None, title: str | None = None):
    """Contour of ``z`` over ``x`` and ``y``, or lines of ``z`` against ``x``.

    Parameters
    ----------
    df
        A sweep table (:func:`mountopt.runs.sweep.sweep` or ``mountopt sweep --out``).
    x, y
        Input columns for the axes. Without ``y``: one line per combination of the
        other varying inputs. With ``y`` every other input must be constant (filter
        the table first).
    z
        A metric column.
    path
        PNG file to write (optional).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ok = df["converged"].astype(bool).to_numpy() if "converged" in df else np.ones(
        len(df), bool)
    fig = Figure(figsize=(7.5, 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    if y is None:
        _lines(ax, df, x, z, ok)
    else:
        _contour(fig, ax, df, x, y, z, ok)
    n_bad = int((~ok).sum())
    fixed = [f"{c} = {df[c].iloc[0]:.6g}" for c in input_columns(df)
             if c not in (x, y) and df[c].nunique() == 1]
    fig.suptitle(title or f"{axis_label(z)} ({len(df)} points"
                 + (f", {n_bad} not converged" if n_bad else "")
                 + (f"; fixed: {', '.join(fixed)}" if fixed else "") + ")", fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def _is_log(values: np.ndarray) -> bool:
    """Geometrically spaced positive values spanning a decade or more: a log axis."""
    u = np.unique(values)
    if len(u) < 3 or u[0] <= 0 or u[-1] / u[0] < 10:
        return False
    steps = np.diff(np.log(u))
    return bool(np.allclose(steps, steps[0], rtol=1e-6))


def _mark_failed(ax, xs: np.ndarray, ys: np.ndarray | None) -> None:
    if len(xs) == 0:
        return
    if ys is None:  # no value to place them at: crosses along the bottom axis
        ax.plot(xs, np.zeros(len(xs)), "x", color="red", ms=8, mew=2, clip_on=False,
                transform=ax.get_xaxis_transform(), label="not converged", zorder=5)
    else:
        ax.plot(xs, ys, "x", color="red", ms=8, mew=2, label="not converged", zorder=5)


def _lines(ax, df: pd.DataFrame, x: str, z: str, ok: np.ndarray) -> None:
    others = [c for c in varying_columns(df) if c != x]
    groups = df.groupby(others, sort=True) if others else [((), df)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        g = g.sort_values(x)
        good = g["converged"].astype(bool).to_numpy() if "converged" in g else np.ones(
            len(g), bool)
        if not good.any():
            continue
        label = ", ".join(f"{c}={v:.4g}" for c, v in zip(others, key, strict=True)) or None
        ax.plot(g[x].to_numpy()[good], g[z].to_numpy()[good], "o-", ms=3, label=label)
    _mark_failed(ax, df[x].to_numpy()[~ok], None)
    if _is_log(df[x].to_numpy()):
        ax.set_xscale("log")
    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(axis_label(z))
    ax.grid(alpha=0.3)
    if others or not ok.all():
        legend_beside(ax)


def _contour(fig, ax, df: pd.DataFrame, x: str, y: str, z: str, ok: np.ndarray) -> None:
    others = [c for c in varying_columns(df) if c not in (x, y)]
    if others:
        raise ValueError(f"--y {y}: the table also varies {', '.join(others)}; select "
                         "one value of each with --where COLUMN=VALUE")
    xs, ys, zs = (df[c].to_numpy(float) for c in (x, y, z))
    ux, uy = np.unique(xs), np.unique(ys)
    if len(ux) * len(uy) == len(df) and len(ux) > 1 and len(uy) > 1:  # a full grid
        grid = np.full((len(uy), len(ux)), np.nan)
        grid[np.searchsorted(uy, ys[ok]), np.searchsorted(ux, xs[ok])] = zs[ok]
        if np.isfinite(grid).sum() >= 4:
            cs = ax.contourf(ux, uy, np.ma.masked_invalid(grid), levels=15)
            fig.colorbar(cs, ax=ax, label=axis_label(z))
    elif ok.sum() >= 3:  # scattered (Latin hypercube): triangulate the converged points
        cs = ax.tricontourf(xs[ok], ys[ok], zs[ok], levels=15)
        fig.colorbar(cs, ax=ax, label=axis_label(z))
    ax.plot(xs[ok], ys[ok], ".", color="k", ms=2, alpha=0.5)
    _mark_failed(ax, xs[~ok], ys[~ok])
    if _is_log(xs):
        ax.set_xscale("log")
    if _is_log(ys):
        ax.set_yscale("log")
    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(axis_label(y))
    if not ok.all():
        legend_beside(ax)
