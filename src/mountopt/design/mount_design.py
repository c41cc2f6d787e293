"""Mount-system design on the spatial model: frequency placement, decoupling,
torque-roll-axis alignment and static limits (docs/optimize.md section 8).

Design variables are any mount keys (``mount.<name>.k_u``, ``c_w``, ``x``, ``rz``, ...;
shell patterns such as ``mount.*.k_?`` expand), ties make several keys one variable
(:mod:`mountopt.design.mount_variables`).
The modes are NLP variables (:mod:`mountopt.design.modal_nlp`), the static load
cases closed-form expressions of the mount stiffness. Without force targets the NLP
holds no periodic steady state (:class:`MountDesignProblem`); the same rows join the
periodic design NLP of :class:`~mountopt.design.problem.DesignProblem` through
``OptimizationSpec.mount_system`` (:func:`~mountopt.design.mount_rows.mount_system_rows`;
the requirements and their rows: :mod:`mountopt.design.mount_rows`).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from mountopt.description.engine import Engine, EngineError
from mountopt.design.design import DesignVariable
from mountopt.design.modal_nlp import (
    ModalBaseline,
    baseline_modes,
    track,
)
from mountopt.design.mount_rows import (
    MountSystemSpec,
    check_labels,
    check_mount_spec,
    mount_system_rows,
    window_of,
)
from mountopt.design.mount_variables import mount_variables, tied_parameters, tied_value
from mountopt.errors import MountoptInputError
from mountopt.model.modes import DIRECTIONS, engine_modes
from mountopt.model.spatial.static import static_cases

if TYPE_CHECKING:
    from mountopt.design.problem import OptimizationSpec


# -- the modal/static-only NLP --------------------------------------------------------
@dataclass
class _Keys:
    """What :func:`design_parameters` needs of a model: ``p0`` and ``param_index``."""

    param_keys: list[str]
    p0: np.ndarray

    def param_index(self, key: str) -> int:
        return self.param_keys.index(key)


@dataclass
class MountDesignResult:
    """Outcome of a mount-system design (``converged`` False: no optimum claimed)."""

    converged: bool
    status: str
    message: str
    iterations: int
    target: str
    objective_baseline: float
    objective_optimum: float | None
    variables: list[DesignVariable]
    follow: dict[str, str]
    design: dict[str, float]
    engine_baseline: Engine
    engine_optimum: Engine | None
    modes_baseline: object
    modes_optimum: object | None
    tracking: dict | None
    static_baseline: list
    static_optimum: list | None
    constraint_report: list[dict]
    check: list[dict] | None
    solve_time: float
    labels: list[str]
    periodic: object | None = None  # the DesignProblem's OptimizationResult, if any

    def to_dict(self) -> dict:
        ok = self.converged
        out = {
            "converged": ok, "status": self.status, "message": self.message,
            "iterations": self.iterations, "target": self.target,
            "objective_baseline": self.objective_baseline,
            "objective_optimum": self.objective_optimum if ok else None,
            "design": self.design if ok else None,
            "design_baseline": {v.key: v.baseline for v in self.variables},
            "bounds": {v.key: [v.low, v.high] for v in self.variables},
            "ties": self.follow,
            "mode_labels": self.labels,
            "modes_baseline": modes_table(self.modes_baseline, self.labels),
            "modes_optimum": (modes_table(self.modes_optimum, self.labels, self.tracking)
                              if ok else None),
            "static_baseline": [s.to_dict() for s in self.static_baseline],
            "static_optimum": ([s.to_dict() for s in self.static_optimum]
                               if ok and self.static_optimum is not None else None),
            "constraints": self.constraint_report,
            "check": self.check if ok else None,
            "solve_time_s": self.solve_time,
        }
        if self.periodic is not None:
            out["periodic"] = self.periodic.to_dict()
        return out


def modes_table(modes, labels: list[str], tracking: dict | None = None) -> list[dict]:
    """One row per tracked mode: its baseline label, frequency (Hz) and kinetic-energy
    shares (%). ``tracking`` (at an optimum): the numeric mode matched to each NLP mode."""
    rows = []
    for j, lab in enumerate(labels):
        k = j if tracking is None else tracking["match"][j]
        # At an optimum: the NLP's own mode shapes, verified as eigenvectors of the
        # numeric matrices (``tracking``); at the baseline: ``mountopt modes``.
        e = (modes.kinetic_energy_percent[:, k] if tracking is None
             else 100 * tracking["energy"][:, j])
        i = int(np.argmax(e))
        rows.append({"mode": j + 1, "label": lab,
                     "frequency_hz": float(modes.frequencies_hz[k]),
                     "label_share_percent": float(e[DIRECTIONS.index(lab)]),
                     "dominant": DIRECTIONS[i], "dominant_percent": float(e[i]),
                     "energy_percent": {a: float(e[n]) for n, a in enumerate(DIRECTIONS)},
                     **({"mac": tracking["mac"][j], "residual": tracking["residual"][j]}
                        if tracking else {})})
    return rows


class MountDesignProblem:
    """The modal/static NLP, built once (no periodic steady state inside).

    Decision vector ``[s (design in [0, 1]), Phi / row_scale (36), auxiliaries]``.
    """

    def __init__(self, engine: Engine, spec: MountSystemSpec, free: list[str] | None = None,
                 bounds: dict | None = None, ties: list | None = None,
                 tol: float = 1e-10, max_iter: int = 200):
        if not engine.parts.body.six_dof:
            raise MountoptInputError("mount-system design: needs a spatial engine "
                                     "(model.dof = \"spatial\")")
        from mountopt.design.expressions import Extras
        from mountopt.model.params import parameter_keys
        from mountopt.model.spatial.assemble import build_held

        check_mount_spec(spec, engine)
        self.t_start = _time.perf_counter()
        self.spec = spec
        self.variables, self.follow, self.engine = mount_variables(
            engine, free, bounds or {}, ties or [])
        self.held, p0 = build_held(self.engine)
        self.keys = _Keys(parameter_keys(self.engine), np.asarray(p0, float))
        M0, _, K0 = (np.array(a) for a in self.held(0.0, p0))
        self.base = baseline_modes(M0, K0)
        check_labels(spec, self.base)
        nv = len(self.variables)
        s = ca.MX.sym("s", nv)
        p = tied_parameters(self.keys, self.variables, s, self.follow)
        P = {k: p[i] for i, k in enumerate(self.keys.param_keys)}
        extras = Extras()
        self.s0 = np.array([v.to_unit(v.baseline) for v in self.variables])
        extras.known.append((s, self.s0))
        self.parts = mount_system_rows(spec, self.engine, self.held, p, P, self.base, extras)
        rows = self.parts.rows
        if self.parts.decouple is not None:
            objective = 1.0 - self.parts.decouple
            self.target = "decouple"
        else:
            objective = ca.MX(0.0)
            self.target = "feasible"
        x = ca.vertcat(s, *extras.x)
        self.x0 = np.concatenate([self.s0, np.array(extras.x0, float)])
        geq = ca.vertcat(*extras.eq)
        gin = ca.vertcat(*[r.expression for r in rows], *extras.g) if rows else ca.MX(0, 1)
        self.n_eq = geq.shape[0]
        self.row_index, k = [], self.n_eq
        for r in rows:
            self.row_index.append(k)
            k += r.expression.shape[0]
        g = ca.vertcat(geq, gin)
        self.lbx = np.full(x.shape[0], -np.inf)
        self.ubx = np.full(x.shape[0], np.inf)
        self.lbx[:nv], self.ubx[:nv] = 0.0, 1.0
        self.lbg = np.concatenate([np.zeros(self.n_eq), np.full(gin.shape[0], -np.inf)])
        self.ubg = np.zeros(g.shape[0])
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.tol": tol, "ipopt.max_iter": max_iter, "ipopt.acceptable_iter": 0,
                "ipopt.mu_strategy": "adaptive"}
        self.nlpsol = ca.nlpsol("mount_design", "ipopt",
                                {"x": x, "f": objective, "g": g}, opts)
        self.g_fn = ca.Function("g", [x], [g])
        self.f_fn = ca.Function("f", [x], [objective])
        self.base_objective = float(self.f_fn(self.x0))
        self.mode_fn = ca.Function("phi", [x], [self.parts.block.Phi])

    def design_of(self, x: np.ndarray) -> dict[str, float]:
        unit = np.clip(np.asarray(x)[:len(self.variables)], 0, 1)
        return {v.key: float(v.from_unit(unit[i])) for i, v in enumerate(self.variables)}

    def report(self, x: np.ndarray) -> list[dict]:
        """Each row's scaled value at ``x`` (<= 0: satisfied), as the NLP sees it."""
        g = np.array(self.g_fn(x)).ravel()
        out = []
        for r, i in zip(self.parts.rows, self.row_index, strict=True):
            if r.family == "decouple":
                continue
            v = float(np.max(g[i:i + r.expression.shape[0]]))
            out.append({"constraint": r.label, "family": r.family, "scaled_value": v,
                        "active": bool(abs(v) < 1e-5), "satisfied": bool(v <= 1e-6)})
        return out

    def _ipopt(self, x0: np.ndarray | None = None) -> tuple[np.ndarray, dict, float]:
        sol = self.nlpsol(x0=self.x0 if x0 is None else x0, lbx=self.lbx, ubx=self.ubx,
                          lbg=self.lbg, ubg=self.ubg)
        return np.array(sol["x"]).ravel(), self.nlpsol.stats(), float(sol["f"])

    def feasible_start(self) -> tuple[dict[str, float], np.ndarray] | None:
        """(design, tracked mode matrix) of a converged solve, or None: the starting
        point of a combined design (phase 1, :func:`combined_design`)."""
        x, st, _ = self._ipopt()
        if st["return_status"] != "Solve_Succeeded":
            return None
        return self.design_of(x), np.array(self.mode_fn(x))

    def solve(self, x0: np.ndarray | None = None) -> MountDesignResult:
        x, st, f_opt = self._ipopt(x0)
        ok = st["return_status"] == "Solve_Succeeded"
        report = self.report(x)
        message = "optimal" if ok else f"IPOPT: {st['return_status']}"
        if not ok:
            bad = sorted((r for r in report if not r["satisfied"]),
                         key=lambda r: -r["scaled_value"])
            if bad:
                message += "; not met: " + "; ".join(r["constraint"] for r in bad[:3]) + (
                    f" (and {len(bad) - 3} more)" if len(bad) > 3 else "")
        design = self.design_of(x)
        base_engine = self.engine
        modes0 = engine_modes(base_engine)
        cases = self.spec.cases()
        static0 = static_cases(base_engine, cases)
        res = MountDesignResult(
            converged=ok, status=st["return_status"], message=message,
            iterations=int(st["iter_count"]), target=self.target,
            objective_baseline=self.base_objective,
            objective_optimum=f_opt if ok else None,
            variables=self.variables, follow=self.follow, design=design,
            engine_baseline=base_engine, engine_optimum=None, modes_baseline=modes0,
            modes_optimum=None, tracking=None, static_baseline=static0,
            static_optimum=None, constraint_report=report, check=None,
            solve_time=0.0, labels=self.base.label_names)
        if ok:
            values = dict(design)
            values.update({k: tied_value(design[lead.lstrip("-")], lead)
                           for k, lead in self.follow.items()})
            try:
                eng = base_engine.with_values(values)
            except EngineError as err:  # pragma: no cover - bounds are inside the ranges
                raise MountoptInputError(str(err)) from None
            res.engine_optimum = eng
            res.modes_optimum = engine_modes(eng)
            res.static_optimum = static_cases(eng, cases)
            mm = res.modes_optimum.matrices
            res.tracking = track(self.base, np.array(self.mode_fn(x)), mm["M"], mm["K"])
            res.check = check_design(self.spec, eng, self.base, res.tracking,
                                     res.modes_optimum, res.static_optimum)
            if not all(c["satisfied"] for c in res.check):
                bad = [c["constraint"] for c in res.check if not c["satisfied"]]
                res.converged = False
                res.message = "the independent check at the optimum fails: " + "; ".join(bad)
        res.solve_time = _time.perf_counter() - self.t_start
        return res


