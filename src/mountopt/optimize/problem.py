"""The design NLP: periodic steady states as constraints, solved by IPOPT.

Simultaneous approach: the collocation unknowns of every operating point are NLP
variables and their collocation equations equality constraints, so IPOPT moves the
design and the steady states together, with exact first and second derivatives
from CasADi. Design variables are scaled to [0, 1] over their bounds, collocation
unknowns by their typical magnitudes, objectives by their baseline values.
"""

from __future__ import annotations

import math
import sys
import time as _time
import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..engine import Engine
from ..metrics import compute_metrics
from ..model import build_model
from ..model.modal import (
    damping_ratios,
    isolation_minors,
    lateral_damping_ratio,
    static_deflection,
)
from ..model.params import Params
from ..periodic import CollocationSolver, OperatingPoint, PeriodicSolution
from ..periodic.continuation import continuation
from .design import DesignVariable, resolve_free
from .expressions import CycleExpressions, Extras
from .structured import CollocationDerivatives, StructureError

TARGETS = ("min-mount-force", "min-block-amplitude", "min-speed-fluctuation", "weighted")
FORCE_METRICS = {
    "amplitude": "transmitted_force_amplitude_N",
    "rms": "transmitted_force_rms_N",
    "peak": "transmitted_force_peak_N",
    "max-mount": "max_mount_force_amplitude_N",
}
#: Default fluctuation limit relative to the baseline's own value.
BASELINE_MARGIN = 1.001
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
    #: compiled derivative code (cached in ``$MOUNTOPT_CACHE`` or ~/.cache/mountopt)
    jit: bool = False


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


def squared_term(metric: str, n_terms: int) -> bool:
    """Whether an objective term is minimised through its square (docs/optimize.md,
    section 2): an order amplitude always, an RMS metric when it is the only term."""
    return "_order_" in metric or ("_rms_" in metric and n_terms == 1)


def lowest_excitation_order(engine: Engine) -> float:
    """Lowest engine order excited: 1 for identical cylinders firing 2 pi apart, else 0.5.

    With both pins in phase and firing every revolution, every cylinder force repeats
    each revolution, so the half orders cancel (the paper's engine).
    """
    g = engine.geometry
    same_pin = abs(math.remainder(g.crank_pin_angle, 2 * math.pi)) < 1e-9
    even = abs(math.remainder(g.firing_interval - 2 * math.pi, 4 * math.pi)) < 1e-9
    return 1.0 if same_pin and even else 0.5


