"""Numbers of docs/model.md: where the two formulations differ, and by how much.

    python docs/model_numbers.py            # print the marked tables (markdown)
    python docs/model_numbers.py --update   # rewrite them in place in docs/model.md

Five tables, each between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->`` in
docs/model.md (tests/test_model_doc.py recomputes them and compares):

* ``frequencies``: block natural frequencies with the crank held, closed form and from
  the linearised equations of the code (gas, friction and damping off, theta = 0);
* ``differences``: every term by which the consistent (exact) equations differ from the
  paper's, evaluated along the paper formulation's periodic solution at 3000 r/min;
* ``numbers``: the overall effect, periodic solutions of both formulations;
* ``attribution``: the paper formulation with selected exact terms added;
* ``masssplit``: the consistent formulation with Table 2's m_e and I_CR read as including
  the counterweights (the model) against the counterweights added on top.

The difference terms come from the Newton-Euler equations of the crank, the block and
the whole engine written in docs/model.md ("Where they differ"); the script checks that
they are right: the exact equations vanish along the consistent formulation's solution
(so they are the code's Lagrange equations), the paper's along the paper's, and the
listed terms add up to the difference of the two.
"""

from __future__ import annotations

import argparse
import re
import sys
from functools import cache
from pathlib import Path

import casadi as ca
import numpy as np

from mountopt.description.engine import load_engine
from mountopt.metrics import amplitude, compute_metrics
from mountopt.model import consistent, paper
from mountopt.model.cylinders import cylinders
from mountopt.model.mounts import mount_forces, mount_moment
from mountopt.model.params import Params, parameter_keys, parameter_values
from mountopt.model.pressure import gas_coefficients
from mountopt.model.system import build_model
from mountopt.solvers.periodic import CollocationSolver, OperatingPoint

RPM = 3000.0
DOC = Path(__file__).with_name("model.md")
FORMS = ("paper", "consistent")
# Gas, crankcase pressure, friction and mount damping off (natural frequencies).
LOSSLESS = {
    "gas.file": None, "gas.a": [0.0, 0.0], "gas.b": [0.0],
    "operation.crankcase_pressure": 0.0, "mounts.c": 0.0,
    "friction.piston_hydrodynamic": 0.0, "friction.piston_dry_coefficient": 0.0,
    "friction.ring_dry_force": 0.0, "friction.main_bearings": 0.0,
    "friction.big_end_bearing": 0.0,
}


def engine(form: str, overrides: dict | None = None):
    return load_engine(None, {**(overrides or {}), "model.formulation": form})


# -- periodic solutions ------------------------------------------------------------------
@cache
def periodic(form: str, n_intervals: int | None = None):
    """(model, periodic solution at RPM) of one formulation, default collocation mesh."""
    model = build_model(engine(form))
    opts = {} if n_intervals is None else {"n_intervals": n_intervals}
    sol = CollocationSolver(model, **opts).solve(OperatingPoint.from_rpm(RPM))
    return model, sol.require_converged()


#: Overall-effect rows: (metric key, label, unit, scale from SI to the unit).
OVERALL = [
    ("load_torque_Nm", "load torque M_Q", "N m", 1.0),
    ("speed_fluctuation", "speed fluctuation (max - min) / mean", "%", 100.0),
    ("friction_loss_W", "friction loss (mean)", "W", 1.0),
    ("crank_torque_range_Nm", "crank inertia torque I_CR (theta''+phi''), max - min", "N m",
     1.0),
    ("roll_mean_rad", "roll, mean", "mrad", 1e3),
    ("roll_amplitude_rad", "roll, amplitude", "mrad", 1e3),
    ("bounce_mean_m", "bounce, mean", "um", 1e6),
    ("bounce_amplitude_m", "bounce, amplitude", "um", 1e6),
    ("mount_a_force_mean_N", "mount A force F_A, mean", "N", 1.0),
    ("mount_a_force_amplitude_N", "mount A force F_A, amplitude", "N", 1.0),
    ("mount_b_force_amplitude_N", "mount B force F_B, amplitude", "N", 1.0),
    ("transmitted_force_amplitude_N", "transmitted force F_A + F_B, amplitude", "N", 1.0),
    ("transmitted_force_mean_N", "transmitted force F_A + F_B, mean", "N", 1.0),
]
#: Keys that vanish identically when vertical momentum is conserved (the consistent
#: formulation), each with the amplitude it is measured against: printed as "0" when
#: below MOMENTUM_TOL times that amplitude (round-off and quadrature error, measured
#: ~3e-11) and checked against that tolerance instead of a number.
ZERO_IN_CONSISTENT = {"transmitted_force_mean_N": "transmitted_force_amplitude_N",
                      "bounce_mean_m": "bounce_amplitude_m"}
