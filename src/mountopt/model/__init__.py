"""The engine model: physics as pure CasADi expressions, assembled in :mod:`.system`."""

from .system import FORMULATIONS, OUTPUTS, STATE_NAMES, EngineModel, build_model

__all__ = ["FORMULATIONS", "OUTPUTS", "STATE_NAMES", "EngineModel", "build_model"]
