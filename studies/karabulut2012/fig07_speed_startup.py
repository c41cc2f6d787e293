"""Figure 7 of Karabulut (2012): crank speed against crank rotation, start-up and load.

Start-up moment 50 N m while the crank turns 0..1 rad, unloaded run-up, then the load
torque that holds 3000 r/min in the periodic steady state (35.54 N m in this model;
the paper quotes 35 N m), applied when the speed first passes 314.16 rad/s. The inset
zooms on 502.65..527.78 rad as the paper's does, with the periodic solution at
3000 r/min overlaid.

    python studies/karabulut2012/fig07_speed_startup.py [OUTDIR] [--quick]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

STEM = "fig07_speed_startup"
INSET = (502.65, 527.78)  # rad, the paper's inset


def main(outdir=None, quick: bool = False) -> dict:
    """Run the study; ``quick`` has no effect (the start-up run is shared and cached)."""
    outdir = common.out_dir(outdir)
    run = common.startup_run()
    sol = common.periodic(common.TARGET_RPM)
    tb, free = run.table, run.free
    a, w = tb["crank_angle_rad"].to_numpy(), tb["crank_speed_rad_s"].to_numpy()

    fig, ax = common.figure(size=(9, 5.5))
    keep = free["crank_angle_rad"] <= 250
    ax.plot(free["crank_angle_rad"][keep], free["crank_speed_rad_s"][keep], color="0.6",
            lw=0.8, ls="--", label="no load (run-up continues)")
    ax.plot(a, w, lw=0.8, label=f"load {run.load_torque:.2f} N m from "
            f"{run.load_at_angle:.0f} rad ({run.load_at_s:.3f} s)")
    ax.axvline(run.load_at_angle, color="0.3", ls=":", lw=0.8)
    ax.axhline(common.LOAD_SPEED, color="0.5", ls=":", lw=0.8)
    ax.set_xlabel("crank rotation (rad)")
    ax.set_ylabel("crank speed (rad/s)")
    ax.set_xlim(0, common.RUN_ANGLE)
    ax.set_ylim(0, 500)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ins = ax.inset_axes([0.42, 0.10, 0.55, 0.42])
    m = (a >= INSET[0]) & (a <= INSET[1])
    ins.plot(a[m], w[m], lw=1.0, label="transient")
    ins.plot(a[m], common.at_crank_angle(sol, "crank_speed_rad_s", a[m]), lw=0.8, ls="--",
             label="periodic, 3000 r/min")
    ins.set_xlim(*INSET)
    ins.set_xticks(np.round(np.linspace(*INSET, 5), 2))
    ins.tick_params(labelsize=7)
    ins.grid(alpha=0.3)
    ins.legend(fontsize=6, loc="lower left")
    fig.suptitle("Fig. 7: crank speed during start-up and loading "
                 "(M_S = 50 N m on 0..1 rad, I_CR = 0.08 kg m^2)", fontsize=10)

    steady = run.steady()
    ws = steady["crank_speed_rad_s"].to_numpy()
    met = common.metrics(sol)
    summary = {
        "load_torque_Nm": run.load_torque,
        "load_at_s": run.load_at_s,
        "load_at_angle_rad": run.load_at_angle,
        "startup_end_s": run.startup_end_s,
        "transient_steady_mean_speed_rad_s": float(ws.mean()),
        "transient_steady_min_speed_rad_s": float(ws.min()),
        "transient_steady_max_speed_rad_s": float(ws.max()),
        "transient_steady_fluctuation": float(np.ptp(ws) / ws.mean()),
        "periodic_3000_fluctuation": met["speed_fluctuation"],
        "periodic_3000_speed_min_rad_s": met["crank_speed_min_rad_s"],
        "periodic_3000_speed_max_rad_s": met["crank_speed_max_rad_s"],
        "periodic_3000_load_torque_Nm": met["load_torque_Nm"],
    }
    table = tb[["time_s", "crank_angle_rad", "crank_speed_rad_s", "load_torque_Nm"]]
    return {**common.save(fig, table, outdir, STEM), "summary": summary}


if __name__ == "__main__":
    common.cli(main, __doc__.splitlines()[0])