MOMENTUM_TOL = 1e-6


def is_zero(m: dict, key: str) -> bool:
    ref = ZERO_IN_CONSISTENT.get(key)
    return ref is not None and abs(m[key]) < MOMENTUM_TOL * abs(m[ref])


def overall() -> dict:
    """{form: metrics} at RPM."""
    return {f: compute_metrics(periodic(f)[1], spectra=False) for f in FORMS}


# -- natural frequencies -----------------------------------------------------------------
def linearised_frequencies(form: str, held: bool) -> np.ndarray:
    """Natural frequencies (Hz) of the code's equations linearised at rest, theta = 0.

    Gas, friction and damping off. ``held``: crank fixed to the block (theta'' = 0, the
    crank equation dropped), modes roll and bounce; otherwise the crank is free and the
    rigid-body mode (zero frequency) is dropped. Sorted ascending.
    """
    eng = engine(form, LOSSLESS)
    keys = parameter_keys(eng)
    p = ca.SX.sym("p", len(keys))
    P = Params(keys, p)
    q, qd, qdd = ca.SX.sym("q", 3), ca.SX.sym("qd", 3), ca.SX.sym("qdd", 3)
    gas_a, gas_b = gas_coefficients(eng)
    cyls = cylinders(q[0], qd[0], qdd[0], P, gas_a, gas_b)
    eqs = {"paper": paper.equations, "consistent": consistent.equations}[form]
    res, _, _ = eqs(q, qd, qdd, [ca.SX(0), ca.SX(0)], cyls, P, ca.SX(0), ca.SX(0))
    f = ca.Function("lin", [q, qd, qdd, p], [ca.jacobian(res, qdd), ca.jacobian(res, q)])
    M, K = (np.array(v) for v in f(np.zeros(3), np.zeros(3), np.zeros(3),
                                    parameter_values(eng, keys)))
    idx = [1, 2] if held else [0, 1, 2]
    M, K = M[np.ix_(idx, idx)], K[np.ix_(idx, idx)]
    lam = np.sort(np.real(np.linalg.eigvals(np.linalg.solve(M, K))))
    lam = lam[lam > 1e-6 * lam.max()]
    return np.sqrt(lam) / (2 * np.pi)


def closed_form_frequencies() -> dict:
    """{(form, mode): (formula, Hz)} with the crank held at theta = 0 (docs/model.md)."""
    e = engine("paper")
    k, D = e.mounts.k, e.mounts.spacing
    R, l = e.geometry.crank_radius, e.geometry.conrod_length
    m = e.masses
    K_C, K_y = 2 * k * (D / 2) ** 2, 2 * k
    # m_e and I_CR include the counterweights (Table 2), so they add nothing here.
    I_cons = (m.block_roll_inertia + m.crank_flywheel_inertia
              + 2 * m.reciprocating * (R + l) ** 2 + 2 * m.conrod_inertia)
    hz = lambda w2: float(np.sqrt(w2) / (2 * np.pi))  # noqa: E731
    return {
        ("paper", "roll"): ("sqrt(K_C / I_C)", hz(K_C / m.block_roll_inertia)),
        ("paper", "bounce"): ("sqrt(2k / (m_e + 2 m_p))",
                              hz(K_y / (m.block_mass + 2 * m.reciprocating))),
        ("consistent", "roll"): (
            "sqrt(K_C / (I_C + I_CR + 2 m_p (R+l)^2 + 2 I_B))", hz(K_C / I_cons)),
        ("consistent", "bounce"): ("sqrt(2k / (m_e + 2 m_p))",
                                   hz(K_y / (m.block_mass + 2 * m.reciprocating))),
    }


def frequencies() -> list[dict]:
    rows, closed = [], closed_form_frequencies()
    for form in FORMS:
        held = linearised_frequencies(form, held=True)   # ascending: roll < bounce here
        free = linearised_frequencies(form, held=False)
        for i, mode in enumerate(("roll", "bounce")):
            formula, hz = closed[(form, mode)]
            rows.append({"form": form, "mode": mode, "formula": formula, "closed_hz": hz,
                         "code_held_hz": float(held[i]), "code_free_hz": float(free[i])})
    return rows


