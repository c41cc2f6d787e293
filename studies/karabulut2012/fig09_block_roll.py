"""Figure 9 of Karabulut (2012): block roll (torsional vibration) at start-up and steady.

The start-up run of Figure 7 (load 35.54 N m applied at 314 rad/s). Left: the first
140 rad of crank rotation, as the paper's main axis; right: the paper's inset window
545..570 rad with the periodic 3000 r/min solution overlaid. Roll is positive in the
crank's sense of rotation, so "backwards" (the reaction of the driving torque) is
negative, as in the paper's plot.

    python studies/karabulut2012/fig09_block_roll.py [OUTDIR] [--quick]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

STEM = "fig09_block_roll"
MAIN = (0.0, 140.0)  # rad, the paper's main axis (0..138)
INSET = (545.0, 570.0)  # rad, the paper's inset


def main(outdir=None, quick: bool = False) -> dict:
    """Run the study; ``quick`` has no effect (the start-up run is shared and cached)."""
    outdir = common.out_dir(outdir)
    run = common.startup_run()
    sol = common.periodic(common.TARGET_RPM)
    met = common.metrics(sol)
    tb = run.table
    a, phi = tb["crank_angle_rad"].to_numpy(), tb["roll_rad"].to_numpy()
    h = common.model().engine.geometry.cylinder_top_height

    fig, (ax, ay) = common.figure(1, 2, size=(11, 4.8), width_ratios=[1.6, 1])
    m = (a >= MAIN[0]) & (a <= MAIN[1])
    ax.plot(a[m], phi[m], lw=0.8)
    if run.load_at_angle <= MAIN[1]:
        ax.axvline(run.load_at_angle, color="0.3", ls=":", lw=0.8)
        ax.text(run.load_at_angle + 1, 0.012, "load applied", fontsize=8)
    ax.set_xlim(*MAIN)
    ax.set_xticks(np.arange(0, MAIN[1] + 1, 4 * np.pi), minor=True)
    ax.set_xlabel("crank rotation (rad)")
    ax.set_ylabel("block roll (rad), + in the crank's sense")
    ax.set_title("start-up transient", fontsize=9)
    ax.grid(alpha=0.3)
    m = (a >= INSET[0]) & (a <= INSET[1])
    ay.plot(a[m], phi[m] * 1e3, lw=1.0, label="transient")
    ay.plot(a[m], common.at_crank_angle(sol, "roll_rad", a[m]) * 1e3, lw=0.8, ls="--",
            label="periodic, 3000 r/min")
    ay.set_xlim(*INSET)
    ay.set_xlabel("crank rotation (rad)")
    ay.set_ylabel("block roll (mrad)")
    ay.set_title("steady running (the paper's inset)", fontsize=9)
    ay.grid(alpha=0.3)
    ay.legend(fontsize=8)
    fig.suptitle("Fig. 9: torsional vibration of the engine block "
                 "(k = 250 000 N/m, I_C = 2.4 kg m^2)", fontsize=10)

    start = tb[tb["time_s"] <= run.load_at_s]
    steady = run.steady((INSET[0], INSET[1]))
    s_half, s_ptp = common.half_and_ptp(steady["roll_rad"])
    st_ptp = float(np.ptp(start["roll_rad"]))
    summary = {
        "startup_roll_min_rad": float(start["roll_rad"].min()),
        "startup_roll_max_rad": float(start["roll_rad"].max()),
        "startup_roll_ptp_rad": st_ptp,
        "startup_top_lateral_ptp_mm": 1e3 * h * st_ptp,
        "transient_steady_roll_mean_rad": float(steady["roll_rad"].mean()),
        "transient_steady_roll_half_ptp_rad": s_half,
        "transient_steady_roll_ptp_rad": s_ptp,
        "periodic_roll_mean_rad": met["roll_mean_rad"],
        "periodic_roll_half_ptp_rad": met["roll_amplitude_rad"],
        "periodic_roll_ptp_rad": 2 * met["roll_amplitude_rad"],
        "periodic_top_lateral_ptp_mm": 2e3 * met["top_lateral_amplitude_m"],
        "periodic_top_lateral_offset_mm": 1e3 * h * np.sin(-met["roll_mean_rad"]),
    }
    table = tb[["time_s", "crank_angle_rad", "crank_speed_rad_s", "roll_rad",
                "top_lateral_m"]].copy()
    table["periodic_3000_roll_rad"] = common.at_crank_angle(sol, "roll_rad", a)
    return {**common.save(fig, table, outdir, STEM), "summary": summary}


if __name__ == "__main__":
    common.cli(main, __doc__.splitlines()[0])
