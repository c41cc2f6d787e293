"""The design optimiser: what must be shown (issue "design optimisation").

1. On a box of two free variables (k and c) the optimum is at least as good as every
   feasible point of a brute-force grid over the same box, and sits where the grid
   says it should -- once with every constraint off (interior optimum in k, c on its
   bound) and once with the practitioner constraints on (optimum on a vertex of the
   static-roll and roll-damping limits).
2. CasADi's derivatives of the metrics (periodic steady state solved inside) agree
   with central finite differences of the periodic solver to 1e-5 relative, and the
   NLP's own objective and constraint functions have the same reduced gradient.
3. With the counterweight mass free, the optimiser recovers the balancing rule
   m_u R_u = m_p R for minimum first-order vertical force (idealised engine), and
   on the full engine deviates from it by an amount bounded by the residual
   first-order force at m_u R_u = m_p R.
4. The NLP's objective at the optimum equals the metric of the independent periodic
   re-solve to the interpolation error between the two definitions.

All problems use a 30-interval mesh (the metric definitions of the NLP, of
``compute_metrics`` and of the grids then coincide; the default 60 is not needed to
test the optimiser). Measured values quoted in comments come from this machine.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.design import OptimizationSpec, optimize
from mountopt.design.problem import DesignProblem, lowest_excitation_order, squared_term
from mountopt.design.sensitivity import metric_function
from mountopt.metrics import compute_metrics
from mountopt.model import build_model
from mountopt.model.modal import damping_ratios, natural_frequencies, static_deflection
from mountopt.model.params import Params
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

N = 30
RPM = 3000.0
OP = OperatingPoint.from_rpm(RPM)
#: Every built-in constraint switched off.
NO_CONSTRAINTS = dict(max_fluctuation=None, max_static_roll=None, max_static_bounce=None,
                      isolation=False, damping_ratio=None)
FRICTION_OFF = {f"friction.{k}": 0.0 for k in (
    "piston_hydrodynamic", "piston_dry_coefficient", "ring_dry_force", "main_bearings",
    "big_end_bearing")}
#: Cylinder pressure constant at the crankcase pressure (101.325 kPa = A_0 / 2): no gas
#: force on the pistons.
GAS_OFF = {"gas.file": None, "gas.a": [202.65, 0.0], "gas.b": [0.0]}
#: A flywheel so heavy that the crank's absolute speed is constant (paper formulation:
#: the speed relative to the rolling block still fluctuates by 0.15 %, the roll rate,
#: against 4.3 % at the engine's own 0.08 kg m^2; 8e-7 before issue 11's eq 19).
HUGE_FLYWHEEL = {"masses.crank_flywheel_inertia": 1000.0}
#: Rounding-level agreement of objectives that are equal in exact arithmetic: IPOPT
#: stops at tol 1e-8 on the scaled KKT conditions of a baseline-normalised objective
#: (objective and constraint violations O(1e-8)), the NLP's node-interpolated outputs
#: differ from compute_metrics' sample-state outputs by O(h^5) (measured 1.5e-8
#: relative on the transmitted force amplitude at N = 30), the periodic solves stop at
#: a 1e-10 scaled residual. Together O(1e-7); 1e-6 leaves a factor of ten.
OBJ_RTOL = 1e-6


@pytest.fixture(scope="module")
def engine():
    return load_engine()


@pytest.fixture(scope="module")
def setup(engine):
    """Model, 30-interval solver and the baseline steady state at 3000 r/min."""
    model = build_model(engine)
    solver = CollocationSolver(model, n_intervals=N)
    base = solver.solve(OP)
    assert base.converged, base.message
    return model, solver, base


# -- 1. optimum against a brute-force grid ---------------------------------------------
def grid_metrics(setup, ks, cs):
    """compute_metrics (and the solution) at every (k, c) of the grid, warm-started
    row by row from the baseline."""
    model, solver, base = setup
    out = {}
    row_warm = base
    for k in ks:
        warm = row_warm
        for j, c in enumerate(cs):
            sol = solver.solve(OP, params=model.params({"mounts.k": k, "mounts.c": c}),
                               warm=warm)
            assert sol.converged, (k, c, sol.message)
            warm = sol
            if j == 0:
                row_warm = sol
            out[k, c] = (compute_metrics(sol, spectra=False), sol)
    return out


def feasible(engine, model, sol, spec: OptimizationSpec) -> bool:
    """The NLP's built-in constraints of ``spec``, evaluated for a grid point."""
    P = Params(model.param_keys, sol.params)
    formulation = engine.model.formulation
    phi, y = static_deflection(P, sol.load_torque)
    if spec.max_static_roll is not None and abs(phi) > spec.max_static_roll:
        return False
    if spec.max_static_bounce is not None and abs(y) > spec.max_static_bounce:
        return False
    if spec.damping_ratio is not None:
        lo, hi = spec.damping_ratio
        if not all(lo <= z <= hi for z in damping_ratios(P, formulation)):
            return False
    if spec.isolation:
        f_max = lowest_excitation_order(engine) * RPM / 60 / math.sqrt(2)
        if np.max(natural_frequencies(P, formulation)) > 2 * np.pi * f_max:
            return False
    assert spec.max_fluctuation is None  # not evaluated here: keep it off
    return True


