"""Closed-form linear properties of the block on its mounts (crank locked to the block).

Linearised about rest with the crank held relative to the block, the block's roll
``phi`` and bounce ``y`` obey ``M q'' + C q' + K q = 0`` with (derivation in
docs/model.md)::

    K = [[(k_A + k_B)(D/2)^2, (k_B - k_A) D/2],      C likewise with c_A, c_B
         [(k_B - k_A) D/2,     k_A + k_B      ]]

    paper:      M = diag(I_C, m_e + 2 m_p)
    consistent: M = diag(I_C + I_CR + 2 m_p (R + l)^2 + 2 I_B, m_e + 2 m_p)

(mount A at u = -D/2, B at u = +D/2; m_e and I_CR include the counterweights, so the
consistent masses hold them already).

Pure functions of the parameters: numbers in, numbers out; CasADi in, CasADi out.
"""

from __future__ import annotations

from mountopt.model.mounts import MOUNT_SIDE
from mountopt.model.params import Params


def block_matrices(P: Params, formulation: str):
    """(M, C, K) entries as ((m_rr, m_yy), (c_rr, c_ry, c_yy), (k_rr, k_ry, k_yy))."""
    D = P["mounts.spacing"]
    ka, kb, ca_, cb = P["mounts.k"], P["mounts.k_b"], P["mounts.c"], P["mounts.c_b"]
    # V = k_A (y + u_A phi)^2 / 2 + k_B (y + u_B phi)^2 / 2: the roll-bounce coupling is
    # k_A u_A + k_B u_B.
    a, b = MOUNT_SIDE["A"] * D / 2, MOUNT_SIDE["B"] * D / 2
    K = ((ka + kb) * (D / 2) ** 2, ka * a + kb * b, ka + kb)
    C = ((ca_ + cb) * (D / 2) ** 2, ca_ * a + cb * b, ca_ + cb)
    m_p = P["masses.reciprocating"]
    if formulation == "paper":
        M = (P["masses.block_roll_inertia"], P["masses.block_mass"] + 2 * m_p)
    else:
        R, l = P["geometry.crank_radius"], P["geometry.conrod_length"]
        M = (P["masses.block_roll_inertia"] + P["masses.crank_flywheel_inertia"]
             + 2 * m_p * (R + l) ** 2 + 2 * P["masses.conrod_inertia"],
             P["masses.block_mass"] + 2 * m_p)
    return M, C, K


def damping_ratios(P: Params, formulation: str):
    """(zeta_roll, zeta_bounce) from the diagonal terms: c / (2 sqrt(k m))."""
    M, C, K = block_matrices(P, formulation)
    return C[0] / (2 * (K[0] * M[0]) ** 0.5), C[2] / (2 * (K[2] * M[1]) ** 0.5)


def lateral_damping_ratio(P: Params, formulation: str):
    """zeta_lateral = c_l / (2 sqrt(k_l m_x)) of the lateral coordinate alone."""
    M, C, K = mode_matrices(P, formulation, lateral=True)
    return C[2][2] / (2 * (K[2][2] * M[2][2]) ** 0.5)


def natural_frequencies(P: Params, formulation: str):
    """Undamped natural frequencies (rad/s) of the (roll, bounce) system, ascending."""
    import numpy as np

    M, _, K = block_matrices(P, formulation)
    Km = np.array([[float(K[0]), float(K[1])], [float(K[1]), float(K[2])]])
    Mm = np.diag([float(M[0]), float(M[1])])
    lam = np.linalg.eigvals(np.linalg.solve(Mm, Km))
    return np.sqrt(np.sort(lam.real))


def static_deflection(P: Params, load_torque):
    """Static (roll rad, bounce m) of the block under the load torque on the crank.

    The load acts on the crank's absolute rotation, so the mounts carry -M_Q in roll:
    ``K [phi, y] = [-M_Q, 0]``.
    """
    _, _, K = block_matrices(P, "paper")
    det = K[0] * K[2] - K[1] ** 2
    return -load_torque * K[2] / det, load_torque * K[1] / det


