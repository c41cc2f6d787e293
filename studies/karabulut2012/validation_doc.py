"""docs/validation.md, rendered from its template and the figure studies' results.

    python studies/karabulut2012/validation_doc.py           # rewrite docs/validation.md
    python studies/karabulut2012/validation_doc.py --check   # exit 1 if it is stale

Every model number of docs/validation.md is a placeholder ``{{ expression : format }}``
in ``validation_template.md`` (this folder), filled from what
``studies/karabulut2012/run_all.py`` wrote to ``results/karabulut2012/``: each study's
summary (``summary.csv``, by study: ``fig07.load_torque_Nm``), the formulation
comparison (``forms.consistent.speed_fluctuation``), the readings table
(``readings_table``) and a few quantities derived here from the studies' CSV files
(``f.<name>``, see :func:`facts`). ``format`` is a Python format spec (``.3g``,
``.1f``, ``+.0%``); an empty one prints ``str(value)``. So the page changes only by
regenerating the results (``run_all.py``) and then this script;
tests/test_studies_karabulut2012.py checks both steps.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import common  # noqa: E402
import readings  # noqa: E402

from mountopt.description.engine import load_engine  # noqa: E402
from mountopt.model.modal import damping_ratios, natural_frequencies  # noqa: E402
from mountopt.model.params import Params, parameter_keys, parameter_values  # noqa: E402
from mountopt.solvers.periodic import collocation  # noqa: E402

TEMPLATE = HERE / "validation_template.md"
DOC = common.REPO / "docs" / "validation.md"
PLACEHOLDER = re.compile(r"\{\{(.+?)\}\}", re.S)
STUDY_ALIASES = {name.split("_")[0]: name for name in (
    "fig07_speed_startup", "fig08_torque_power_fluctuation", "fig09_block_roll",
    "fig10_block_bounce", "fig11_mount_a_force", "fig12_mount_force_sum",
    "fig13_crank_inertia_torque", "fig14_bounce_vs_speed")}


class Values(dict):
    """A dict whose keys are also attributes (``fig07.load_torque_Nm``)."""

    def __getattr__(self, key: str):
        try:
            return self[key]
        except KeyError:
            raise AttributeError(key) from None


def _value(text: str):
    if text in ("True", "False"):
        return text == "True"
    try:
        return float(text)
    except ValueError:
        return text


def summaries(results: Path) -> dict[str, Values]:
    """{study: {quantity: value}} from ``summary.csv``."""
    table = pd.read_csv(results / "summary.csv", dtype=str)
    out: dict[str, Values] = {}
    for study, quantity, value in table.itertuples(index=False):
        out.setdefault(study, Values())[quantity] = _value(value)
    return out


def facts(results: Path) -> Values:
    """Numbers the page quotes that are not in a study's summary: derived from the
    studies' CSV files, the engine and the mount-mode closed forms (SI units)."""
    f = Values()
    e = load_engine()
    f.n_intervals, f.degree = collocation.DEFAULT_INTERVALS, collocation.DEFAULT_DEGREE
    f.scheme = collocation.DEFAULT_SCHEME.capitalize()
    # Figure 8 sweep: ends, slopes, the speed a 35 N m load holds (linear interpolation
    # of the torque-speed curve, which is straight to 1e-3 between sweep points).
    t8 = pd.read_csv(results / "fig08_torque_power_fluctuation.csv")
    t8 = t8[t8["converged"]].sort_values("mean_speed_rad_s")
    grid = t8[~t8["paper_tick"]]
    w, q, pw = (grid[c].to_numpy() for c in ("mean_speed_rad_s", "load_torque_Nm",
                                              "power_kW"))
    fl = grid["speed_fluctuation_pct"].to_numpy()
    f.rpm_lo, f.rpm_hi = grid["speed_rpm"].iloc[0], grid["speed_rpm"].iloc[-1]
    f.torque_lo, f.torque_hi, f.power_lo, f.power_hi = q[0], q[-1], pw[0], pw[-1]
    f.fluct_lo, f.fluct_hi = fl[0], fl[-1]
    slopes = np.diff(q) / np.diff(w)
    f.speed_at_35 = float(np.interp(35.0, q[::-1], w[::-1]))
    # Slopes between the paper's first two and last two axis labels (233.6-505.9 rad/s).
    ticks = t8[t8["paper_tick"]]
    tw, tq, tp = (ticks[c].to_numpy() for c in ("mean_speed_rad_s", "load_torque_Nm",
                                                 "power_kW"))
    f.torque_slope_lo, f.torque_slope_hi = np.diff(tq)[[0, -1]] / np.diff(tw)[[0, -1]]
    f.power_slope_lo, f.power_slope_hi = np.diff(tp)[[0, -1]] / np.diff(tw)[[0, -1]]
    f.monotone = bool(t8["load_torque_Nm"].is_monotonic_decreasing
                      and t8["speed_fluctuation_pct"].is_monotonic_decreasing
                      and t8["power_kW"].is_monotonic_increasing)
    f.fluct_at_313 = float(ticks.loc[np.isclose(ticks["mean_speed_rad_s"], 313.5, atol=0.01),
                                     "speed_fluctuation_pct"].iloc[0])
    # Speed at which the load torque would reach zero, extrapolating the last slope.
    f.zero_load_rpm = (w[-1] + q[-1] / -slopes[-1]) * common.RPM
    # Mean-speed recovery time constant after a load step: I_CR / |dM_Q / domega|.
    slope_3000 = float(np.interp(common.LOAD_SPEED, 0.5 * (w[1:] + w[:-1]), slopes))
    f.recovery_s = e.masses.crank_flywheel_inertia / abs(slope_3000)
    f.slope_3000 = slope_3000
    # Block modes (paper formulation, crank held): frequency, damping, 2 % settling.
    keys = parameter_keys(e)
    P = Params(keys, parameter_values(e, keys))
    w_roll, w_bounce = natural_frequencies(P, "paper")
    z_roll, z_bounce = damping_ratios(P, "paper")
    f.roll_hz, f.bounce_hz = w_roll / (2 * np.pi), w_bounce / (2 * np.pi)
    f.roll_zeta, f.bounce_zeta = float(z_roll), float(z_bounce)
    f.roll_settle_s, f.bounce_settle_s = 4 / (f.roll_zeta * w_roll), 4 / (
        f.bounce_zeta * w_bounce)
    f.c_omega_2 = e.mounts.c * 2 * common.LOAD_SPEED  # damper at engine order 2, N s/m/s
    # Second-order inertia force on the block's mass line: x = F2 / (M (2 omega)^2) with
    # F2 = n m_p R lambda omega^2, M = m_e + n m_p.
    R, l, m_p = e.geometry.crank_radius, e.geometry.conrod_length, e.masses.reciprocating
    f.mass_line_m = 2 * m_p * R * (R / l) / (4 * (e.masses.block_mass + 2 * m_p))
    # Figure 14 sweeps.
    t14 = pd.read_csv(results / "fig14_bounce_vs_speed.csv")
    on = t14[(t14["case"] == "periodic, gas on") & t14["converged"]]
    off = t14[(t14["case"] == "periodic, gas off") & t14["converged"]]
    run = t14[t14["case"] == "run-up, zero load"]

    def at(d, rpm, col):
        return float(d.loc[np.isclose(d["speed_rpm"], rpm), col].iloc[0])

    f.on_900, f.on_1200, f.on_3000 = (at(on, r, "bounce_half_ptp_m") for r in
                                      (900, 1200, 3000))
    f.off_400, f.off_3000 = at(off, 400, "bounce_half_ptp_m"), at(off, 3000,
                                                                  "bounce_half_ptp_m")
    f.on_first_rpm = float(on["speed_rpm"].min())
    f.on_first_fluct = at(on, f.on_first_rpm, "speed_fluctuation")
    f.on_first_min_speed = at(on, f.on_first_rpm, "crank_speed_min_rad_s")
    f.on_load_min, f.on_load_max = on["load_torque_Nm"].min(), on["load_torque_Nm"].max()
    f.on_flipped_min, f.on_flipped_max = -on["bounce_max_m"].max(), -on["bounce_min_m"].min()
    f.run_rev1 = float(run.loc[run["revolution"] == 1, "bounce_half_ptp_m"].iloc[0])
    f.run_rev2 = float(run.loc[run["revolution"] == 2, "bounce_half_ptp_m"].iloc[0])
    f.run_rev2_rpm = float(run.loc[run["revolution"] == 2, "speed_rpm"].iloc[0])
    flat = on[on["speed_rpm"] >= 3000]["bounce_half_ptp_m"]
    f.on_flat_lo, f.on_flat_hi = flat.min(), flat.max()
    return f


