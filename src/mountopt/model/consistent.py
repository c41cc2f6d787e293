"""The ``consistent`` formulation: Lagrange's equations of the same mechanism.

Generalised coordinates ``q = (theta, phi, y)``: crank angle relative to the block,
block roll (counter-clockwise, same sense as the crank), bounce of the crank centre
(up). Kinetic energy of block, crank, pistons (point masses ``m_p`` at the gudgeon
pins), conrod rotation (``I_B``) and counterweights (point masses) is written exactly.
Table 2 is read as the paper states it, in both formulations: ``masses.block_mass``
(m_e) is the whole engine body except the pistons and ``masses.crank_flywheel_inertia``
(I_CR) the crankshaft with its counterweights and the flywheel, so the counterweights
are part of both and the block and crank here carry the rest, ``m_e - n m_u`` and
``I_CR - n m_u R_u^2`` (docs/model.md, section 5.1);
mounts enter through their potential and Rayleigh dissipation; gas, friction, load and
start-up act through their virtual work. Nothing is linearised except the mounts'
small-angle displacement ``y +/- (D/2) phi``, so with friction, damping, gas and load
off the total energy is conserved. With ``model.lateral`` ``q`` has a fourth entry,
the block's lateral translation ``x`` (+right): the crank centre is at ``(x, y)``, and
the mounts' lateral springs and dampers enter like the vertical ones. See docs/model.md.
"""

from __future__ import annotations

import casadi as ca

from mountopt.model.counterweights import counterweight_position
from mountopt.model.cylinders import Cylinder
from mountopt.model.friction import piston_friction
from mountopt.model.mounts import (
    lateral_mount_forces,
    lateral_mount_potential,
    mount_displacements,
    mount_forces,
    mount_moment,
    mount_potential,
)
from mountopt.model.params import Params


def _rot(phi, v):
    c, s = ca.cos(phi), ca.sin(phi)
    return ca.vertcat(c * v[0] - s * v[1], s * v[0] + c * v[1])


