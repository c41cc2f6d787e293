"""The model's parameter vector: every numeric engine value as a (symbolic) input.

The model is built once with the whole parameter vector symbolic; numeric values
are supplied at call time. Any value (mount stiffness, counterweight mass, flywheel
inertia, ...) can therefore be swept or made a design variable of an NLP without
rebuilding the model.
"""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca
import numpy as np

from mountopt.description.engine import Engine

#: Optional keys whose value, when the engine leaves them unset, is another key's:
#: mount B follows mount A (the planar ``[mounts]``).
FOLLOWS = {"mounts.k_b": "mounts.k", "mounts.c_b": "mounts.c",
           "mounts.k_lateral_b": "mounts.k_lateral", "mounts.c_lateral_b": "mounts.c_lateral"}


class Params(Mapping):
    """Read-only ``{engine key: expression}`` over a parameter vector.

    Derived entries: ``mounts.k_b``/``mounts.c_b`` follow ``mounts.k``/``mounts.c``
    (and ``mounts.k_lateral_b``/``mounts.c_lateral_b`` follow ``mounts.k_lateral``/
    ``mounts.c_lateral``) when the engine does not set them.
    """

    def __init__(self, keys: list[str], vector: ca.SX | ca.MX | np.ndarray):
        self.keys_ = list(keys)
        self.vector = vector
        self._d = {k: vector[i] for i, k in enumerate(keys)}
        for follower, leader in FOLLOWS.items():
            if leader in self._d:
                self._d.setdefault(follower, self._d[leader])

    def __getitem__(self, key: str):
        return self._d[key]

    def with_entries(self, changes: dict) -> Params:
        """A copy whose entries ``changes`` (key -> expression) replace these (derived
        entries such as ``mounts.k_b`` are not re-derived: give them if they change)."""
        out = Params.__new__(Params)
        out.keys_, out.vector = self.keys_, self.vector
        out._d = {**self._d, **changes}
        return out

    def __iter__(self):
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d)


def parameter_keys(engine: Engine) -> list[str]:
    """Engine keys in the model's parameter vector, in order."""
    return engine.numeric_keys()


def parameter_values(engine: Engine, keys: list[str] | None = None) -> np.ndarray:
    """Numeric parameter vector of ``engine`` for ``keys`` (default: its own keys)."""
    keys = parameter_keys(engine) if keys is None else keys
    return np.array([float(engine.get(k)) for k in keys])
