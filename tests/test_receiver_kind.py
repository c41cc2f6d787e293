"""The seam is real (issue 20): a receiver kind declared here, in the test file, and no
module of mountopt changed for it; modes, static, periodic, sweep, optimize, pareto
and robust then run on an engine that names it.

The toy receiver is a bracket under every mount: a point mass ``bracket.mass`` (kg)
guided vertically and held to the rigid ground by a spring ``bracket.k`` (N/m) and
damper ``bracket.c`` (N s/m), the mount's far end sitting on it: the mount's vertical
path in series with the bracket's spring (one coordinate per mount). Its physics is
checked where the answer is known: with a stiff, light bracket the powertrain's modes
are the rigid-ground ones (to the ratio of the rates), each bracket sinks by what its
mount and its own weight put on it over ``k``, and the force into the ground is the
mount's force less the bracket's inertia.
"""

from __future__ import annotations

import json
from importlib import resources
from typing import ClassVar

import numpy as np
import pytest
from click.testing import CliRunner

from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.description.kinds import Receiver, register_kind, unregister_kind
from mountopt.description.schema import SectionModel, quantity
from mountopt.description.sections import Section
from mountopt.model.modes import engine_modes
from mountopt.model.spatial.static import LoadCase, static_cases


class Bracket(SectionModel):
    mass: float = quantity(unit="kg", meaning="mass of each bracket", gt=0, le=100.0)
    k: float = quantity(unit="N/m", meaning="bracket stiffness, vertical", gt=0, le=1e12)
    c: float = quantity(0.0, unit="N s/m", meaning="bracket damping, vertical", ge=0,
                        le=1e7)


class BracketReceiver(Receiver):
    """A vertically guided bracket (mass, spring and damper to ground) under every
    mount."""

    name = "bracket"
    summary = "a spring-mounted bracket under every mount"
    bodies = ("spatial",)
    sections: ClassVar = (Section("bracket", Bracket, owner="bracket", order=50),)

    def coordinates(self, engine) -> list:
        from mountopt.model.spatial.parts import Coordinate

        return [Coordinate(f"bracket_{m.name}_z", f"bracket_{m.name}_z_m",
                           f"bracket_{m.name}_z_rate_m_s", "m", 1e-5,
                           f"bracket {m.name} z")
                for m in engine.mount]

    def _rows(self, engine) -> dict:
        return {m.name: 7 + i for i, m in enumerate(engine.mount)}

    def spatial_terms(self, engine, P, q, qd):
        import casadi as ca

        from mountopt.model.spatial.inertia import point
        from mountopt.model.spatial.parts import ReceiverTerms

        where = self._rows(engine)
        u = {name: ca.vertcat(0, 0, q[i]) for name, i in where.items()}
        v = {name: ca.vertcat(0, 0, qd[i]) for name, i in where.items()}
        m, k, c = P["bracket.mass"], P["bracket.k"], P["bracket.c"]
        points = [point(m, ca.vertcat(mt.x, mt.y, mt.z) + u[mt.name], q, qd)
                  for mt in engine.mount]

        def outputs(mount_forces: dict) -> dict:
            out = {}
            for name in where:  # the bracket's spring and damper on the ground
                out[f"bracket_{name}_ground_force_N"] = k * u[name][2] + c * v[name][2]
            return out

        signals, vectors = self.spatial_signals(engine)
        return ReceiverTerms(
            points=points, potential=sum(0.5 * k * ca.sumsqr(x) for x in u.values()),
            dissipation=sum(0.5 * c * ca.sumsqr(x) for x in v.values()),
            attachment=lambda name: u[name], outputs=outputs, signals=signals,
            vectors=vectors)

    def spatial_signals(self, engine):
        from mountopt.model.signals import Signal

        return [Signal(f"bracket_{m.name}_ground_force_N", "N",
                       f"bracket {m.name} force on the ground", "force",
                       f"bracket_{m.name}_ground_force", True) for m in engine.mount], []

    def static_load(self, engine, values, accel):
        return np.array([values["bracket.mass"] * float(accel[2]) for _ in engine.mount])

    def attachment_at(self, engine, values, q, mount):
        i = [m.name for m in engine.mount].index(mount)
        return np.array([0.0, 0.0, float(q[i])])


@pytest.fixture(scope="module", autouse=True)
def bracket_kind():
    register_kind(BracketReceiver())
    yield
    unregister_kind("receiver", "bracket")


BRACKET = "\n[bracket]\nmass = {mass}\nk = {k}\nc = {c}\n"


def engine_file(tmp_path, mass=2.0, k=5e6, c=200.0):
    text = (resources.files("mountopt.data") / "inline4-transverse.toml").read_text()
    path = tmp_path / f"bracket_{mass}_{k}.toml"
    path.write_text(text + BRACKET.format(mass=mass, k=k, c=c))
    return str(path)


def test_the_kind_is_selected_and_adds_its_coordinates(tmp_path):
    engine = load_engine(engine_file(tmp_path))
    assert engine.parts.receiver.name == "bracket"
    from mountopt.model import build_model

    model = build_model(engine)
    assert model.n_q == 7 + 3
    assert "bracket_engine_z_m" in model.state_columns
    assert "bracket_torque_rod_ground_force_N" in model.output_names
    assert "bracket.k" in engine.numeric_keys()


