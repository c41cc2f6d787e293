"""Run every Karabulut (2012) figure study and collect their numbers.

Writes each figure's PNG and CSV into OUTDIR (default results/karabulut2012), plus
``summary.csv`` (study, quantity, value: the numbers docs/validation.md quotes, and
each study's wall time) and the periodic 3000 r/min metrics of both model
formulations (``formulations_3000rpm.csv``). The start-up run and the periodic
solutions are computed once and shared between the studies.

    python studies/karabulut2012/run_all.py [OUTDIR] [--quick]
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import common  # noqa: E402

STUDIES = (
    "fig07_speed_startup",
    "fig08_torque_power_fluctuation",
    "fig09_block_roll",
    "fig10_block_bounce",
    "fig11_mount_a_force",
    "fig12_mount_force_sum",
    "fig13_crank_inertia_torque",
    "fig14_bounce_vs_speed",
    "readings",
)
#: Metrics compared between the two formulations at 3000 r/min.
FORMULATION_KEYS = (
    "load_torque_Nm", "speed_fluctuation", "roll_mean_rad", "roll_amplitude_rad",
    "bounce_mean_m", "bounce_amplitude_m", "mount_a_force_amplitude_N",
    "mount_a_force_peak_to_peak_N", "transmitted_force_mean_N",
    "transmitted_force_amplitude_N", "crank_torque_min_Nm", "crank_torque_max_Nm",
)


def load_study(name: str):
    """Import a study script as a module (its ``main`` is then callable)."""
    spec = importlib.util.spec_from_file_location(f"karabulut2012_{name}",
                                                  HERE / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def formulations(outdir: Path) -> pd.DataFrame:
    rows = []
    for form in ("paper", "consistent"):
        over = None if form == common.model().engine.model.formulation else {
            "model.formulation": form}
        met = common.metrics(common.periodic(common.TARGET_RPM, over))
        rows.append({"formulation": form, **{k: met[k] for k in FORMULATION_KEYS}})
    table = pd.DataFrame(rows)
    table.to_csv(outdir / "formulations_3000rpm.csv", index=False, float_format="%.8g")
    return table


def main(outdir=None, quick: bool = False) -> dict:
    outdir = common.out_dir(outdir)
    rows, files = [], {}
    for name in STUDIES:
        t0 = time.perf_counter()
        res = load_study(name).main(outdir, quick=quick)
        elapsed = time.perf_counter() - t0
        files[name] = res
        for key, value in res["summary"].items():
            rows.append({"study": name, "quantity": key, "value": value})
        rows.append({"study": name, "quantity": "elapsed_s", "value": elapsed})
        print(f"{name}: {elapsed:.1f} s -> {res['png'].name}, {res['csv'].name}")
    summary = pd.DataFrame(rows)
    summary.to_csv(outdir / "summary.csv", index=False)
    forms = formulations(outdir)
    return {"files": files, "summary": summary, "formulations": forms,
            "csv": outdir / "summary.csv"}


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("outdir", nargs="?", default=None)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    t0 = time.perf_counter()
    out = main(args.outdir, quick=args.quick)
    print(out["formulations"].T.to_string(header=False))
    print(f"wrote {out['csv']}; all done in {time.perf_counter() - t0:.1f} s")
