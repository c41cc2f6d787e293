"""The engine model: physics as pure CasADi expressions, assembled in :mod:`.system`."""

from mountopt.model.system import (
    FORMULATIONS,
    LATERAL_OUTPUTS,
    LATERAL_STATE_NAMES,
    OUTPUTS,
    STATE_COLUMNS,
    STATE_NAMES,
    EngineModel,
    build_model,
    engine_signals,
)

__all__ = ["FORMULATIONS", "LATERAL_OUTPUTS", "LATERAL_STATE_NAMES", "OUTPUTS",
           "STATE_COLUMNS", "STATE_NAMES", "EngineModel", "build_model", "engine_signals"]