def check_against_grid(engine, setup, spec, result, ks, cs):
    """The optimum beats every feasible grid point and sits by the grid argmin."""
    model = setup[0]
    assert result.converged, result.message
    metric = result.objective_metrics[0]
    grid = grid_metrics(setup, ks, cs)
    values = {kc: m[metric] for kc, (m, sol) in grid.items()
              if feasible(engine, model, sol, spec)}
    assert len(values) >= 10, "too few feasible grid points to mean anything"
    k_best, c_best = min(values, key=values.get)
    f_grid = values[k_best, c_best]
    # The re-solved metric at the optimum (compute_metrics, like the grid).
    f_opt = result.metrics_optimum[0][metric]
    assert f_opt <= f_grid * (1 + OBJ_RTOL), (f_opt, f_grid)
    # ... and it is a real improvement on most of the grid, not a tie with everything.
    assert f_opt < np.median(list(values.values()))
    k_opt, c_opt = result.design["mounts.k"], result.design["mounts.c"]
    for opt, best, axis, var in ((k_opt, k_best, ks, "mounts.k"),
                                 (c_opt, c_best, cs, "mounts.c")):
        cell = axis[1] - axis[0]
        assert abs(opt - best) <= cell * (1 + 1e-9), (var, opt, best, cell)
        for bound in (axis[0], axis[-1]):  # on a bound: the grid's argmin is there too
            if abs(opt - bound) <= 1e-6 * cell:
                assert best == bound, (var, opt, best)
    return f_opt, f_grid, (k_best, c_best)


FREE_BOUNDS = {"mounts.k": (1.0e5, 4.0e5), "mounts.c": (2500.0, 3500.0)}


@pytest.fixture(scope="module")
def free_box(engine):
    """No constraints, k in [1e5, 4e5] N/m, c in [2500, 3500] N s/m. With this much
    damping the transmitted force amplitude has an interior minimum in k (the damper
    force c y' dominates at 50 Hz and is smallest for a mid stiffness); c goes to its
    lower bound. Measured: k = 183 551 N/m, c = 2500, F = 148.02 N (baseline 119.8 N
    at c = 2000, outside this box)."""
    spec = OptimizationSpec(bounds=FREE_BOUNDS, **NO_CONSTRAINTS)
    return spec, optimize(engine, spec, n_intervals=N)


@pytest.mark.slow
def test_optimum_beats_grid_without_constraints(engine, setup, free_box):
    spec, result = free_box
    ks = np.linspace(*FREE_BOUNDS["mounts.k"], 7)
    cs = np.linspace(*FREE_BOUNDS["mounts.c"], 7)
    f_opt, f_grid, best = check_against_grid(engine, setup, spec, result, ks, cs)
    # The interior optimum in k is a genuine one (measured grid argmin k = 2e5 at
    # c = 2500; 148.02 N against 148.06 N on the grid) ...
    assert ks[0] < result.design["mounts.k"] < ks[-1]
    assert result.design["mounts.c"] == pytest.approx(FREE_BOUNDS["mounts.c"][0], rel=1e-8)
    # ... and a local minimum along k: 1 % either side is worse.
    model, solver, _ = setup
    k_opt = result.design["mounts.k"]
    for k in (0.99 * k_opt, 1.01 * k_opt):
        sol = solver.solve(OP, params=model.params({"mounts.k": k, "mounts.c": 2500.0}),
                           warm=result.optimum_solutions[0])
        assert compute_metrics(sol, spectra=False)["transmitted_force_amplitude_N"] > f_opt


