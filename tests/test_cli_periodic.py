"""``mountopt periodic`` from the command line (in-process, click's CliRunner).

Checks the JSON and readable output, the ``--out`` table and ``--plot`` image, the
speed grid, the shooting method, the load-torque operating point, one-line errors for
bad values (exit 2) and for solves that do not converge (exit 1, no metrics).
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from cli_checks import one_line_error
from mountopt.cli import main

JSON_KEYS = {
    "converged", "load_torque_Nm", "mean_speed_rad_s", "speed_fluctuation",
    "roll_mean_rad", "roll_amplitude_rad", "bounce_mean_m", "bounce_amplitude_m",
    "mount_a_force_mean_N", "mount_a_force_amplitude_N", "transmitted_force_amplitude_N",
    "transmitted_force_rms_N",
}
OUT_COLUMNS = ["crank_angle_rad", "time_s", "crank_speed_rad_s", "roll_rad", "bounce_m",
               "mount_a_force_N", "mount_b_force_N"]
#: Metric amplitude -> the --out column it is (max - min)/2 of.
AMPLITUDE_COLUMNS = {
    "roll_amplitude_rad": "roll_rad", "bounce_amplitude_m": "bounce_m",
    "mount_a_force_amplitude_N": "mount_a_force_N",
    "mount_b_force_amplitude_N": "mount_b_force_N",
    "transmitted_force_amplitude_N": "transmitted_force_N",
}


def run(*args: str):
    try:  # click < 8.2 mixes stderr into the output unless told not to
        runner = CliRunner(mix_stderr=False)
    except TypeError:  # click >= 8.2: stdout and stderr always kept apart
        runner = CliRunner()
    return runner.invoke(main, ["periodic", *args])


def numeric_values(d: dict) -> dict:
    return {k: v for k, v in d.items()
            if isinstance(v, int | float) and not isinstance(v, bool)}


@pytest.fixture(scope="module")
def at_3000(tmp_path_factory):
    """One run at 3000 r/min writing JSON, the --out table and the --plot image."""
    d = tmp_path_factory.mktemp("periodic")
    out, plot = d / "cycle.csv", d / "cycle.png"
    result = run("--speed-rpm", "3000", "--json", "--out", str(out), "--plot", str(plot))
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout), pd.read_csv(out), plot


@pytest.mark.slow
def test_json_keys_and_units(at_3000):
    metrics, _, _ = at_3000
    assert JSON_KEYS <= set(metrics)
    assert metrics["converged"] is True
    # SI units and fractions: rad/s (not r/min), fluctuation as a fraction (not %).
    assert metrics["mean_speed_rad_s"] == pytest.approx(3000 * math.pi / 30, rel=1e-9)
    assert 0 < metrics["speed_fluctuation"] < 1
    assert 10 < metrics["load_torque_Nm"] < 100
    assert abs(metrics["roll_mean_rad"]) < 0.1 and metrics["bounce_amplitude_m"] < 0.01
    assert all(math.isfinite(v) for v in numeric_values(metrics).values())


@pytest.mark.slow
def test_out_table_and_amplitudes(at_3000):
    metrics, table, _ = at_3000
    assert set(OUT_COLUMNS) <= set(table.columns) and table.columns[0] == OUT_COLUMNS[0]
    assert set(AMPLITUDE_COLUMNS.values()) <= set(table.columns)
    theta = table["crank_angle_rad"].to_numpy()
    assert np.all(np.diff(theta) > 0) and 0 <= theta[0] and theta[-1] <= 4 * math.pi + 1e-12
    # Metric amplitudes are (max - min)/2 of the very samples written (CSV keeps ~17
    # significant digits: equal to rounding).
    for key, col in AMPLITUDE_COLUMNS.items():
        v = table[col].to_numpy()
        assert metrics[key] == pytest.approx((v.max() - v.min()) / 2, rel=1e-12), key
    speed = table["crank_speed_rad_s"].to_numpy()
    assert metrics["speed_fluctuation"] == pytest.approx(
        (speed.max() - speed.min()) / metrics["mean_speed_rad_s"], rel=1e-12)


@pytest.mark.slow
def test_plot_is_png(at_3000):
    _, _, plot = at_3000
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and plot.stat().st_size > 10000


@pytest.mark.slow
def test_load_torque_operating_point_readable():
    """--load-torque 35: the mean speed becomes the unknown. The load falls with speed
    (35.54 N m at 3000 r/min), so 35 N m runs a little faster than 3000 r/min."""
    result = run("--load-torque", "35")
    assert result.exit_code == 0, result.output
    # Rows "label  value unit" (units may contain spaces: "N m").
    rows = [re.match(r"^(.*?)\s{2,}(\S+) ", line) for line in result.stdout.splitlines()[1:]]
    lines = {m.group(1): m.group(2) for m in rows if m}
    assert float(lines["load torque"]) == pytest.approx(35.0)
    assert 3000 < float(lines["mean speed"]) < 3500


@pytest.mark.slow
def test_speed_list_prints_one_row_per_speed():
    result = run("--speed-rpm", "1000:5000:3")
    assert result.exit_code == 0, result.output
    rows = [line.split() for line in result.stdout.strip().splitlines()[1:]]
    assert len(rows) == 3
    assert [float(r[0]) for r in rows] == [1000.0, 3000.0, 5000.0]
    assert all(r[1] == "True" for r in rows)


@pytest.mark.slow
def test_shooting_method(tmp_path, at_3000):
    """The one shooting run (several seconds): same steady state, uniform samples.

    Shooting and collocation (120 intervals) agree to 6.4e-7 in the load torque
    (tests/test_periodic.py: collocation mesh error); 1e-5 is asserted here.
    """
    out = tmp_path / "shoot.csv"
    result = run("--speed-rpm", "3000", "--method", "shooting", "--json", "--out", str(out))
    assert result.exit_code == 0, result.output
    metrics = json.loads(result.stdout)
    assert metrics["method"] == "shooting" and metrics["converged"] is True
    collocation = at_3000[0]
    assert metrics["load_torque_Nm"] == pytest.approx(collocation["load_torque_Nm"], rel=1e-5)
    # Shooting's period is Newton-converged to 1e-8 relative; collocation's is exact.
    assert metrics["mean_speed_rad_s"] == pytest.approx(collocation["mean_speed_rad_s"],
                                                        rel=1e-8)
    # (max - min) over each method's own samples: the extremes fall between samples
    # (largest gaps 0.05 rad collocation, 0.009 rad shooting), measured 5.6e-4 apart.
    assert metrics["speed_fluctuation"] == pytest.approx(collocation["speed_fluctuation"],
                                                         rel=3e-3)
    theta = pd.read_csv(out)["crank_angle_rad"].to_numpy()
    assert theta.size == 720
    np.testing.assert_allclose(np.diff(theta), 4 * math.pi / 720, rtol=1e-9)


@pytest.mark.parametrize("value", ["-5", "abc", "5000:1000:3", "0", "nan", "1000:5000"])
def test_bad_speed_values_exit_2_one_line(value):
    result = run(f"--speed-rpm={value}")
    one_line_error(result, code=2)
    assert "--speed-rpm" in result.stderr
    assert result.stdout == ""


def test_speed_and_load_together_rejected():
    result = run("--speed-rpm", "3000", "--load-torque", "35")
    one_line_error(result, code=2)


@pytest.mark.slow
@pytest.mark.parametrize("as_json", [False, True])
def test_not_converged_exits_nonzero_without_metrics(as_json):
    """500 N m cannot be carried (test_periodic): exit 1, one error line, no numbers.

    A coarse mesh (--intervals 8) keeps the 50 failing Newton iterations cheap.
    """
    args = ["--load-torque", "500", "--intervals", "8"] + (["--json"] if as_json else [])
    result = run(*args)
    one_line_error(result, code=1)
    assert "did not converge" in result.stderr
    if as_json:
        data = json.loads(result.stdout)
        assert data["converged"] is False and data["message"]
        assert numeric_values(data) == {}
    else:
        assert result.stdout == ""
