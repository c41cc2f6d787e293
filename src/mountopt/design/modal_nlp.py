"""Rigid-body modes as differentiable NLP expressions of the design (docs/optimize.md
section 8).

The six modes of the held block (``model.held(0, p)``: ``M q'' + K q = 0`` in the
frame origin's translation and rotation) enter the NLP through the mode matrix
``Phi`` (6 x 6, one mode per column) as NLP variables with the 36 equations

    Phi^T M Phi = I            (21: mass-normalisation and mass-orthogonality)
    [Phi^T K Phi]_ij = 0, i<j  (15: K-orthogonality)

which, for invertible ``Phi``, say exactly ``K Phi = M Phi Lambda`` with ``Lambda =
diag(Phi^T K Phi)``. The square system's Jacobian is regular wherever the eigenvalues
are distinct, so IPOPT follows each mode continuously from its baseline eigenvector
(the starting value): the modes keep their identity (no sorting, no swapping), and
the orthogonality rows keep two tracked modes from collapsing onto the same
eigenvector when their frequencies come close. Each mode carries the direction
assigned to it at the baseline (an assignment of the six directions to the six
modes maximising the total dominant kinetic energy), so ``ke:rx`` means the share in
rx of the mode that was the roll mode at the baseline.

Quantities, as :mod:`mountopt.model.modes` defines them (``mountopt modes``):
``lambda_j = phi_j^T K phi_j``, ``f_j = sqrt(lambda_j) / 2 pi``; the kinetic-energy
share at the centre of mass ``E_ij = (T phi_j)_i (T^-T M phi_j)_i / phi_j^T M phi_j``
(``T`` moves the coordinates to the centre of mass read from ``M``); the torque roll
axis ``I_G^-1 e_x`` and its angle to the rotation part of the roll mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import linear_sum_assignment

from mountopt.model.modes import DIRECTIONS

N = 6


def sx_solve(n: int, m: int = 1) -> ca.Function:
    """``(A, b) -> A^-1 b`` for n x n ``A`` as an SX Function (symbolic QR): an MX
    ``solve`` node has no SX form, and one in the NLP would stop the SX expansion of
    its non-collocation rows (:func:`mountopt.design.structured.rest_derivatives`)."""
    A, b = ca.SX.sym("A", n, n), ca.SX.sym("b", n, m)
    return ca.Function(f"solve{n}", [A, b], [ca.solve(A, b)])


_SOLVE3 = sx_solve(3)


def _skew(c) -> ca.MX:
    return ca.vertcat(ca.horzcat(0, -c[2], c[1]), ca.horzcat(c[2], 0, -c[0]),
                      ca.horzcat(-c[1], c[0], 0))


def centre_transform(M) -> tuple:
    """(T, T^-1, mass, c) of a rigid-body mass matrix about the origin (CasADi or
    numbers): ``q_G = T q``; ``c`` from the skew translation-rotation block
    ``-m [c]x`` (the mean of its two entries per component, as the least squares of
    :func:`mountopt.model.modes.to_centre_of_mass`)."""
    M = ca.MX(M) if isinstance(M, np.ndarray) else M
    m = (M[0, 0] + M[1, 1] + M[2, 2]) / 3
    B = M[0:3, 3:6]
    c = ca.vertcat(B[1, 2] - B[2, 1], B[2, 0] - B[0, 2], B[0, 1] - B[1, 0]) / (2 * m)
    Z, E = ca.MX.zeros(3, 3), ca.MX.eye(3)
    T = ca.vertcat(ca.horzcat(E, -_skew(c)), ca.horzcat(Z, E))
    Ti = ca.vertcat(ca.horzcat(E, _skew(c)), ca.horzcat(Z, E))
    return T, Ti, m, c


def eigen_residual(M, K, Phi, lam_scale: np.ndarray) -> ca.MX:
    """The 36 rows: upper triangle of ``Phi^T M Phi - I`` and the strict upper
    triangle of ``Phi^T K Phi`` divided by ``sqrt(lam_i lam_j)`` (baseline
    eigenvalues: every row of order one)."""
    A = Phi.T @ M @ Phi - ca.MX.eye(N)
    B = Phi.T @ K @ Phi
    rows = [A[i, j] for i in range(N) for j in range(i, N)]
    rows += [B[i, j] / float(np.sqrt(lam_scale[i] * lam_scale[j]))
             for i in range(N) for j in range(i + 1, N)]
    return ca.vertcat(*rows)


@dataclass
class ModalBaseline:
    """The baseline's modes in the origin coordinates, in order of frequency.

    ``phi`` (6, 6) mass-normalised columns; ``lam`` eigenvalues (rad^2/s^2);
    ``labels[j]`` the index into DIRECTIONS assigned to mode j; ``energy`` (6, 6)
    fractions; ``row_scale`` typical size of each row of ``phi`` (1/sqrt(M_ii)).
    """

    phi: np.ndarray
    lam: np.ndarray
    labels: tuple[int, ...]
    energy: np.ndarray
    row_scale: np.ndarray

    @property
    def label_names(self) -> list[str]:
        return [DIRECTIONS[i] for i in self.labels]

    def mode_of(self, direction: str) -> int:
        """The mode that carries ``direction`` (x, y, z, rx, ry, rz)."""
        return self.labels.index(DIRECTIONS.index(direction))

    @property
    def roll(self) -> int:
        return self.mode_of("rx")


def baseline_modes(M: np.ndarray, K: np.ndarray) -> ModalBaseline:
    """Eigenpairs of the numeric ``(M, K)`` (Cholesky, as ``mountopt modes``), sorted by
    frequency, largest entry of each shape positive, and the direction assignment."""
    M, K = (0.5 * (np.asarray(a, float) + np.asarray(a, float).T) for a in (M, K))
    L = np.linalg.cholesky(M)
    Li = np.linalg.inv(L)
    lam, w = np.linalg.eigh(Li @ K @ Li.T)
    phi = Li.T @ w
    order = np.argsort(lam)
    lam, phi = lam[order], phi[:, order]
    for j in range(N):
        phi[:, j] *= np.sign(phi[np.argmax(np.abs(phi[:, j])), j])
    energy = np.array(modal_values(M, K, phi)["energy"])
    rows, cols = linear_sum_assignment(-energy)
    labels = [0] * N
    for i, j in zip(rows, cols, strict=True):
        labels[j] = int(i)
    return ModalBaseline(phi, lam, tuple(labels), energy, 1.0 / np.sqrt(np.diag(M)))


def modal_expressions(M, K, Phi, roll: int) -> dict:
    """Modal quantities of the mode matrix ``Phi`` (CasADi): ``lam`` (6,), ``freq_hz``
    (6,), ``energy`` (6, 6) fractions (rows DIRECTIONS, columns modes), ``tra``
    (torque roll axis, unit), ``roll_axis`` (rotation part of mode ``roll``),
    ``tra_cos`` (|cos| of their angle), ``tra_angle_rad``."""
    T, Ti, _, _ = centre_transform(M)
    G, H = T @ Phi, Ti.T @ M @ Phi
    norm = ca.diag(Phi.T @ M @ Phi)
    energy = G * H / ca.repmat(norm.T, N, 1)
    lam = ca.diag(Phi.T @ K @ Phi) / norm
    MG = Ti.T @ M @ Ti
    tra = _SOLVE3(MG[3:6, 3:6], ca.DM([1.0, 0.0, 0.0]))
    tra = tra / ca.norm_2(tra)
    axis = Phi[3:6, roll]
    cos = ca.fabs(ca.dot(axis, tra)) / ca.norm_2(axis)
    return {"lam": lam, "freq_hz": ca.sqrt(lam) / (2 * np.pi), "energy": energy,
            "tra": tra, "roll_axis": axis, "tra_cos": cos,
            # arccos is singular at 0 deg; keep it off exactly 1 for the derivative.
            "tra_angle_rad": ca.acos(ca.fmin(cos, 1.0))}


def modal_values(M: np.ndarray, K: np.ndarray, phi: np.ndarray, roll: int = 0) -> dict:
    """:func:`modal_expressions` as numbers (numpy in, numpy out)."""
    Ms, Ks, Ps = ca.MX.sym("M", N, N), ca.MX.sym("K", N, N), ca.MX.sym("P", N, N)
    e = modal_expressions(Ms, Ks, Ps, roll)
    f = ca.Function("mv", [Ms, Ks, Ps], list(e.values()))
    return {k: np.array(v) for k, v in zip(e, f(M, K, phi), strict=True)}


@dataclass
class ModalBlock:
    """The modes of one parameter vector ``p`` inside an NLP.

    ``z`` the 36 NLP variables (``Phi`` divided row-wise by ``base.row_scale``),
    ``z0`` their starting values (the baseline's modes), ``residual`` the 36 equality
    rows, ``q`` the quantities of :func:`modal_expressions`.
    """

    base: ModalBaseline
    z: ca.MX
    z0: np.ndarray
    Phi: ca.MX
    residual: ca.MX
    q: dict
    M: ca.MX
    K: ca.MX


def modal_block(held: ca.Function, p, base: ModalBaseline, name: str = "modes",
                z: ca.MX | None = None) -> ModalBlock:
    """Mode variables, their equations and quantities for the (symbolic) ``p``."""
    M, _, K = held(0.0, p)
    z = ca.MX.sym(name, N * N) if z is None else z
    scale = ca.DM(np.repeat(base.row_scale[:, None], N, axis=1))
    Phi = ca.reshape(z, N, N) * scale
    z0 = (base.phi / base.row_scale[:, None]).ravel(order="F")
    res = eigen_residual(M, K, Phi, base.lam)
    return ModalBlock(base, z, z0, Phi, res, modal_expressions(M, K, Phi, base.roll), M, K)


def modal_function(held: ca.Function, n_p: int, base: ModalBaseline) -> ca.Function:
    """``p -> (freq_hz, energy, tra_angle_rad)`` with the modes solved by Newton from
    the baseline's (CasADi rootfinder on :func:`eigen_residual`): differentiable by
    the implicit-function theorem, the derivatives the NLP sees. For checks and
    sensitivities."""
    p = ca.MX.sym("p", n_p)
    z = ca.MX.sym("z", N * N)
    blk = modal_block(held, p, base, z=z)
    rf = ca.rootfinder("modes", "newton", {"x": z, "p": p, "g": blk.residual},
                       {"abstol": 1e-13, "max_iter": 50})
    zs = rf(ca.DM(blk.z0), p)
    q = modal_block(held, p, base, z=zs).q
    return ca.Function("modal", [p], [q["freq_hz"], q["energy"], q["tra_angle_rad"]],
                       ["p"], ["freq_hz", "energy", "tra_angle_rad"])


def track(base: ModalBaseline, phi_nlp: np.ndarray, M: np.ndarray, K: np.ndarray,
          close_hz: float = 0.01) -> dict:
    """Independent check of the NLP's modes at a design against the numeric matrices
    ``(M, K)`` there (``mountopt modes``) and their numeric eigenpairs.

    Per NLP mode j: ``residual`` ``|K phi - lam M phi| / (lam |M phi|)`` with the
    Rayleigh quotient ``lam`` (0 for an exact eigenvector), ``match`` the numeric mode
    with the same eigenvalue (assignment on the eigenvalue distance), ``mac`` the
    mass-weighted MAC ``|phi^T M phi_num|`` with it (1 for the same eigenvector; less
    inside a cluster of repeated frequencies, where any basis of the cluster's space is
    a set of modes), ``freq_hz`` the matched numeric frequency, ``energy`` (6, 6)
    fractions of the NLP's own (verified) mode shapes, ``dominant`` each mode's
    direction now beside ``labels`` (its baseline direction), and ``near_repeated``
    pairs (NLP mode numbers, 1-based) closer than ``close_hz``.
    """
    num = baseline_modes(M, K)
    lam_nlp = np.einsum("ij,ij->j", phi_nlp, K @ phi_nlp) / np.einsum(
        "ij,ij->j", phi_nlp, M @ phi_nlp)
    resid = [float(np.linalg.norm(K @ phi_nlp[:, j] - lam_nlp[j] * M @ phi_nlp[:, j])
                   / (abs(lam_nlp[j]) * np.linalg.norm(M @ phi_nlp[:, j])))
             for j in range(N)]
    rows, cols = linear_sum_assignment(np.abs(lam_nlp[:, None] - num.lam[None, :]))
    match = [int(c) for _, c in sorted(zip(rows, cols, strict=True))]
    mac = np.abs(phi_nlp.T @ M @ num.phi)
    energy = np.array(modal_values(M, K, phi_nlp)["energy"])
    freq = np.sqrt(np.maximum(num.lam[match], 0)) / (2 * np.pi)
    close = [(a + 1, b + 1) for a in range(N) for b in range(a + 1, N)
             if abs(freq[a] - freq[b]) < close_hz]
    return {"match": match, "mac": [float(mac[j, match[j]]) for j in range(N)],
            "residual": resid, "freq_hz": freq, "energy": energy,
            "labels": base.label_names,
            "dominant": [DIRECTIONS[int(np.argmax(energy[:, j]))] for j in range(N)],
            "near_repeated": close, "phi": phi_nlp}