CONSTRAINED_BOUNDS = {"mounts.k": (1.0e5, 2.0e5), "mounts.c": (200.0, 800.0)}


@pytest.fixture(scope="module")
def constrained_box(engine):
    """The default constraints except the speed-fluctuation limit (it hardly depends on
    k and c and sits at its baseline value; evaluating it on a grid would be a knife
    edge). Softer, less damped mounts transmit less, so the optimum is the vertex of
    |static roll| <= 0.01 rad (k >= M_Q / (2 (D/2)^2 0.01) = 123 400 N/m) and roll
    damping ratio >= 0.05 (c >= 321 N s/m there)."""
    spec = OptimizationSpec(bounds=CONSTRAINED_BOUNDS, max_fluctuation=None)
    return spec, optimize(engine, spec, n_intervals=N)


@pytest.mark.slow
def test_optimum_beats_feasible_grid_with_constraints(engine, setup, constrained_box):
    spec, result = constrained_box
    ks = np.linspace(*CONSTRAINED_BOUNDS["mounts.k"], 7)
    cs = np.linspace(*CONSTRAINED_BOUNDS["mounts.c"], 7)
    check_against_grid(engine, setup, spec, result, ks, cs)
    active = {c["constraint"] for c in result.constraint_report if c["active"]}
    assert any(a.startswith("|static roll|") for a in active), active
    assert "damping ratio roll >= 0.05" in active
    assert all(c["satisfied"] for c in result.constraint_report)
    assert result.design["mounts.k"] == pytest.approx(123_400, rel=1e-3)
    assert result.design["mounts.c"] == pytest.approx(320.7, rel=1e-3)
    # The optimum satisfies the constraints as compute_metrics/modal evaluate them too
    # (to IPOPT's feasibility tolerance: 1e-8 on (phi^2 - lim^2)/lim^2).
    model = setup[0]
    sol = result.optimum_solutions[0]
    P = Params(model.param_keys, sol.params)
    phi, _ = static_deflection(P, sol.load_torque)
    assert abs(phi) <= 0.01 * (1 + 1e-7)
    assert min(damping_ratios(P, engine.model.formulation)) >= 0.05 * (1 - 1e-7)


# -- 4. NLP objective against the independent re-solve ----------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("which", ["free_box", "constrained_box"])
def test_nlp_objective_equals_resolved_metric(request, setup, which):
    """The NLP's amplitude is (hi - lo)/2 of epigraph bounds on outputs interpolated
    from the nodes of IPOPT's collocation unknowns; compute_metrics takes
    (max - min)/2 of outputs evaluated at the interpolated sample states of a Newton
    re-solve. Three differences:

    * output definition: max and min of two signals that differ by at most delta
      differ by at most delta. delta is O(h^5) in general, and vanishes to rounding
      for the transmitted force, which is linear in the states (measured 1e-13 N);
    * IPOPT's tolerance: the epigraph rows (g_i - hi) / max|g| <= 0 hold to 1e-8, so
      hi and lo may each miss the extreme sample by 1e-8 max|g| (max|g|/amplitude is
      1.3 and 3.0 here), possibly more where IPOPT's own gradient scaling loosens a
      row; measured -1.5e-8 and -7.3e-8 relative (the NLP value is the lower one);
    * the collocation residual of IPOPT's point against the re-solve's 1e-10: below
      1e-9 in the scaled unknowns.

    Hence OBJ_RTOL = 1e-6 on top of delta.
    """
    _, result = request.getfixturevalue(which)
    model, solver, _ = setup
    metric = result.objective_metrics[0]
    nlp_value = result.objective_optimum * result.metrics_baseline[0][metric]
    resolved = result.metrics_optimum[0][metric]
    sol = result.optimum_solutions[0]
    Xn, _, last = solver.nodes_function(sol.raw)
    n = Xn.shape[1]
    U = np.vstack([np.full(n, float(last)), np.zeros(n)])
    Yn = np.array(model.outputs.map(n)(Xn, sol.params, U))
    col = model.output_names.index("transmitted_force_N")
    interpolated = solver.to_samples(Yn[col][:, None])[:, 0]
    direct = sol.outputs["transmitted_force_N"].to_numpy()
    delta = np.max(np.abs(interpolated - direct))
    assert delta < 1e-9 * np.max(np.abs(direct))  # linear in the states
    assert abs(nlp_value - resolved) <= delta + OBJ_RTOL * resolved, (nlp_value, resolved)


