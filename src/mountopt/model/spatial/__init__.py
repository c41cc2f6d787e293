"""The spatial powertrain model (issue 13): six block degrees of freedom on any number
of mounts and a crank train of any number of cylinders (docs/model.md, section 13)."""

from mountopt.model.spatial.assemble import STATE_NAMES, SpatialEngineModel, build_spatial_model

__all__ = ["STATE_NAMES", "SpatialEngineModel", "build_spatial_model"]
