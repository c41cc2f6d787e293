"""Static load cases (issue 13, "What must be shown").

The symmetric layout of test_spatial_modes (four equal mounts at x_G +- A, y = +-B in
the plane of the assembly's centre of mass, axes aligned) has closed forms: under a
crank torque T the block rolls by -T / (4 k_w B^2) and the mounts deflect vertically by
-+T / (4 k_w B); under gravity every mount sinks by m g0 / (4 k_w) and carries m g0 / 4;
braking at 1 g moves the block forward by -m g0 / (4 k_u) without pitch.
"""

from __future__ import annotations

import json

import numpy as np
from click.testing import CliRunner

from mountopt.cli import main
from mountopt.model.spatial.static import G0, LoadCase, static_cases
from spatial_engines import K_U, K_W, B, decoupled_data, engine_from

T = 120.0


def _solve(tmp_path):
    data = decoupled_data()
    engine = engine_from(tmp_path, data)
    # the powertrain includes the counterweights (Table 2's reading); add the pistons
    m = data["powertrain"]["mass"] + 2 * data["masses"]["reciprocating"]
    cases = [LoadCase("torque", (0.0, 0.0, 0.0), T), LoadCase("gravity"),
             LoadCase("braking", (-1.0, 0.0, -1.0))]
    return static_cases(engine, cases), m


def test_torque_about_the_crank_axis(tmp_path):
    (res, *_), _ = _solve(tmp_path)
    want = -T / (4 * K_W * B**2)
    assert abs(res.block[3] - want) < 1e-9 * abs(want)
    assert np.allclose(res.block[[0, 1, 2, 4, 5]], 0, atol=1e-12 * abs(want))
    for name, d in res.mounts.items():
        y = {"m0": B, "m1": -B, "m2": B, "m3": -B}[name]
        dz = -T * np.sign(y) / (4 * K_W * B)
        assert abs(d["deflection_m"][2] - dz) < 1e-9 * abs(dz)
        assert abs(d["force_N"][2] + K_W * dz) < 1e-9 * K_W * abs(dz)
    # The mounts' moment on the block balances the torque's reaction -T.
    moment = sum(np.cross([0, {"m0": B, "m1": -B, "m2": B, "m3": -B}[n], 0], d["force_N"])[0]
                 for n, d in res.mounts.items())
    assert abs(moment - T) < 1e-9 * T


def test_gravity_and_braking(tmp_path):
    (_, grav, brake), m = _solve(tmp_path)
    dz = -m * G0 / (4 * K_W)
    for d in grav.mounts.values():
        assert abs(d["deflection_m"][2] - dz) < 1e-9 * abs(dz)
        assert abs(d["force_N"][2] - m * G0 / 4) < 1e-9 * m * G0
        assert np.allclose(d["deflection_m"][:2], 0, atol=1e-12)
    dx = -m * G0 / (4 * K_U)
    assert abs(brake.block[0] - dx) < 1e-9 * abs(dx)
    assert abs(brake.block[4]) < 1e-12  # no pitch: centre of mass in the mounts' plane


def test_cli_static_several_cases(tmp_path):
    r = CliRunner().invoke(main, ["static", "--engine", "inline4-transverse", "--torque",
                                  "150", "--accel", "0,0,-3", "--accel", "-1,0,-1", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert [c["case"] for c in doc["cases"]] == ["gravity", "gravity + torque 150 N m",
                                                 "accel 0,0,-3 g", "accel -1,0,-1 g"]
    grav, bump = doc["cases"][0], doc["cases"][2]
    # Linear: a 3 g bump is three times gravity.
    for name in grav["mounts"]:
        assert np.allclose(bump["mounts"][name]["deflection_m"],
                           3 * np.array(grav["mounts"][name]["deflection_m"]), rtol=1e-12)
    r2 = CliRunner().invoke(main, ["static", "--engine", "inline4-transverse"])
    assert r2.exit_code == 0 and "torque_rod" in r2.output


def test_cli_static_refuses_planar_and_bad_accel():
    r = CliRunner().invoke(main, ["static"])
    assert r.exit_code == 2 and "model.dof" in r.stderr
    r = CliRunner().invoke(main, ["static", "--engine", "inline4-transverse", "--accel", "1,2"])
    assert r.exit_code == 2 and "--accel" in r.stderr
