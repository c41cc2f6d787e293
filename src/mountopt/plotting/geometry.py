"""The powertrain drawn in three views (``mountopt engine draw``): front (y-z, looking
along -x from the flywheel end, as the planar model's front view), side (x-z) and top
(x-y). Centre of mass, cylinders, crank axis, every mount with its local axes (u red,
v green, w blue) and name, and the torque roll axis, so that a mistyped coordinate or
orientation shows at a glance."""

from __future__ import annotations

from pathlib import Path

import numpy as np

VIEWS = (("front (looking along -x)", 1, 2), ("side", 0, 2), ("top", 0, 1))
AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")


def engine_geometry(engine) -> dict:
    """Numeric drawing data: the source's parts as segments (name, base, top: the
    cylinders; the points where prescribed loads act), mounts (name, point, axes),
    centre of mass, torque roll axis; planar engines drawn in the same frame. Each
    kind says what it draws (``drawing``)."""
    from mountopt.model.modes import engine_modes

    modes = engine_modes(engine)
    cyls = engine.parts.source.drawing(engine)
    mounts = engine.parts.body.drawing(engine)
    return {"cylinders": cyls, "mounts": mounts, "centre": modes.centre_of_mass,
            "tra": modes.torque_roll_axis, "name": engine.engine.name}


def plot_geometry(engine, path: str | Path) -> None:
    """Save the three-view drawing of ``engine`` as a PNG."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    g = engine_geometry(engine)
    pts = [c[1] for c in g["cylinders"]] + [c[2] for c in g["cylinders"]] + [
        m[1] for m in g["mounts"]] + [g["centre"]]
    pts = np.array(pts)
    span = max(float(np.max(np.ptp(pts, axis=0))), 0.2)
    arrow = 0.12 * span
    lo, hi = pts.min(axis=0) - 0.15 * span, pts.max(axis=0) + 0.15 * span
    fig = Figure(figsize=(15, 5.2))
    FigureCanvasAgg(fig)
    names = "xyz"
    for k, (title, i, j) in enumerate(VIEWS):
        ax = fig.add_subplot(1, 3, k + 1)
        if i == 0:  # the crank axis is the x axis: a line, or a point end-on
            ax.plot([lo[0], hi[0]], [0, 0], color="0.5", lw=1, ls="-.", label="crank axis")
        else:
            ax.plot(0, 0, "+", color="0.5", ms=14, mew=2, label="crank axis")
        for name, base, top in g["cylinders"]:
            ax.plot([base[i], top[i]], [base[j], top[j]], color="0.3", lw=3, alpha=0.6)
            ax.plot(top[i], top[j], "s", color="0.3", ms=5)
            ax.annotate(f"cyl {name}", (top[i], top[j]), fontsize=8, xytext=(3, 3),
                        textcoords="offset points")
        for name, p, A in g["mounts"]:
            ax.plot(p[i], p[j], "o", color="k", ms=7)
            for a in range(3):
                e = A[:, a] * arrow
                ax.annotate("", (p[i] + e[i], p[j] + e[j]), (p[i], p[j]),
                            arrowprops={"arrowstyle": "->", "color": AXIS_COLOURS[a]})
            ax.annotate(name, (p[i], p[j]), fontsize=9, xytext=(4, -12),
                        textcoords="offset points", weight="bold")
        c, t = g["centre"], g["tra"]
        ax.plot(c[i], c[j], marker="o", ms=11, mfc="none", mec="tab:purple", mew=2,
                label="centre of mass")
        ends = np.array([c - 0.6 * span * t, c + 0.6 * span * t])
        ax.plot(ends[:, i], ends[:, j], color="tab:purple", lw=1.2, ls="--",
                label="torque roll axis")
        ax.set_xlim(lo[i], hi[i])
        ax.set_ylim(lo[j], hi[j])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(f"{names[i]} (m)")
        ax.set_ylabel(f"{names[j]} (m)")
        ax.set_title(title, fontsize=10)
        ax.grid(True, alpha=0.3)
        if k == 0:
            ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{g['name']}: engine frame (x crank axis to the flywheel, z up); mount "
                 "axes u red, v green, w blue", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
