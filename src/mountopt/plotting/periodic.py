"""Plots of a periodic solution: one cycle of the main signals and order spectra."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mountopt.metrics import ORDERS, order_spectrum
from mountopt.plotting import legend_beside, wrap_title
from mountopt.solvers.periodic import PeriodicSolution


def plot_periodic(sol: PeriodicSolution, path: str | Path, title: str | None = None) -> None:
    """Save a PNG: crank speed, roll, bounce, mount forces over one cycle + spectra."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    s = sol.samples()
    deg = np.degrees(s["crank_angle_rad"])
    fig = Figure(figsize=(12, 8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots(3, 2)
    ax[0, 0].plot(deg, s["crank_speed_rad_s"] * 30 / np.pi)
    ax[0, 0].set_ylabel("crank speed (r/min)")
    ax[0, 1].plot(deg, s["roll_rad"] * 1e3)
    ax[0, 1].set_ylabel("block roll (mrad)")
    ax[1, 0].plot(deg, s["bounce_m"] * 1e3)
    ax[1, 0].set_ylabel("block bounce (mm)")
    for col, label in (("mount_a_force_N", "F_A"), ("mount_b_force_N", "F_B"),
                       ("transmitted_force_N", "F_A + F_B")):
        ax[1, 1].plot(deg, s[col], label=label)
    ax[1, 1].set_ylabel("mount force on block (N)")
    legend_beside(ax[1, 1])
    for a in ax[:2].ravel():
        a.set_xlabel("crank angle (deg)")
        a.set_xlim(0, 720)
        a.grid(alpha=0.3)
    width = 0.12
    for i, (col, label) in enumerate((("mount_a_force_N", "F_A"),
                                      ("mount_b_force_N", "F_B"),
                                      ("transmitted_force_N", "F_A + F_B"))):
        ax[2, 0].bar(ORDERS + (i - 1) * width, order_spectrum(sol, s[col].to_numpy()),
                     width=width, label=label)
    ax[2, 0].set_xlabel("engine order")
    ax[2, 0].set_ylabel("force amplitude (N)")
    legend_beside(ax[2, 0])
    for i, (col, label, scale) in enumerate((("roll_rad", "roll (mrad)", 1e3),
                                             ("bounce_m", "bounce (mm)", 1e3))):
        ax[2, 1].bar(ORDERS + (i - 0.5) * width * 1.5,
                     scale * order_spectrum(sol, s[col].to_numpy()), width=width * 1.5,
                     label=label)
    ax[2, 1].set_xlabel("engine order")
    ax[2, 1].set_ylabel("amplitude")
    legend_beside(ax[2, 1])
    fig.suptitle(wrap_title(title or f"Periodic steady state at "
                            f"{sol.mean_speed * 30 / np.pi:.0f} r/min, load "
                            f"{sol.load_torque:.2f} N m ({sol.method})", fig.get_figwidth()))
    fig.savefig(path, dpi=110)
