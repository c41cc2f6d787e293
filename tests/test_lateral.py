"""The lateral degree of freedom (``model.lateral``, docs/model.md section 12).

* ``model.lateral = false`` is the 3-DOF model; with lateral motion on, the paper
  formulation's lateral equation is one-way coupled when the mounts sit at the crank
  centre's height (``mounts.height = 0``), so its 3-DOF results must not move at all,
  and the consistent formulation tends to the 3-DOF one as the lateral mounts stiffen
  (difference proportional to 1 / k_lateral);
* the lateral free force of the crank train against the textbook balance result
  (counterweights m_u R_u: first order n m_u R_u w^2, none without them), both at
  prescribed constant speed (exact) and in the periodic steady state (argued bound);
* energy conservation and held-crank natural frequencies of the 4-DOF model against
  closed forms, with the mounts above the crank centre (roll-lateral coupling).
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.model.linearise import held_crank_state_matrix
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

FORMS = ("paper", "consistent")
E0 = load_engine()
R, L = E0.geometry.crank_radius, E0.geometry.conrod_length
M_P = E0.masses.reciprocating
LOSSLESS = {
    "gas.file": None, "gas.a": [0.0, 0.0], "gas.b": [0.0],
    "operation.crankcase_pressure": 0.0, "mounts.c": 0.0, "mounts.c_lateral": 0.0,
    "friction.piston_hydrodynamic": 0.0, "friction.piston_dry_coefficient": 0.0,
    "friction.ring_dry_force": 0.0, "friction.main_bearings": 0.0,
    "friction.big_end_bearing": 0.0,
}
W = 3000 * np.pi / 30  # rad/s
#: metrics that depend on the lateral translation by definition
LATERAL_BY_DEFINITION = ("top_lateral", "top_displacement")


def _freeze(d: dict) -> tuple:
    return tuple(sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in d.items()))


@cache
def _model(frozen: tuple):
    overrides = {k: list(v) if isinstance(v, tuple) else v for k, v in frozen}
    return build_model(load_engine(None, overrides))


def model(**overrides):
    return _model(_freeze(overrides))


@cache
def _periodic(frozen: tuple):
    m = _model(frozen)
    sol = CollocationSolver(m).solve(OperatingPoint.from_rpm(3000))
    assert sol.converged, sol.message
    return sol


def periodic(**overrides):
    return _periodic(_freeze(overrides))


def _comparable(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if isinstance(v, float)
            and not k.startswith(LATERAL_BY_DEFINITION)}


# -- 1. the 3-DOF special case -------------------------------------------------------
@pytest.mark.parametrize("form", FORMS)
def test_lateral_false_is_the_three_dof_model(form):
    m = model(**{"model.formulation": form})
    assert m.n_q == 3 and m.n_x == 6 and not m.lateral
    assert not any("lateral_force" in n or n == "x_ddot" for n in m.output_names)
    m4 = model(**{"model.formulation": form, "model.lateral": True})
    assert m4.n_q == 4 and m4.state_names[3] == "x"
    # Same outputs first, in the same order, then the lateral ones.
    assert m4.output_names[:len(m.output_names)] == m.output_names


@pytest.mark.slow
def test_paper_lateral_is_one_way_coupled():
    """Paper formulation, mounts at crank-centre height: the lateral equation reads
    the 3-DOF states but feeds nothing back, so every 3-DOF quantity of the periodic
    steady state is the 3-DOF model's to the Newton tolerance (1e-10 on residuals
    scaled by the state magnitudes; the two solves differ only in round-off and the
    iterates' path: 1e-8 relative is ample, measured ~1e-13)."""
    s3 = periodic(**{"model.formulation": "paper"})
    s4 = periodic(**{"model.formulation": "paper", "model.lateral": True})
    m3, m4 = _comparable(compute_metrics(s3)), _comparable(compute_metrics(s4))
    assert set(m3) <= set(m4)
    worst = 0.0
    for k, v in m3.items():
        scale = max(abs(v), 1e-12)
        if k.endswith("_order_0.5") or "order" in k:  # spectra: relative to the signal
            sig = k.split("_order_")[0]
            scale = max(abs(m3.get(f"{sig}_amplitude_N", m3.get(f"{sig}_amplitude_m",
                                                              m3.get(f"{sig}_amplitude_rad",
                                                                     scale)))), scale)
        worst = max(worst, abs(m4[k] - v) / scale)
    print(f"paper: largest relative change of a 3-DOF metric with lateral on {worst:.1e}")
    assert worst < 1e-8
    a, b = s3.samples(), s4.samples()
    for col in ("mount_a_force_N", "mount_b_force_N", "crank_speed_rad_s", "roll_rad"):
        assert np.max(np.abs(a[col] - b[col])) <= 1e-8 * np.ptp(a[col])


