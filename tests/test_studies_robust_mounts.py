"""studies/robust_mounts/run.py in its --quick form: summary written, the spreads and
indices in the shape the study's README argues."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

RUN = Path(__file__).resolve().parents[1] / "studies" / "robust_mounts" / "run.py"


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    spec = importlib.util.spec_from_file_location("robust_mounts_run", RUN)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path_factory.mktemp("robust")
    result = mod.main(["--quick", "--out", str(out)])
    result["out"] = out
    return result


@pytest.mark.slow
def test_files_and_findings(summary):
    out = summary["out"]
    for name in ("summary.json", "spread.png", "sobol.png"):
        assert (out / name).stat().st_size > 0
    force = summary["spread"]["transmitted_force_amplitude_N"]
    assert force["p5"] < force["nominal"] < force["p95"] <= force["worst"]
    assert force["worst"] < 40  # the design keeps most of its -80 % in every sample
    s_roll = summary["sobol"]["static_roll_rad"]
    assert s_roll["mounts.k"]["ST"] > 0.9 and s_roll["mounts.c"]["ST"] < 0.05
    robust = summary["robust"]
    assert robust["robust"]["converged"]
    assert robust["nominal_optimum_violates"]  # the nominal optimum sits on its limits
    k_nom = summary["design"]["nominal"]["mounts.k"]
    assert summary["design"]["robust"]["mounts.k"] == pytest.approx(k_nom / 0.85, rel=1e-3)
