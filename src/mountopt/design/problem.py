"""The design NLP: periodic steady states as constraints, solved by IPOPT.

Simultaneous approach: the collocation unknowns of every operating point are NLP
variables and their collocation equations equality constraints, so IPOPT moves the
design and the steady states together, with exact first and second derivatives
from CasADi. Design variables are scaled to [0, 1] over their bounds, collocation
unknowns by their typical magnitudes, objectives by their baseline values.

Metrics (objective terms, ``--constraint``) come from the metric registry
(:mod:`mountopt.metrics`) through the symbolic cycle context
(:class:`~mountopt.design.expressions.SymbolicCycle`); each constraint family is
built by its own method and returned as :class:`Constraint` records; the decision
vector's layout is :class:`DecisionLayout`, used by multi-start and Pareto alike.
"""

from __future__ import annotations

import copy
import math
import sys
import time as _time
from dataclasses import dataclass, field, replace
from itertools import combinations

import casadi as ca
import numpy as np

from mountopt.description.engine import Engine
from mountopt.design.design import DesignVariable, design_parameters, resolve_free
from mountopt.design.expressions import Extras, SymbolicCycle
from mountopt.design.structured import CollocationDerivatives, rest_derivatives
from mountopt.errors import MountoptInputError
from mountopt.infra.heap import keep_freed_memory
from mountopt.metrics import (
    Metric,
    compute_metrics,
    force_metric_name,
    lookup,
    model_metrics,
    objective_metric,
)
from mountopt.metrics.reductions import RMS, Order, VectorRMS
from mountopt.model import build_model
from mountopt.model.excitation import lowest_excitation_order
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint, PeriodicSolution
from mountopt.solvers.periodic.continuation import continuation

TARGETS = ("min-mount-force", "min-block-amplitude", "min-speed-fluctuation", "weighted")
#: Default design variables of each target (``--free`` not given).
DEFAULT_FREE = {"min-speed-fluctuation": ["flywheel"]}
DEFAULT_FREE_OTHER = ["k", "c"]
#: Default fluctuation limit relative to the baseline's own value.
BASELINE_MARGIN = 1.001
WEIGHT_TERMS = {"force": None, "block": "block-amplitude",
                "fluctuation": "speed-fluctuation"}


@dataclass
class OptimizationSpec:
    """What to optimise (defaults: docs/optimize.md).

    ``free`` None: the target's default design variables (:data:`DEFAULT_FREE`:
    the flywheel for the speed fluctuation, mount stiffness and damping otherwise).
    """

    target: str = "min-mount-force"
    force_metric: str = "amplitude"
    weights: dict[str, float] | None = None
    free: list[str] | None = None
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
    #: Robust design: tolerance scenarios, each ``{engine key: ("scale", factor) or
    #: ("shift", offset)}`` applied to the design's parameters
    #: (:meth:`mountopt.runs.robust.ToleranceSet.scenario`); None: the nominal design only.
    scenarios: list[dict[str, tuple[str, float]]] | None = None
    #: ``"worst"`` (the worst scenario, epigraph) or ``"mean+Kstd"`` (mean plus K
    #: standard deviations over the scenarios, e.g. ``"mean+2std"``).
    robust_measure: str = "worst"
    #: follower -> leader: parameters that follow another in every design (a derived
    #: value made explicit for a tolerance of its own, e.g. ``mounts.k_b`` -> ``mounts.k``).
    follow: dict[str, str] = field(default_factory=dict)
    #: Modal and static requirements of a spatial mount system
    #: (:class:`mountopt.design.mount_rows.MountSystemSpec`), rows of the same NLP.
    mount_system: object | None = None

    @property
    def free_names(self) -> list[str]:
        """``free``, or the target's default design variables."""
        if self.free is not None:
            return list(self.free)
        return list(DEFAULT_FREE.get(self.target, DEFAULT_FREE_OTHER))


@dataclass(frozen=True)
class Constraint:
    """One scaled constraint row family of the NLP: ``expression <= 0`` (inequality)
    or ``== 0`` (equality); ``expression`` may be a column of several rows (epigraphs)
    of which the first is reported.

    ``user``: for a ``--constraint NAME<=VALUE``, ``(index into spec.constraints,
    name, sense)``; its value is an NLP parameter (Pareto changes it).
    """

    label: str
    expression: ca.MX
    family: str
    kind: str = "inequality"
    user: tuple[int, str, str] | None = None
    reported: bool = True

    def describe(self, values: np.ndarray) -> str:
        """The report text, with a user constraint's current value."""
        if self.user is None:
            return self.label
        i, name, sense = self.user
        return f"{name} {sense} {values[i]:g}{self.label}"


@dataclass(frozen=True)
class DecisionLayout:
    """Where everything sits in IPOPT's decision vector ``x``:
    ``[s (nv design variables in [0, 1]), w_0 / w_scale, ..., w_{n-1} / w_scale,
    auxiliaries]`` (one collocation vector per operating point, scaled)."""

    nv: int
    n_w: int
    n_ops: int
    w_scale: np.ndarray

    def unit_design(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x)[:self.nv]

    def offset(self, j: int) -> int:
        """First index of operating point ``j``'s scaled unknowns."""
        return self.nv + j * self.n_w

    def unknowns(self, x: np.ndarray, j: int) -> np.ndarray:
        """Collocation unknowns of operating point ``j`` in physical units."""
        o = self.offset(j)
        return np.asarray(x)[o:o + self.n_w] * self.w_scale

    def pack(self, template: np.ndarray, unit: np.ndarray | None = None,
             unknowns: list[np.ndarray] | None = None) -> np.ndarray:
        """``template`` with the design (unit values) and/or the collocation unknowns of
        every operating point (physical units) replaced."""
        x = np.array(template, float)
        if unit is not None:
            x[:self.nv] = unit
        for j, w in enumerate(unknowns or []):
            o = self.offset(j)
            x[o:o + self.n_w] = np.asarray(w) / self.w_scale
        return x


