"""The periodic steady state: what must be shown (issue 3) for the periodic solvers.

1. collocation, shooting and a long transient simulation agree at 3000 r/min;
2. collocation converges with the mesh at the order theory predicts;
3. a linear special case matches the closed-form forced response of an oscillator;
4. a solve that cannot converge says so and yields no metrics;
5. warm starts save Newton iterations and change nothing in the answer;
6. speed and load operating points are the same steady state seen from two sides;
7. a continuation over speeds shows the paper's Figure 8 trends.

Every tolerance below is argued from the numerics (mesh, integrator and Newton
tolerances); the measured values quoted in comments come from this machine's runs.
"""

from __future__ import annotations

import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.metrics import compute_metrics, order_spectrum
from mountopt.model import build_model
from mountopt.solvers.periodic import (
    CYCLE,
    MESSAGES,
    CollocationSolver,
    NotConvergedError,
    OperatingPoint,
    ShootingSolver,
)
from mountopt.solvers.periodic.continuation import continuation
from mountopt.solvers.simulate import Simulator

RPM = 3000.0
#: Dry (Coulomb) friction off: the right-hand side is then analytic in the states and
#: the crank angle, the setting the collocation convergence theory is about.
SMOOTH = {"friction.ring_dry_force": 0.0, "friction.piston_dry_coefficient": 0.0}