def mode_matrices(P: Params, formulation: str, lateral: bool = False):
    """(M, C, K) as nested lists in (phi, y), or (phi, y, x) with lateral motion.

    The lateral rows (docs/model.md section 12): springs and dampers at height
    ``h = mounts.height`` couple roll and lateral motion (K_phi,phi += k_l h^2,
    K_phi,x = -k_l h, k_l = k_Ax + k_Bx); lateral mass ``m_e + 2 m_p`` in both (m_e
    includes the counterweights), with the inertial cross term ``-2 m_p (R + l) - 2 m_u
    R_u cos(alpha_u)`` in the consistent one (crank held at TDC).
    """
    M2, C2, K2 = block_matrices(P, formulation)
    K = [[K2[0], K2[1]], [K2[1], K2[2]]]
    C = [[C2[0], C2[1]], [C2[1], C2[2]]]
    M = [[M2[0], 0], [0, M2[1]]]
    if not lateral:
        return M, C, K
    import casadi as ca

    h = P["mounts.height"]
    kl = P["mounts.k_lateral"] + P["mounts.k_lateral_b"]
    cl = P["mounts.c_lateral"] + P["mounts.c_lateral_b"]
    K = [[K[0][0] + kl * h**2, K[0][1], -kl * h], [K[1][0], K[1][1], 0], [-kl * h, 0, kl]]
    C = [[C[0][0] + cl * h**2, C[0][1], -cl * h], [C[1][0], C[1][1], 0], [-cl * h, 0, cl]]
    m_e, m_p = P["masses.block_mass"], P["masses.reciprocating"]
    m_x = m_e + 2 * m_p
    if formulation == "paper":
        cross = 0
    else:
        m_u, R_u = P["counterweights.mass"], P["counterweights.radius"]
        cross = (-2 * m_p * (P["geometry.crank_radius"] + P["geometry.conrod_length"])
                 - 2 * m_u * R_u * ca.cos(P["counterweights.angle"]))
    M = [[M2[0], 0, cross], [0, M2[1], 0], [cross, 0, m_x]]
    return M, C, K


def named_modes(P: Params, formulation: str, lateral: bool = False
                ) -> list[tuple[str, float]]:
    """Undamped natural frequencies (rad/s, ascending) named "roll", "bounce" or
    "lateral" after the coordinate with the largest share of the mode's kinetic
    energy (crank locked to the block; numbers in, numbers out)."""
    import numpy as np

    M, _, K = (np.array([[float(v) for v in row] for row in A])
               for A in mode_matrices(P, formulation, lateral))
    lam, vec = np.linalg.eig(np.linalg.solve(M, K))
    names = ("roll", "bounce", "lateral")
    out = []
    for i in np.argsort(lam.real):
        v = vec[:, i].real
        share = v * (M @ v)
        out.append((names[int(np.argmax(share))], float(np.sqrt(lam[i].real))))
    return out


def isolation_minors(P: Params, formulation: str, lateral: bool, omega_max,
                     P0: Params | None = None) -> list[tuple[str, object]]:
    """Conditions ``g <= 0`` for every undamped natural frequency <= ``omega_max``.

    All eigenfrequencies of ``K q = w^2 M q`` lie below omega_max iff ``omega_max^2 M -
    K`` is positive semidefinite, i.e. all its principal minors are >= 0; returned as
    ``(label, -minor / scale)`` with ``scale`` the product of the diagonal of K at
    ``P0`` (default ``P``), so that each entry is of order one. Labels name the modes'
    coordinates ("roll", "bounce", "lateral", "roll-bounce", ...). For (roll, bounce)
    this is ``a_rr <= 0, a_yy <= 0, a_rr a_yy - a_ry^2 >= 0`` with ``a = K - w^2 M``.
    """
    from itertools import combinations

    import casadi as ca

    M, _, K = mode_matrices(P, formulation, lateral)
    _, _, K0 = mode_matrices(P0 if P0 is not None else P, formulation, lateral)
    n = len(K)
    lam = omega_max**2
    A = [[lam * M[i][j] - K[i][j] for j in range(n)] for i in range(n)]
    names = ("roll", "bounce", "lateral")
    out = []
    for size in range(1, n + 1):
        for idx in combinations(range(n), size):
            sub = ca.vertcat(*[ca.horzcat(*[A[i][j] for j in idx]) for i in idx])
            minor = ca.det(sub) if size > 1 else sub
            scale = 1.0
            for i in idx:
                scale *= max(abs(float(K0[i][i])), 1e-12)
            label = "-".join(names[i] for i in idx) if size < n else "coupled"
            out.append((label, -minor / scale))
    return out

