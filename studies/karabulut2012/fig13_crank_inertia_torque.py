"""Figure 13 of Karabulut (2012): crankshaft inertia torque at start-up and steady running.

I_CR times the crank's absolute angular acceleration (model output
``crank_inertia_torque_Nm``) during the start-up run of Figure 7, over the paper's
axis 0..200 rad of crank rotation, with the periodic 3000 r/min solution's range. The
paper reports a start-up peak of about 480 N m and a steady swing between roughly
-200 and 300 N m (printed "300 Nm and 2200 Nm", a lost minus sign).

    python studies/karabulut2012/fig13_crank_inertia_torque.py [OUTDIR] [--quick]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

STEM = "fig13_crank_inertia_torque"
MAIN = (0.0, 200.0)  # rad
ZOOM = (168 * np.pi, 172 * np.pi)  # rad, two cycles of steady running


def main(outdir=None, quick: bool = False) -> dict:
    """Run the study; ``quick`` has no effect (the start-up run is shared and cached)."""
    outdir = common.out_dir(outdir)
    run = common.startup_run()
    sol = common.periodic(common.TARGET_RPM)
    met = common.metrics(sol)
    tb = run.table
    a, q = tb["crank_angle_rad"].to_numpy(), tb["crank_inertia_torque_Nm"].to_numpy()

    fig, (ax, ay) = common.figure(1, 2, size=(12, 4.8), width_ratios=[1.6, 1])
    m = (a >= MAIN[0]) & (a <= MAIN[1])
    ax.plot(a[m], q[m], lw=0.7)
    for val in (met["crank_torque_min_Nm"], met["crank_torque_max_Nm"]):
        ax.axhline(val, color="C1", ls="--", lw=0.8)
    ax.axvline(run.load_at_angle, color="0.3", ls=":", lw=0.8)
    ax.text(run.load_at_angle + 2, 440, "load applied", fontsize=8)
    ax.set_xlim(*MAIN)
    ax.set_ylim(-300, 500)
    ax.set_xlabel("crank rotation (rad)")
    ax.set_ylabel("I_CR x crank angular acceleration (N m)")
    ax.set_title("start-up run (dashed: periodic 3000 r/min range)", fontsize=9)
    ax.grid(alpha=0.3)
    m = (a >= ZOOM[0]) & (a <= ZOOM[1])
    ay.plot(a[m], q[m], lw=1.0, label="transient")
    ay.plot(a[m], common.at_crank_angle(sol, "crank_inertia_torque_Nm", a[m]), lw=0.8,
            ls="--", label="periodic, 3000 r/min")
    ay.plot(a[m], common.at_crank_angle(sol, "gas_torque_Nm", a[m]), lw=0.6, color="0.6",
            label="gas torque (periodic)")
    ay.set_xlim(*ZOOM)
    ay.set_xlabel("crank rotation (rad)")
    ay.set_ylabel("torque (N m)")
    ay.set_title("steady running", fontsize=9)
    ay.grid(alpha=0.3)
    ay.legend(fontsize=8)
    fig.suptitle("Fig. 13: inertia torque on the crankshaft (I_CR = 0.08 kg m^2)",
                 fontsize=10)

    start = tb[tb["time_s"] <= run.load_at_s]
    i_peak = int(np.argmax(start["crank_inertia_torque_Nm"].to_numpy()))
    steady = run.steady()
    summary = {
        "startup_peak_Nm": float(start["crank_inertia_torque_Nm"].max()),
        "startup_peak_at_angle_rad": float(start["crank_angle_rad"].iloc[i_peak]),
        "startup_peak_at_time_s": float(start["time_s"].iloc[i_peak]),
        "transient_steady_min_Nm": float(steady["crank_inertia_torque_Nm"].min()),
        "transient_steady_max_Nm": float(steady["crank_inertia_torque_Nm"].max()),
        "periodic_min_Nm": met["crank_torque_min_Nm"],
        "periodic_max_Nm": met["crank_torque_max_Nm"],
        "periodic_max_over_load": met["crank_torque_max_Nm"] / met["load_torque_Nm"],
    }
    table = tb[["time_s", "crank_angle_rad", "crank_speed_rad_s",
                "crank_inertia_torque_Nm", "gas_torque_Nm", "load_torque_Nm"]]
    return {**common.save(fig, table, outdir, STEM), "summary": summary}


if __name__ == "__main__":
    common.cli(main, __doc__.splitlines()[0])