# -- helpers ---------------------------------------------------------------------------
def collocation_states(solver: CollocationSolver, sol, theta: np.ndarray) -> np.ndarray:
    """The collocation solution itself (its degree-d polynomials) at any crank angles.

    Returns rows (theta, phi, y, theta_dot, phi_dot, y_dot) at ``theta mod 4 pi``: each
    interval's polynomial through its start node and its d collocation points, i.e. the
    continuous solution the collocation equations define (no extra interpolation error).
    """
    theta = np.mod(np.asarray(theta, float), CYCLE)
    N, d, h = solver.N, solver.d, solver.h
    Z = sol.raw[:-1].reshape(N, d + 1, 6)
    tau = np.concatenate([[0.0], solver.tau])
    k = np.minimum((theta // h).astype(int), N - 1)
    s = theta / h - k
    basis = np.ones((theta.size, d + 1))
    for j in range(d + 1):
        for m in range(d + 1):
            if m != j:
                basis[:, j] *= (s - tau[m]) / (tau[j] - tau[m])
    values = np.einsum("nj,nji->ni", basis, Z[k])
    return np.column_stack([theta, values[:, :5]])


def outputs_at(model, states: np.ndarray, p: np.ndarray, load: float) -> dict:
    """Model outputs (by name) at state rows, with the load torque as input."""
    n = states.shape[0]
    u = np.vstack([np.full(n, load), np.zeros(n)])
    y = np.array(model.outputs.map(n)(states.T, p, u))
    return dict(zip(model.output_names, y, strict=True))


def orders(errors: np.ndarray) -> np.ndarray:
    """Observed orders log2(e_N / e_2N) of errors on meshes doubling in size."""
    errors = np.asarray(errors)
    return np.log2(errors[:-1] / errors[1:])


# -- shared models and solutions (built once per module) ---------------------------------
@pytest.fixture(scope="module")
def model():
    return build_model(load_engine())


@pytest.fixture(scope="module")
def solver(model):
    return CollocationSolver(model)


@pytest.fixture(scope="module")
def sol3000(solver):
    sol = solver.solve(OperatingPoint.from_rpm(RPM))
    assert sol.converged, sol.message
    return sol


@pytest.fixture(scope="module")
def shooting3000(model, sol3000):
    # One shooting solve for the whole file (several seconds), seeded by collocation.
    sol = ShootingSolver(model).solve(OperatingPoint.from_rpm(RPM), warm=sol3000)
    assert sol.converged, sol.message
    return sol


# -- 1. three methods agree --------------------------------------------------------------
@pytest.mark.slow
def test_collocation_and_shooting_agree(model, solver, sol3000, shooting3000):
    """Mount forces over the cycle and the load torque agree at 3000 r/min.

    Both are compared at the same crank angles: the shooting samples (720, uniform),
    where the collocation polynomials are evaluated exactly. Expected difference: the
    collocation mesh error (120 intervals; test_mesh_convergence: ~1e-5 of the
    peak-to-peak force between the nodes, ~1e-6 relative in the load torque) plus the
    shooting error (CVODES rtol 1e-10, Newton tol 1e-8 on the scaled defect). The
    issue's tolerances (0.5 % of peak-to-peak, 0.1 % of the load) are asserted, and
    a 50x tighter bound that such mesh and integrator errors still meet (measured:
    forces 1e-5 of p-p, load 6.4e-7).
    """
    shoot = shooting3000
    assert np.allclose(np.diff(shoot.theta), CYCLE / shoot.theta.size)  # uniform grid
    states = collocation_states(solver, sol3000, shoot.theta)
    coll = outputs_at(model, states, sol3000.params, sol3000.load_torque)
    for col in ("mount_a_force_N", "mount_b_force_N"):
        ref = shoot.outputs[col].to_numpy()
        err = np.max(np.abs(coll[col] - ref)) / np.ptp(ref)
        assert err < 5e-3, f"{col}: differs by {err:.2e} of peak-to-peak"
        assert err < 1e-4, f"{col}: differs by {err:.2e} of peak-to-peak"
    # The collocation samples are the collocation points themselves (non-uniform).
    assert np.allclose(collocation_states(solver, sol3000, sol3000.theta)[:, 1:],
                       sol3000.states[:, 1:], rtol=0, atol=1e-12)
    rel = abs(sol3000.load_torque - shoot.load_torque) / abs(shoot.load_torque)
    assert rel < 1e-3
    assert rel < 2e-5
    assert shoot.mean_speed == pytest.approx(RPM * np.pi / 30, rel=1e-8)
    # Time means and RMS values: each method's own quadrature (Radau, order 2d-1 per
    # interval; periodic trapezoid, spectral) of solutions 1e-5 apart (measured <= 8e-6,
    # friction loss: its integrand jumps at every dead centre).
    a, b = compute_metrics(sol3000, spectra=False), compute_metrics(shoot, spectra=False)
    for key in ("friction_loss_W", "roll_mean_rad", "bounce_mean_m", "mount_a_force_mean_N",
                "mount_b_force_mean_N", "mount_a_force_rms_N", "mount_b_force_rms_N",
                "transmitted_force_rms_N"):
        assert a[key] == pytest.approx(b[key], rel=1e-4), key


@pytest.mark.slow
def test_transient_settles_onto_collocation_orbit(model, solver, sol3000):
    """A plain CVODES run with collocation's load torque settles onto its orbit.

    Start: the collocation state at theta = 0 with the crank speed +0.3 %, roll +5 mrad
    (8x its amplitude) and bounce +0.5 mm (10x). The block modes settle in ~25 cycles
    (mount damping ratios 0.22 roll, 0.33 bounce); the crank-speed mode is slow: it
    relaxes with the time constant I_CR / (d friction torque / d omega) ~ 4 s, about
    100 cycles at 3000 r/min (measured: 101 per e-fold). Settling from +2 % to 1e-5 would
    take ~750 cycles; from +0.3 % the 200 cycles run here leave 4e-4 of speed and
    2.5e-4 of peak-to-peak force, well inside the tolerances (speed 0.1 %, forces
    0.5 %). The approach runs at rtol 1e-8 (its error is damped by the attractor: it
    only moves the state the last cycles start from); the compared cycles at 1e-10.
    """
    target = sol3000.mean_speed
    T = sol3000.period
    load = np.array([sol3000.load_torque, 0.0])
    p = sol3000.params
    x = np.concatenate([[0.0], sol3000.raw[:5]])
    x[1] += 5e-3
    x[2] += 5e-4
    x[3] *= 1.003
    approach = Simulator(model, rtol=1e-8, atol=1e-10)
    chunk, n_chunks = 25, 8
    theta_ends, excess = [x[0]], []
    for _ in range(n_chunks):
        x = approach.advance(x, chunk * T, p, load, 1)[-1]
        theta_ends.append(x[0])
        # Mean speed over the chunk (relative to target). Chunks end at multiples of
        # the period, so intracycle speed fluctuation cancels.
        excess.append((theta_ends[-1] - theta_ends[-2]) / (chunk * CYCLE) - 1)
    excess = np.array(excess)
    assert excess[0] > 1e-3  # the perturbation was real
    assert np.all(np.diff(excess) < 0), f"speed excess per chunk {excess}"
    # Aitken's delta-squared on the last three chunks removes the geometric slow mode:
    # what is left estimates the settled speed offset. Expected: collocation's load
    # error (6.4e-7) times the speed's relative sensitivity to load (~6) = 3.7e-6 (a
    # 4000-cycle run at rtol 1e-10 settles at +3.6e-6); plus the extrapolation's bias,
    # since the slow mode is not exactly geometric (its rate varies with the excess:
    # ~3e-6 here) and the approach's rtol 1e-8 (~1e-6): together < 1e-5. Measured
    # -2.7e-7 (+4.6e-7 with the approach at rtol 1e-10).
    e0, e1, e2 = excess[-3:]
    ratio = (e2 - e1) / (e1 - e0)
    assert 0 < ratio < 1
    settled_offset = e2 - (e2 - e1) ** 2 / ((e2 - e1) - (e1 - e0))
    assert abs(settled_offset) < 3e-5, (
        f"extrapolated speed offset {settled_offset:.2e}; slow mode: "
        f"{-chunk / np.log(ratio):.0f} cycles per e-fold")
    # Two cycles at the collocation-grade tolerances; the last full cycle in theta.
    fine = Simulator(model, rtol=1e-10, atol=1e-12)
    n_per_cycle = 2000
    xs = fine.advance(x, 2 * T, p, load, 2 * n_per_cycle)
    t = np.arange(1, 2 * n_per_cycle + 1) * T / n_per_cycle
    theta = xs[:, 0]
    k = np.ceil(theta[0] / CYCLE)
    in_cycle = (theta >= k * CYCLE) & (theta < (k + 1) * CYCLE)
    assert in_cycle.sum() > 0.99 * n_per_cycle
    sim = outputs_at(model, xs[in_cycle], p, load[0])
    # The collocation solution at the same crank angles (theta mod 4 pi).
    coll = outputs_at(model, collocation_states(solver, sol3000, theta[in_cycle]), p,
                      load[0])
    for col in ("mount_a_force_N", "mount_b_force_N"):
        err = np.max(np.abs(sim[col] - coll[col])) / np.ptp(coll[col])
        assert err < 5e-3, f"{col}: last cycle differs by {err:.2e} of peak-to-peak"
    # Mean speed of that cycle from its start and end times (theta is smooth; linear
    # interpolation between outputs 2e-5 s apart errs by ~1e-8 relative).
    t_start, t_end = np.interp([k * CYCLE, (k + 1) * CYCLE], theta, t)
    mean_speed = CYCLE / (t_end - t_start)
    assert mean_speed == pytest.approx(target, rel=1e-3)


# -- 2. mesh convergence -----------------------------------------------------------------
MESHES = (15, 30, 60, 120)
REFERENCE_MESH = 480  # 4x the finest: its error is 4^-4..4^-6 of the N = 120 error
ERROR_FLOOR = 1e-9  # Newton tol 1e-10 on scaled residuals: errors below are noise
DEGREE = 3  # explicit: the study must not follow a change of the default degree
THEORY = {"radau": 2 * DEGREE - 1, "legendre": 2 * DEGREE}  # order at mesh points


def mesh_study(model, scheme: str) -> dict:
    """Errors against REFERENCE_MESH of the load torque (relative), of the state at
    theta = 0 (a mesh point; max over the states, each by its typical magnitude) and
    of mount A's force on a uniform grid (between nodes; relative to peak-to-peak)."""
    op = OperatingPoint.from_rpm(RPM)
    grid = np.linspace(0, CYCLE, 720, endpoint=False)

    def run(n):
        s = CollocationSolver(model, n_intervals=n, degree=DEGREE, scheme=scheme)
        sol = s.solve(op)
        assert sol.converged, f"{scheme} N={n}: {sol.message}"
        force = outputs_at(model, collocation_states(s, sol, grid), sol.params,
                           sol.load_torque)["mount_a_force_N"]
        return sol, force, s.variable_scale()[:5]

    ref, f_ref, scale = run(REFERENCE_MESH)
    err = {"load": [], "state": [], "force": []}
    for n in MESHES:
        sol, force, _ = run(n)
        err["load"].append(abs(sol.load_torque / ref.load_torque - 1))
        err["state"].append(np.max(np.abs(sol.raw[:5] - ref.raw[:5]) / scale))
        err["force"].append(np.max(np.abs(force - f_ref)) / np.ptp(f_ref))
    return {k: np.array(v) for k, v in err.items()}


def check_orders(err: dict, scheme: str) -> None:
    """Observed orders against theory, from N = 30 on.

    N = 15 (h = 0.84 rad, wider than the combustion pressure pulse) is pre-asymptotic
    and only reported. Mesh-point quantities (the state at theta = 0 and the load
    torque, which the cycle-time condition ties to the time state at the last node)
    must show the superconvergent order 2d-1 (Radau) or 2d (Legendre), less 0.5 for
    the next term of the error expansion; pairs whose finer error is below the Newton
    floor are skipped. Between the nodes the polynomials' own error, order d+1 = 4,
    governs the force on the uniform grid: its mean order over 30..120 must be >= 3.5.
    """
    p = THEORY[scheme]
    for key in ("load", "state"):
        e = err[key]
        obs = orders(e)
        for i in range(1, len(obs)):
            if e[i + 1] < ERROR_FLOOR:
                continue
            assert obs[i] >= p - 0.5, (
                f"{scheme} {key}: errors {e} -> orders {np.round(obs, 2)}, theory {p}")
    e = err["force"]
    mean_order = np.log2(e[1] / e[3]) / 2
    assert mean_order >= DEGREE + 0.5, f"{scheme} force: errors {e} -> orders {orders(e)}"


@pytest.fixture(scope="module")
def smooth_model():
    return build_model(load_engine(None, SMOOTH))


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["radau", "legendre"])
def test_mesh_convergence_order(smooth_model, scheme):
    """Smooth engine (dry friction off): the theoretical orders.

    Measured (radau): load 2.9 / 5.4 / 4.9, state 5.3 / 5.8 / 5.1, force 4.1 / 3.4 /
    4.1; (legendre): load 6.2 / 7.0 / -, state 6.0 / 6.5 / 6.1, force 4.1 / 3.3 / 4.0.
    """
    err = mesh_study(smooth_model, scheme)
    check_orders(err, scheme)
    # The default mesh (120 intervals) is accurate far beyond the tests' needs.
    assert err["load"][-1] < 1e-6 and err["force"][-1] < 1e-4


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "dry friction: sgn(piston speed) (tanh over 1 mm/s, ~1e-4 rad of crank angle) "
    "jumps at every TDC/BDC and |side force| has kinks, so the right-hand side is not "
    "smooth on the mesh scale and the design order is lost. Measured radau orders "
    "15->30->60->120: load 1.2 / 3.4 / 3.35, state 5.35 / 4.9 / 3.5, force 4.1 / 3.5 "
    "/ 3.85 (errors at N = 120: load 6.4e-7, state 3.1e-6, force 1.0e-5 of p-p)"))
