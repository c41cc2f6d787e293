"""studies/spatial_engines/run.py in its --quick form (30 collocation intervals, an
8-speed order map): files written, the reduction of the paper's engine, and the
balance shafts cancelling the rocking couples the planar model cannot see."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pandas as pd
import pytest

RUN = Path(__file__).resolve().parents[1] / "studies" / "spatial_engines" / "run.py"


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    spec = importlib.util.spec_from_file_location("spatial_engines_run", RUN)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    target = tmp_path_factory.mktemp("spatial")
    assert mod.main(["--quick", "--out", str(target)]) == 0
    return target


@pytest.mark.slow
def test_files_written(out):
    for name in ("reduction.csv", "rocking.csv", "inline4_modes_ke_percent.csv",
                 "inline4_periodic.csv", "inline4_orders.csv", "inline4_modes.json",
                 "inline4_modes.png", "inline4_orders.png"):
        assert (out / name).stat().st_size > 0, name


@pytest.mark.slow
def test_paper_engine_in_spatial_form_reduces_to_the_planar_model(out):
    # Same equations in the plane on the same mesh: rounding only (the planar and
    # spatial models evaluate them in different orders), far below the 1e-10 Newton
    # tolerance; out-of-plane motion is zero to rounding.
    red = pd.read_csv(out / "reduction.csv")
    in_plane = red[~red["quantity"].str.startswith("(out of plane)")]
    assert (in_plane["relative difference"] < 1e-9).all(), in_plane
    assert (red[red["quantity"].str.startswith("(out of plane)")]["spatial"].abs()
            < 1e-15).all()


@pytest.mark.slow
def test_balance_shafts_cancel_the_first_order_rocking_couple(out):
    rock = pd.read_csv(out / "rocking.csv").set_index("engine")
    assert rock["converged"].all()
    for layout in ("inline-2-180", "inline-3"):
        plain, shafts = rock.loc[layout], rock.loc[f"{layout} + balance shafts"]
        assert plain["free_moment_y_order_1"] > 100  # N m: a real rocking couple
        assert shafts["free_moment_y_order_1"] < 1e-3 * plain["free_moment_y_order_1"]
        assert shafts["block_ry_amplitude_rad"] < 0.2 * plain["block_ry_amplitude_rad"]
    # The paper's in-phase twin has no pitch couple at all.
    assert rock.loc["inline-2-360 (the paper's crank)", "free_moment_y_order_1"] < 2
