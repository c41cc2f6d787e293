"""The ``paper`` formulation: Karabulut (2012) eqs (5)-(23), simplifications kept.

Reconstructed in mountopt's sign conventions (docs/model.md): bounce ``y`` up,
roll ``phi`` counter-clockwise (the sense of crank rotation), crank angle ``theta``
relative to the block. What the paper does, and this function keeps:

* piston side force and conrod force from the piston's force balance in the fixed
  axes (eqs 5-6, 9-10): horizontal inertia and viscous terms neglected, vertical
  inertia ``m_p d2y/dt2`` kept;
* crank equation (19) with ``I_CR`` times the crank's *absolute* acceleration
  ``theta'' + phi''`` (the extraction's ``u=  u`` is ``theta'' = -phi'' + ...``) and the
  conrod angular inertia as the tangential pin force ``F_beta = I_B beta''/l`` (15-16);
* big-end friction moments (17)-(18) with the gudgeon-pin height as moment arm;
* block roll (20) with ``I_C`` only, driven by side-force moments, bearing-friction
  reactions and the starter reaction;
* bounce (23) with ``m_e``: conrod forces, gas and crankcase forces on the head,
  piston friction reactions, counterweight centrifugal forces ``m_u R_u theta'^2``
  (the paper's omega read as the crank's speed relative to the block).

The two garbled terms can be read either way; ``crank_inertia`` and
``counterweight_speed`` select the other reading, for the comparison against the
paper's numbers in docs/validation.md ("Reading eqs 19 and 23",
studies/karabulut2012/readings.py). The defaults are the model's readings.

With ``model.lateral`` (not in the paper) ``q`` has a fourth entry, the block's
lateral translation ``x``, written in the same spirit (docs/model.md, section 12):
``(m_e + n m_p) x'' = sum of the counterweights' horizontal centrifugal forces +
F_Ax + F_Bx`` (the pistons ride with the block sideways; their liner reaction's roll
moment is neglected like the paper's other horizontal piston inertia), and the
lateral mount forces add ``-h (F_Ax + F_Bx)`` to the roll moment.
"""

from __future__ import annotations

import casadi as ca

from mountopt.model.counterweights import counterweight_lateral_force, counterweight_vertical_force
from mountopt.model.cylinders import Cylinder
from mountopt.model.friction import piston_friction
from mountopt.model.mounts import lateral_mount_forces, mount_forces, mount_moment
from mountopt.model.params import Params

#: Readings of eq (19)'s inertia term: I_CR times theta'' + phi'' or theta''.
CRANK_INERTIA = ("absolute", "relative")
#: Readings of eq (23)'s counterweight speed omega: theta' or theta' + phi'.
COUNTERWEIGHT_SPEED = ("relative", "absolute")


