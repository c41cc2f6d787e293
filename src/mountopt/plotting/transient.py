"""Figure of a transient (start-up) run: speed, block motion, mount forces, torque.

matplotlib is imported inside :func:`plot_transient` and drawn on an Agg canvas
(no pyplot, no global backend change), so importing this module costs nothing and
works without a display.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

#: (column, scale, y label) of each panel, row by row in a 3 x 2 grid (the planar
#: model's; :func:`panels` gives any model's from its roles).
PANELS = (
    ("crank_speed_rad_s", 1.0, "crank speed (rad/s)"),
    ("roll_rad", 1.0, "block roll (rad)"),
    ("bounce_m", 1e3, "block bounce (mm)"),
    ("crank_inertia_torque_Nm", 1.0, "crank inertia torque (N m)"),
    ("mount_a_force_N", 1.0, "mount A force (N)"),
    ("mount_b_force_N", 1.0, "mount B force (N)"),
)


def panels(roles: dict | None) -> tuple:
    """The panels of a model with these roles (``EngineModel.roles``): crank speed, roll,
    bounce, crank inertia torque, the role ``force`` and the gas torque."""
    if not roles or roles.get("roll") == "roll_rad":
        return PANELS
    return (("crank_speed_rad_s", 1.0, "crank speed (rad/s)"),
            (roles["roll"], 1.0, f"block roll, {roles['roll']} (rad)"),
            (roles["bounce"], 1e3, f"block bounce, {roles['bounce']} (mm)"),
            ("crank_inertia_torque_Nm", 1.0, "crank inertia torque (N m)"),
            (roles["force"], 1.0, f"{roles['force'].removesuffix('_N')} (N)"),
            ("gas_torque_Nm", 1.0, "gas torque (N m)"))


def plot_transient(table: pd.DataFrame, path: str | Path, *, title: str | None = None,
                   startup_end_s: float | None = None, load_at_s: float | None = None,
                   dpi: int = 120, roles: dict | None = None) -> Path:
    """Draw the transient panels of ``table`` and save them as an image.

    Parameters
    ----------
    table
        A :class:`mountopt.solvers.simulate.SimulationResult` table (column ``time_s`` in s and
        the columns of :data:`PANELS`).
    path
        Image file to write; the format follows the suffix (``.png``).
    title
        Figure title.
    startup_end_s, load_at_s
        Times (s) marked with dotted / dashed vertical lines: end of the start-up
        moment and application of the load.
    dpi
        Resolution of the saved image.

    Returns
    -------
    Path
        The written file.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    shown = panels(roles)
    missing = [c for c, _, _ in shown if c not in table.columns] + (
        [] if "time_s" in table.columns else ["time_s"])
    if missing:
        raise ValueError(f"plot_transient: table lacks the columns {missing}")
    fig = Figure(figsize=(10, 8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 2, sharex=True).ravel()
    t = table["time_s"].to_numpy()
    for ax, (column, scale, label) in zip(axes, shown, strict=True):
        ax.plot(t, table[column].to_numpy() * scale, lw=0.7)
        ax.set_ylabel(label)
        ax.grid(True, lw=0.3)
        if startup_end_s is not None:
            ax.axvline(startup_end_s, color="0.5", ls=":", lw=0.8)
        if load_at_s is not None:
            ax.axvline(load_at_s, color="0.3", ls="--", lw=0.8)
    for ax in axes[-2:]:
        ax.set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    return path
