"""The symbolic cycle context: registry metrics as CasADi expressions of collocation
unknowns (for the design NLP and the reduced-space sensitivities).

:class:`SymbolicCycle` provides the primitives of :mod:`mountopt.metrics.reductions`
on the *same samples* (the reporting Gauss points of the collocation intervals) with
the *same quadrature* as the numeric evaluator: states interpolated from the nodes by
the interval polynomials, outputs evaluated at those interpolated states (as
``PeriodicSolution`` does), time mean = sum(w_theta g / omega) / T. A metric's NLP
expression is therefore its ``compute_metrics`` value as a function of the unknowns,
exactly (tests/test_metric_registry.py).

Max/min in an NLP (``extras`` given) are written in epigraph form: a bound variable
``hi >= g_i`` at every sample, so that e.g. ``(hi - lo)/2`` is an upper bound of the
amplitude that is tight at a minimiser. Such metrics (``bound`` "upper") may only be
minimised or bounded above. Without ``extras`` (reduced-space functions of the design)
they are ``mmax``/``mmin`` directly. Sums over all samples inside nonlinear functions
(RMS, order amplitudes) are lifted into chained partial sums (:meth:`Extras.lift_sum`),
which keeps the NLP's Jacobian and Hessian sparse.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from mountopt.metrics import Metric
from mountopt.solvers.periodic import CollocationSolver


@dataclass
class Extras:
    """Auxiliary NLP variables and constraints added while building metrics.

    ``known`` holds (symbol, value) of the problem's other variables so that guesses
    for new auxiliaries can be evaluated. ``g`` entries must be <= 0, ``eq`` == 0.
    """

    x: list = field(default_factory=list)
    x0: list = field(default_factory=list)
    g: list = field(default_factory=list)
    eq: list = field(default_factory=list)
    known: list = field(default_factory=list)

    def variable(self, name: str, guess: float) -> ca.MX:
        v = ca.MX.sym(name)
        self.x.append(v)
        self.x0.append(float(guess))
        return v

    def value(self, expr: ca.MX) -> np.ndarray:
        """Numeric value of ``expr`` at the current guesses."""
        syms = [s for s, _ in self.known] + self.x
        vals = [v for _, v in self.known] + self.x0
        return np.array(ca.Function("value", syms, [expr], {"allow_free": True})(*vals))

    def scalar(self, expr: ca.MX) -> float:
        """Numeric value of a scalar ``expr`` at the current guesses."""
        return float(self.value(expr).ravel()[0])

    def lift_sum(self, name: str, terms: ca.MX, block: int) -> ca.MX:
        """A variable equal to ``sum(terms)``, built as a chain of partial sums.

        Nonlinear functions of a sum over all samples (RMS, order amplitudes) would
        make the Lagrangian Hessian dense, and one constraint row over all samples
        would make the Jacobian's forward colouring need a colour per sample; partial
        sums over ``block`` samples (one collocation interval) keep both sparse.
        """
        n = terms.shape[1] // block
        # Scaled by the size of the terms, not of their sum: a sum that cancels (the
        # mean of a lateral or a momentum-balanced force, ~1e-9 N) would otherwise
        # scale its equalities by 1e9 and wreck IPOPT's steps.
        vals = self.value(terms).ravel()
        scale = max(abs(vals.sum()), np.abs(vals).sum(), 1e-12)
        prev, acc = 0, 0.0
        for k in range(n):
            part = prev + ca.sum2(terms[:, k * block:(k + 1) * block])
            acc += vals[k * block:(k + 1) * block].sum()
            # The NLP variable is the partial sum in units of ``scale`` (order one,
            # like every other variable IPOPT sees).
            v = scale * self.variable(f"{name}_{k}", acc / scale)
            self.eq.append((v - part) / scale)
            prev = v
        return prev


class SymbolicCycle:
    """The cycle context of one operating point's collocation unknowns ``w``.

    Parameters
    ----------
    solver
        The collocation solver whose unknowns ``w`` are.
    w, p
        Unknowns (MX, physical units) and parameter vector (MX) of this point.
    period
        Cycle time T (s, a number: the point's speed is given).
    extras
        Where epigraph variables and lifted sums go (an NLP), or ``None`` for direct
        ``mmax``/``mmin`` and plain sums (a reduced-space function).
    tag
        Prefix of this point's auxiliary variable names.
    """

    ops = ca
    tiny = 1e-30  # keeps sqrt(re^2 + im^2) differentiable where an order vanishes

    def __init__(self, solver: CollocationSolver, w: ca.MX, p: ca.MX, period: float,
                 extras: Extras | None, tag: str):
        self.solver, self.p, self.period, self.extras, self.tag = solver, p, period, extras, tag
        model = solver.model
        Xn, tn, last = solver.nodes_function(w)
        self.X = Xn @ solver.interp  # states at the reporting samples
        self.X[0, :] = ca.DM(solver.sample_theta).T
        self.time = tn @ solver.interp
        self.load_torque = last
        self.mean_speed = 4 * np.pi / period
        self._columns = {c: i + 1 for i, c in enumerate(model.state_columns)}
        self._w_t = ca.DM(solver.sample_weights).T / self.X[model.n_q, :]
        self._block = self.X.shape[1] // solver.N
        self._signals: dict[str, ca.MX] = {}
        self._cache: dict[str, ca.MX] = {}

    # -- primitives of the reductions ----------------------------------------------------
    def signal(self, column: str) -> ca.MX:
        if column not in self._signals:
            if column in self._columns:
                self._signals[column] = self.X[self._columns[column], :]
            else:
                model = self.solver.model
                i = model.output_names.index(column)
                n = self.X.shape[1]
                nu = model.outputs.size1_in(2)
                U = ca.vertcat(ca.repmat(self.load_torque, 1, n), ca.DM.zeros(nu - 1, n))
                # Only the outputs a metric uses are part of the NLP, each its own mapped
                # SX Function (the mount forces are ~20 instructions, all outputs ~1300).
                row = output_row(model.outputs, i).map(n, "serial")
                self._signals[column] = row(self.X, ca.repmat(self.p, 1, n), U)
        return self._signals[column]

    def mean(self, values: ca.MX, tag: str = "") -> ca.MX:
        key = f"mean:{tag}" if tag else None
        if key and key in self._cache:
            return self._cache[key]
        terms = self._w_t * values / self.period
        out = (ca.sum2(terms) if self.extras is None else
               self.extras.lift_sum(f"{self.tag}_{_safe(tag) or 'mean'}", terms, self._block))
        if key:
            self._cache[key] = out
        return out

    def max(self, values: ca.MX, tag: str = "") -> ca.MX:
        key = f"max:{tag}" if tag else None
        if key and key in self._cache:
            return self._cache[key]
        if self.extras is None:
            out = ca.mmax(values)
        else:
            guess = self.extras.value(values).ravel()
            out = self.extras.variable(f"{self.tag}_{_safe(tag) or 'max'}", guess.max())
            scale = float(max(np.max(np.abs(guess)), 1e-12))
            self.extras.g.append((values - out).T / scale)
        if key:
            self._cache[key] = out
        return out

    def maximum(self, values: list, tag: str = "") -> ca.MX:
        if self.extras is None:
            out = values[0]
            for v in values[1:]:
                out = ca.fmax(out, v)
            return out
        guesses = [self.extras.scalar(v) for v in values]
        s = self.extras.variable(f"{self.tag}_largest", max(guesses))
        scale = max(max(abs(g) for g in guesses), 1e-12)
        self.extras.g += [(v - s) / scale for v in values]
        return s

    @staticmethod
    def concat(*parts: ca.MX) -> ca.MX:
        return ca.horzcat(*parts)

    def static(self, column: str) -> ca.MX:
        q = self.solver.model.static_state(self.p, self.load_torque)
        return q[self._columns[column]]

    # -- metrics ---------------------------------------------------------------------------
    def value(self, metric: Metric) -> ca.MX:
        """The metric's expression (an epigraph bound if ``metric.upper_bound``)."""
        return metric.value(self)

    def square(self, metric: Metric) -> ca.MX:
        """A smooth form of the metric squared (same minimiser; no root where an RMS
        or an order amplitude vanishes)."""
        return metric.square(self)


def _safe(tag: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in tag)[:60]


_ROW_CACHE: dict[tuple[int, int], tuple[ca.Function, ca.Function]] = {}


def output_row(outputs: ca.Function, i: int) -> ca.Function:
    """Row ``i`` of the model's ``outputs`` Function alone (unused outputs pruned)."""
    key = (id(outputs), i)
    hit = _ROW_CACHE.get(key)
    if hit is not None and hit[0] is outputs:
        return hit[1]
    args = [ca.SX.sym(outputs.name_in(k), outputs.sparsity_in(k))
            for k in range(outputs.n_in())]
    row = ca.Function(f"{outputs.name()}_{i}", args, [outputs(*args)[i]],
                      outputs.name_in(), [outputs.name_out(0)], {"cse": True})
    if len(_ROW_CACHE) > 256:
        _ROW_CACHE.clear()
    _ROW_CACHE[key] = (outputs, row)
    return row