@dataclass
class RunResult:
    """One IPOPT solve of a :class:`DesignProblem`.

    ``success`` only for a solve to the requested tolerance: IPOPT's "acceptable
    level" (which CasADi reports as success) may stop short of the optimum.
    """

    x: np.ndarray
    f: float
    lam_x: np.ndarray
    lam_g: np.ndarray
    g: np.ndarray
    success: bool
    status: str
    iterations: int
    constraint_values: np.ndarray

    def to_dict(self) -> dict:
        return {"objective": self.f, "success": self.success, "status": self.status,
                "iterations": self.iterations}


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
    spec: OptimizationSpec | None = None
    starts: list[dict] = field(default_factory=list)
    constraint_report: list[dict] = field(default_factory=list)
    #: Robust design: metrics of every case (scenario x speed, scenario-major) at the
    #: baseline and at the optimum (None without scenarios).
    scenario_metrics_baseline: list[dict] | None = None
    scenario_metrics_optimum: list[dict] | None = None
    #: scenario selection: the scenarios of the final NLP (indices into spec.scenarios)
    active_scenarios: list[int] | None = None

    def worst_case(self, metric: str, optimum: bool = True) -> float | None:
        """The largest value of ``metric`` over the scenarios (and speeds)."""
        rows = self.scenario_metrics_optimum if optimum else self.scenario_metrics_baseline
        if rows is None:
            rows = self.metrics_optimum if optimum else self.metrics_baseline
        return None if rows is None else max(r[metric] for r in rows)

    def to_dict(self) -> dict:
        """The JSON form (SI units; spectra left out except the target's own)."""
        ok = self.converged

        def clean(m: dict) -> dict:
            return {k: v for k, v in m.items()
                    if "_order_" not in k or k in self.objective_metrics}

        return {
            "converged": ok, "status": self.status, "message": self.message,
            "iterations": self.iterations, "target": self.target,
            "objective_metrics": self.objective_metrics, "speeds_rpm": self.speeds_rpm,
            "objective_baseline": self.objective_baseline,
            "objective_optimum": self.objective_optimum if ok else None,
            "objective_normalisation": "objective = target metric / its baseline value, "
                                       "squared for an order target and a lone RMS target "
                                       "(aggregated over speeds)",
            "design": self.design if ok else None,
            "design_baseline": {v.key: v.baseline for v in self.variables},
            "bounds": {v.key: [v.low, v.high] for v in self.variables},
            "metrics_baseline": [clean(m) for m in self.metrics_baseline],
            "metrics_optimum": [clean(m) for m in self.metrics_optimum] if ok else None,
            "constraints": self.constraint_report if ok else None,
            "starts": self.starts,
            "solve_time_s": self.solve_time,
            **({"robust": {
                "scenarios": len(self.scenario_metrics_baseline) // len(self.speeds_rpm),
                "worst_baseline": {m: self.worst_case(m, False)
                                   for m in self.objective_metrics},
                "worst_optimum": ({m: self.worst_case(m) for m in self.objective_metrics}
                                  if ok else None)}}
               if self.scenario_metrics_baseline is not None else {}),
        }


def objective_terms(spec: OptimizationSpec, available=None) -> list[tuple[str, float]]:
    """(metric, weight) terms of the target; weights apply to baseline-normalised values.

    ``available``: the model's metric names (picks the force metric of a spatial model).
    """
    force = force_metric_name(spec.force_metric, available)
    if spec.target == "min-mount-force":
        return [(force, 1.0)]
    if spec.target == "min-block-amplitude":
        return [(objective_metric("block-amplitude", available=available), 1.0)]
    if spec.target == "min-speed-fluctuation":
        return [("speed_fluctuation", 1.0)]
    if spec.target == "weighted":
        weights = spec.weights or {"force": 1.0, "block": 1.0}
        terms = []
        for name, w in weights.items():
            if name not in WEIGHT_TERMS:
                raise MountoptInputError(f"--weights {name}: unknown term; allowed: "
                                         + ", ".join(WEIGHT_TERMS))
            if not (math.isfinite(w) and w >= 0):
                raise MountoptInputError(f"--weights {name}={w}: must be a finite number >= 0")
            term = WEIGHT_TERMS[name]
            terms.append((objective_metric(term, available=available) if term else force,
                          float(w)))
        if not any(w > 0 for _, w in terms):
            raise MountoptInputError("--weights: at least one weight must be > 0")
        return terms
    if spec.target.startswith("min:"):
        return [(spec.target[4:], 1.0)]
    raise MountoptInputError(f"--target {spec.target}: must be one of " + ", ".join(TARGETS)
                             + " or min:METRIC")


def squared_term(metric: Metric, n_terms: int) -> bool:
    """Whether an objective term is minimised through its square (docs/optimize.md,
    section 2): an order amplitude always, an RMS-type metric when it is the only term."""
    return isinstance(metric.reduction, Order) or (
        isinstance(metric.reduction, RMS | VectorRMS) and n_terms == 1)


def robust_k(measure: str) -> float:
    """K of a ``mean+Kstd`` robust measure (one-line error otherwise)."""
    import re

    m = re.fullmatch(r"mean\+([0-9.]+)std", measure.strip())
    if measure.strip() == "mean":
        return 0.0
    if not m:
        raise MountoptInputError(f"--robust-measure {measure}: worst, mean or mean+Kstd "
                                 "(e.g. mean+2std)")
    return float(m.group(1))


#: IPOPT options of a walk through neighbouring problems (Pareto fronts): the start's
#: multipliers used, a small initial barrier parameter, the start kept off its bounds.
WARM_START_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5,
                      "ipopt.warm_start_bound_push": 1e-7,
                      "ipopt.warm_start_mult_bound_push": 1e-7}