# -- difference terms --------------------------------------------------------------------
#: (key, equation, description, exact expression, paper expression). Every term is
#: (exact residual) - (paper residual) contribution, in the residual forms of
#: docs/model.md: crank  (I_CR..)theta'' - torques,  block roll  I_C phi'' - moments,
#: vertical  (masses x accelerations) - (F_A + F_B).
TERMS = [
    ("C3", "crank", "counterweights carried by the bouncing block",
     "-sum m_u R_u sin(psi_i) y''", "0"),
    ("C4", "crank", "conrod inertia, arm",
     "I_B beta_i_theta beta_i''", "(R/l) cos(theta_i+beta_i) I_B beta_i''"),
    ("C5", "crank", "conrod inertia, roll coupling", "-I_B beta_i_theta phi''", "0"),
    ("C6", "crank", "big-end friction, arm",
     "C_km w_i (1 + beta_i_theta)", "C_km w_i s_i / l"),
    ("C7", "crank", "horizontal piston inertia and viscous force in the rod force",
     "-dF_i R sin(theta_i+beta_i)", "0"),
    ("C8", "crank", "skirt friction from the exact side force (first order)",
     "-df_i s_i_theta", "0"),
    ("R1", "roll", "horizontal piston inertia in the side force (total)",
     "-m_p a_Xi cos(beta_i-phi) s_i / cos(beta_i)", "0"),
    ("R1a", "roll", "  of which roll inertia of the pistons",
     "m_p s_i^2 phi'' cos(phi) cos(beta_i-phi) / cos(beta_i)", "0"),
    ("R1b", "roll", "  of which Coriolis",
     "2 m_p s_i s_i' phi' cos(phi) cos(beta_i-phi) / cos(beta_i)", "0"),
    ("R2", "roll", "conrod inertia reaction on the block",
     "I_B (phi'' - beta_i'') (1 + beta_i_theta)", "0"),
    ("R3", "roll", "big-end friction, arm",
     "-C_km w_i (1 + beta_i_theta)", "-C_km w_i s_i / l"),
    ("R4", "roll", "horizontal viscous piston force in the side force",
     "C_P s_i' sin(phi) cos(beta_i-phi) s_i / cos(beta_i)", "0"),
    ("R5", "roll", "skirt friction from the exact side force (first order)",
     "-df_i tan(beta_i) s_i", "0"),
    ("B1", "bounce", "side force's vertical reaction on the block",
     "0", "-sum N_i sin(phi) (only on the piston)"),
    ("B3", "bounce", "counterweight tangential force",
     "-m_u R_u (theta''+phi'') sin(psi_i)", "0"),
    ("B4", "bounce", "counterweight centrifugal force on the absolute speed",
     "-m_u R_u (theta'+phi')^2 cos(psi_i)", "-m_u R_u theta'^2 cos(psi_i)"),
]
#: Leading term of each equation (the reference for "relative").
LEADING = {
    "crank": ("sum F_i R sin(theta_i+beta_i)", "rod-force torque on the crank"),
    "roll": ("sum N_i s_i", "side-force moment on the block"),
    "bounce": ("sum m_p a_Yi", "inertia force of the pistons"),
}


def _acc(r, q, qd, qdd):
    v = ca.jtimes(r, q, qd)
    return ca.jtimes(v, q, qd) + ca.jacobian(r, q) @ qdd


def _rot(phi, v):
    c, s = ca.cos(phi), ca.sin(phi)
    return ca.vertcat(c * v[0] - s * v[1], s * v[0] + c * v[1])


