"""Bode-style plots of mount dynamic stiffness: a datasheet against its fit, and an
engine's mounts with the excitation orders marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mountopt.plotting import legend_beside


def _figure():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 7), layout="constrained")
    FigureCanvasAgg(fig)
    ax_k, ax_d = fig.subplots(2, 1, sharex=True)
    ax_k.set_ylabel("dynamic stiffness |K| (N/m)")
    ax_d.set_ylabel("loss angle (deg)")
    ax_d.set_xlabel("frequency (Hz)")
    for ax in (ax_k, ax_d):
        ax.set_xscale("log")
        ax.grid(alpha=0.3, which="both")
    ax_k.set_yscale("log")
    return fig, ax_k, ax_d


def plot_mount_fit(fit, path: str | Path) -> None:
    """Datasheet points and the fitted model's |K| and loss angle against frequency."""
    sheet = fit.sheet
    fig, ax_k, ax_d = _figure()
    f = np.geomspace(sheet.frequency_hz[0], sheet.frequency_hz[-1], 400)
    K = fit.model.stiffness(2 * np.pi * f, fit.parameters)
    ax_k.plot(sheet.frequency_hz, sheet.stiffness, "o", color="0.3", ms=4, label="datasheet")
    ax_k.plot(f, np.abs(K), color="C3", lw=1.4, label=f"fit, {fit.model.label}")
    ax_d.plot(sheet.frequency_hz, sheet.loss_angle_deg, "o", color="0.3", ms=4)
    ax_d.plot(f, np.degrees(np.angle(K)), color="C3", lw=1.4)
    legend_beside(ax_k)
    fig.suptitle(f"Mount fit ({fit.model.label}): stiffness RMS error "
                 f"{fit.rms_error_percent:.3g} %, loss angle RMS error "
                 f"{fit.loss_angle_rms_error_deg:.3g} deg")
    fig.savefig(path, dpi=110)


def plot_mounts(curves: list[dict], marks: list[tuple[str, float]], path: str | Path,
                title: str) -> None:
    """Each curve (``label``, ``frequency_hz``, ``stiffness_N_per_m``, ``loss_angle_deg``)
    and vertical lines at the marked frequencies (label, Hz)."""
    fig, ax_k, ax_d = _figure()
    for i, c in enumerate(curves):
        ax_k.plot(c["frequency_hz"], c["stiffness_N_per_m"], color=f"C{i % 10}", lw=1.3,
                  label=c["label"])
        ax_d.plot(c["frequency_hz"], c["loss_angle_deg"], color=f"C{i % 10}", lw=1.3)
    for label, f in marks:
        for ax in (ax_k, ax_d):
            ax.axvline(f, color="0.5", lw=0.8, ls="--" if "idle" in label else ":")
        ax_d.annotate(label, (f, 1.0), xycoords=("data", "axes fraction"), rotation=90,
                      va="top", ha="right", fontsize=7, color="0.35")
    legend_beside(ax_k)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