class DesignProblem:
    """The design NLP, built once; solved for one or many constraint values.

    The values of ``spec.constraints`` are NLP parameters, so an epsilon-constraint
    front (:mod:`mountopt.runs.pareto`) re-solves without rebuilding, each point
    warm-started from its neighbour.

    ``derivatives``: "structured" (default: the collocation rows differentiated per
    point, :mod:`mountopt.design.structured`) or "generic" (CasADi's MX derivatives
    of the whole NLP). ``jit`` (default ``spec.jit``): evaluate the per-point
    derivative blocks by compiled C code cached on disk (:mod:`mountopt.infra.compiled`);
    without a working C compiler a one-line notice is printed and the interpreted code
    used (same results to rounding). ``solver``: a collocation solver to reuse (that of
    another problem on the same engine and free variables, e.g. the ends and the front
    of a Pareto walk), instead of building the model and solver again.
    """

    def __init__(self, engine: Engine, spec: OptimizationSpec, n_intervals: int | None = None,
                 derivatives: str = "structured", jit: bool | None = None,
                 solver: CollocationSolver | None = None):
        if derivatives not in ("structured", "generic"):
            raise ValueError(f"derivatives={derivatives!r}: must be structured or generic")
        check_spec(spec)
        self.t_start = _time.perf_counter()
        self.spec = spec
        self.variables, engine = resolve_free(spec.free_names, engine, spec.bounds)
        self.engine = engine
        if solver is None:
            model = build_model(engine)
            solver = CollocationSolver(
                model, **({"n_intervals": n_intervals} if n_intervals else {}))
        elif solver.model.engine != engine or (n_intervals and solver.N != n_intervals):
            raise ValueError("bug: DesignProblem(solver=...) built on another engine, free "
                             "variables or mesh")
        self.model, self.solver = model, solver = solver.model, solver
        self.ops = [OperatingPoint.from_rpm(v) for v in spec.speeds_rpm]
        self.baseline = list(continuation(solver, self.ops))
        bad = [s for s in self.baseline if not s.converged]
        if bad:
            raise MountoptInputError(
                f"baseline design: periodic solve at {bad[0].operating_point.label()} did "
                f"not converge ({bad[0].message})")
        self.available = model_metrics(model)
        self.terms = objective_terms(spec, self.available)
        self.objective = [(lookup(n, self.available, "--target"), w) for n, w in self.terms]
        self.user_metrics = [lookup(n, self.available, "--constraint")
                             for n, _, _ in spec.constraints]
        for m, (name, sense, value) in zip(self.user_metrics, spec.constraints, strict=True):
            if m.bound == "upper" and sense == ">=":
                raise MountoptInputError(
                    f"--constraint {name}>={value:g}: {name} is a max/min metric; it can only "
                    "be bounded above (<=)")
        self.base_metrics = [compute_metrics(s) for s in self.baseline]
        # Robust design: every (scenario, speed) pair is a case with its own collocation
        # block; without scenarios the cases are the speeds.
        self.scenarios = spec.scenarios or [{}]
        self.shifts = [self._scenario_vectors(sc) for sc in self.scenarios]
        self.cases = [(si, j) for si in range(len(self.scenarios)) for j in range(len(self.ops))]
        if spec.scenarios:
            self.case_baselines = []
            for si, (mult, add) in enumerate(self.shifts):
                sols = list(continuation(solver, self.ops, params=model.p0 * mult + add))
                bad = [x for x in sols if not x.converged]
                if bad:
                    raise MountoptInputError(
                        f"baseline design in tolerance scenario {si}: periodic solve at "
                        f"{bad[0].operating_point.label()} did not converge ({bad[0].message})")
                self.case_baselines += sols
        else:
            self.case_baselines = list(self.baseline)
        self.case_metrics = [compute_metrics(x) for x in self.case_baselines]

        nv = len(self.variables)
        self.layout = DecisionLayout(nv, solver.n_w, len(self.cases), solver.variable_scale())
        s = ca.MX.sym("s", nv)
        self.p = p = design_parameters(model, self.variables, s, spec.follow)
        self.eps = ca.MX.sym("constraint_values", len(spec.constraints))
        self.constraint_values = np.array([v for _, _, v in spec.constraints], float)
        extras = Extras()
        s0 = np.array([v.to_unit(v.baseline) for v in self.variables])
        extras.known.append((s, s0))
        x_blocks, x0_blocks, residuals = [s], [s0], []
        per_scenario: list[list] = [[] for _ in self.scenarios]
        constraints: list[Constraint] = []
        many = len(self.scenarios) > 1
        for c, ((si, j), sol) in enumerate(zip(self.cases, self.case_baselines, strict=True)):
            op = self.ops[j]
            mult, add = self.shifts[si]
            p_case = p * ca.DM(mult) + ca.DM(add) if spec.scenarios else p
            wt = ca.MX.sym(f"w{c}", solver.n_w)
            w = wt * ca.DM(self.layout.w_scale)
            x_blocks.append(wt)
            x0_blocks.append(sol.raw / self.layout.w_scale)
            extras.known.append((wt, x0_blocks[-1]))
            period = 4 * np.pi / op.speed_rad_s
            residuals.append(solver.residual_expression("speed", w, p_case, period))
            cycle = SymbolicCycle(solver, w, p_case, period, extras, f"s{si}op{j}")
            where = f"{op.label()}" + (f", scenario {si}" if many else "")
            # Normalised by the nominal baseline at this speed: scenarios compare alike.
            per_scenario[si].append(self._objective(cycle, self.base_metrics[j]))
            constraints += self._fluctuation(cycle, where, self.case_metrics[c])
            constraints += self._static(cycle, where, p_case)
            constraints += self._user(cycle, where, self.case_metrics[c])
        for si, (mult, add) in enumerate(self.shifts):
            p_s = p * ca.DM(mult) + ca.DM(add) if spec.scenarios else p
            tag = f" [scenario {si}]" if many else ""
            constraints += self._isolation(p_s, tag) + self._damping(p_s, tag)
        objective, agg = self._robust(per_scenario, extras)
        constraints += agg
        if spec.mount_system is not None:  # docs/optimize.md section 8
            from mountopt.design.mount_rows import design_problem_rows

            constraints += [Constraint(*row) for row in design_problem_rows(self, p, extras)]
        self.constraints = constraints
        x = ca.vertcat(*x_blocks, *extras.x)
        self.x_sym = x
        self.x0 = np.concatenate(x0_blocks + [np.array(extras.x0)])
        geq = ca.vertcat(*residuals, *extras.eq)
        rows = [c.expression for c in constraints]
        gin = ca.vertcat(*rows, *extras.g) if (rows or extras.g) else ca.MX.zeros(0, 1)
        # Report rows: the first row of each reported constraint.
        self._report_rows, r = [], 0
        for c in constraints:
            if c.reported:
                self._report_rows.append((c, r))
            r += c.expression.shape[0]
        self.n_eq, n_in = geq.shape[0], gin.shape[0]
        nlp = {"x": x, "f": objective, "g": ca.vertcat(geq, gin), "p": self.eps}
        self.lbx = np.full(x.shape[0], -np.inf)
        self.ubx = np.full(x.shape[0], np.inf)
        self.lbx[:nv], self.ubx[:nv] = 0.0, 1.0
        self.lbg = np.concatenate([np.zeros(self.n_eq), np.full(n_in, -np.inf)])
        self.ubg = np.zeros(self.n_eq + n_in)
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.tol": spec.tol, "ipopt.max_iter": spec.max_iter,
                "ipopt.acceptable_iter": 0, "ipopt.mu_strategy": "adaptive",
                # QAMD ordering for MUMPS: its automatic choice (AMF here) fills the
                # KKT factor of the collocation NLP badly: 55 s against 1.1 s for the
                # spatial four-cylinder engine (1465 unknowns, 14 iterations), 1.2 s
                # against 0.72 s for the planar one. (AMD is as fast, but its pivots
                # lead IPOPT astray on the combined mount-system design:
                # benchmarks/mount_system.py (b) 300 iterations unconverged, against
                # 43 converged with QAMD.)
                "ipopt.mumps_pivot_order": 6}
        self.derivatives = derivatives
        self.jit = bool(spec.jit if jit is None else jit)
        self.jit_notice, self.jit_compiled = None, 0
        if derivatives == "structured":
            n_res = sum(b.shape[0] for b in residuals)
            blocks = [(self.layout.offset(c), b, *self.shifts[si])
                      for c, (b, (si, _)) in enumerate(zip(residuals, self.cases, strict=True))]
            opts.update(self._structured(x, nlp, blocks, n_res))
        self._nlp, self._opts = nlp, opts
        #: IPOPT's warm-start options in use (:meth:`with_warm_start` for a copy with them)
        self.warm_start = False
        self.nlpsol = ca.nlpsol("design", "ipopt", nlp, self._ipopt_options(False))
        self.objective_fn = ca.Function("objective", [x, self.eps], [objective])
        self.constraint_fn = ca.Function("constraints", [x, self.eps], [nlp["g"]])
        self.base_objective = float(self.objective_fn(self.x0, self.constraint_values))

    # -- objective and constraint families --------------------------------------------
    def _objective(self, cycle: SymbolicCycle, base: dict) -> ca.MX:
        """Sum of the baseline-normalised terms at one operating point."""
        obj = 0
        for metric, weight in self.objective:
            b = max(abs(base[metric.name]), 1e-12)
            if squared_term(metric, len(self.objective)):
                # An order amplitude 2|c_n| is not differentiable where it vanishes
                # (the counterweight optimum), nor an RMS; their squares have the same
                # minimiser and are smooth (the RMS's: a mean square, no root, which
                # IPOPT also converges on far better: 8 against 75 iterations for the
                # lateral counterweight trade-off).
                obj = obj + weight * cycle.square(metric) / b**2
            else:
                obj = obj + weight * cycle.value(metric) / b
        return obj

    def _fluctuation(self, cycle: SymbolicCycle, where: str, base: dict
                     ) -> list[Constraint]:
        spec = self.spec
        if spec.max_fluctuation is None or self.model.drive is None:
            # No drive (prescribed loads): the speed is held exactly, its fluctuation is
            # rounding, and a limit relative to it would constrain noise.
            return []
        # "baseline": the baseline's own value (to 0.1 %: an exactly active limit at
        # every speed makes the multi-speed problem degenerate for IPOPT).
        limit = (BASELINE_MARGIN * base["speed_fluctuation"]
                 if spec.max_fluctuation == "baseline" else float(spec.max_fluctuation))
        fl = cycle.value(self.available["speed_fluctuation"])
        return [Constraint(f"speed_fluctuation <= {limit:.6g} @ {where}",
                           (fl - limit) / limit, "fluctuation")]

    def _static(self, cycle: SymbolicCycle, where: str, p) -> list[Constraint]:
        """|static roll| and |static bounce| under the load's reaction below their limits
        (the model's ``static_state``; its ``roles`` say which coordinates they are)."""
        q = self.model.static_state(p, cycle.load_torque)
        out = []
        for lim, role, unit in ((self.spec.max_static_roll, "roll", "rad"),
                                (self.spec.max_static_bounce, "bounce", "m")):
            i = self.model.role_index(role)
            if lim is not None and i is not None:
                out.append(Constraint(f"|static {role}| <= {lim:g} {unit} @ {where}",
                                      (q[i] ** 2 - lim**2) / lim**2, "static"))
        return out

    def _user(self, cycle: SymbolicCycle, where: str, base: dict, eps=None
              ) -> list[Constraint]:
        eps = self.eps if eps is None else eps
        out = []
        for c, (metric, (name, sense, value)) in enumerate(
                zip(self.user_metrics, self.spec.constraints, strict=True)):
            expr = cycle.value(metric)
            scale = max(abs(value), abs(base[name]), 1e-12)
            row = (expr - eps[c]) if sense == "<=" else (eps[c] - expr)
            out.append(Constraint(f" @ {where}", row / scale, "user",
                                  user=(c, name, sense)))
        return out

    def _coordinate_names(self) -> list[str]:
        """Names of the block coordinates q[1:] (their roles, else their columns)."""
        by_column = {c: r for r, c in self.model.roles.items()}
        return [by_column.get(c, c) for c in self.model.state_columns[:self.model.n_q - 1]]

    def _isolation(self, p, tag: str = "") -> list[Constraint]:
        """Every block mode below the lowest excitation / sqrt 2: omega_max^2 M - K
        positive semidefinite (crank held; the model's ``held`` matrices), written as
        principal minors >= 0: all of them up to three coordinates (the exact test of
        semidefiniteness), the leading ones beyond (definiteness: the spatial model's
        six coordinates would need 63)."""
        if not self.spec.isolation:
            return []
        order = lowest_excitation_order(self.engine, self.model)
        slowest = min(self.spec.speeds_rpm)
        omega_max = 2 * np.pi * order * slowest / 60.0 / math.sqrt(2)
        M, _, K = self.model.held(0.0, p)
        _, _, K0 = (np.array(a) for a in self.model.held(0.0, self.model.p0))
        A = omega_max**2 * M - K
        names = self._coordinate_names()
        n = len(names)
        subsets = ([idx for size in range(1, n + 1) for idx in combinations(range(n), size)]
                   if n <= 3 else [tuple(range(size)) for size in range(1, n + 1)])
        lab = (f"natural frequencies <= {omega_max / 2 / np.pi:.4g} Hz (order {order:g} "
               f"at {slowest:g} r/min / sqrt 2)")
        out = []
        for idx in subsets:
            sub = A[list(idx), list(idx)]
            minor = ca.det(sub) if len(idx) > 1 else sub
            scale = float(np.prod([max(abs(K0[i, i]), 1e-12) for i in idx]))
            name = "-".join(names[i] for i in idx) if len(idx) < n else "coupled"
            out.append(Constraint(f"{lab} [{name}]{tag}", -minor / scale, "isolation"))
        return out

    def _damping(self, p, tag: str = "") -> list[Constraint]:
        """Each block coordinate's damping ratio c_ii / (2 sqrt(k_ii m_ii)) (crank held,
        the model's ``held`` matrices) within the bounds."""
        if self.spec.damping_ratio is None:
            return []
        lo, hi = self.spec.damping_ratio
        M, C, K = self.model.held(0.0, p)
        out = []
        for i, name in enumerate(self._coordinate_names()):
            label = name + tag
            z = C[i, i] / (2 * ca.sqrt(K[i, i] * M[i, i]))
            out += [Constraint(f"damping ratio {label} >= {lo:g}", (lo - z) / max(hi, 1e-3),
                               "damping"),
                    Constraint(f"damping ratio {label} <= {hi:g}", (z - hi) / max(hi, 1e-3),
                               "damping")]
        return out

    def _aggregate(self, per_op: list, extras: Extras, tag: str = ""
                   ) -> tuple[ca.MX, list[Constraint]]:
        """The objective over the operating points: worst case (epigraph) or mean."""
        if self.spec.aggregate == "max" and len(per_op) > 1:
            t = extras.variable(f"aggregate{tag}", max(extras.scalar(o) for o in per_op))
            return t, [Constraint("aggregate epigraph", ca.vertcat(*[o - t for o in per_op]),
                                  "aggregate", reported=False)]
        return sum(per_op) / len(per_op), []

    def _robust(self, per_scenario: list[list], extras: Extras
                ) -> tuple[ca.MX, list[Constraint]]:
        """The objective over the scenarios (each already aggregated over the speeds):
        the worst (epigraph) or the mean plus K standard deviations."""
        out: list[Constraint] = []
        values = []
        for si, per_op in enumerate(per_scenario):
            v, agg = self._aggregate(per_op, extras, f"_{si}")
            values.append(v)
            out += agg
        if len(values) == 1:
            return values[0], out
        measure = self.spec.robust_measure
        if measure == "worst":
            t = extras.variable("robust_worst", max(extras.scalar(v) for v in values))
            out.append(Constraint("robust epigraph", ca.vertcat(*[v - t for v in values]),
                                  "robust", reported=False))
            return t, out
        k = robust_k(measure)
        mean = sum(values) / len(values)
        var = sum((v - mean) ** 2 for v in values) / len(values)
        return mean + k * ca.sqrt(var + 1e-16), out

    def _scenario_vectors(self, scenario: dict[str, tuple[str, float]]
                          ) -> tuple[np.ndarray, np.ndarray]:
        """(mult, add): a scenario's parameters are ``p * mult + add``."""
        n = len(self.model.p0)
        mult, add = np.ones(n), np.zeros(n)
        for key, (kind, amount) in scenario.items():
            i = self.model.param_index(key)
            if kind == "scale":
                mult[i] = amount
            elif kind == "shift":
                add[i] = amount
            else:
                raise ValueError(f"scenario {key}: kind {kind!r} is not scale or shift")
        return mult, add

    def _structured(self, x, nlp, blocks, n_res) -> dict:
        """nlpsol options ``jac_g`` and ``hess_lag``: the collocation rows per point
        (:class:`CollocationDerivatives`), the rest by CasADi."""
        g = nlp["g"]
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
        cd = CollocationDerivatives(self.solver, self.variables, self.model.p0, x,
                                    lam_g[:n_res], blocks, jit=self.jit,
                                    follow=self.spec.follow)
        self.jit_notice, self.jit_compiled = cd.jit_notice, cd.jit_compiled
        if cd.jit_notice:
            print(f"mountopt: jit unavailable ({cd.jit_notice}); using interpreted code",
                  file=sys.stderr)
        g_rest = g[n_res:]
        p = nlp["p"]
        J_rest, H_rest = rest_derivatives(x, p, nlp["f"], g_rest, lam_f, lam_g[n_res:])
        jac_g = ca.Function("jac_g", [x, p], [g, ca.vertcat(cd.J, J_rest)],
                            ["x", "p"], ["g", "jac_g_x"])
        hess = ca.Function("hess_lag", [x, p, lam_f, lam_g], [H_rest + cd.H],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        return {"jac_g": jac_g, "hess_lag": hess}

    # -- solving -------------------------------------------------------------------------
    def _ipopt_options(self, warm_start: bool) -> dict:
        if not warm_start:
            return dict(self._opts)
        return {**self._opts, **WARM_START_OPTIONS}

    def with_warm_start(self, warm_start: bool = True) -> DesignProblem:
        """The same NLP with IPOPT's warm-start options on (or off): a copy that shares
        this one's build (model, solver, baseline, derivative Functions) and has its own
        IPOPT instance. A Pareto walk uses both, and builds the NLP once."""
        other = copy.copy(self)
        other.warm_start = warm_start
        other.nlpsol = ca.nlpsol("design", "ipopt", self._nlp,
                                 self._ipopt_options(warm_start))
        return other

    @property
    def nv(self) -> int:
        return self.layout.nv

    def run(self, x0: np.ndarray | None = None, constraint_values=None,
            warm: RunResult | None = None) -> RunResult:
        """One IPOPT solve; ``warm`` (a previous run) seeds the multipliers and, unless
        ``x0`` is given, the primal point."""
        vals = self.constraint_values if constraint_values is None else np.asarray(
            constraint_values, float)
        keep_freed_memory()  # MUMPS's work arrays reused, not re-mapped (mountopt.infra.heap)
        args = dict(x0=self.x0 if x0 is None else x0, lbx=self.lbx, ubx=self.ubx,
                    lbg=self.lbg, ubg=self.ubg, p=vals)
        if warm is not None:  # x0, if given, replaces the warm start's primal point
            args.update(lam_x0=warm.lam_x, lam_g0=warm.lam_g)
            if x0 is None:
                args["x0"] = warm.x
        sol = self.nlpsol(**args)
        st = self.nlpsol.stats()
        return RunResult(
            x=np.array(sol["x"]).ravel(), f=float(sol["f"]),
            lam_x=np.array(sol["lam_x"]).ravel(), lam_g=np.array(sol["lam_g"]).ravel(),
            g=np.array(sol["g"]).ravel(), success=st["return_status"] == "Solve_Succeeded",
            status=st["return_status"], iterations=int(st["iter_count"]),
            constraint_values=vals)

    def start_at(self, design: dict[str, float]) -> np.ndarray | None:
        """A starting point at ``design`` (engine key -> value within the bounds): its
        periodic steady states solved afresh (warm from the baseline's), the problem's
        own auxiliary guesses; None if a periodic solve fails there."""
        unit = np.array([v.to_unit(design[v.key]) for v in self.variables])
        sols = self.solve_cases(unit)
        if sols is None:
            return None
        return self.layout.pack(self.x0, unit, [sl.raw for sl in sols])

    def case_params(self, unit: np.ndarray) -> list[np.ndarray]:
        """Parameter vector of every case (scenario, speed) at a design (unit values)."""
        p = design_parameters(self.model, self.variables, np.asarray(unit, float),
                              self.spec.follow)
        return [p * self.shifts[si][0] + self.shifts[si][1] for si, _ in self.cases]

    def solve_cases(self, unit: np.ndarray, warm: list | None = None
                    ) -> list[PeriodicSolution] | None:
        """The periodic steady state of every case at a design, each warm-started from
        ``warm`` (default the baseline's); None if one does not converge."""
        warm = warm or self.case_baselines
        sols = [self.solver.solve(self.ops[j], params=p, warm=w) for (_, j), p, w in
                zip(self.cases, self.case_params(unit), warm, strict=True)]
        return sols if all(sl.converged for sl in sols) else None

    def start_points(self) -> list[np.ndarray]:
        """The baseline start plus ``starts - 1`` Latin-hypercube designs (each with its
        own periodic steady states as the starting collocation unknowns)."""
        spec, nv = self.spec, self.nv
        starts = [self.x0]
        if spec.starts > 1:
            rng = np.random.default_rng(spec.seed)
            n = spec.starts - 1
            lhs = (np.argsort(rng.random((n, nv)), axis=0) + rng.random((n, nv))) / n
            for u in lhs:
                x = self.start_at({v.key: v.from_unit(u[i])
                                   for i, v in enumerate(self.variables)})
                if x is not None:
                    starts.append(x)
        return starts

    def transfer(self, run: RunResult) -> np.ndarray:
        """A starting point from another problem's run on the same design and speeds:
        its design and periodic states, this problem's own auxiliary guesses."""
        lay = self.layout
        return lay.pack(self.x0, lay.unit_design(run.x),
                        [lay.unknowns(run.x, c) for c in range(lay.n_ops)])

    def design_of(self, run: RunResult) -> dict[str, float]:
        unit = np.clip(self.layout.unit_design(run.x), 0, 1)
        return {v.key: float(v.from_unit(unit[i])) for i, v in enumerate(self.variables)}

    def evaluate_scenario(self, unit: np.ndarray, scenario: dict[str, tuple[str, float]],
                          warm: list | None = None) -> dict | None:
        """A design (unit values) in any tolerance scenario, through the NLP's own
        objective and constraint builders evaluated on numeric cycles: ``objective``
        (the scenario's term of the robust objective), ``violations`` (label ->
        scaled value > 0 of every constraint not met) and ``solutions``; None if a
        periodic solve fails there."""
        from mountopt.metrics import NumericCycle

        mult, add = self._scenario_vectors(scenario)
        p = design_parameters(self.model, self.variables, np.asarray(unit, float),
                              self.spec.follow) * mult + add
        bases = self.scenario_baseline(scenario)
        if bases is None:
            return None
        warm = warm or self.baseline
        sols = [self.solver.solve(op, params=p, warm=w)
                for op, w in zip(self.ops, warm, strict=True)]
        if not all(x.converged for x in sols):
            return None
        per_op, constraints = [], []
        for j, (op, sol) in enumerate(zip(self.ops, sols, strict=True)):
            cycle = NumericCycle(sol)
            base = bases[j]
            per_op.append(self._objective(cycle, self.base_metrics[j]))
            constraints += self._fluctuation(cycle, op.label(), base)
            constraints += self._static(cycle, op.label(), p)
            constraints += self._user(cycle, op.label(), base, self.constraint_values)
        constraints += self._isolation(p) + self._damping(p)
        worst = max(per_op) if self.spec.aggregate == "max" else sum(per_op) / len(per_op)
        violations = {}
        for c in constraints:
            v = float(np.max(np.array(c.expression, float)))
            if c.reported and v > 1e-6:
                violations[c.describe(self.constraint_values)] = v
        return {"objective": float(worst), "violations": violations, "solutions": sols}

    def scenario_baseline(self, scenario: dict) -> list[dict] | None:
        """Metrics of the baseline design in a scenario, per speed (what its constraint
        limits and scales refer to, as in the NLP), cached."""
        key = tuple(sorted(scenario.items()))
        cache = self.__dict__.setdefault("_scenario_bases", {})
        if key not in cache:
            mult, add = self._scenario_vectors(scenario)
            p = design_parameters(self.model, self.variables,
                                  np.array([v.to_unit(v.baseline) for v in self.variables]),
                                  self.spec.follow) * mult + add
            sols = [self.solver.solve(op, params=p, warm=b)
                    for op, b in zip(self.ops, self.baseline, strict=True)]
            cache[key] = ([compute_metrics(x) for x in sols]
                          if all(x.converged for x in sols) else None)
        return cache[key]

    def report(self, run: RunResult) -> list[dict]:
        """Each reported constraint's scaled value at a run (<= 0 satisfied)."""
        return self._report(run.g, run.constraint_values)

    def _report(self, g: np.ndarray, values: np.ndarray) -> list[dict]:
        out = []
        for c, row in self._report_rows:
            val = float(g[self.n_eq + row])
            out.append({"constraint": c.describe(values),
                        "family": c.family, "scaled_value": val,
                        "active": bool(abs(val) < 1e-5), "satisfied": bool(val <= 1e-6)})
        return out

    def violations(self, x: np.ndarray | None = None, values: np.ndarray | None = None
                   ) -> list[dict]:
        """The reported constraints violated at ``x`` (default the baseline), worst
        first: what makes a request infeasible."""
        x = self.x0 if x is None else x
        values = self.constraint_values if values is None else values
        g = np.array(self.constraint_fn(x, values)).ravel()
        bad = [r for r in self._report(g, values) if not r["satisfied"]]
        return sorted(bad, key=lambda r: -r["scaled_value"])

    def result(self, best: RunResult, runs: list[RunResult] | None = None
               ) -> OptimizationResult:
        """Package a run: constraint report and an independent periodic re-solve."""
        runs = runs or [best]
        design = self.design_of(best)
        message = "optimal" if best.success else f"IPOPT: {best.status}"
        if not best.success:
            bad = self.violations(best.x, best.constraint_values)
            if bad:
                message += ("; not met at the last iterate: "
                            + "; ".join(r["constraint"] for r in bad[:3])
                            + (f" (and {len(bad) - 3} more)" if len(bad) > 3 else ""))
            message += self._sensitivity_note()
        result = OptimizationResult(
            converged=bool(best.success), status=best.status, message=message,
            iterations=best.iterations, target=self.spec.target,
            objective_metrics=[m.name for m, _ in self.objective],
            objective_baseline=self.base_objective, objective_optimum=None,
            variables=self.variables, design=design, speeds_rpm=list(self.spec.speeds_rpm),
            metrics_baseline=self.base_metrics, metrics_optimum=None,
            baseline_solutions=self.baseline, optimum_solutions=None,
            engine_baseline=self.engine, engine_optimum=None,
            solve_time=_time.perf_counter() - self.t_start, spec=self.spec,
            starts=[r.to_dict() for r in runs], constraint_report=self.report(best))
        if not best.success:
            return result
        # Independent check: re-solve the periodic problem at the optimum design, in every
        # case (scenario and speed), and the nominal design at every speed.
        unit = np.clip(self.layout.unit_design(best.x), 0, 1)
        cases = self.solve_cases(unit, [self.layout.unknowns(best.x, c)
                                        for c in range(len(self.cases))])
        if self.spec.scenarios:
            p_nom = design_parameters(self.model, self.variables, unit, self.spec.follow)
            resolved = [self.solver.solve(op, params=p_nom, warm=b)
                        for op, b in zip(self.ops, self.baseline, strict=True)]
        else:
            resolved = cases
        if cases is None or not all(r.converged for r in resolved):
            result.converged = False
            result.message = "IPOPT converged but the periodic re-solve at the optimum failed"
            return result
        result.optimum_solutions = resolved
        result.metrics_optimum = [compute_metrics(r) for r in resolved]
        if self.spec.scenarios:
            result.scenario_metrics_baseline = self.case_metrics
            result.scenario_metrics_optimum = [compute_metrics(r) for r in cases]
        result.objective_optimum = best.f
        result.engine_optimum = self.engine.with_values(design)
        result.solve_time = _time.perf_counter() - self.t_start
        return result

    def _sensitivity_note(self, rel_step: float = 0.01) -> str:
        """If the target barely depends on the design variables, say so (a failed
        solve is then more likely a target the variables cannot move than an
        infeasible request): relative change of each objective metric for a 1 % step
        of each variable across its bounds, by periodic re-solves."""
        base = {m.name: self.base_metrics[0][m.name] for m, _ in self.objective}
        largest = 0.0
        for v in self.variables:
            u = min(v.to_unit(v.baseline) + rel_step, 1.0)
            params = self.model.params({v.key: v.from_unit(u)}, validate=False)
            sol = self.solver.solve(self.ops[0], params=params, warm=self.baseline[0])
            if not sol.converged:
                return ""
            m = compute_metrics(sol, names=list(base))
            for name, b in base.items():
                largest = max(largest, abs(m[name] - b) / max(abs(b), 1e-300))
        if largest < 1e-4:
            return (f"; the target barely depends on the free variables "
                    f"({', '.join(v.key for v in self.variables)}: a 1 % step moves it by "
                    f"{largest:.1e} relative), so choose variables that act on it "
                    f"(e.g. --free flywheel for the speed fluctuation)")
        return ""


def check_spec(spec: OptimizationSpec) -> None:
    """One-line errors for a bad specification, before anything is built."""
    if spec.aggregate not in ("max", "sum"):
        raise MountoptInputError(f"--aggregate {spec.aggregate}: must be max or sum")
    if not spec.speeds_rpm:
        raise MountoptInputError("--speed-rpm: at least one speed")
    if not (isinstance(spec.starts, int) and spec.starts >= 1):
        raise MountoptInputError(f"--starts {spec.starts}: an integer >= 1")
    if spec.damping_ratio is not None:
        lo, hi = spec.damping_ratio
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise MountoptInputError(f"--damping-ratio {lo}:{hi}: need 0 <= LO < HI")
    for name, sense, value in spec.constraints:
        if sense not in ("<=", ">="):
            raise MountoptInputError(f"--constraint {name}{sense}{value}: use <= or >=")
        if not math.isfinite(value):
            raise MountoptInputError(f"--constraint {name}{sense}{value}: the value must be "
                                     "a finite number")
    if spec.robust_measure != "worst":
        robust_k(spec.robust_measure)
    for key, (lo, hi) in spec.bounds.items():
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise MountoptInputError(f"--bound {key}={lo}:{hi}: LO and HI finite, LO < HI")


def optimize(engine: Engine, spec: OptimizationSpec, n_intervals: int | None = None,
             progress=None) -> OptimizationResult:
    """Solve the design problem ``spec`` for ``engine`` (multi-start if asked).

    ``progress``: a bar (:func:`mountopt.infra.progress.progress_bar`) advanced once per start.
    A worst-case robust design over many scenarios is solved by scenario selection
    (:func:`optimize_worst_case`).
    """
    if (spec.scenarios and spec.robust_measure == "worst"
            and len(spec.scenarios) > ALL_SCENARIOS_UP_TO):
        return optimize_worst_case(engine, spec, n_intervals, progress)
    problem = DesignProblem(engine, spec, n_intervals)
    return multistart(problem, progress)


def multistart(problem: DesignProblem, progress=None) -> OptimizationResult:
    """Every start of a built problem (:meth:`DesignProblem.start_points`); the best
    converged run's result."""
    runs = []
    for xs in problem.start_points():
        runs.append(problem.run(x0=xs))
        if progress is not None:
            progress.update(1)
    good = [r for r in runs if r.success]
    best = min(good, key=lambda r: r.f) if good else runs[0]
    return problem.result(best, runs)


#: Worst-case designs over at most this many scenarios are solved with all of them in
#: one NLP; over more, by scenario selection.
ALL_SCENARIOS_UP_TO = 4
#: Scenario selection: rounds at most, and scenarios added per round at most.
SELECTION_ROUNDS, SELECTION_ADD = 8, 2


def optimize_worst_case(engine: Engine, spec: OptimizationSpec,
                        n_intervals: int | None = None, progress=None
                        ) -> OptimizationResult:
    """The worst-case robust design by scenario selection (an outer approximation).

    The NLP holds only an active set of scenarios (at first the worst at the nominal
    design: the largest objective and every one that breaks a constraint); at its
    optimum every scenario is evaluated through the same objective and constraint
    builders on numeric cycles (:meth:`DesignProblem.evaluate_scenario`); scenarios
    that break a constraint or exceed the NLP's worst case are added and the NLP solved
    again. When none is left the design is optimal for all scenarios: the optimum of a
    relaxation that is feasible for the full problem, with the same worst case, solves
    it. The result is that of the full scenario set (its metrics in every scenario).
    """
    scen = list(spec.scenarios or [])
    probe = DesignProblem(engine, replace(spec, scenarios=None, starts=1), n_intervals)
    unit = np.array([v.to_unit(v.baseline) for v in probe.variables])
    evals = [probe.evaluate_scenario(unit, sc) for sc in scen]
    if any(e is None for e in evals):
        bad = next(i for i, e in enumerate(evals) if e is None)
        raise MountoptInputError(f"baseline design in tolerance scenario {bad}: a periodic "
                                 "solve did not converge")
    active = _select(evals, [], None)
    result = None
    for _ in range(SELECTION_ROUNDS):
        problem = DesignProblem(engine, replace(spec, scenarios=[scen[i] for i in active]),
                                n_intervals)
        result = multistart(problem, progress)
        if not result.converged:
            break
        unit = np.array([v.to_unit(result.design[v.key]) for v in problem.variables])
        evals = [probe.evaluate_scenario(unit, sc) for sc in scen]
        if any(e is None for e in evals):
            result.converged = False
            result.message = ("the robust optimum of the selected scenarios has no periodic "
                              "steady state in another scenario")
            break
        worst_active = max(evals[i]["objective"] for i in active)
        new = _select(evals, active, worst_active)
        if not new:
            break
        active += new
    else:
        result.converged = False
        result.message = (f"scenario selection did not settle in {SELECTION_ROUNDS} rounds "
                          f"({len(active)} of {len(scen)} scenarios active)")
    result.spec = spec
    if result.converged:
        result.scenario_metrics_optimum = [compute_metrics(x) for e in evals
                                           for x in e["solutions"]]
        result.scenario_metrics_baseline = [m for sc in scen
                                            for m in probe.scenario_baseline(sc)]
        result.message = (f"optimal over all {len(scen)} scenarios ({len(active)} active "
                          "in the final NLP)")
    result.active_scenarios = sorted(active)
    return result


def _select(evals: list[dict], active: list[int], worst_active: float | None) -> list[int]:
    """Scenarios to add: those breaking a constraint (worst first) and the one with the
    largest objective if it exceeds the active scenarios' worst (or none is active)."""
    tol = 1e-6
    out = []
    broken = sorted((i for i, e in enumerate(evals) if e["violations"] and i not in active),
                    key=lambda i: -max(evals[i]["violations"].values()))
    out += broken[:SELECTION_ADD]
    top = max(range(len(evals)), key=lambda i: evals[i]["objective"])
    if top not in active and top not in out and (
            worst_active is None or evals[top]["objective"] > worst_active * (1 + tol)):
        out.append(top)
    return out


def physical_objective(result: OptimizationResult, metrics: list[dict]) -> list[float]:
    """The target's metric(s) at each operating point, in physical units."""
    return [m[result.objective_metrics[0]] for m in metrics]
