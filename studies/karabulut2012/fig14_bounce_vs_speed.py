"""Figure 14 of Karabulut (2012): block vertical displacement against engine speed.

The paper's graph was "obtained with zero external load" and has a signed axis
(block vertical displacement, +0.1..-0.2 mm). In this model a zero-load engine has no
steady speed in the engine's range (the gas pressure does not depend on speed, and the
load torque that holds a speed falls only slowly with it: 31.6 N m at 5000 r/min), so
"zero load at a given speed" has no steady state.
Three readings are drawn:

1. **Unloaded run-up** (the most literal reading, and our interpretation of the
   paper's curve): the start-up transient with no load, bounce against the
   instantaneous crank speed as the engine sweeps through 0..4900 r/min in 1 s; per
   revolution, its min and max against the revolution's mean speed.
2. **Periodic, gas on**: the steady state at each mean speed, the load torque being
   whatever holds that speed (37-40 N m; the speed is what matters to the bounce).
   Below about 550 r/min no steady state exists with I_CR = 0.08 kg m^2: the crank
   nearly stops every cycle (fluctuation above 150 %), so this curve starts at 600.
3. **Periodic, gas off** (cylinder and crankcase pressure zero, motored): the block
   driven by the inertia forces of the reciprocating parts alone, the paper's stated
   cause of the vertical vibration; the load torque is then a driving torque (< 0).

The bounce mode of the block on its mounts is at sqrt(2 k / m_e) / 2 pi = 13 Hz, hit
by engine order 1 at 780 r/min and by order 2 at 390 r/min.

    python studies/karabulut2012/fig14_bounce_vs_speed.py [OUTDIR] [--quick]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

STEM = "fig14_bounce_vs_speed"
GAS_ON_RPM = np.array([600, 700, 800, 900, 1000, 1200, 1500, 2000, 3000, 4000, 5000.0])
GAS_OFF_RPM = np.array([300, 400, 500, 600, 800, 1000, 1200, 2000, 3000, 5000.0])
QUICK_ON, QUICK_OFF = np.array([2000.0, 3000.0]), np.array([2000.0, 3000.0])
IDLE_RPM = 1200.0  # the paper's minimum idle speed (20 Hz)


def periodic_rows(rpms, overrides, case: str) -> list[dict]:
    rows = []
    for r, sol in zip(rpms, common.sweep(rpms, overrides), strict=True):
        m = common.metrics(sol)
        row = {"case": case, "speed_rpm": r, "converged": m["converged"]}
        if m["converged"]:
            y = sol.samples()["bounce_m"].to_numpy()
            row.update({"load_torque_Nm": m["load_torque_Nm"],
                        "speed_fluctuation": m["speed_fluctuation"],
                        "crank_speed_min_rad_s": m["crank_speed_min_rad_s"],
                        "bounce_min_m": float(y.min()), "bounce_max_m": float(y.max()),
                        "bounce_mean_m": m["bounce_mean_m"],
                        "bounce_half_ptp_m": m["bounce_amplitude_m"],
                        "bounce_order_1_m": m["bounce_order_1"],
                        "bounce_order_2_m": m["bounce_order_2"]})
        rows.append(row)
    return rows


def runup_revolutions(tb: pd.DataFrame) -> list[dict]:
    """Per crank revolution of the unloaded run-up: mean speed and bounce extremes."""
    a = tb["crank_angle_rad"].to_numpy()
    rows = []
    for k in range(int(a[-1] // (2 * np.pi))):
        m = (a >= 2 * np.pi * k) & (a < 2 * np.pi * (k + 1))
        t, y = tb["time_s"].to_numpy()[m], tb["bounce_m"].to_numpy()[m]
        dt = t[-1] - t[0]
        if dt <= 0:
            continue
        rows.append({"case": "run-up, zero load", "revolution": k + 1,
                     "speed_rpm": 60.0 * (a[m][-1] - a[m][0]) / (2 * np.pi) / dt,
                     "converged": True, "bounce_min_m": float(y.min()),
                     "bounce_max_m": float(y.max()), "bounce_mean_m": float(y.mean()),
                     "bounce_half_ptp_m": float(np.ptp(y) / 2)})
    return rows


def main(outdir=None, quick: bool = False) -> dict:
    outdir = common.out_dir(outdir)
    run = common.startup_run()
    free = run.free
    rows = runup_revolutions(free)
    on = periodic_rows(QUICK_ON if quick else GAS_ON_RPM, None, "periodic, gas on")
    off = periodic_rows(QUICK_OFF if quick else GAS_OFF_RPM, common.GAS_OFF,
                        "periodic, gas off")
    table = pd.DataFrame(rows + on + off)
    e = common.model().engine
    f_bounce = np.sqrt(2 * e.mounts.k / e.masses.block_mass) / (2 * np.pi)

    fig, (ax, ay) = common.figure(1, 2, size=(13, 5))
    w = free["crank_speed_rad_s"].to_numpy() * common.RPM
    ax.plot(w, free["bounce_m"] * 1e3, lw=0.4, color="0.6",
            label="run-up, zero load (instantaneous speed)")
    styles = {"periodic, gas on": "C0", "periodic, gas off": "C2"}
    for case, color in styles.items():
        d = table[(table["case"] == case) & table["converged"]]
        ax.plot(d["speed_rpm"], d["bounce_max_m"] * 1e3, "-o", ms=3, color=color,
                label=f"{case}: max / min")
        ax.plot(d["speed_rpm"], d["bounce_min_m"] * 1e3, "-o", ms=3, color=color)
        ay.plot(d["speed_rpm"], d["bounce_half_ptp_m"] * 1e3, "-o", ms=3, color=color,
                label=case)
    d = table[table["case"] == "run-up, zero load"]
    ay.plot(d["speed_rpm"], d["bounce_half_ptp_m"] * 1e3, ".", ms=4, color="0.4",
            label="run-up, zero load (per revolution)")
    for a_ in (ax, ay):
        a_.axvline(IDLE_RPM, color="C3", ls=":", lw=0.8)
        a_.axvline(60 * f_bounce, color="0.5", ls="--", lw=0.6)
        a_.axvline(30 * f_bounce, color="0.5", ls="--", lw=0.6)
        a_.set_xlim(0, 5000)
        a_.set_xlabel("crank speed (r/min)")
        a_.grid(alpha=0.3)
    ax.text(IDLE_RPM + 30, 0.22, "1200 r/min\n(20 Hz)", fontsize=7, color="C3")
    ax.text(60 * f_bounce + 20, -0.05, f"order 1 at\n{f_bounce:.1f} Hz", fontsize=7,
            color="0.4")
    ax.text(30 * f_bounce + 20, -0.09, "order 2", fontsize=7, color="0.4")
    ax.set_ylim(-0.1, 0.3)
    ax.set_ylabel("block vertical displacement (mm), + up")
    ax.legend(fontsize=7, loc="upper right")
    ay.set_ylim(0, 0.2)
    ay.set_ylabel("bounce (max - min) / 2 over a cycle or revolution (mm)")
    ay.legend(fontsize=7, loc="upper right")
    fig.suptitle("Fig. 14: vertical displacement of the block against speed "
                 f"(bounce mode {f_bounce:.1f} Hz; 0.7 kg counterweights)", fontsize=10)

    summary = {"bounce_mode_Hz": float(f_bounce)}
    for case, tag in (("periodic, gas on", "gas_on"), ("periodic, gas off", "gas_off")):
        d = table[(table["case"] == case) & table["converged"]]
        summary[f"{tag}_points"] = int(len(d))
        if len(d):
            i = int(np.argmax(d["bounce_half_ptp_m"].to_numpy()))
            summary[f"{tag}_peak_half_ptp_m"] = float(d["bounce_half_ptp_m"].iloc[i])
            summary[f"{tag}_peak_at_rpm"] = float(d["speed_rpm"].iloc[i])
            at3000 = d[np.isclose(d["speed_rpm"], 3000.0)]
            if len(at3000):
                summary[f"{tag}_half_ptp_3000_m"] = float(at3000["bounce_half_ptp_m"].iloc[0])
    summary["runup_max_m"] = float(free["bounce_m"].max())
    summary["runup_min_m"] = float(free["bounce_m"].min())
    late = table[(table["case"] == "run-up, zero load") & (table["speed_rpm"] > IDLE_RPM)]
    summary["runup_half_ptp_above_1200_max_m"] = float(late["bounce_half_ptp_m"].max())
    return {**common.save(fig, table, outdir, STEM), "summary": summary}


if __name__ == "__main__":
    common.cli(main, __doc__.splitlines()[0])