@pytest.mark.slow
def test_consistent_tends_to_three_dof_as_lateral_mounts_stiffen():
    """Consistent formulation: with stiff lateral mounts the block's lateral motion is
    quasi-static, x ~ F_free / k_lat, and couples back through the mechanism's inertia
    at relative order M_lat w^2 / k_lat. The change of the load torque and of the mount
    A force amplitude must therefore fall by ~10x per decade of k_lat (measured), and
    be below 1e-3 at k_lat = 1e9 N/m (M_lat w^2 / k_lat = 8e-3 / 2 mounts)."""
    base = compute_metrics(periodic(**{"model.formulation": "consistent"}))
    diffs = []
    for k in (1e8, 1e9, 1e10):
        s = periodic(**{"model.formulation": "consistent", "model.lateral": True,
                        "mounts.k_lateral": k, "mounts.c_lateral": 0.0})
        m = compute_metrics(s)
        diffs.append(max(abs(m[key] / base[key] - 1) for key in
                         ("load_torque_Nm", "mount_a_force_amplitude_N",
                          "roll_amplitude_rad", "speed_fluctuation")))
    print("consistent: relative change vs 3-DOF at k_lat = 1e8, 1e9, 1e10:",
          ", ".join(f"{d:.2e}" for d in diffs))
    assert diffs[1] < 1e-3
    for coarse, fine in zip(diffs, diffs[1:], strict=False):
        assert 5 < coarse / fine < 20  # first order in 1 / k_lat


# -- 2. the lateral free force --------------------------------------------------------
# Block and crank so heavy that the block stays at rest and the crank speed at the
# state's value (as in test_model_physics' vertical counterweight test).
HEAVY = {**LOSSLESS, "model.lateral": True, "masses.block_mass": 1e9,
         "masses.block_roll_inertia": 1e9, "masses.crank_flywheel_inertia": 1e9}
N_FFT = 256


def _free_force(form: str, m_u: float) -> np.ndarray:
    """Lateral free force (N, +right) over one revolution at constant speed W."""
    m = model(**HEAVY, **{"model.formulation": form, "counterweights.mass": m_u})
    th = 2 * np.pi * np.arange(N_FFT) / N_FFT
    X = np.zeros((8, N_FFT))
    X[0], X[4] = th, W
    Y = np.array(m.outputs.map(N_FFT)(X, m.p0, np.zeros((2, N_FFT))))
    names = m.output_names
    assert np.max(np.abs(Y[names.index("theta_ddot")])) < 1e-6
    return Y[names.index("lateral_free_force_N")]


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("fraction", [1.0, 0.5, 0.0])
def test_lateral_free_force_is_the_counterweights(form, fraction):
    """The pistons move along the cylinder axis, so with the block at rest the crank
    train's lateral force is the counterweights' centrifugal force alone: with
    m_u R_u = f m_p R, ``F(theta) = n f m_p R w^2 sin(theta)`` (counter-clockwise
    crank, counterweight opposite the pin; n = 2 cylinders in phase). Full
    counterweight: the reciprocating masses' first-order force n m_p R w^2, turned
    sideways; none: zero. Tolerance: the heavy block's feedback (n m_p + n m_u) / m_e
    <= 2.8e-9 of the force, and round-off; 1e-8 of m_p R w^2."""
    m_u = fraction * M_P * R / E0.counterweights.radius
    F = _free_force(form, m_u)
    unit = M_P * R * W**2  # 2.35 kN
    th = 2 * np.pi * np.arange(N_FFT) / N_FFT
    np.testing.assert_allclose(F, 2 * fraction * unit * np.sin(th), rtol=0,
                               atol=1e-8 * unit)
    first = 2 * np.abs(np.fft.rfft(F)[1]) / N_FFT
    assert first == pytest.approx(2 * fraction * unit, abs=1e-8 * unit)


