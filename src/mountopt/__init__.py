"""mountopt: engine mount, counterweight and flywheel design from engine dynamics.

The model (Karabulut 2012) is in :mod:`mountopt.model`, the periodic steady state in
:mod:`mountopt.periodic`, the metrics in :mod:`mountopt.metrics`, the design NLP in
:mod:`mountopt.optimize`, sweeps in :mod:`mountopt.sweep` and Pareto fronts in
:mod:`mountopt.pareto`. matplotlib is imported only by the plotting functions.
"""

from .api import make_solver, solve_periodic
from .engine import Engine, EngineError, load_engine
from .metrics import compute_metrics
from .model import build_model

__all__ = ["Engine", "EngineError", "build_model", "compute_metrics", "load_engine",
           "make_solver", "solve_periodic"]
