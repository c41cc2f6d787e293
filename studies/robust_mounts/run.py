"""Robust mounts: the README's optimum under production tolerances (issue 16, item 4).

The design of ``mountopt optimize`` (k and c of both mounts for the smallest F_A + F_B
amplitude at 3000 r/min, default constraints) under mount rates (stiffness and
damping) +-15 % and the block's mass +-3 %:

1. ``spread``: how far its transmitted force and static roll spread (Latin hypercube);
2. ``sobol``: which inputs matter (first- and total-order Sobol' indices);
3. ``robust``: the robust optimum over the corners of the tolerance box against the
   nominal optimum: worst cases side by side, and what the nominal one breaks.

Writes results/robust_mounts/ (tables, summary.json, plots). Run: ``python
studies/robust_mounts/run.py [--quick]`` (``--quick``: small samples, for the tests).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from mountopt.description.engine import load_engine
from mountopt.design import OptimizationSpec
from mountopt.runs.robust import parse_tolerance, resolve_tolerances
from mountopt.runs.robust.design import robust_design, scenarios
from mountopt.runs.robust.study import robustness

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "robust_mounts"
TOLERANCES = ("mounts.k=+-15%", "mounts.c=+-15%", "masses.block_mass=+-3%")
METRICS = ("transmitted_force_amplitude_N", "static_roll_rad")


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    base = load_engine()
    ts0 = resolve_tolerances(base, [parse_tolerance(t) for t in TOLERANCES])
    # 3. first, since 1 and 2 study its nominal optimum
    spec = OptimizationSpec(scenarios=scenarios(ts0, "corners"), follow=ts0.ties)
    cmp = robust_design(ts0.engine, spec)
    summary: dict = {"tolerances": list(TOLERANCES), "robust": cmp.to_dict()}
    if not cmp.nominal.converged:
        raise SystemExit("the nominal optimisation did not converge")
    optimum = ts0.engine.with_values(cmp.nominal.design)
    ts = resolve_tolerances(optimum, [parse_tolerance(t) for t in TOLERANCES])
    n_lhs, n_sobol = (32, 64) if args.quick else (512, 1024)
    with tempfile.TemporaryDirectory() as tmp:
        where = Path(tmp) if args.quick else out
        spread = robustness(ts, "lhs", n_lhs, out=where / "spread.csv", jobs=2)
        sobol = robustness(ts, "sobol", n_sobol, out=where / "sobol.csv", jobs=2)
    summary["spread"] = {m: spread.summary[m] for m in METRICS}
    summary["sobol"] = {m: sobol.sobol[m] for m in METRICS}
    summary["design"] = {"nominal": cmp.nominal.design,
                         "robust": cmp.robust.design if cmp.robust.converged else None}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    from mountopt.plotting.robust import plot_robustness

    plot_robustness(spread, list(METRICS), out / "spread.png")
    plot_robustness(sobol, list(METRICS), out / "sobol.png")
    for m in METRICS:
        s = spread.summary[m]
        print(f"{m}: nominal {s['nominal']:.5g}, mean {s['mean']:.5g}, std {s['std']:.3g}, "
              f"5-95 % {s['p5']:.5g}..{s['p95']:.5g}, worst {s['worst']:.5g}")
        for f, i in sobol.sobol[m].items():
            print(f"   {f}: S1 {i['S1']:.3f} +- {i['S1_conf']:.3f}, ST {i['ST']:.3f} +- "
                  f"{i['ST_conf']:.3f}")
    print(json.dumps(cmp.to_dict()["worst_case"], indent=1))
    print("nominal breaks:", cmp.violated_nominal)
    print(f"designs: nominal {cmp.nominal.design}, robust {cmp.robust.design}")
    print(f"wrote {out}")
    return summary


if __name__ == "__main__":
    main()
    sys.exit(0)
