"""``studies/mount_sweeps/run.py`` runs (quick mode) and writes its tables and plots.

``main(tmp, quick=True)``: a 3 x 3 k x c grid and the paper design at 3000
and 1200 r/min, the two 3000 r/min single-objective optima and a 3-point
force / block-motion front at 1200 r/min, the NLPs on a 12-interval mesh. Checks the
files and the study's two findings: at 3000 r/min minimum force and minimum motion are
one design (k at the static-roll limit, c at the roll damping-ratio floor); at
1200 r/min the front is a real trade-off below the paper design. About 30-40 s.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pandas as pd
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

STUDY = Path(__file__).resolve().parents[1] / "studies" / "mount_sweeps" / "run.py"
F, B = "transmitted_force_amplitude_N", "top_displacement_amplitude_m"


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    spec = importlib.util.spec_from_file_location("mount_sweeps_run", STUDY)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path_factory.mktemp("mount_sweeps")
    return out, module.main(out, quick=True)


@pytest.mark.slow
def test_files_written(result):
    out, res = result
    for key in ("sweep_csv", "best_csv", "optima_csv", "pareto_csv", "summary_csv"):
        path = Path(res[key])
        assert path.parent == out and len(pd.read_csv(path)) > 0, key
    for path in [*res["sweep_png"], res["pareto_png"]]:
        assert Path(path).read_bytes()[:4] == b"\x89PNG", path
    sweep = pd.read_csv(res["sweep_csv"])
    assert len(sweep) == 2 * (3 * 3 + 1) and sweep["converged"].all()
    for col in ("mounts.k", "mounts.c", "speed_rpm", F, "mount_a_force_amplitude_N", B,
                "static_roll_rad", "feasible", "fluctuation_ok"):
        assert col in sweep.columns
    # the paper design satisfies the default constraints at both speeds
    paper = sweep[~sweep["grid"]]
    assert list(paper["mounts.k"]) == [250000.0] * 2 and list(paper["mounts.c"]) == [2000.0] * 2
    assert paper["feasible"].all() and paper["fluctuation_ok"].all()


@pytest.mark.slow
def test_findings(result):
    _, res = result
    s = res["summary"]
    # 3000 r/min: the two optima are one design, far below the paper's force
    assert s["opt3000_force_converged"] and s["opt3000_motion_converged"]
    assert s["opt3000_design_rel_diff"] < 1e-4
    assert 1.15e5 < s["opt3000_force_k"] < 1.3e5 and 280 < s["opt3000_force_c"] < 360
    assert s["opt3000_force_N"] < 0.3 * s["opt3000_baseline_force_N"]
    # 1200 r/min: a real trade-off, every point better than the paper design in both
    front = pd.read_csv(res["pareto_csv"])
    assert (front["pareto_rank"] == 0).all() and len(front) == 3
    assert s["front_force_max_N"] > 2.5 * s["front_force_min_N"]
    assert s["front_top_max_m"] > 1.005 * s["front_top_min_m"]
    assert s["front_force_max_N"] < s["front_baseline_force_N"]
    assert s["front_top_max_m"] < s["front_baseline_top_m"]
    assert 1.3e5 < s["front_k_min"] <= s["front_k_max"] < 1.45e5  # static-roll limit