@cache
def term_function() -> tuple[ca.Function, list[str]]:
    """CasADi function (x, qdd, side_guess, p, u) -> named rows (see ``names``).

    Rows: the difference terms of TERMS, the three leading terms, the residuals of the
    paper's equations (paper.py), of the exact Newton-Euler equations (crank, block
    roll, whole-engine vertical), the exact equations' difference from the paper's, and
    the block-roll residual with the consistent code's own side force.
    """
    eng = engine("paper")
    keys = parameter_keys(eng)
    p = ca.SX.sym("p", len(keys))
    P = Params(keys, p)
    x, qdd, ng, u = (ca.SX.sym(n, k) for n, k in (("x", 6), ("qdd", 3), ("n", 2), ("u", 2)))
    q, qd = x[:3], x[3:]
    th_d, phi, y, phi_d = qd[0], q[1], q[2], qd[1]
    gas_a, gas_b = gas_coefficients(eng)
    cyls = cylinders(q[0], qd[0], qdd[0], P, gas_a, gas_b)
    guess = [ng[0], ng[1]]
    res_p, sides_p, int_p = paper.equations(q, qd, qdd, guess, cyls, P, u[0], u[1])
    _, sides_c, _ = consistent.equations(q, qd, qdd, guess, cyls, P, u[0], u[1])
    R, l = P["geometry.crank_radius"], P["geometry.conrod_length"]
    m_p, I_B, I_CR = P["masses.reciprocating"], P["masses.conrod_inertia"], P[
        "masses.crank_flywheel_inertia"]
    I_C, m_e = P["masses.block_roll_inertia"], P["masses.block_mass"]
    m_u, R_u, alpha = (P["counterweights.mass"], P["counterweights.radius"],
                       P["counterweights.angle"])
    C_P, C_o, C_m, C_km = (P["friction.piston_hydrodynamic"],
                           P["friction.piston_dry_coefficient"],
                           P["friction.main_bearings"], P["friction.big_end_bearing"])
    eps = P["model.friction_smoothing"]
    D = P["mounts.spacing"]
    f_a, f_b = mount_forces(y, phi, qd[2], phi_d, D, P["mounts.k"], P["mounts.c"],
                            P["mounts.k_b"], P["mounts.c_b"])
    M_Q, M_S = u[0], u[1]
    e_u = ca.vertcat(ca.cos(phi), ca.sin(phi))
    e_v = ca.vertcat(-ca.sin(phi), ca.cos(phi))
    T = {k: 0 for k, *_ in TERMS}
    lead = {"crank": 0, "roll": 0, "bounce": 0}
    crank_torque = M_S - M_Q - C_m * th_d  # exact crank Newton-Euler, right-hand side
    roll_moment = mount_moment(f_a, f_b, D) + C_m * th_d - M_S  # exact block, right side
    # Exact whole-engine vertical residual; m_e includes the counterweights, which
    # are point masses of their own below.
    vertical = (m_e - len(cyls) * m_u) * qdd[2] - (f_a + f_b)
    roll_moment_code = roll_moment
    for c, f, n_p, n_code in zip(cyls, int_p["piston_frictions"], sides_p, sides_c,
                                 strict=True):
        th, b, s = c.theta, c.beta, c.s
        b_th = c.dbeta  # d beta / d theta
        w = th_d + c.beta_dot  # crank relative to conrod
        F_g = c.gas_force
        r_p = ca.vertcat(0, y) + _rot(phi, ca.vertcat(0, s))
        a_p = _acc(r_p, q, qd, qdd)
        a_X, a_Y = a_p[0], a_p[1]
        alpha_r = qdd[1] - c.beta_ddot  # conrod absolute angular acceleration
        # Exact piston + conrod (massless link with rotary inertia I_B about the pin).
        f_perp = (C_km * w - I_B * alpha_r) / l
        f_rod = (m_p * ca.dot(a_p, e_v) + F_g - f - f_perp * ca.sin(b)) / ca.cos(b)
        n_ex = m_p * ca.dot(a_p, e_u) - f_rod * ca.sin(b) + f_perp * ca.cos(b)
        # The paper's rod force (paper.py, eqs 9-10 solved together).
        axial = -F_g + f + C_P * c.s_dot
        H = m_p * a_Y - (axial - C_P * c.s_dot) * ca.cos(phi)
        F_p = (H * ca.cos(phi) - axial * ca.sin(phi) ** 2) / ca.cos(b)
        psi = th + alpha + phi
        r_u = ca.vertcat(0, y) + _rot(phi, ca.vertcat(-R_u * ca.sin(th + alpha),
                                                      R_u * ca.cos(th + alpha)))
        a_u = _acc(r_u, q, qd, qdd)
        crank_torque += (f_rod * R * ca.sin(th + b) - f_perp * R * ca.cos(th + b)
                         - C_km * w)
        roll_moment += n_ex * s
        roll_moment_code += n_code * s
        vertical += m_p * a_Y + m_u * a_u[1]
        lead["crank"] += F_p * R * ca.sin(th + b)
        lead["roll"] += n_p * s
        lead["bounce"] += m_p * a_Y
        dF = (-m_p * a_X * ca.sin(phi) + C_P * c.s_dot * ca.sin(phi) ** 2) / ca.cos(b)
        # Skirt friction with the exact side force instead of the paper's.
        df = -C_o * (ca.sqrt(n_ex**2 + (eps * 1000) ** 2) - ca.sqrt(n_p**2 + (eps * 1000) ** 2)
                     ) * ca.tanh(c.s_dot / eps)
        arm = ca.cos(b - phi) * s / ca.cos(b)
        T["C3"] += -m_u * R_u * ca.sin(psi) * qdd[2]
        T["C4"] += I_B * c.beta_ddot * (b_th - R / l * ca.cos(th + b))
        T["C5"] += -I_B * b_th * qdd[1]
        T["C6"] += C_km * w * (1 + b_th - s / l)
        T["C7"] += -dF * R * ca.sin(th + b)
        T["C8"] += -df * c.ds
        T["R1"] += -m_p * a_X * arm
        T["R1a"] += m_p * s * qdd[1] * ca.cos(phi) * arm
        T["R1b"] += 2 * m_p * c.s_dot * phi_d * ca.cos(phi) * arm
        T["R2"] += I_B * alpha_r * (1 + b_th)
        T["R3"] += -C_km * w * (1 + b_th - s / l)
        T["R4"] += C_P * c.s_dot * ca.sin(phi) * arm
        T["R5"] += -df * ca.tan(b) * s
        T["B1"] += n_p * ca.sin(phi)
        T["B3"] += -m_u * R_u * (qdd[0] + qdd[1]) * ca.sin(psi)
        T["B4"] += -m_u * R_u * ((th_d + phi_d) ** 2 - th_d**2) * ca.cos(psi)
    # The crank with its counterweights (I_CR includes them, Table 2) about its
    # accelerating centre (0, y).
    crank = I_CR * (qdd[0] + qdd[1]) - crank_torque
    crank += -sum(m_u * R_u * ca.sin(c.theta + alpha + phi) for c in cyls) * qdd[2]
    roll = I_C * qdd[1] - roll_moment
    exact = {"crank": crank, "roll": roll, "bounce": vertical}
    rows = {**T, **{f"lead_{k}": v for k, v in lead.items()}}
    for i, eq in enumerate(("crank", "roll", "bounce")):
        rows[f"paper_{eq}"] = res_p[i]
        rows[f"exact_{eq}"] = exact[eq]
        rows[f"diff_{eq}"] = exact[eq] - res_p[i]
    rows["exact_roll_code_side_force"] = I_C * qdd[1] - roll_moment_code
    row_of = {"crank": 0, "roll": 1, "bounce": 2}
    eq_of = {k: e for k, e, *_ in TERMS}
    for k, v in extra_terms(q, qd, qdd, cyls, P, sides_p).items():
        rows[f"variant_{k}"] = v[row_of[eq_of[k]]]
    names = list(rows)
    fn = ca.Function("terms", [x, qdd, ng, p, u], [ca.vertcat(*rows.values())])
    return fn, names


