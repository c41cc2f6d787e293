"""The ``harmonic`` source kind (issue 20): a powertrain without a crank train, driven by
prescribed harmonic loads (``examples/harmonic/engine.toml``: the transverse four's
rigid body on three mounts, loads at orders 2, 1 and 0.5).

* The periodic steady state is the linear response ``(K - w^2 M + i w C)^-1 Q`` of
  each order, ``Q = [F, r x F + M]``: computed here from the held matrices, not by the
  code under test. The model's kinetic energy is exact in the attitude, so the
  response holds a quadratic part; it is separated by two load levels (Richardson in
  the amplitude).
* Its modes are the spatial model's modes of the same rigid body (the bare-body
  matrices of :func:`mountopt.model.spatial.rigid_body.rigid_body_matrices`).
* Every command runs on it; bad descriptions are one line, exit 2.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cli_checks import one_line_error
from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.model import build_model
from mountopt.model.modes import engine_modes, modes_from_matrices
from mountopt.model.spatial.rigid_body import rigid_body_matrices
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

ENGINE = str(Path(__file__).resolve().parents[1] / "examples" / "harmonic" / "engine.toml")
RPM = 3000.0


def scaled(factor: float):
    """The example engine with every load amplitude times ``factor``."""
    base = load_engine(ENGINE)
    over = {}
    for e in base.excitation:
        for a, f, m in zip("xyz", e.force, e.moment, strict=True):
            over[f"excitation.{e.name}.force.{a}"] = f * factor
            over[f"excitation.{e.name}.moment.{a}"] = m * factor
    return base.with_values(over)


def linear_response(engine, model) -> dict[float, np.ndarray]:
    """``{order: complex amplitude of (x, y, z, rx, ry, rz)}`` of the linear system
    ``M q'' + C q' + K q = Re(Q e^{i order theta})`` at RPM, per excitation row."""
    M, C, K = (np.array(a, float) for a in model.held(0.0, model.p0))
    omega = RPM * np.pi / 30
    com = np.array(engine.powertrain.centre_of_mass, float)
    out = {}
    for e in engine.excitation:
        F, Mo = np.array(e.force, float), np.array(e.moment, float)
        r = com if e.point is None else np.array(e.point, float)
        Q = np.concatenate([F, np.cross(r, F) + Mo]) * np.exp(1j * e.phase)
        w = e.order * omega
        out[e.order] = np.linalg.solve(K - w**2 * M + 1j * w * C, Q)
    return out


def harmonic_of(sol, order: float) -> np.ndarray:
    """Complex amplitude at ``order`` of the block coordinates over the cycle
    (the solution's own quadrature weights over 4 pi)."""
    q = sol.states[:, 1:7]
    return (sol.weights[:, None] * q * np.exp(-1j * order * sol.theta)[:, None]).sum(0) \
        / (2 * np.pi)


@pytest.fixture(scope="module")
def responses():
    """Relative differences ``r(a) = X_sol(a) / a - X_lin`` per order at load levels
    a = 1 and 0.1, for 60 and 120 collocation intervals."""
    out = {}
    lin = None
    for n in (60, 120):
        for a in (1.0, 0.1):
            eng = scaled(a)
            model = build_model(eng)
            sol = CollocationSolver(model, n_intervals=n).solve(OperatingPoint.from_rpm(RPM))
            assert sol.converged, sol.message
            lin = linear_response(scaled(1.0), model) if lin is None else lin
            out[(n, a)] = {o: harmonic_of(sol, o) / a - X for o, X in lin.items()}
    return out, lin


def test_periodic_state_is_the_linear_response_of_every_order(responses):
    """Per order: the part of the difference linear in the amplitude (the exact kinetic
    energy's quadratic terms: r(1) = 10 r(0.1), to 1 %) extrapolated out, what is left
    is the periodic solver's own error: <= 1e-8 of the response (Newton stops at 1e-10
    of the states' scale, 1e-4 m; the mesh adds nothing measurable, next test)."""
    r, lin = responses
    for order, X in lin.items():
        size = np.max(np.abs(X))
        r1, r01 = r[(60, 1.0)][order], r[(60, 0.1)][order]
        assert np.max(np.abs(r1)) / size > 1e-6  # the quadratic part is there ...
        np.testing.assert_allclose(r1, 10 * r01, rtol=0.01, atol=1e-9 * size)  # ... and O(a)
        r0 = (10 * r01 - r1) / 9
        assert np.max(np.abs(r0)) <= 1e-8 * size, (order, np.max(np.abs(r0)) / size)


def test_the_mesh_does_not_change_the_answer(responses):
    """60 and 120 intervals give the same harmonics to 1e-10 of the response: a sum
    of harmonics is resolved exactly by the collocation polynomials well before."""
    r, lin = responses
    for order, X in lin.items():
        size = np.max(np.abs(X))
        np.testing.assert_allclose(r[(60, 1.0)][order], r[(120, 1.0)][order], rtol=0,
                                   atol=1e-10 * size)


def test_modes_are_the_spatial_models_of_the_same_rigid_body():
    engine = load_engine(ENGINE)
    ours = engine_modes(engine)
    pt = engine.powertrain
    mounts = [m.model_dump() for m in engine.mount]
    theirs = modes_from_matrices(*rigid_body_matrices(pt.mass, pt.centre_of_mass,
                                                      pt.inertia, mounts),
                                 (0, 1, 2, 3, 4, 5))
    np.testing.assert_allclose(ours.frequencies_hz, theirs.frequencies_hz, rtol=1e-12)
    np.testing.assert_allclose(ours.kinetic_energy_percent, theirs.kinetic_energy_percent,
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.damped_frequencies_hz, theirs.damped_frequencies_hz,
                               rtol=1e-10)


