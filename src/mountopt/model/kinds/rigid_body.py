"""The rigid body: the powertrain with six degrees of freedom on any number of mounts
(``model.dof = "spatial"``; docs/model.md section 13).

Sections: ``[powertrain]`` (``mass``, ``centre_of_mass = [x, y, z]``, ``inertia``, the
3 x 3 tensor about the centre of mass, engine axes) and ``[[mount]]`` (``name``,
``x, y, z``, ``k_u, k_v, k_w``, ``c_u, c_v, c_w``, ``rx, ry, rz`` and the mount model
of each local direction, :mod:`mountopt.model.mount_keys`). Frame: docs/model.md, "Spatial
model". The equations: :mod:`mountopt.model.spatial` (the powertrain's exact kinetic
energy, the mounts' potential and dissipation, assembled with the source's bodies).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from pydantic import model_validator

from mountopt.description.kinds import Body, Parts, register_kind
from mountopt.description.schema import SectionModel as _Entry
from mountopt.description.schema import quantity
from mountopt.description.sections import Section
from mountopt.model import mount_keys
from mountopt.model.mount_geometry import mount_axes, mount_stiffness_matrix

if TYPE_CHECKING:
    from mountopt.description.engine import Engine

PI = math.pi
_AXES = ("x", "y", "z")


def _unit_vector_check(name: str, values: list, lo: float, hi: float, unit: str) -> None:
    if len(values) != 3:
        raise ValueError(f"{name} has {len(values)} entries: must be [x, y, z]")
    for axis, v in zip(_AXES, values, strict=True):
        if not lo <= v <= hi:
            raise ValueError(f"{name}.{axis} = {v!r}: must be within {lo:g} .. {hi:g} {unit}")


class Powertrain(_Entry):
    """The block and everything rigidly fixed to it (docs/model.md, "Spatial model")."""

    mass: float = quantity(unit="kg", meaning="mass of the block and everything rigidly "
                           "fixed to it, crankshaft, flywheel and counterweights included "
                           "(Table 2's m_e); without pistons and balance-shaft unbalances",
                           gt=0, le=1e4)
    centre_of_mass: list[float] = quantity(
        unit="m", meaning="[x, y, z] of that mass's centre, engine frame", shape="vector")
    inertia: list[list[float]] = quantity(
        unit="kg m^2", meaning="3 x 3 inertia tensor about the centre of mass in engine "
        "axes (off-diagonal entries: minus the products of inertia), counterweights as "
        "points on the crank axis; without the inertia about the crank axis of what spins "
        "(masses.crank_flywheel_inertia)", shape="tensor")

    @model_validator(mode="after")
    def _check(self) -> Powertrain:
        _unit_vector_check("powertrain.centre_of_mass", self.centre_of_mass, -5.0, 5.0, "m")
        I = self.inertia
        if len(I) != 3 or any(len(row) != 3 for row in I):
            raise ValueError("powertrain.inertia: must be a 3 x 3 table [[xx, xy, xz], "
                             "[xy, yy, yz], [xz, yz, zz]]")
        for i in range(3):
            for j in range(3):
                if abs(I[i][j]) > 1e4:
                    raise ValueError(f"powertrain.inertia[{i}][{j}] = {I[i][j]!r}: must be "
                                     "within -1e4 .. 1e4 kg m^2")
        A = np.array(I, float)
        scale = max(np.max(np.abs(A)), 1e-300)
        for i, j in ((0, 1), (0, 2), (1, 2)):
            if abs(A[i, j] - A[j, i]) > 1e-9 * scale:
                raise ValueError(
                    f"powertrain.inertia: not symmetric, [{i}][{j}] = {A[i, j]!r} but "
                    f"[{j}][{i}] = {A[j, i]!r} (an inertia tensor is symmetric)")
        lam = np.linalg.eigvalsh(A)
        moments = ", ".join(f"{v:.6g}" for v in lam)
        if lam[0] <= 1e-12 * scale:
            raise ValueError(f"powertrain.inertia: not positive definite (principal moments "
                             f"{moments} kg m^2): every principal moment must be > 0")
        if lam[0] + lam[1] < lam[2] * (1 - 1e-12):
            raise ValueError(
                f"powertrain.inertia: principal moments {moments} kg m^2 violate the "
                "triangle inequality I1 + I2 >= I3 (no rigid body has them)")
        return self


class MountEntry(_Entry):
    """A mount: a linear spring-damper between a block point and the ground."""

    name: str = quantity(unit="-", meaning="mount name, used in engine keys and outputs")
    x: float = quantity(unit="m", meaning="mount point (elastic centre of the mount), "
                        "engine frame", ge=-5, le=5)
    y: float = quantity(unit="m", meaning="mount point, engine frame", ge=-5, le=5)
    z: float = quantity(unit="m", meaning="mount point, engine frame", ge=-5, le=5)
    k_u: float = quantity(unit="N/m", meaning="rate along the mount's local u axis",
                          ge=0, le=1e9)
    k_v: float = quantity(unit="N/m", meaning="rate along local v", ge=0, le=1e9)
    k_w: float = quantity(unit="N/m", meaning="rate along local w", ge=0, le=1e9)
    c_u: float = quantity(unit="N s/m", meaning="damping along local u", ge=0, le=1e7)
    c_v: float = quantity(unit="N s/m", meaning="damping along local v", ge=0, le=1e7)
    c_w: float = quantity(unit="N s/m", meaning="damping along local w", ge=0, le=1e7)
    rx: float = quantity(0.0, unit="rad", meaning="orientation: local axes = R global "
                         "axes, R = Rz(rz) Ry(ry) Rx(rx)", ge=-2 * PI, le=2 * PI)
    ry: float = quantity(0.0, unit="rad", meaning="orientation (see rx)", ge=-2 * PI,
                         le=2 * PI)
    rz: float = quantity(0.0, unit="rad", meaning="orientation (see rx)", ge=-2 * PI,
                         le=2 * PI)


# Mount models per local direction (issue 15): model_w, k1_w .. (mount_keys.py).
MountEntry = mount_keys.extend(MountEntry, ("_u", "_v", "_w"), spatial=True)


def _check_mount_set(engine: Engine) -> None:
    """The mounts must hold every rigid-body motion: K (6 x 6) positive definite, and
    not ill-conditioned beyond what a physical mount set gives.

    With the rotations scaled by the mounts' spread L, the softest direction of the
    scaled K must have at least ``1e-7`` of the stiffest one's eigenvalue
    (docs/engine_format.md, "Mounts"): per-direction rates of real mounts span about
    1e3 N/m (a torque rod's soft directions) to 1e7 N/m, every block direction is held
    by rubber mounts of at least ~1e4 N/m, and a layout whose mounts lie at least a
    tenth of L off any line keeps its rotational stiffness within 1e-2 of k L^2: a
    physical set of up to four mounts is above ~1e4 / (4 * 1e7) * 1e-2 = 2.5e-6,
    25 times the bound. Below it the
    mounts in effect leave a motion free (e.g. two of three mounts at 1e-3 N/m: 2.6e-9,
    and a static deflection of hundreds of km).
    """
    K = mount_stiffness_matrix(engine)
    # Rotations scaled by the mounts' spread, so translations and rotations compare.
    pos = np.array([[m.x, m.y, m.z] for m in engine.mount])
    L = max(float(np.max(np.linalg.norm(pos - pos.mean(0), axis=1))), 1e-3)
    S = np.diag([1, 1, 1, 1 / L, 1 / L, 1 / L])
    Ks = S @ K @ S
    lam, vec = np.linalg.eigh(Ks)
    v = vec[:, 0]
    names = ("x", "y", "z", "rx", "ry", "rz")
    dominant = names[int(np.argmax(np.abs(v)))]
    if lam[-1] <= 0 or lam[0] < 1e-9 * lam[-1]:
        raise ValueError(
            f"[[mount]]: the {len(engine.mount)} mount(s) leave a rigid-body motion without "
            f"stiffness (mostly {dominant}); need at least three mounts not on one line, "
            "with nonzero rates holding every direction")
    if lam[0] < 1e-7 * lam[-1]:
        rates = [(float(getattr(m, f"k_{a}")), f"mount.{m.name}.k_{a}")
                 for m in engine.mount for a in "uvw"]
        rates = [(k, key) for k, key in rates if k > 0]
        (k_lo, key_lo), (k_hi, key_hi) = min(rates), max(rates)
        raise ValueError(
            f"[[mount]]: the mount set's stiffness is ill-conditioned: its softest "
            f"rigid-body motion (mostly {dominant}) has {lam[0] / lam[-1]:.2g} of the "
            f"stiffest one's stiffness (rotations scaled by the mounts' spread "
            f"{L:.3g} m); must be at least 1e-7 (physical mount sets: above ~2.5e-6); "
            f"softest rate {key_lo} = {k_lo:g} N/m, stiffest {key_hi} = {k_hi:g} N/m")


# -- the kind ---------------------------------------------------------------------------
class RigidBody(Body):
    """The powertrain as one rigid body on ``[[mount]]`` tables (see the module doc)."""

    name = "spatial"
    summary = "the powertrain as a rigid body with six degrees of freedom on [[mount]] tables"
    #: Six rigid-body coordinates on [[mount]] tables (the mount-system design,
    #: static load cases, the six-direction modes).
    six_dof = True
    sections = (Section("powertrain", Powertrain, owner=name, order=10),
                Section("mount", MountEntry, table=True, named=True, owner=name, order=14))

    def prepare(self, data: dict) -> dict:
        # The spatial model has one (energy-consistent) formulation: the default.
        model = dict(data.get("model") or {})
        model.setdefault("formulation", "consistent")
        return {**data, "model": model}

    def check(self, engine: Engine, parts: Parts) -> None:
        if engine.model.formulation == "paper":
            raise ValueError("model.formulation = \"paper\": not with model.dof = \"spatial\" "
                             "(the paper's equations are planar); use \"consistent\"")
        if engine.model.lateral:
            raise ValueError("model.lateral = true: only with model.dof = \"planar\" (the "
                             "spatial model always has lateral motion)")
        if engine.powertrain is None:
            raise ValueError("[powertrain]: missing; a required section with model.dof = "
                             "\"spatial\" (mass, centre_of_mass, inertia; "
                             "docs/engine_format.md)")
        if not engine.mount:
            raise ValueError("[[mount]]: missing; a required table with model.dof = "
                             "\"spatial\" (docs/engine_format.md)")
        _check_mount_set(engine)


    # -- what the model asks of its body ------------------------------------------------
    def build(self, engine: Engine, jit: bool = False):
        """The rigid-body model, assembled with the engine's source and receiver
        (:mod:`mountopt.model.spatial.assemble`)."""
        from mountopt.model.spatial.assemble import build_spatial_model

        return build_spatial_model(engine, jit)

    def signals(self, engine: Engine) -> tuple[list, list]:
        """Its signals and vectors, without building it."""
        from mountopt.model.spatial.signals import engine_spatial_signals

        return engine_spatial_signals(engine)


    # -- modes --------------------------------------------------------------------------
    #: The held matrices depend on the crank angle (the crank train's bodies move).
    crank_angle_modes = True

    def modes(self, engine: Engine, params=None, crank_angle: float = 0.0, model=None):
        """The modes of the held model about rest (source held at ``crank_angle``)."""
        from mountopt.model.modes import modes_from_matrices

        M, C, K = self.held_matrices(engine, params, crank_angle, model)
        extra = tuple(c.label for c in engine.parts.receiver.coordinates(engine))
        return modes_from_matrices(M, C, K, (0, 1, 2, 3, 4, 5), "spatial", crank_angle,
                                   extra)

    def held_matrices(self, engine: Engine, p=None, crank_angle: float = 0.0, model=None):
        """Numeric ``(M, C, K)`` of the coordinates after theta, source held."""
        if model is None:
            from mountopt.model.spatial.assemble import build_held

            held, p0 = build_held(engine)
        else:
            held, p0 = model.held, model.p0
        p = p0 if p is None else p
        return tuple(np.array(a, float) for a in held(crank_angle, p))

    def direction_vectors(self, engine: Engine, ms, P) -> list:
        """The generalised direction of each internal-state mount direction in (t,
        rotation) about the origin: ``d = g . (t + rho x r)``."""
        out = []
        for d in ms.directions:
            name, axis = d.label.rsplit("_", 1)
            g = mount_axes(float(P[f"mount.{name}.rx"]), float(P[f"mount.{name}.ry"]),
                           float(P[f"mount.{name}.rz"]))[:, "uvw".index(axis)]
            r = np.array([float(P[f"mount.{name}.{a}"]) for a in "xyz"])
            out.append(np.concatenate([g, np.cross(r, g)]))
        return out

    def share_arms(self, engine: Engine, n: int):
        """Lengths that make the coordinates' shares comparable: rotations times 0.3 m."""
        return np.array([1.0, 1.0, 1.0, 0.3, 0.3, 0.3] + [1.0] * (n - 6))

    def named_modes(self, model) -> list[tuple[str, float]]:
        """Natural frequencies (Hz) named by their dominant direction."""
        modes = self.modes(model.engine, model=model)
        return [(d["direction"], float(f)) for d, f in
                zip(modes.dominant(), modes.frequencies_hz, strict=True)]

    # -- mounts -------------------------------------------------------------------------
    def mount_states(self, engine: Engine):
        """The internal states of every mount direction (u, v, w)."""
        from mountopt.model.mount_states import spatial_states

        return spatial_states(engine)

    #: Mounts are named ``[[mount]]`` tables, each with local directions u, v, w.
    mount_tables = True

    def mount_directions(self, engine: Engine) -> list:
        """Every ``[[mount]]`` along u, v, w with its model and values."""
        from mountopt.model.mount_keys import spatial_models, spatial_parameter_keys
        from mountopt.model.mount_states import EngineMountDirection

        out = []
        for (name, axis), model in spatial_models(engine).items():
            par = {n: float(engine.get(k)) for n, k in
                   spatial_parameter_keys(name, axis, model).items()}
            out.append(EngineMountDirection(name, axis, model, par))
        return out

    def rate_key(self, name: str, direction: str) -> str:
        """The engine key of the rate a mount fit sets: ``mount.<name>.k_<direction>``."""
        return f"mount.{name}.k_{direction}"

    def check_fit_target(self, engine: Engine, name: str, direction: str) -> None:
        """A fit sets one ``[[mount]]`` along one local direction."""
        from mountopt.errors import MountoptInputError

        names = [m.name for m in engine.mount]
        if name not in names:
            raise MountoptInputError(f"--name {name}: no mount named {name!r}; mounts: "
                                     + ", ".join(names))
        if direction not in ("u", "v", "w"):
            raise MountoptInputError(f"--direction {direction}: u, v or w")

    def fitted_values(self, engine: Engine, kind: str, parameters: dict, name: str,
                      direction: str) -> dict:
        """``{engine key: value}`` that put a fitted model on ``[[mount]]`` ``name``
        along ``direction``, clearing the keys of any other model."""
        from mountopt.model.mount_keys import PARAMETER_NAMES

        pre = f"mount.{name}."
        values: dict = {f"{pre}model_{direction}": kind}
        values.update({f"{pre}{n}_{direction}": None for n in PARAMETER_NAMES})
        for n, v in parameters.items():
            values[f"{pre}{n}_{direction}"] = v
        return values

    # -- design, drawing, hints ---------------------------------------------------------
    def expand_free(self, engine: Engine, names: list[str]) -> list[str]:
        """``k``/``c`` (the default design of the force targets) stand for every mount's
        vertical rate and damper, each its own variable (the planar model's
        both-mounts pair)."""
        return [key for n in names for key in (
            [f"mount.{m.name}.{n.strip()}_w" for m in engine.mount]
            if n.strip() in ("k", "c") else [n])]

    def drawing(self, engine: Engine) -> list:
        """``[(name, point, axes)]`` of every ``[[mount]]``."""
        return [(m.name, np.array([m.x, m.y, m.z]), mount_axes(m.rx, m.ry, m.rz))
                for m in engine.mount]

    def quantity_hint(self, engine: Engine, stem: str) -> str:
        return ""


RIGID_BODY = register_kind(RigidBody())
