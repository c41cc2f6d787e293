"""Static load cases of the spatial model (docs/model.md 13.10, ``mountopt static``).

A load case is a uniform acceleration field ``a`` (in g, the apparent gravity in the
engine frame: ``(0, 0, -1)`` is gravity alone, ``(0, 0, -3)`` a 3 g bump, ``(-1, 0,
-1)`` braking at 1 g with gravity) and a crank torque ``T`` (N m, the torque the engine
delivers, positive in the direction of rotation). With the crank held at TDC the
mounts carry the weight ``m a g0`` of the whole assembly at its centre of mass and the
torque's reaction ``-T`` about the crank axis:

    K q_b = (F, c x F - T e_x),     F = m g0 a,

``K`` the mounts' 6 x 6 stiffness about the origin, ``q_b`` the origin's translation
and the block rotation (linear: valid while the deflections stay in the mounts'
linear range); a receiver with coordinates of its own adds them, loaded by the weight
of its masses (``static_load``). Per mount: deflection ``d = t + rho x r`` less the
displacement of the receiver point it sits on (``attachment_at``; zero for the rigid
ground), global and local, and the force of the mount on the block ``-K_m d``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mountopt.description.engine import Engine, EngineError
from mountopt.model.modes import engine_modes
from mountopt.model.mount_geometry import mount_axes

G0 = 9.80665  # m/s^2, standard gravity


@dataclass
class LoadCase:
    """``accel_g``: acceleration field in g (engine frame); ``torque_Nm``: crank torque."""

    name: str
    accel_g: tuple[float, float, float] = (0.0, 0.0, -1.0)
    torque_Nm: float = 0.0


@dataclass
class StaticResult:
    """Static deflection under one load case (SI; block = the frame origin's
    translation x, y, z (m) and rotation rx, ry, rz (rad))."""

    case: LoadCase
    block: np.ndarray
    centre_of_mass_displacement: np.ndarray
    mounts: dict[str, dict[str, np.ndarray]]

    def to_dict(self) -> dict:
        names = ("x_m", "y_m", "z_m", "rx_rad", "ry_rad", "rz_rad")
        return {
            "case": self.case.name, "accel_g": list(self.case.accel_g),
            "torque_Nm": self.case.torque_Nm,
            "block": {n: float(v) for n, v in zip(names, self.block, strict=True)},
            "centre_of_mass_displacement_m": [float(v) for v in
                                              self.centre_of_mass_displacement],
            "mounts": {m: {k: [float(x) for x in v] for k, v in d.items()}
                       for m, d in self.mounts.items()},
        }


def static_cases(engine: Engine, cases: list[LoadCase], params: np.ndarray | None = None,
                 model=None) -> list[StaticResult]:
    """Solve every load case (crank held at TDC); one model build for all of them."""
    if not engine.parts.body.six_dof:
        raise EngineError(f"model.dof = \"{engine.parts.body.name}\": static load cases "
                          "need a six-degree-of-freedom body (model.dof = \"spatial\"); the "
                          "planar model's static roll under load is "
                          "mountopt.model.modal.static_deflection")
    from mountopt.model.params import parameter_keys, parameter_values

    keys = model.param_keys if model is not None else parameter_keys(engine)
    p = (model.p0 if model is not None else parameter_values(engine, keys)) if (
        params is None) else params
    modes = engine_modes(engine, p, 0.0, model)
    K = modes.matrices["K"]
    mass, c = modes.mass, modes.centre_of_mass
    # The mount data at these parameter values (the engine's own, or overrides).
    values = dict(zip(keys, p, strict=True))
    from mountopt.model.mount_states import spatial_states, static_extra

    extra = static_extra(spatial_states(engine), values)
    receiver = engine.parts.receiver
    out = []
    for case in cases:
        F = mass * G0 * np.asarray(case.accel_g, float)
        load = np.concatenate([F, np.cross(c, F) - case.torque_Nm * np.array([1.0, 0, 0])])
        # the receiver's coordinates carry the weight of its own masses
        load = np.concatenate([load, receiver.static_load(engine, values,
                                                          G0 * np.asarray(case.accel_g))])
        q = np.linalg.solve(K, load)
        if not np.all(np.isfinite(q)):  # cannot pass the engine checks; params may not
            raise EngineError(f"static case {case.name!r}: the block displacement is not "
                              "finite (the mounts' stiffness at these parameters is "
                              "singular or the load overflows)")
        t, rho, q_r = q[:3], q[3:6], q[6:]
        per = {}
        for m in engine.mount:
            pre = f"mount.{m.name}."
            r = np.array([values[pre + a] for a in "xyz"])
            A = mount_axes(*(values[pre + f"r{a}"] for a in "xyz"))
            # static rates K(0): k plus what the mount models' states carry (issue 15)
            k = np.array([values[pre + f"k_{a}"] + float(extra.get(f"{m.name}_{a}", 0.0))
                          for a in "uvw"])
            d = t + np.cross(rho, r) - receiver.attachment_at(engine, values, q_r, m.name)
            f_loc = -k * (A.T @ d)
            per[m.name] = {"deflection_m": d, "deflection_local_m": A.T @ d,
                           "force_N": A @ f_loc, "force_local_N": f_loc}
        out.append(StaticResult(case, q[:6], t + np.cross(rho, c), per))
    return out
