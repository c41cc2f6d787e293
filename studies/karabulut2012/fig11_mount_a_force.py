"""Figure 11 of Karabulut (2012): mount A force in steady running, k = 250 000 / 750 000 N/m.

Left: periodic steady states at 3000 r/min (load torque holding the speed) for both
mount stiffnesses with the paper's 0.7 kg counterweights, drawn over three cycles on
the paper's crank-angle axis (168 pi..180 pi rad = 527.8..565.5 rad; the paper's axis
runs 528..565). Mount A is the paper's (u = -D/2, eq 26). The force is drawn in the
paper's sign: eq (28)'s F_A acts on the block along y_c, which points down (eq 1), i.e.
-F_A of mountopt's output ``mount_a_force_N`` (positive up). The summary splits the wave
into its spring part -k y_A and damper part -c dy_A/dt: at the dominant order 2
(100 Hz) c omega = 1.26e6 N/m exceeds k = 250 000 N/m.

Right: the wave's (max - min) / 2 and max - min against the counterweight mass per
piston, both stiffnesses, with the paper's 271 and 460 N: the model's wave with 0.7 kg
is far below the paper's numbers, and the counterweight mass at which each reading
meets them is reported (``cw_fit_*`` in the summary).

    python studies/karabulut2012/fig11_mount_a_force.py [OUTDIR] [--quick]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402

from mountopt.model.mounts import mount_displacements  # noqa: E402
from mountopt.solvers.periodic import OperatingPoint  # noqa: E402

STEM = "fig11_mount_a_force"
STIFFNESSES = (250000.0, 750000.0)  # N/m
PAPER_AMPLITUDE = {250000.0: 271.0, 750000.0: 460.0}  # N, as printed
AXIS = (168 * np.pi, 180 * np.pi)  # rad, three cycles on the paper's axis
CW_MASSES = np.round(np.arange(0.7, -0.01, -0.1), 2)  # kg per piston, 0.7 first
CW_QUICK = np.array([0.7, 0.5])
LOW_DAMPING = 1000.0  # N s/m, half the paper's c


def counterweight_sweep(masses) -> pd.DataFrame:
    """Mount A wave at 3000 r/min against counterweight mass, for both stiffnesses.

    One solver (the parameters are inputs of the built model); each solve is warm-started
    from the previous mass.
    """
    m, s = common.model(), common.solver()
    op = OperatingPoint.from_rpm(common.TARGET_RPM)
    rows = []
    for k in STIFFNESSES:
        warm = common.periodic(common.TARGET_RPM, None if k == common.K_PAPER
                               else {"mounts.k": k})
        for cw in masses:
            sol = s.solve(op, params=m.params({"mounts.k": k, "counterweights.mass": cw}),
                          warm=warm)
            met = common.metrics(sol)
            row = {"k_N_m": k, "counterweight_kg": cw, "converged": met["converged"]}
            if sol.converged:
                warm = sol
                row.update({"mount_a_half_ptp_N": met["mount_a_force_amplitude_N"],
                            "mount_a_ptp_N": met["mount_a_force_peak_to_peak_N"],
                            "bounce_half_ptp_m": met["bounce_amplitude_m"]})
            rows.append(row)
    return pd.DataFrame(rows)


def _crossing(x: np.ndarray, y: np.ndarray, target: float) -> float:
    """x where y (monotone in x) reaches target, by linear interpolation; nan if never."""
    order = np.argsort(y)
    y, x = y[order], x[order]
    return float(np.interp(target, y, x)) if y[0] <= target <= y[-1] else float("nan")


def main(outdir=None, quick: bool = False) -> dict:
    outdir = common.out_dir(outdir)
    angle = np.linspace(*AXIS, 2401)
    table = pd.DataFrame({"crank_angle_rad": angle})
    fig, (ax, ay) = common.figure(1, 2, size=(13, 5), width_ratios=[1.5, 1])
    summary = {}
    for k in STIFFNESSES:
        over = None if k == common.K_PAPER else {"mounts.k": k}
        sol = common.periodic(common.TARGET_RPM, over)
        met = common.metrics(sol)
        f = common.at_crank_angle(sol, "mount_a_force_N", angle)
        table[f"mount_a_force_k{k:.0f}_N"] = f
        ax.plot(angle, -f, lw=1.0,
                label=f"k = {k:,.0f} N/m: (max-min)/2 = {met['mount_a_force_amplitude_N']:.0f}"
                f" N, max-min = {met['mount_a_force_peak_to_peak_N']:.0f} N "
                f"(paper: {PAPER_AMPLITUDE[k]:.0f} N)")
        s = sol.samples()
        e = common.model(over).engine
        y_a, _ = mount_displacements(s["bounce_m"], s["roll_rad"], e.mounts.spacing)
        v_a, _ = mount_displacements(s["bounce_rate_m_s"], s["roll_rate_rad_s"],
                                     e.mounts.spacing)
        tag = f"k{k:.0f}"
        summary.update({
            f"{tag}_load_torque_Nm": met["load_torque_Nm"],
            f"{tag}_mount_a_mean_N": met["mount_a_force_mean_N"],
            f"{tag}_mount_a_paper_sign_min_N": float(np.min(-f)),
            f"{tag}_mount_a_paper_sign_max_N": float(np.max(-f)),
            f"{tag}_mount_a_half_ptp_N": met["mount_a_force_amplitude_N"],
            f"{tag}_mount_a_ptp_N": met["mount_a_force_peak_to_peak_N"],
            f"{tag}_mount_a_peak_abs_N": met["mount_a_force_peak_N"],
            f"{tag}_mount_a_order_2_N": met["mount_a_force_order_2"],
            f"{tag}_spring_part_ptp_N": float(np.ptp(-k * y_a)),
            f"{tag}_damper_part_ptp_N": float(np.ptp(-e.mounts.c * v_a)),
            f"{tag}_paper_amplitude_N": PAPER_AMPLITUDE[k],
            f"{tag}_roll_ptp_rad": 2 * met["roll_amplitude_rad"],
            f"{tag}_bounce_ptp_m": 2 * met["bounce_amplitude_m"],
        })
        # Half the damping: does a lower c give the paper's stiffness dependence?
        low_c = common.metrics(common.periodic(
            common.TARGET_RPM, {**(over or {}), "mounts.c": LOW_DAMPING}))
        summary[f"{tag}_c{LOW_DAMPING:.0f}_mount_a_ptp_N"] = low_c[
            "mount_a_force_peak_to_peak_N"]
    summary["ratio_half_ptp_750k_to_250k"] = (summary["k750000_mount_a_half_ptp_N"]
                                              / summary["k250000_mount_a_half_ptp_N"])
    summary[f"ratio_c{LOW_DAMPING:.0f}_ptp_750k_to_250k"] = (
        summary[f"k750000_c{LOW_DAMPING:.0f}_mount_a_ptp_N"]
        / summary[f"k250000_c{LOW_DAMPING:.0f}_mount_a_ptp_N"])
    summary["paper_ratio_750k_to_250k"] = PAPER_AMPLITUDE[750000.0] / PAPER_AMPLITUDE[250000.0]
    ax.set_xlim(*AXIS)
    ax.set_xlabel("crank rotation (rad)")
    ax.set_ylabel("mount A force on the block (N), + down (the paper's sign)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_ylim(-200, 400)
    ax.set_title("0.7 kg counterweights (the paper's)", fontsize=9)

    cw = counterweight_sweep(CW_QUICK if quick else CW_MASSES)
    for k, color in zip(STIFFNESSES, ("C0", "C1"), strict=True):
        d = cw[(cw["k_N_m"] == k) & cw["converged"]]
        ay.plot(d["counterweight_kg"], d["mount_a_half_ptp_N"], "-o", ms=3, color=color,
                label=f"k = {k:,.0f}: (max-min)/2")
        ay.plot(d["counterweight_kg"], d["mount_a_ptp_N"], "--s", ms=3, color=color,
                label=f"k = {k:,.0f}: max-min")
        ay.axhline(PAPER_AMPLITUDE[k], color=color, ls=":", lw=0.8)
        x = d["counterweight_kg"].to_numpy()
        for col, name in (("mount_a_half_ptp_N", "half_ptp"), ("mount_a_ptp_N", "ptp")):
            summary[f"cw_fit_{name}_k{k:.0f}_kg"] = _crossing(x, d[col].to_numpy(),
                                                              PAPER_AMPLITUDE[k])
    ay.set_xlabel("counterweight mass per piston (kg)")
    ay.set_ylabel("mount A force wave (N)")
    ay.set_title("sensitivity to the counterweight (dotted: paper's 271 / 460 N)", fontsize=9)
    ay.grid(alpha=0.3)
    ay.legend(fontsize=7)
    fig.suptitle("Fig. 11: mount A force, periodic steady state at 3000 r/min "
                 "(c = 2000 N s/m)", fontsize=10)
    cw.to_csv(outdir / f"{STEM}_counterweight.csv", index=False, float_format="%.8g")
    return {**common.save(fig, table, outdir, STEM), "summary": summary}


if __name__ == "__main__":
    common.cli(main, __doc__.splitlines()[0])