def test_mesh_convergence_order_paper_engine(model):
    """The paper's engine with dry friction: the design order is NOT observed."""
    check_orders(mesh_study(model, "radau"), "radau")


# -- 3. linear special case --------------------------------------------------------------
#: Gas, crankcase pressure and all friction off, (almost) massless pistons and conrods,
#: a crank so heavy that its speed is constant: the counterweights (m_u at R_u, pi from
#: the pins, both pins in phase) then push the block vertically with the centrifugal
#: force 2 m_u R_u w^2 cos(theta + phi + pi) through the crank centre (no roll moment).
#: With phi = 0 the bounce equation is linear:
#:   (m_e + 2 m_p) y'' + 2 c y' + 2 k y = -2 m_u R_u w^2 cos(w t).
LINEAR = {
    "gas.file": None, "gas.a": [0.0, 0.0], "gas.b": [0.0],
    "operation.crankcase_pressure": 0.0,
    "friction.piston_hydrodynamic": 0.0, "friction.piston_dry_coefficient": 0.0,
    "friction.ring_dry_force": 0.0, "friction.main_bearings": 0.0,
    "friction.big_end_bearing": 0.0,
    "masses.reciprocating": 1e-9, "masses.conrod_inertia": 0.0,
    "masses.crank_flywheel_inertia": 1e6,
}


