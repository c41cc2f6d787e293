"""The rigid-body model's states and outputs as named signals (:mod:`..signals`): the
powertrain's (its coordinates, the mounts' forces and points, the accelerations); the
source's and the receiver's come with their terms (:mod:`.parts`)."""

from __future__ import annotations

from mountopt.model.signals import Signal, Vector

#: Table column of each state of the powertrain.
STATE_COLUMNS = {
    "theta": "crank_angle_rad", "block_x": "block_x_m", "block_y": "block_y_m",
    "block_z": "block_z_m", "block_rx": "block_rx_rad", "block_ry": "block_ry_rad",
    "block_rz": "block_rz_rad", "theta_dot": "crank_speed_rad_s",
    "block_x_dot": "block_x_rate_m_s", "block_y_dot": "block_y_rate_m_s",
    "block_z_dot": "block_z_rate_m_s", "block_rx_dot": "block_rx_rate_rad_s",
    "block_ry_dot": "block_ry_rate_rad_s", "block_rz_dot": "block_rz_rate_rad_s",
}
WORDS = {"x": "fore-aft (x)", "y": "lateral (y)", "z": "vertical (z)",
         "rx": "roll (rx)", "ry": "pitch (ry)", "rz": "yaw (rz)"}
_DIRECTIONS = ("x", "y", "z", "rx", "ry", "rz")


def block_signals(coords: list = ()) -> list[Signal]:
    """The state signals after the phase angle: the block's six coordinates, the
    receiver's ``coords`` (:class:`~.parts.Coordinate`), the phase speed, the rates."""
    states = []
    for a in _DIRECTIONS:
        unit = "m" if len(a) == 1 else "rad"
        states.append(Signal(f"block_{a}_{unit}", unit, f"block {WORDS[a]}", "block_motion",
                             f"block_{a}", True))
    for c in coords:
        states.append(Signal(c.column, c.unit, c.label, "point_motion",
                             c.column.removesuffix(f"_{c.unit}"), True))
    states.append(Signal("crank_speed_rad_s", "rad/s", "crank speed", "crank_speed",
                         "crank_speed"))
    for a in _DIRECTIONS:
        unit = "m_s" if len(a) == 1 else "rad_s"
        states.append(Signal(f"block_{a}_rate_{unit}", unit.replace("_", "/"),
                             f"block {WORDS[a]} rate"))
    for c in coords:
        states.append(Signal(c.rate_column, f"{c.unit}/s", f"{c.label} rate"))
    return states


def mount_output_signals(mounts: list[str]) -> tuple[list[Signal], list[Vector]]:
    """Each mount's force on the powertrain (global, local), their sum and moment."""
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
    more, vecs = load_signals((("transmitted_force", "N", "transmitted force", "force"),
                               ("transmitted_moment", "Nm", "transmitted moment", "moment")))
    return outputs + more, vectors + vecs


def load_signals(stems: tuple) -> tuple[list[Signal], list[Vector]]:
    """The x, y, z components of force and moment vectors ``(stem, unit suffix, words,
    kind)`` and the vectors themselves."""
    outputs, vectors = [], []
    for stem, unit, word, kind in stems:
        comps = []
        for a in "xyz":
            col = f"{stem}_{a}_{unit}"
            comps.append(col)
            outputs.append(Signal(col, "N m" if unit == "Nm" else unit, f"{word} {a}", kind,
                                  f"{stem}_{a}", True, stem))
        vectors.append(Vector(f"{stem}_vector", tuple(comps), "N m" if unit == "Nm" else "N",
                              f"{word} vector"))
    return outputs, vectors


def mount_point_signals(mounts: list[str]) -> list[Signal]:
    """The displacement of every mount's powertrain point."""
    return [Signal(f"point_mount_{m}_{a}_m", "m", f"mount {m} point, {a}", "point_motion",
                   f"point_mount_{m}_{a}", True, f"mount_point_{m}")
            for m in mounts for a in "xyz"]


def acceleration_signals(coords: list) -> list[Signal]:
    """The accelerations of every coordinate (phase, block, receiver)."""
    out = [Signal("theta_ddot", "rad/s^2", "crank angular acceleration")]
    for a in ("x", "y", "z", "rx", "ry", "rz"):
        unit = "m/s^2" if len(a) == 1 else "rad/s^2"
        out.append(Signal(f"block_{a}_ddot", unit, f"block {WORDS[a]} acceleration"))
    for c in coords:
        out.append(Signal(f"{c.name}_ddot", f"{c.unit}/s^2", f"{c.label} acceleration"))
    return out


def engine_spatial_signals(engine) -> tuple[list[Signal], list[Vector]]:
    """(signals, vectors) of a rigid-body engine's model without building it: the same
    records, in the same order, as the model's."""
    from mountopt.model.mount_states import spatial_states

    parts = engine.parts
    coords = list(parts.receiver.coordinates(engine))
    names = [m.name for m in engine.mount]
    src_signals, src_vectors = parts.source.spatial_signals(engine)
    rec_signals, rec_vectors = parts.receiver.spatial_signals(engine)
    pre, vectors = mount_output_signals(names)
    states = block_signals(coords) + spatial_states(engine).signals()
    outputs = (pre + src_signals + mount_point_signals(names) + rec_signals
               + acceleration_signals(coords))
    return [*states, *outputs], vectors + src_vectors + rec_vectors
