"""Assemble the engine model: CasADi Functions for the dynamics and every output.

State ``x = (q, q_dot)`` with ``q = (theta, phi, y)`` (rad, rad, m) or, with
``model.lateral``, ``q = (theta, phi, y, x)`` (x: lateral translation of the crank
centre, m, +right); inputs ``u = (load_torque, startup_moment)`` (N m); parameters
``p`` = every numeric engine value in :func:`mountopt.model.params.parameter_keys`
order.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from mountopt.description.engine import Engine
from mountopt.infra.compiled import find_compiler
from mountopt.model import consistent, paper
from mountopt.model.cylinders import cylinders
from mountopt.model.gas import GasTable
from mountopt.model.modal import mode_matrices, static_deflection
from mountopt.model.mount_states import MountStates, direction_terms, planar_states, static_extra
from mountopt.model.mounts import mount_displacements
from mountopt.model.params import Params, parameter_keys, parameter_values
from mountopt.model.signals import Signal, Vector, planar_signals

FORMULATIONS = {"paper": paper.equations, "consistent": consistent.equations}
STATE_NAMES = ("theta", "phi", "y", "theta_dot", "phi_dot", "y_dot")
LATERAL_STATE_NAMES = ("theta", "phi", "y", "x", "theta_dot", "phi_dot", "y_dot", "x_dot")
#: Table column of each state (simulation and periodic-solution tables alike).
STATE_COLUMNS = {
    "theta": "crank_angle_rad", "phi": "roll_rad", "y": "bounce_m", "x": "lateral_m",
    "theta_dot": "crank_speed_rad_s", "phi_dot": "roll_rate_rad_s",
    "y_dot": "bounce_rate_m_s", "x_dot": "lateral_rate_m_s",
}
INPUT_NAMES = ("load_torque", "startup_moment")

#: Model outputs (name -> unit); defined once here, used by every solver and table.
OUTPUTS = {
    "mount_a_force_N": "N",
    "mount_b_force_N": "N",
    "transmitted_force_N": "N",
    "crank_inertia_torque_Nm": "N m",
    "gas_torque_Nm": "N m",
    "side_force_1_N": "N",
    "side_force_2_N": "N",
    "piston_friction_1_N": "N",
    "piston_friction_2_N": "N",
    "friction_power_W": "W",
    "top_lateral_m": "m",
    "top_vertical_m": "m",
    "theta_ddot": "rad/s^2",
    "phi_ddot": "rad/s^2",
    "y_ddot": "m/s^2",
}
#: Outputs added by ``model.lateral``. The free force is the lateral force the crank
#: train exerts on the block, ``M_lat x'' - (F_Ax + F_Bx)`` (docs/model.md, section 12).
LATERAL_OUTPUTS = {
    "mount_a_lateral_force_N": "N",
    "mount_b_lateral_force_N": "N",
    "transmitted_lateral_force_N": "N",
    "lateral_free_force_N": "N",
    "x_ddot": "m/s^2",
}


@dataclass
class EngineModel:
    """A built model: the engine it came from and its CasADi Functions.

    The contract every solver relies on (docs/periodic.md, "The model contract"):

    * ``dynamics(x, p, u) -> xdot`` and ``outputs(x, p, u) -> y`` (rows in
      ``output_names`` order); ``p0`` holds the engine's own parameter values;
    * ``x = (q, q_dot)`` with ``q[0]`` the crank angle relative to the block (rad) and
      ``x[n_q]`` the crank speed (rad/s); ``u = (load torque, start-up moment)`` (N m);
    * ``signals``: every state but the crank angle, then every output, as
      :class:`~mountopt.model.signals.Signal` records (table column, unit, kind);
      ``vectors`` the vector quantities among the outputs;
    * ``static_state(p, load_torque) -> q``: CasADi Function, the block's static
      position under the reaction of a load torque (crank angle entry 0): the solvers'
      initial guess and the static metrics;
    * ``state_scale``: typical magnitude of each state (solver scaling).
    """

    engine: Engine
    param_keys: list[str]
    p0: np.ndarray
    dynamics: ca.Function
    outputs: ca.Function
    energy: ca.Function | None = None
    output_names: list[str] = field(default_factory=lambda: list(OUTPUTS))
    state_names: tuple[str, ...] = STATE_NAMES
    signals: list[Signal] = field(default_factory=list)
    vectors: list[Vector] = field(default_factory=list)
    static_state: ca.Function | None = None
    state_scale: np.ndarray | None = None
    #: ``held(theta, p) -> (M, C, K)``: mass, damping and stiffness matrices of the block
    #: coordinates q[1:] about rest, crank held to the block at ``theta`` (modes,
    #: isolation and damping-ratio constraints).
    held: ca.Function | None = None
    #: Which state column plays which role for the practitioners' constraints and
    #: reports: ``roll`` (about the crank axis), ``bounce`` (vertical), ``lateral``, ...;
    #: ``force``: the output a transient summary reports (planar: mount A's force).
    roles: dict[str, str] = field(default_factory=dict)
    #: Internal states of the mount models (issue 15), appended to x after q': x =
    #: (q, q', s); ``state_names`` ends with their names. 0 with Kelvin-Voigt mounts.
    n_internal: int = 0
    #: Outputs (driving torque N m, loss power W) whose cycle means give the load that
    #: holds a speed (the periodic solvers' initial guess); None: no drive, load 0.
    drive: tuple[str, str] | None = ("gas_torque_Nm", "friction_power_W")
    #: The planar model's lateral degree of freedom (``model.lateral``).
    lateral: bool = False

    def role_index(self, role: str) -> int | None:
        """Index in q of the coordinate playing ``role`` (None if the model has none)."""
        column = self.roles.get(role)
        return None if column is None else 1 + self.state_columns.index(column)
    #: Solvers compile the small Functions they evaluate (per collocation point, per
    #: output sample) to C (``build_model(engine, jit=True)``, :mod:`mountopt.infra.compiled`).
    jit: bool = False

    @property
    def state_columns(self) -> list[str]:
        """Table column of each state after the crank angle (x[1:], in order)."""
        return [s.column for s in self.signals[:self.n_x - 1]]

    def signal(self, column: str) -> Signal:
        """The signal of a table column (:class:`KeyError` naming the known ones)."""
        for s in self.signals:
            if s.column == column:
                return s
        raise KeyError(f"{column}: not a signal of this model; signals: "
                       + ", ".join(s.column for s in self.signals))

    @property
    def n_q(self) -> int:
        """Degrees of freedom: 3, or 4 with ``model.lateral`` (7 spatial)."""
        return (len(self.state_names) - self.n_internal) // 2

    @property
    def n_x(self) -> int:
        """State dimension ``2 n_q`` plus the mounts' internal states."""
        return len(self.state_names)

    def params(self, overrides: dict[str, float] | None = None,
               validate: bool = True) -> np.ndarray:
        """Parameter vector with ``{engine key: value}`` overrides applied.

        The overrides are checked like ``--set`` (:class:`~mountopt.description.engine.EngineError`
        naming the key, e.g. a negative stiffness or a NaN) unless ``validate`` is
        False: for callers whose values are already validated (sweep plans, design
        variables within their bounds), which skips the ~1 ms of the check.
        """
        if validate and overrides:
            self.engine.with_values(dict(overrides))
        p = self.p0.copy()
        for k, v in (overrides or {}).items():
            p[self.param_index(k)] = v
        return p

    def param_index(self, key: str) -> int:
        try:
            return self.param_keys.index(key)
        except ValueError:
            raise KeyError(
                f"{key}: not a numeric parameter of this model; numeric keys: "
                + ", ".join(self.param_keys)) from None


