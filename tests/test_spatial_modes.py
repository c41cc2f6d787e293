"""Modes of the powertrain on its mounts, crank held (issue 13, "What must be shown").

* a symmetric layout whose six modes decouple: frequencies equal sqrt(k/m) of each
  direction, every mass and stiffness written out here by hand, to 1e-9;
* every kinetic-energy column sums to 100 (inline4-transverse, products of inertia);
* rotating the whole description (centre of mass, inertia, mount positions and
  orientations) by a random rotation leaves the frequencies unchanged and rotates the
  mode shapes;
* the torque roll axis is I^-1 e_x normalised, I computed here from the engine data;
* the planar model's modes are its closed forms; ``mountopt modes`` works for both.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.model import build_model
from mountopt.model.modes import engine_modes, modes_from_matrices
from mountopt.model.spatial.rigid_body import rigid_body_matrices
from spatial_engines import (
    builtin_data,
    decoupled_closed_forms,
    decoupled_data,
    engine_from,
)


def test_decoupled_frequencies_equal_closed_forms(tmp_path):
    data = decoupled_data()
    modes = engine_modes(engine_from(tmp_path, data))
    want = decoupled_closed_forms(data)
    err = np.max(np.abs(modes.frequencies_hz - want) / want)
    print("frequencies (Hz):", modes.frequencies_hz, "max relative error", err)
    # Eigenvalues of a 6 x 6 symmetric problem: round-off ~1e-15 relative.
    assert err < 1e-9
    # Decoupled: each mode is one direction (kinetic energy 100 % there).
    assert np.all(np.max(modes.kinetic_energy_percent, axis=0) > 100 - 1e-6)
    assert np.allclose(modes.centre_of_mass[1:], 0, atol=1e-15)


def test_energy_columns_sum_to_100_with_products_of_inertia():
    modes = engine_modes(load_engine("inline4-transverse"))
    sums = modes.kinetic_energy_percent.sum(axis=0)
    assert np.allclose(sums, 100, rtol=0, atol=1e-9)
    # A coupled layout (the sums are not trivially one entry of 100).
    assert np.all(np.max(modes.kinetic_energy_percent, axis=0) < 99)


def _angles_of(R: np.ndarray) -> tuple[float, float, float]:
    """(rx, ry, rz) with Rz(rz) Ry(ry) Rx(rx) = R (independent inverse of the model's
    convention: R[2,0] = -sin ry, R[2,1] = cos ry sin rx, R[1,0] = sin rz cos ry)."""
    ry = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    return math.atan2(R[2, 1], R[2, 2]), ry, math.atan2(R[1, 0], R[0, 0])


def _axes(rx: float, ry: float, rz: float) -> np.ndarray:
    cx, sx, cy, sy, cz, sz = (math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry),
                              math.cos(rz), math.sin(rz))
    return (np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
            @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
            @ np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]]))


def test_rotating_the_description_rotates_the_modes():
    data = builtin_data("inline4-transverse")
    pt = data["powertrain"]
    mounts = [{k: m.get(k, 0.0) for k in ("x", "y", "z", "k_u", "k_v", "k_w", "c_u", "c_v",
                                           "c_w", "rx", "ry", "rz")} for m in data["mount"]]
    base = modes_from_matrices(*rigid_body_matrices(pt["mass"], pt["centre_of_mass"],
                                                    pt["inertia"], mounts), range(6))
    rng = np.random.default_rng(13)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Q *= np.sign(np.linalg.det(Q))  # a proper rotation
    turned = []
    for m in mounts:
        r = Q @ [m["x"], m["y"], m["z"]]
        rx, ry, rz = _angles_of(Q @ _axes(m["rx"], m["ry"], m["rz"]))
        turned.append({**m, "x": r[0], "y": r[1], "z": r[2], "rx": rx, "ry": ry, "rz": rz})
    I = Q @ np.array(pt["inertia"]) @ Q.T
    rot = modes_from_matrices(*rigid_body_matrices(pt["mass"], Q @ pt["centre_of_mass"], I,
                                                   turned), range(6))
    err = np.max(np.abs(rot.frequencies_hz - base.frequencies_hz) / base.frequencies_hz)
    print("frequency change under rotation:", err)
    assert err < 1e-9
    assert np.allclose(rot.centre_of_mass, Q @ base.centre_of_mass, atol=1e-12)
    QQ = np.block([[Q, np.zeros((3, 3))], [np.zeros((3, 3)), Q]])
    for j in range(6):
        a, b = rot.mode_shapes[:, j], QQ @ base.mode_shapes[:, j]
        # Same mode up to sign (distinct frequencies); eigenvector error ~ eps / gap.
        assert min(np.max(np.abs(a - b)), np.max(np.abs(a + b))) < 1e-7 * np.max(np.abs(b))
    # The kinetic-energy table is not invariant: the check above is not vacuous.
    assert np.max(np.abs(rot.kinetic_energy_percent - base.kinetic_energy_percent)) > 1


def _held_inertia(engine) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre and inertia tensor of block + crank train held at theta = 0, from
    the engine data by hand (inline4-transverse: in-line, bank 0, one counterweight
    per throw from [counterweights]).

    Table 2's reading: the powertrain description includes each counterweight as its
    mass on the crank axis at its x, and I_CR its inertia about the axis; held, it sits
    at radius R_u: a point mass -m_u on the axis and +m_u at its place, and the crank's
    spin I_CR - sum m_u R_u^2."""
    g, ms, cw, pt = engine.geometry, engine.masses, engine.counterweights, engine.powertrain
    pins = [0.0, math.pi, math.pi, 0.0]  # inline-4 pin lags (docs/engine_format.md)
    R, l = g.crank_radius, g.conrod_length
    c_pt = np.array(pt.centre_of_mass)
    points = []
    for i, lag in enumerate(pins):
        x = i * g.cylinder_spacing
        th = -lag  # cylinder i's crank angle at theta = 0
        s = R * math.cos(th) + math.sqrt(l**2 - (R * math.sin(th)) ** 2)
        points.append((ms.reciprocating, np.array([x, 0.0, s])))
        a = th + cw.angle
        points.append((cw.mass, np.array([x, -cw.radius * math.sin(a), cw.radius * math.cos(a)])))
        points.append((-cw.mass, np.array([x, 0.0, 0.0])))
    mass = pt.mass + sum(m for m, _ in points)
    c = (pt.mass * c_pt + sum(m * r for m, r in points)) / mass
    d = c_pt - c
    I = np.array(pt.inertia, float) + pt.mass * (d @ d * np.eye(3) - np.outer(d, d))
    for m, r in points:
        d = r - c
        I = I + m * (d @ d * np.eye(3) - np.outer(d, d))
    # spin axes parallel to x: the crank without its counterweights, and the rods
    I[0, 0] += ms.crank_flywheel_inertia - 4 * cw.mass * cw.radius**2 + 4 * ms.conrod_inertia
    return mass, c, I


