"""The Karabulut (2012) figure studies run and write their files.

Every script in ``studies/karabulut2012`` is imported and its ``main(outdir, quick=True)``
run into a temporary directory; the PNG and CSV must appear and be readable. The
scripts share one cached start-up run and cached periodic solutions (their ``common``
module), so the whole file takes about 40-60 s of CPU. A few headline numbers are
checked loosely against the paper (docs/validation.md gives the comparison): the bands
are wide enough for solver settings, narrow enough to catch a broken model.

docs/validation.md is rendered from results/karabulut2012/ (``validation_doc.py``); two
tests tie it to the current model: the page equals the rendering of the committed
results, and the committed results equal what the studies compute now.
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
    "readings",
)
RESULTS = Path(__file__).resolve().parents[1] / "results" / "karabulut2012"
DOC = Path(__file__).resolve().parents[1] / "docs" / "validation.md"
#: Summary keys that ``--quick`` changes (fewer sweep points): not comparable with the
#: committed full run. Everything else must agree with it.
QUICK_DEPENDENT = {
    "fig08_torque_power_fluctuation": lambda k: k != "torque_at_313.50_rad_s_Nm",
    "fig11_mount_a_force": lambda k: k.startswith("cw_fit_"),
    "fig14_bounce_vs_speed": lambda k: k not in (
        "bounce_mode_Hz", "gas_on_half_ptp_3000_m", "gas_off_half_ptp_3000_m",
        "runup_max_m", "runup_min_m", "runup_half_ptp_above_1200_max_m"),
}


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
        yield {name: _load(name) for name in (*STUDIES, "run_all", "validation_doc")}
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


#: CVODES tolerances are tightened by this factor for the a-posteriori error estimate.
TIGHTEN = 100.0
#: An error estimate ``|q(tol) - q(tol / TIGHTEN)|`` is the run's own global error to
#: about 1 % (CVODES's error scales about linearly with its tolerance); another machine's
#: run (other rounding, so other steps) lies within that error of the true value too,
#: so two runs differ by at most about twice it; 3 leaves room for the estimate's error.
SAFETY = 3.0


@pytest.fixture(scope="module")
def tight_results(modules, results, tmp_path_factory):
    """Each study's ``main`` result again, with the start-up transients at CVODES
    tolerances TIGHTEN times tighter (the periodic solutions are shared, unchanged)."""
    common = sys.modules["common"]
    rtol, atol = common.TRANSIENT_TOLERANCES
    out = tmp_path_factory.mktemp("karabulut2012_tight")
    with common.transient_tolerances(rtol / TIGHTEN, atol / TIGHTEN):
        return {name: modules[name].main(out, quick=True) for name in STUDIES}


def transient_tolerance(now: float, tight: float) -> float:
    """The absolute tolerance for comparing ``now`` with a committed number: the
    periodic solver's (rel 1e-6, far above Newton's 1e-10; abs 1e-10 for round-off-level
    quantities), or the start-up transient's estimated global error (SAFETY times
    ``|now - tight|``) where the number comes from a transient."""
    return max(1e-6 * abs(now), 1e-10, SAFETY * abs(now - tight))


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


@pytest.mark.slow
def test_validation_doc_is_rendered_from_the_results(modules):
    """docs/validation.md is its template filled from results/karabulut2012/.

    Regenerate with ``python studies/karabulut2012/run_all.py`` and then
    ``python studies/karabulut2012/validation_doc.py``."""
    text = modules["validation_doc"].build(RESULTS)
    assert DOC.read_text() == text, (
        "docs/validation.md is stale: run studies/karabulut2012/validation_doc.py")


@pytest.mark.slow
def test_committed_results_are_the_current_models(results, tight_results):
    """Every summary number of results/karabulut2012/summary.csv that ``--quick`` does
    not change, recomputed now. Periodic numbers are compared at rel 1e-6 (Newton to
    1e-10; warm-start differences of the quick sweeps), round-off-level quantities
    (orders that vanish, ~1e-11 N) at abs 1e-10, and numbers read off the start-up
    transient at its own estimated global error (:func:`transient_tolerance`): CVODES
    takes other steps on other machines' rounding, within its error control, not
    within 1e-6. Any change of the model moves them by far more."""
    _, res = results
    committed = pd.read_csv(RESULTS / "summary.csv", dtype=str)
    checked = 0
    for name in STUDIES:
        skip = QUICK_DEPENDENT.get(name, lambda k: False)
        rows = committed[(committed["study"] == name) & (committed["quantity"] != "elapsed_s")]
        if name not in QUICK_DEPENDENT:  # quick sweeps have other points, other keys
            assert set(rows["quantity"]) == set(res[name]["summary"]), name
        for quantity, text in zip(rows["quantity"], rows["value"], strict=True):
            if skip(quantity) or quantity not in res[name]["summary"]:
                continue
            now = res[name]["summary"][quantity]
            if isinstance(now, bool) or text in ("True", "False"):
                assert str(now) == text, (name, quantity)
            else:
                tol = transient_tolerance(now, tight_results[name]["summary"][quantity])
                assert abs(now - float(text)) <= tol, (
                    f"{name}.{quantity}: committed {text}, now {now} (tolerance {tol:.3g}):"
                    " rerun run_all.py")
            checked += 1
    assert checked > 150  # 192 when written: the loop did compare


@pytest.mark.slow
def test_readings_comparison(results, tight_results, modules):
    """The eq (19) / (23) comparison (docs/validation.md, "Reading eqs (19) and (23)").

    Its first column is the model itself (the same numbers as the figure studies, which
    use the model's defaults), the other readings really are other equations, and the
    committed table is the one computed now."""
    import inspect

    from mountopt.model import paper

    _, res = results
    rd = modules["readings"]
    df = res["readings"]["table"].set_index("key")
    defaults = inspect.signature(paper.equations).parameters
    assert rd.VARIANTS[0][2] == (defaults["crank_inertia"].default,
                                 defaults["counterweight_speed"].default)
    s13, s7 = res["fig13_crank_inertia_torque"]["summary"], res["fig07_speed_startup"][
        "summary"]
    assert df.loc["crank_startup_peak", "model"] == s13["startup_peak_Nm"]
    assert df.loc["fluctuation", "model"] == 100 * s7["periodic_3000_fluctuation"]
    # The other reading of eq (19) moves the crank torque (I_CR phi'' ~ 10 N m) ...
    assert abs(df.loc["crank_startup_peak", "eq19_relative"]
               - df.loc["crank_startup_peak", "model"]) > 5
    # ... and that of eq (23) the mean bounce (B4's mean, ~ 3 N of 43 N).
    assert abs(df.loc["bounce_mean", "eq23_absolute"] / df.loc["bounce_mean", "model"]
               - 1) > 0.03
    committed = pd.read_csv(RESULTS / "readings.csv").set_index("key")
    tight = tight_results["readings"]["table"].set_index("key")
    for name, *_ in rd.VARIANTS:
        for key in df.index:
            now = float(df.loc[key, name])
            tol = transient_tolerance(now, float(tight.loc[key, name]))
            assert abs(now - committed.loc[key, name]) <= tol, (name, key, now, tol)