def check_design(spec: MountSystemSpec, engine: Engine, base: ModalBaseline, tracking: dict,
                 modes, statics: list, tol: float = 1e-6) -> list[dict]:
    """Every requirement of ``spec`` recomputed from ``mountopt modes`` and ``mountopt
    static`` at a design (numeric eigenpairs matched to the tracked modes by MAC).
    ``value`` in the requirement's units; ``satisfied`` to ``tol`` relative."""
    out = []

    def add(label, value, lim, sense, scale=None):
        s = max(abs(lim), 1e-12) if scale is None else scale
        ok = (value - lim) / s <= tol if sense == "<=" else (lim - value) / s <= tol
        out.append({"constraint": label, "value": float(value), "limit": float(lim),
                    "satisfied": bool(ok)})

    f = tracking["freq_hz"]
    E = tracking["energy"]  # fractions
    for j, r in enumerate(tracking["residual"]):
        add(f"mode {j + 1} ({base.label_names[j]}) is an eigenvector of the design's "
            "matrices (relative residual)", r, 1e-6, "<=", 1.0)
    names = base.label_names
    window = window_of(spec, engine)
    if window is not None:
        for j in range(6):
            if window[0] > 0:
                add(f"frequency mode {j + 1} ({names[j]}) >= {window[0]:g} Hz", f[j],
                    window[0], ">=")
            add(f"frequency mode {j + 1} ({names[j]}) <= {window[1]:.4g} Hz", f[j],
                window[1], "<=")
    if spec.min_separation:
        order = np.argsort(base.lam)
        for a, b in zip(order[:-1], order[1:], strict=True):
            add(f"separation mode {b + 1} - mode {a + 1} >= {spec.min_separation:g} Hz",
                f[b] - f[a], spec.min_separation, ">=", max(spec.min_separation, 1.0))
    for kind, d, sense, value in spec.constraints:
        if kind == "tra_force":
            add(f"tra_force <= {value:g} N/rad", tra_force(modes), value, "<=",
                max(value, 1.0))
            continue
        if kind == "tra_angle":
            axis = tracking["phi"][3:, base.roll]
            tra = modes.torque_roll_axis
            ang = math.acos(min(1.0, abs(axis @ tra) / np.linalg.norm(axis)))
            add(f"tra_angle {sense} {math.degrees(value):g} deg", ang, value, sense,
                max(value, 1e-3))
            continue
        j = base.mode_of(d)
        if kind == "ke":
            add(f"ke:{d} {sense} {value:g}", E[DIRECTIONS.index(d), j], value, sense, 1.0)
        else:
            add(f"freq:{d} {sense} {value:g} Hz", f[j], value, sense)
    for res in statics:
        if spec.max_rotation is not None:
            for i, a in enumerate(("rx", "ry", "rz")):
                add(f"static {a} <= {spec.max_rotation:g} rad ({res.case.name})",
                    abs(res.block[3 + i]), spec.max_rotation, "<=")
        if spec.max_deflection is not None:
            for name, d in res.mounts.items():
                for i, (a, lim) in enumerate(zip("uvw", spec.max_deflection, strict=True)):
                    if lim is not None:
                        add(f"static deflection {name} {a} <= {lim * 1e3:g} mm "
                            f"({res.case.name})", abs(d["deflection_local_m"][i]), lim, "<=")
    return out


