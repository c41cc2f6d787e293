"""Reduced-space metrics of the design: periodic solve inside, derivatives by CasADi.

``metric_function`` returns a CasADi Function ``design values -> metrics`` in which
the periodic steady state is the collocation rootfinder, so CasADi differentiates
through it by the implicit function theorem. It uses the registry's metrics through
the optimiser's symbolic cycle context (:class:`SymbolicCycle`), with max/min written
directly.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mountopt.design.expressions import SymbolicCycle
from mountopt.metrics import lookup, model_metrics
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint


def metric_function(solver: CollocationSolver, keys: list[str], metrics: list[str],
                    op: OperatingPoint, warm: np.ndarray) -> ca.Function:
    """``f(values) -> metrics`` at the speed ``op``, periodic state solved inside.

    ``warm`` is the collocation unknown vector used as the Newton starting point.
    """
    if not op.is_speed:
        raise ValueError("metric_function: needs a speed operating point")
    model = solver.model
    v = ca.MX.sym("v", len(keys))
    p = ca.MX(ca.DM(model.p0))
    for i, key in enumerate(keys):
        p[model.param_index(key)] = v[i]
    period = 4 * np.pi / op.speed_rad_s
    rf = solver.mode("speed")[0]
    w = rf(ca.DM(warm), ca.vertcat(p, period))
    cycle = SymbolicCycle(solver, w, p, period, None, "reduced")
    available = model_metrics(model)
    out = ca.vertcat(*[cycle.value(lookup(name, available)) for name in metrics])
    return ca.Function("metrics", [v], [out], ["values"], ["metrics"])
