"""Assemble the spatial model: seven degrees of freedom by Lagrange's equations.

``q = (theta, block_x, block_y, block_z, block_rx, block_ry, block_rz)``: the crank
angle relative to the block (exact, unbounded), the translation of the engine-frame
origin (m) and the block's attitude ``Rz(rz) Ry(ry) Rx(rx)`` (rad; small in use,
written exactly in the kinetic energy). ``x = (q, q')``, ``u = (load_torque,
startup_moment)`` (N m), ``p`` every numeric engine value (engine keys). The kinetic
energy of the powertrain and of every crank-train body is exact; the mounts' potential
and dissipation use the linearised displacement ``t + rho x r``; gas, friction,
starter and load enter by their virtual work. With gas, friction, damping and load off
the total energy T + V is conserved exactly (tests/test_spatial_energy.py).
docs/model.md section 13 writes it out.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...engine import Engine
from ..gas import GasTable
from ..mount_states import MountStates, direction_terms, spatial_states, static_extra
from ..params import parameter_keys, parameter_values
from ..system import EngineModel, function_options
from . import crank_train, inertia, layout, mounts, powertrain
from .frame import body_angular_velocity, cross, cylinder_axes, rotation
from .signals import STATE_COLUMNS, spatial_signals

N_Q = 7
STATE_NAMES = ("theta", "block_x", "block_y", "block_z", "block_rx", "block_ry",
               "block_rz", "theta_dot", "block_x_dot", "block_y_dot", "block_z_dot",
               "block_rx_dot", "block_ry_dot", "block_rz_dot")
#: Typical magnitude of each state (solver scaling): mm, mrad, 300 rad/s, ...
STATE_SCALE = np.array([1.0, 1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3,
                        300.0, 0.01, 0.01, 0.01, 0.1, 0.1, 0.1])


@dataclass
class SpatialEngineModel(EngineModel):
    """An :class:`EngineModel` with the spatial model's extra Functions.

    ``held(theta, p) -> (M, C, K)``: 6 x 6 mass, damping and stiffness matrices of the
    block coordinates about rest with the crank held at ``theta`` (relative to the
    block), in (x, y, z, rx, ry, rz) of the frame origin. ``free_loads(theta,
    theta_dot, p) -> (F, M)``: the crank train's force (N) and moment about the origin
    (N m) on the block held still, the crank turning at constant speed.
    """

    free_loads: ca.Function | None = None
    mount_names: tuple[str, ...] = ()
    cylinder_names: tuple[str, ...] = ()

    def static_guess(self, p: np.ndarray, load_torque: float) -> np.ndarray:
        """Static equilibrium q (theta entry 0) under the load torque's reaction
        (``static_state`` as numbers)."""
        return np.array(self.static_state(p, load_torque), float).ravel()


def build_spatial_model(engine: Engine, jit: bool = False) -> SpatialEngineModel:
    """Build the CasADi model of a ``model.dof = "spatial"`` engine (see module doc)."""
    fopts = function_options(jit)
    keys = parameter_keys(engine)
    ms = spatial_states(engine)
    x = ca.SX.sym("x", 2 * N_Q + ms.n)
    p = ca.SX.sym("p", len(keys))
    u = ca.SX.sym("u", 2)
    P = dict(zip(keys, ca.vertsplit(p), strict=True))
    q, qd = x[:N_Q], x[N_Q:2 * N_Q]
    qdd = ca.SX.sym("qdd", N_Q)
    load, startup = u[0], u[1]

    specs, mts, w_b, ct, T, V, D, M, h = _mechanism(engine, P, q, qd, qdd)
    w_x = w_b[0]

    # Generalised forces: dampers (Rayleigh), internal crank-train forces on theta,
    # starter on theta (block reaction implicit: relative coordinate), the load on the
    # crank's absolute rate w_x + theta'.
    Q = -ca.gradient(D, qd)
    extra_forces, s_dot, s_energy = {}, [], 0
    if ms.n:  # mount models with internal states (issue 15): generalised forces
        extra_forces, s_dot, s_energy = _mount_state_terms(ms, mts, P, x[2 * N_Q:], q, qd)
        for m in mts:
            if m.name in extra_forces:
                J = ca.jacobian(mounts.deflection(m, q[1:4], q[4:7]), q)
                Q += J.T @ extra_forces[m.name]
    Q[0] += crank_train.internal_forces(ct, qd, P) + startup
    Q += -load * ca.gradient(w_x + qd[0], qd)
    bias = h + ca.gradient(V, q) - Q
    # The piston friction enters only Q_theta = sum f_i ds_i: one factorisation of M
    # serves every sweep of the side-force loop.
    e_theta = ca.DM.zeros(N_Q)
    e_theta[0] = 1
    # M is symmetric positive definite: LDL^T (a third of the QR's instructions).
    D_, LT, perm = ca.ldl(M)
    sol = ca.ldl_solve(ca.horzcat(-bias, e_theta), D_, LT, perm)
    a0, g = sol[:, 0], sol[:, 1]

    def accelerations(frictions):
        return a0 + g * sum(f * c.ds for f, c in zip(frictions, ct.cyls, strict=True))

    # Side forces as functions of (qdd, friction); the loop substitutes both.
    f_sym = ca.SX.sym("f", len(specs))
    rod_base = crank_train.time_derivative(w_x, q, qd, qdd)
    side_expr = []
    for i, (c, s) in enumerate(zip(ct.cyls, specs, strict=True)):
        a_p = ct.pistons[i].acceleration(qdd)
        side_expr.append(crank_train.side_force(
            c, s, a_p, ct.axes[i], rod_base - c.beta_ddot, f_sym[i],
            P["friction.big_end_bearing"], qd[0] + c.beta_dot))
    side_expr = ca.vertcat(*side_expr)

    def sweep(sides):
        fr = crank_train.piston_frictions(ct, sides, P)
        acc = accelerations(fr)
        nxt = ca.substitute(side_expr, ca.vertcat(qdd, f_sym), ca.vertcat(acc, *fr))
        return acc, fr, ca.vertsplit(nxt)

    # Fixed-point sweeps from zero side force, as the planar model (docs/model.md 5.4).
    sides = [ca.SX(0)] * len(specs)
    acc, frictions, nxt = sweep(sides)
    for _ in range(engine.model.side_force_iterations):
        sides = nxt
        acc, frictions, nxt = sweep(sides)

    def at(e):
        return ca.substitute(e, qdd, acc)

    out = _outputs(engine, P, ct, specs, mts, q, qd, qdd, w_b, load, sides, frictions,
                   extra_forces)
    names = list(out)
    y = at(ca.vertcat(*out.values()))
    y = ca.vertcat(y, acc)
    names += ["theta_ddot", "block_x_ddot", "block_y_ddot", "block_z_ddot",
              "block_rx_ddot", "block_ry_ddot", "block_rz_ddot"]
    xdot = ca.vertcat(qd, acc, *s_dot)
    dynamics = ca.Function("dynamics", [x, p, u], [xdot], ["x", "p", "u"], ["xdot"], fopts)
    outputs = ca.Function("outputs", [x, p, u], [y], ["x", "p", "u"], ["y"], fopts)
    energy = ca.Function("energy", [x, p], [T + V + s_energy if ms.n else T + V],
                         ["x", "p"], ["E"])

    # Held crank, block at rest: linear matrices and the free loads.
    theta = ca.SX.sym("theta")
    held, Kb = _held(x[:2 * N_Q], p, theta, M, V + _static_potential(ms, mts, P, q), D)
    # Static position under the load's reaction: the mounts carry -M_Q about the crank
    # axis, K q_b = (0, 0, 0, -M_Q, 0, 0) (K does not depend on the state).
    load_sym = ca.SX.sym("load")
    K_rest = ca.substitute(Kb, theta, 0)
    q_static = ca.vertcat(0, ca.solve(K_rest, ca.vertcat(0, 0, 0, -load_sym, 0, 0)))
    static_state = ca.Function("static_state", [p, load_sym], [q_static], ["p", "load"],
                               ["q"])
    omega = ca.SX.sym("omega")
    spin = ca.vertcat(theta, ca.DM.zeros(N_Q - 1), omega, ca.DM.zeros(N_Q - 1 + ms.n))
    Fd, Md = crank_train.free_loads(ct, q, qd, qdd, w_b, 0)
    F0 = ca.substitute(ca.substitute(Fd, qdd, ca.DM.zeros(N_Q)), x, spin)
    M0 = ca.substitute(ca.substitute(Md, qdd, ca.DM.zeros(N_Q)), x, spin)
    free = ca.Function("free_loads", [theta, omega, p], [F0, M0],
                       ["theta", "theta_dot", "p"], ["F", "M"])
    states, output_signals, vectors = spatial_signals(
        [m.name for m in mts], [s.name for s in specs])
    assert [s.column for s in output_signals] == names
    assert [s.column for s in states] == [STATE_COLUMNS[n] for n in STATE_NAMES[1:]]
    states = states + ms.signals()
    return SpatialEngineModel(
        engine=engine, param_keys=keys, p0=parameter_values(engine, keys),
        dynamics=dynamics, outputs=outputs, energy=energy, output_names=names,
        state_names=(*STATE_NAMES, *ms.names()), n_internal=ms.n, held=held,
        free_loads=free,
        mount_names=tuple(m.name for m in mts), cylinder_names=tuple(s.name for s in specs),
        signals=states + output_signals, vectors=vectors, static_state=static_state,
        state_scale=np.concatenate([STATE_SCALE, ms.scale()]) if ms.n else STATE_SCALE.copy(),
        roles={"fore_aft": "block_x_m", "lateral": "block_y_m", "bounce": "block_z_m",
               "roll": "block_rx_rad", "pitch": "block_ry_rad", "yaw": "block_rz_rad",
               "force": "transmitted_force_z_N"},
        jit=bool(jit))


def _mechanism(engine: Engine, P: dict, q, qd, qdd) -> tuple:
    """Bodies, energies and the inertia terms ``M q'' + h`` (see build_spatial_model)."""
    t, rho, t_dot, rho_dot = q[1:4], q[4:7], qd[1:4], qd[4:7]
    specs = layout.cylinders(engine, P)
    mts = layout.mounts(engine, P)
    w_b = body_angular_velocity(rho, rho_dot)
    weights = layout.counterweights(engine, P, specs)
    ct = crank_train.build(q, qd, qdd, w_b[0], specs, weights,
                           layout.balance_shafts(engine, P), P, GasTable.from_engine(engine))
    # Table 2's reading (powertrain.py): the described powertrain and I_CR include the
    # counterweights, which are moving bodies of their own here.
    block = powertrain.body(P, [(cw.mass, cw.x) for cw in weights])
    T = powertrain.kinetic_energy(q, qd, block) + crank_train.kinetic_energy(ct, q, qd)
    V = sum(mounts.potential(m, t, rho) for m in mts)
    D = sum(mounts.dissipation(m, t_dot, rho_dot) for m in mts)
    # d/dt dT/dq' - dT/dq = M q'' + h, body by body (inertia.py; checked against the
    # derivatives of T in tests/test_spatial_energy.py).
    M, h = inertia.generalised_inertia([powertrain.centre_point(q, qd, block), *ct.points],
                                       ct.spins, w_b, block.inertia, q, qd)
    return specs, mts, w_b, ct, T, V, D, M, h


def _held(x, p, theta, M, V, D) -> tuple[ca.Function, ca.SX]:
    """``held(theta, p) -> (M, C, K)`` of the block coordinates at rest, crank held."""
    q, qd = x[:N_Q], x[N_Q:]
    rest = ca.vertcat(theta, ca.DM.zeros(2 * N_Q - 1))
    Mb = ca.substitute(M[1:, 1:], x, rest)
    Kb = ca.substitute(ca.hessian(V, q[1:])[0], x, rest)
    Cb = ca.substitute(ca.hessian(D, qd[1:])[0], x, rest)
    held = ca.Function("held", [theta, p], [Mb, Cb, Kb], ["theta", "p"], ["M", "C", "K"])
    return held, Kb


def build_held(engine: Engine) -> tuple[ca.Function, np.ndarray]:
    """Only ``held(theta, p) -> (M, C, K)`` (and the engine's p0): the modes and static
    cases without the cost of the full model (no side-force loop, no outputs)."""
    keys = parameter_keys(engine)
    x, p, qdd = ca.SX.sym("x", 2 * N_Q), ca.SX.sym("p", len(keys)), ca.SX.sym("qdd", N_Q)
    P = dict(zip(keys, ca.vertsplit(p), strict=True))
    specs, mts, *_, V, D, M, _h = _mechanism(engine, P, x[:N_Q], x[N_Q:], qdd)
    V = V + _static_potential(spatial_states(engine), mts, P, x[:N_Q])
    held, _ = _held(x, p, ca.SX.sym("theta"), M, V, D)
    return held, parameter_values(engine, keys)


def _mount_state_terms(ms: MountStates, mts, P, s, q, qd) -> tuple[dict, list, ca.SX]:
    """``({mount: global force of its internal states on the block}, s', stored
    energy)`` of the mount directions with internal states (:mod:`..mount_states`)."""
    by_name = {m.name: m for m in mts}
    forces, s_dot, energy = {}, [], 0
    for d in ms.directions:
        name, axis = d.label.rsplit("_", 1)
        m = by_name[name]
        i = "uvw".index(axis)
        defl = mounts.local(m, mounts.deflection(m, q[1:4], q[4:7]))[i]
        rate = mounts.local(m, mounts.deflection(m, qd[1:4], qd[4:7]))[i]
        f, rhs, e = direction_terms(ms, d, P, s, defl, rate)
        F = mounts.mount_axes(m)[:, i] * f
        forces[name] = forces[name] + F if name in forces else F
        s_dot += rhs
        energy += e
    return forces, s_dot, energy


def _static_potential(ms: MountStates, mts, P, q) -> ca.SX:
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
        defl = mounts.local(m, mounts.deflection(m, q[1:4], q[4:7]))["uvw".index(axis)]
        V += 0.5 * extra[d.label] * defl**2
    return V


def _outputs(engine, P, ct, specs, mts, q, qd, qdd, w_b, load, sides, frictions,
             extra_forces: dict | None = None) -> dict:
    """Model outputs (name -> expression, may contain qdd); docs/model.md section 13.6.
    ``extra_forces``: the mount models' internal-state forces by mount (global)."""
    t, rho, t_dot, rho_dot = q[1:4], q[4:7], qd[1:4], qd[4:7]
    out: dict = {}
    F_tot, M_tot = ca.DM.zeros(3), ca.DM.zeros(3)
    for m in mts:
        F = mounts.force(m, t, rho, t_dot, rho_dot)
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
    Fd, Md = crank_train.free_loads(ct, q, qd, qdd, w_b, load)
    for i, a in enumerate("xyz"):
        out[f"free_force_{a}_N"] = Fd[i]
    for i, a in enumerate("xyz"):
        out[f"free_moment_{a}_Nm"] = Md[i]
    out["crank_inertia_torque_Nm"] = P["masses.crank_flywheel_inertia"] * (
        crank_train.time_derivative(w_b[0] + qd[0], q, qd, qdd))
    out["gas_torque_Nm"] = sum(-c.gas_force * c.ds for c in ct.cyls)
    for s, n, f in zip(specs, sides, frictions, strict=True):
        out[f"side_force_{s.name}_N"] = n
        out[f"piston_friction_{s.name}_N"] = f
    power = P["friction.main_bearings"] * qd[0] ** 2
    for c, f in zip(ct.cyls, frictions, strict=True):
        power += -f * c.s_dot + P["friction.big_end_bearing"] * (qd[0] + c.beta_dot) ** 2
    out["friction_power_W"] = power
    A = rotation(rho[0], rho[1], rho[2])
    h = P["geometry.cylinder_top_height"]
    for s in specs:
        # Exact rigid-body displacement of the cylinder top (at rest x e_x + h e_v).
        r0 = ca.vertcat(s.x, 0, 0) + h * cylinder_axes(s.bank)[1]
        d = t + A @ r0 - r0
        for i, a in enumerate("xyz"):
            out[f"point_top_{s.name}_{a}_m"] = d[i]
    for m in mts:
        d = mounts.deflection(m, t, rho)
        for i, a in enumerate("xyz"):
            out[f"point_mount_{m.name}_{a}_m"] = d[i]
    return out
