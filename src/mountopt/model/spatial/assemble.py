"""Assemble the rigid-body model by Lagrange's equations, from its parts.

``q = (theta, block_x, block_y, block_z, block_rx, block_ry, block_rz, q_r)``: the
source's phase angle (the crank angle relative to the block for the crank train), the
translation of the engine-frame origin (m), the block's attitude ``Rz(rz) Ry(ry)
Rx(rx)`` (rad; small in use, written exactly in the kinetic energy) and the receiver's
coordinates (none for rigid ground). ``x = (q, q', s)`` with the mount models' internal
states ``s``; ``u = (load_torque, startup_moment)`` (N m); ``p`` every numeric engine
value (engine keys).

The parts (:mod:`.parts` is their contract): the powertrain body and its mounts
(here), the source (the engine's ``[source]`` kind: its moving bodies, forces and
outputs) and the receiver. The kinetic energy of the powertrain and of every moving
body is exact; the mounts' potential and dissipation use the linearised displacement
``t + rho x r`` (less the receiver point's); forces enter by their virtual work. With
gas, friction, damping and load off the total energy T + V is conserved exactly
(tests/test_spatial_energy.py). docs/model.md section 13 writes it out.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from mountopt.description.engine import Engine
from mountopt.model.mount_states import MountStates, direction_terms, spatial_states, static_extra
from mountopt.model.params import parameter_keys, parameter_values
from mountopt.model.spatial import inertia, layout, mounts, powertrain
from mountopt.model.spatial.frame import body_angular_velocity, cross
from mountopt.model.spatial.parts import ReceiverTerms, SourceTerms
from mountopt.model.spatial.signals import (
    acceleration_signals,
    block_signals,
    mount_output_signals,
    mount_point_signals,
)
from mountopt.model.system import EngineModel, function_options

#: Coordinates of the powertrain (the phase angle and the six block coordinates).
N_BODY = 7
BODY_NAMES = ("theta", "block_x", "block_y", "block_z", "block_rx", "block_ry", "block_rz")
STATE_NAMES = (*BODY_NAMES, *(f"{n}_dot" for n in BODY_NAMES))
N_Q = N_BODY  # with rigid ground
#: Typical magnitude of each state (solver scaling): mm, mrad, 300 rad/s, ...
STATE_SCALE = np.array([1.0, 1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3,
                        300.0, 0.01, 0.01, 0.01, 0.1, 0.1, 0.1])


@dataclass
class SpatialEngineModel(EngineModel):
    """An :class:`EngineModel` with the rigid-body model's extra Functions.

    ``held(theta, p) -> (M, C, K)``: mass, damping and stiffness matrices of the
    coordinates after theta (the six block coordinates, in (x, y, z, rx, ry, rz) of the
    frame origin, then the receiver's) about rest with the source held at ``theta``.
    ``free_loads(theta, theta_dot, p) -> (F, M)``: the crank train's force (N) and
    moment about the origin (N m) on the block held still, the crank turning at
    constant speed (None for sources without one).
    """

    free_loads: ca.Function | None = None
    mount_names: tuple[str, ...] = ()
    cylinder_names: tuple[str, ...] = ()
    #: Labels of the coordinates after theta (the six directions, then the receiver's).
    coordinate_labels: tuple[str, ...] = ()

    def static_guess(self, p: np.ndarray, load_torque: float) -> np.ndarray:
        """Static equilibrium q (theta entry 0) under the load torque's reaction
        (``static_state`` as numbers)."""
        return np.array(self.static_state(p, load_torque), float).ravel()


@dataclass
class _Mechanism:
    """The assembled mechanics at the current state (see :func:`_mechanism`)."""

    mts: list
    w_b: ca.SX
    src: SourceTerms
    rec: ReceiverTerms
    T: ca.SX
    V: ca.SX
    D: ca.SX
    M: ca.SX
    h: ca.SX


def _mechanism(engine: Engine, P: dict, q, qd, qdd, u) -> _Mechanism:
    """Bodies, energies and the inertia terms ``M q'' + h`` of every part."""
    t, rho, t_dot, rho_dot = q[1:4], q[4:7], qd[1:4], qd[4:7]
    parts = engine.parts
    mts = layout.mounts(engine, P)
    w_b = body_angular_velocity(rho, rho_dot)
    src = parts.source.spatial_terms(engine, P, q, qd, qdd, w_b, u)
    rec = parts.receiver.spatial_terms(engine, P, q, qd)
    # Table 2's reading (powertrain.py): the described powertrain may include point
    # masses the source carries as moving bodies of their own (the counterweights).
    block = powertrain.body(P, src.axis_masses)
    T = powertrain.kinetic_energy(q, qd, block) + src.kinetic_energy
    for pt in rec.points:
        T += 0.5 * pt.mass * ca.sumsqr(pt.J @ qd)
    far = rec.attachment or (lambda name: None)
    V = sum(mounts.potential(m, t, rho, far(m.name)) for m in mts) + rec.potential
    D = sum(mounts.dissipation(m, t_dot, rho_dot, _rate(far(m.name), q, qd)) for m in mts) \
        + rec.dissipation
    # d/dt dT/dq' - dT/dq = M q'' + h, body by body (inertia.py; checked against the
    # derivatives of T in tests/test_spatial_energy.py).
    M, h = inertia.generalised_inertia(
        [powertrain.centre_point(q, qd, block), *src.points, *rec.points], src.spins, w_b,
        block.inertia, q, qd)
    return _Mechanism(mts, w_b, src, rec, T, V, D, M, h)


def _rate(displacement, q, qd):
    """The time derivative of a receiver point's displacement (None: rigid)."""
    return None if displacement is None else ca.jtimes(displacement, q, qd)


def _receiver(engine: Engine) -> list:
    return list(engine.parts.receiver.coordinates(engine))


def build_spatial_model(engine: Engine, jit: bool = False) -> SpatialEngineModel:
    """Build the CasADi model of a rigid-body engine (see module doc)."""
    fopts = function_options(jit)
    keys = parameter_keys(engine)
    ms = spatial_states(engine)
    coords = _receiver(engine)
    n_q = N_BODY + len(coords)
    x = ca.SX.sym("x", 2 * n_q + ms.n)
    p = ca.SX.sym("p", len(keys))
    u = ca.SX.sym("u", 2)
    P = dict(zip(keys, ca.vertsplit(p), strict=True))
    q, qd = x[:n_q], x[n_q:2 * n_q]
    qdd = ca.SX.sym("qdd", n_q)

    mech = _mechanism(engine, P, q, qd, qdd, u)
    mts, src, rec = mech.mts, mech.src, mech.rec

    # Generalised forces: dampers (Rayleigh), the mount models' internal states, then
    # the source's (gas and friction on theta, the starter and the load, prescribed
    # loads), each added as a whole.
    Q = -ca.gradient(mech.D, qd)
    extra_forces, s_dot, s_energy = {}, [], 0
    if ms.n:  # mount models with internal states (issue 15): generalised forces
        extra_forces, s_dot, s_energy = _mount_state_terms(ms, mts, P, x[2 * n_q:], q, qd,
                                                           rec.attachment)
        for m in mts:
            if m.name in extra_forces:
                J = ca.jacobian(_deflection(m, q, rec.attachment), q)
                Q += J.T @ extra_forces[m.name]
    for f in src.forces:
        Q += f
    bias = mech.h + ca.gradient(mech.V, q) - Q
    # M is symmetric positive definite: LDL^T (a third of the QR's instructions); one
    # factorisation serves the source's force directions too (its closing loop).
    D_, LT, perm = ca.ldl(mech.M)
    sol = ca.ldl_solve(ca.horzcat(-bias, *src.directions), D_, LT, perm)
    a0 = sol[:, 0]
    acc = src.close(a0, sol[:, 1:]) if src.close is not None else a0

    def at(e):
        return ca.substitute(e, qdd, acc)

    out = _mount_outputs(mts, q, qd, extra_forces, rec.attachment)
    out.update(src.outputs(acc) if src.outputs is not None else {})
    out.update(_mount_points(mts, q))
    forces = {m.name: ca.vertcat(*[out[f"mount_{m.name}_force_{a}_N"] for a in "xyz"])
              for m in mts}
    out.update(rec.outputs(forces) if rec.outputs is not None else {})
    names = list(out)
    y = at(ca.vertcat(*out.values()))
    y = ca.vertcat(y, acc)
    names += [f"{n}_ddot" for n in ("theta", *BODY_NAMES[1:], *(c.name for c in coords))]
    xdot = ca.vertcat(qd, acc, *s_dot)
    dynamics = ca.Function("dynamics", [x, p, u], [xdot], ["x", "p", "u"], ["xdot"], fopts)
    outputs = ca.Function("outputs", [x, p, u], [y], ["x", "p", "u"], ["y"], fopts)
    energy = ca.Function("energy", [x, p], [mech.T + mech.V + s_energy if ms.n
                                            else mech.T + mech.V], ["x", "p"], ["E"])

    # Held source, block at rest: linear matrices, the static position, the free loads.
    theta = ca.SX.sym("theta")
    V_static = mech.V + _static_potential(ms, mts, P, q, rec.attachment)
    held, Kb = _held(x[:2 * n_q], p, theta, mech.M, V_static, mech.D, n_q)
    # Static position under the load's reaction: K q_b = the reaction on the block
    # coordinates (K does not depend on the state).
    load_sym = ca.SX.sym("load")
    K_rest = ca.substitute(Kb, theta, 0)
    reaction = src.reaction(load_sym) if src.reaction is not None else [0] * 6
    rhs = ca.vertcat(*reaction, *([0] * len(coords)))
    q_static = ca.vertcat(0, ca.solve(K_rest, rhs))
    static_state = ca.Function("static_state", [p, load_sym], [q_static], ["p", "load"],
                               ["q"])
    free = src.free_loads(x, theta, p) if src.free_loads is not None else None
    states = block_signals(coords) + ms.signals()
    out_signals = (mount_output_signals([m.name for m in mts])[0] + src.signals
                   + mount_point_signals([m.name for m in mts]) + rec.signals
                   + acceleration_signals(coords))
    assert [s.column for s in out_signals] == names
    vectors = (mount_output_signals([m.name for m in mts])[1] + src.vectors + rec.vectors)
    state_names = (*BODY_NAMES, *(c.name for c in coords), "theta_dot",
                   *(f"{n}_dot" for n in BODY_NAMES[1:]), *(f"{c.name}_dot" for c in coords),
                   *ms.names())
    scale = np.concatenate([STATE_SCALE[:N_BODY], [c.scale for c in coords],
                            STATE_SCALE[N_BODY:], [c.scale * 100 for c in coords]])
    if ms.n:
        scale = np.concatenate([scale, ms.scale()])
    return SpatialEngineModel(
        engine=engine, param_keys=keys, p0=parameter_values(engine, keys),
        dynamics=dynamics, outputs=outputs, energy=energy, output_names=names,
        state_names=state_names, n_internal=ms.n, held=held, free_loads=free,
        mount_names=tuple(m.name for m in mts),
        cylinder_names=tuple(getattr(src, "cylinder_names", ())),
        coordinate_labels=("x", "y", "z", "rx", "ry", "rz", *(c.label for c in coords)),
        signals=states + out_signals, vectors=vectors, static_state=static_state,
        state_scale=scale, drive=src.drive,
        roles={"fore_aft": "block_x_m", "lateral": "block_y_m", "bounce": "block_z_m",
               "roll": "block_rx_rad", "pitch": "block_ry_rad", "yaw": "block_rz_rad",
               "force": "transmitted_force_z_N"},
        jit=bool(jit))


def _deflection(m, q, attachment):
    """Global deflection of mount ``m``: its powertrain point's linearised displacement
    less that of the receiver point it sits on."""
    d = mounts.deflection(m, q[1:4], q[4:7])
    far = attachment(m.name) if attachment is not None else None
    return d if far is None else d - far


def _held(x, p, theta, M, V, D, n_q: int) -> tuple[ca.Function, ca.SX]:
    """``held(theta, p) -> (M, C, K)`` of the coordinates after theta at rest, source
    held."""
    q, qd = x[:n_q], x[n_q:]
    rest = ca.vertcat(theta, ca.DM.zeros(2 * n_q - 1))
    Mb = ca.substitute(M[1:, 1:], x, rest)
    Kb = ca.substitute(ca.hessian(V, q[1:])[0], x, rest)
    Cb = ca.substitute(ca.hessian(D, qd[1:])[0], x, rest)
    held = ca.Function("held", [theta, p], [Mb, Cb, Kb], ["theta", "p"], ["M", "C", "K"])
    return held, Kb


def build_held(engine: Engine) -> tuple[ca.Function, np.ndarray]:
    """Only ``held(theta, p) -> (M, C, K)`` (and the engine's p0): the modes and static
    cases without the cost of the full model (no closing loop, no outputs)."""
    keys = parameter_keys(engine)
    n_q = N_BODY + len(_receiver(engine))
    x, p, qdd = ca.SX.sym("x", 2 * n_q), ca.SX.sym("p", len(keys)), ca.SX.sym("qdd", n_q)
    P = dict(zip(keys, ca.vertsplit(p), strict=True))
    mech = _mechanism(engine, P, x[:n_q], x[n_q:], qdd, ca.SX.zeros(2))
    V = mech.V + _static_potential(spatial_states(engine), mech.mts, P, x[:n_q],
                                   mech.rec.attachment)
    held, _ = _held(x, p, ca.SX.sym("theta"), mech.M, V, mech.D, n_q)
    return held, parameter_values(engine, keys)


def _mount_state_terms(ms: MountStates, mts, P, s, q, qd, attachment=None
                       ) -> tuple[dict, list, ca.SX]:
    """``({mount: global force of its internal states on the block}, s', stored
    energy)`` of the mount directions with internal states (:mod:`..mount_states`)."""
    by_name = {m.name: m for m in mts}
    forces, s_dot, energy = {}, [], 0
    for d in ms.directions:
        name, axis = d.label.rsplit("_", 1)
        m = by_name[name]
        i = "uvw".index(axis)
        defl_g = _deflection(m, q, attachment)
        defl = mounts.local(m, defl_g)[i]
        rate = mounts.local(m, ca.jtimes(defl_g, q, qd) if attachment is not None else
                            mounts.deflection(m, qd[1:4], qd[4:7]))[i]
        f, rhs, e = direction_terms(ms, d, P, s, defl, rate)
        F = mounts.mount_axes(m)[:, i] * f
        forces[name] = forces[name] + F if name in forces else F
        s_dot += rhs
        energy += e
    return forces, s_dot, energy


def _static_potential(ms: MountStates, mts, P, q, attachment=None) -> ca.SX:
    """``sum 1/2 (K(0) - k) d^2`` over the mount directions whose internal states carry
    static load (hydraulic): added to the mounts' potential for the held-crank
    stiffness and the static position, not to the dynamics."""
    if not ms.n:
        return 0
    by_name = {m.name: m for m in mts}
    extra = static_extra(ms, P)
    V = 0
    for d in ms.directions:
        name, axis = d.label.rsplit("_", 1)
        m = by_name[name]
        defl = mounts.local(m, _deflection(m, q, attachment))["uvw".index(axis)]
        V += 0.5 * extra[d.label] * defl**2
    return V


def _mount_outputs(mts, q, qd, extra_forces: dict, attachment=None) -> dict:
    """Mount forces on the powertrain (global and local), their sum and moment about
    the origin (docs/model.md section 13.6)."""
    t, rho, t_dot, rho_dot = q[1:4], q[4:7], qd[1:4], qd[4:7]
    out: dict = {}
    F_tot, M_tot = ca.DM.zeros(3), ca.DM.zeros(3)
    for m in mts:
        far = attachment(m.name) if attachment is not None else None
        F = mounts.force(m, t, rho, t_dot, rho_dot, far, _rate(far, q, qd))
        if extra_forces and m.name in extra_forces:
            F = F + extra_forces[m.name]
        F_loc = mounts.local(m, F)
        F_tot += F
        M_tot += cross(ca.vertcat(*m.point), F)
        for i, a in enumerate("xyz"):
            out[f"mount_{m.name}_force_{a}_N"] = F[i]
        for i, a in enumerate("uvw"):
            out[f"mount_{m.name}_force_{a}_N"] = F_loc[i]
    for i, a in enumerate("xyz"):
        out[f"transmitted_force_{a}_N"] = F_tot[i]
    for i, a in enumerate("xyz"):
        out[f"transmitted_moment_{a}_Nm"] = M_tot[i]
    return out


def _mount_points(mts, q) -> dict:
    """Displacement of every mount's powertrain point (m, global, linearised)."""
    out = {}
    for m in mts:
        d = mounts.deflection(m, q[1:4], q[4:7])
        for i, a in enumerate("xyz"):
            out[f"point_mount_{m.name}_{a}_m"] = d[i]
    return out
