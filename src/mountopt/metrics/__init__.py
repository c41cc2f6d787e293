"""Metrics of a periodic steady state: one registry, two evaluators.

:mod:`.registry` declares every metric once (name, unit, label, reduction);
:mod:`.reductions` says how each reduces signals, for the numeric evaluator
(:func:`compute_metrics`) and the design NLP's symbolic one alike. Formulas and
conventions in docs/metrics.md: *mean* is the time average over the cycle;
*amplitude* is (max - min) / 2; *RMS* is that of the alternating part; engine order
n/2 is the n-th harmonic of the cycle in time (the cycle is two revolutions, so
order 1 is once per revolution).
"""

from mountopt.metrics.numeric import (
    STATUS_FIELDS,
    NumericCycle,
    amplitude,
    compute_metrics,
    order_spectrum,
)
from mountopt.metrics.registry import (
    FORCE_METRICS,
    MAX_ORDER,
    OBJECTIVE_ALIASES,
    ORDERS,
    Metric,
    family,
    force_metric_name,
    lookup,
    metrics_for,
    model_metrics,
    objective_metric,
    register,
    unregister,
)

__all__ = ["FORCE_METRICS", "MAX_ORDER", "OBJECTIVE_ALIASES", "ORDERS", "STATUS_FIELDS",
           "Metric", "NumericCycle", "amplitude", "compute_metrics", "family",
           "force_metric_name", "lookup",
           "metrics_for", "model_metrics", "objective_metric", "order_spectrum", "register",
           "unregister"]
