"""The spatial model's periodic steady state (issue 13, "What must be shown").

1. Reduction: karabulut2012-spatial (the paper's engine, mounts A and B split into a
   front and a rear half, at the crank-axis height) has the planar consistent model's
   (``model.lateral``) roll, bounce and lateral motion, mount forces and load torque to
   solver tolerance; its pitch, yaw and fore-aft motion stay at round-off level.
2. Collocation and shooting agree on inline4-transverse at 3000 r/min with the planar
   test's tolerances (tests/test_periodic.py).
3. A long transient settles onto the collocation orbit.

The periodic solvers are the planar model's, unchanged: the spatial model keeps the
model contract (signals, static_state, state_scale).
"""

from __future__ import annotations

import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.model.mounts import MOUNT_SIDE
from mountopt.solvers.periodic import CYCLE, CollocationSolver, OperatingPoint, ShootingSolver
from mountopt.solvers.simulate import Simulator

RPM = 3000.0
pytestmark = pytest.mark.slow


def collocation_states(solver: CollocationSolver, sol, theta: np.ndarray) -> np.ndarray:
    """The collocation polynomials at any crank angles (rows: the model's states)."""
    theta = np.mod(np.asarray(theta, float), CYCLE)
    nz = solver.model.n_x
    N, d, h = solver.N, solver.d, solver.h
    Z = sol.raw[:-1].reshape(N, d + 1, nz)
    tau = np.concatenate([[0.0], solver.tau])
    k = np.minimum((theta // h).astype(int), N - 1)
    s = theta / h - k
    basis = np.ones((theta.size, d + 1))
    for j in range(d + 1):
        for m in range(d + 1):
            if m != j:
                basis[:, j] *= (s - tau[m]) / (tau[j] - tau[m])
    values = np.einsum("nj,nji->ni", basis, Z[k])
    return np.column_stack([theta, values[:, :nz - 1]])


def outputs_at(model, states: np.ndarray, p: np.ndarray, load: float) -> dict:
    n = states.shape[0]
    u = np.vstack([np.full(n, load), np.zeros(n)])
    y = np.array(model.outputs.map(n)(states.T, p, u))
    return dict(zip(model.output_names, y, strict=True))


# -- 1. reduction ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def reduction():
    op = OperatingPoint.from_rpm(RPM)
    planar_engine = load_engine(None, {"model.formulation": "consistent",
                                       "model.lateral": True})
    spatial_engine = load_engine("karabulut2012-spatial")
    planar = CollocationSolver(build_model(planar_engine)).solve(op)
    spatial = CollocationSolver(build_model(spatial_engine)).solve(op)
    assert planar.converged and spatial.converged
    return planar_engine, spatial_engine, planar.samples(), spatial.samples(), planar, spatial


def test_spatial_paper_engine_reads_table2_like_the_planar_one(reduction):
    """One reading of Table 2: the spatial file's masses, geometry and mounts are the
    planar engine's (the split mounts add up to A and B)."""
    pe, se = reduction[0], reduction[1]
    assert se.powertrain.mass == pe.masses.block_mass
    assert se.powertrain.inertia[0][0] == pe.masses.block_roll_inertia
    assert se.powertrain.centre_of_mass[1:] == [0.0, 0.0]  # on the crank axis
    for key in ("reciprocating", "conrod_inertia", "crank_flywheel_inertia"):
        assert getattr(se.masses, key) == getattr(pe.masses, key)
    assert se.counterweights == pe.counterweights and se.friction == pe.friction
    side_of = {"A": -1.0, "B": 1.0}  # planar u of mount A, B in D/2 (model/mounts.py)
    assert side_of == MOUNT_SIDE
    for side, y in ((s, side_of[s] * pe.mounts.spacing / 2) for s in "AB"):
        pair = [m for m in se.mount if m.name.startswith(side + "_")]
        assert all(m.y == y and m.z == pe.mounts.height for m in pair)
        assert sum(m.k_w for m in pair) == pe.mounts.k
        assert sum(m.c_w for m in pair) == pe.mounts.c
        assert sum(m.k_v for m in pair) == pe.mounts.k_lateral
        assert sum(m.c_v for m in pair) == pe.mounts.c_lateral
        # symmetric about the cylinders' mid-plane
        mid = se.geometry.cylinder_spacing / 2
        assert sorted(round(m.x - mid, 12) for m in pair) == [-0.15, 0.15]


def test_reduction_roll_bounce_lateral(reduction):
    """Same equations in other coordinates: the two collocation solutions (same mesh,
    Newton tolerance 1e-10 on scaled residuals) agree to round-off. Asserted: 1e-8 of
    each signal's peak-to-peak (measured 1e-14), far below any modelling effect."""
    *_, sp, ss, planar, spatial = reduction
    assert np.allclose(sp["crank_angle_rad"], ss["crank_angle_rad"], rtol=0, atol=1e-14)
    pairs = [("roll_rad", ss["block_rx_rad"]), ("bounce_m", ss["block_z_m"]),
             ("lateral_m", ss["block_y_m"]), ("crank_speed_rad_s", ss["crank_speed_rad_s"]),
             ("mount_a_force_N", ss["mount_A_front_force_z_N"] + ss["mount_A_rear_force_z_N"]),
             ("mount_b_force_N", ss["mount_B_front_force_z_N"] + ss["mount_B_rear_force_z_N"]),
             ("mount_a_lateral_force_N",
              ss["mount_A_front_force_y_N"] + ss["mount_A_rear_force_y_N"]),
             ("transmitted_force_N", ss["transmitted_force_z_N"]),
             ("transmitted_lateral_force_N", ss["transmitted_force_y_N"]),
             ("crank_inertia_torque_Nm", ss["crank_inertia_torque_Nm"]),
             ("top_lateral_m", ss["point_top_1_y_m"]), ("top_vertical_m", ss["point_top_1_z_m"]),
             ("side_force_1_N", ss["side_force_1_N"]), ("friction_power_W",
                                                         ss["friction_power_W"])]
    worst = 0.0
    for col, other in pairs:
        err = np.max(np.abs(sp[col] - other)) / np.ptp(sp[col])
        worst = max(worst, err)
        assert err < 1e-8, f"{col}: {err:.2e} of peak-to-peak"
    print(f"largest difference {worst:.2e} of peak-to-peak")
    assert abs(planar.load_torque - spatial.load_torque) < 1e-8 * planar.load_torque


def test_reduction_pitch_yaw_fore_aft_stay_zero(reduction):
    """By symmetry about the mid-plane the excitation has no pitch, yaw or fore-aft
    part: those coordinates stay at round-off (measured 1e-19 rad, 1e-22 m)."""
    ss = reduction[3]
    assert np.max(np.abs(ss["block_ry_rad"])) < 1e-12 * np.ptp(ss["block_rx_rad"])
    assert np.max(np.abs(ss["block_rz_rad"])) < 1e-12 * np.ptp(ss["block_rx_rad"])
    assert np.max(np.abs(ss["block_x_m"])) < 1e-12 * np.ptp(ss["block_z_m"])
    assert np.max(np.abs(ss["transmitted_force_x_N"])) < 1e-9 * np.ptp(
        ss["transmitted_force_z_N"])


# -- 2., 3. the inline four --------------------------------------------------------------
@pytest.fixture(scope="module")
def inline4():
    model = build_model(load_engine("inline4-transverse"))
    solver = CollocationSolver(model)
    sol = solver.solve(OperatingPoint.from_rpm(RPM))
    assert sol.converged, sol.message
    return model, solver, sol


def test_collocation_and_shooting_agree_inline4(inline4):
    """Mount forces over the cycle and the load torque, as tests/test_periodic.py
    asserts them for the planar model: 0.5 % (issue) and the tighter 1e-4 that the mesh
    and integrator errors meet; load within 2e-5. Each force component's error is taken
    relative to its mount's range (the largest peak-to-peak of its three components):
    a component that barely varies (the transmission mount's y force: 1.7 N
    peak-to-peak on a 104 N mean) would otherwise turn the mesh error of the others into
    a large relative figure."""
    model, solver, sol = inline4
    shoot = ShootingSolver(model).solve(OperatingPoint.from_rpm(RPM), warm=sol)
    assert shoot.converged, shoot.message
    states = collocation_states(solver, sol, shoot.theta)
    coll = outputs_at(model, states, sol.params, sol.load_torque)
    worst = 0.0
    for m in model.mount_names:
        cols = [f"mount_{m}_force_{a}_N" for a in "xyz"]
        span = max(np.ptp(shoot.outputs[c].to_numpy()) for c in cols)
        for col in cols:
            err = np.max(np.abs(coll[col] - shoot.outputs[col].to_numpy())) / span
            worst = max(worst, err)
            assert err < 5e-3, f"{col}: differs by {err:.2e} of the mount's range"
            assert err < 1e-4, f"{col}: differs by {err:.2e} of the mount's range"
    rel = abs(sol.load_torque - shoot.load_torque) / abs(shoot.load_torque)
    print(f"mount forces: largest difference {worst:.2e} of the range; load {rel:.2e}")
    assert rel < 1e-3
    assert rel < 2e-5
    a, b = compute_metrics(sol, spectra=False), compute_metrics(shoot, spectra=False)
    for key in ("friction_loss_W", "transmitted_force_z_rms_N", "block_rx_mean_rad"):
        if key in a:
            assert a[key] == pytest.approx(b[key], rel=1e-4), key


def test_transient_settles_onto_collocation_orbit_inline4(inline4):
    """A CVODES run with collocation's load torque, started off the orbit (block +0.02
    mrad in roll and pitch, +5 um up, crank speed +0.1 %), settles onto it.

    The block modes (5.8-12 Hz, damping ratios 0.045-0.09) decay by e in at most
    1 / (0.045 * 2 pi * 5.8 Hz) = 0.6 s = 15 cycles: after 80 cycles by e^-5; the
    crank-speed mode is slow (e-fold ~ I_CR / (d friction torque / d omega), about 100
    cycles as for the planar model), so its 0.1 % shrinks to about 0.05 % -- inside the
    0.1 % of the mean speed, and the mount forces (which change with w^2) by about
    1e-3 of their range; the block's residue (2e-5 rad x e^-5 x 6e4 N/rad) adds 0.01 N
    against ranges of 8-80 N: the issue's 0.5 % holds.
    """
    model, solver, sol = inline4
    T, p = sol.period, sol.params
    load = np.array([sol.load_torque, 0.0])
    n = model.n_q
    x = np.concatenate([[0.0], sol.raw[:model.n_x - 1]])
    x[4] += 2e-5  # 15 % of the roll's peak-to-peak (0.135 mrad)
    x[5] += 2e-5
    x[3] += 5e-6
    x[n] *= 1.001
    approach = Simulator(model, rtol=1e-8, atol=1e-10)
    chunk, n_chunks = 20, 4
    ends, excess = [x[0]], []
    for _ in range(n_chunks):
        x = approach.advance(x, chunk * T, p, load, 1)[-1]
        ends.append(x[0])
        excess.append((ends[-1] - ends[-2]) / (chunk * CYCLE) - 1)
    excess = np.array(excess)
    assert excess[0] > 2e-4  # the perturbation was real
    assert np.all(np.diff(excess) < 0), f"speed excess per chunk {excess}"
    fine = Simulator(model, rtol=1e-10, atol=1e-12)
    per = 1500
    xs = fine.advance(x, 2 * T, p, load, 2 * per)
    theta = xs[:, 0]
    k = np.ceil(theta[0] / CYCLE)
    in_cycle = (theta >= k * CYCLE) & (theta < (k + 1) * CYCLE)
    assert in_cycle.sum() > 0.99 * per
    sim = outputs_at(model, xs[in_cycle], p, load[0])
    coll = outputs_at(model, collocation_states(solver, sol, theta[in_cycle]), p, load[0])
    worst = 0.0
    for m in model.mount_names:
        cols = [f"mount_{m}_force_{a}_N" for a in "xyz"]
        span = max(np.ptp(coll[c]) for c in cols)  # the mount's range, as above
        for col in cols:
            err = np.max(np.abs(sim[col] - coll[col])) / span
            worst = max(worst, err)
            assert err < 5e-3, f"{col}: last cycle differs by {err:.2e} of the range"
    print(f"after {chunk * n_chunks} cycles: speed excess per chunk {excess}, mount "
          f"forces within {worst:.2e} of the range")
    t = np.arange(1, 2 * per + 1) * T / per
    t0, t1 = np.interp([k * CYCLE, (k + 1) * CYCLE], theta, t)
    assert CYCLE / (t1 - t0) == pytest.approx(sol.mean_speed, rel=1e-3)
