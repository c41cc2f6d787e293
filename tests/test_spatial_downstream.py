"""The spatial model through every downstream command (issue 13, item 6): the same
commands as the planar model, no special cases outside the model."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from mountopt.cli import main

ENGINE = ["--engine", "inline4-transverse"]


def cli(*args: str):
    res = CliRunner().invoke(main, list(args))
    return res


@pytest.mark.slow
def test_periodic_json_has_the_spatial_metrics():
    res = cli("periodic", *ENGINE, "--speed-rpm", "3000", "--json", "--intervals", "30")
    assert res.exit_code == 0, res.output
    m = json.loads(res.output)
    for key in ("transmitted_force_vector_amplitude_N", "transmitted_moment_vector_amplitude_Nm",
                "mount_engine_force_vector_amplitude_N", "block_ry_amplitude_rad",
                "static_block_rx_rad", "free_moment_y_order_2"):
        assert np.isfinite(m[key]), key


@pytest.mark.slow
def test_sweep_orders_simulate_robust_and_optimize(tmp_path):
    res = cli("sweep", *ENGINE, "--vary", "mount.engine.k_w=2e5,3e5", "--speed-rpm", "3000",
              "--out", str(tmp_path / "s.csv"), "--no-progress")
    assert res.exit_code == 0, res.output
    table = pd.read_csv(tmp_path / "s.csv")
    assert table["converged"].all() and "mount_torque_rod_force_vector_amplitude_N" in table
    res = cli("orders", *ENGINE, "--speed-rpm", "2000,3000", "--quantity",
              "transmitted_force_z", "--intervals", "30", "--out", str(tmp_path / "o.csv"),
              "--no-progress")
    assert res.exit_code == 0, res.output
    assert "rz" in res.output or "rx" in res.output  # spatial mode names
    res = cli("simulate", *ENGINE, "--t-end", "0.3", "--out", str(tmp_path / "sim.csv"),
              "--no-progress")
    assert res.exit_code == 0, res.output
    sim = pd.read_csv(tmp_path / "sim.csv")
    assert {"block_rx_rad", "block_z_m", "crank_speed_rad_s"} <= set(sim.columns)
    res = cli("robust", *ENGINE, "--tolerance", "mount.*.k_w=+-10%", "--samples", "3",
              "--out", str(tmp_path / "r.csv"), "--no-progress", "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["samples"] == 3
    res = cli("optimize", *ENGINE, "--free", "mount.engine.k_w", "--intervals", "20",
              "--json")
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["converged"]
    assert data["objective_metrics"] == ["transmitted_force_vector_amplitude_N"]
    k = data["design"]["mount.engine.k_w"]
    lo, hi = data["bounds"]["mount.engine.k_w"]
    assert lo <= k <= hi


def test_orders_default_quantity_follows_the_model():
    """Without --quantity the order map shows the total transmitted force: the planar
    model's transmitted_force, a spatial engine's vertical component."""
    res = cli("orders", *ENGINE, "--speed-rpm", "3000", "--intervals", "20", "--no-progress")
    assert res.exit_code == 0, res.output
    assert res.output.startswith("order map of transmitted_force_z (N)")


def test_default_design_of_a_spatial_engine_is_every_mounts_vertical_rate_and_damper():
    """`optimize`/`pareto` without --free on a spatial engine: k and c stand for each
    mount's k_w and c_w (the planar default's meaning, one variable per mount)."""
    from mountopt.description.engine import load_engine
    from mountopt.design.design import resolve_free

    engine = load_engine("inline4-transverse")
    variables, _ = resolve_free(["k", "c", "flywheel"], engine, {})
    names = [m.name for m in engine.mount]
    assert [v.key for v in variables] == ([f"mount.{n}.k_w" for n in names]
                                          + [f"mount.{n}.c_w" for n in names]
                                          + ["masses.crank_flywheel_inertia"])


def test_periodic_at_several_speeds_tables_the_spatial_metrics():
    """The several-speeds table of a spatial engine: its own metrics (the force vector),
    not the planar model's roll and mount-A columns (before: exit 3, KeyError)."""
    res = CliRunner().invoke(main, ["periodic", "--engine", "inline4-transverse",
                                    "--speed-rpm", "2000,3000"])
    assert res.exit_code == 0, res.output
    head, *rows = res.output.strip().splitlines()
    assert "force vector amplitude [N]" in head and "roll" not in head
    single = json.loads(CliRunner().invoke(main, ["periodic", "--engine",
                                                  "inline4-transverse", "--json"]).output)
    value = float(rows[1].split()[-1])
    assert value == pytest.approx(single["transmitted_force_vector_amplitude_N"], rel=1e-4)
