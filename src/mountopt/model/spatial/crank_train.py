"""The crank train of the spatial model: pistons, conrods, crankshaft, counterweights
and balance shafts, each at its own axial position and bank angle.

Every body is written in block axes as a function of the crank angle ``theta`` and
carried by the block's exact motion ``r = t + A(rho) r_B``. Per cylinder the planar
building blocks are reused (:func:`mountopt.model.cylinders.cylinder` for the slider
crank and gas, :func:`~mountopt.model.counterweights.counterweight_position`,
:func:`~mountopt.model.friction.piston_friction`) in the cylinder's own plane (axes
e_u, e_v of :func:`~.frame.cylinder_axes`); the conrod is, as in the planar model, a
massless link carrying the rotary inertia I_B about an axis parallel to the crank.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca

from mountopt.model.counterweights import counterweight_position
from mountopt.model.cylinders import Cylinder, cylinder, gas_series
from mountopt.model.friction import piston_friction
from mountopt.model.spatial.frame import Expr, cross, cylinder_axes, radial, rotation
from mountopt.model.spatial.inertia import Point, Spin, point
from mountopt.model.spatial.layout import BalanceShaftSpec, CounterweightSpec, CylinderSpec


@dataclass
class CrankTrain:
    """The crank train at the current state (all expressions).

    ``cyls``: planar per-cylinder kinematics and gas (:class:`Cylinder`) with their
    ``specs``; ``points``: every point mass (pistons first, one per cylinder, then
    counterweights and balance-shaft unbalances) with its position Jacobian;
    ``axes``: (e_u, e_v) of each cylinder in absolute axes; ``spins``: the bodies
    turning about axes parallel to the crank (crank and flywheel, rods, shafts).
    """

    specs: list[CylinderSpec]
    cyls: list[Cylinder]
    points: list[Point]
    axes: list[tuple[Expr, Expr]]
    spins: list[Spin]

    @property
    def pistons(self) -> list[Point]:
        return self.points[:len(self.specs)]


def build(q: Expr, qd: Expr, qdd: Expr, w_x: Expr, specs: list[CylinderSpec],
          weights: list[CounterweightSpec], shafts: list[BalanceShaftSpec],
          P: Mapping[str, Expr], gas) -> CrankTrain:
    """Positions and spins of every moving body; ``w_x`` is the block's angular velocity
    about its own x axis (body axes), ``gas`` the engine's gas table."""
    theta, t = q[0], q[1:4]
    A = rotation(q[4], q[5], q[6])
    gas_a, gas_b = gas_series(qd[0], P, gas)
    p_cc = P["operation.crankcase_pressure"]
    cyls, axes, points, spins = [], [], [], []
    # I_CR includes the counterweights' inertia about the crank axis (Table 2, read as
    # the planar consistent model does); they are point masses of their own below.
    crank = P["masses.crank_flywheel_inertia"] - sum(cw.mass * cw.radius**2 for cw in weights)
    spins.append(Spin(crank, w_x + qd[0]))
    for s in specs:
        c = cylinder(theta, qd[0], qdd[0], s.lag + s.bank, s.firing, s.R, s.l, s.area, p_cc,
                     gas_a, gas_b)
        e_u, e_v = cylinder_axes(s.bank)
        cyls.append(c)
        axes.append((A @ e_u, A @ e_v))
        points.append(point(s.m_p, t + A @ (ca.vertcat(s.x, 0, 0) + c.s * e_v), q, qd))
        spins.append(Spin(s.I_B, w_x - c.beta_dot))  # the rod's absolute angle: phi - beta
    for cw in weights:
        s, c = specs[cw.throw], cyls[cw.throw]
        e_u, e_v = cylinder_axes(s.bank)
        uv = counterweight_position(c.theta, cw.radius, cw.angle)
        points.append(point(cw.mass, t + A @ (ca.vertcat(cw.x, 0, 0) + uv[0] * e_u
                                                + uv[1] * e_v), q, qd))
    for b in shafts:
        r_b = ca.vertcat(b.x, b.y, b.z) + b.radius * radial(b.ratio * theta + b.phase)
        points.append(point(b.mass, t + A @ r_b, q, qd))
        spins.append(Spin(b.inertia, w_x + b.ratio * qd[0]))
    return CrankTrain(specs, cyls, points, axes, spins)


def kinetic_energy(ct: CrankTrain, q: Expr, qd: Expr) -> Expr:
    """Kinetic energy (J) of the crank train's moving parts, exact."""
    T = 0
    for pt in ct.points:
        T += 0.5 * pt.mass * ca.sumsqr(pt.J @ qd)
    for s in ct.spins:
        T += 0.5 * s.inertia * s.rate**2
    return T


