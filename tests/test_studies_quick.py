"""The studies without tests of their own, in their quick modes, into a temporary
directory (never over the committed results): studies/mount_system_design (decoupling,
force and combined designs of the transverse four) and studies/convergence (the
collocation mesh study, degree 3)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pandas as pd
import pytest

STUDIES = Path(__file__).resolve().parents[1] / "studies"


def _load(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_mount_system_design_quick(tmp_path):
    run = _load(STUDIES / "mount_system_design" / "run.py", "study_mount_system_design")
    assert run.main(["--quick", "--out", str(tmp_path)]) == 0  # all four designs
    table = pd.read_csv(tmp_path / "designs.csv")
    assert list(table["design"]) == ["baseline", "decoupling", "force", "combined"]
    notes = json.loads((tmp_path / "runs.json").read_text())
    assert all(notes[k]["converged"] for k in ("decoupling", "force", "combined"))
    # the decoupled design's modes are inside the window, each own-direction share up
    base, dec = table.iloc[0], table.iloc[1]
    lo, hi = run.WINDOW
    for d in ("x", "y", "z", "rx", "ry", "rz"):
        assert lo - 1e-6 <= dec[f"f_{d}_Hz"] <= hi + 1e-6
    assert min(dec[f"ke_{d}_percent"] for d in ("x", "y", "z", "rx", "ry", "rz")) > min(
        base[f"ke_{d}_percent"] for d in ("x", "y", "z", "rx", "ry", "rz"))
    for k in ("baseline", "decoupling", "force", "combined"):
        assert (tmp_path / f"{k}.toml").is_file() and (tmp_path / f"{k}_modes.png").is_file()


@pytest.mark.slow
def test_convergence_quick(tmp_path, capsys):
    mesh = _load(STUDIES / "convergence" / "mesh_study.py", "study_mesh")
    assert mesh.main(["--quick", "--repeats", "1", "--out", str(tmp_path)]) == 0
    df = pd.read_csv(tmp_path / "mesh_study.csv")
    assert len(df) > 3 and (tmp_path / "mesh_study.png").is_file()
    assert "wrote" in capsys.readouterr().out
    sys.modules.pop("study_mesh", None)
