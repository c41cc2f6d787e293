"""Newton's method with a reused factorisation (simplified Newton while it contracts).

:func:`newton` solves ``R(w) = 0`` to ``max |R| <= tol`` (the same test as before:
the max-norm of the scaled residual) from ``w0``. A step uses the newest
factorisation of the Jacobian; a new one is computed only

* at the first step, unless a factorisation is handed in (a warm start from the
  solution it belongs to, :class:`~.collocation.CollocationSolver`),
* after a step that reduced the residual by less than a factor ``1 / KEEP_RATIO``, or
  whose rate would need more than ``MAX_FROZEN`` further steps to reach the
  tolerance (then the Jacobian has drifted too far from the current iterate for the
  frozen iteration to be cheaper than a new Jacobian; the two constants were chosen
  by the total cost of cold, warm and continuation solves, which is flat around
  them), and
* when a step with an old factorisation did not reduce the residual at all: that
  step is discarded and redone with the Jacobian at the current iterate.

A step with a fresh Jacobian that does not reduce the max-norm of the residual is
halved until it does (backtracking), as in CasADi's ``rootfinder("newton")``, which
this replaces; a damped step is always followed by a new Jacobian. With a fresh
Jacobian at every step this is CasADi's iteration. Near the solution
the frozen iteration converges linearly with a rate of about the distance travelled
since the Jacobian was taken, so a warm start takes several cheap steps (a residual
evaluation and a back-substitution) instead of one or two full ones (a Jacobian
evaluation and a factorisation each, about five residuals' worth).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mountopt.solvers.periodic.linalg import SingularJacobian

#: Keep the factorisation while every step reduces the residual at least 30 times
#: and, at the last step's rate, at most MAX_FROZEN more steps reach the tolerance.
KEEP_RATIO = 0.03
MAX_FROZEN = 6.0
#: A step below this (max-norm of the unknowns) ends the iteration: CasADi's
#: ``abstolStep`` default.
STEP_TOL = 1e-12
#: Backtracking halves the step down to this fraction before giving up.
MIN_ALPHA = 2.0 ** -30


@dataclass
class NewtonResult:
    """How a Newton solve ended.

    ``status`` a key of :data:`~.base.MESSAGES` ("converged", "max_iter", "stalled",
    "newton_failed", "non_finite"); ``iterations`` the iterates whose residual was
    evaluated and accepted (the start included: 1 means the start had converged);
    ``factor`` the last factorisation (for a warm start from this solution).
    """

    w: np.ndarray
    status: str
    residual: float
    iterations: int
    detail: str = ""
    factor: object = None
    counts: dict = field(default_factory=dict)
    times: dict = field(default_factory=dict)


def newton(residual: Callable[[np.ndarray], np.ndarray],
           factorise: Callable[[np.ndarray], object], w0: np.ndarray, tol: float,
           max_iter: int, factor: object = None) -> NewtonResult:
    """Solve ``residual(w) = 0`` from ``w0``.

    ``residual(w)`` returns R (copied here: it may reuse its array); ``factorise(w)``
    an object with ``solve(r) -> J(w)^-1 r`` (raising :class:`SingularJacobian`);
    ``factor`` an earlier factorisation to start with (optional).
    """
    counts = {"residuals": 0, "jacobians": 0, "rejected": 0, "backtracks": 0}
    times = {"residual": 0.0, "factorise": 0.0, "solve": 0.0}
    clock = time.perf_counter

    def evaluate(w):
        t = clock()
        with np.errstate(all="ignore"):
            R = np.array(residual(w), float)  # a copy: residual() may reuse its array
            r = float(np.max(np.abs(R)))
        times["residual"] += clock() - t
        counts["residuals"] += 1
        return R, r

    def done(status, detail=""):
        return NewtonResult(w, status, r, iterations, detail, factor, counts, times)

    w = np.array(w0, float)
    if not np.all(np.isfinite(w)):
        R, r, iterations = None, np.inf, 0
        return done("non_finite")
    R, r = evaluate(w)
    iterations = 1
    fresh = False  # the factorisation is J at the current iterate
    refresh = factor is None
    while True:
        if not np.isfinite(r):
            return done("non_finite")
        if r <= tol:
            return done("converged")
        if iterations >= max_iter:
            return done("max_iter")
        if refresh:
            t = clock()
            try:
                factor = factorise(w)
            except SingularJacobian as err:
                factor = None
                times["factorise"] += clock() - t
                return done("newton_failed", str(err))
            times["factorise"] += clock() - t
            counts["jacobians"] += 1
            fresh, refresh = True, False
        t = clock()
        with np.errstate(all="ignore"):
            step = factor.solve(R)
        times["solve"] += clock() - t
        size = float(np.max(np.abs(step)))
        if not np.isfinite(size):
            if not fresh:
                refresh = True
                continue
            return done("newton_failed", "non-finite Newton step")
        trial = w - step
        R_new, r_new = evaluate(trial)
        alpha = 1.0
        if not r_new < r:
            if not fresh:
                # The old Jacobian no longer gives a descent step: redo it with a new one.
                counts["rejected"] += 1
                refresh = True
                continue
            if size <= STEP_TOL:
                return done("stalled", f"its step fell below {STEP_TOL:.0e}")
            # Backtracking on the fresh Newton direction, as CasADi's Newton does.
            while not r_new < r and alpha > MIN_ALPHA:
                alpha *= 0.5
                trial = w - alpha * step
                R_new, r_new = evaluate(trial)
            counts["backtracks"] += 1
            if not r_new < r:
                return done("stalled", "no step along its direction reduced the residual")
        ratio = r_new / r
        w, R, r = trial, R_new, r_new
        iterations += 1
        if alpha * size <= STEP_TOL and r > tol:
            if fresh:
                return done("stalled", f"its step fell below {STEP_TOL:.0e}")
            refresh = True
            continue
        fresh = False
        # A damped step, or a slow contraction: the next step needs a new Jacobian.
        refresh = alpha < 1.0 or not ratio <= KEEP_RATIO
        if not refresh and ratio > 0:
            # Frozen steps still needed at this rate: more than MAX_FROZEN -> refresh.
            refresh = np.log(tol / r) / np.log(ratio) > MAX_FROZEN
