"""The spatial model's states and outputs as named signals (:mod:`..signals`)."""

from __future__ import annotations

from ..signals import Signal, Vector

#: Table column of each spatial state.
STATE_COLUMNS = {
    "theta": "crank_angle_rad", "block_x": "block_x_m", "block_y": "block_y_m",
    "block_z": "block_z_m", "block_rx": "block_rx_rad", "block_ry": "block_ry_rad",
    "block_rz": "block_rz_rad", "theta_dot": "crank_speed_rad_s",
    "block_x_dot": "block_x_rate_m_s", "block_y_dot": "block_y_rate_m_s",
    "block_z_dot": "block_z_rate_m_s", "block_rx_dot": "block_rx_rate_rad_s",
    "block_ry_dot": "block_ry_rate_rad_s", "block_rz_dot": "block_rz_rate_rad_s",
}
_WORDS = {"x": "fore-aft (x)", "y": "lateral (y)", "z": "vertical (z)",
          "rx": "roll (rx)", "ry": "pitch (ry)", "rz": "yaw (rz)"}


def spatial_signals(mounts: list[str], cylinders: list[str]
                    ) -> tuple[list[Signal], list[Signal], list[Vector]]:
    """(state signals, output signals, vectors) in model order (crank angle left out of
    the states, as :func:`mountopt.model.signals.planar_signals`)."""
    states = []
    for a in ("x", "y", "z", "rx", "ry", "rz"):
        unit = "m" if len(a) == 1 else "rad"
        states.append(Signal(f"block_{a}_{unit}", unit, f"block {_WORDS[a]}", "block_motion",
                             f"block_{a}", True))
    states.append(Signal("crank_speed_rad_s", "rad/s", "crank speed", "crank_speed",
                         "crank_speed"))
    for a in ("x", "y", "z", "rx", "ry", "rz"):
        unit = "m_s" if len(a) == 1 else "rad_s"
        states.append(Signal(f"block_{a}_rate_{unit}", unit.replace("_", "/"),
                             f"block {_WORDS[a]} rate"))
    outputs: list[Signal] = []
    vectors: list[Vector] = []
    for m in mounts:
        comps = []
        for a in "xyz":
            col = f"mount_{m}_force_{a}_N"
            comps.append(col)
            outputs.append(Signal(col, "N", f"mount {m} force {a}", "force",
                                  f"mount_{m}_force_{a}", True, "mount_force"))
        for a in "uvw":
            outputs.append(Signal(f"mount_{m}_force_{a}_N", "N", f"mount {m} force {a} "
                                  "(local)", "force", f"mount_{m}_force_{a}", False,
                                  "mount_force_local"))
        vectors.append(Vector(f"mount_{m}_force_vector", tuple(comps), "N",
                              f"mount {m} force vector"))
    for stem, unit, word, kind in (("transmitted_force", "N", "transmitted force", "force"),
                                   ("transmitted_moment", "Nm", "transmitted moment",
                                    "moment"),
                                   ("free_force", "N", "crank-train free force", "force"),
                                   ("free_moment", "Nm", "crank-train free moment",
                                    "moment")):
        comps = []
        for a in "xyz":
            col = f"{stem}_{a}_{unit}"
            comps.append(col)
            outputs.append(Signal(col, "N m" if unit == "Nm" else unit, f"{word} {a}", kind,
                                  f"{stem}_{a}", True, stem))
        vectors.append(Vector(f"{stem}_vector", tuple(comps), "N m" if unit == "Nm" else "N",
                              f"{word} vector"))
    outputs += [
        Signal("crank_inertia_torque_Nm", "N m", "crank inertia torque", "crank_torque",
               "crank_torque"),
        Signal("gas_torque_Nm", "N m", "gas torque"),
    ]
    for c in cylinders:
        outputs += [Signal(f"side_force_{c}_N", "N", f"piston {c} side force"),
                    Signal(f"piston_friction_{c}_N", "N", f"piston {c} friction force")]
    outputs.append(Signal("friction_power_W", "W", "friction power", "power", "friction"))
    for c in cylinders:
        for a in "xyz":
            outputs.append(Signal(f"point_top_{c}_{a}_m", "m", f"cylinder {c} top, {a}",
                                  "point_motion", f"point_top_{c}_{a}", True, f"top_{c}"))
    for m in mounts:
        for a in "xyz":
            outputs.append(Signal(f"point_mount_{m}_{a}_m", "m", f"mount {m} point, {a}",
                                  "point_motion", f"point_mount_{m}_{a}", True,
                                  f"mount_point_{m}"))
    outputs.append(Signal("theta_ddot", "rad/s^2", "crank angular acceleration"))
    for a in ("x", "y", "z", "rx", "ry", "rz"):
        unit = "m/s^2" if len(a) == 1 else "rad/s^2"
        outputs.append(Signal(f"block_{a}_ddot", unit, f"block {_WORDS[a]} acceleration"))
    return states, outputs, vectors


def engine_spatial_signals(engine) -> tuple[list[Signal], list[Vector]]:
    """(signals, vectors) of a spatial engine's model without building it."""
    from ..kinds.crank_train import cylinder_table
    from ..mount_states import spatial_states

    states, outputs, vectors = spatial_signals([m.name for m in engine.mount],
                                               [c["name"] for c in cylinder_table(engine)])
    return [*states, *spatial_states(engine).signals(), *outputs], vectors