# -- 2. derivatives against finite differences ------------------------------------------
FD_KEYS = ["mounts.k", "mounts.c", "counterweights.mass", "masses.crank_flywheel_inertia"]
FD_METRICS = ["transmitted_force_amplitude_N", "transmitted_force_rms_N", "speed_fluctuation",
              "top_displacement_amplitude_m", "load_torque_Nm", "transmitted_force_order_1",
              "roll_amplitude_rad"]
#: Max/min metrics and the signals whose argmax/argmin must not switch within the FD
#: stencil (the metrics are smooth only while the extreme sample stays the same).
EXTREME_SIGNALS = {
    "transmitted_force_amplitude_N": ["transmitted_force_N"],
    "speed_fluctuation": ["crank_speed_rad_s"],
    "top_displacement_amplitude_m": ["top_lateral_m", "top_vertical_m"],
    "roll_amplitude_rad": ["roll_rad"],
}
#: Relative FD step. Central differences: truncation ~ (h/x)^2 x^3 f'''/(6 f), about
#: 1e-10 relative here (measured errors fall as h^2 from 1e-3 to 1e-5: e.g. the order-1
#: force w.r.t. the counterweight, whose elasticity is -151 near its minimum, 4.4e-5 at
#: 1e-4 and 4.4e-7 at 1e-5); rounding ~ eps_f / (h/x) with eps_f ~ 1e-14 the relative
#: accuracy of a metric from a Newton solve converged to a 1e-12 scaled residual, about
#: 1e-9. A step of 1e-3 already moves the argmax sample of several signals.
FD_STEP = 1e-5
#: Derivatives are compared as elasticities e = (x / f) df/dx. Tolerance 1e-5 relative,
#: with a floor at |e| = 1e-3 (FD noise is absolute in e; derivatives that small -- the
#: speed fluctuation w.r.t. k, e = 3e-5 -- are checked to 1e-8 absolute).
FD_RTOL, E_FLOOR = 1e-5, 1e-3


def extreme_indices(sol, columns, period_samples):
    """(argmax, argmin) of each column modulo ``period_samples``."""
    s = sol.samples()
    return [(int(np.argmax(s[c])) % period_samples, int(np.argmin(s[c])) % period_samples)
            for c in columns]


@pytest.fixture(scope="module")
def fd(engine, setup):
    """AD Jacobian of metric_function and FD Jacobian of solve + compute_metrics."""
    model, solver, base = setup
    x0 = np.array([float(engine.get(k)) for k in FD_KEYS])
    f = metric_function(solver, FD_KEYS, FD_METRICS, OP, base.raw)
    v = ca.MX.sym("v", len(FD_KEYS))
    jac = ca.Function("metric_jacobian", [v], [ca.jacobian(f(v), v)])
    value = np.array(f(x0)).ravel()
    J_ad = np.array(jac(x0))
    # The paper's engine repeats every revolution (identical cylinders firing 2 pi
    # apart): samples i and i + n/2 are equal to rounding, a tie that is no switch.
    n = base.theta.size
    period_samples = n // 2 if lowest_excitation_order(engine) == 1 else n
    ref = {m: extreme_indices(base, cols, period_samples)
           for m, cols in EXTREME_SIGNALS.items()}
    J_fd = np.zeros_like(J_ad)
    J_fd_fn = np.zeros_like(J_ad)
    switches = []
    for j, key in enumerate(FD_KEYS):
        h = FD_STEP * x0[j]
        vals, fn_vals = [], []
        for sign in (1, -1):
            x = x0.copy()
            x[j] += sign * h
            sol = solver.solve(OP, params=model.params(dict(zip(FD_KEYS, x, strict=True))),
                               warm=base)
            assert sol.converged, sol.message
            m = compute_metrics(sol)
            vals.append([m[name] for name in FD_METRICS])
            fn_vals.append(np.array(f(x)).ravel())
            for name, cols in EXTREME_SIGNALS.items():
                if extreme_indices(sol, cols, period_samples) != ref[name]:
                    switches.append((name, key, sign))
        J_fd[:, j] = (np.array(vals[0]) - np.array(vals[1])) / (2 * h)
        J_fd_fn[:, j] = (fn_vals[0] - fn_vals[1]) / (2 * h)
    return dict(x0=x0, value=value, J_ad=J_ad, J_fd=J_fd, J_fd_fn=J_fd_fn,
                switches=switches, base_metrics=compute_metrics(base), f=f)


