"""What a model publishes: its states and outputs as named, unit-carrying signals.

Every quantity sampled over a cycle (a state or a model output) is a :class:`Signal`,
addressed by its table column (``mount_a_force_N``). Metrics (:mod:`mountopt.metrics`)
reduce signals by column name and by ``kind``/``group``, never by row number, so a
model with other states or outputs gets its metrics without edits elsewhere.

``kind`` says which standard statistics the metric registry derives for a signal:

* ``"force"`` / ``"moment"``: mean, amplitude, peak-to-peak, RMS, peak (N / N m);
* ``"block_motion"``: mean and amplitude (a block coordinate);
* ``"point_motion"``: amplitude (displacement of a named point of the block);
* ``"crank_speed"``, ``"crank_torque"``, ``"power"``: the crank metrics;
* ``"other"``: published in tables, no derived metric.

``spectrum`` adds the signal's engine-order spectrum (orders 0.5 .. 10) to the
metrics; ``group`` gathers signals that a metric takes together (e.g. the mount
forces whose largest amplitude is ``max_mount_force_amplitude_N``).
"""

from __future__ import annotations

from dataclasses import dataclass

KINDS = ("force", "moment", "block_motion", "point_motion", "crank_speed", "crank_torque",
         "power", "other")


@dataclass(frozen=True)
class Signal:
    """A sampled quantity of a model.

    Attributes
    ----------
    column
        Table column, with its unit as suffix (``"mount_a_force_N"``).
    unit
        SI unit as printed on plot axes (``"N"``, ``"N m"``, ``"rad"``).
    label
        Words for a plot axis or a report (``"mount A vertical force"``).
    kind
        One of :data:`KINDS` (which standard metrics the registry derives).
    stem
        Metric-name stem (``"mount_a_force"`` -> ``mount_a_force_amplitude_N``).
    spectrum
        Whether its engine-order spectrum belongs to the metrics.
    group
        Name of a set of signals taken together by a metric, or ``None``.
    """

    column: str
    unit: str
    label: str
    kind: str = "other"
    stem: str = ""
    spectrum: bool = False
    group: str | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"signal {self.column}: kind {self.kind!r} not in {KINDS}")

    @property
    def axis_label(self) -> str:
        """``"label (unit)"``, for plot axes."""
        return f"{self.label} ({self.unit})" if self.unit and self.unit != "-" else self.label


@dataclass(frozen=True)
class Vector:
    """Components (signal columns) of one vector quantity, e.g. a mount's force.

    The registry derives its vector RMS ``sqrt(sum of component mean squares)`` and
    vector amplitude ``max_t |F(t) - mean F|`` as ``<stem>_rms_<unit>`` and
    ``<stem>_amplitude_<unit>``.
    """

    stem: str
    components: tuple[str, ...]
    unit: str
    label: str


def planar_signals(lateral: bool) -> tuple[list[Signal], list[Signal], list[Vector]]:
    """(state signals, output signals, vectors) of the planar model, in model order.

    State signals exclude the crank angle (the independent variable of a cycle).
    """
    states = [
        Signal("roll_rad", "rad", "block roll", "block_motion", "roll", True),
        Signal("bounce_m", "m", "block bounce", "block_motion", "bounce", True),
    ]
    if lateral:
        states.append(Signal("lateral_m", "m", "block lateral motion", "block_motion",
                             "lateral", True))
    states += [
        Signal("crank_speed_rad_s", "rad/s", "crank speed", "crank_speed", "crank_speed"),
        Signal("roll_rate_rad_s", "rad/s", "block roll rate"),
        Signal("bounce_rate_m_s", "m/s", "block bounce rate"),
    ]
    if lateral:
        states.append(Signal("lateral_rate_m_s", "m/s", "block lateral velocity"))
    outputs = [
        Signal("mount_a_force_N", "N", "mount A force", "force", "mount_a_force", True,
               "mount_force"),
        Signal("mount_b_force_N", "N", "mount B force", "force", "mount_b_force", True,
               "mount_force"),
        Signal("transmitted_force_N", "N", "transmitted force", "force",
               "transmitted_force", True),
        Signal("crank_inertia_torque_Nm", "N m", "crank inertia torque", "crank_torque",
               "crank_torque"),
        Signal("gas_torque_Nm", "N m", "gas torque"),
        Signal("side_force_1_N", "N", "piston 1 side force"),
        Signal("side_force_2_N", "N", "piston 2 side force"),
        Signal("piston_friction_1_N", "N", "piston 1 friction force"),
        Signal("piston_friction_2_N", "N", "piston 2 friction force"),
        Signal("friction_power_W", "W", "friction power", "power", "friction"),
        Signal("top_lateral_m", "m", "cylinder-top lateral displacement", "point_motion",
               "top_lateral", True, "top"),
        Signal("top_vertical_m", "m", "cylinder-top vertical displacement", "point_motion",
               "top_vertical", True, "top"),
        Signal("theta_ddot", "rad/s^2", "crank angular acceleration"),
        Signal("phi_ddot", "rad/s^2", "block roll acceleration"),
        Signal("y_ddot", "m/s^2", "block bounce acceleration"),
    ]
    vectors: list[Vector] = []
    if lateral:
        outputs += [
            Signal("mount_a_lateral_force_N", "N", "mount A lateral force", "force",
                   "mount_a_lateral_force", True),
            Signal("mount_b_lateral_force_N", "N", "mount B lateral force", "force",
                   "mount_b_lateral_force", True),
            Signal("transmitted_lateral_force_N", "N", "transmitted lateral force", "force",
                   "transmitted_lateral_force", True),
            Signal("lateral_free_force_N", "N", "lateral free force of the crank train",
                   "force", "lateral_free_force", True),
            Signal("x_ddot", "m/s^2", "block lateral acceleration"),
        ]
        vectors.append(Vector("transmitted_force_vector",
                              ("transmitted_force_N", "transmitted_lateral_force_N"), "N",
                              "transmitted force vector"))
    return states, outputs, vectors
