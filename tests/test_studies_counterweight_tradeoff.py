"""studies/counterweight_tradeoff/run.py in its --quick form (6 counterweight values,
the paper engine at 3000 r/min, NLPs on 20 collocation intervals): files written, the
trade-off's shape, and the optimiser's optimum against the sweep and the theory."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

RUN = Path(__file__).resolve().parents[1] / "studies" / "counterweight_tradeoff" / "run.py"


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    spec = importlib.util.spec_from_file_location("counterweight_tradeoff_run", RUN)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.main(tmp_path_factory.mktemp("cw"), quick=True)


@pytest.mark.slow
def test_files_written(result):
    out = result["out_dir"]
    for name in ("sweep.csv", "sweep_paper.csv", "optima.csv", "summary.json",
                 "tradeoff.png"):
        assert (out / name).stat().st_size > 0, name


@pytest.mark.slow
def test_tradeoff_shape_and_optima(result):
    t = result["table"]
    assert t["converged"].all() and len(t) == 6
    # Vertical force falls and lateral force rises with the counterweight; at zero
    # counterweight there is no lateral force at all (paper formulation, h = 0).
    assert t["transmitted_force_amplitude_N"].is_monotonic_decreasing
    assert t["transmitted_lateral_force_amplitude_N"].is_monotonic_increasing
    assert t["transmitted_lateral_force_amplitude_N"].iloc[0] < 1e-6
    opt = result["optima"].set_index("criterion")
    assert opt["converged"].all()
    # Equal transmissibility in both directions: the vector RMS is smallest at half
    # balance (README; the 60-interval case is checked to 1e-5 kg against the periodic
    # solver in tests/test_lateral.py). On 20 intervals the metric differs by ~1e-4
    # relative, which moves a flat minimum by well under 1 % of m_p R.
    assert opt.loc["vector_rms", "balance_fraction"] == pytest.approx(0.5, abs=0.01)
    # The vertical-only second order pushes the peak-force optimum above it.
    assert 0.5 < opt.loc["vector_amplitude", "balance_fraction"] < 0.6
    # Both beat every grid point (the nearest are 40 % and 60 %: ~2 % worse; the 20- vs
    # 60-interval difference, ~1e-4, cannot reverse that).
    for crit, col in (("vector_rms", "transmitted_force_vector_rms_N"),
                      ("vector_amplitude", "transmitted_force_vector_amplitude_N")):
        assert opt.loc[crit, "value_N"] < t[col].min()
