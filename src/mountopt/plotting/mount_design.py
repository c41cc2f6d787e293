"""Kinetic-energy heat maps before and after a mount-system design
(``mountopt optimize --target decouple --plot``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_mount_design(result, path: str | Path) -> None:
    """Save a PNG: the baseline's and the optimum's kinetic-energy tables side by side,
    columns in the tracked mode order (each mode under its baseline label)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from mountopt.model.modes import DIRECTIONS

    d = result.to_dict()
    fig = Figure(figsize=(13, 4.4))
    FigureCanvasAgg(fig)
    for k, (key, title) in enumerate((("modes_baseline", "baseline"),
                                      ("modes_optimum", "optimum"))):
        rows = d[key]
        E = np.array([[r["energy_percent"][a] for r in rows] for a in DIRECTIONS])
        ax = fig.add_subplot(1, 2, k + 1)
        im = ax.imshow(np.clip(E, 0, 100), cmap="Blues", vmin=0, vmax=100, aspect="auto")
        for i in range(6):
            for j in range(6):
                ax.text(j, i, f"{E[i, j]:.1f}", ha="center", va="center", fontsize=8,
                        color="white" if E[i, j] > 60 else "black")
        ax.set_xticks(range(6))
        ax.set_xticklabels([f"{r['label']}\n{r['frequency_hz']:.2f} Hz" for r in rows],
                           fontsize=8)
        ax.set_yticks(range(6))
        ax.set_yticklabels(DIRECTIONS)
        ax.set_title(f"{title}: kinetic energy (%) at the centre of mass", fontsize=10)
        ax.set_xlabel("mode (baseline label, frequency)")
    fig.subplots_adjust(bottom=0.18, left=0.05, right=0.88, wspace=0.15)
    fig.colorbar(im, ax=fig.axes, label="kinetic energy (%)")
    fig.savefig(path, dpi=110)