@pytest.fixture(scope="module")
def linear_case():
    engine = load_engine(None, LINEAR)
    return engine, CollocationSolver(build_model(engine))


@pytest.mark.parametrize("rpm", [600.0, 780.0, 3000.0])
def test_linear_forced_response(linear_case, rpm):
    """Bounce = closed-form steady response of a damped oscillator, roll = 0.

    Below (600), at (780: sqrt(2k/m_e)/2 pi = 13.0 Hz) and above (3000 r/min) the
    bounce resonance. Tolerance 1e-4 of the amplitude: the only errors are the mesh
    error of cubic collocation on a single harmonic (between the nodes ~ h^4 times a
    small constant, h = pi/30: measured 1.3e-7) and the residual nonlinearity, which
    comes from the 1e-9 kg pistons alone (relative size ~1e-9: roll ~1e-13 rad, crank
    speed constant to ~1e-13). A wrong mass, stiffness, damping or force factor would
    show at >= 1e-3.
    """
    engine, solver = linear_case
    sol = solver.solve(OperatingPoint.from_rpm(rpm))
    assert sol.converged, sol.message
    w = rpm * np.pi / 30
    k, c = engine.mounts.k, engine.mounts.c
    m_eff = engine.masses.block_mass + 2 * engine.masses.reciprocating
    F0 = 2 * engine.counterweights.mass * engine.counterweights.radius * w**2
    Y = -F0 / (2 * k - m_eff * w**2 + 2j * c * w)  # y = Re(Y exp(i w t))
    amplitude = abs(Y)
    assert amplitude == pytest.approx(F0 / np.hypot(2 * k - m_eff * w**2, 2 * c * w))
    # Constant crank speed, so theta = w t and the response is a function of theta.
    assert np.ptp(sol.states[:, 3]) / w < 1e-9
    y_exact = np.real(Y * np.exp(1j * sol.theta))
    v_exact = np.real(1j * w * Y * np.exp(1j * sol.theta))
    assert np.max(np.abs(sol.states[:, 2] - y_exact)) < 1e-4 * amplitude
    assert np.max(np.abs(sol.states[:, 5] - v_exact)) < 1e-4 * w * amplitude
    # The metrics pipeline: engine order 1 (once per revolution) carries it all...
    spectrum = order_spectrum(sol, sol.states[:, 2], np.array([0.5, 1.0, 1.5, 2.0]))
    assert spectrum[1] == pytest.approx(amplitude, rel=1e-4)
    assert np.max(spectrum[[0, 2, 3]]) < 1e-6 * amplitude
    # ...and (max - min)/2 over the samples misses the peak by at most the sampling
    # error 1 - cos(gap/2) (gap: the largest spacing of the collocation points).
    metrics = compute_metrics(sol, spectra=False)
    gap = np.max(np.diff(np.concatenate([sol.theta, [sol.theta[0] + CYCLE]])))
    assert amplitude * (1 - (1 - np.cos(gap / 2)) - 1e-4) <= metrics[
        "bounce_amplitude_m"] <= amplitude * (1 + 1e-4)
    # No roll excitation: the mount displacement from roll is negligible.
    spacing = engine.mounts.spacing
    assert np.max(np.abs(sol.states[:, 1])) * spacing / 2 < 1e-8 * amplitude


