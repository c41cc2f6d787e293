"""Figure 10 of Karabulut (2012): block bounce (translational vibration), start-up and steady.

The start-up run of Figure 7. Left: the first 280 rad of crank rotation (the paper's
main axis, 0..276); middle: the paper's inset window 520.02..551.43 rad with the
periodic 3000 r/min solution overlaid; right: the engine-order spectrum of the
transient over 16 revolutions of steady running (160 pi..192 pi rad) against the
periodic solution's, to look for the paper's periods pi (order 2), 2 pi (order 1) and
8 pi (order 0.25). Bounce is positive UP here; the paper's y_c points down (eq 1), so
its start-up swing and its mean are negative where the model's are positive.

    python studies/karabulut2012/fig10_block_bounce.py [OUTDIR] [--quick]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

from mountopt.metrics import order_spectrum  # noqa: E402

STEM = "fig10_block_bounce"
MAIN = (0.0, 280.0)  # rad
INSET = (520.02, 551.43)  # rad, the paper's inset
SPECTRUM = (160 * np.pi, 192 * np.pi)  # rad: 16 revolutions, order resolution 1/16
SETTLE_FRACTION = 0.2  # settled: revolution envelope within 20 % of the steady range


def transient_orders(tb: pd.DataFrame, column: str, window) -> tuple[np.ndarray, np.ndarray]:
    """Amplitude spectrum (per engine order, in time) of a transient signal window."""
    a, t = tb["crank_angle_rad"].to_numpy(), tb["time_s"].to_numpy()
    m = (a >= window[0]) & (a <= window[1])
    t, v = t[m], tb[column].to_numpy()[m]
    n = len(t) - 1  # uniform in time: drop the duplicate end point of the window
    c = np.fft.rfft(v[:n] - v[:n].mean()) / n
    revs = (window[1] - window[0]) / (2 * np.pi)
    orders = np.arange(len(c)) / revs  # harmonic j has j cycles in `revs` revolutions
    return orders, 2 * np.abs(c)


def envelope_deviation(tb: pd.DataFrame, column: str, lo: float, hi: float) -> np.ndarray:
    """Per revolution (entry k: revolution k + 1), the larger distance of ``column``'s
    min and max from the steady ``lo``, ``hi``, as a fraction of ``hi - lo``."""
    a = tb["crank_angle_rad"].to_numpy()
    v = tb[column].to_numpy()
    n = int(a[-1] // (2 * np.pi))
    out = []
    for k in range(n):
        m = (a >= 2 * np.pi * k) & (a < 2 * np.pi * (k + 1))
        out.append(max(abs(v[m].min() - lo), abs(v[m].max() - hi)) / (hi - lo))
    return np.array(out)


def settle_revolution(tb: pd.DataFrame, column: str, lo: float, hi: float) -> int:
    """First revolution (counted from 1) after which every revolution's min and max of
    ``column`` stay within SETTLE_FRACTION * (hi - lo) of the steady ``lo``, ``hi``."""
    bad = np.flatnonzero(envelope_deviation(tb, column, lo, hi) > SETTLE_FRACTION)
    return int(bad[-1] + 2) if len(bad) else 1


def main(outdir=None, quick: bool = False) -> dict:
    """Run the study; ``quick`` has no effect (the start-up run is shared and cached)."""
    outdir = common.out_dir(outdir)
    run = common.startup_run()
    sol = common.periodic(common.TARGET_RPM)
    met = common.metrics(sol)
    tb = run.table
    a, y = tb["crank_angle_rad"].to_numpy(), tb["bounce_m"].to_numpy()

    fig, (ax, ay, az) = common.figure(1, 3, size=(14, 4.8), width_ratios=[1.5, 1, 1])
    m = (a >= MAIN[0]) & (a <= MAIN[1])
    ax.plot(a[m], y[m] * 1e3, lw=0.8)
    ax.axvline(run.load_at_angle, color="0.3", ls=":", lw=0.8)
    ax.text(run.load_at_angle + 2, 0.22, "load applied", fontsize=8)
    ax.set_xlim(*MAIN)
    ax.set_xlabel("crank rotation (rad)")
    ax.set_ylabel("block bounce (mm), + up")
    ax.set_title("start-up transient", fontsize=9)
    ax.grid(alpha=0.3)
    m = (a >= INSET[0]) & (a <= INSET[1])
    ay.plot(a[m], y[m] * 1e3, lw=1.0, label="transient")
    ay.plot(a[m], common.at_crank_angle(sol, "bounce_m", a[m]) * 1e3, lw=0.8, ls="--",
            label="periodic, 3000 r/min")
    ay.set_xlim(*INSET)
    ay.set_xticks(np.round(np.arange(INSET[0], INSET[1] + 0.1, 2 * np.pi), 2))
    ay.tick_params(axis="x", labelsize=7)
    ay.set_xlabel("crank rotation (rad)")
    ay.set_ylabel("block bounce (mm), + up")
    ay.set_title("steady running (the paper's inset)", fontsize=9)
    ay.grid(alpha=0.3)
    ay.legend(fontsize=8)
    orders, amp = transient_orders(tb, "bounce_m", SPECTRUM)
    keep = (orders > 0) & (orders <= 4.0)
    az.bar(orders[keep], amp[keep] * 1e3, width=0.05, label="transient, 16 rev.")
    az.axvline(0.25, color="0.6", ls=":", lw=0.8)
    az.text(0.28, 3e-2, "8 pi", fontsize=8, color="0.4")
    s = sol.samples()
    porders = np.arange(1, 9) / 2
    az.plot(porders, order_spectrum(sol, s["bounce_m"].to_numpy(), porders) * 1e3, "x",
            color="C1", label="periodic, 3000 r/min")
    az.set_xlabel("engine order (period = 2 pi / order rad)")
    az.set_ylabel("bounce amplitude (mm)")
    az.set_yscale("log")
    az.set_ylim(1e-6, 0.1)
    az.set_title("spectrum of steady running", fontsize=9)
    az.grid(alpha=0.3)
    az.legend(fontsize=8)
    fig.suptitle("Fig. 10: translational vibration of the engine block "
                 "(75 kg, 0.7 kg counterweights, k = 250 000 N/m)", fontsize=10)

    start = tb[tb["time_s"] <= run.load_at_s]
    first = tb[tb["crank_angle_rad"] <= 4 * np.pi]
    steady = run.steady(INSET)
    s_half, s_ptp = common.half_and_ptp(steady["bounce_m"])
    lo, hi = float(steady["bounce_m"].min()), float(steady["bounce_m"].max())
    spec = dict(zip(np.round(orders, 4), amp, strict=True))
    summary = {
        "startup_bounce_min_m": float(first["bounce_m"].min()),
        "startup_bounce_max_m": float(first["bounce_m"].max()),
        "startup_bounce_ptp_m": float(np.ptp(first["bounce_m"])),
        "startup_bounce_max_abs_m": float(start["bounce_m"].abs().max()),
        "transient_steady_bounce_mean_m": float(steady["bounce_m"].mean()),
        "transient_steady_bounce_half_ptp_m": s_half,
        "transient_steady_bounce_ptp_m": s_ptp,
        "periodic_bounce_mean_m": met["bounce_mean_m"],
        "periodic_bounce_half_ptp_m": met["bounce_amplitude_m"],
        "periodic_bounce_ptp_m": 2 * met["bounce_amplitude_m"],
        "settled_after_revolution": settle_revolution(tb, "bounce_m", lo, hi),
        **{f"envelope_deviation_revolution_{k + 1}": float(d) for k, d in
           enumerate(envelope_deviation(tb, "bounce_m", lo, hi)[:8])},
        "transient_order_0.25_m": float(spec.get(0.25, np.nan)),
        "transient_order_0.5_m": float(spec.get(0.5, np.nan)),
        "transient_order_1_m": float(spec.get(1.0, np.nan)),
        "transient_order_2_m": float(spec.get(2.0, np.nan)),
        "periodic_order_0.5_m": met["bounce_order_0.5"],
        "periodic_order_1_m": met["bounce_order_1"],
        "periodic_order_2_m": met["bounce_order_2"],
    }
    table = tb[["time_s", "crank_angle_rad", "crank_speed_rad_s", "bounce_m",
                "top_vertical_m"]].copy()
    table["periodic_3000_bounce_m"] = common.at_crank_angle(sol, "bounce_m", a)
    return {**common.save(fig, table, outdir, STEM), "summary": summary}


if __name__ == "__main__":
    common.cli(main, __doc__.splitlines()[0])