def free_loads(ct: CrankTrain, q: Expr, qd: Expr, qdd: Expr, w_b: Expr, load: Expr
               ) -> tuple[Expr, Expr]:
    """Force (N) and moment about the fixed origin (N m) of the crank train on the block:
    ``-dP/dt`` and ``-dH/dt - M_Q A e_x`` (P, H the moving parts' linear and angular
    momentum; gas, friction and starter act between block and crank train and cancel;
    the load acts on the crank from outside)."""
    A = rotation(q[4], q[5], q[6])
    e_x, de_x = A[:, 0], A @ cross(w_b, ca.DM([1, 0, 0]))  # A e_x and its rate
    F, M = ca.SX.zeros(3), ca.SX.zeros(3)
    for pt in ct.points:
        a = pt.acceleration(qdd)
        F -= pt.mass * a
        M -= pt.mass * cross(pt.r, a)
    for s in ct.spins:
        rate_dot = ca.jtimes(s.rate, q, qd) + ca.jtimes(s.rate, qd, qdd)
        M -= s.inertia * (rate_dot * e_x + s.rate * de_x)
    return F, M - load * e_x


def time_derivative(e: Expr, q: Expr, qd: Expr, qdd: Expr) -> Expr:
    """d/dt of an expression of (q, q') along the motion (q'' symbolic)."""
    return ca.jtimes(e, q, qd) + ca.jtimes(e, qd, qdd)


def piston_frictions(ct: CrankTrain, sides: list, P: Mapping[str, Expr]) -> list:
    """Axial friction (N, +v on the piston) of each piston for side forces ``sides``."""
    return [piston_friction(c.s_dot, n, P["friction.piston_hydrodynamic"],
                            P["friction.ring_dry_force"], P["friction.piston_dry_coefficient"],
                            P["model.friction_smoothing"])
            for c, n in zip(ct.cyls, sides, strict=True)]


def internal_forces(ct: CrankTrain, qd: Expr, P: Mapping[str, Expr]) -> Expr:
    """Generalised force on theta (N m) of everything between block and crank train
    except the piston friction: gas, big-end and main-bearing friction (as the planar
    consistent formulation, docs/model.md section 5.2)."""
    Q = -P["friction.main_bearings"] * qd[0]
    for c in ct.cyls:
        rel = qd[0] + c.beta_dot  # crank relative to conrod
        Q += -c.gas_force * c.ds - P["friction.big_end_bearing"] * rel * (1 + c.dbeta)
    return Q


def side_force(c: Cylinder, spec: CylinderSpec, a_p: Expr, axes: tuple[Expr, Expr],
               rod_acc: Expr, friction: Expr, big_end: Expr, w: Expr) -> Expr:
    """Liner's normal force on the piston along +u (N), by Newton-Euler for piston and
    rod in the cylinder's plane (docs/model.md section 5.4, the planar formula).

    ``a_p`` absolute piston acceleration, ``axes`` = (e_u, e_v) absolute, ``rod_acc``
    the rod's angular acceleration about the crank-axis direction, ``w`` the crank's
    rate relative to the rod, ``big_end`` = C_km.
    """
    e_u, e_v = axes
    f_perp = (big_end * w - spec.I_B * rod_acc) / spec.l
    f_rod = (spec.m_p * ca.dot(a_p, e_v) + c.gas_force - friction - f_perp * ca.sin(c.beta)
             ) / ca.cos(c.beta)
    return spec.m_p * ca.dot(a_p, e_u) - f_rod * ca.sin(c.beta) + f_perp * ca.cos(c.beta)


