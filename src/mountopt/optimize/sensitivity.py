"""Reduced-space metrics of the design: periodic solve inside, derivatives by CasADi.

``metric_function`` returns a CasADi Function ``design values -> metrics`` in which
the periodic steady state is the collocation rootfinder, so CasADi differentiates
through it by the implicit function theorem. It uses the optimiser's own metric
expressions (:class:`CycleExpressions`), with max/min written directly.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..periodic import CollocationSolver, OperatingPoint
from .expressions import CycleExpressions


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
    ex = CycleExpressions(solver, w, p, period, warm, model.p0, None, "reduced")
    out = ca.vertcat(*[ex.metric(name)[0] for name in metrics])
    return ca.Function("metrics", [v], [out], ["values"], ["metrics"])