def tra_force(modes) -> float:
    """Force (N/rad) of the mounts for a unit rotation about the torque roll axis through
    the centre of mass (0: the elastic decoupling of the torque roll axis), from the
    numeric matrices of ``mountopt modes``."""
    from mountopt.model.modes import to_centre_of_mass

    T, _, _ = to_centre_of_mass(modes.matrices["M"], modes.coords)
    Ti = np.linalg.inv(T)
    KG = Ti.T @ modes.matrices["K"] @ Ti
    return float(np.linalg.norm(KG[0:3, 3:6] @ modes.torque_roll_axis))


def design_mount_system(engine: Engine, spec: MountSystemSpec, free: list[str] | None = None,
                        bounds: dict | None = None, ties: list | None = None,
                        **kw: float) -> MountDesignResult:
    """Build and solve a :class:`MountDesignProblem` (``kw``: its ``tol``,
    ``max_iter``)."""
    return MountDesignProblem(engine, spec, free, bounds, ties, **kw).solve()


def combined_variables(engine: Engine, spec: MountSystemSpec, free: list[str] | None,
                       bounds: dict, ties: list) -> tuple[list, dict, Engine]:
    """``(variables, follow, engine with the ties applied)`` of a combined design, every
    key, bound, tie and limit checked (:func:`~mountopt.design.mount_rows.
    check_mount_spec`), nothing solved: what :func:`combined_design` solves and
    ``--show-bounds`` lists."""
    check_mount_spec(spec, engine)
    variables, follow, eng = mount_variables(engine, free, bounds, ties)
    if any(v.startswith("-") for v in follow.values()):
        raise MountoptInputError("--tie with -KEY: only for modal/static designs (--target "
                                 "decouple); with force targets ties are equalities")
    return variables, follow, eng


