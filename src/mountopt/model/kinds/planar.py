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

from mountopt.description.kinds import Body, Parts, register_kind
from mountopt.description.schema import SectionModel as _Section
from mountopt.description.schema import quantity
from mountopt.description.sections import Section
from mountopt.model import mount_keys

if TYPE_CHECKING:
    from mountopt.description.engine import Engine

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
        from mountopt.model.system import build_planar

        return build_planar(engine, jit)

    def signals(self, engine: Engine) -> tuple[list, list]:
        """Its signals and vectors, without building it."""
        from mountopt.model.system import planar_engine_signals

        return planar_engine_signals(engine)


    # -- modes --------------------------------------------------------------------------
    #: The modes are taken at TDC (the planar held matrices do not depend on the crank).
    crank_angle_modes = False

    def modes(self, engine: Engine, params=None, crank_angle: float = 0.0, model=None):
        """The 2 (roll, bounce) or 3 (with lateral) modes, crank held at TDC
        (:func:`planar_modes`)."""
        return planar_modes(engine, params)

    def held_matrices(self, engine: Engine, p, crank_angle: float = 0.0):
        """Numeric ``(M, C, K)`` of (phi, y[, x]) with the mounts' static rates."""
        import numpy as np

        from mountopt.model.mount_states import planar_states
        from mountopt.model.params import parameter_keys
        from mountopt.model.system import planar_held

        held = planar_held(parameter_keys(engine), engine.model.formulation,
                           engine.model.lateral, planar_states(engine))
        return tuple(np.array(a, float) for a in held(0.0, p))

    def direction_vectors(self, engine: Engine, ms, P) -> list:
        """The generalised direction of each internal-state mount direction in the held
        coordinates (phi, y[, x]): mounts A and B at -D/2 and +D/2."""
        import numpy as np

        D = float(P["mounts.spacing"])
        out = []
        for d in ms.directions:
            e = np.zeros(3 if engine.model.lateral else 2)
            e[0], e[1] = (-D / 2 if d.label == "a" else D / 2), 1.0
            out.append(e)
        return out

    def share_arms(self, engine: Engine, n: int):
        """Lengths that make the coordinates' shares comparable: roll times D/2."""
        import numpy as np

        return np.array([float(engine.mounts.spacing) / 2] + [1.0] * (n - 1))

    def named_modes(self, model) -> list[tuple[str, float]]:
        """Natural frequencies (Hz) named roll, bounce (lateral) after the coordinate with
        the largest kinetic-energy share (:func:`mountopt.model.modal.named_modes`)."""
        import numpy as np

        from mountopt.model.modal import named_modes
        from mountopt.model.params import Params

        P = Params(model.param_keys, model.p0)
        return [(name, w / (2 * np.pi)) for name, w in
                named_modes(P, model.engine.model.formulation, model.lateral)]

    # -- mounts -------------------------------------------------------------------------
    def mount_states(self, engine: Engine):
        """The internal states of mounts A and B (vertical direction)."""
        from mountopt.model.mount_states import planar_states

        return planar_states(engine)

    #: Mounts are named tables with local directions (u, v, w): no, A and B share one
    #: vertical model.
    mount_tables = False

    def mount_directions(self, engine: Engine) -> list:
        """Every mount direction with its model and values: A and B vertical (and
        lateral, Kelvin-Voigt, with ``model.lateral``)."""
        from mountopt.model.mount_keys import planar_model, planar_parameter_keys
        from mountopt.model.mount_models import MountModel
        from mountopt.model.mount_states import EngineMountDirection

        model = planar_model(engine)
        keys = planar_parameter_keys(model)
        out = []
        for i, side in enumerate("AB"):
            par = {}
            for n, k in keys.items():
                v = engine.get(k[i])
                par[n] = float(engine.get(k[0]) if v is None else v)
            out.append(EngineMountDirection(side, "vertical", model, par))
        if engine.model.lateral:
            for side, suf in (("A", ""), ("B", "_b")):
                k = engine.get(f"mounts.k_lateral{suf}") or engine.get("mounts.k_lateral")
                c = engine.get(f"mounts.c_lateral{suf}")
                c = engine.get("mounts.c_lateral") if c is None else c
                out.append(EngineMountDirection(side, "lateral", MountModel(),
                                                {"k": float(k), "c": float(c)}))
        return out

    def rate_key(self, name: str, direction: str) -> str:
        """The engine key of the rate a mount fit sets: ``mounts.k`` (A and B share it)."""
        return "mounts.k"

    def check_fit_target(self, engine: Engine, name: str, direction: str) -> None:
        """A fit sets the vertical model both mounts share (``--name A``)."""
        from mountopt.errors import MountoptInputError

        if name != "A":
            raise MountoptInputError(f"--name {name}: the planar model's mounts A and B "
                                     "share one vertical mount model; the fit sets both "
                                     "(--name A, the default)")

    def fitted_values(self, engine: Engine, kind: str, parameters: dict, name: str,
                      direction: str) -> dict:
        """``{engine key: value}`` that put a fitted model on the vertical direction of A
        and B, clearing the keys of any other model (and B's own k, c)."""
        from mountopt.model.mount_keys import PARAMETER_NAMES

        values: dict = {"mounts.model": kind}
        values.update({f"mounts.{n}": None for n in PARAMETER_NAMES})
        values.update({"mounts.k_b": None, "mounts.c_b": None})
        for n, v in parameters.items():
            values[f"mounts.{n}"] = v
        return values

    # -- design, drawing, hints ---------------------------------------------------------
    def expand_free(self, engine: Engine, names: list[str]) -> list[str]:
        """``--free`` names as given (``k``/``c`` are the aliases of both mounts)."""
        return list(names)

    def drawing(self, engine: Engine) -> list:
        """``[(name, point, axes)]`` of the mounts in the engine frame (A, B at -+D/2)."""
        import numpy as np

        from mountopt.model.mounts import MOUNT_SIDE  # planar u (= spatial y) in units of D/2

        D, zm = engine.mounts.spacing, engine.mounts.height
        return [(n, np.array([0.0, side * D / 2, zm]), np.eye(3))
                for n, side in MOUNT_SIDE.items()]

    def quantity_hint(self, engine: Engine, stem: str) -> str:
        """What makes a signal this engine lacks available (``stem``: a signal's metric
        stem, e.g. ``lateral``): the lateral degree of freedom."""
        from mountopt.model.signals import planar_signals

        def stems(lateral: bool) -> set[str]:
            states, outputs, _ = planar_signals(lateral)
            return {s.stem for s in [*states, *outputs] if s.stem}

        if not engine.model.lateral and stem in stems(True) - stems(False):
            return " (with --set model.lateral=true)"
        return ""


def planar_modes(engine: Engine, params=None):
    """The planar model's 2 (roll, bounce) or 3 (with lateral) modes, crank held at TDC
    (:func:`mountopt.model.modal.mode_matrices`): roll -> rx, bounce -> z, lateral -> y."""
    import numpy as np

    from mountopt.model.modal import mode_matrices
    from mountopt.model.modes import modes_from_matrices
    from mountopt.model.params import parameter_keys, parameter_values

    keys = parameter_keys(engine)
    p = parameter_values(engine, keys) if params is None else params
    lateral = engine.model.lateral
    # The mounts' static rates K(0) (issue 15: hydraulic states carry static load; for
    # Kelvin-Voigt and Maxwell mounts this is Params(keys, p) itself).
    from mountopt.model.mount_states import planar_states
    from mountopt.model.system import static_params

    M, C, K = (np.array([[float(v) for v in row] for row in a]) for a in mode_matrices(
        static_params(keys, p, planar_states(engine)), engine.model.formulation, lateral))
    coords = (3, 2, 1) if lateral else (3, 2)
    return modes_from_matrices(M, C, K, coords, "planar", 0.0)


PLANAR = register_kind(Planar())