# -- 4. non-convergence ------------------------------------------------------------------
@pytest.fixture(scope="module")
def coarse_solver(model):
    # A coarse mesh keeps the 50 failing Newton iterations cheap (on the default mesh
    # they take several seconds); whether a solve can converge does not depend on it.
    return CollocationSolver(model, n_intervals=8)


@pytest.mark.parametrize("op", [
    # 500 N m is far above the largest torque the engine makes (~40 N m at 800 r/min):
    # no periodic state with positive crank speed exists (Newton runs to max_iter).
    OperatingPoint(load_torque_Nm=500.0),
    # 1e6 r/min: inertia forces ~1e5 times the design's; Newton stalls at a round-off
    # floor (scaled residual ~5e-9, 50x the tolerance 1e-10).
    OperatingPoint.from_rpm(1e6),
], ids=["load-500Nm", "speed-1e6rpm"])
def test_failed_solve_is_reported_not_converged(coarse_solver, op):
    """A solve that fails says so, explains why, and yields no metric numbers."""
    sol = coarse_solver.solve(op)
    assert sol.converged is False
    assert sol.message and sol.message != "converged"
    if sol.iterations < coarse_solver.max_iter:  # stopped early: must not blame max_iter
        assert "max_iter" not in sol.message, sol.message
    metrics = compute_metrics(sol)
    assert metrics["converged"] is False and metrics["message"] == sol.message
    numbers = {k: v for k, v in metrics.items()
               if isinstance(v, int | float | np.number) and not isinstance(v, bool)}
    assert numbers == {}
    assert set(metrics) == {"converged", "status", "message", "method"}
    assert metrics["status"] == sol.status and sol.status in MESSAGES
    with pytest.raises(NotConvergedError, match="did not converge"):
        sol.require_converged()


