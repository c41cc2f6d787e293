"""Figure 12 of Karabulut (2012): the sum of the mount forces F_A + F_B in steady running.

Periodic steady state at 3000 r/min, k = 250 000 N/m, drawn over three cycles on the
paper's crank-angle axis (168 pi.. rad), with its engine-order spectrum. F_A + F_B is
the total force of the mounts ON the block, positive up (the vehicle receives minus
this). The paper reports a 4 pi period, a secondary pi period and a positive mean; the
summary gives the mean, the order amplitudes and how far the signal is from repeating
after 2 pi (both cylinders are identical, their pins in phase and they fire 2 pi apart,
so the model's steady state repeats every revolution).

    python studies/karabulut2012/fig12_mount_force_sum.py [OUTDIR] [--quick]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

from mountopt.metrics import ORDERS, order_spectrum  # noqa: E402

STEM = "fig12_mount_force_sum"
AXIS = (168 * np.pi, 180 * np.pi)  # rad


def main(outdir=None, quick: bool = False) -> dict:
    """Run the study; ``quick`` has no effect (one cached periodic solve)."""
    outdir = common.out_dir(outdir)
    sol = common.periodic(common.TARGET_RPM)
    met = common.metrics(sol)
    angle = np.linspace(*AXIS, 2401)
    f = common.at_crank_angle(sol, "transmitted_force_N", angle)
    table = pd.DataFrame({"crank_angle_rad": angle, "mount_force_sum_N": f,
                          "mount_a_force_N": common.at_crank_angle(sol, "mount_a_force_N",
                                                                   angle),
                          "mount_b_force_N": common.at_crank_angle(sol, "mount_b_force_N",
                                                                   angle)})
    s = sol.samples()
    th, v = s["crank_angle_rad"].to_numpy(), s["transmitted_force_N"].to_numpy()
    shifted = common.at_crank_angle(sol, "transmitted_force_N", th + 2 * np.pi)
    spec = order_spectrum(sol, v)

    fig, (ax, ay) = common.figure(1, 2, size=(12, 4.8), width_ratios=[1.7, 1])
    ax.plot(angle, f, lw=1.0, label="F_A + F_B")
    ax.plot(angle, -f, lw=0.6, color="0.6", ls="-",
            label="-(F_A + F_B): the paper's sign (+ down, along its y_c)")
    ax.axhline(met["transmitted_force_mean_N"], color="C0", ls="--", lw=0.8,
               label=f"time mean {met['transmitted_force_mean_N']:.1f} N")
    ax.axhline(0, color="0.4", lw=0.6)
    ax.set_xlim(*AXIS)
    ax.set_xticks(np.arange(AXIS[0], AXIS[1] + 0.1, 2 * np.pi))
    ax.set_xticklabels([f"{x:.2f}" for x in np.arange(AXIS[0], AXIS[1] + 0.1, 2 * np.pi)],
                       fontsize=8)
    ax.set_xlabel("crank rotation (rad)")
    ax.set_ylabel("F_A + F_B on the block (N), + up")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ay.bar(ORDERS, spec, width=0.2)
    ay.set_xlabel("engine order (period = 2 pi / order rad)")
    ay.set_ylabel("amplitude (N)")
    ay.set_xlim(0, 6.5)
    ay.grid(alpha=0.3)
    fig.suptitle("Fig. 12: sum of the mount forces, periodic steady state at 3000 r/min "
                 "(k = 250 000 N/m)", fontsize=10)
    summary = {
        "mean_N": met["transmitted_force_mean_N"],
        "half_ptp_N": met["transmitted_force_amplitude_N"],
        "ptp_N": met["transmitted_force_peak_to_peak_N"],
        "min_N": float(v.min()),
        "max_N": float(v.max()),
        "order_0.5_N": met["transmitted_force_order_0.5"],
        "order_1_N": met["transmitted_force_order_1"],
        "order_2_N": met["transmitted_force_order_2"],
        "order_3_N": met["transmitted_force_order_3"],
        "max_abs_change_over_2pi_shift_N": float(np.max(np.abs(shifted - v))),
        "mean_bounce_m": met["bounce_mean_m"],
        "minus_2k_mean_bounce_N": -2 * common.K_PAPER * met["bounce_mean_m"],
    }
    return {**common.save(fig, table, outdir, STEM), "summary": summary}


if __name__ == "__main__":
    common.cli(main, __doc__.splitlines()[0])