# -- the crank train as the rigid body's source (.parts) -----------------------------------
def source_terms(engine, P: Mapping[str, Expr], q: Expr, qd: Expr, qdd: Expr, w_b: Expr,
                 u: Expr):
    """The crank train's :class:`~.parts.SourceTerms`: its bodies, the forces on theta
    (gas, big-end and main-bearing friction, the starter) and the load on the crank's
    absolute rate, the piston friction closed by the side-force loop, its outputs."""
    from mountopt.model.gas import GasTable
    from mountopt.model.spatial import layout
    from mountopt.model.spatial.parts import SourceTerms

    load, startup = u[0], u[1]
    n_q = q.numel()
    specs = layout.cylinders(engine, P)
    weights = layout.counterweights(engine, P, specs)
    ct = build(q, qd, qdd, w_b[0], specs, weights, layout.balance_shafts(engine, P), P,
               GasTable.from_engine(engine))
    w_x = w_b[0]
    # The starter acts on theta (its reaction on the block is implicit: theta is
    # relative); the load on the crank's absolute rate w_x + theta'.
    on_theta = ca.SX.zeros(n_q)
    on_theta[0] = internal_forces(ct, qd, P) + startup
    forces = [on_theta, -load * ca.gradient(w_x + qd[0], qd)]
    # The piston friction enters only Q_theta = sum f_i ds_i: one factorisation of M
    # serves every sweep of the side-force loop.
    e_theta = ca.DM.zeros(n_q)
    e_theta[0] = 1
    state: dict = {}

    def close(a0, G):
        g = G[:, 0]

        def accelerations(frictions):
            return a0 + g * sum(f * c.ds for f, c in zip(frictions, ct.cyls, strict=True))

        # Side forces as functions of (qdd, friction); the loop substitutes both.
        f_sym = ca.SX.sym("f", len(specs))
        rod_base = time_derivative(w_x, q, qd, qdd)
        side_expr = []
        for i, (c, s) in enumerate(zip(ct.cyls, specs, strict=True)):
            a_p = ct.pistons[i].acceleration(qdd)
            side_expr.append(side_force(
                c, s, a_p, ct.axes[i], rod_base - c.beta_ddot, f_sym[i],
                P["friction.big_end_bearing"], qd[0] + c.beta_dot))
        side_expr = ca.vertcat(*side_expr)

        def sweep(sides):
            fr = piston_frictions(ct, sides, P)
            acc = accelerations(fr)
            nxt = ca.substitute(side_expr, ca.vertcat(qdd, f_sym), ca.vertcat(acc, *fr))
            return acc, fr, ca.vertsplit(nxt)

        # Fixed-point sweeps from zero side force, as the planar model (docs/model.md 5.4).
        sides = [ca.SX(0)] * len(specs)
        acc, frictions, nxt = sweep(sides)
        for _ in range(engine.model.side_force_iterations):
            sides = nxt
            acc, frictions, nxt = sweep(sides)
        state.update(sides=sides, frictions=frictions)
        return acc

    def outputs(acc) -> dict:
        return _outputs(engine, P, ct, specs, q, qd, qdd, w_b, load, state["sides"],
                        state["frictions"])

    def free(x, theta, p) -> ca.Function:
        omega = ca.SX.sym("omega")
        spin = ca.vertcat(theta, ca.DM.zeros(n_q - 1), omega,
                          ca.DM.zeros(x.numel() - n_q - 1))
        Fd, Md = free_loads(ct, q, qd, qdd, w_b, 0)
        F0 = ca.substitute(ca.substitute(Fd, qdd, ca.DM.zeros(n_q)), x, spin)
        M0 = ca.substitute(ca.substitute(Md, qdd, ca.DM.zeros(n_q)), x, spin)
        return ca.Function("free_loads", [theta, omega, p], [F0, M0],
                           ["theta", "theta_dot", "p"], ["F", "M"])

    signals, vectors = crank_train_signals([s.name for s in specs])
    return SourceTerms(
        points=ct.points, spins=ct.spins, kinetic_energy=kinetic_energy(ct, q, qd),
        forces=forces, axis_masses=[(cw.mass, cw.x) for cw in weights],
        directions=[e_theta], close=close, outputs=outputs, signals=signals,
        vectors=vectors, drive=("gas_torque_Nm", "friction_power_W"),
        reaction=lambda load: [0, 0, 0, -load, 0, 0], free_loads=free,
        cylinder_names=tuple(s.name for s in specs))


def _outputs(engine, P, ct, specs, q, qd, qdd, w_b, load, sides, frictions) -> dict:
    """The crank train's outputs (name -> expression, may contain qdd); docs/model.md
    section 13.6."""
    t, rho = q[1:4], q[4:7]
    out: dict = {}
    Fd, Md = free_loads(ct, q, qd, qdd, w_b, load)
    for i, a in enumerate("xyz"):
        out[f"free_force_{a}_N"] = Fd[i]
    for i, a in enumerate("xyz"):
        out[f"free_moment_{a}_Nm"] = Md[i]
    out["crank_inertia_torque_Nm"] = P["masses.crank_flywheel_inertia"] * (
        time_derivative(w_b[0] + qd[0], q, qd, qdd))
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
    return out


def crank_train_signals(cylinders: list[str]) -> tuple[list, list]:
    """The crank train's output signals and vectors, in the order of its outputs."""
    from mountopt.model.signals import Signal
    from mountopt.model.spatial.signals import load_signals

    outputs, vectors = load_signals((("free_force", "N", "crank-train free force", "force"),
                                     ("free_moment", "Nm", "crank-train free moment",
                                      "moment")))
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
    return outputs, vectors
