"""Cycle metrics as CasADi expressions of a collocation solution (for the NLP).

These mirror :mod:`mountopt.metrics` term by term on the *same samples* (the
collocation points) with the *same quadrature*: time mean = sum(w_theta g / omega)/T,
amplitude = (max - min)/2 over the samples, RMS of the alternating part, order
n/2 amplitude = 2 |c_n|. The outputs are interpolated to the samples from their
values at the collocation nodes (compute_metrics evaluates them at the interpolated
states): exact for outputs linear in the states (the mount forces), within the
interpolation error O(h^(d+1)) otherwise (friction loss: 1.6e-6 relative on the
default mesh). Tests check the NLP's objective against ``compute_metrics`` of an
independent periodic re-solve.

Max/min are written in epigraph form: bound variables ``hi >= g_i``, ``lo <= g_i``
at every sample, so that ``(hi - lo)/2`` is an upper bound of the amplitude that is
tight at a minimiser. Such metrics may therefore be minimised or bounded above
(``NAME<=VALUE``), never maximised or bounded below.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..metrics import force_signals, spectrum_signals
from ..periodic import CollocationSolver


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

    def value(self, expr: ca.MX) -> float:
        """Numeric value of ``expr`` at the current guesses."""
        syms = [s for s, _ in self.known] + self.x
        vals = [v for _, v in self.known] + self.x0
        return float(ca.Function("value", syms, [expr], {"allow_free": True})(*vals))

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
        scale = max(abs(self.value(ca.sum2(terms))), self.value(ca.sum2(ca.fabs(terms))),
                    1e-12)
        prev = 0
        for k in range(n):
            part = prev + ca.sum2(terms[:, k * block:(k + 1) * block])
            # The NLP variable is the partial sum in units of ``scale`` (order one,
            # like every other variable IPOPT sees).
            v = scale * self.variable(f"{name}_{k}", self.value(part) / scale)
            self.eq.append((v - part) / scale)
            prev = v
        return prev


class CycleExpressions:
    """Metric expressions for one operating point's collocation unknowns ``w``."""

    def __init__(self, solver: CollocationSolver, w: ca.MX, p: ca.MX, period: float,
                 w_guess: np.ndarray, p_guess: np.ndarray, extras: Extras | None, tag: str):
        """``extras=None``: max/min written directly (``mmax``/``mmin``) instead of in
        epigraph form -- for reduced-space functions of the design, not for NLPs."""
        self.solver, self.p, self.period, self.extras, self.tag = solver, p, period, extras, tag
        # Outputs at the nodes, interpolated to the reporting samples by the interval
        # polynomials (CollocationSolver evaluates them at the interpolated sample
        # states instead; the two differ by the interpolation error, O(h^(d+1))).
        Xn, tn, last = solver.nodes_function(w)
        n = Xn.shape[1]
        U = ca.vertcat(ca.repmat(last, 1, n), ca.DM.zeros(1, n))
        self._node_args = (Xn, ca.repmat(p, 1, n), U)
        self.X, self.t = Xn @ solver.interp, tn @ solver.interp
        self._rows: dict[int, ca.MX] = {}
        self.load = last
        self.names = solver.model.output_names
        n_q = solver.model.n_q  # crank speed is state n_q (after the n_q coordinates)
        self.lateral = solver.model.lateral
        self.w_t = ca.DM(solver.sample_weights).T / self.X[n_q, :]
        # Numeric values at the guess, to initialise epigraph variables.
        Xg, _, lg = solver.nodes_function(w_guess)
        Ug = np.vstack([np.full(n, float(lg)), np.zeros(n)])
        Yg = solver.model.outputs.map(n)(Xg, p_guess, Ug)
        self._Xg = solver.to_samples(np.array(Xg).T).T
        self._Yg = solver.to_samples(np.array(Yg).T).T
        self._cache: dict[str, ca.MX] = {}

    # -- signals -------------------------------------------------------------------
    def signal(self, column: str) -> tuple[ca.MX, np.ndarray]:
        states = {"roll_rad": 1, "bounce_m": 2,
                  "crank_speed_rad_s": self.solver.model.n_q}
        if self.lateral:
            states["lateral_m"] = 3
        if column in states:
            i = states[column]
            return self.X[i, :], self._Xg[i]
        i = self.names.index(column)
        if i not in self._rows:
            # Only the outputs a metric uses are part of the NLP: each is its own
            # mapped SX Function (the mount forces are ~20 instructions, all fifteen
            # outputs ~1300), so that derivatives do not carry the others along.
            Xn, Pn, U = self._node_args
            fn = output_row(self.solver.model.outputs, i)
            self._rows[i] = fn.map(Xn.shape[1], "serial")(Xn, Pn, U) @ self.solver.interp
        return self._rows[i], self._Yg[i]

    def mean(self, g: ca.MX, name: str = "mean") -> ca.MX:
        terms = self.w_t * g / self.period
        if self.extras is None:
            return ca.sum2(terms)
        return self.extras.lift_sum(f"{self.tag}_{name}", terms,
                                    self.X.shape[1] // self.solver.N)

    def mean_square(self, g: ca.MX) -> ca.MX:
        """<(g - <g>)^2>: the RMS squared, without the square root."""
        return self.mean((g - self.mean(g)) ** 2, "msq")

    def rms(self, g: ca.MX) -> ca.MX:
        return ca.sqrt(self.mean_square(g))

    def squared_metric(self, name: str) -> ca.MX:
        """The metric ``name`` squared, written without a square root where it has one
        (RMS metrics: their mean square), so that it stays smooth where it vanishes."""
        if name == "transmitted_force_vector_rms_N" and self.lateral:
            return (self.mean_square(self.signal("transmitted_force_N")[0])
                    + self.mean_square(self.signal("transmitted_lateral_force_N")[0]))
        m = re.fullmatch(r"(\w+)_rms_N", name)
        if m and m.group(1) in force_signals(self.lateral):
            return self.mean_square(self.signal(force_signals(self.lateral)[m.group(1)])[0])
        return self.metric(name)[0] ** 2

    def bounds(self, column: str) -> tuple[ca.MX, ca.MX]:
        """Epigraph (hi, lo) of a signal over the samples."""
        key = f"bounds:{column}"
        if key not in self._cache and self.extras is None:
            g, _ = self.signal(column)
            self._cache[key] = (ca.mmax(g), ca.mmin(g))
        if key not in self._cache:
            g, guess = self.signal(column)
            hi = self.extras.variable(f"{self.tag}_{column}_hi", guess.max())
            lo = self.extras.variable(f"{self.tag}_{column}_lo", guess.min())
            scale = _scale(guess)
            self.extras.g.append((g - hi).T / scale)
            self.extras.g.append((lo - g).T / scale)
            self._cache[key] = (hi, lo)
        return self._cache[key]

    def abs_peak(self, column: str) -> ca.MX:
        g, guess = self.signal(column)
        if self.extras is None:
            return ca.mmax(ca.fabs(g))
        pk = self.extras.variable(f"{self.tag}_{column}_peak", np.abs(guess).max())
        scale = _scale(guess)
        self.extras.g.append((g - pk).T / scale)
        self.extras.g.append((-g - pk).T / scale)
        return pk

    def amplitude(self, column: str) -> ca.MX:
        hi, lo = self.bounds(column)
        return (hi - lo) / 2

    def order(self, column: str, order: float) -> ca.MX:
        g, _ = self.signal(column)
        arg = 2 * np.pi * 2 * order * self.t / self.period
        re_ = self.mean(g * ca.cos(arg), f"re{order:g}")
        im_ = self.mean(g * ca.sin(arg), f"im{order:g}")
        return 2 * ca.sqrt(re_**2 + im_**2 + 1e-30)

    # -- metrics by the names of compute_metrics -------------------------------------
    def metric(self, name: str) -> tuple[ca.MX, bool]:
        """(expression, is_upper_bound) of the metric ``name``.

        ``is_upper_bound`` marks epigraph metrics (valid only minimised or in <=).
        """
        omega_mean = 4 * np.pi / self.period
        simple = {
            "load_torque_Nm": lambda: self.load,
            "mean_speed_rad_s": lambda: ca.MX(omega_mean),
            "mean_power_W": lambda: self.load * omega_mean,
            "friction_loss_W": lambda: self.mean(self.signal("friction_power_W")[0]),
            "roll_mean_rad": lambda: self.mean(self.X[1, :]),
            "bounce_mean_m": lambda: self.mean(self.X[2, :]),
        }
        if name in simple:
            return simple[name](), False
        upper = {
            "speed_fluctuation": lambda: 2 * self.amplitude("crank_speed_rad_s") / omega_mean,
            "roll_amplitude_rad": lambda: self.amplitude("roll_rad"),
            "bounce_amplitude_m": lambda: self.amplitude("bounce_m"),
            "top_lateral_amplitude_m": lambda: self.amplitude("top_lateral_m"),
            "top_vertical_amplitude_m": lambda: self.amplitude("top_vertical_m"),
            "top_displacement_amplitude_m": lambda: ca.sqrt(
                self.amplitude("top_lateral_m") ** 2 + self.amplitude("top_vertical_m") ** 2),
            "crank_torque_range_Nm": lambda: 2 * self.amplitude("crank_inertia_torque_Nm"),
            "crank_torque_max_Nm": lambda: self.bounds("crank_inertia_torque_Nm")[0],
            "max_mount_force_amplitude_N": lambda: self._max_of(
                self.amplitude("mount_a_force_N"), self.amplitude("mount_b_force_N")),
        }
        if name in upper:
            return upper[name](), True
        if self.lateral:
            vector = {
                "lateral_mean_m": (lambda: self.mean(self.X[3, :]), False),
                "lateral_amplitude_m": (lambda: self.amplitude("lateral_m"), True),
                "transmitted_force_vector_rms_N": (lambda: ca.sqrt(
                    self.squared_metric("transmitted_force_vector_rms_N")), False),
                "transmitted_force_vector_amplitude_N": (self._vector_amplitude, True),
            }
            if name in vector:
                expr, upper = vector[name]
                return expr(), upper
        for sig, col in force_signals(self.lateral).items():
            if name == f"{sig}_mean_N":
                return self.mean(self.signal(col)[0]), False
            if name == f"{sig}_rms_N":
                return self.rms(self.signal(col)[0]), False
            if name == f"{sig}_amplitude_N":
                return self.amplitude(col), True
            if name == f"{sig}_peak_to_peak_N":
                return 2 * self.amplitude(col), True
            if name == f"{sig}_peak_N":
                return self.abs_peak(col), True
        m = re.fullmatch(r"(\w+)_order_([0-9.]+)", name)
        if m:
            signals = spectrum_signals(self.lateral)
            if m.group(1) in signals:
                return self.order(signals[m.group(1)], float(m.group(2))), False
        raise ValueError(f"metric {name!r}: not available in the optimiser; see "
                         "docs/optimize.md for the list")

    def _vector_amplitude(self) -> ca.MX:
        """max_j |F_j - <F>| of the transmitted force vector (epigraph on its square)."""
        fv, gv = self.signal("transmitted_force_N")
        fl, gl = self.signal("transmitted_lateral_force_N")
        sq = (fv - self.mean(fv, "mv")) ** 2 + (fl - self.mean(fl, "ml")) ** 2
        if self.extras is None:
            return ca.sqrt(ca.mmax(sq))
        guess = (gv - gv.mean()) ** 2 + (gl - gl.mean()) ** 2
        s = self.extras.variable(f"{self.tag}_vector_sq", guess.max())
        self.extras.g.append((sq - s).T / _scale(guess))
        return ca.sqrt(s)

    def _max_of(self, a: ca.MX, b: ca.MX) -> ca.MX:
        if self.extras is None:
            return ca.fmax(a, b)
        av, bv = self.extras.value(a), self.extras.value(b)
        s = self.extras.variable(f"{self.tag}_max", max(av, bv))
        scale = max(abs(av), abs(bv), 1e-12)
        self.extras.g.append((a - s) / scale)
        self.extras.g.append((b - s) / scale)
        return s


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


def _scale(guess: np.ndarray) -> float:
    """Typical magnitude of a sampled signal (for constraint scaling)."""
    return float(max(np.max(np.abs(guess)), 1e-12))