def equations(q: ca.SX, qd: ca.SX, qdd: ca.SX, side_guess: list, cyls: list[Cylinder],
              P: Params, load: ca.SX, startup: ca.SX, mount_extra: tuple | None = None
              ) -> tuple[ca.SX, list, dict]:
    """Residual ``M(q) qdd + h(q, qd) - Q`` (affine in qdd for a fixed side-force guess).

    Returns ``(residual, side_forces(qdd), internals)``; ``side_guess`` sets the skirt
    friction, the returned side forces are the liner's normal forces on the pistons
    (N, +u) implied by ``qdd``. ``mount_extra``: the forces (N, up, on the block) the
    mount models' internal states add to F_A, F_B, a generalised force (None:
    Kelvin-Voigt mounts, :mod:`.mount_states`).
    """
    phi, y = q[1], q[2]
    lateral = q.numel() == 4
    l = P["geometry.conrod_length"]
    m_p, I_B = P["masses.reciprocating"], P["masses.conrod_inertia"]
    m_u = P["counterweights.mass"]
    eps = P["model.friction_smoothing"]
    crank_centre = ca.vertcat(q[3] if lateral else 0, y)

    def vel(r):
        return ca.jtimes(r, q, qd)

    def acc(r):
        v = vel(r)
        return ca.jtimes(v, q, qd) + ca.jacobian(r, q) @ qdd

    R_u = P["counterweights.radius"]
    n = len(cyls)
    # m_e and I_CR include the counterweights (Table 2), which are bodies of their own
    # here: block and crank carry the rest.
    T = (0.5 * (P["masses.block_mass"] - n * m_u) * ca.sumsqr(qd[2:])
         + 0.5 * P["masses.block_roll_inertia"] * qd[1] ** 2
         + 0.5 * (P["masses.crank_flywheel_inertia"] - n * m_u * R_u**2)
         * (qd[0] + qd[1]) ** 2)
    pistons, weights = [], []
    for c in cyls:
        r_p = crank_centre + _rot(phi, ca.vertcat(0, c.s))
        r_u = crank_centre + _rot(phi, counterweight_position(
            c.theta, R_u, P["counterweights.angle"]))
        pistons.append(r_p)
        weights.append(r_u)
        rod_rate = qd[1] - c.beta_dot
        T += 0.5 * m_p * ca.sumsqr(vel(r_p)) + 0.5 * I_B * rod_rate**2
        T += 0.5 * m_u * ca.sumsqr(vel(r_u))

    D = P["mounts.spacing"]
    k_a, k_b = P["mounts.k"], P["mounts.k_b"]
    V = mount_potential(y, phi, D, k_a, k_b)
    f_a, f_b = mount_forces(y, phi, qd[2], qd[1], D, k_a, P["mounts.c"], k_b,
                            P["mounts.c_b"])
    # Damping part of the mount forces as a generalised force (springs are in V).
    y_a, y_b = mount_displacements(y, phi, D)
    damp_a, damp_b = f_a + k_a * y_a, f_b + k_b * y_b
    if mount_extra is not None:  # not conservative on q alone: a generalised force
        damp_a, damp_b = damp_a + mount_extra[0], damp_b + mount_extra[1]
        f_a, f_b = f_a + mount_extra[0], f_b + mount_extra[1]
    Q = ca.vertcat(0, mount_moment(damp_a, damp_b, D), damp_a + damp_b)
    extra = {}
    if lateral:
        h = P["mounts.height"]
        kx_a, kx_b = P["mounts.k_lateral"], P["mounts.k_lateral_b"]
        V += lateral_mount_potential(q[3], phi, h, kx_a, kx_b)
        fx_a, fx_b = lateral_mount_forces(q[3], phi, qd[3], qd[1], h, kx_a,
                                          P["mounts.c_lateral"], kx_b, P["mounts.c_lateral_b"])
        damp_x = fx_a + fx_b + (kx_a + kx_b) * (q[3] - h * phi)
        Q = ca.vertcat(Q, damp_x)
        Q[1] += -h * damp_x
        # Mass that moves rigidly with the block sideways: body (counterweights
        # included) and pistons.
        extra = {"mount_a_lateral_force": fx_a, "mount_b_lateral_force": fx_b,
                 "lateral_mass": P["masses.block_mass"] + n * m_p}

    frictions = []
    for c, n_guess in zip(cyls, side_guess, strict=True):
        f = piston_friction(c.s_dot, n_guess, P["friction.piston_hydrodynamic"],
                            P["friction.ring_dry_force"],
                            P["friction.piston_dry_coefficient"], eps)
        frictions.append(f)
        rel = qd[0] + c.beta_dot  # crank relative to conrod
        Q[0] += (f - c.gas_force) * c.ds - P["friction.big_end_bearing"] * rel * (
            1 + c.dbeta)
    Q[0] += -P["friction.main_bearings"] * qd[0] + startup - load
    Q[1] += -load  # the load acts on the crank's absolute rotation theta + phi

    p_mom = ca.gradient(T, qd)
    residual = (ca.jacobian(p_mom, qd) @ qdd + ca.jtimes(p_mom, q, qd)
                - ca.gradient(T, q) + ca.gradient(V, q) - Q)

    # Side force: piston point mass on the liner with a massless conrod carrying
    # I_B, resolved in the block axes e_u, e_v (docs/model.md, "side force").
    e_u = ca.vertcat(ca.cos(phi), ca.sin(phi))
    e_v = ca.vertcat(-ca.sin(phi), ca.cos(phi))
    sides = []
    for c, r_p, f in zip(cyls, pistons, frictions, strict=True):
        a_p = acc(r_p)
        rod_acc = qdd[1] - c.beta_ddot
        # Rod moment balance: big-end friction acts on the rod, +C_km (crank - rod).
        f_perp = (P["friction.big_end_bearing"] * (qd[0] + c.beta_dot) - I_B * rod_acc) / l
        f_rod = (m_p * ca.dot(a_p, e_v) + c.gas_force - f - f_perp * ca.sin(c.beta)
                 ) / ca.cos(c.beta)
        sides.append(m_p * ca.dot(a_p, e_u) - f_rod * ca.sin(c.beta)
                     + f_perp * ca.cos(c.beta))

    power = P["friction.main_bearings"] * qd[0] ** 2
    for c, f in zip(cyls, frictions, strict=True):
        power += -f * c.s_dot + P["friction.big_end_bearing"] * (qd[0] + c.beta_dot) ** 2
    internals = {
        "mount_a_force": f_a, "mount_b_force": f_b, "piston_frictions": frictions,
        "friction_power": power, "kinetic_energy": T, "potential_energy": V, **extra,
    }
    return residual, sides, internals
