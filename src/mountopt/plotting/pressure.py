"""Plot of a cylinder-pressure trace and its Fourier fit over one cycle."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mountopt.model.gas import gas_pressure
from mountopt.plotting import legend_beside


def plot_pressure_fit(theta_deg: np.ndarray, p_pa: np.ndarray, a: np.ndarray,
                      b: np.ndarray, path: str | Path, title: str | None = None) -> None:
    """Save a PNG: trace and fitted series (bar) over the trace's 720 deg, residual."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    theta_deg = np.asarray(theta_deg, float)
    p_pa = np.asarray(p_pa, float)
    start = theta_deg[0]
    dense = np.linspace(start, start + 720.0, 2881)
    fit = gas_pressure(np.radians(dense), a, b)
    residual = gas_pressure(np.radians(theta_deg), a, b) - p_pa
    fig = Figure(figsize=(10, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax_p, ax_r = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    marker = "." if theta_deg.size <= 800 else None
    ax_p.plot(theta_deg, p_pa / 1e5, color="0.35", lw=0.8 if marker is None else 0,
              marker=marker, ms=3, label=f"trace ({theta_deg.size} samples)")
    ax_p.plot(dense, fit / 1e5, color="C3", lw=1.2,
              label=f"fit, {len(a) - 1} harmonics")
    ax_p.set_ylabel("cylinder pressure (bar, absolute)")
    legend_beside(ax_p)
    ax_r.plot(theta_deg, residual / 1e3, color="C0", lw=0.8)
    ax_r.axhline(0, color="0.5", lw=0.6)
    ax_r.set_ylabel("fit - trace (kPa)")
    ax_r.set_xlabel("crank angle (deg, 0 = firing TDC of cylinder 1)")
    ax_r.set_xlim(start, start + 720.0)
    for ax in (ax_p, ax_r):
        ax.set_xticks(np.arange(np.ceil(start / 90) * 90, start + 720.0 + 1e-9, 90))
        ax.grid(alpha=0.3)
    rms = np.sqrt(np.mean(residual**2))
    fig.suptitle(title or f"Cylinder pressure fit: RMS error {rms / 1e3:.3g} kPa "
                 f"({100 * rms / p_pa.max():.2g} % of the peak)")
    fig.savefig(path, dpi=110)
