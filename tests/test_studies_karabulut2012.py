"""The Karabulut (2012) figure studies run and write their files.

Every script in ``studies/karabulut2012`` is imported and its ``main(outdir, quick=True)``
run into a temporary directory; the PNG and CSV must appear and be readable. The
scripts share one cached start-up run and cached periodic solutions (their ``common``
module), so the whole file takes about 20-30 s of CPU. A few headline numbers are
checked loosely against the paper (docs/validation.md gives the comparison): the bands
are wide enough for solver settings, narrow enough to catch a broken model.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pandas as pd
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

STUDY_DIR = Path(__file__).resolve().parents[1] / "studies" / "karabulut2012"
STUDIES = (
    "fig07_speed_startup",
    "fig08_torque_power_fluctuation",
    "fig09_block_roll",
    "fig10_block_bounce",
    "fig11_mount_a_force",
    "fig12_mount_force_sum",
    "fig13_crank_inertia_torque",
    "fig14_bounce_vs_speed",
)


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"karabulut2012_{name}",
                                                  STUDY_DIR / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def modules():
    """The study scripts as modules, sharing this folder's ``common`` (restored after)."""
    saved = sys.modules.pop("common", None)  # another folder's ``common`` must not leak in
    sys.path.insert(0, str(STUDY_DIR))
    try:
        yield {name: _load(name) for name in (*STUDIES, "run_all")}
    finally:
        sys.path.remove(str(STUDY_DIR))
        sys.modules.pop("common", None)
        if saved is not None:
            sys.modules["common"] = saved


@pytest.fixture(scope="module")
def results(modules, tmp_path_factory):
    """Each study's ``main`` result, run once into one temporary directory."""
    out = tmp_path_factory.mktemp("karabulut2012")
    return out, {name: modules[name].main(out, quick=True) for name in STUDIES}


def _check_files(res: dict, outdir: Path) -> None:
    for kind, magic in (("png", b"\x89PNG"), ("csv", None)):
        path = Path(res[kind])
        assert path.parent == outdir and path.is_file() and path.stat().st_size > 0
        if magic:
            assert path.read_bytes()[:4] == magic
        else:
            table = pd.read_csv(path)
            assert len(table) > 0 and len(table.columns) >= 2


@pytest.mark.slow
@pytest.mark.parametrize("name", STUDIES)
def test_study_writes_png_and_csv(results, name):
    outdir, res = results
    _check_files(res[name], outdir)
    assert res[name]["summary"], "every study reports its numbers"


@pytest.mark.slow
def test_headline_numbers_near_the_paper(results):
    """Loose bands around the paper's numbers the model reproduces (validation.md)."""
    _, res = results
    s7, s9 = res["fig07_speed_startup"]["summary"], res["fig09_block_roll"]["summary"]
    s10, s13 = res["fig10_block_bounce"]["summary"], res["fig13_crank_inertia_torque"][
        "summary"]
    assert 0.035 < s7["periodic_3000_fluctuation"] < 0.05  # paper: about 4 %
    assert 30 < s7["load_torque_Nm"] < 40  # paper: 35 N m at about 3000 r/min
    assert -0.006 < s9["periodic_roll_mean_rad"] < -0.004  # paper: 0.005 rad backwards
    assert 0.001 < s9["periodic_roll_ptp_rad"] < 0.0015  # paper: 0.00125 rad
    assert 0.07e-3 < s10["periodic_bounce_ptp_m"] < 0.13e-3  # paper: about 0.1 mm
    assert s10["settled_after_revolution"] <= 6  # paper: within four revolutions
    assert 400 < s13["startup_peak_Nm"] < 550  # paper: about 480 N m
    assert -250 < s13["periodic_min_Nm"] < -150 and 250 < s13["periodic_max_Nm"] < 350


@pytest.mark.slow
def test_run_all_collects_summary(modules, results, tmp_path):
    out = modules["run_all"].main(tmp_path, quick=True)
    summary = pd.read_csv(out["csv"])
    assert set(summary["study"]) == set(STUDIES)
    assert (tmp_path / "formulations_3000rpm.csv").is_file()
    for name in STUDIES:
        assert (tmp_path / f"{name}.png").is_file() and (tmp_path / f"{name}.csv").is_file()