def elasticity(J, x0, value):
    return J * x0[None, :] / value[:, None]


@pytest.mark.slow
def test_metric_function_values_are_compute_metrics(fd):
    """Same samples, same quadrature: values agree to the O(h^5) interpolation
    difference of the outputs (measured <= 5e-9 relative: top displacement)."""
    for name, v in zip(FD_METRICS, fd["value"], strict=True):
        assert v == pytest.approx(fd["base_metrics"][name], rel=1e-7), name


@pytest.mark.slow
def test_fd_stencil_does_not_switch_extreme_sample(fd):
    assert fd["switches"] == []


@pytest.mark.slow
def test_derivatives_match_finite_differences(fd):
    e_ad = elasticity(fd["J_ad"], fd["x0"], fd["value"])
    e_fd = elasticity(fd["J_fd"], fd["x0"], fd["value"])
    tol = FD_RTOL * np.maximum(np.abs(e_fd), E_FLOOR)
    bad = [(FD_METRICS[i], FD_KEYS[j], e_ad[i, j], e_fd[i, j])
           for i, j in zip(*np.nonzero(np.abs(e_ad - e_fd) > tol), strict=True)]
    assert not bad, bad
    # Each variable matters to some metric (the test is not vacuous), e.g. the flywheel
    # to the speed fluctuation (e = -0.97) and the counterweight to the first-order
    # force (e = -151: it is near its minimum at m_u = m_p).
    assert np.all(np.max(np.abs(e_ad), axis=0) > 0.1)
    i, j = FD_METRICS.index("speed_fluctuation"), FD_KEYS.index(
        "masses.crank_flywheel_inertia")
    # Eq (19) on the absolute crank acceleration (issue 11): theta' (relative to the
    # rolling block) swings with the reduced inertia I_CR I_C / (I_CR + I_C), e = -I_C/(I_C + I_CR).
    assert e_ad[i, j] == pytest.approx(-2.4 / (2.4 + 0.08), abs=0.01)


@pytest.mark.slow
def test_implicit_derivative_matches_fd_of_same_function(fd):
    """The same check against FD of metric_function itself (isolates CasADi's
    implicit-function derivative through the rootfinder from the definitions)."""
    e_ad = elasticity(fd["J_ad"], fd["x0"], fd["value"])
    e_fd = elasticity(fd["J_fd_fn"], fd["x0"], fd["value"])
    assert np.all(np.abs(e_ad - e_fd) <= FD_RTOL * np.maximum(np.abs(e_fd), E_FLOOR))


