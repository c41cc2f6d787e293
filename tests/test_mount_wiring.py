"""Mount models in the engine models (issue 15, item 2): Kelvin-Voigt unchanged bit for
bit, internal states through periodic, simulate, metrics and sweeps, validation."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from mountopt.cli import main
from mountopt.description.engine import EngineError, load_engine
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint
from mountopt.solvers.simulate import Simulator

#: The hydromount of examples/ (tuned near 10 Hz), on both planar mounts.
HYDRAULIC = {"mounts.model": "hydraulic", "mounts.piston_area": 5e-3,
             "mounts.compliance_upper": 8e-11, "mounts.compliance_lower": 1e-8,
             "mounts.track_inertance": 2e6, "mounts.track_resistance": 1.2e8}


def _spatial_explicit_kv(engine):
    return {f"mount.{m.name}.model_{d}": "kelvin-voigt" for m in engine.mount for d in "uvw"}


@pytest.mark.parametrize("name", ["karabulut2012", "inline4-transverse"])
def test_explicit_kelvin_voigt_equals_the_default_bit_for_bit(name):
    """Writing kelvin-voigt for every mount changes nothing: the same parameter vector,
    no internal states, dynamics and outputs equal at random states, the same periodic
    solution to the last bit."""
    e0 = load_engine(name)
    explicit = {"mounts.model": "kelvin-voigt"} if e0.model.dof == "planar" else \
        _spatial_explicit_kv(e0)
    e1 = e0.with_values(explicit)
    m0, m1 = build_model(e0), build_model(e1)
    assert m1.n_internal == 0 and m1.state_names == m0.state_names
    assert m1.param_keys == m0.param_keys and np.array_equal(m1.p0, m0.p0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.normal(0, 1, m0.n_x) * m0.state_scale
        x[m0.n_q] = 300.0
        u = np.array([20.0, 0.0])
        assert np.array_equal(np.array(m0.dynamics(x, m0.p0, u)),
                              np.array(m1.dynamics(x, m1.p0, u)))
        assert np.array_equal(np.array(m0.outputs(x, m0.p0, u)),
                              np.array(m1.outputs(x, m1.p0, u)))
    op = OperatingPoint.from_rpm(3000)
    s0 = CollocationSolver(m0, n_intervals=24).solve(op)
    s1 = CollocationSolver(m1, n_intervals=24).solve(op)
    assert s0.converged and s1.converged
    assert np.array_equal(s0.states, s1.states) and s0.load_torque == s1.load_torque


@pytest.fixture(scope="module")
def hydraulic_periodic():
    model = build_model(load_engine().with_values(HYDRAULIC))
    sol = CollocationSolver(model, n_intervals=200).solve(OperatingPoint.from_rpm(3000))
    return model, sol.require_converged()


def test_hydraulic_states_in_the_model(hydraulic_periodic):
    model, sol = hydraulic_periodic
    assert model.n_q == 3 and model.n_internal == 4 and model.n_x == 10
    assert model.state_columns[-4:] == ["mount_a_y_track_m", "mount_a_w_track_m_s",
                                        "mount_b_y_track_m", "mount_b_w_track_m_s"]
    assert sol.n_q == 3
    table = sol.samples()
    assert "mount_a_w_track_m_s" in table and np.isfinite(table.to_numpy()).all()
    metrics = compute_metrics(sol)
    assert np.isfinite(metrics["transmitted_force_amplitude_N"])
    # The crank-speed column is where the model contract says (mean ~ 3000 r/min).
    assert sol.mean_speed == pytest.approx(3000 * np.pi / 30, rel=1e-9)


def test_periodic_equals_transient_with_hydraulic_mounts(hydraulic_periodic):
    """CVODES started on the collocation state at the first sample, run for the period T under
    the solution's load torque, returns to it, and passes through every sample state:
    the collocation orbit (mesh 200 x 4, Newton 1e-10) is the ODE's, internal states
    included. Agreement to 1e-5 of each state's range over the cycle: the collocation
    error is ~1e-5 at 120 intervals of the smallest range (the track's flow, the fluid
    nearly blocked at 3000 r/min), falling 16x per halving of the mesh (order 4:
    4.5e-5 at 60), so ~1.3e-6 here; CVODES at rtol 1e-10 is far below."""
    model, sol = hydraulic_periodic
    sim = Simulator(model, rtol=1e-10, atol=1e-14)
    u = np.array([sol.load_torque, 0.0])
    x0 = sol.states[0].copy()
    # sample 0 is not at theta = 0: integrate to each sample time from sample 0.
    t = sol.time - sol.time[0]
    n = 16
    idx = np.linspace(0, len(t) - 1, n).astype(int)[1:]
    x = x0
    t_prev = 0.0
    span = np.ptp(sol.states, axis=0)
    span[span == 0] = 1.0
    worst = 0.0
    for i in idx:
        x = sim.advance(x, t[i] - t_prev, sol.params, u, 1)[-1]
        t_prev = t[i]
        ref = sol.states[i].copy()
        diff = (x - ref)
        diff[0] = np.remainder(diff[0] + np.pi, 4 * np.pi) - np.pi  # theta
        worst = max(worst, float(np.max(np.abs(diff[1:]) / span[1:])))
    assert worst < 1e-5
    # one full period back to the start
    x_end = sim.advance(x, sol.period - t_prev, sol.params, u, 1)[-1]
    assert np.max(np.abs(x_end[1:] - x0[1:]) / span[1:]) < 1e-5


def test_sweep_over_a_hydraulic_parameter():
    """A model parameter is an engine key like any other: swept without rebuilding."""
    from mountopt.runs.sweep import sweep

    df = sweep(load_engine().with_values(HYDRAULIC),
               vary={"mounts.track_inertance": [1e6, 4e6]}, speeds_rpm=[3000])
    assert len(df) == 2 and df["converged"].all()
    assert df["transmitted_force_amplitude_N"].nunique() == 2


@pytest.mark.parametrize("setting, message", [
    ("mounts.model=maxwell", "mounts.k1: missing"),
    ("mounts.k1=1e5", "mounts.k1 = 100000.0: not used with mounts.model"),
    ("mounts.model=rubber", 'mounts.model = "rubber"'),
])
def test_bad_mount_model_keys_are_one_line_errors(setting, message):
    result = CliRunner().invoke(main, ["engine", "show", "--set", setting])
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("mountopt: error: ")
    assert message in lines[0]


def test_spatial_mount_model_validation():
    e = load_engine("inline4-transverse")
    with pytest.raises(EngineError, match=r"^mount\.engine\.compliance_upper_w: missing"):
        e.with_values({"mount.engine.model_w": "hydraulic",
                       "mount.engine.piston_area_w": 5e-3})
    with pytest.raises(EngineError, match=r"^mount\.engine\.tau2_u: missing"):
        e.with_values({"mount.engine.model_u": "maxwell", "mount.engine.k1_u": 1e4,
                       "mount.engine.tau1_u": 1e-3, "mount.engine.k2_u": 1e4})


# -- energy of the whole engine with mount models ----------------------------------------
LOSSLESS_PLANAR = {
    "gas.file": None, "gas.a": [0.0, 0.0], "gas.b": [0.0], "operation.crankcase_pressure": 0.0,
    "mounts.c": 0.0, "friction.piston_hydrodynamic": 0.0,
    "friction.piston_dry_coefficient": 0.0, "friction.ring_dry_force": 0.0,
    "friction.main_bearings": 0.0, "friction.big_end_bearing": 0.0,
    "model.formulation": "consistent",
}
DECOUPLER = {"mounts.decoupler_inertance": 1e5, "mounts.decoupler_resistance": 2e7,
             "mounts.decoupler_gap": 2e-6, "mounts.decoupler_stiffness": 1e13}
MAXWELL = {"mounts.model": "maxwell", "mounts.k1": 1e5, "mounts.tau1": 2e-3,
           "mounts.k2": 5e4, "mounts.tau2": 2e-4}


def _spatial_lossless():
    e = load_engine("inline4-transverse")
    o = {"gas.file": None, "gas.a": [0.0, 0.0], "gas.b": [0.0],
         "operation.crankcase_pressure": 0.0, "friction.piston_hydrodynamic": 0.0,
         "friction.piston_dry_coefficient": 0.0, "friction.ring_dry_force": 0.0,
         "friction.main_bearings": 0.0, "friction.big_end_bearing": 0.0}
    for m in e.mount:
        o.update({f"mount.{m.name}.c_{d}": 0.0 for d in "uvw"})
    o.update({"mount.engine.model_w": "hydraulic",
              **{f"mount.engine.{k.split('.')[1]}_w": v for k, v in HYDRAULIC.items()
                 if k != "mounts.model"},
              "mount.transmission.model_u": "maxwell", "mount.transmission.k1_u": 4e4,
              "mount.transmission.tau1_u": 2e-3})
    return e.with_values(o)


@pytest.mark.parametrize("case", ["planar maxwell", "planar hydraulic+decoupler",
                                  "spatial hydraulic + maxwell"])
def test_engine_energy_falls_by_exactly_what_the_mounts_dissipate(case):
    """Gas, friction, load and the dampers c off: the engine's energy T + V + the
    mounts' stored energy falls by exactly the work dissipated in the mount models
    (branch dashpots, track and decoupler resistances), integrated alongside by CVODES
    (rtol 1e-12): the balance holds to 1e-6 of the dissipated work (observed 2-5e-8: the
    integration error, ~1e-11 of the crank's 3600-7300 J), and the energy never rises
    (the check could fail: a sign error in the generalised force makes the mounts a
    source). Ten crank revolutions from a displaced block."""
    import casadi as ca

    from mountopt.model.mount_states import mount_states
    from mountopt.model.mounts import mount_displacements

    if case.startswith("planar"):
        mounts = MAXWELL if "maxwell" in case else {**HYDRAULIC, **DECOUPLER}
        engine = load_engine().with_values({**LOSSLESS_PLANAR, **mounts})
    else:
        engine = _spatial_lossless()
    model = build_model(engine)
    ms = mount_states(engine)
    x = ca.SX.sym("x", model.n_x)
    from mountopt.model.params import Params

    P = Params(model.param_keys, model.p0) if engine.model.dof == "planar" else dict(
        zip(model.param_keys, model.p0, strict=True))
    n = model.n_q
    s = x[2 * n:]
    power = 0
    if engine.model.dof == "planar":
        ys = mount_displacements(x[2], x[1], P["mounts.spacing"])
        vs = mount_displacements(x[n + 2], x[n + 1], P["mounts.spacing"])
        defl = dict(zip(("a", "b"), zip(ys, vs, strict=True), strict=True))
    else:
        from mountopt.model.spatial import layout
        from mountopt.model.spatial import mounts as sm

        specs = {m.name: m for m in layout.mounts(engine, P)}
        defl = {}
        for d in ms.directions:
            name, axis = d.label.rsplit("_", 1)
            i = "uvw".index(axis)
            m = specs[name]
            defl[d.label] = (sm.local(m, sm.deflection(m, x[1:4], x[4:7]))[i],
                             sm.local(m, sm.deflection(m, x[n + 1:n + 4], x[n + 4:n + 7]))[i])
    for d in ms.directions:
        par = {k: P[key] for k, key in d.keys.items()}
        z = [s[i] for i in range(d.slice.start, d.slice.stop)]
        power += d.model.dissipation(defl[d.label][0], defl[d.label][1], z, par)
    w = ca.SX.sym("w")  # the dissipated work
    ode = ca.vertcat(model.dynamics(x, model.p0, [0.0, 0.0]), power)
    t_end = 10 * 2 * np.pi / 300.0
    intg = ca.integrator("I", "cvodes", {"x": ca.vertcat(x, w), "ode": ode}, 0.0,
                         list(np.linspace(0, t_end, 201)[1:]),
                         {"reltol": 1e-12, "abstol": 1e-14, "max_num_steps": 10**6})
    x0 = np.zeros(model.n_x + 1)
    x0[n] = 300.0
    if engine.model.dof == "planar":
        x0[1], x0[2] = 5e-3, 2e-3
    else:
        x0[1:7] = [1e-3, -1e-3, 2e-3, 5e-3, -3e-3, 2e-3]
    X = np.hstack([x0[:, None], np.array(intg(x0=x0)["xf"])])
    E = np.array(model.energy.map(X.shape[1])(X[:-1], model.p0)).ravel()
    W = X[-1]
    print(f"E0 {E[0]:.6g} J, dissipated {W[-1]:.4g} J, balance "
          f"{np.max(np.abs(E[0] - E - W)) / W[-1]:.2e}")
    assert W[-1] > 0.05  # J dissipated (1.2-2.6 J: the block's ~1 J and what the crank feeds)
    assert np.all(np.diff(E) <= 1e-9 * E[0])  # never a source
    assert np.max(np.abs(E[0] - E - W)) < 1e-6 * W[-1]
