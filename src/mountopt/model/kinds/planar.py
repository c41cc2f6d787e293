"""The planar body: the paper's engine block in roll and bounce (and lateral motion with
``model.lateral``) on its two mounts A and B, with its own two-cylinder crank train
(``model.dof = "planar"``, the default; docs/model.md sections 1-12).

It is one kind that fills two roles: the body and, through the crank train's sections
(:mod:`.crank_train`), the source; the equations are the paper's eqs (5)-(23) or their
Lagrangian form (``model.formulation``: :mod:`mountopt.model.paper`,
:mod:`mountopt.model.consistent`), assembled in :mod:`mountopt.model.system`. Its own
section is ``[mounts]``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ... import mount_keys
from ...description.kinds import Body, Parts, register_kind
from ...description.sections import Section
from ...schema import SectionModel as _Section
from ...schema import quantity

if TYPE_CHECKING:
    from ...engine import Engine

# Plausible ranges (docs/engine_format.md): wide enough for any road-vehicle or small
# industrial engine and for the modelling devices the physics checks use (a block or
# crank of 1e9 kg / kg m^2 held still by its own inertia, lateral mounts of 1e10 N/m as
# a rigid limit), finite so that a typing error (1e300 N/m) is refused, not solved.
_K = {"gt": 0, "le": 1e12}      # N/m: a rubber mount is 1e4..1e7
_C = {"ge": 0, "le": 1e8}       # N s/m
_HEAVY = {"gt": 0, "le": 1e10}  # kg, kg m^2


class Mounts(_Section):
    k: float = quantity(unit="N/m", meaning="vertical stiffness of one mount (A; B too "
                        "unless k_b)", **_K)
    c: float = quantity(unit="N s/m", meaning="vertical damping of one mount (A; B too "
                        "unless c_b)", **_C)
    spacing: float = quantity(unit="m", gt=0, le=5, meaning="distance between mounts A "
                              "and B (D)")
    k_b: float | None = quantity(None, unit="N/m", meaning="mount B stiffness if not k",
                                 **_K)
    c_b: float | None = quantity(None, unit="N s/m", meaning="mount B damping if not c",
                                 **_C)
    k_lateral: float = quantity(250000.0, unit="N/m", meaning="lateral stiffness of mount "
                                "A (B too unless k_lateral_b); with model.lateral", **_K)
    c_lateral: float = quantity(2000.0, unit="N s/m", meaning="lateral damping of mount A "
                                "(B too unless c_lateral_b); with model.lateral", **_C)
    k_lateral_b: float | None = quantity(None, unit="N/m", meaning="mount B lateral "
                                         "stiffness if not k_lateral", **_K)
    c_lateral_b: float | None = quantity(None, unit="N s/m", meaning="mount B lateral "
                                         "damping if not c_lateral", **_C)
    height: float = quantity(0.0, unit="m", ge=-2.0, le=2.0,
                             meaning="height of both mounts above the crank centre: the "
                                     "lateral forces' moment arm (0: the paper)")


# Mount models (issue 15): mounts.model, mounts.k1 .. (mount_keys.py).
Mounts = mount_keys.extend(Mounts, ("",), spatial=False)



class Planar(Body):
    """The planar block (see the module doc)."""

    name = "planar"
    summary = "the paper's block in roll and bounce (and lateral) on mounts A and B"
    #: Six rigid-body coordinates on [[mount]] tables (the mount-system design,
    #: static load cases, the six-direction modes).
    six_dof = False
    sections = (Section("mounts", Mounts, owner=name, order=2),)

    def check(self, engine: Engine, parts: Parts) -> None:
        if engine.mounts is None:
            raise ValueError("[mounts]: missing; a required section with model.dof = "
                             "\"planar\" (docs/engine_format.md)")


    # -- what the model asks of its body ------------------------------------------------
    def build(self, engine: Engine, jit: bool = False):
        """The planar model (:func:`mountopt.model.system.build_planar`)."""
        from ..system import build_planar

        return build_planar(engine, jit)

    def signals(self, engine: Engine) -> tuple[list, list]:
        """Its signals and vectors, without building it."""
        from ..system import planar_engine_signals

        return planar_engine_signals(engine)


PLANAR = register_kind(Planar())