@pytest.mark.slow
@pytest.mark.parametrize("form", FORMS)
def test_lateral_first_order_force_in_the_periodic_steady_state(form):
    """The running engine (gas, friction, fluctuating speed, moving block) at 3000
    r/min. Full counterweight: the first-order lateral free force is n m_p R w^2 with
    w the mean speed, up to (a) the speed fluctuation: theta'^2 = w^2 (1 + d)^2 with
    |d| <= s/2 (s = peak-to-peak fluctuation, 4.2 %) mixes the other orders of d into
    order 1 by at most ~s of the force; (b) in the consistent formulation the roll
    (the pistons ride sideways by -s_p phi) and the counterweights' tangential force
    m_u R_u theta'', each bounded below from the solution's own roll and crank
    acceleration. Zero counterweight: (b) alone."""
    unit = M_P * R * W**2
    for fraction in (1.0, 0.0):
        m_u = fraction * M_P * R / E0.counterweights.radius
        sol = periodic(**{"model.formulation": form, "model.lateral": True,
                          "counterweights.mass": m_u})
        met = compute_metrics(sol)
        s = met["speed_fluctuation"]
        w = sol.mean_speed
        o = sol.samples()
        roll_acc = np.max(np.abs(o["phi_ddot"]))
        crank_acc = np.max(np.abs(o["theta_ddot"]))
        coupling = 0.0
        if form == "consistent":
            # n m_p |d2/dt2 (s_p sin phi)| <= n m_p ((R+l) |phi''| + 2 R w_max |phi'|
            # + R w_max^2 |phi|) and n m_u R_u |theta''| (tangential).
            w_max = met["crank_speed_max_rad_s"]
            coupling = 2 * M_P * ((R + L) * roll_acc
                                  + 2 * R * w_max * np.max(np.abs(o["roll_rate_rad_s"]))
                                  + R * w_max**2 * np.max(np.abs(o["roll_rad"])))
            coupling += 2 * m_u * E0.counterweights.radius * crank_acc
        expected = 2 * fraction * M_P * R * w**2
        got = met["lateral_free_force_order_1"]
        print(f"{form}, counterweight {fraction:.0%}: first order {got:.2f} N, "
              f"n m_p R w^2 x f = {expected:.2f} N, bound {s * expected + coupling:.2f} N")
        assert abs(got - expected) <= s * expected + coupling + 1e-9 * unit
        if fraction == 0.0 and form == "paper":
            assert got < 1e-9 * unit  # no free force at all without counterweights
        # (consistent, none: 25 N = 1.1 % of m_p R w^2, the pistons swaying with the
        # block's first-order roll: block motion, not a free force of the crank train.)


# -- 3. energy and natural frequencies ----------------------------------------------
def test_energy_conserved_consistent_lateral():
    """Lossless consistent model with lateral motion and mounts 0.1 m below the crank
    centre (roll and lateral coupled): energy conserved to the integrator tolerance
    (rtol = atol = 1e-12 over ten revolutions; asserted 1e-8 relative, as the 3-DOF
    test)."""
    m = model(**LOSSLESS, **{"model.formulation": "consistent", "model.lateral": True,
                             "mounts.height": -0.1})
    x = ca.SX.sym("x", 8)
    f = m.dynamics(x, m.p0, [0.0, 0.0])
    t_end = 10 * 2 * np.pi / 300.0
    grid = list(np.linspace(0, t_end, 401)[1:])
    intg = ca.integrator("I", "cvodes", {"x": x, "ode": f}, 0.0, grid,
                         {"reltol": 1e-12, "abstol": 1e-12, "max_num_steps": 10**6})
    x0 = np.array([0.3, 0.01, 1e-3, 5e-4, 300.0, 0.5, 0.05, 0.03])
    X = np.hstack([x0[:, None], np.array(intg(x0=x0)["xf"])])
    E = np.array(m.energy.map(X.shape[1])(X, m.p0)).ravel()
    drift = np.max(np.abs(E - E[0])) / E[0]
    print(f"energy drift with lateral motion: {drift:.1e}")
    assert drift < 1e-8


