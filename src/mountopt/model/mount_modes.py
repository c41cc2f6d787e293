"""Complex modes of the mounted block with the mounts' internal states (issue 15).

With frequency-dependent mounts the held-crank block obeys

    M q'' + C q' + K_k q + sum_j e_j (f_x,j e_j^T q + f_s,j s_j) = 0
    s_j' = A_j s_j + b_x,j e_j^T q + b_v,j e_j^T q'

(``K_k``, ``C``: the main springs k and parallel dampers c; ``e_j`` the generalised
direction of mount direction j, ``d_j = e_j^T q`` its deflection; ``f``, ``A``, ``b``
the linearised mount model of :mod:`.mount_models`). Eliminating ``s`` gives the
frequency-dependent eigenproblem ``det(lambda^2 M + lambda C + K_k + sum e_j e_j^T
(K_j(lambda) - k_j - c_j lambda)) = 0`` with the closed-form ``K_j``: a nonlinear
eigenvalue problem, which the augmented first-order system ``z = (q, q', s)`` turns
into a linear one. What is reported (docs/model.md section 14.6): every eigenvalue of
the augmented state matrix, the complex pairs as damped natural frequency
``Im(lambda) / 2 pi``, damping ratio ``-Re(lambda) / |lambda|`` and undamped frequency
``|lambda| / 2 pi``, each with the share of its eigenvector in the block coordinates
(states scaled to mm and mrad: a mode with a share near 1 is a block mode, near 0 a
mount's own internal mode, e.g. the fluid in a hydromount's inertia track), and the real
eigenvalues as relaxation time constants ``-1 / lambda``, each labelled by the same
share: "block" (>= 0.5: a root of an over-damped block mode, e.g. under heavy mount
damping) or "mount" (a Maxwell branch, an over-damped track).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from mountopt.description.engine import Engine
from mountopt.model.mount_states import MountStates, mount_states, static_extra
from mountopt.model.params import Params, parameter_keys, parameter_values


@dataclass
class AugmentedModes:
    """Eigenvalues of the augmented held-crank system and what is read from them."""

    eigenvalues: np.ndarray
    block_share: np.ndarray
    n_block: int
    n_internal: int

    @property
    def oscillatory(self) -> np.ndarray:
        """Indices of the complex eigenvalues with Im > 0, by frequency."""
        idx = np.flatnonzero(self.eigenvalues.imag > 1e-9 * np.abs(self.eigenvalues))
        return idx[np.argsort(self.eigenvalues.imag[idx])]

    @property
    def relaxation(self) -> np.ndarray:
        idx = np.flatnonzero(np.abs(self.eigenvalues.imag)
                             <= 1e-9 * np.abs(self.eigenvalues))
        return idx[np.argsort(-self.eigenvalues.real[idx])]

    def table(self) -> list[dict]:
        rows = []
        for i in self.oscillatory:
            lam = self.eigenvalues[i]
            rows.append({"kind": "block" if self.block_share[i] >= 0.5 else "mount",
                         "damped_frequency_hz": float(lam.imag / (2 * np.pi)),
                         "undamped_frequency_hz": float(abs(lam) / (2 * np.pi)),
                         "damping_ratio": float(-lam.real / abs(lam)),
                         "block_share": float(self.block_share[i])})
        return rows

    def relaxation_table(self) -> list[dict]:
        """The real eigenvalues (decaying ones, slowest first): root (1/s), time constant
        ``-1 / lambda`` (s), block share and kind ("block": over-damped block motion,
        "mount": a mount's internal state)."""
        rows = []
        for i in self.relaxation:
            lam = float(self.eigenvalues[i].real)
            if lam < 0:
                rows.append({"kind": "block" if self.block_share[i] >= 0.5 else "mount",
                             "root_per_s": lam, "time_constant_s": -1 / lam,
                             "block_share": float(self.block_share[i])})
        return rows

    def to_dict(self) -> dict:
        relax = self.relaxation_table()
        return {"oscillatory": self.table(),
                "relaxation_time_constants_s": [r["time_constant_s"] for r in relax],
                "relaxation": relax,
                "n_block_coordinates": self.n_block, "n_internal_states": self.n_internal}


def _direction_vectors(engine: Engine, ms: MountStates, P) -> list[np.ndarray]:
    """The generalised direction e_j of every internal-state mount direction in the
    held-crank coordinates (the body kind's: planar (phi, y[, x]); spatial (t,
    rotation) at the origin)."""
    return engine.parts.body.direction_vectors(engine, ms, P)


def _linear_mount(d, P) -> tuple:
    """(f_x, f_s, A, b_x, b_v) of a mount direction's model linearised about rest."""
    par = {n: float(P[k]) for n, k in d.keys.items()}
    n = d.model.n_states
    x, v, s = ca.SX.sym("x"), ca.SX.sym("v"), ca.SX.sym("s", n)
    z = [s[i] for i in range(n)]
    F = d.model.extra_force(x, z, par)
    rhs = ca.vertcat(*d.model.rhs(x, v, z, par))
    f = ca.Function("lin", [x, v, s], [ca.jacobian(F, x), ca.jacobian(F, s),
                                       ca.jacobian(rhs, s), ca.jacobian(rhs, x),
                                       ca.jacobian(rhs, v)])
    fx, fs, A, bx, bv = (np.array(m, float) for m in f(0, 0, np.zeros(n)))
    return float(fx[0, 0]), fs.ravel(), A, bx.ravel(), bv.ravel()


def _held(engine: Engine, params: np.ndarray | None, crank_angle: float):
    """``(M, C, K, P, ms)``: the held-crank matrices of the block coordinates about rest
    (at ``crank_angle`` where the body's depend on it), the parameters by key and the
    mount states."""
    keys = parameter_keys(engine)
    p = parameter_values(engine, keys) if params is None else np.asarray(params, float)
    M, C, K = engine.parts.body.held_matrices(engine, p, crank_angle)
    return M, C, K, Params(keys, p), mount_states(engine)


def augmented_state_matrix(engine: Engine, params: np.ndarray | None = None,
                           crank_angle: float = 0.0) -> tuple[np.ndarray, int, int]:
    """``(A, n_block, n_internal)``: the state matrix of ``(q_b, q_b', s)`` about rest,
    crank held (spatial at ``crank_angle``; planar at TDC)."""
    M, C, K, P, ms = _held(engine, params, crank_angle)
    es = _direction_vectors(engine, ms, P)
    # held K holds the static rates K(0); the dynamics have k plus the states' force.
    extra = static_extra(ms, P)
    K = K - sum(float(extra[d.label]) * np.outer(e, e) for d, e in
                zip(ms.directions, es, strict=True)) if ms.n else K
    nb, ns = M.shape[0], ms.n
    A = np.zeros((2 * nb + ns, 2 * nb + ns))
    Minv = np.linalg.inv(M)
    A[:nb, nb:2 * nb] = np.eye(nb)
    Kt = K.copy()
    coupling = np.zeros((nb, ns))
    for d, e in zip(ms.directions, es, strict=True):
        fx, fs, As, bx, bv = _linear_mount(d, P)
        Kt += fx * np.outer(e, e)
        coupling[:, d.slice] += np.outer(e, fs)
        rows = slice(2 * nb + d.slice.start, 2 * nb + d.slice.stop)
        A[rows, 2 * nb + d.slice.start:2 * nb + d.slice.stop] = As
        A[rows, :nb] = np.outer(bx, e)
        A[rows, nb:2 * nb] = np.outer(bv, e)
    A[nb:2 * nb, :nb] = -Minv @ Kt
    A[nb:2 * nb, nb:2 * nb] = -Minv @ C
    A[nb:2 * nb, 2 * nb:] = -Minv @ coupling
    return A, nb, ns


def augmented_modes(engine: Engine, params: np.ndarray | None = None,
                    crank_angle: float = 0.0) -> AugmentedModes:
    """Complex modes of the held-crank block with every mount's internal states (see the
    module doc); for Kelvin-Voigt mounts they are the damped modes of (M, C, K)."""
    A, nb, ns = augmented_state_matrix(engine, params, crank_angle)
    lam, V = np.linalg.eig(A)
    # Shares of each eigenvector in scaled displacements (the velocities are lambda
    # times them and left out): block translations in m, rotations times a 0.3 m arm
    # (planar roll: the mounts' D/2), internal displacements in m, internal rates as the
    # displacement they move, |w / lambda|.
    arm = engine.parts.body.share_arms(engine, nb)
    block = (np.abs(V[:nb]) ** 2 * arm[:, None] ** 2).sum(0)
    internal = np.zeros_like(block)
    if ns:
        rate = np.concatenate([[u == "m/s" for u in d.model.state_units()]
                               for d in mount_states(engine).directions])
        sp = np.abs(V[2 * nb:]) ** 2
        sp[rate] = sp[rate] / np.maximum(np.abs(lam)[None, :] ** 2, 1e-300)
        internal = sp.sum(0)
    share = block / np.maximum(block + internal, 1e-300)
    return AugmentedModes(lam, share, nb, ns)


def dynamic_stiffness_matrix(engine: Engine, lam: complex, params: np.ndarray | None = None,
                             crank_angle: float = 0.0) -> np.ndarray:
    """``lambda^2 M + lambda C + K_k + sum_j e_j e_j^T (K_j(lambda) - k_j - c_j lambda)``
    with each mount direction's closed-form K (:meth:`MountModel.stiffness` at
    ``omega = lambda / i``): singular exactly at the eigenvalues of the augmented
    system (the check of :func:`augmented_modes`)."""
    M, C, K, P, ms = _held(engine, params, crank_angle)
    D = lam**2 * M + lam * C + K.astype(complex)
    extra = static_extra(ms, P)
    for d, e in zip(ms.directions, _direction_vectors(engine, ms, P), strict=True):
        par = {n: float(P[k]) for n, k in d.keys.items()}
        Kj = complex(d.model.stiffness(np.array([lam / 1j]), par)[0])
        D += np.outer(e, e) * (Kj - par["k"] - par["c"] * lam - float(extra[d.label]))
    return D
