"""mountopt: engine mount, counterweight and flywheel design from engine dynamics.

The model (Karabulut 2012) is in :mod:`mountopt.model`, the periodic steady state in
:mod:`mountopt.solvers.periodic`, the metrics in :mod:`mountopt.metrics`, the design NLP in
:mod:`mountopt.design`, sweeps in :mod:`mountopt.runs.sweep` and Pareto fronts in
:mod:`mountopt.runs.pareto`. matplotlib is imported only by the plotting functions.

The names below are imported on first use (PEP 562), so that ``import mountopt`` is
instant: the command line's entry (:mod:`mountopt.__main__`) must be running before
CasADi and pandas load, to turn a Ctrl-C during start-up into exit status 130.
"""

#: Public name -> the module that defines it.
_EXPORTS = {"make_solver": "api", "solve_periodic": "api", "Engine": "description.engine",
            "EngineError": "errors", "load_engine": "description.engine",
            "compute_metrics": "metrics", "build_model": "model"}

__all__ = ["Engine", "EngineError", "build_model", "compute_metrics", "load_engine",
           "make_solver", "solve_periodic"]


def __getattr__(name: str) -> object:
    if name in _EXPORTS:
        from importlib import import_module

        value = getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