def test_a_stiff_light_bracket_gives_the_rigid_ground_modes(tmp_path):
    """Series springs: k_eff = k k_b / (k + k_b); with k_b = 1e4 x the mounts' rates and
    a 1 g bracket the six powertrain modes move by ~1e-4 relative, and the three
    bracket modes sit far above (sqrt(k_b / m))."""
    ground = engine_modes(load_engine("inline4-transverse"))
    stiff = engine_modes(load_engine(engine_file(tmp_path, mass=1e-3, k=5e9, c=0.0)))
    assert stiff.n == 9 and stiff.labels[6:9] == ("bracket engine z",
                                                   "bracket transmission z",
                                                   "bracket torque_rod z")
    np.testing.assert_allclose(stiff.frequencies_hz[:6], ground.frequencies_hz, rtol=2e-4)
    assert stiff.frequencies_hz[6] > 100 * ground.frequencies_hz[-1]
    soft = engine_modes(load_engine(engine_file(tmp_path, mass=1e-3, k=5e5, c=0.0)))
    assert np.all(soft.frequencies_hz[:6] < ground.frequencies_hz)  # softer in series


def test_static_equilibrium_of_block_and_brackets(tmp_path):
    """Under gravity: the mounts carry the powertrain's weight (their forces on it sum
    to -m g), and each bracket sinks by what its mount and its own weight put on it,
    vertically, ``k u = -F_z + m_b g_z`` (F the mount's force on the block), to
    rounding (the guide takes the horizontal force)."""
    from mountopt.model.spatial.static import G0

    engine = load_engine(engine_file(tmp_path, mass=2.0, k=5e6, c=0.0))
    res = static_cases(engine, [LoadCase("gravity")])[0]
    weight = engine_modes(engine).mass * G0 * np.array([0.0, 0.0, -1.0])
    total = sum(d["force_N"] for d in res.mounts.values())
    np.testing.assert_allclose(total, -weight, rtol=1e-9, atol=1e-9)
    t, rho = res.block[:3], res.block[3:]
    for m in engine.mount:
        d = res.mounts[m.name]
        u = t + np.cross(rho, [m.x, m.y, m.z]) - d["deflection_m"]  # the bracket's
        assert u[0] == pytest.approx(0, abs=1e-15) and u[1] == pytest.approx(0, abs=1e-15)
        assert u[2] == pytest.approx((-d["force_N"][2] - 2.0 * G0) / 5e6, rel=1e-9)
    ground = static_cases(load_engine("inline4-transverse"), [LoadCase("gravity")])[0]
    assert res.block[2] < ground.block[2]  # the brackets give: the block sinks further


@pytest.mark.parametrize("args", [
    ["modes", "--json"],
    ["static", "--json"],
    ["periodic", "--json"],
    # a smooth target on a coarse mesh (the amplitude epigraph of the vector force
    # crawls on this stiff 16-coordinate NLP: the closing note's finding)
    ["optimize", "--target", "min:transmitted_force_z_rms_N", "--intervals", "8",
     "--no-isolation", "--damping-ratio", "none", "--json"],
])
def test_commands_run_on_it(tmp_path, args):
    res = CliRunner().invoke(main, [*args, "--engine", engine_file(tmp_path)])
    assert res.exit_code == 0, res.output + res.stderr
    assert json.loads(res.stdout)


def test_the_ground_takes_the_mount_force_less_the_brackets_inertia(tmp_path):
    """At every sample of the periodic state, each bracket's force on the ground is the
    mount's vertical force on it less its inertia: ``F_ground = -F_z - m_b a_b`` (Newton
    for the bracket), to rounding; and the brackets move (they are in the dynamics)."""
    from mountopt.model import build_model
    from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

    model = build_model(load_engine(engine_file(tmp_path, mass=2.0, k=5e6, c=200.0)))
    sol = CollocationSolver(model).solve(OperatingPoint.from_rpm(3000))
    assert sol.converged
    s = sol.samples()
    for m in ("engine", "transmission", "torque_rod"):
        assert np.ptp(s[f"bracket_{m}_z_m"]) > 1e-9
        ground = s[f"bracket_{m}_ground_force_N"].to_numpy()
        mount = s[f"mount_{m}_force_z_N"].to_numpy()
        inertia = 2.0 * s[f"bracket_{m}_z_ddot"].to_numpy()
        scale = np.max(np.abs(mount))
        np.testing.assert_allclose(ground, -mount - inertia, rtol=0, atol=1e-9 * scale)


@pytest.mark.slow
def test_table_commands_run_on_it(tmp_path):
    path = engine_file(tmp_path)
    runs = [
        ["sweep", "--vary", "bracket.k=1e6:1e7:3", "--out", str(tmp_path / "s.csv")],
        ["pareto", "--objectives", "transmitted_force_z_rms_N,transmitted_force_y_rms_N",
         "--points", "2", "--intervals", "8", "--no-isolation", "--damping-ratio", "none",
         "--out", str(tmp_path / "p.csv")],
        ["robust", "--tolerance", "bracket.k=+-20%", "--samples", "8",
         "--out", str(tmp_path / "r.csv")],
    ]
    for args in runs:
        res = CliRunner().invoke(main, [*args, "--engine", path])
        assert res.exit_code == 0, (args, res.output, res.stderr)
    import pandas as pd

    sweep = pd.read_csv(tmp_path / "s.csv")
    assert sweep["converged"].all()
    force = sweep["transmitted_force_vector_amplitude_N"].to_numpy()
    assert np.all(np.isfinite(force)) and np.ptp(force) > 0  # the bracket matters