def namespace(results: Path) -> dict:
    """Everything a placeholder may name."""
    s = summaries(results)
    forms = pd.read_csv(results / "formulations_3000rpm.csv").set_index("formulation")
    ns = {alias: s[name] for alias, name in STUDY_ALIASES.items()}
    ns["readings"] = s[readings.STEM]
    ns["forms"] = SimpleNamespace(**{k: Values(forms.loc[k].to_dict()) for k in forms.index})
    ns["f"] = facts(results)
    ns["readings_table"] = readings.markdown(pd.read_csv(results / f"{readings.STEM}.csv"))
    ns.update({"abs": abs, "min": min, "max": max, "round": round, "pi": np.pi,
               "below": below})
    return ns


def below(value: float, bound: float) -> str:
    """``"< bound"`` for a value that vanishes up to round-off; a value that does not
    is an error (the page's claim would be wrong)."""
    if not abs(value) < bound:
        raise ValueError(f"{value:g} is not below {bound:g}: the page says it vanishes")
    return f"< {bound:.0e}"


def render(template: str, ns: dict) -> str:
    """Replace every ``{{ expression : format }}`` of ``template``."""

    def one(m: re.Match) -> str:
        expr, _, fmt = m.group(1).rpartition(":") if ":" in m.group(1) else (
            m.group(1), "", "")
        try:
            value = eval(expr.strip(), {"__builtins__": {}}, ns)  # noqa: S307 (our file)
            return format(value, fmt.strip()) if fmt.strip() else str(value)
        except Exception as exc:
            raise ValueError(f"{TEMPLATE.name}: placeholder {m.group(0)!r}: {exc}") from exc

    return PLACEHOLDER.sub(one, template)


def build(results: Path = common.DEFAULT_OUT) -> str:
    return render(TEMPLATE.read_text(), namespace(results))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only compare, exit 1 if stale")
    ap.add_argument("--results", type=Path, default=common.DEFAULT_OUT)
    args = ap.parse_args(argv)
    text = build(args.results)
    if args.check:
        stale = DOC.read_text() != text
        print(f"{DOC}: {'stale' if stale else 'up to date'}")
        return int(stale)
    DOC.write_text(text)
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
