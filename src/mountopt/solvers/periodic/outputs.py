"""Model outputs at the samples of a periodic solution, evaluated only when asked for.

A :class:`~.solution.PeriodicSolution` carries its states; its outputs (forces,
torques, accelerations: ``model.outputs``) are evaluated on first use, and only those
that are read (:meth:`OutputEvaluator.__call__` with the names). Each set of names
gets one SX Function of those rows alone (unused outputs pruned, common
subexpressions shared) mapped over the samples, compiled when the solver's JIT is on
(:mod:`mountopt.infra.compiled`), and cached per (names, number of samples).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mountopt.infra.compiled import Bound, maybe_compiled
from mountopt.model import EngineModel


class OutputEvaluator:
    """``evaluator(names, states, p, load) -> (n, len(names))`` for one model.

    ``states`` (n, n_x) in the model's order, ``p`` the parameter vector, ``load`` the
    load torque (N m; the start-up moment is zero in a steady state).
    """

    def __init__(self, model: EngineModel, jit: bool = False):
        self.model, self.jit = model, bool(jit)
        self.notice: str | None = None
        self._bound: dict[tuple[tuple[str, ...], int], Bound] = {}

    def function(self, names: tuple[str, ...], n: int) -> ca.Function:
        """The mapped Function ``(X (n_x x n), p, u) -> Y (len(names) x n)``."""
        model = self.model
        idx = [model.output_names.index(k) for k in names]
        x = ca.SX.sym("x", model.n_x)
        p = ca.SX.sym("p", len(model.p0))
        u = ca.SX.sym("u", model.outputs.size1_in(2))
        y = model.outputs(x, p, u)
        one = ca.Function("outputs_some", [x, p, u], [ca.vertcat(*[y[i] for i in idx])],
                          {"cse": True})
        tag = "_".join(str(i) for i in idx) if len(idx) < 6 else f"{len(idx)}of{y.shape[0]}"
        return one.map(f"outputs_{tag}_{n}", "serial", n, [1, 2], [])

    def has(self, names: tuple[str, ...], n: int) -> bool:
        return (tuple(names), n) in self._bound

    def install(self, names: tuple[str, ...], n: int, fn: ca.Function) -> None:
        """Use ``fn`` (:meth:`function` of these names, compiled by the caller, e.g.
        together with other Functions) for these names and samples."""
        b = self._bound[(tuple(names), n)] = Bound(fn)
        b.bind(0, np.zeros((n, self.model.n_x)))
        b.bind(1, np.zeros(len(self.model.p0)))
        b.bind(2, np.zeros(self.model.outputs.size1_in(2)))

    def _get(self, names: tuple[str, ...], n: int) -> Bound:
        if (names, n) not in self._bound:
            (fn,), notice = maybe_compiled([self.function(names, n)], self.jit)
            self.notice = self.notice or notice
            self.install(names, n, fn)
        return self._bound[(names, n)]

    def __call__(self, names, states: np.ndarray, p: np.ndarray, load: float) -> np.ndarray:
        names = tuple(names)
        states = np.asarray(states, float)
        n = states.shape[0]
        b = self._get(names, n)
        b.arg[0][:] = states
        b.arg[1][:] = p
        b.arg[2][:] = 0.0
        b.arg[2][0] = load
        with np.errstate(all="ignore"):
            out = b()[0]
        return out.reshape(n, len(names)).copy()