def equations(q: ca.SX, qd: ca.SX, qdd: ca.SX, side_guess: list, cyls: list[Cylinder],
              P: Params, load: ca.SX, startup: ca.SX, *, crank_inertia: str = "absolute",
              counterweight_speed: str = "relative", mount_extra: tuple | None = None
              ) -> tuple[ca.SX, list, dict]:
    """Residual of eqs (19), (20), (23) (and the lateral equation when ``q`` has four
    entries), affine in qdd for a fixed side-force guess.

    ``crank_inertia`` (:data:`CRANK_INERTIA`) and ``counterweight_speed``
    (:data:`COUNTERWEIGHT_SPEED`) choose the reading of the two terms the extraction
    garbled; the defaults are the model's (docs/validation.md). ``mount_extra``: the
    forces (N, up, on the block) that the mount models' internal states add to F_A, F_B
    (:mod:`.mount_states`; None: Kelvin-Voigt mounts). Returns
    ``(residual, side_forces(qdd), internals)`` like the consistent formulation.
    """
    if crank_inertia not in CRANK_INERTIA:
        raise ValueError(f"crank_inertia = {crank_inertia!r}: must be one of {CRANK_INERTIA}")
    if counterweight_speed not in COUNTERWEIGHT_SPEED:
        raise ValueError(f"counterweight_speed = {counterweight_speed!r}: must be one of "
                         f"{COUNTERWEIGHT_SPEED}")
    crank_acc = qdd[0] + qdd[1] if crank_inertia == "absolute" else qdd[0]
    cw_speed = qd[0] + qd[1] if counterweight_speed == "absolute" else qd[0]
    phi, y = q[1], q[2]
    R, l = P["geometry.crank_radius"], P["geometry.conrod_length"]
    m_p, I_B = P["masses.reciprocating"], P["masses.conrod_inertia"]
    C_P, eps = P["friction.piston_hydrodynamic"], P["model.friction_smoothing"]
    C_m, C_km = P["friction.main_bearings"], P["friction.big_end_bearing"]

    crank_rhs = startup - load - C_m * qd[0]
    roll_rhs = C_m * qd[0] - startup
    bounce_rhs = 0
    sides, frictions, big_end = [], [], []
    for c, n_guess in zip(cyls, side_guess, strict=True):
        # Piston vertical absolute acceleration from the kinematics (eq 1).
        y_p = y + c.s * ca.cos(phi)
        v_p = ca.jtimes(y_p, q, qd)
        a_p = ca.jtimes(v_p, q, qd) + ca.jacobian(y_p, q) @ qdd
        f = piston_friction(c.s_dot, n_guess, C_P, P["friction.ring_dry_force"],
                            P["friction.piston_dry_coefficient"], eps)
        dry = f + C_P * c.s_dot  # dry part of the friction (axial, +up)
        axial = -c.gas_force + dry  # non-viscous axial force on the piston
        # Eqs (9)-(10) solved together: X balance without inertia and viscous terms,
        # Y balance with the piston's vertical inertia.
        H = m_p * a_p - (axial - C_P * c.s_dot) * ca.cos(phi)
        b_rel = c.beta - phi
        side = (axial * ca.sin(phi) * ca.cos(b_rel) - H * ca.sin(b_rel)) / ca.cos(c.beta)
        rod = (H * ca.cos(phi) - axial * ca.sin(phi) ** 2) / ca.cos(c.beta)
        M_n = C_km / l * (qd[0] + c.beta_dot) * c.s  # eqs (17)-(18)
        crank_rhs += (rod * R * ca.sin(c.theta + c.beta)
                      - R / l * ca.cos(c.theta + c.beta) * I_B * c.beta_ddot - M_n)
        roll_rhs += side * c.s + M_n
        bounce_rhs += (-rod * ca.cos(b_rel) + c.gas_force * ca.cos(phi)
                       - f * ca.cos(phi)
                       + counterweight_vertical_force(
                           c.theta + phi, P["counterweights.mass"],
                           P["counterweights.radius"], P["counterweights.angle"], cw_speed))
        sides.append(side)
        frictions.append(f)
        big_end.append(M_n)
    f_a, f_b = mount_forces(y, phi, qd[2], qd[1], P["mounts.spacing"], P["mounts.k"],
                            P["mounts.c"], P["mounts.k_b"], P["mounts.c_b"])
    if mount_extra is not None:
        f_a, f_b = f_a + mount_extra[0], f_b + mount_extra[1]
    roll_rhs += mount_moment(f_a, f_b, P["mounts.spacing"])
    bounce_rhs += f_a + f_b
    lateral = {}
    if q.numel() == 4:
        fx_a, fx_b = lateral_mount_forces(
            q[3], phi, qd[3], qd[1], P["mounts.height"], P["mounts.k_lateral"],
            P["mounts.c_lateral"], P["mounts.k_lateral_b"], P["mounts.c_lateral_b"])
        roll_rhs += -P["mounts.height"] * (fx_a + fx_b)
        free = sum(counterweight_lateral_force(
            c.theta + phi, P["counterweights.mass"], P["counterweights.radius"],
            P["counterweights.angle"], cw_speed) for c in cyls)
        m_lat = P["masses.block_mass"] + len(cyls) * m_p
        lateral = {"mount_a_lateral_force": fx_a, "mount_b_lateral_force": fx_b,
                   "lateral_mass": m_lat}
    residual = ca.vertcat(
        P["masses.crank_flywheel_inertia"] * crank_acc - crank_rhs,
        P["masses.block_roll_inertia"] * qdd[1] - roll_rhs,
        P["masses.block_mass"] * qdd[2] - bounce_rhs,
    )
    if lateral:
        residual = ca.vertcat(residual, m_lat * qdd[3] - (free + fx_a + fx_b))
    power = C_m * qd[0] ** 2
    for c, f, M_n in zip(cyls, frictions, big_end, strict=True):
        power += -f * c.s_dot + M_n * qd[0]
    internals = {
        "mount_a_force": f_a, "mount_b_force": f_b, "piston_frictions": frictions,
        "friction_power": power, **lateral,
    }
    return residual, sides, internals