def evaluate_terms(form: str) -> dict:
    """{row: samples} of term_function along ``form``'s periodic solution."""
    model, sol = periodic(form)
    fn, names = term_function()
    out = sol.outputs
    n = len(sol.theta)
    qdd = out[["theta_ddot", "phi_ddot", "y_ddot"]].to_numpy().T
    ng = out[["side_force_1_N", "side_force_2_N"]].to_numpy().T
    U = np.vstack([np.full(n, sol.load_torque), np.zeros(n)])
    vals = np.array(fn.map(n)(sol.states.T, qdd, ng, sol.params, U))
    return {k: vals[i] for i, k in enumerate(names)}, sol


def _rms(sol, v):
    m = sol.time_mean(v)
    return float(np.sqrt(sol.time_mean((v - m) ** 2)))


def differences() -> tuple[list[dict], dict]:
    """Difference terms along the paper's solution, and the identity checks."""
    vals, sol = evaluate_terms("paper")
    cons, _ = evaluate_terms("consistent")
    lead_amp = {eq: amplitude(vals[f"lead_{eq}"]) for eq in LEADING}
    rows = []
    for key, eq, desc, ex, pa in TERMS:
        v = vals[key]
        rows.append({"key": key, "eq": eq, "desc": desc, "exact": ex, "paper": pa,
                     "amplitude": amplitude(v), "rms": _rms(sol, v),
                     "mean": sol.time_mean(v),
                     "relative": amplitude(v) / lead_amp[eq]})
    for eq in LEADING:
        total = vals[f"diff_{eq}"] + (vals["C8"] if eq == "crank" else 0) + (
            vals["R5"] if eq == "roll" else 0)
        rows.append({"key": f"sum_{eq}", "eq": eq, "desc": "all terms together",
                     "exact": "", "paper": "", "amplitude": amplitude(total),
                     "rms": _rms(sol, total), "mean": sol.time_mean(total),
                     "relative": amplitude(total) / lead_amp[eq]})
    # Checks (scale: leading-term amplitude of each equation).
    checks = {}
    for eq in LEADING:
        scale = lead_amp[eq]
        listed = [k for k, e, *_ in TERMS if e == eq and k not in ("C8", "R5", "R1a", "R1b")]
        checks[f"paper residual along paper solution, {eq}"] = np.max(
            np.abs(vals[f"paper_{eq}"])) / scale
        checks[f"exact residual along consistent solution, {eq}"] = np.max(
            np.abs(cons[f"exact_{eq}"])) / scale
        checks[f"terms sum to exact - paper, {eq}"] = np.max(np.abs(
            sum(vals[k] for k in listed) - vals[f"diff_{eq}"])) / scale
    for k in ATTRIBUTION_TERMS:
        eq = next(e for kk, e, *_ in TERMS if kk == k)
        checks[f"attribution term {k} equals the table's"] = np.max(
            np.abs(vals[f"variant_{k}"] - vals[k])) / lead_amp[eq]
    checks["block roll residual with the consistent code's side force"] = np.max(
        np.abs(cons["exact_roll_code_side_force"])) / lead_amp["roll"]
    info = {"lead_amplitude": lead_amp, "checks": checks, "sol": sol, "vals": vals,
            "lead_rms": {eq: _rms(sol, vals[f"lead_{eq}"]) for eq in LEADING}}
    return rows, info


