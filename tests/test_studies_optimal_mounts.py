"""The optimal-mounts study runs and writes its files (quick mode: one case, 30 intervals).

``studies/optimal_mounts/run.py`` is imported and ``main(tmp, quick=True)`` run: the
mounts-only case at 3000 r/min on a 30-interval mesh (about 10 s of CPU). The summary
CSV, the case's JSON and PNG must appear, and the numbers must be those of an optimum
(converged, the transmitted force well below the paper's design, the design inside
its bounds, the static-roll limit active as docs and README state).
"""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path

import pandas as pd
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

STUDY = Path(__file__).resolve().parents[1] / "studies" / "optimal_mounts" / "run.py"


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    spec = importlib.util.spec_from_file_location("optimal_mounts_run", STUDY)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    try:
        spec.loader.exec_module(module)
    finally:
        sys.modules.pop(spec.name, None)
    out = tmp_path_factory.mktemp("optimal_mounts")
    return out, module.main(out, quick=True)


@pytest.mark.slow
def test_quick_run_writes_summary_json_png(quick_run):
    out, res = quick_run
    summary = pd.read_csv(res["csv"])
    assert Path(res["csv"]).parent == out
    assert len(summary) == 1 and summary["case"].iloc[0] == "mounts_3000"
    row = summary.iloc[0]
    assert bool(row["converged"]) and row["n_intervals"] == 30
    for rpm in (1200, 2000, 3000, 4000):
        assert row[f"force_{rpm}_baseline_N"] > 0 and row[f"force_{rpm}_optimum_N"] > 0
    data = json.loads(Path(res["json"][0]).read_text())
    assert data["converged"] and set(data["design"]) == {"mounts.k", "mounts.c"}
    png = Path(res["png"][0])
    assert png.parent == out and png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_quick_run_is_an_improvement_at_the_limits(quick_run):
    _, res = quick_run
    row = pd.read_csv(res["csv"]).iloc[0]
    # Paper's design 120 N at 3000 r/min; the optimum is about 22 N (-81 %).
    assert 100 < row["force_3000_baseline_N"] < 140
    assert row["force_3000_change_pct"] < -60
    assert row["objective_optimum"] < 0.4 * row["objective_baseline"]
    assert 2e4 < row["k_N_per_m_optimum"] < 2.5e5 and 50 < row["c_Ns_per_m_optimum"] < 2000
    assert "static roll" in row["active_constraints"]
    # ... and it is the static roll at the design speed that sits on its 0.01 rad limit;
    # under the larger load torque at 1200 r/min the one-speed design exceeds it.
    assert abs(abs(row["static_roll_3000_optimum_rad"]) - 0.01) < 1e-4
    assert abs(row["static_roll_1200_optimum_rad"]) > 0.01
    assert not row["static_roll_limit_met_at_all_review_speeds"]