def test_the_phase_is_decoupled_and_the_load_is_zero():
    """The phase turns at constant speed (no torque on it at a solution), the block
    carries no reaction of the load torque: static state zero."""
    model = build_model(load_engine(ENGINE))
    sol = CollocationSolver(model).solve(OperatingPoint.from_rpm(RPM))
    assert abs(sol.load_torque) < 1e-9
    speed = sol.states[:, model.n_q]
    assert np.ptp(speed) < 1e-9 * speed.mean()
    assert np.all(np.array(model.static_state(model.p0, 50.0)) == 0)


@pytest.mark.parametrize("args", [
    ["modes", "--json"],
    ["static", "--json"],
    ["periodic", "--json"],
    # a coarse mesh: the spatial NLP's cost per iteration is issue 28's, not this test's
    ["optimize", "--intervals", "16", "--json"],
    ["optimize", "--target", "decouple", "--frequency-window", "5:16", "--json"],
])
def test_every_command_runs_on_it(args):
    res = CliRunner().invoke(main, [*args, "--engine", ENGINE])
    assert res.exit_code == 0, res.output + res.stderr
    data = json.loads(res.stdout)
    assert data


def test_table_commands_run_on_it(tmp_path):
    """sweep, pareto, robust, orders and engine draw write their files."""
    runs = [
        ["sweep", "--vary", "mount.engine.k_w=2e5:6e5:3", "--out", str(tmp_path / "s.csv")],
        ["pareto", "--objectives", "mount-force,block_z_amplitude_m", "--points", "2",
         "--intervals", "10", "--out", str(tmp_path / "p.csv")],
        ["robust", "--tolerance", "mount.*.k_w=+-10%", "--samples", "8",
         "--out", str(tmp_path / "r.csv")],
        ["orders", "--speed-rpm", "1000:4000:4", "--out", str(tmp_path / "o.csv")],
        ["engine", "draw", "--out", str(tmp_path / "d.png")],
    ]
    for args in runs:
        res = CliRunner().invoke(main, [*args, "--engine", ENGINE])
        assert res.exit_code == 0, (args, res.output, res.stderr)
    import pandas as pd

    orders = pd.read_csv(tmp_path / "o.csv")
    assert orders["converged"].all()
    sweep = pd.read_csv(tmp_path / "s.csv")
    assert len(sweep) == 3 and sweep["transmitted_force_vector_amplitude_N"].notna().all()


def _engine_text(**replace: str) -> str:
    text = Path(ENGINE).read_text()
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    return text


@pytest.mark.parametrize("old, new, fragment", [
    ("order = 2.0", "order = 0.3", "excitation.1.order = 0.3: must be a multiple of 0.5"),
    ("order = 2.0", "order = 12.0", "excitation.1.order = 12.0: outside the plausible"),
    ("order = 2.0", "order = 0.0", "excitation.1.order = 0.0: outside the plausible"),
    ("force = [0.0, 0.0, 120.0]", 'force = [0.0, 0.0, "120"]',
     "excitation.1.force[2]"),
    ("force = [0.0, 0.0, 120.0]", "force = [0.0, 120.0]", "excitation.1.force has 2"),
    ("force = [0.0, 0.0, 120.0]", "force = [0.0, 0.0, 1e9]", "excitation.1.force.z"),
    ('[source]\nkind = "harmonic"', '[source]\nkind = "harmonik"',
     "source.kind = 'harmonik': unknown source"),
])
def test_bad_descriptions_are_one_line(tmp_path, old, new, fragment):
    path = tmp_path / "e.toml"
    path.write_text(_engine_text(**{old: new}))
    one_line_error(CliRunner().invoke(main, ["modes", "--engine", str(path)]), fragment)


def test_sections_of_other_kinds_are_refused(tmp_path):
    """A crank-train section with the harmonic source, or the harmonic table with the
    crank train, is refused naming the section and the kind it belongs to; the
    harmonic source without its table too."""
    path = tmp_path / "e.toml"
    path.write_text(_engine_text() + "\n[counterweights]\nmass = 0.1\nradius = 0.05\n")
    one_line_error(CliRunner().invoke(main, ["modes", "--engine", str(path)]),
                   "[counterweights]", "crank-train")
    text = (Path(__file__).resolve().parents[1] / "src" / "mountopt" / "data"
            / "inline4-transverse.toml").read_text()
    path.write_text(text + "\n[[excitation]]\norder = 2.0\n")
    one_line_error(CliRunner().invoke(main, ["modes", "--engine", str(path)]),
                   "[excitation]", "harmonic")
    text = _engine_text()
    head = text[:text.index("\n[[excitation]]")]
    path.write_text(head)
    one_line_error(CliRunner().invoke(main, ["modes", "--engine", str(path)]),
                   "[[excitation]]: missing")
    path.write_text(_engine_text(**{'[source]\nkind = "harmonic"':
                                    '[model]\ndof = "planar"\n\n[source]\nkind = "harmonic"'}))
    one_line_error(CliRunner().invoke(main, ["modes", "--engine", str(path)]),
                   "source kind 'harmonic': not with model.dof = 'planar'")