@pytest.mark.slow
def test_nlp_reduced_gradient_matches_metric_function(engine, setup, fd):
    """The NLP's own functions (full space: design s, collocation unknowns, lifted
    partial sums) give the same reduced gradient as metric_function.

    Target RMS force and user constraints on the load torque and the first-order
    force: all built from lifted sums (equalities), so the non-design unknowns y are
    fixed by the equalities G(s, y) = 0 and df/ds = f_s - f_y G_y^-1 G_s (implicit
    function theorem), evaluated at the baseline point the NLP starts from.
    """
    spec = OptimizationSpec(
        target="min:transmitted_force_rms_N", free=["k", "c", "cw_mass", "flywheel"],
        constraints=[("load_torque_Nm", "<=", 100.0),
                     ("transmitted_force_order_1", "<=", 100.0)], **NO_CONSTRAINTS)
    pr = DesignProblem(engine, spec, n_intervals=N)
    nv, n_eq = pr.nv, pr.n_eq
    grad_f = np.array(pr.nlpsol.get_function("nlp_grad_f")(pr.x0, pr.constraint_values)[1]
                      ).ravel()
    jac_g = np.array(ca.densify(
        pr.nlpsol.get_function("nlp_jac_g")(pr.x0, pr.constraint_values)[1]))
    assert jac_g.shape == (n_eq + 2, pr.x0.size) and n_eq == pr.x0.size - nv
    G_s, G_y = jac_g[:n_eq, :nv], jac_g[:n_eq, nv:]
    dy_ds = -np.linalg.solve(G_y, G_s)
    rows = np.vstack([grad_f, jac_g[n_eq:]])  # objective, then the two constraints
    red = rows[:, :nv] + rows[:, nv:] @ dy_ds
    # Back to physical units: s -> value (linear or logarithmic over the bounds),
    # objective / baseline RMS, constraint rows (expr - value) / max(|value|, |base|).
    sym = ca.SX.sym("s")
    dv_ds = np.array([float(ca.Function("d", [sym], [ca.jacobian(var.from_unit(sym), sym)])(
        var.to_unit(var.baseline))) for var in pr.variables])
    base = pr.base_metrics[0]
    # A lone RMS target is minimised as (rms / rms_0)^2 (docs/optimize.md, section 2):
    # at the baseline its derivative is 2 d(rms)/ds / rms_0.
    assert squared_term(pr.available["transmitted_force_rms_N"], 1)
    scales = [base["transmitted_force_rms_N"] / 2, max(100.0, abs(base["load_torque_Nm"])),
              max(100.0, abs(base["transmitted_force_order_1"]))]
    red_phys = red / dv_ds[None, :] * np.array(scales)[:, None]
    assert [v.key for v in pr.variables] == FD_KEYS
    names = ["transmitted_force_rms_N", "load_torque_Nm", "transmitted_force_order_1"]
    J = fd["J_ad"][[FD_METRICS.index(m) for m in names]]
    # Same discretisation and definitions: agreement to the linear solves' rounding.
    assert np.allclose(red_phys, J, rtol=1e-6, atol=1e-9 * np.max(np.abs(J))), (red_phys, J)


# -- 3. counterweight balancing rule ----------------------------------------------------
def first_order_phasor(sol) -> complex:
    """Complex engine-order-1 amplitude of the transmitted force (2 c_2 over the
    cycle): compute_metrics' transmitted_force_order_1 is its modulus."""
    v = sol.outputs["transmitted_force_N"].to_numpy()
    phase = np.exp(-2j * np.pi * 2 * sol.time / sol.period)
    return complex(2 * np.sum(sol.dt_weights * v * phase) / sol.period)


def balance_case(overrides: dict):
    """The NLP optimum of m_u for minimum order-1 force, and the linear prediction.

    The order-1 phasor of the transmitted force is (nearly) linear in m_u:
    F(m) = r + a (m - m_0), m_0 = m_p R / R_u = 0.7 kg, a the transmitted force per kg
    of counterweight, r everything else at m_0. Minimising |F| over real m gives
    m* - m_0 = -Re(conj(a) r) / |a|^2, hence |m* - m_0| <= |r| / |a|; with
    |a| >= (|F(0)| - |r|) / m_0 (triangle inequality) this is bounded by
    m_0 |F(m_0)| / (|F(0)| - |F(m_0)|): two periodic solves, no fitted constant.
    """
    engine = load_engine(None, overrides)
    m0 = engine.masses.reciprocating * engine.geometry.crank_radius / (
        engine.counterweights.radius)
    assert engine.counterweights.mass == pytest.approx(m0)
    spec = OptimizationSpec(target="min:transmitted_force_order_1", free=["cw_mass"],
                            **NO_CONSTRAINTS)
    result = optimize(engine, spec, n_intervals=N)
    assert result.converged, result.message
    model = build_model(engine)
    solver = CollocationSolver(model, n_intervals=N)
    at_m0 = result.baseline_solutions[0]
    at_zero = solver.solve(OP, params=model.params({"counterweights.mass": 0.0}), warm=at_m0)
    assert at_zero.converged
    r = first_order_phasor(at_m0)
    a = (r - first_order_phasor(at_zero)) / m0
    return dict(
        m0=m0, m_opt=result.design["counterweights.mass"],
        m_lin=m0 - (np.conj(a) * r).real / abs(a) ** 2,
        F_min_lin=abs(r - a * (np.conj(a) * r).real / abs(a) ** 2),
        bound=m0 * abs(r) / (abs(first_order_phasor(at_zero)) - abs(r)),
        F_m0=result.metrics_baseline[0]["transmitted_force_order_1"], F_r=abs(r),
        F_opt=result.metrics_optimum[0]["transmitted_force_order_1"])


