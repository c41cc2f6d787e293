"""Order maps (``mountopt.runs.orders``, ``mountopt orders``).

The central check: a row of the order map (solved by continuation along the speed
list, warm-started from the previous speed) equals the order spectrum
(``metrics.order_spectrum``) of the periodic solution solved directly, from a cold
start, at that speed with the same solver.

Tolerance, from the Newton tolerance: both solves stop with the scaled residual
``||g||_inf <= tol = 1e-10`` (CollocationSolver's default). With the unknowns scaled
by their typical magnitudes (``variable_scale``), the scaled Jacobian's inverse has
``||J_s^-1||_inf ~ 3`` on this 24-interval mesh (8 on the default 60-interval mesh;
measured at 3000 r/min), so each solution is within ``||J_s^-1|| tol ~ 1e-9`` of the
exact discrete solution, relative to the typical size of each unknown, and the two
within twice that. The outputs (mount forces k y + c y', roll, bounce, top
displacements) are linear in the states with coefficients of order one in those
scales, and the order amplitudes are 2|c_n| <= 2 max|v - v*|, so the spectra agree to
a few 1e-9 of the signal's typical size; the largest order amplitude is of that size
(e.g. 117 N for the transmitted force at 3000 r/min). The test asks 1e-7 of the
largest order amplitude: 30x margin over the bound, while a wrong speed (1 r/min off
changes the spectra by 6e-5..6e-4 of their largest amplitude) or a different quantity
would fail by orders of magnitude. Measured: 4e-15..5e-14 (Newton converges
quadratically, so its last step leaves far less than tol).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.metrics import ORDERS, compute_metrics, order_spectrum
from mountopt.model import build_model
from mountopt.model.modal import natural_frequencies
from mountopt.model.params import Params
from mountopt.runs.orders import (
    LATERAL_QUANTITIES,
    QUANTITIES,
    block_modes,
    order_columns,
    order_map,
    order_row,
)
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

INTERVALS = 24  # a coarse mesh keeps the tests fast; the identity holds on any mesh
SPEEDS = [2500.0, 3000.0]
RTOL_MAP = 1e-7


@pytest.fixture(scope="module")
def model():
    return build_model(load_engine())


@pytest.fixture(scope="module")
def solver(model):
    return CollocationSolver(model, n_intervals=INTERVALS)


@pytest.fixture(scope="module")
def direct(solver):
    """Cold solve at 3000 r/min, no continuation."""
    return solver.solve(OperatingPoint.from_rpm(3000.0)).require_converged()


@pytest.fixture(scope="module")
def force_map(solver):
    sols: list = []
    table = order_map(solver, SPEEDS, "transmitted_force", solutions=sols)
    return table, sols


def _assert_same_spectrum(row_values, reference):
    scale = np.max(np.abs(reference))
    np.testing.assert_allclose(row_values, reference, rtol=RTOL_MAP, atol=RTOL_MAP * scale)


@pytest.mark.slow
def test_map_row_equals_spectrum_of_direct_solve(force_map, direct):
    table, sols = force_map
    assert list(table["speed_rpm"]) == SPEEDS and table["converged"].all()
    assert sols[-1].iterations < 10  # it was a warm start from 2500 r/min
    row = table.iloc[-1]
    values = direct.samples()["transmitted_force_N"].to_numpy()
    reference = order_spectrum(direct, values)
    _assert_same_spectrum(row[order_columns("transmitted_force")].to_numpy(float), reference)
    # Overall level: RMS and amplitude as compute_metrics defines them.
    m = compute_metrics(direct)
    for key in ("transmitted_force_rms_N", "transmitted_force_amplitude_N"):
        assert row[key] == pytest.approx(m[key], rel=RTOL_MAP)
    assert row["load_torque_Nm"] == pytest.approx(direct.load_torque, rel=RTOL_MAP)
    # The column names are the metric keys: the map row is the metrics' spectrum.
    for o in ORDERS:
        key = f"transmitted_force_order_{o:g}"
        assert row[key] == pytest.approx(m[key], rel=RTOL_MAP, abs=RTOL_MAP * reference.max())


@pytest.mark.parametrize("quantity", [q for q in QUANTITIES if q != "transmitted_force"
                                      and q not in LATERAL_QUANTITIES])
def test_every_quantity_row_is_its_spectrum(force_map, direct, quantity):
    """Same solutions, the other outputs: order_row is the order spectrum of the signal."""
    _, sols = force_map
    row = order_row(sols[-1], quantity)
    column = next(s.column for s in direct.signals if s.stem == quantity)
    values = direct.samples()[column].to_numpy()
    _assert_same_spectrum([row[c] for c in order_columns(quantity)],
                          order_spectrum(direct, values))


def test_roll_map_and_columns(solver, direct):
    table = order_map(solver, [3000.0], "roll")
    unit = QUANTITIES["roll"]
    assert list(table.columns) == ["speed_rpm", "converged", "load_torque_Nm",
                                   f"roll_rms_{unit}", f"roll_amplitude_{unit}",
                                   *order_columns("roll"), "message"]
    assert table.attrs["quantity"] == "roll" and table.attrs["unit"] == "rad"
    reference = order_spectrum(direct, direct.samples()["roll_rad"].to_numpy())
    _assert_same_spectrum(table[order_columns("roll")].to_numpy(float)[0], reference)


def test_unconverged_speed_is_an_empty_row(model):
    failing = CollocationSolver(model, n_intervals=INTERVALS, max_iter=1)
    table = order_map(failing, [3000.0], "bounce")
    row = table.iloc[0]
    assert not row["converged"] and "Newton" in row["message"]
    assert table.drop(columns=["speed_rpm", "converged", "message"]).isna().all(axis=None)


def test_bad_quantity():
    with pytest.raises(ValueError, match="quantity = 'torque'"):
        order_map(None, [3000.0], "torque")


def test_block_modes_named_and_equal_to_natural_frequencies(model):
    modes = dict(block_modes(model))
    e = load_engine()
    k, D = e.mounts.k, e.mounts.spacing
    # Equal mounts: roll and bounce decouple.
    roll = np.sqrt(2 * k * (D / 2) ** 2 / e.masses.block_roll_inertia) / (2 * np.pi)
    bounce = np.sqrt(2 * k / (e.masses.block_mass + 2 * e.masses.reciprocating)) / (2 * np.pi)
    assert modes["roll"] == pytest.approx(roll, rel=1e-12)
    assert modes["bounce"] == pytest.approx(bounce, rel=1e-12)
    coupled = build_model(load_engine(overrides={"mounts.k_b": 4e5}))
    P = Params(coupled.param_keys, coupled.p0)
    hz = [f for _, f in block_modes(coupled)]
    np.testing.assert_allclose(hz, natural_frequencies(P, "paper") / (2 * np.pi), rtol=1e-12)
    assert sorted(n for n, _ in block_modes(coupled)) == ["bounce", "roll"]


def _run(*args):
    try:  # click < 8.2 mixes stderr into the output unless told not to
        runner = CliRunner(mix_stderr=False)
    except TypeError:
        runner = CliRunner()
    return runner.invoke(main, ["orders", *args])


@pytest.mark.slow
def test_cli_writes_csv_and_png(tmp_path, direct):
    out, png = tmp_path / "orders.csv", tmp_path / "waterfall.png"
    result = _run("--speed-rpm", "1000:3000:3", "--intervals", str(INTERVALS),
                  "--out", str(out), "--plot", str(png))
    assert result.exit_code == 0, result.output
    assert "roll 8.717 Hz" in result.stdout and "bounce 12.88 Hz" in result.stdout
    table = pd.read_csv(out)
    assert list(table["speed_rpm"]) == [1000.0, 2000.0, 3000.0]
    assert table["converged"].all()
    reference = order_spectrum(direct, direct.samples()["transmitted_force_N"].to_numpy())
    _assert_same_spectrum(table[order_columns("transmitted_force")].to_numpy(float)[-1],
                          reference)
    assert png.stat().st_size > 20_000 and png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_cli_unconverged_speed_exit_1_after_writing(tmp_path):
    out = tmp_path / "orders.csv"
    result = _run("--speed-rpm", "30,3000", "--intervals", str(INTERVALS), "--quantity",
                  "mount_a_force", "--out", str(out))
    assert result.exit_code == 1, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mountopt: error: 1 of 2 speeds")
    table = pd.read_csv(out)
    assert list(table["converged"]) == [False, True]
    assert table.iloc[0].drop(["speed_rpm", "converged", "message"]).isna().all()
    assert table["mount_a_force_order_1"].notna().iloc[1]


def test_cli_bad_speed_exit_2():
    result = _run("--speed-rpm", "3000:1000:3")
    assert result.exit_code == 2
    assert result.stderr.strip().startswith("mountopt: error: --speed-rpm")