def test_torque_roll_axis_is_inverse_inertia_times_crank_axis():
    engine = load_engine("inline4-transverse")
    modes = engine_modes(engine)
    mass, c, I = _held_inertia(engine)
    assert abs(modes.mass - mass) < 1e-9 * mass
    assert np.allclose(modes.centre_of_mass, c, rtol=0, atol=1e-12)
    assert np.allclose(modes.inertia, I, rtol=0, atol=1e-9 * np.max(np.abs(I)))
    tra = np.linalg.solve(I, [1.0, 0, 0])
    tra /= np.linalg.norm(tra)
    assert np.allclose(modes.torque_roll_axis, tra, rtol=0, atol=1e-9)
    assert 1e-3 < math.acos(tra[0])  # not the crank axis itself: a real check
    assert modes.roll_axis_angle_deg is not None


def test_planar_modes_are_the_closed_forms():
    engine = load_engine()
    modes = engine_modes(engine)
    k, D = engine.mounts.k, engine.mounts.spacing
    roll = math.sqrt(2 * k * (D / 2) ** 2 / engine.masses.block_roll_inertia) / (2 * math.pi)
    bounce = math.sqrt(2 * k / (engine.masses.block_mass + 2 * engine.masses.reciprocating)
                       ) / (2 * math.pi)
    assert np.allclose(modes.frequencies_hz, [roll, bounce], rtol=1e-12)
    assert [d["direction"] for d in modes.dominant()] == ["rx", "z"]


def test_spatial_paper_engine_has_the_planar_lateral_modes():
    """karabulut2012-spatial's roll, bounce and lateral modes are the planar consistent
    model's (model.lateral, mounts at the crank-axis height) to round-off."""
    planar = engine_modes(load_engine(None, {"model.formulation": "consistent",
                                             "model.lateral": True}))
    spatial = engine_modes(load_engine("karabulut2012-spatial"))
    for f in planar.frequencies_hz:
        assert np.min(np.abs(spatial.frequencies_hz - f)) < 1e-9 * f


def test_held_matrices_come_from_the_model():
    """model.held is the model's own linearisation: its K solves the static guess."""
    model = build_model(load_engine("inline4-transverse"))
    q = model.static_guess(model.p0, 70.0)
    _, _, K = (np.array(a) for a in model.held(0.0, model.p0))
    assert np.allclose(K @ q[1:], [0, 0, 0, -70.0, 0, 0], atol=1e-9)


@pytest.mark.parametrize("engine", ["inline4-transverse", "karabulut2012"])
def test_cli_modes_json_out_and_plot(tmp_path, engine):
    out, png = tmp_path / "modes.csv", tmp_path / "modes.png"
    r = CliRunner().invoke(main, ["modes", "--engine", engine, "--json", "--out", str(out),
                                  "--plot", str(png)])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    n = 6 if engine != "karabulut2012" else 2
    assert len(doc["frequencies_hz"]) == n
    assert doc["frequencies_hz"] == sorted(doc["frequencies_hz"])
    assert np.array(doc["kinetic_energy_percent"]).shape == (6, n)
    assert len(doc["dominant"]) == n and {"direction", "percent"} <= set(doc["dominant"][0])
    assert len(doc["torque_roll_axis"]) == 3
    assert np.array(doc["mode_shapes"]).shape == (6, n)
    assert out.read_text().count("\n") == n + 1
    assert png.stat().st_size > 1000


def test_cli_modes_table():
    r = CliRunner().invoke(main, ["modes", "--engine", "inline4-transverse"])
    assert r.exit_code == 0, r.output
    assert "torque roll axis" in r.output and "Hz" in r.output


@pytest.mark.parametrize("engine", ["inline4-transverse", "karabulut2012"])
def test_cli_engine_draw(tmp_path, engine):
    png = tmp_path / "geometry.png"
    r = CliRunner().invoke(main, ["engine", "draw", "--engine", engine, "--out", str(png)])
    assert r.exit_code == 0, r.output
    assert png.stat().st_size > 10000
