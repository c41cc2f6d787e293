"""The description's own sections, every engine has them whatever its kinds:
``[engine]`` (names), ``[model]`` (options, and ``dof``: the body kind), ``[operation]``
(the operating point; the crank train's start-up and crankcase keys) and ``[source]``
(the source kind)."""

from __future__ import annotations

from typing import Literal

from mountopt.description.schema import SectionModel, quantity
from mountopt.description.sections import Section, register_section

_SPEED_RPM = {"gt": 0, "le": 30000.0}   # r/min


class EngineInfo(SectionModel):
    name: str = quantity("unnamed", unit="-", meaning="name shown in reports and figure "
                         "titles")
    description: str = quantity("", unit="-", meaning="free text")
    citation: str = quantity("", unit="-", meaning="where the values come from")


class ModelOptions(SectionModel):
    formulation: Literal["paper", "consistent"] = quantity(
        "paper", unit="-", meaning="equations of motion: the paper's eqs (5)-(23) or the "
        "Lagrangian (energy-consistent) derivation")
    friction_smoothing: float = quantity(
        1e-3, unit="-", gt=0, le=1, meaning="regularisation eps of the dry-friction sgn() "
        "and |.| (exact as eps -> 0)")
    side_force_iterations: int = quantity(
        3, unit="-", ge=0, le=20, meaning="fixed-point sweeps of the skirt friction -> "
        "side force -> accelerations loop")
    lateral: bool = quantity(False, unit="-", meaning="lateral block translation as a "
                             "fourth degree of freedom (not in the paper)")
    dof: str = quantity(
        "planar", unit="-", meaning="the body kind: planar, the paper's model (roll, "
        "bounce[, lateral]); spatial, six block degrees of freedom on [[mount]] tables "
        "(default: planar, or the body of the [source] kind)")


class Operation(SectionModel):
    crankcase_pressure: float | None = quantity(
        None, unit="Pa", ge=0, le=1e7, meaning="crankcase pressure under the pistons "
        "(p_CH); required with the crank train")
    startup_moment: float | None = quantity(
        None, unit="N m", ge=0, le=1e5, meaning="start-up moment, while the crank turns "
        "0..startup_angle (M_S); required with the crank train")
    startup_angle: float = quantity(1.0, unit="rad", gt=0, le=100.0,
                                    meaning="crank rotation over which startup_moment acts")
    paper_time_step: float = quantity(2e-4, unit="s", gt=0, le=1.0,
                                      meaning="the paper's fixed step; mountopt simulate's "
                                              "default output interval")
    paper_load_torque: float = quantity(35.0, unit="N m", ge=0, le=1e5,
                                        meaning="load at steady running near 3000 r/min; "
                                                "mountopt simulate's default load")
    speed_rpm: float = quantity(3000.0, unit="r/min", meaning="default operating speed of "
                                "periodic, optimize, sweep", **_SPEED_RPM)


class SourceChoice(SectionModel):
    kind: str = quantity("crank-train", unit="-", meaning="the source kind: crank-train "
                         "(the default) or another registered source (docs/architecture.md)")


#: Sections every engine has (defaults filled in when the file leaves them out).
CORE = ("engine", "model", "operation")
for _s in (Section("engine", EngineInfo, order=0), Section("model", ModelOptions, order=1),
           Section("operation", Operation, order=8), Section("source", SourceChoice, order=9)):
    register_section(_s)
