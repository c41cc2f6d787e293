"""``mountopt engine show|export|keys`` and ``mountopt simulate`` from the command line.

Also checks that the built-in engine holds the paper's Table 2 values, both against
hard-coded numbers and (when present) the project's machine-readable copy of Table 2.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from cli_checks import one_line_error
from mountopt.cli import main
from mountopt.description.engine import engine_to_toml, field_info, load_engine, parse_assignment
from mountopt.description.schema import meaning_of
from mountopt.model.pressure import gas_coefficients

TABLE2_FILE = Path("/work/shared/data/karabulut2012_table2_parameters.toml")

#: Karabulut 2012, Table 2 (and the text for the load torque), in SI units.
TABLE2 = {
    "mounts.k": 250000.0,
    "mounts.c": 2000.0,
    "mounts.spacing": 0.24,
    "geometry.crank_radius": 0.034,
    "geometry.conrod_length": 0.118,
    "geometry.bore": 0.086,
    "geometry.crank_pin_angle": 2 * math.pi,
    "geometry.firing_interval": 2 * math.pi,
    "masses.reciprocating": 0.7,
    "masses.conrod_inertia": 0.002,
    "masses.crank_flywheel_inertia": 0.08,
    "masses.block_roll_inertia": 2.4,
    "masses.block_mass": 75.0,
    "counterweights.mass": 0.7,
    "counterweights.radius": 0.034,
    "friction.piston_hydrodynamic": 2.5,
    "friction.piston_dry_coefficient": 0.05,
    "friction.ring_dry_force": 55.0,
    "friction.main_bearings": 0.01,
    "friction.big_end_bearing": 0.0025,
    "operation.crankcase_pressure": 101325.0,
    "operation.startup_moment": 50.0,
    "operation.paper_time_step": 1 / 5000,
    "operation.paper_load_torque": 35.0,
}

SIM_COLUMNS = ["time_s", "crank_angle_rad", "crank_speed_rad_s", "roll_rad", "bounce_m",
               "mount_a_force_N", "mount_b_force_N", "crank_inertia_torque_Nm"]


def run_cli(*args: str):
    return CliRunner().invoke(main, list(args))


def ok(result) -> str:
    assert result.exit_code == 0, (result.exit_code, result.output, result.exception)
    return result.stdout


# -- the built-in engine is the paper's ----------------------------------------------
@pytest.mark.parametrize("key", list(TABLE2))
def test_builtin_engine_matches_table2(key):
    assert load_engine().get(key) == pytest.approx(TABLE2[key], rel=1e-12)


def test_builtin_engine_matches_shared_table2_file():
    if not TABLE2_FILE.is_file():
        pytest.skip(f"{TABLE2_FILE} not available")
    table = tomllib.loads(TABLE2_FILE.read_text())
    engine = load_engine()
    checked = 0
    for section, body in table.items():
        for name, value in body.items():
            assert engine.get(f"{section}.{name}") == value, f"{section}.{name}"
            checked += 1
    assert checked >= 20


def test_builtin_gas_coefficients_match_shared_table1_file():
    path = TABLE2_FILE.with_name("karabulut2012_table1_gas_pressure_fourier.csv")
    if not path.is_file():
        pytest.skip(f"{path} not available")
    table = pd.read_csv(path)
    a, b = gas_coefficients(load_engine())
    np.testing.assert_allclose(a, table["A_k"].to_numpy() * 1e3, rtol=1e-12)
    np.testing.assert_allclose(b, table["B_k"].to_numpy()[1:] * 1e3, rtol=1e-12)


# -- engine show / keys / export -----------------------------------------------------
def test_show_prints_loadable_toml():
    text = ok(run_cli("engine", "show"))
    data = tomllib.loads(text)
    assert data["mounts"]["k"] == 250000.0
    assert data["engine"]["name"] == "karabulut2012"
    assert set(data["gas"]) == {"unit", "a", "b"}  # coefficients inlined


def test_set_changes_the_value_shown():
    text = ok(run_cli("engine", "show", "--set", "mounts.k=5e5",
                      "--set", "masses.crank_flywheel_inertia=0.12",
                      "--set", "model.formulation=consistent"))
    data = tomllib.loads(text)
    assert data["mounts"]["k"] == 5e5
    assert data["masses"]["crank_flywheel_inertia"] == 0.12
    assert data["model"]["formulation"] == "consistent"
    assert data["mounts"]["c"] == 2000.0  # untouched values stay


def test_set_last_assignment_wins():
    text = ok(run_cli("engine", "show", "--set", "mounts.k=1e5", "--set", "mounts.k=2e5"))
    assert tomllib.loads(text)["mounts"]["k"] == 2e5


def test_set_applies_dependent_values_together():
    text = ok(run_cli("engine", "show", "--set", "geometry.crank_radius=0.2",
                      "--set", "geometry.conrod_length=0.5"))
    assert tomllib.loads(text)["geometry"]["crank_radius"] == 0.2


def key_rows(text: str) -> list[list[str]]:
    """The rows of ``mountopt engine keys``: ``key = value  # unit  allowed  meaning``
    (the comment's columns two or more spaces apart), after the header comment."""
    lines = text.splitlines()
    assert re.split(r"\s{2,}", lines[0]) == ["# key = value", "# unit", "allowed", "meaning"]
    rows = []
    for line in lines[1:]:
        key, rest = line.split(" = ", 1)
        value, comment = rest.rsplit("  # ", 1)
        rows.append([key, value.rstrip(), *re.split(r"\s{2,}", comment, maxsplit=2)])
    return rows


def test_keys_lists_every_key_once_with_its_value():
    rows = key_rows(ok(run_cli("engine", "keys", "--set", "mounts.k=3e5")))
    pairs = {r[0]: r[1] for r in rows}
    assert len(pairs) == len(rows) and all(len(r) == 5 for r in rows)
    engine = load_engine()
    expected = [f"{s}.{n}" for s, body in engine.to_dict().items() for n in body]
    assert list(pairs) == expected
    assert pairs["mounts.k"] == "300000.0"
    assert pairs["mounts.k_b"] == "(unset)"
    assert pairs["model.formulation"] == '"paper"'
    assert pairs["model.lateral"] == "false"
    for key in engine.numeric_keys():
        assert float(pairs[key]) == engine.get(key) or key == "mounts.k"
    # unit, range and meaning are the schema's
    by_key = {r[0]: r for r in rows}
    assert by_key["mounts.k"][2:] == ["N/m", "> 0 and <= 1e+12", meaning_of(
        field_info("mounts.k"))]
    assert by_key["operation.speed_rpm"][2] == "r/min"
    assert by_key["model.formulation"][2:4] == ["-", "-"]


def test_keys_values_are_accepted_back_by_set():
    """Every listed value, fed to --set unchanged, reproduces the same engine."""
    sets = []
    for key, value, *_ in key_rows(ok(run_cli("engine", "keys"))):
        if value != "(unset)":
            sets += ["--set", f"{key}={value}"]
    assert ok(run_cli("engine", "show", *sets)) == ok(run_cli("engine", "show"))


def _assert_same_engine(a, b):
    assert a.numeric_keys() == b.numeric_keys()
    for key in a.numeric_keys():
        assert b.get(key) == a.get(key), key  # exact: floats are written as repr
    for key in ("model.formulation", "model.side_force_iterations", "model.lateral",
                "gas.unit", "engine.name", "engine.citation"):
        assert b.get(key) == a.get(key), key
    for x, y in zip(gas_coefficients(a), gas_coefficients(b), strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("sets", [
    [],
    ["mounts.k_b=4e5", "mounts.c_b=1500", "counterweights.mass=0.35",
     "masses.crank_flywheel_inertia=0.123456789012345", "model.formulation=consistent",
     "model.side_force_iterations=5", "gas.unit=bar"],
], ids=["builtin", "overridden"])
def test_export_load_round_trip(tmp_path, sets):
    out = tmp_path / "exported.toml"
    args = [x for s in sets for x in ("--set", s)]
    ok(run_cli("engine", "export", "--out", str(out), *args))
    original = load_engine(None, dict(parse_assignment(s) for s in sets))
    reloaded = load_engine(out)
    _assert_same_engine(original, reloaded)
    if sets:
        assert reloaded.mounts.k_b == 4e5 and reloaded.gas.unit == "bar"
    # exporting the reloaded engine again gives the same text
    assert engine_to_toml(reloaded) == out.read_text()


def test_export_inline_gas_engine_elsewhere_round_trips(tmp_path):
    """An exported file needs no gas CSV: it loads from any directory."""
    out = tmp_path / "sub" / "e.toml"
    out.parent.mkdir()
    ok(run_cli("engine", "export", "--out", str(out)))
    moved = tmp_path / "moved.toml"
    moved.write_text(out.read_text())
    _assert_same_engine(load_engine(), load_engine(moved))


def test_export_of_a_file_engine_with_set(tmp_path):
    first, second = tmp_path / "a.toml", tmp_path / "b.toml"
    ok(run_cli("engine", "export", "--out", str(first)))
    ok(run_cli("engine", "export", "--engine", str(first), "--set", "mounts.c=2500",
               "--out", str(second)))
    assert load_engine(second).mounts.c == 2500.0
    assert load_engine(second).mounts.k == 250000.0


def test_export_to_missing_folder_is_one_line_error(tmp_path):
    one_line_error(run_cli("engine", "export", "--out", str(tmp_path / "no" / "e.toml")),
                   "--out", "e.toml", "does not exist")


# -- simulate ------------------------------------------------------------------------
@pytest.mark.slow
def test_simulate_short_run_writes_csv_plot_and_summary(tmp_path):
    csv, png = tmp_path / "run.csv", tmp_path / "run.png"
    out = ok(run_cli("simulate", "--t-end", "0.3", "--load-at", "0.2",
                     "--out", str(csv), "--plot", str(png)))
    table = pd.read_csv(csv)
    assert set(SIM_COLUMNS) <= set(table.columns)
    assert table["time_s"].iloc[0] == 0.0
    assert table["time_s"].iloc[-1] == pytest.approx(0.3)
    assert np.all(np.diff(table["time_s"]) > 0)
    assert np.isfinite(table[SIM_COLUMNS].to_numpy()).all()
    loaded = table["time_s"] > 0.2 + 1e-9
    assert (table.loc[loaded, "load_torque_Nm"] == 35.0).all()  # paper_load_torque
    assert (table.loc[~loaded, "load_torque_Nm"] == 0.0).all()
    assert table["crank_speed_rad_s"].iloc[-1] > 50  # the engine has started
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    for word in ("start-up", "rad/s", "r/min", "roll", "bounce", "mm", "mount A"):
        assert word in out
    # the summary's mean speed is the CSV's mean over the last 0.1 s
    last = table[table["time_s"] >= 0.2 - 1e-12]
    mean = last["crank_speed_rad_s"].mean()
    assert f"{mean:.2f} rad/s" in out
    assert f"{mean * 60 / (2 * math.pi):.0f} r/min" in out


def test_simulate_options_override_engine_defaults(tmp_path):
    csv = tmp_path / "run.csv"
    ok(run_cli("simulate", "--t-end", "0.1", "--load-torque", "10", "--dt-out", "0.001",
               "--set", "masses.crank_flywheel_inertia=0.1", "--out", str(csv)))
    table = pd.read_csv(csv)
    assert table["load_torque_Nm"].iloc[-1] == 10.0  # loaded from t_end/2
    # simulate_startup divides each segment into whole steps close to dt_out
    # dt_out spacing everywhere except the start-up step that ends exactly at the
    # start-up angle (located by bisection) and the 0.05 s chunk boundaries.
    steps = np.diff(table["time_s"].to_numpy())
    assert np.median(steps) == pytest.approx(0.001, rel=1e-9)
    assert np.all(steps > 0) and np.all(steps < 0.0011)


@pytest.mark.parametrize("args, fragments", [
    (["--t-end", "-1"], ["--t-end", "-1", "> 0"]),
    (["--t-end", "0"], ["--t-end", "0", "> 0"]),
    (["--t-end", "nan"], ["--t-end", "nan", "finite"]),
    (["--dt-out", "0"], ["--dt-out", "0", "> 0"]),
    (["--dt-out", "-0.001"], ["--dt-out", "-0.001", "> 0"]),
    (["--load-at", "5"], ["--load-at", "5", "[0, --t-end = 3.0]"]),
    (["--load-at", "-1"], ["--load-at", "-1", ">= 0"]),
    (["--load-torque", "-3"], ["--load-torque", "-3", ">= 0"]),
    (["--load-torque", "inf"], ["--load-torque", "inf", "finite"]),
    (["--t-end", "0.01"], ["--t-end", "0.01", "start-up"]),
    (["--set", "mounts.k=-5"], ["mounts.k", "-5", "> 0"]),
], ids=["t-end<0", "t-end=0", "t-end nan", "dt-out=0", "dt-out<0", "load-at>t-end",
        "load-at<0", "load-torque<0", "load-torque inf", "t-end<start-up", "bad --set"])
def test_simulate_bad_options_one_line_error(tmp_path, args, fragments):
    csv = tmp_path / "run.csv"
    one_line_error(run_cli("simulate", *args, "--out", str(csv)), *fragments)
    assert not csv.exists()


def test_simulate_unwritable_output_fails_before_running(tmp_path):
    one_line_error(run_cli("simulate", "--out", str(tmp_path / "no" / "run.csv")),
                   "--out", "run.csv", "does not exist")
    one_line_error(run_cli("simulate", "--out", str(tmp_path / "run.csv"),
                           "--plot", str(tmp_path)), "--plot", "directory")


@pytest.mark.slow
def test_cli_import_does_not_load_matplotlib():
    """matplotlib is imported only when a figure is drawn (--plot)."""
    code = ("import sys, mountopt.cli, mountopt.plotting.transient; "
            "sys.exit('matplotlib' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0
