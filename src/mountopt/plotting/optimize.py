"""Before/after plot of an optimisation: mount forces over the cycle and spectra."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mountopt.metrics import ORDERS, order_spectrum
from mountopt.plotting import wrap_title


def plot_optimization(result, path: str | Path) -> None:
    """Save a PNG with, per speed, F_A, F_B and F_A + F_B before/after and spectra."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = len(result.speeds_rpm)
    fig = Figure(figsize=(12, 3.6 * n), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_2d(fig.subplots(n, 2))
    for j, rpm in enumerate(result.speeds_rpm):
        ax_t, ax_s = axes[j]
        width = 0.18
        for k, (label, sol) in enumerate((("baseline", result.baseline_solutions[j]),
                                          ("optimum", result.optimum_solutions[j]))):
            s = sol.samples()
            deg = np.degrees(s["crank_angle_rad"])
            style = "--" if label == "baseline" else "-"
            for i, (col, name) in enumerate((("mount_a_force_N", "F_A"),
                                             ("mount_b_force_N", "F_B"),
                                             ("transmitted_force_N", "F_A + F_B"))):
                # one colour per signal: dashed before, solid after
                ax_t.plot(deg, s[col], style, color=f"C{i}", lw=1.2,
                          label=f"{name} {label}")
            amps = order_spectrum(sol, s["transmitted_force_N"].to_numpy())
            ax_s.bar(ORDERS + (k - 0.5) * width, amps, width=width,
                     color="0.6" if label == "baseline" else "C2", label=f"F_A + F_B {label}")
        ax_t.set_xlim(0, 720)
        ax_t.set_xlabel("crank angle (deg)")
        ax_t.set_ylabel("mount force on block (N)")
        ax_t.set_title(f"{rpm:g} r/min")
        ax_t.grid(alpha=0.3)
        ax_s.set_xlabel("engine order")
        ax_s.set_ylabel("amplitude (N)")
        ax_s.set_title(f"order spectrum of F_A + F_B at {rpm:g} r/min")
        ax_s.grid(alpha=0.3)
    # One legend for all panels, below them: the same curves in every row.
    handles, labels = axes[0, 0].get_legend_handles_labels()
    bars, bar_labels = axes[0, 1].get_legend_handles_labels()
    fig.legend(handles + bars, labels + ["spectrum " + b for b in bar_labels],
               loc="outside lower center", ncol=4, fontsize=8)
    design = ", ".join(f"{k} = {v:.4g}" for k, v in result.design.items())
    fig.suptitle(wrap_title(f"{result.target}: {design}", fig.get_figwidth()))
    fig.savefig(path, dpi=110)