# -- 5. warm start -----------------------------------------------------------------------
def test_warm_start_saves_iterations_same_answer(model, solver, sol3000):
    """From the k = 2.5e5 solution to k = 2.6e5 N/m: fewer Newton iterations (measured
    cold 4, warm 3), the same solution. Both stop at scaled residual <= 1e-10 with
    quadratic convergence, so they differ by far less than the 1e-8 (in units of each
    unknown's typical size) asserted; measured 8e-14."""
    p = model.params({"mounts.k": 2.6e5})
    op = OperatingPoint.from_rpm(RPM)
    cold = solver.solve(op, params=p)
    warm = solver.solve(op, params=p, warm=sol3000)
    assert cold.converged and warm.converged
    assert warm.iterations < cold.iterations, (cold.iterations, warm.iterations)
    diff = np.abs(cold.raw - warm.raw) / solver.variable_scale()
    assert np.max(diff) < 1e-8
    assert warm.load_torque == pytest.approx(cold.load_torque, rel=1e-9)
    # The step mattered: the static roll under the load alone moves by k's 4 %.
    moved = np.abs(warm.raw - sol3000.raw) / solver.variable_scale()
    assert np.max(moved) > 1e-2


# -- 6. speed and load operating points --------------------------------------------------
def test_speed_and_load_points_consistent(solver, sol3000):
    """3000 r/min -> load L; load L -> mean speed 3000 r/min, and the same states.

    Same equations and mesh, only the unknown changes (M_Q or T): the two solutions
    coincide to Newton's tolerance (1e-10 scaled), far below the 1e-6 asserted.
    """
    by_load = solver.solve(OperatingPoint(load_torque_Nm=sol3000.load_torque))
    assert by_load.converged, by_load.message
    assert by_load.mean_speed == pytest.approx(RPM * np.pi / 30, rel=1e-6)
    diff = np.abs(by_load.raw[:-1] - sol3000.raw[:-1]) / solver.variable_scale()[:-1]
    assert np.max(diff) < 1e-6


# -- 7. continuation over speed ------------------------------------------------------------
@pytest.mark.slow
def test_continuation_over_speed_figure8_trend(solver):
    """800..5000 r/min: all converge; load torque and speed fluctuation fall with speed.

    Paper, Figure 8: friction grows with speed while the gas work per cycle does not,
    so the load the engine carries falls; the crank's inertia smooths the gas torque
    better at high speed, so the fluctuation (max - min)/mean falls (measured 70 % at
    800 to 1.4 % at 5000 r/min).
    """
    speeds = np.linspace(800.0, 5000.0, 9)
    sols = list(continuation(solver, [OperatingPoint.from_rpm(r) for r in speeds]))
    assert all(s.converged for s in sols), [s.message for s in sols]
    mean_rpm = np.array([s.mean_speed * 30 / np.pi for s in sols])
    np.testing.assert_allclose(mean_rpm, speeds, rtol=1e-9)
    load = np.array([s.load_torque for s in sols])
    fluctuation = np.array([compute_metrics(s, spectra=False)["speed_fluctuation"]
                            for s in sols])
    assert np.all(np.diff(load) < 0), load
    assert np.all(np.diff(fluctuation) < 0), fluctuation
