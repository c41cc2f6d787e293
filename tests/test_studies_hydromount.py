"""The hydromount study runs and writes its files (quick mode: 24 intervals, a small
grid, at most 40 IPOPT iterations; about 6 s)."""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path

import pandas as pd
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

STUDY = Path(__file__).resolve().parents[1] / "studies" / "hydromount" / "run.py"


@pytest.mark.slow
def test_quick_run_tunes_the_hydromount_below_the_best_rubber_mount_at_idle(tmp_path):
    spec = importlib.util.spec_from_file_location("hydromount_run", STUDY)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
        res = module.main(tmp_path, quick=True)
    finally:
        sys.modules.pop(spec.name, None)
    summary = pd.read_csv(res["csv"])
    assert len(summary) == 9 and set(summary["design"]) == {
        "paper", "kelvin-voigt idle", "hydraulic idle"}
    idle = summary[summary["speed_rpm"] == 1000.0].set_index("design")["force_amplitude_N"]
    # the optimisers improve on the paper's mounts at idle, the tuned track on the best
    # spring and damper (74.6 N, 21.5 N, 18.6 N at this mesh)
    assert idle["hydraulic idle"] < idle["kelvin-voigt idle"] < 0.5 * idle["paper"]
    info = json.loads(Path(res["json"]).read_text())
    for design in ("kelvin-voigt idle", "hydraulic idle"):
        assert info[design]["converged"]
        assert all(c["satisfied"] for c in info[design]["constraints"])
    assert Path(res["png"]).read_bytes()[:4] == b"\x89PNG"
