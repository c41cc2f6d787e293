"""Reading the paper's eqs (19) and (23): both readings against every number it reports.

The text extraction garbled two terms of the paper formulation (docs/model.md):

* eq (19), the crank's inertia, printed ``u=  u``: ``I_CR (theta'' + phi'')`` (the
  crank's absolute acceleration, theta being measured from the block; the model's
  reading) or ``I_CR theta''``;
* eq (23), the counterweights' centrifugal force ``m_u omega^2 R_u``, omega undefined
  in the surviving nomenclature: ``theta'`` (the model's reading) or ``theta' + phi'``.

Each of the four combinations is run through the paper's numbers: the periodic steady
state at 3000 r/min (k = 250 000 and 750 000 N/m) and the start-up run of Figures 7, 9,
10 and 13, computed exactly as the figure studies compute them (``common``). Writes
``readings.csv`` (one row per paper number, one column per reading) and
``readings.png`` (the crank inertia torque, the quantity the readings move most);
docs/validation.md prints the table ("Reading eqs (19) and (23)").

    python studies/karabulut2012/readings.py [OUTDIR] [--quick]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402
from fig10_block_bounce import INSET as BOUNCE_INSET  # noqa: E402
from fig10_block_bounce import envelope_deviation  # noqa: E402

STEM = "readings"
#: (column, label, (crank_inertia, counterweight_speed)); the first is the model's.
VARIANTS = (
    ("model", "eq 19 absolute, eq 23 relative (the model)", ("absolute", "relative")),
    ("eq19_relative", "eq 19 relative", ("relative", "relative")),
    ("eq23_absolute", "eq 23 absolute", ("absolute", "absolute")),
    ("both_other", "both other", ("relative", "absolute")),
)
K_STIFF = 750000.0  # N/m, the paper's second mount stiffness (Figure 11)
#: The paper's numbers: (key, what the paper reports, paper value, unit). The values are
#: the paper's as printed (READING_THE_PAPER.md), in the paper's signs; two are not
#: numbers: ``POSITIVE`` (the paper says "greater than zero") and ``SMALL`` (the paper
#: says the transient has ended: the smaller value is the nearer).
POSITIVE, SMALL = "> 0", "small"
ROWS = (
    ("fluctuation", "speed fluctuation at 3000 r/min, (max - min) / mean", 4.0, "%"),
    ("load_torque", "load torque holding about 3000 r/min", 35.0, "N m"),
    ("roll_mean", "roll under load (backwards)", -5.0, "mrad"),
    ("roll_ptp", "roll oscillation (peak-to-peak)", 1.25, "mrad"),
    ("startup_top_swing", "start-up roll swing at the cylinder top (0.3 m)", 18.0, "mm"),
    ("bounce_ptp", "bounce oscillation (peak-to-peak)", 0.1, "mm"),
    ("bounce_mean", "mean bounce, paper's sign (y_c down)", -0.1, "mm"),
    ("startup_bounce_ptp", "start-up bounce swing (first two revolutions)", 0.35, "mm"),
    ("settled", "bounce transient after four revolutions: revolution 5's envelope off "
     "the steady range", SMALL, "%"),
    ("force_sum_mean", "mean F_A + F_B, paper's sign (down)", POSITIVE, "N"),
    ("mount_a_half_250k", "mount A wave at k = 250 000, (max - min) / 2", 271.0, "N"),
    ("mount_a_ptp_250k", "mount A wave at k = 250 000, max - min", 271.0, "N"),
    ("mount_a_half_750k", "mount A wave at k = 750 000, (max - min) / 2", 460.0, "N"),
    ("mount_a_ptp_750k", "mount A wave at k = 750 000, max - min", 460.0, "N"),
    ("crank_startup_peak", "crank inertia torque I_CR (theta''+phi''), start-up peak",
     480.0, "N m"),
    ("crank_min", "crank inertia torque I_CR (theta''+phi''), steady min", -200.0, "N m"),
    ("crank_max", "crank inertia torque I_CR (theta''+phi''), steady max", 300.0, "N m"),
    ("crank_max_over_load", "steady peak over the load (\"nine times\")", 9.0, "-"),
    ("crank_rel_startup_peak", "I_CR theta'' (relative), start-up peak", 480.0, "N m"),
    ("crank_rel_min", "I_CR theta'' (relative), steady min", -200.0, "N m"),
    ("crank_rel_max", "I_CR theta'' (relative), steady max", 300.0, "N m"),
)


def numbers(reading) -> dict[str, float]:
    """The ROWS quantities of one reading, in the units of ROWS and the paper's signs."""
    sol = common.periodic(common.TARGET_RPM, reading=reading)
    stiff = common.periodic(common.TARGET_RPM, {"mounts.k": K_STIFF}, reading=reading)
    met, met_k = common.metrics(sol), common.metrics(stiff)
    run = common.startup_run(reading=reading)
    tb = run.table
    i_cr = common.model(reading=reading).engine.masses.crank_flywheel_inertia
    h = common.model(reading=reading).engine.geometry.cylinder_top_height
    start = tb[tb["time_s"] <= run.load_at_s]
    first = tb[tb["crank_angle_rad"] <= 4 * np.pi]
    steady = run.steady(BOUNCE_INSET)
    s = sol.samples()
    rel = i_cr * s["theta_ddot"].to_numpy()  # I_CR theta'' over the periodic cycle
    return {
        "fluctuation": 100 * met["speed_fluctuation"],
        "load_torque": met["load_torque_Nm"],
        "roll_mean": 1e3 * met["roll_mean_rad"],
        "roll_ptp": 2e3 * met["roll_amplitude_rad"],
        "startup_top_swing": 1e3 * h * float(np.ptp(start["roll_rad"])),
        "bounce_ptp": 2e3 * met["bounce_amplitude_m"],
        "bounce_mean": -1e3 * met["bounce_mean_m"],  # y_c = -y
        "startup_bounce_ptp": 1e3 * float(np.ptp(first["bounce_m"])),
        "settled": 100 * float(envelope_deviation(
            tb, "bounce_m", float(steady["bounce_m"].min()),
            float(steady["bounce_m"].max()))[4]),
        "force_sum_mean": -met["transmitted_force_mean_N"],  # the paper's F along y_c
        "mount_a_half_250k": met["mount_a_force_amplitude_N"],
        "mount_a_ptp_250k": met["mount_a_force_peak_to_peak_N"],
        "mount_a_half_750k": met_k["mount_a_force_amplitude_N"],
        "mount_a_ptp_750k": met_k["mount_a_force_peak_to_peak_N"],
        "crank_startup_peak": float(start["crank_inertia_torque_Nm"].max()),
        "crank_min": met["crank_torque_min_Nm"],
        "crank_max": met["crank_torque_max_Nm"],
        "crank_max_over_load": met["crank_torque_max_Nm"] / met["load_torque_Nm"],
        "crank_rel_startup_peak": float((i_cr * start["theta_ddot"]).max()),
        "crank_rel_min": float(rel.min()),
        "crank_rel_max": float(rel.max()),
    }