def combined_design(engine: Engine, spec: MountSystemSpec, ospec: OptimizationSpec,
                    free: list[str] | None = None, bounds: dict | None = None,
                    ties: list | None = None, intervals: int | None = None,
                    progress=None) -> MountDesignResult:
    """Force targets at the periodic steady states with the modal and static rows of
    ``spec`` in the same :class:`~mountopt.design.problem.DesignProblem`: ``ospec``
    says the target, speeds and periodic limits (its design variables are the mount
    system's: ``free``, ``bounds``, ``ties`` as :func:`combined_variables`); the mesh
    has ``intervals``. The optimum is re-checked by ``mountopt modes``, ``mountopt
    static`` and the periodic re-solve of :meth:`DesignProblem.result`."""
    from mountopt.design.problem import DesignProblem

    t0 = _time.perf_counter()
    variables, follow, eng = combined_variables(engine, spec, free, bounds or {},
                                                ties or [])
    ospec = replace(ospec, free=[v.key for v in variables],
                    bounds={v.key: (v.low, v.high) for v in variables},
                    follow=dict(follow))
    wanted = any(True for _ in _spec_rows(spec))
    # Without modal or static rows the NLP holds no modes (nothing to track).
    ospec.mount_system = spec if wanted else None
    # Phase 1: the modal/static rows alone (cheap, no steady state), maximising the
    # smallest dominant share; its optimum, feasible for every row of the combined NLP,
    # is the combined NLP's start (from the baseline IPOPT often wanders through mode
    # crossings without finding a feasible point: docs/optimize.md 8.3).
    phase1 = None
    if wanted:
        phase1 = MountDesignProblem(engine, replace(spec, decouple=True), free, bounds,
                                    ties).feasible_start()
    problem = DesignProblem(eng, ospec, intervals)
    starts = problem.start_points()
    if phase1 is not None:
        x1 = problem.start_at(phase1[0])
        if x1 is not None:
            i = problem.layout.nv + problem.layout.n_ops * problem.layout.n_w + \
                problem.mount_offset
            z = (phase1[1] / problem.mount_base.row_scale[:, None]).ravel(order="F")
            x1[i:i + z.size] = z
            starts = [x1, *starts[1:]]
    runs = []
    for xs in starts:
        runs.append(problem.run(x0=xs))
        if progress is not None:
            progress.update(1)
    good = [r for r in runs if r.success]
    best = min(good, key=lambda r: r.f) if good else runs[0]
    opt = problem.result(best, runs)
    if wanted:
        base = problem.mount_base
    else:
        M0, _, K0 = (np.array(a) for a in problem.model.held(0.0, problem.model.p0))
        base = baseline_modes(M0, K0)
    cases = spec.cases()
    modes0 = engine_modes(eng)
    res = MountDesignResult(
        converged=opt.converged, status=opt.status, message=opt.message,
        iterations=opt.iterations, target=opt.target,
        objective_baseline=opt.objective_baseline, objective_optimum=opt.objective_optimum,
        variables=problem.variables, follow=follow, design=opt.design,
        engine_baseline=eng, engine_optimum=opt.engine_optimum, modes_baseline=modes0,
        modes_optimum=None, tracking=None, static_baseline=static_cases(eng, cases),
        static_optimum=None, constraint_report=opt.constraint_report, check=None,
        solve_time=0.0, labels=base.label_names, periodic=opt)
    if opt.converged:
        e1 = opt.engine_optimum.with_values({k: opt.design[v] for k, v in follow.items()})
        res.engine_optimum = e1
        res.modes_optimum = engine_modes(e1)
        res.static_optimum = static_cases(e1, cases)
        res.check = []
        if wanted:
            phi = np.array(ca.Function("phi", [problem.x_sym],
                                       [problem.mount_parts.block.Phi])(best.x))
            mm = res.modes_optimum.matrices
            res.tracking = track(base, phi, mm["M"], mm["K"])
            res.check = check_design(spec, e1, base, res.tracking, res.modes_optimum,
                                     res.static_optimum)
        else:  # no modes in the NLP: each label's mode by the assignment at the optimum
            mm = res.modes_optimum.matrices
            num = baseline_modes(mm["M"], mm["K"])
            order = [num.labels.index(lab) for lab in base.labels]
            res.tracking = track(base, num.phi[:, order], mm["M"], mm["K"])
        res.check += periodic_check(opt)
        if not all(c["satisfied"] for c in res.check):
            res.converged = False
            res.message = "the independent check at the optimum fails: " + "; ".join(
                c["constraint"] for c in res.check if not c["satisfied"])
    res.solve_time = _time.perf_counter() - t0
    return res


def _spec_rows(spec: MountSystemSpec):
    """The kinds of rows ``spec`` asks for (empty: nothing modal or static)."""
    if spec.frequency_window is not None:
        yield "window"
    if spec.min_separation:
        yield "separation"
    yield from (c[0] for c in spec.constraints)
    if spec.static:
        yield "static"


def periodic_check(opt) -> list[dict]:
    """The user constraints on periodic metrics, from the re-solved steady states
    (``metrics_optimum``: ``compute_metrics`` of an independent periodic solve)."""
    out = []
    for name, sense, value in (opt.spec.constraints if opt.spec else []):
        for rpm, m in zip(opt.speeds_rpm, opt.metrics_optimum, strict=True):
            v = m[name]
            s = max(abs(value), 1e-12)
            ok = (v - value) / s <= 1e-6 if sense == "<=" else (value - v) / s <= 1e-6
            out.append({"constraint": f"{name} {sense} {value:g} @ {rpm:g} r/min",
                        "value": float(v), "limit": float(value), "satisfied": bool(ok)})
    return out
