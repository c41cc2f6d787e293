"""Mount datasheets (issue 15, item 2-3): fits recover known parameters, report the
noise level, bad datasheets are one-line errors; ``mountopt mount fit`` / ``show``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.design.mount_fit import (
    engine_mount_directions,
    fit_mount,
    read_datasheet,
    synthetic_datasheet,
    write_datasheet,
)
from mountopt.model.mount_models import MountModel

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FREQUENCIES_HZ = np.geomspace(1.0, 500.0, 40)
MAXWELL2 = dict(k=3e5, c=0.0, k1=5e4, tau1=2e-4, k2=1e5, tau2=2e-3)
HYDRAULIC = dict(k=2e5, c=20.0, piston_area=5e-3, compliance_upper=8e-11,
                 compliance_lower=1e-8, track_inertance=2e6, track_resistance=1.2e8)
CASES = {"maxwell:2": (MountModel("maxwell", 2), MAXWELL2),
         "hydraulic": (MountModel("hydraulic"), HYDRAULIC)}


@pytest.mark.parametrize("case", list(CASES))
def test_noise_free_fit_recovers_the_parameters(case):
    """From starting points read off the data (not the truth), least squares at 1e-15
    tolerances on exact data converges to zero residual; the parameters are determined
    (maxwell: c = 0 fixed; hydraulic: A_p and C_2 fixed, the two the data cannot tell,
    mount_fit's docstring), so they come back to 1e-6 (observed ~1e-14)."""
    model, par = CASES[case]
    sheet = synthetic_datasheet(model, par, FREQUENCIES_HZ)
    fit = fit_mount(sheet, case)
    for name, value in par.items():
        assert fit.parameters[name] == pytest.approx(value, rel=1e-6, abs=1e-12), name
    assert fit.rms_error_percent < 1e-8 and fit.loss_angle_rms_error_deg < 1e-8


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("seed", [1, 2])
def test_fit_error_reports_the_noise_level(case, seed):
    """2 % noise on |K| (and 0.5 deg on the loss angle): the reported RMS errors equal
    the noise levels within a factor of 2 (40 points, 5 parameters: the residual's
    expected RMS is the noise's times sqrt(1 - 5/80) = 0.97)."""
    model, par = CASES[case]
    sheet = synthetic_datasheet(model, par, FREQUENCIES_HZ, 0.02, 0.5, seed=seed)
    fit = fit_mount(sheet, case)
    assert 1.0 <= fit.rms_error_percent <= 4.0
    assert 0.25 <= fit.loss_angle_rms_error_deg <= 1.0


def _sheet(tmp_path, text: str) -> str:
    path = tmp_path / "sheet.csv"
    path.write_text(text)
    return str(path)


GOOD = "frequency_hz,stiffness_N_per_m,loss_angle_deg\n" + "".join(
    f"{f:.4g},{2e5 * (1 + 0.1 * np.log(f)):.6g},{5 + f / 100:.4g}\n"
    for f in np.geomspace(1, 100, 12))


@pytest.mark.parametrize("text, message", [
    ("frequency_hz,loss_angle_deg\n1,5\n2,6\n", "column 'stiffness_N_per_m' missing"),
    ("frequency_hz,stiffness_N_per_m\n1,2e5\n2,2e5\n", "column 'loss_angle_deg' (or"),
    (GOOD.replace("\n1,", "\n0,", 1), "frequency_hz = 0: must be > 0"),
    (GOOD.replace(",200000,", ",-200000,", 1), "stiffness_N_per_m = -200000: must be > 0"),
    (GOOD.replace(",5.01\n", ",95\n", 1), "loss_angle_deg = 95: must lie in 0 .. 90"),
    (GOOD.replace(",5.01\n", ",-1\n", 1), "loss_angle_deg = -1: must lie in 0 .. 90"),
    ("frequency_hz,stiffness_N_per_m,loss_angle_deg\n1,2e5,5\n2,2.1e5,6\n3,2.2e5,7\n",
     "3 points for the 7 parameters of maxwell:3"),
    ("frequency_hz,stiffness_N_per_m,loss_angle_deg\n1,2e5,5\n3,2.1e5,6\n2,2.2e5,7\n",
     "frequency_hz = 2 after 3: frequencies must increase strictly"),
    ("frequency_hz,stiffness_N_per_m,loss_angle_deg\n1,2e5,5\n2,abc,6\n",
     "stiffness_N_per_m = 'abc': not a number"),
])
def test_bad_datasheets_are_one_line_errors(tmp_path, text, message):
    out = tmp_path / "m.toml"
    result = CliRunner().invoke(main, ["mount", "fit", _sheet(tmp_path, text), "--out",
                                       str(out)])
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("mountopt: error: datasheet ")
    assert message in lines[0]
    assert not out.exists()


@pytest.mark.parametrize("args, message", [
    (["--model", "maxwell:9"], "--model maxwell:9: maxwell:N (N = 1..5) or hydraulic"),
    (["--model", "kelvin-voigt"], "--model kelvin-voigt: maxwell:N"),
    (["--name", "B"], "--name B: the planar model's mounts A and B share"),
    (["--engine", "inline4-transverse", "--name", "nope"], "--name nope: no mount named"),
])
def test_bad_fit_options_are_one_line_errors(tmp_path, args, message):
    result = CliRunner().invoke(main, ["mount", "fit", str(EXAMPLES /
                                                          "synthetic_rubber_mount.csv"),
                                       "--out", str(tmp_path / "m.toml"), *args])
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and message in lines[0]


def test_fit_command_writes_an_engine_with_the_fitted_mount(tmp_path):
    """The hydromount example: --json carries the issue's fields, the engine written
    loads back with the fitted mount on A and B, the plot is written; a spatial engine
    takes the fit on one named mount and direction."""
    out, png = tmp_path / "hydro.toml", tmp_path / "fit.png"
    result = CliRunner().invoke(main, [
        "mount", "fit", str(EXAMPLES / "synthetic_hydromount.csv"), "--model",
        "hydraulic", "--out", str(out), "--plot", str(png), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["model"] == "hydraulic"
    assert {"k", "c", "track_inertance", "track_resistance"} <= set(data["parameters"])
    assert 1.0 <= data["rms_error_percent"] <= 4.0  # the example's 2 % noise
    assert 0.25 <= data["loss_angle_rms_error_deg"] <= 1.0  # its 0.5 deg
    assert len(data["points"]) == 40
    # the stated parameters (in the file's header) come back within the noise
    assert data["parameters"]["track_inertance"] == pytest.approx(2e6, rel=0.05)
    assert png.read_bytes()[:4] == b"\x89PNG"
    engine = load_engine(str(out))
    assert engine.mounts.model == "hydraulic"
    dirs = engine_mount_directions(engine)
    assert [d.model.kind for d in dirs] == ["hydraulic", "hydraulic"]
    assert dirs[0].parameters == pytest.approx(data["parameters"], rel=1e-12)

    out2 = tmp_path / "spatial.toml"
    result = CliRunner().invoke(main, [
        "mount", "fit", str(EXAMPLES / "synthetic_rubber_mount.csv"), "--model",
        "maxwell:3", "--engine", "inline4-transverse", "--name", "engine", "--out",
        str(out2)])
    assert result.exit_code == 0, result.output
    assert "rms error" in result.stdout
    e2 = load_engine(str(out2))
    assert e2.get("mount.engine.model_w") == "maxwell"
    assert e2.get("mount.engine.tau3_w") is not None
    result = CliRunner().invoke(main, ["mount", "fit", str(EXAMPLES /
                                                          "synthetic_rubber_mount.csv"),
                                       "--engine", "inline4-transverse", "--out",
                                       str(out2)])
    assert result.exit_code == 2 and "--name: missing" in result.stderr


def test_show_lists_every_mount_direction_with_arrays(tmp_path):
    png = tmp_path / "show.png"
    result = CliRunner().invoke(main, ["mount", "show", "--engine", "inline4-transverse",
                                       "--set", "mount.engine.model_w=hydraulic",
                                       *[f"--set=mount.engine.{k}_w={v}" for k, v in
                                         HYDRAULIC.items() if k not in ("k", "c")],
                                       "--json", "--plot", str(png)])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert len(data["mounts"]) == 3 * len(load_engine("inline4-transverse").mount)
    row = next(r for r in data["mounts"] if r["mount"] == "engine" and r["direction"] == "w")
    assert row["model"] == "hydraulic"
    f = np.array(row["frequency_hz"])
    assert f[0] == pytest.approx(1.0) and f[-1] == pytest.approx(500.0)
    assert len(row["stiffness_N_per_m"]) == len(row["loss_angle_deg"]) == f.size
    # the inline four's lowest excited order is the second: 26.7 Hz at idle 800 r/min
    assert data["excitation"][0]["order"] == 2.0
    assert data["excitation"][0]["idle_hz"] == pytest.approx(2 * 800 / 60)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_datasheet_round_trip_and_loss_factor(tmp_path):
    model, par = CASES["hydraulic"]
    sheet = synthetic_datasheet(model, par, FREQUENCIES_HZ)
    path = tmp_path / "s.csv"
    write_datasheet(sheet, path, header="synthetic")
    back = read_datasheet(path)
    assert back.stiffness == pytest.approx(sheet.stiffness, rel=1e-7)
    lf = tmp_path / "lf.csv"
    lf.write_text("frequency_hz,stiffness_N_per_m,loss_factor,amplitude_mm\n"
                  "1,2e5,0.1,0.5\n2,2e5,1.0,0.5\n")
    s = read_datasheet(lf)
    assert s.loss_angle_deg == pytest.approx([np.degrees(np.arctan(0.1)), 45.0])
    assert s.amplitude_mm == 0.5