def engine_signals(engine: Engine) -> tuple[list[Signal], list[Vector]]:
    """The signals (states after the crank angle, then outputs) and vectors the model
    of ``engine`` publishes, without building it (what metric names and table columns
    are known from): its body kind's."""
    return engine.parts.body.signals(engine)


def planar_engine_signals(engine: Engine) -> tuple[list[Signal], list[Vector]]:
    """:func:`engine_signals` of the planar body."""
    states, outputs, vectors = planar_signals(engine.model.lateral)
    return [*states, *planar_states(engine).signals(), *outputs], vectors


def function_options(jit: bool) -> dict:
    """CasADi Function options of a model's dynamics and outputs: common-subexpression
    elimination (the side-force loop repeats the kinematics, and CSE shrinks the
    dynamics 2-4x: 2443 -> 1134 instructions, paper formulation). ``jit`` only checks
    that a compiler exists: the solvers compile what they evaluate (build_model)."""
    if jit and find_compiler() is None:
        raise ValueError("jit = True: needs a C compiler ($CC, gcc, cc or clang) on PATH; "
                         "none found")
    return {"cse": True}


def build_model(engine: Engine, jit: bool = False) -> EngineModel:
    """Build the CasADi model of ``engine``: its body kind assembles it from the engine's
    parts (:mod:`mountopt.description.kinds`; the planar body: :func:`build_planar`).

    ``jit=True`` marks the model for compiled evaluation: the solvers built on it
    compile the small Functions they evaluate (the collocation residual and Jacobian
    blocks of one point mapped over the mesh, the outputs of one sample mapped over the
    samples) to C with the system compiler, about 1 s on a first run on 2 cores,
    cached on disk by content (:mod:`mountopt.infra.compiled`), later runs milliseconds. The
    model's own Functions stay interpreted (an SX Function called on symbols is
    inlined, so nothing evaluates them numerically in a solve).
    """
    return engine.parts.body.build(engine, jit)