@pytest.mark.parametrize("form", FORMS)
def test_natural_frequencies_with_lateral_motion(form):
    """Closed form in (phi, y, x) with the mounts at height h (crank held at TDC):

        K = [[2 k (D/2)^2 + 2 k_l h^2, 0, -2 k_l h], [0, 2 k, 0], [-2 k_l h, 0, 2 k_l]]

    paper: M = diag(I_C, m_e + 2 m_p, m_e + 2 m_p); consistent: the roll inertia and
    bounce mass of the 3-DOF closed form, lateral mass m_e + 2 m_p (m_e and I_CR include
    the counterweights, Table 2 as the paper states it), and the cross term
    M_phi,x = -2 m_p (R + l) + 2 m_u R_u (pistons above, counterweights below the centre
    move sideways when the block rolls). Eigenvalues of a 6x6 with
    O(1e4) entries: 1e-9 relative."""
    h, k_l = -0.1, 4.0e5
    m = model(**LOSSLESS, **{"model.formulation": form, "model.lateral": True,
                             "mounts.height": h, "mounts.k_lateral": k_l})
    A = held_crank_state_matrix(m)
    k, D = E0.mounts.k, E0.mounts.spacing
    ms, cw = E0.masses, E0.counterweights
    K = np.array([[2 * k * (D / 2) ** 2 + 2 * k_l * h**2, 0, -2 * k_l * h],
                  [0, 2 * k, 0], [-2 * k_l * h, 0, 2 * k_l]])
    if form == "paper":
        M = np.diag([ms.block_roll_inertia, ms.block_mass + 2 * M_P,
                     ms.block_mass + 2 * M_P])
    else:
        I_roll = (ms.block_roll_inertia + ms.crank_flywheel_inertia
                  + 2 * M_P * (R + L) ** 2 + 2 * ms.conrod_inertia)
        m_y = ms.block_mass + 2 * M_P
        c = -2 * M_P * (R + L) + 2 * cw.mass * cw.radius
        M = np.array([[I_roll, 0, c], [0, m_y, 0], [c, 0, m_y]])
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)
    ev = np.linalg.eigvals(A)
    assert np.max(np.abs(ev.real)) < 1e-9 * np.sqrt(w2[-1])
    np.testing.assert_allclose(np.sort(np.abs(ev.imag)), np.sort(np.repeat(np.sqrt(w2), 2)),
                               rtol=1e-9)


@pytest.mark.parametrize("form", FORMS)
def test_modal_closed_forms_match_the_linearised_model(form):
    """``modal.named_modes`` (used for the order map's lines and the optimiser's
    isolation limit) against the eigenvalues of the linearised 4-DOF model, mounts
    0.1 m below the crank centre so that roll and lateral motion are coupled."""
    from mountopt.model.modal import named_modes
    from mountopt.model.params import Params

    m = model(**LOSSLESS, **{"model.formulation": form, "model.lateral": True,
                             "mounts.height": -0.1})
    ev = np.sort(np.abs(np.linalg.eigvals(held_crank_state_matrix(m)).imag))[::2]
    modes = named_modes(Params(m.param_keys, m.p0), form, lateral=True)
    np.testing.assert_allclose([w for _, w in modes], ev, rtol=1e-9)
    assert sorted(n for n, _ in modes) == ["bounce", "lateral", "roll"]


@pytest.mark.slow
def test_order_map_of_lateral_force_and_its_error_on_a_3dof_model():
    from mountopt.runs.orders import order_map

    m4 = model(**{"model.lateral": True})
    sols: list = []
    table = order_map(CollocationSolver(m4), [3000.0], "transmitted_lateral_force",
                      solutions=sols)
    met = compute_metrics(sols[0])
    assert table["transmitted_lateral_force_order_1"].iloc[0] == pytest.approx(
        met["transmitted_lateral_force_order_1"], rel=1e-12)
    with pytest.raises(ValueError, match="model.lateral"):
        order_map(CollocationSolver(model()), [3000.0], "transmitted_lateral_force")