@pytest.mark.slow
@pytest.mark.parametrize("formulation", ["paper", "consistent"])
def test_counterweight_recovers_balancing_rule_idealised(formulation):
    """Crank speed constant (huge flywheel), no friction, no gas: the only first-order
    vertical force is the rotating/reciprocating inertia, cancelled by m_u R_u = m_p R.

    What is left at m_u = 0.7 kg comes from the block's roll (the cylinder axes tilt
    with the block under the inertia torque): 0.185 N (paper) / 0.0065 N (consistent)
    of order-1 force against 888 N at m_u = 0. (Paper: since issue 11 eq (19) holds the
    crank's absolute speed constant, so the speed relative to the rolling block, which
    the paper's eqs use, keeps the roll rate's ripple; 0.036 N before.) The bound above
    turns it into |m* - 0.7| <= 1.5e-4 kg (paper), 5.1e-6 kg (consistent); measured
    m* = 0.6998547 / 0.7000033 kg, i.e. 2.1e-4 and 4.7e-6 relative. Asserted: the
    bound, its consequence 3e-4 relative, and the linear prediction (measured to
    7e-10 / 1.5e-10 kg).
    """
    c = balance_case({**HUGE_FLYWHEEL, **FRICTION_OFF, **GAS_OFF,
                      "model.formulation": formulation})
    assert c["F_m0"] == pytest.approx(c["F_r"], rel=1e-9)  # phasor = compute_metrics
    assert abs(c["m_opt"] - c["m0"]) <= c["bound"] * (1 + 1e-2)
    # 3e-4 (was 1e-4): the paper's relative crank speed ripples with the roll (issue 11).
    assert abs(c["m_opt"] - c["m0"]) <= 3e-4 * c["m0"]
    assert c["m_opt"] == pytest.approx(c["m_lin"], abs=1e-6)
    assert c["F_opt"] <= c["F_m0"]


@pytest.mark.slow
def test_counterweight_on_full_engine_within_derived_bound():
    """With gas, friction and the 4.3 % speed fluctuation (paper formulation) the
    optimum is m_u = 0.70342 kg, 0.49 % above m_p R / R_u. The order-1 force at
    m_u = 0.7 is 5.05 N: the second-order piston force m_p R lambda theta'^2 cos 2theta
    and the tangential term m_p R theta'' sin theta are modulated by the order-1 speed
    fluctuation into order 1, and the gas and friction forces have first-order vertical
    components in the paper's equations. With the speed held constant (huge flywheel)
    the deviation drops to 1.7e-4 kg, so the fluctuation is the main cause. Only the
    part of that residual in phase with the counterweight's force can be cancelled by
    its mass: the optimum leaves 2.59 N (the quadrature part), as the linear model
    predicts, and |m* - 0.7| = 3.42e-3 kg <= the bound 3.99e-3 kg.
    """
    c = balance_case({})
    assert abs(c["m_opt"] - c["m0"]) <= c["bound"] * (1 + 1e-2)
    assert c["m_opt"] - c["m0"] > 0.5 * c["bound"]  # a real shift, not a tolerance
    # The shift is the linear model's (measured 3e-7 kg apart: m_u also adds
    # 2 m_u R_u^2 to the crank inertia, a second-order effect).
    assert c["m_opt"] == pytest.approx(c["m_lin"], abs=2e-5)
    assert c["F_opt"] == pytest.approx(c["F_min_lin"], rel=1e-3)
    assert c["F_opt"] < c["F_m0"]