def momentum_decomposition() -> dict:
    """The paper's mean F_A + F_B against the means of its momentum-breaking terms.

    From the exact whole-engine vertical equation: mean(F_A + F_B) = mean(d/dt total
    momentum) - mean(B1 + B3 + B4) along the paper's solution, and the first mean
    vanishes for a periodic motion.
    """
    vals, sol = evaluate_terms("paper")
    out = {k: sol.time_mean(vals[k]) for k in ("B1", "B3", "B4")}
    out["transmitted_force_mean_N"] = sol.time_mean(
        sol.outputs["transmitted_force_N"].to_numpy())
    return out


# -- attribution: the paper's equations plus selected exact terms -------------------------
#: Variants of the paper formulation: (label, terms added to its residuals).
VARIANTS = [
    ("paper", ()),
    ("paper + R2", ("R2",)),
    ("paper + C4", ("C4",)),
    ("paper + B1, B3, B4", ("B1", "B3", "B4")),
    ("paper + all of these", ("R2", "C4", "B1", "B3", "B4")),
]
#: The terms the attribution variants add (extra_terms builds them).
ATTRIBUTION_TERMS = ("C4", "R2", "B1", "B3", "B4")
ATTRIBUTION_KEYS = [
    ("load_torque_Nm", "load torque (N m)", 1.0),
    ("speed_fluctuation", "speed fluctuation (%)", 100.0),
    ("roll_amplitude_rad", "roll amplitude (mrad)", 1e3),
    ("mount_a_force_amplitude_N", "F_A amplitude (N)", 1.0),
    ("transmitted_force_mean_N", "mean F_A + F_B (N)", 1.0),
]


def extra_terms(q, qd, qdd, cyls, P, sides) -> dict:
    """The ATTRIBUTION_TERMS of TERMS as residual 3-vectors (crank, roll, y)."""
    I_B = P["masses.conrod_inertia"]
    m_u, R_u, alpha = (P["counterweights.mass"], P["counterweights.radius"],
                       P["counterweights.angle"])
    R, l = P["geometry.crank_radius"], P["geometry.conrod_length"]
    out = {k: ca.SX.zeros(3) for k in ATTRIBUTION_TERMS}
    for c, n in zip(cyls, sides, strict=True):
        psi = c.theta + alpha + q[1]
        out["C4"][0] += I_B * c.beta_ddot * (c.dbeta - R / l * ca.cos(c.theta + c.beta))
        out["R2"][1] += I_B * (qdd[1] - c.beta_ddot) * (1 + c.dbeta)
        out["B1"][2] += n * ca.sin(q[1])
        out["B3"][2] += -m_u * R_u * (qdd[0] + qdd[1]) * ca.sin(psi)
        out["B4"][2] += -m_u * R_u * ((qd[0] + qd[1]) ** 2 - qd[0] ** 2) * ca.cos(psi)
    return out


