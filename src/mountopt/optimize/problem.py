"""The design NLP: periodic steady states as constraints, solved by IPOPT.

Simultaneous approach: the collocation unknowns of every operating point are NLP
variables and their collocation equations equality constraints, so IPOPT moves the
design and the steady states together, with exact first and second derivatives
from CasADi. Design variables are scaled to [0, 1] over their bounds, collocation
unknowns by their typical magnitudes, objectives by their baseline values.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..engine import Engine
from ..metrics import compute_metrics
from ..model import build_model
from ..model.modal import damping_ratios, natural_frequency_limit_terms, static_deflection
from ..model.params import Params
from ..periodic import CollocationSolver, OperatingPoint, PeriodicSolution
from ..periodic.continuation import continuation
from .design import DesignVariable, resolve_free
from .expressions import CycleExpressions, Extras

TARGETS = ("min-mount-force", "min-block-amplitude", "min-speed-fluctuation", "weighted")
FORCE_METRICS = {
    "amplitude": "transmitted_force_amplitude_N",
    "rms": "transmitted_force_rms_N",
    "peak": "transmitted_force_peak_N",
    "max-mount": "max_mount_force_amplitude_N",
}
WEIGHT_TERMS = {"force": None, "block": "top_displacement_amplitude_m",
                "fluctuation": "speed_fluctuation"}


@dataclass
class OptimizationSpec:
    """What to optimise (defaults: docs/optimize.md)."""

    target: str = "min-mount-force"
    force_metric: str = "amplitude"
    weights: dict[str, float] | None = None
    free: list[str] = field(default_factory=lambda: ["k", "c"])
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    speeds_rpm: list[float] = field(default_factory=lambda: [3000.0])
    aggregate: str = "max"
    max_fluctuation: float | str | None = "baseline"
    max_static_roll: float | None = 0.01
    max_static_bounce: float | None = 1.0e-3
    isolation: bool = True
    damping_ratio: tuple[float, float] | None = (0.05, 0.5)
    constraints: list[tuple[str, str, float]] = field(default_factory=list)
    starts: int = 1
    seed: int = 0
    tol: float = 1e-8
    max_iter: int = 300


@dataclass
class OptimizationResult:
    """Outcome of :func:`optimize`; ``converged`` False means no optimum is claimed."""

    converged: bool
    status: str
    message: str
    iterations: int
    target: str
    objective_metrics: list[str]
    objective_baseline: float
    objective_optimum: float | None
    variables: list[DesignVariable]
    design: dict[str, float]
    speeds_rpm: list[float]
    metrics_baseline: list[dict]
    metrics_optimum: list[dict] | None
    baseline_solutions: list[PeriodicSolution]
    optimum_solutions: list[PeriodicSolution] | None
    engine_baseline: Engine
    engine_optimum: Engine | None
    solve_time: float
    starts: list[dict] = field(default_factory=list)
    constraint_report: list[dict] = field(default_factory=list)


def objective_terms(spec: OptimizationSpec) -> list[tuple[str, float]]:
    """(metric, weight) terms of the target; weights apply to baseline-normalised values."""
    if spec.force_metric not in FORCE_METRICS:
        raise ValueError(f"--force-metric {spec.force_metric!r}: must be one of "
                         + ", ".join(FORCE_METRICS))
    force = FORCE_METRICS[spec.force_metric]
    if spec.target == "min-mount-force":
        return [(force, 1.0)]
    if spec.target == "min-block-amplitude":
        return [("top_displacement_amplitude_m", 1.0)]
    if spec.target == "min-speed-fluctuation":
        return [("speed_fluctuation", 1.0)]
    if spec.target == "weighted":
        weights = spec.weights or {"force": 1.0, "block": 1.0}
        terms = []
        for name, w in weights.items():
            if name not in WEIGHT_TERMS:
                raise ValueError(f"--weights {name}: unknown term; allowed: "
                                 + ", ".join(WEIGHT_TERMS))
            if not (math.isfinite(w) and w >= 0):
                raise ValueError(f"--weights {name}={w}: must be a finite number >= 0")
            terms.append((WEIGHT_TERMS[name] or force, float(w)))
        if not any(w > 0 for _, w in terms):
            raise ValueError("--weights: at least one weight must be > 0")
        return terms
    if spec.target.startswith("min:"):
        return [(spec.target[4:], 1.0)]
    raise ValueError(f"--target {spec.target!r}: must be one of " + ", ".join(TARGETS)
                     + " or min:METRIC")


def lowest_excitation_order(engine: Engine) -> float:
    """Lowest engine order excited: 1 for identical cylinders firing 2 pi apart, else 0.5.

    With both pins in phase and firing every revolution, every cylinder force repeats
    each revolution, so the half orders cancel (the paper's engine).
    """
    g = engine.geometry
    same_pin = abs(math.remainder(g.crank_pin_angle, 2 * math.pi)) < 1e-9
    even = abs(math.remainder(g.firing_interval - 2 * math.pi, 4 * math.pi)) < 1e-9
    return 1.0 if same_pin and even else 0.5


def optimize(engine: Engine, spec: OptimizationSpec, n_intervals: int | None = None,
             progress=None) -> OptimizationResult:
    """Solve the design problem ``spec`` for ``engine``."""
    t_start = _time.perf_counter()
    if spec.aggregate not in ("max", "sum"):
        raise ValueError(f"--aggregate {spec.aggregate!r}: must be max or sum")
    if not spec.speeds_rpm:
        raise ValueError("--speed-rpm: at least one speed")
    if spec.starts < 1:
        raise ValueError(f"--starts {spec.starts}: must be >= 1")
    terms = objective_terms(spec)
    variables, engine = resolve_free(spec.free, engine, spec.bounds)
    model = build_model(engine)
    solver = CollocationSolver(model, **({"n_intervals": n_intervals} if n_intervals else {}))
    ops = [OperatingPoint.from_rpm(v) for v in spec.speeds_rpm]
    baseline = list(continuation(solver, ops))
    bad = [s for s in baseline if not s.converged]
    if bad:
        raise ValueError(f"baseline design: periodic solve at {bad[0].operating_point.label()}"
                         f" did not converge ({bad[0].message})")
    base_metrics = [compute_metrics(s) for s in baseline]
    for name, _ in terms:
        if name not in base_metrics[0]:
            raise ValueError(f"--target: unknown metric {name!r}")

    # -- symbolic design -> parameter vector ----------------------------------------
    nv = len(variables)
    s = ca.MX.sym("s", nv)
    p = ca.MX(ca.DM(model.p0))
    for i, var in enumerate(variables):
        p[model.param_index(var.key)] = var.from_unit(s[i])
    P = Params(model.param_keys, p)
    formulation = engine.model.formulation
    extras = Extras()
    x_blocks, x0_blocks, g_eq = [s], [np.array([v.to_unit(v.baseline) for v in variables])], []
    extras.known.append((s, x0_blocks[0]))
    g_in, report_names = [], []
    per_op_obj = []
    w_scale = solver.variable_scale()
    exprs_all = []
    for j, (op, sol) in enumerate(zip(ops, baseline, strict=True)):
        wt = ca.MX.sym(f"w{j}", solver.n_w)
        w = wt * ca.DM(w_scale)
        x_blocks.append(wt)
        x0_blocks.append(sol.raw / w_scale)
        extras.known.append((wt, x0_blocks[-1]))
        period = 4 * np.pi / op.speed_rad_s
        g_eq.append(solver.residual("speed")(w, p, period))
        ex = CycleExpressions(solver, w, p, period, sol.raw, model.p0, extras, f"op{j}")
        exprs_all.append(ex)
        obj = 0
        for name, weight in terms:
            expr, _upper = ex.metric(name)
            base = base_metrics[j][name]
            term = expr / max(abs(base), 1e-12)
            # An order amplitude 2|c_n| is not differentiable where it vanishes (the
            # counterweight optimum); its square has the same minimiser and is smooth.
            obj = obj + weight * (term**2 if "_order_" in name else term)
        per_op_obj.append(obj)
        # Per-operating-point constraints.
        if spec.max_fluctuation is not None:
            limit = (base_metrics[j]["speed_fluctuation"] if spec.max_fluctuation == "baseline"
                     else float(spec.max_fluctuation))
            fl, _ = ex.metric("speed_fluctuation")
            g_in.append((fl - limit) / limit)
            report_names.append((f"speed_fluctuation <= {limit:.6g} @ {op.label()}", limit))
        phi_s, y_s = static_deflection(P, ex.load)
        if spec.max_static_roll is not None:
            lim = spec.max_static_roll
            g_in.append((phi_s**2 - lim**2) / lim**2)
            report_names.append((f"|static roll| <= {lim:g} rad @ {op.label()}", lim))
        if spec.max_static_bounce is not None:
            lim = spec.max_static_bounce
            g_in.append((y_s**2 - lim**2) / lim**2)
            report_names.append((f"|static bounce| <= {lim:g} m @ {op.label()}", lim))
        for name, sense, value in spec.constraints:
            expr, upper = ex.metric(name)
            if upper and sense == ">=":
                raise ValueError(f"--constraint {name}>={value}: {name} is a max/min metric; "
                                 "it can only be bounded above (<=)")
            scale = max(abs(value), abs(base_metrics[j].get(name, 0.0)), 1e-12)
            g_in.append(((expr - value) if sense == "<=" else (value - expr)) / scale)
            report_names.append((f"{name} {sense} {value:g} @ {op.label()}", value))
    # Design-only constraints.
    if spec.isolation:
        order = lowest_excitation_order(engine)
        f_exc = order * min(spec.speeds_rpm) / 60.0
        omega_max = 2 * np.pi * f_exc / math.sqrt(2)
        a_rr, a_ry, a_yy = natural_frequency_limit_terms(P, formulation, omega_max)
        M0 = natural_frequency_limit_terms(Params(model.param_keys, model.p0), formulation, 0.0)
        sc = [max(abs(float(M0[0])), 1e-12), max(abs(float(M0[2])), 1e-12)]
        g_in += [a_rr / sc[0], a_yy / sc[1], -(a_rr * a_yy - a_ry**2) / (sc[0] * sc[1])]
        lab = f"natural frequencies <= {omega_max / 2 / np.pi:.4g} Hz (order {order:g} at " \
              f"{min(spec.speeds_rpm):g} r/min / sqrt 2)"
        report_names += [(lab + " [roll]", 0), (lab + " [bounce]", 0), (lab + " [det]", 0)]
    if spec.damping_ratio is not None:
        lo, hi = spec.damping_ratio
        if not 0 <= lo < hi:
            raise ValueError(f"--damping-ratio {lo}:{hi}: need 0 <= LO < HI")
        for z, label in zip(damping_ratios(P, formulation), ("roll", "bounce"), strict=True):
            g_in += [(lo - z) / max(hi, 1e-3), (z - hi) / max(hi, 1e-3)]
            report_names += [(f"damping ratio {label} >= {lo:g}", lo),
                             (f"damping ratio {label} <= {hi:g}", hi)]
    if spec.aggregate == "max" and len(ops) > 1:
        t_agg = extras.variable("aggregate", 1.0)
        for o in per_op_obj:
            g_in.append(o - t_agg)
            report_names.append(("aggregate epigraph", 0))
        objective = t_agg
    else:
        objective = sum(per_op_obj) / len(per_op_obj)

    x = ca.vertcat(*x_blocks, *extras.x)
    x0 = np.concatenate(x0_blocks + [np.array(extras.x0)])
    geq = ca.vertcat(*g_eq, *extras.eq)
    gin = ca.vertcat(*g_in, *extras.g) if (g_in or extras.g) else ca.MX.zeros(0, 1)
    n_eq, n_in = geq.shape[0], gin.shape[0]
    nlp = {"x": x, "f": objective, "g": ca.vertcat(geq, gin)}
    lbx = np.full(x.shape[0], -np.inf)
    ubx = np.full(x.shape[0], np.inf)
    lbx[:nv], ubx[:nv] = 0.0, 1.0
    lbg = np.concatenate([np.zeros(n_eq), np.full(n_in, -np.inf)])
    ubg = np.zeros(n_eq + n_in)
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.tol": spec.tol, "ipopt.max_iter": spec.max_iter,
            "ipopt.acceptable_iter": 0, "ipopt.mu_strategy": "adaptive"}
    nlpsol = ca.nlpsol("design", "ipopt", nlp, opts)
    objective_fn = ca.Function("objective", [x], [objective])
    base_obj = float(objective_fn(x0))

    # -- solve, optionally from several starts --------------------------------------
    starts = [x0]
    if spec.starts > 1:
        rng = np.random.default_rng(spec.seed)
        n = spec.starts - 1
        lhs = (np.argsort(rng.random((n, nv)), axis=0) + rng.random((n, nv))) / n
        for u in lhs:
            pj = model.p0.copy()
            for i, var in enumerate(variables):
                pj[model.param_index(var.key)] = var.from_unit(u[i])
            sols = [solver.solve(op, params=pj, warm=b) for op, b in zip(ops, baseline,
                                                                          strict=True)]
            if not all(sl.converged for sl in sols):
                continue
            xs = x0.copy()
            xs[:nv] = u
            off = nv
            for sl in sols:
                xs[off:off + solver.n_w] = sl.raw / w_scale
                off += solver.n_w
            starts.append(xs)
    runs = []
    for xs in starts:
        sol = nlpsol(x0=xs, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        st = nlpsol.stats()
        runs.append({"x": np.array(sol["x"]).ravel(), "f": float(sol["f"]),
                     "success": bool(st["success"]), "status": st["return_status"],
                     "iterations": int(st["iter_count"]),
                     "g": np.array(sol["g"]).ravel()})
    good = [r for r in runs if r["success"]]
    best = min(good, key=lambda r: r["f"]) if good else runs[0]
    xopt = best["x"]
    design = {v.key: float(v.from_unit(np.clip(xopt[i], 0, 1))) for i, v in
              enumerate(variables)}
    report = []
    gvals = best["g"][n_eq:n_eq + len(report_names)]
    for (label, _), val in zip(report_names, gvals, strict=True):
        if label != "aggregate epigraph":
            report.append({"constraint": label, "scaled_value": float(val),
                           "active": bool(abs(val) < 1e-5), "satisfied": bool(val <= 1e-6)})

    result = OptimizationResult(
        converged=bool(best["success"]), status=best["status"],
        message="optimal" if best["success"] else f"IPOPT: {best['status']}",
        iterations=best["iterations"], target=spec.target,
        objective_metrics=[n for n, _ in terms], objective_baseline=base_obj,
        objective_optimum=None, variables=variables, design=design,
        speeds_rpm=list(spec.speeds_rpm), metrics_baseline=base_metrics,
        metrics_optimum=None, baseline_solutions=baseline, optimum_solutions=None,
        engine_baseline=engine, engine_optimum=None,
        solve_time=_time.perf_counter() - t_start,
        starts=[{"objective": r["f"], "success": r["success"], "status": r["status"],
                 "iterations": r["iterations"]} for r in runs],
        constraint_report=report)
    if not best["success"]:
        return result
    # Independent check: re-solve the periodic problem at the optimum design.
    p_opt = model.params(design)
    off = nv
    resolved = []
    for op in ops:
        w_nlp = xopt[off:off + solver.n_w] * w_scale
        off += solver.n_w
        resolved.append(solver.solve(op, params=p_opt, warm=w_nlp))
    if not all(r.converged for r in resolved):
        result.converged = False
        result.message = "IPOPT converged but the periodic re-solve at the optimum failed"
        return result
    result.optimum_solutions = resolved
    result.metrics_optimum = [compute_metrics(r) for r in resolved]
    result.objective_optimum = best["f"]
    result.engine_optimum = engine.with_values(design)
    result.solve_time = _time.perf_counter() - t_start
    return result


def physical_objective(result: OptimizationResult, metrics: list[dict]) -> list[float]:
    """The target's metric(s) at each operating point, in physical units."""
    return [m[result.objective_metrics[0]] for m in metrics]