# -- 4. the commands take it -----------------------------------------------------------
@pytest.mark.slow
def test_cli_periodic_and_sweep_with_lateral_motion(tmp_path):
    from click.testing import CliRunner

    from mountopt.cli import main
    from mountopt.runs.sweep import sweep

    r = CliRunner().invoke(main, ["periodic", "--set", "model.lateral=true"])
    assert r.exit_code == 0, r.output
    assert "F_Ax + F_Bx amplitude" in r.output and "force vector RMS" in r.output
    r3 = CliRunner().invoke(main, ["periodic"])
    assert r3.exit_code == 0 and "F_Ax + F_Bx" not in r3.output
    eng = load_engine(None, {"model.lateral": True})
    df = sweep(eng, {"counterweights.mass": [0.0, 0.35, 0.7]}, out=tmp_path / "s.csv",
               jit=False, spectra=True)
    assert df["converged"].all()
    cols = ["transmitted_lateral_force_amplitude_N", "transmitted_force_vector_rms_N",
            "lateral_free_force_amplitude_N", "lateral_amplitude_m"]
    assert df[cols].notna().all().all()
    # Paper formulation, mounts at crank-centre height: the lateral system is linear
    # and driven by the counterweights alone, so its first-order force is proportional
    # to m_u: none without, half at half the mass. The crank motion feels m_u only
    # through the bounce (piston acceleration includes y''), ~1e-4: tolerance 1e-3.
    f1 = df["transmitted_lateral_force_order_1"].to_numpy()
    assert f1[0] < 1e-9 * f1[2]
    assert f1[1] / f1[2] == pytest.approx(0.5, rel=1e-3)


# -- 5. the optimiser takes it ---------------------------------------------------------
@pytest.mark.slow
def test_optimiser_counterweight_tradeoff_matches_periodic_solver_minimum():
    """min transmitted-force vector RMS over the counterweight mass (paper formulation,
    mounts at crank-centre height, lateral mounts equal to the vertical ones). IPOPT's
    optimum must be the minimiser of the periodic solver's own metric (Brent on
    ``compute_metrics``, xatol 1e-6 kg): same mesh and quadrature, so they agree to the
    solvers' tolerances -- IPOPT's 1e-8 on a normalised gradient with curvature ~2
    (unit variable) and the Brent tolerance: 1e-5 kg. Physics: the first-order vertical
    force goes as (1 - f), the lateral one as f (f = m_u R_u / m_p R), 90 deg apart;
    both directions have the same mass (m_e + 2 m_p), stiffness and damping, so their
    transmissibilities are equal and the vector RMS is smallest at f = 1/2 -- the
    paper's suggestion -- up to the vertical-only second order (orthogonal in the RMS,
    so it does not move the minimiser) and the speed fluctuation's coupling: 2e-3."""
    from scipy.optimize import minimize_scalar

    from mountopt.design import OptimizationSpec, optimize

    eng = load_engine(None, {"model.lateral": True})
    full = M_P * R / E0.counterweights.radius
    metric = "transmitted_force_vector_rms_N"
    spec = OptimizationSpec(target=f"min:{metric}", free=["cw_mass"],
                            bounds={"counterweights.mass": (0.0, full)},
                            max_fluctuation=None, max_static_roll=None,
                            max_static_bounce=None, isolation=False, damping_ratio=None)
    res = optimize(eng, spec)
    assert res.converged, res.status
    m_opt = res.design["counterweights.mass"]
    m = model(**{"model.lateral": True})
    solver = CollocationSolver(m)
    op = OperatingPoint.from_rpm(3000)
    warm = periodic(**{"model.lateral": True})

    def value(mu):
        sol = solver.solve(op, m.params({"counterweights.mass": mu}), warm=warm)
        assert sol.converged
        return compute_metrics(sol, spectra=False)[metric]

    brent = minimize_scalar(value, bounds=(0.3 * full, 0.7 * full), method="bounded",
                            options={"xatol": 1e-6})
    print(f"vector RMS optimum: IPOPT {m_opt:.6f} kg ({res.iterations} iterations), "
          f"Brent {brent.x:.6f} kg, fraction {m_opt / full:.4f}")
    assert abs(m_opt - brent.x) < 1e-5
    assert res.metrics_optimum[0][metric] == pytest.approx(brent.fun, rel=1e-9)
    assert m_opt / full == pytest.approx(0.5, abs=2e-3)