def build_planar(engine: Engine, jit: bool = False) -> EngineModel:
    """The planar model (formulation from ``model.formulation``; with
    ``model.lateral`` a fourth coordinate), see the module doc."""
    fopts = function_options(jit)
    keys = parameter_keys(engine)
    lateral = engine.model.lateral
    names = LATERAL_STATE_NAMES if lateral else STATE_NAMES
    n_q = len(names) // 2
    ms = planar_states(engine)
    x = ca.SX.sym("x", 2 * n_q + ms.n)
    p = ca.SX.sym("p", len(keys))
    u = ca.SX.sym("u", 2)
    P = Params(keys, p)
    q, qd = x[:n_q], x[n_q:2 * n_q]
    qdd = ca.SX.sym("qdd", n_q)
    gas = GasTable.from_engine(engine)
    equations = FORMULATIONS[engine.model.formulation]
    s_dot, s_energy = [], 0
    if ms.n:  # mount models with internal states (issue 15): extra mount forces
        s = x[2 * n_q:]
        extra = []
        for d, y_d, v_d in zip(ms.directions,
                               mount_displacements(q[2], q[1], P["mounts.spacing"]),
                               mount_displacements(qd[2], qd[1], P["mounts.spacing"]),
                               strict=True):
            f, rhs, energy = direction_terms(ms, d, P, s, y_d, v_d)
            extra.append(f)
            s_dot += rhs
            s_energy += energy
        equations = functools.partial(equations, mount_extra=tuple(extra))
    cyls = cylinders(q[0], qd[0], qdd[0], P, gas)

    def solve(side_guess):
        res, sides, internals = equations(q, qd, qdd, side_guess, cyls, P, u[0], u[1])
        J = ca.jacobian(res, qdd)
        acc = ca.solve(J, -ca.substitute(res, qdd, ca.DM.zeros(n_q)))
        subs = [ca.substitute(s, qdd, acc) for s in sides]
        return acc, subs, internals, sides

    # Skirt friction depends on the side force, which depends on the accelerations:
    # a fixed-point sweep from zero side force (docs/model.md, "side-force loop").
    side = [ca.SX(0), ca.SX(0)]
    acc, side_next, internals, _ = solve(side)
    for _ in range(engine.model.side_force_iterations):
        side = side_next
        acc, side_next, internals, _ = solve(side)
    def at(e):
        return ca.substitute(e, qdd, acc) if isinstance(e, ca.SX) else e

    phi, y = q[1], q[2]
    h = P["geometry.cylinder_top_height"]
    gas_torque = sum(-c.gas_force * c.ds for c in cyls)
    out = {
        "mount_a_force_N": internals["mount_a_force"],
        "mount_b_force_N": internals["mount_b_force"],
        "transmitted_force_N": internals["mount_a_force"] + internals["mount_b_force"],
        "crank_inertia_torque_Nm": P["masses.crank_flywheel_inertia"] * (acc[0] + acc[1]),
        "gas_torque_Nm": gas_torque,
        "side_force_1_N": side[0],
        "side_force_2_N": side[1],
        "piston_friction_1_N": internals["piston_frictions"][0],
        "piston_friction_2_N": internals["piston_frictions"][1],
        "friction_power_W": internals["friction_power"],
        "top_lateral_m": (q[3] if lateral else 0) - h * ca.sin(phi),
        "top_vertical_m": y + h * (ca.cos(phi) - 1),
        "theta_ddot": acc[0],
        "phi_ddot": acc[1],
        "y_ddot": acc[2],
    }
    assert list(out) == list(OUTPUTS)
    if lateral:
        fx = internals["mount_a_lateral_force"] + internals["mount_b_lateral_force"]
        out.update({
            "mount_a_lateral_force_N": internals["mount_a_lateral_force"],
            "mount_b_lateral_force_N": internals["mount_b_lateral_force"],
            "transmitted_lateral_force_N": fx,
            "lateral_free_force_N": internals["lateral_mass"] * acc[3] - fx,
            "x_ddot": acc[3],
        })
    xdot = ca.vertcat(qd, acc, *s_dot)
    dynamics = ca.Function("dynamics", [x, p, u], [xdot], ["x", "p", "u"], ["xdot"],
                           fopts)
    outputs = ca.Function("outputs", [x, p, u], [ca.vertcat(*[at(v) for v in out.values()])],
                          ["x", "p", "u"], ["y"], fopts)
    energy = None
    if "kinetic_energy" in internals:
        E = internals["kinetic_energy"] + internals["potential_energy"]
        energy = ca.Function("energy", [x, p], [E + s_energy if ms.n else E],
                             ["x", "p"], ["E"])
    state_signals, output_signals, vectors = planar_signals(lateral)
    assert [s.column for s in output_signals] == list(out)
    assert [s.column for s in state_signals] == [STATE_COLUMNS[n] for n in names[1:]]
    scale = _planar_scale(lateral)
    if ms.n:
        scale = np.concatenate([scale, ms.scale()])
    return EngineModel(engine=engine, param_keys=keys, p0=parameter_values(engine, keys),
                       dynamics=dynamics, outputs=outputs, energy=energy,
                       output_names=list(out), state_names=(*names, *ms.names()),
                       signals=[*state_signals, *ms.signals(), *output_signals],
                       vectors=vectors, n_internal=ms.n,
                       static_state=_planar_static(keys, n_q, ms),
                       held=planar_held(keys, engine.model.formulation, lateral, ms),
                       roles={"roll": "roll_rad", "bounce": "bounce_m",
                              "force": "mount_a_force_N",
                              **({"lateral": "lateral_m"} if lateral else {})},
                       state_scale=scale, lateral=bool(lateral), jit=bool(jit))