def paper_plus(terms: tuple) -> dict:
    """Metrics at RPM of the paper formulation with ``terms`` added to its residuals."""
    from mountopt.model import system

    def equations(q, qd, qdd, side_guess, cyls, P, load, startup):
        res, sides, internals = paper.equations(q, qd, qdd, side_guess, cyls, P, load,
                                                startup)
        extra = extra_terms(q, qd, qdd, cyls, P, sides)
        return res + sum((extra[k] for k in terms), ca.SX.zeros(3)), sides, internals

    saved = system.FORMULATIONS["paper"]
    system.FORMULATIONS["paper"] = equations
    try:
        model = build_model(engine("paper"))
    finally:
        system.FORMULATIONS["paper"] = saved
    sol = CollocationSolver(model).solve(OperatingPoint.from_rpm(RPM)).require_converged()
    return compute_metrics(sol, spectra=False)


def attribution() -> list[tuple[str, dict]]:
    rows = [(label, paper_plus(terms) if terms else overall()["paper"])
            for label, terms in VARIANTS]
    return rows + [("consistent", overall()["consistent"])]


# -- mass split: Table 2's m_e and I_CR with or without the counterweights ------------------
#: Rows of the mass-split table: (metric key, label, unit scale).
MASS_SPLIT_KEYS = [
    ("load_torque_Nm", "load torque (N m)", 1.0),
    ("speed_fluctuation", "speed fluctuation (%)", 100.0),
    ("roll_amplitude_rad", "roll amplitude (mrad)", 1e3),
    ("bounce_amplitude_m", "bounce amplitude (um)", 1e6),
    ("mount_a_force_amplitude_N", "F_A amplitude (N)", 1.0),
    ("transmitted_force_amplitude_N", "F_A + F_B amplitude (N)", 1.0),
]


def counterweights_on_top() -> dict:
    """Overrides that add the counterweights on top of Table 2's m_e and I_CR.

    The model reads m_e and I_CR as including them (docs/model.md, section 5.1); the
    other reading is the same model with m_e + n m_u and I_CR + n m_u R_u^2.
    """
    e = engine("consistent")
    m_u, R_u, n = e.counterweights.mass, e.counterweights.radius, 2
    return {"masses.block_mass": e.masses.block_mass + n * m_u,
            "masses.crank_flywheel_inertia": e.masses.crank_flywheel_inertia
            + n * m_u * R_u**2}


def mass_split() -> tuple[dict, dict]:
    """(model's reading, counterweights on top): consistent metrics at RPM."""
    model = build_model(engine("consistent", counterweights_on_top()))
    sol = CollocationSolver(model).solve(OperatingPoint.from_rpm(RPM)).require_converged()
    return overall()["consistent"], compute_metrics(sol, spectra=False)


# -- markdown ----------------------------------------------------------------------------
def g4(v: float) -> str:
    return f"{v:.4g}"


def g3(v: float) -> str:
    return f"{v:.3g}"


#: A term's mean is printed as 0 when it is below this fraction of its amplitude: the
#: time mean of a time derivative (I_CR phi'', m_u y'', ...) vanishes over a period and
#: what is left is round-off (~1e-14 relative).
ZERO_MEAN = 1e-9


def mean_cell(r: dict) -> str:
    return "0" if abs(r["mean"]) < ZERO_MEAN * r["amplitude"] else g3(r["mean"])


def table_numbers(m: dict) -> str:
    lines = ["| quantity | key | unit | paper | consistent | consistent vs paper |",
             "|---|---|---|---|---|---|"]
    for key, label, unit, scale in OVERALL:
        p, c = m["paper"][key] * scale, m["consistent"][key] * scale
        ps = "0" if is_zero(m["paper"], key) else g4(p)
        if is_zero(m["consistent"], key):
            cs, rel = "0", "n/a"
        else:
            cs, rel = g4(c), f"{g3(100 * (c - p) / abs(p))} %"
        lines.append(f"| {label} | `{key}` | {unit} | {ps} | {cs} | {rel} |")
    return "\n".join(lines)


def table_frequencies(rows: list[dict]) -> str:
    lines = ["| formulation | mode | closed form (crank held) | closed form (Hz) | "
             "code, crank held (Hz) | code, crank free (Hz) |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['form']} | {r['mode']} | `{r['formula']}` | {g4(r['closed_hz'])} "
                     f"| {g4(r['code_held_hz'])} | {g4(r['code_free_hz'])} |")
    return "\n".join(lines)