@pytest.mark.slow
def test_isolation_limit_covers_the_lateral_mode():
    """With lateral motion, the default isolation constraint bounds all three block
    modes: minimum transmitted force with k, c, k_lat free at 1200 r/min (limit 14.1 Hz
    = order 1 / sqrt 2). Checked at the optimum with the closed-form modes."""
    from mountopt.design import OptimizationSpec, optimize
    from mountopt.model.modal import named_modes
    from mountopt.model.params import Params

    eng = load_engine(None, {"model.lateral": True, "mounts.height": -0.1})
    spec = OptimizationSpec(free=["k", "c", "k_lat"], speeds_rpm=[1200.0],
                            max_fluctuation=None)
    res = optimize(eng, spec, n_intervals=20)
    assert res.converged, res.status
    labels = [c["constraint"] for c in res.constraint_report]
    assert any("[lateral]" in c for c in labels) and any("[coupled]" in c for c in labels)
    m = build_model(res.engine_optimum)
    modes = named_modes(Params(m.param_keys, m.p0), "paper", lateral=True)
    limit = 1200 / 60 / np.sqrt(2)  # Hz
    # IPOPT's constraint tolerance on the scaled minors (1e-8) moves a frequency by
    # far less than 1e-6 of the limit.
    assert max(w for _, w in modes) / (2 * np.pi) <= limit * (1 + 1e-6)
    print("modes at the optimum (Hz):", [(n, round(w / 2 / np.pi, 3)) for n, w in modes])


@pytest.mark.slow
def test_collocation_and_shooting_agree_with_lateral_motion():
    """The two periodic methods, generalised to the 8-state model, on the fully coupled
    case (consistent formulation, mounts 0.1 m below the crank centre) at 3000 r/min.
    Tolerances as in test_periodic's 3-DOF comparison: mesh error of 60 x 4 Legendre
    (~3e-6 relative, docs/periodic.md) plus CVODES (rtol 1e-10) and the shooting
    Newton tolerance (1e-8 on the scaled defect); the friction-loss integrand jumps at
    the dead centres, so metrics are compared to 1e-4 and the load torque to 2e-5."""
    from mountopt.solvers.periodic import ShootingSolver

    over = {"model.formulation": "consistent", "model.lateral": True, "mounts.height": -0.1}
    m = model(**over)
    coll = periodic(**over)
    shoot = ShootingSolver(m).solve(OperatingPoint.from_rpm(3000))
    assert shoot.converged, shoot.message
    assert abs(coll.load_torque / shoot.load_torque - 1) < 2e-5
    mc, ms = compute_metrics(coll), compute_metrics(shoot)
    for key in ("transmitted_lateral_force_rms_N", "transmitted_force_rms_N",
                "lateral_free_force_order_1", "transmitted_lateral_force_order_1",
                "lateral_amplitude_m", "transmitted_force_vector_rms_N"):
        assert mc[key] == pytest.approx(ms[key], rel=1e-4), key
    # The state at theta = 0 (a node of the mesh and the first shooting sample), each
    # state relative to its range over the cycle.
    z_c = coll.raw[:m.n_x - 1]
    z_s = shoot.states[0, 1:]
    span = np.ptp(shoot.states[:, 1:], axis=0)
    dz = np.max(np.abs(z_c - z_s) / span)
    print(f"lateral model: load torque {coll.load_torque:.8f} vs {shoot.load_torque:.8f} "
          f"N m; z(0) {dz:.1e} of the ranges")
    assert dz < 1e-4