def _closer(a: float, b: float, paper: float | str) -> str:
    """Which of two readings' values (the model's ``a``, the other ``b``) is nearer the
    paper's: "model", "other" or "equal" (within 0.5 % of the paper's value, or of the
    larger value for SMALL, of each other; for POSITIVE: both positive)."""
    if paper == POSITIVE:
        return "equal" if (a > 0) == (b > 0) else ("model" if a > 0 else "other")
    if paper == SMALL:
        da, db, scale = abs(a), abs(b), max(abs(a), abs(b))
    else:
        da, db, scale = abs(a - paper), abs(b - paper), abs(paper)
    if abs(da - db) <= 0.005 * scale:
        return "equal"
    return "model" if da < db else "other"


def table() -> pd.DataFrame:
    """One row per paper number: the paper's value and each reading's."""
    cols = {name: numbers(reading) for name, _, reading in VARIANTS}
    rows = []
    for key, label, paper, unit in ROWS:
        row = {"key": key, "paper_reports": label, "paper": paper, "unit": unit,
               **{name: cols[name][key] for name, *_ in VARIANTS}}
        row["closer_eq19"] = _closer(row["model"], row["eq19_relative"], paper)
        row["closer_eq23"] = _closer(row["model"], row["eq23_absolute"], paper)
        rows.append(row)
    return pd.DataFrame(rows)


def _cell(value: float, paper: float | str) -> str:
    text = f"{value:.3g}"
    if not isinstance(paper, str):
        text += f" ({100 * (value - paper) / abs(paper):+.0f} %)"
    return text


def markdown(df: pd.DataFrame) -> str:
    """The comparison as a markdown table (docs/validation.md)."""
    heads = [label for _, label, _ in VARIANTS]
    lines = ["| paper reports | paper | unit | " + " | ".join(heads)
             + " | nearer the paper: eq 19 | eq 23 |",
             "|---|---|---|" + "---|" * (len(heads) + 2)]
    for _, r in df.iterrows():
        paper = r["paper"] if r["paper"] in (POSITIVE, SMALL) else float(r["paper"])
        cells = [_cell(float(r[name]), paper) for name, *_ in VARIANTS]
        p = paper if isinstance(paper, str) else f"{paper:g}"
        lines.append(f"| {r['paper_reports']} | {p} | {r['unit']} | " + " | ".join(cells)
                     + f" | {r['closer_eq19']} | {r['closer_eq23']} |")
    return "\n".join(lines)


def main(outdir=None, quick: bool = False) -> dict:
    """Run the comparison; ``quick`` has no effect (four start-up runs, eight solves)."""
    outdir = common.out_dir(outdir)
    df = table()
    fig, (ax, ay) = common.figure(1, 2, size=(12, 4.8))
    for _, label, reading in VARIANTS[:2]:
        sol = common.periodic(common.TARGET_RPM, reading=reading)
        s = sol.samples()
        th = s["crank_angle_rad"].to_numpy()
        ax.plot(th, s["crank_inertia_torque_Nm"], lw=1.0, label=f"{label}: I_CR (th''+phi'')")
        run = common.startup_run(reading=reading)
        tb = run.table[run.table["crank_angle_rad"] <= 2 * np.pi]
        ay.plot(tb["crank_angle_rad"], tb["crank_inertia_torque_Nm"], lw=1.0, label=label)
    for v in (-200.0, 300.0):
        ax.axhline(v, color="0.5", ls=":", lw=0.8)
    ay.axhline(480.0, color="0.5", ls=":", lw=0.8)
    ax.set_xlabel("crank angle (rad)")
    ax.set_ylabel("crank inertia torque (N m)")
    ax.set_title("periodic 3000 r/min (dotted: the paper's -200 / 300 N m)", fontsize=9)
    ay.set_xlabel("crank rotation (rad)")
    ay.set_title("start-up, first revolution (dotted: the paper's 480 N m)", fontsize=9)
    for a in (ax, ay):
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("Readings of eq (19): I_CR on the absolute or the relative crank "
                 "acceleration", fontsize=10)
    summary = {f"{r['key']}_{name}": float(r[name]) for _, r in df.iterrows()
               for name, *_ in VARIANTS}
    return {**common.save(fig, df, outdir, STEM), "summary": summary, "table": df}


if __name__ == "__main__":
    res = common.cli(main, __doc__.splitlines()[0])
    print(markdown(res["table"]))
