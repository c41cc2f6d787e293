"""The modes table as design reviews show it: kinetic-energy distribution as a heat
map, one column per mode labelled with its frequency (``mountopt modes --plot``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_modes(modes, path: str | Path, title: str | None = None) -> None:
    """Save a PNG of ``modes`` (:class:`mountopt.model.modes.Modes`)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from mountopt.model.modes import DIRECTIONS

    rows = sorted(modes.coords)
    E = modes.kinetic_energy_percent[rows]
    fig = Figure(figsize=(1.2 * modes.n + 2.5, 0.55 * len(rows) + 2.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    im = ax.imshow(np.clip(E, 0, 100), cmap="Blues", vmin=0, vmax=100, aspect="auto")
    for i in range(E.shape[0]):
        for j in range(E.shape[1]):
            ax.text(j, i, f"{E[i, j]:.1f}", ha="center", va="center",
                    color="white" if E[i, j] > 60 else "black", fontsize=9)
    ax.set_xticks(range(modes.n))
    ax.set_xticklabels([f"{j + 1}\n{f:.2f} Hz" for j, f in enumerate(modes.frequencies_hz)])
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([DIRECTIONS[i] for i in rows])
    ax.set_xlabel("mode (natural frequency)")
    ax.set_ylabel("direction at the centre of mass")
    fig.colorbar(im, ax=ax, label="kinetic energy (%)")
    head = title or "rigid-body modes"
    if modes.roll_axis_angle_deg is not None:
        head += f" -- torque roll axis {modes.roll_axis_angle_deg:.1f} deg from the roll mode"
    ax.set_title(head, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
