"""Figure 8 of Karabulut (2012): torque, power and speed fluctuation against mean speed.

Periodic steady states (collocation) at 15 mean speeds from 800 to 5000 r/min, each
warm-started from its neighbour; the load torque is the unknown that holds the speed.
The paper's x axis is labelled at 233.64, 313.5, 376.46, 427.85, 472.11 and 505.87 rad/s
(probably its computed operating points): the model is solved there too (markers) and
the CSV flags those rows. Torque (N m), power (kW) and fluctuation (%) share one axis,
as the paper's single 0..40 scale suggests.

    python studies/karabulut2012/fig08_torque_power_fluctuation.py [OUTDIR] [--quick]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

STEM = "fig08_torque_power_fluctuation"
PAPER_TICKS = np.array([233.64, 313.5, 376.46, 427.85, 472.11, 505.87])  # rad/s


def main(outdir=None, quick: bool = False) -> dict:
    outdir = common.out_dir(outdir)
    rpms = np.array([2000.0, 3000.0, 4000.0]) if quick else np.linspace(800.0, 5000.0, 15)
    ticks_rpm = PAPER_TICKS[1:2] * common.RPM if quick else PAPER_TICKS * common.RPM
    all_rpm = np.unique(np.concatenate([rpms, ticks_rpm]))
    sols = common.sweep(all_rpm)
    rows = []
    for r, sol in zip(all_rpm, sols, strict=True):
        m = common.metrics(sol)
        row = {"speed_rpm": r, "paper_tick": bool(np.any(np.isclose(r, ticks_rpm))),
               "converged": m["converged"]}
        if m["converged"]:
            row.update({
                "mean_speed_rad_s": m["mean_speed_rad_s"],
                "load_torque_Nm": m["load_torque_Nm"],
                "power_kW": m["mean_power_W"] / 1e3,
                "speed_fluctuation_pct": 100 * m["speed_fluctuation"],
                "friction_loss_W": m["friction_loss_W"],
                "crank_speed_min_rad_s": m["crank_speed_min_rad_s"],
                "crank_speed_max_rad_s": m["crank_speed_max_rad_s"],
            })
        rows.append(row)
    table = pd.DataFrame(rows)
    ok = table[table["converged"]]
    grid = ok[~ok["paper_tick"] | ok["speed_rpm"].isin(rpms)]
    ticks = ok[ok["paper_tick"]]

    fig, ax = common.figure(size=(8.5, 5.5))
    for col, label, color in (("load_torque_Nm", "torque (N m)", "C0"),
                              ("power_kW", "power (kW)", "C1"),
                              ("speed_fluctuation_pct", "speed fluctuation (%)", "C2")):
        ax.plot(grid["mean_speed_rad_s"], grid[col], color=color, label=label)
        ax.plot(ticks["mean_speed_rad_s"], ticks[col], "o", color=color, ms=4)
    for w in PAPER_TICKS:
        ax.axvline(w, color="0.7", ls=":", lw=0.8)
    ax.set_xlabel("mean crank speed (rad/s); dotted: the paper's axis labels")
    ax.set_ylabel("torque (N m), power (kW), fluctuation (%)")
    ax.set_ylim(0, 45)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    top = ax.secondary_xaxis("top", functions=(lambda w: w * common.RPM,
                                               lambda r: r / common.RPM))
    top.set_xlabel("mean crank speed (r/min)")
    fig.suptitle("Fig. 8: periodic steady states, load torque holding each mean speed "
                 "(I_CR = 0.08 kg m^2)", fontsize=10)

    s3000 = ok[np.isclose(ok["speed_rpm"], common.TARGET_RPM)]
    summary = {"points": int(len(table)), "converged": int(table["converged"].sum())}
    if len(s3000):
        summary["fluctuation_3000_pct"] = float(s3000["speed_fluctuation_pct"].iloc[0])
        summary["torque_3000_Nm"] = float(s3000["load_torque_Nm"].iloc[0])
    summary["torque_monotone_falling"] = bool(np.all(np.diff(ok["load_torque_Nm"]) < 0))
    summary["fluctuation_monotone_falling"] = bool(
        np.all(np.diff(ok["speed_fluctuation_pct"]) < 0))
    summary["power_monotone_rising"] = bool(np.all(np.diff(ok["power_kW"]) > 0))
    for _, row in ticks.iterrows():
        summary[f"torque_at_{row['mean_speed_rad_s']:.2f}_rad_s_Nm"] = row["load_torque_Nm"]
    return {**common.save(fig, table, outdir, STEM), "summary": summary}


if __name__ == "__main__":
    common.cli(main, __doc__.splitlines()[0])