def table_differences(rows: list[dict], info: dict) -> str:
    unit = {"crank": "N m", "roll": "N m", "bounce": "N"}
    lines = ["| | equation | term | exact (consistent) | paper | amplitude | RMS | mean "
             "| amplitude / leading |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        u = unit[r["eq"]]
        ex = f"`{r['exact']}`" if r["exact"] else ""
        pa = f"`{r['paper']}`" if r["paper"] else ""
        desc = f"**{r['desc']}**" if r["key"].startswith("sum") else r["desc"]
        lines.append(f"| {r['key']} | {r['eq']} | {desc} | {ex} | {pa} "
                     f"| {g3(r['amplitude'])} {u} | {g3(r['rms'])} {u} | {mean_cell(r)} {u} "
                     f"| {g3(100 * r['relative'])} % |")
    lines.append("")
    lines.append("Leading terms (amplitude, RMS): " + "; ".join(
        f"{eq}: `{LEADING[eq][0]}` ({LEADING[eq][1]}) {g3(info['lead_amplitude'][eq])}, "
        f"{g3(info['lead_rms'][eq])} {unit[eq]}" for eq in LEADING) + ".")
    return "\n".join(lines)


def table_attribution(rows: list[tuple[str, dict]]) -> str:
    lines = ["| model | " + " | ".join(lab for _, lab, _ in ATTRIBUTION_KEYS) + " |",
             "|---|" + "---|" * len(ATTRIBUTION_KEYS)]
    for label, m in rows:
        cells = ["0" if is_zero(m, key) else g4(m[key] * scale)
                 for key, _, scale in ATTRIBUTION_KEYS]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table_mass_split(included: dict, on_top: dict) -> str:
    lines = ["| quantity | counterweights in m_e, I_CR (the model) | counterweights on top "
             "| model vs on top |", "|---|---|---|---|"]
    for key, label, scale in MASS_SPLIT_KEYS:
        a, b = included[key] * scale, on_top[key] * scale
        lines.append(f"| {label} | {g4(a)} | {g4(b)} | {g3(100 * (a - b) / abs(b))} % |")
    return "\n".join(lines)


def blocks() -> dict[str, str]:
    rows, info = differences()
    return {"frequencies": table_frequencies(frequencies()),
            "differences": table_differences(rows, info),
            "numbers": table_numbers(overall()),
            "attribution": table_attribution(attribution()),
            "masssplit": table_mass_split(*mass_split())}


def replace_block(text: str, name: str, body: str) -> str:
    pat = re.compile(rf"(<!-- {name}:begin -->\n).*?(<!-- {name}:end -->)", re.S)
    if not pat.search(text):
        raise SystemExit(f"{DOC}: no <!-- {name}:begin/end --> block")
    return pat.sub(lambda mm: mm.group(1) + body + "\n" + mm.group(2), text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--update", action="store_true", help=f"rewrite the blocks in {DOC}")
    ap.add_argument("--checks", action="store_true",
                    help="also print the identity checks, the momentum decomposition and "
                         "a mesh-refinement comparison")
    args = ap.parse_args(argv)
    b = blocks()
    if args.update:
        text = DOC.read_text()
        for name, body in b.items():
            text = replace_block(text, name, body)
        DOC.write_text(text)
    for name, body in b.items():
        print(f"<!-- {name}:begin -->\n{body}\n<!-- {name}:end -->\n")
    if args.checks:
        _, info = differences()
        print("identity checks (max |residual| / leading-term amplitude):")
        for k, v in info["checks"].items():
            print(f"  {k}: {v:.2e}")
        print("momentum decomposition of the paper's mean F_A + F_B (N):",
              {k: round(v, 4) for k, v in momentum_decomposition().items()})
        m = overall()
        for form in FORMS:
            fine = compute_metrics(periodic(form, 240)[1], spectra=False)
            worst = max(abs(fine[k] - m[form][k]) / abs(m[form][k]) for k, *_ in OVERALL
                        if not is_zero(m[form], k))
            print(f"{form}: max relative change 120 -> 240 intervals: {worst:.1e}")
        _, sol = periodic("paper")
        n_side = sol.outputs[["side_force_1_N", "side_force_2_N"]].to_numpy()
        print(f"paper side force amplitude {amplitude(n_side[:, 0]):.4g} N")
    return 0


if __name__ == "__main__":
    sys.exit(main())