class DesignProblem:
    """The design NLP, built once; solved for one or many constraint values.

    The values of ``spec.constraints`` are NLP parameters, so an epsilon-constraint
    front (:mod:`mountopt.pareto`) re-solves without rebuilding, each point
    warm-started from its neighbour.
    """

    def __init__(self, engine: Engine, spec: OptimizationSpec, n_intervals: int | None = None,
                 warm_start: bool = False, derivatives: str = "structured",
                 jit: bool | None = None):
        """``derivatives``: "structured" (default: the collocation rows differentiated
        per point, :mod:`mountopt.optimize.structured`; falls back to "generic" with a
        warning if the transcription does not match) or "generic" (CasADi's MX
        derivatives of the whole NLP). ``jit`` (default ``spec.jit``): evaluate the
        per-point derivative blocks by compiled C code cached on disk
        (:mod:`mountopt.compiled`); without a working C compiler a one-line notice is
        printed and the interpreted code used (same results to rounding)."""
        if derivatives not in ("structured", "generic"):
            raise ValueError(f"derivatives={derivatives!r}: must be structured or generic")
        if spec.aggregate not in ("max", "sum"):
            raise ValueError(f"--aggregate {spec.aggregate!r}: must be max or sum")
        if not spec.speeds_rpm:
            raise ValueError("--speed-rpm: at least one speed")
        if spec.starts < 1:
            raise ValueError(f"--starts {spec.starts}: must be >= 1")
        self.t_start = _time.perf_counter()
        self.jit = bool(spec.jit if jit is None else jit)
        self.jit_notice, self.jit_compiled = None, 0
        self.spec = spec
        self.terms = terms = objective_terms(spec)
        self.variables, engine = resolve_free(spec.free, engine, spec.bounds)
        variables = self.variables
        self.engine = engine
        self.model = model = build_model(engine)
        self.solver = solver = CollocationSolver(
            model, **({"n_intervals": n_intervals} if n_intervals else {}))
        self.ops = ops = [OperatingPoint.from_rpm(v) for v in spec.speeds_rpm]
        self.baseline = baseline = list(continuation(solver, ops))
        bad = [s for s in baseline if not s.converged]
        if bad:
            raise ValueError(f"baseline design: periodic solve at "
                             f"{bad[0].operating_point.label()} did not converge "
                             f"({bad[0].message})")
        self.base_metrics = base_metrics = [compute_metrics(s) for s in baseline]
        for name, _ in terms:
            if name not in base_metrics[0]:
                raise ValueError(f"--target: unknown metric {name!r}")
        for name, _, _ in spec.constraints:
            if name not in base_metrics[0]:
                raise ValueError(f"--constraint: unknown metric {name!r}")

        # -- symbolic design -> parameter vector ------------------------------------
        self.nv = nv = len(variables)
        s = ca.MX.sym("s", nv)
        p = ca.MX(ca.DM(model.p0))
        for i, var in enumerate(variables):
            p[model.param_index(var.key)] = var.from_unit(s[i])
        P = Params(model.param_keys, p)
        formulation = engine.model.formulation
        extras = Extras()
        x_blocks = [s]
        x0_blocks = [np.array([v.to_unit(v.baseline) for v in variables])]
        g_eq, blocks = [], []
        extras.known.append((s, x0_blocks[0]))
        g_in, report_names = [], []
        per_op_obj = []
        self.w_scale = w_scale = solver.variable_scale()
        # Values of the user constraints are parameters of the NLP.
        self.n_user = len(spec.constraints)
        eps = ca.MX.sym("constraint_values", self.n_user)
        self.constraint_values = np.array([v for _, _, v in spec.constraints], float)
        for j, (op, sol) in enumerate(zip(ops, baseline, strict=True)):
            wt = ca.MX.sym(f"w{j}", solver.n_w)
            w = wt * ca.DM(w_scale)
            x_blocks.append(wt)
            x0_blocks.append(sol.raw / w_scale)
            extras.known.append((wt, x0_blocks[-1]))
            period = 4 * np.pi / op.speed_rad_s
            g_eq.append(solver.residual("speed")(w, p, period))
            blocks.append((sum(b.shape[0] for b in x_blocks[:-1]), g_eq[-1]))
            ex = CycleExpressions(solver, w, p, period, sol.raw, model.p0, extras, f"op{j}")
            obj = 0
            for name, weight in terms:
                base = max(abs(base_metrics[j][name]), 1e-12)
                if squared_term(name, len(terms)):
                    # An order amplitude 2|c_n| is not differentiable where it vanishes
                    # (the counterweight optimum), nor an RMS; their squares have the same
                    # minimiser and are smooth (the RMS's: a mean square, no root, which
                    # IPOPT also converges on far better: 8 against 75 iterations for the
                    # lateral counterweight trade-off).
                    obj = obj + weight * ex.squared_metric(name) / base**2
                else:
                    obj = obj + weight * ex.metric(name)[0] / base
            per_op_obj.append(obj)
            if spec.max_fluctuation is not None:
                # "baseline": the baseline's own value (to 0.1 %: an exactly active limit
                # at every speed makes the multi-speed problem degenerate for IPOPT).
                limit = (BASELINE_MARGIN * base_metrics[j]["speed_fluctuation"]
                         if spec.max_fluctuation == "baseline" else float(spec.max_fluctuation))
                fl, _ = ex.metric("speed_fluctuation")
                g_in.append((fl - limit) / limit)
                report_names.append(f"speed_fluctuation <= {limit:.6g} @ {op.label()}")
            phi_s, y_s = static_deflection(P, ex.load)
            if spec.max_static_roll is not None:
                lim = spec.max_static_roll
                g_in.append((phi_s**2 - lim**2) / lim**2)
                report_names.append(f"|static roll| <= {lim:g} rad @ {op.label()}")
            if spec.max_static_bounce is not None:
                lim = spec.max_static_bounce
                g_in.append((y_s**2 - lim**2) / lim**2)
                report_names.append(f"|static bounce| <= {lim:g} m @ {op.label()}")
            for c, (name, sense, value) in enumerate(spec.constraints):
                expr, upper = ex.metric(name)
                if upper and sense == ">=":
                    raise ValueError(f"--constraint {name}>={value}: {name} is a max/min "
                                     "metric; it can only be bounded above (<=)")
                scale = max(abs(value), abs(base_metrics[j][name]), 1e-12)
                g_in.append(((expr - eps[c]) if sense == "<=" else (eps[c] - expr)) / scale)
                report_names.append(f"{name} {sense} {{value:g}} @ {op.label()}#{c}")
        if spec.isolation:
            order = lowest_excitation_order(engine)
            f_exc = order * min(spec.speeds_rpm) / 60.0
            omega_max = 2 * np.pi * f_exc / math.sqrt(2)
            # Every block mode (roll, bounce and, with model.lateral, lateral) below the
            # limit: principal minors of omega_max^2 M - K >= 0.
            minors = isolation_minors(P, formulation, model.lateral, omega_max,
                                      Params(model.param_keys, model.p0))
            g_in += [g for _, g in minors]
            lab = (f"natural frequencies <= {omega_max / 2 / np.pi:.4g} Hz (order {order:g} "
                   f"at {min(spec.speeds_rpm):g} r/min / sqrt 2)")
            report_names += [f"{lab} [{name}]" for name, _ in minors]
        if spec.damping_ratio is not None:
            lo, hi = spec.damping_ratio
            if not 0 <= lo < hi:
                raise ValueError(f"--damping-ratio {lo}:{hi}: need 0 <= LO < HI")
            zetas = [*damping_ratios(P, formulation)]
            labels = ["roll", "bounce"]
            if model.lateral:
                zetas.append(lateral_damping_ratio(P, formulation))
                labels.append("lateral")
            for z, label in zip(zetas, labels, strict=True):
                g_in += [(lo - z) / max(hi, 1e-3), (z - hi) / max(hi, 1e-3)]
                report_names += [f"damping ratio {label} >= {lo:g}",
                                 f"damping ratio {label} <= {hi:g}"]
        if spec.aggregate == "max" and len(ops) > 1:
            t_agg = extras.variable("aggregate", max(extras.value(o) for o in per_op_obj))
            for o in per_op_obj:
                g_in.append(o - t_agg)
                report_names.append("aggregate epigraph")
            objective = t_agg
        else:
            objective = sum(per_op_obj) / len(per_op_obj)
        self.report_names = report_names
        x = ca.vertcat(*x_blocks, *extras.x)
        self.x0 = np.concatenate(x0_blocks + [np.array(extras.x0)])
        geq = ca.vertcat(*g_eq, *extras.eq)
        gin = ca.vertcat(*g_in, *extras.g) if (g_in or extras.g) else ca.MX.zeros(0, 1)
        self.n_eq, n_in = geq.shape[0], gin.shape[0]
        nlp = {"x": x, "f": objective, "g": ca.vertcat(geq, gin), "p": eps}
        self.lbx = np.full(x.shape[0], -np.inf)
        self.ubx = np.full(x.shape[0], np.inf)
        self.lbx[:nv], self.ubx[:nv] = 0.0, 1.0
        self.lbg = np.concatenate([np.zeros(self.n_eq), np.full(n_in, -np.inf)])
        self.ubg = np.zeros(self.n_eq + n_in)
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.tol": spec.tol, "ipopt.max_iter": spec.max_iter,
                "ipopt.acceptable_iter": 0, "ipopt.mu_strategy": "adaptive"}
        if warm_start:  # a walk through neighbouring problems (Pareto fronts)
            opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5,
                         "ipopt.warm_start_bound_push": 1e-7,
                         "ipopt.warm_start_mult_bound_push": 1e-7})
        self.derivatives = "generic"
        if derivatives == "structured":
            try:
                opts.update(self._structured(x, nlp, blocks, geq, gin))
                self.derivatives = "structured"
            except StructureError as err:
                warnings.warn(f"structured derivatives unavailable ({err}); using "
                              "CasADi's generic ones", RuntimeWarning, stacklevel=2)
        self.nlpsol = ca.nlpsol("design", "ipopt", nlp, opts)
        self.objective_fn = ca.Function("objective", [x, eps], [objective])
        self.metric_fns = {}
        self._x, self._eps, self._exprs = x, eps, None
        self.base_objective = float(self.objective_fn(self.x0, self.constraint_values))

    def _structured(self, x, nlp, blocks, geq, gin) -> dict:
        """nlpsol options ``jac_g`` and ``hess_lag``: the collocation rows per point
        (:class:`CollocationDerivatives`), the rest by CasADi."""
        n_res = sum(b.shape[0] for _, b in blocks)
        g = nlp["g"]
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
        cd = CollocationDerivatives(self.solver, self.variables, self.model.p0, x, self.x0,
                                    lam_g[:n_res], blocks, jit=self.jit)
        self.jit_notice, self.jit_compiled = cd.jit_notice, cd.jit_compiled
        if cd.jit_notice:
            print(f"mountopt: jit unavailable ({cd.jit_notice}); using interpreted code",
                  file=sys.stderr)
        g_rest = ca.vertcat(geq[n_res:], gin)
        p = nlp["p"]
        J_rest = ca.jacobian(g_rest, x)
        L_rest = lam_f * nlp["f"] + ca.dot(lam_g[n_res:], g_rest)
        H_rest = ca.triu(ca.hessian(L_rest, x)[0])
        jac_g = ca.Function("jac_g", [x, p], [g, ca.vertcat(cd.J, J_rest)],
                            ["x", "p"], ["g", "jac_g_x"])
        hess = ca.Function("hess_lag", [x, p, lam_f, lam_g], [H_rest + cd.H],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        return {"jac_g": jac_g, "hess_lag": hess}

    # -- solving -------------------------------------------------------------------------
    def run(self, x0: np.ndarray | None = None, constraint_values=None,
            warm: dict | None = None) -> dict:
        """One IPOPT solve; ``warm`` (a previous run) also seeds the multipliers."""
        vals = self.constraint_values if constraint_values is None else np.asarray(
            constraint_values, float)
        args = dict(x0=self.x0 if x0 is None else x0, lbx=self.lbx, ubx=self.ubx,
                    lbg=self.lbg, ubg=self.ubg, p=vals)
        if warm is not None:
            args.update(x0=warm["x"], lam_x0=warm["lam_x"], lam_g0=warm["lam_g"])
        sol = self.nlpsol(**args)
        st = self.nlpsol.stats()
        return {"x": np.array(sol["x"]).ravel(), "f": float(sol["f"]),
                "lam_x": np.array(sol["lam_x"]).ravel(),
                "lam_g": np.array(sol["lam_g"]).ravel(),
                # Only a solve to the requested tolerance counts: IPOPT's "acceptable
                # level" (which CasADi reports as success) may stop short of the optimum.
                "success": st["return_status"] == "Solve_Succeeded",
                "status": st["return_status"],
                "iterations": int(st["iter_count"]), "g": np.array(sol["g"]).ravel(),
                "constraint_values": vals}

    def start_points(self) -> list[np.ndarray]:
        """The baseline start plus ``starts - 1`` Latin-hypercube designs (each with its
        own periodic steady states as the starting collocation unknowns)."""
        spec, nv, solver = self.spec, self.nv, self.solver
        starts = [self.x0]
        if spec.starts > 1:
            rng = np.random.default_rng(spec.seed)
            n = spec.starts - 1
            lhs = (np.argsort(rng.random((n, nv)), axis=0) + rng.random((n, nv))) / n
            for u in lhs:
                pj = self.model.params({v.key: v.from_unit(u[i])
                                        for i, v in enumerate(self.variables)},
                                       validate=False)  # within the checked bounds
                sols = [solver.solve(op, params=pj, warm=b)
                        for op, b in zip(self.ops, self.baseline, strict=True)]
                if not all(sl.converged for sl in sols):
                    continue
                xs = self.x0.copy()
                xs[:nv] = u
                off = nv
                for sl in sols:
                    xs[off:off + solver.n_w] = sl.raw / self.w_scale
                    off += solver.n_w
                starts.append(xs)
        return starts

    def transfer(self, run: dict) -> np.ndarray:
        """A starting point from another problem's run on the same design and speeds:
        its design and periodic states, this problem's own auxiliary guesses."""
        n = self.nv + len(self.ops) * self.solver.n_w
        x0 = self.x0.copy()
        x0[:n] = run["x"][:n]
        return x0

    def design_of(self, run: dict) -> dict[str, float]:
        return {v.key: float(v.from_unit(np.clip(run["x"][i], 0, 1)))
                for i, v in enumerate(self.variables)}

    def result(self, best: dict, runs: list[dict] | None = None) -> OptimizationResult:
        """Package a run: constraint report and an independent periodic re-solve."""
        runs = runs or [best]
        design = self.design_of(best)
        report = []
        gvals = best["g"][self.n_eq:self.n_eq + len(self.report_names)]
        for label, val in zip(self.report_names, gvals, strict=True):
            if label == "aggregate epigraph":
                continue
            if "#" in label:
                label, c = label.rsplit("#", 1)
                label = label.format(value=best["constraint_values"][int(c)])
            report.append({"constraint": label, "scaled_value": float(val),
                           "active": bool(abs(val) < 1e-5), "satisfied": bool(val <= 1e-6)})
        result = OptimizationResult(
            converged=bool(best["success"]), status=best["status"],
            message="optimal" if best["success"] else f"IPOPT: {best['status']}",
            iterations=best["iterations"], target=self.spec.target,
            objective_metrics=[n for n, _ in self.terms],
            objective_baseline=self.base_objective, objective_optimum=None,
            variables=self.variables, design=design, speeds_rpm=list(self.spec.speeds_rpm),
            metrics_baseline=self.base_metrics, metrics_optimum=None,
            baseline_solutions=self.baseline, optimum_solutions=None,
            engine_baseline=self.engine, engine_optimum=None,
            solve_time=_time.perf_counter() - self.t_start,
            starts=[{"objective": r["f"], "success": r["success"], "status": r["status"],
                     "iterations": r["iterations"]} for r in runs],
            constraint_report=report)
        if not best["success"]:
            return result
        # Independent check: re-solve the periodic problem at the optimum design.
        p_opt = self.model.params(design, validate=False)  # within the bounds
        off = self.nv
        resolved = []
        for op in self.ops:
            w_nlp = best["x"][off:off + self.solver.n_w] * self.w_scale
            off += self.solver.n_w
            resolved.append(self.solver.solve(op, params=p_opt, warm=w_nlp))
        if not all(r.converged for r in resolved):
            result.converged = False
            result.message = "IPOPT converged but the periodic re-solve at the optimum failed"
            return result
        result.optimum_solutions = resolved
        result.metrics_optimum = [compute_metrics(r) for r in resolved]
        result.objective_optimum = best["f"]
        result.engine_optimum = self.engine.with_values(design)
        result.solve_time = _time.perf_counter() - self.t_start
        return result


def optimize(engine: Engine, spec: OptimizationSpec, n_intervals: int | None = None,
             progress=None) -> OptimizationResult:
    """Solve the design problem ``spec`` for ``engine`` (multi-start if asked)."""
    problem = DesignProblem(engine, spec, n_intervals)
    runs = [problem.run(x0=xs) for xs in problem.start_points()]
    good = [r for r in runs if r["success"]]
    best = min(good, key=lambda r: r["f"]) if good else runs[0]
    return problem.result(best, runs)


def physical_objective(result: OptimizationResult, metrics: list[dict]) -> list[float]:
    """The target's metric(s) at each operating point, in physical units."""
    return [m[result.objective_metrics[0]] for m in metrics]