def static_params(keys: list[str], p: ca.SX, ms: MountStates | None) -> Params:
    """Params whose ``mounts.k``/``k_b`` are the mounts' static rates K(0): with mount
    models whose states carry static load (hydraulic), ``k`` plus what they add."""
    P = Params(keys, p)
    if ms is not None and ms.n:
        add = static_extra(ms, P)
        P = P.with_entries({"mounts.k": P["mounts.k"] + add["a"],
                            "mounts.k_b": P["mounts.k_b"] + add["b"]})
    return P


def planar_held(keys: list[str], formulation: str, lateral: bool,
                 ms: MountStates | None = None) -> ca.Function:
    """``held(theta, p) -> (M, C, K)`` in (phi, y[, x]) from the closed forms of
    :func:`mountopt.model.modal.mode_matrices` (crank at TDC; theta unused); K with
    the mounts' static rates (:func:`static_params`)."""
    p, theta = ca.SX.sym("p", len(keys)), ca.SX.sym("theta")
    mats = [ca.vertcat(*[ca.horzcat(*row) for row in A])
            for A in mode_matrices(static_params(keys, p, ms), formulation, lateral)]
    return ca.Function("held", [theta, p], mats, ["theta", "p"], ["M", "C", "K"])


def _planar_static(keys: list[str], n_q: int, ms: MountStates | None = None
                   ) -> ca.Function:
    """``(p, load) -> q = (0, phi, y[, 0])``: the block at rest under the load's
    reaction (:func:`mountopt.model.modal.static_deflection`, honours ``mounts.k_b``
    and the mounts' static rates)."""
    p, load = ca.SX.sym("p", len(keys)), ca.SX.sym("load")
    phi, y = static_deflection(static_params(keys, p, ms), load)
    q = ca.vertcat(0, phi, y, *([0] * (n_q - 3)))
    return ca.Function("static_state", [p, load], [q], ["p", "load"], ["q"])


def _planar_scale(lateral: bool) -> np.ndarray:
    """Typical magnitudes of (theta, phi, y, [x], theta', phi', y', [x']) in SI units."""
    lat = [1e-4] if lateral else []
    return np.array([1.0, 1e-3, 1e-4, *lat, 300.0, 0.1, 0.01, *([0.01] if lat else [])])
