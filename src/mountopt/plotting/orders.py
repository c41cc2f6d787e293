"""The order map as NVH engineers read it: amplitude over speed and frequency/order.

Three panels from an order-map table (:func:`mountopt.runs.orders.order_map`):

* frequency view (Campbell diagram): speed on x, frequency (Hz) on y; every engine
  order n is the line f = n N / 60, drawn as markers whose colour and size give the
  amplitude there; the block's natural frequencies (roll, bounce) are horizontal
  lines, so a resonance crossing is where a strong order line meets one;
* order view: speed on x, engine order on y, colour = amplitude (logarithmic);
* overall level (RMS of the alternating part and amplitude) against speed.

Unconverged speeds have no values; they are marked with red crosses on the speed
axis, never interpolated over.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from mountopt.plotting import legend_beside

#: Display scale and unit of each quantity's SI unit.
DISPLAY = {"N": (1.0, "N"), "Nm": (1.0, "N m"), "rad": (1e3, "mrad"), "m": (1e3, "mm")}
#: Colour range of the logarithmic colour scales: this fraction of the largest amplitude.
DYNAMIC_RANGE = 1e-3


def plot_order_map(table: pd.DataFrame, path: str | Path, quantity: str | None = None,
                   natural_hz: list[tuple[str, float]] | None = None,
                   title: str | None = None) -> None:
    """Save a PNG of the order map ``table`` (one row per speed).

    ``quantity`` defaults to ``table.attrs["quantity"]`` or is inferred from the
    ``*_order_*`` columns; ``natural_hz`` is a list of (mode name, Hz) drawn as
    horizontal lines in the frequency view (e.g. :func:`mountopt.runs.orders.block_modes`).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    from mountopt.runs.orders import order_columns

    quantity = quantity or table.attrs.get("quantity") or _infer_quantity(table)
    unit = table.attrs.get("unit") or _unit_of(table, quantity)
    scale, shown = DISPLAY[unit]
    ocols = order_columns(quantity)
    orders = np.array([float(c.rsplit("_", 1)[1]) for c in ocols])
    speed = table["speed_rpm"].to_numpy(float)
    ok = table["converged"].astype(bool).to_numpy()
    amps = table[ocols].to_numpy(float) * scale  # rows: speeds, columns: orders
    top = np.nanmax(amps) if ok.any() else 1.0
    norm = LogNorm(vmin=top * DYNAMIC_RANGE, vmax=top)

    fig = Figure(figsize=(13, 9), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 2, height_ratios=(3, 2))
    ax_f = fig.add_subplot(grid[0, 0])
    ax_o = fig.add_subplot(grid[0, 1])
    ax_l = fig.add_subplot(grid[1, :])

    # Frequency view: one marker per (speed, order), on the order lines.
    lo, hi = (speed.min(), speed.max()) if speed.size else (0.0, 1.0)
    pad = 0.02 * (hi - lo) if hi > lo else 50.0
    line_x = np.array([lo - pad, hi + pad])
    for n in orders:
        ax_f.plot(line_x, n * line_x / 60, color="0.85", lw=0.6, zorder=1)
    S, O = np.meshgrid(speed[ok], orders, indexing="ij")
    A = amps[ok]
    A_clip = np.clip(A, top * DYNAMIC_RANGE, None)
    size = 4 + 60 * np.sqrt(A_clip / top)
    sc = ax_f.scatter(S.ravel(), (O * S / 60).ravel(), c=A_clip.ravel(), s=size.ravel(),
                      norm=norm, cmap="viridis", zorder=3, edgecolors="none")
    fmax = orders.max() * (hi + pad) / 60
    fmin = orders.min() * max(lo - pad, 1e-9) / 60
    for name, hz in natural_hz or []:
        fmin = min(fmin, hz)
        ax_f.axhline(hz, color="C3", ls="--", lw=1.2, zorder=2)
        ax_f.text(lo - pad, hz, f" {name} {hz:.3g} Hz", color="C3", va="bottom",
                  fontsize=8, zorder=4)
    for n in orders:
        if n in (0.5, 1, 2, 3, 4, 6, 8, 10):
            ax_f.text(hi + pad, n * (hi + pad) / 60, f" {n:g}", fontsize=7, va="center",
                      color="0.4")
    ax_f.set_yscale("log")  # low orders and the mount modes stay readable
    ax_f.set_xlim(lo - pad, hi + pad)
    ax_f.set_ylim(fmin / 1.4, fmax * 1.2)
    ax_f.set_xlabel("mean crank speed (r/min)")
    ax_f.set_ylabel("frequency (Hz)")
    ax_f.set_title("frequency view: order n at n N/60 Hz (labels: n); natural "
                   "frequencies dashed", fontsize=9)
    fig.colorbar(sc, ax=ax_f, label=f"order amplitude ({shown})")

    # Order view: cells of the (speed, order) grid; unconverged speeds stay empty.
    if ok.any():
        Z = np.ma.masked_invalid(np.where(ok[:, None], amps, np.nan)).T
        Z = np.ma.masked_less_equal(Z, 0)
        if speed.size > 1:
            mesh = ax_o.pcolormesh(speed, orders, Z, norm=norm, cmap="viridis",
                                   shading="nearest")
        else:
            mesh = ax_o.scatter(np.repeat(speed, orders.size), orders, c=Z.ravel(),
                                norm=norm, cmap="viridis", marker="s", s=40)
        fig.colorbar(mesh, ax=ax_o, label=f"order amplitude ({shown})")
    ax_o.set_xlabel("mean crank speed (r/min)")
    ax_o.set_ylabel("engine order")
    ax_o.set_yticks(np.arange(1, orders.max() + 0.01, 1))
    ax_o.set_title("order view", fontsize=9)

    # Overall level.
    cols = {"rms": f"{quantity}_rms_{unit}", "amplitude": f"{quantity}_amplitude_{unit}"}
    ax_l.plot(speed, table[cols["rms"]].to_numpy(float) * scale, "o-", ms=3,
              label="RMS of the alternating part")
    ax_l.plot(speed, table[cols["amplitude"]].to_numpy(float) * scale, "s-", ms=3,
              label="amplitude (max - min)/2")
    # Speeds where a significant order (peak >= 10 % of the largest) meets a mode.
    peaks = np.max(amps[ok], axis=0) if ok.any() else np.zeros(orders.size)
    strong = orders[peaks >= 0.1 * top]
    for name, hz in natural_hz or []:
        for n in strong:
            rpm = 60 * hz / n
            if lo <= rpm <= hi:
                ax_l.axvline(rpm, color="C3", ls=":", lw=0.9)
                ax_l.text(rpm, 0.98, f"order {n:g} x {name}", rotation=90, va="top",
                          ha="right", fontsize=7, color="C3",
                          transform=ax_l.get_xaxis_transform())
    if (~ok).any():
        ax_l.plot(speed[~ok], np.zeros((~ok).sum()), "x", color="red", ms=8, mew=2,
                  label="not converged", transform=ax_l.get_xaxis_transform(),
                  clip_on=False)
        ax_f.plot(speed[~ok], np.zeros((~ok).sum()), "x", color="red", ms=8, mew=2)
    ax_l.set_xlim(lo - pad, hi + pad)
    ax_l.set_xlabel("mean crank speed (r/min)")
    ax_l.set_ylabel(f"overall level ({shown})")
    ax_l.grid(alpha=0.3)
    legend_beside(ax_l)
    label = quantity.replace("_", " ")
    fig.suptitle(title or f"Order map of the {label} ({len(speed)} speeds, "
                 f"{int(ok.sum())} converged)")
    fig.savefig(path, dpi=110)


def _infer_quantity(table: pd.DataFrame) -> str:
    for c in table.columns:
        if c.endswith("_order_0.5"):
            return c.removesuffix("_order_0.5")
    raise ValueError("order map table: no '<quantity>_order_0.5' column")


def _unit_of(table: pd.DataFrame, quantity: str) -> str:
    """The unit suffix of a quantity's ``<quantity>_rms_<unit>`` column."""
    for c in table.columns:
        if c.startswith(f"{quantity}_rms_"):
            return c.removeprefix(f"{quantity}_rms_")
    raise ValueError(f"order map table: no '{quantity}_rms_<unit>' column")
