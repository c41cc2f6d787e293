"""Rigid-body modes of the powertrain on its mounts, crank held (docs/model.md 13.9).

Linearised about rest with the crank held to the block at ``theta`` (default TDC of
cylinder 1), the block coordinates obey ``M q'' + C q' + K q = 0``; the spatial model
supplies the 6 x 6 matrices (``model.held``, in the frame origin's translation and the
rotation), the planar model its 2 or 3 (:func:`mountopt.model.modal.mode_matrices`).

Reported, as design reviews show them: natural frequencies; mode shapes and the
kinetic-energy distribution at the **centre of mass of the held assembly** (block plus
crank train), ``share_i = phi_i (M phi)_i / phi^T M phi`` (products of inertia make
some shares negative; every column sums to 100 %); each mode's dominant direction;
the torque roll axis ``I^-1 e_x`` (direction; ``I`` the assembly's inertia tensor at
its centre of mass) and its angle to the roll mode's rotation axis; the elastic
centre; with damping the damped frequencies and damping ratios, each state-space root
matched to its undamped mode by shape (mass-weighted MAC, :func:`_damped`), over-damped
modes reported as such (two real roots, damping ratio > 1, no damped frequency).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mountopt.description.engine import Engine

DIRECTIONS = ("x", "y", "z", "rx", "ry", "rz")


@dataclass
class Modes:
    """Modes of one engine (all arrays numpy; SI units; directions :data:`DIRECTIONS`).

    ``coords``: indices into DIRECTIONS of the model's block coordinates (six for the
    spatial model; (rx, z) or (rx, z, y) for the planar one). ``mode_shapes`` (6, n):
    mass-normalised (``phi^T M phi = 1``) at the centre of mass, largest entry
    positive; rows of absent directions are zero, as in ``kinetic_energy_percent``.

    Damping (per undamped mode, matched by shape, :func:`_damped`): ``overdamped`` (a
    pair of real roots); ``damped_frequencies_hz`` (NaN where over-damped: there is no
    damped frequency, and every output says so explicitly instead of printing it);
    ``damping_ratios`` (> 1 where over-damped); ``roots_per_s`` (n, 2) complex, the
    mode's two roots of the state matrix (1/s); ``damped_shape_mac`` the MAC of the
    match (1: the damped mode has the undamped shape).
    """

    model: str
    crank_angle: float
    coords: tuple[int, ...]
    frequencies_hz: np.ndarray
    mode_shapes: np.ndarray
    kinetic_energy_percent: np.ndarray
    damped_frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    overdamped: np.ndarray
    roots_per_s: np.ndarray
    damped_shape_mac: np.ndarray
    mass: float
    centre_of_mass: np.ndarray
    inertia: np.ndarray | None
    torque_roll_axis: np.ndarray
    roll_axis_angle_deg: float | None
    elastic_centre: np.ndarray | None
    elastic_centre_residual: float | None
    matrices: dict = field(default_factory=dict)
    #: Labels of the coordinates a receiver adds after the block's (rows after the six
    #: directions in ``mode_shapes`` and ``kinetic_energy_percent``).
    extra: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return len(self.frequencies_hz)

    @property
    def labels(self) -> tuple[str, ...]:
        """The rows of the shape and energy tables: the six directions, then ``extra``."""
        return (*DIRECTIONS, *self.extra)

    def dominant(self) -> list[dict]:
        """Per mode: the direction with the largest kinetic-energy share and its percent."""
        out = []
        for j in range(self.n):
            i = int(np.argmax(self.kinetic_energy_percent[:, j]))
            out.append({"direction": self.labels[i],
                        "percent": float(self.kinetic_energy_percent[i, j])})
        return out

    def to_dict(self) -> dict:
        """The ``mountopt modes --json`` document."""
        def vec(a):
            return None if a is None else [float(v) for v in np.ravel(a)]

        def mat(a):
            return [[float(v) for v in row] for row in a]

        return {
            "model": self.model, "crank_angle_rad": self.crank_angle,
            "directions": list(self.labels),
            "frequencies_hz": vec(self.frequencies_hz),
            "kinetic_energy_percent": mat(self.kinetic_energy_percent),
            "dominant": self.dominant(),
            "torque_roll_axis": vec(self.torque_roll_axis),
            "roll_axis_angle_deg": self.roll_axis_angle_deg,
            "mode_shapes": mat(self.mode_shapes),
            "damped_frequencies_hz": [None if o else float(v) for v, o in
                                      zip(self.damped_frequencies_hz, self.overdamped,
                                          strict=True)],
            "damping_ratios": vec(self.damping_ratios),
            "overdamped": [bool(o) for o in self.overdamped],
            "real_roots_per_s": [[float(r.real) for r in rr] if o else None
                                 for rr, o in zip(self.roots_per_s, self.overdamped,
                                                  strict=True)],
            "roots_per_s": [[[float(r.real), float(r.imag)] for r in rr]
                            for rr in self.roots_per_s],
            "damped_shape_mac": vec(self.damped_shape_mac),
            "mass_kg": self.mass, "centre_of_mass_m": vec(self.centre_of_mass),
            "inertia_kg_m2": None if self.inertia is None else mat(self.inertia),
            "elastic_centre_m": vec(self.elastic_centre),
            "elastic_centre_residual": self.elastic_centre_residual,
        }

    def table(self) -> list[dict]:
        """One row per mode (the ``--out`` CSV): ``damped_frequency_hz`` is None (an
        empty cell) for an over-damped mode, which ``overdamped`` says; its two real
        roots are ``root_1_real_per_s``, ``root_2_real_per_s`` (``root_imag_per_s`` 0);
        an oscillating mode's pair is ``root_1_real_per_s +- i root_imag_per_s`` (the
        two real columns equal)."""
        rows = []
        for j, d in enumerate(self.dominant()):
            over = bool(self.overdamped[j])
            r1, r2 = self.roots_per_s[j]
            row = {"mode": j + 1, "frequency_hz": self.frequencies_hz[j],
                   "overdamped": over,
                   "damped_frequency_hz": None if over else self.damped_frequencies_hz[j],
                   "damping_ratio": self.damping_ratios[j],
                   "root_1_real_per_s": r1.real, "root_2_real_per_s": r2.real,
                   "root_imag_per_s": abs(r1.imag),
                   "damped_shape_mac": self.damped_shape_mac[j], "dominant": d["direction"]}
            row.update({f"energy_{a}_percent": self.kinetic_energy_percent[i, j]
                        for i, a in enumerate(self.labels)})
            row.update({f"shape_{a}": self.mode_shapes[i, j]
                        for i, a in enumerate(self.labels)})
            rows.append(row)
        return rows


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


def to_centre_of_mass(M: np.ndarray, coords: tuple[int, ...]
                      ) -> tuple[np.ndarray, float, np.ndarray]:
    """(T, mass, centre): coordinates at the centre of mass are ``q_G = T q``.

    The mass matrix of a rigid body about a point at ``-c`` from its centre has the
    translation-rotation block ``-m [c]x`` (``t_G = t + rho x c``); ``c`` is read from
    the entries present (least squares), absent directions count zero.
    """
    full = np.full((6, 6), np.nan)
    idx = list(coords)
    full[np.ix_(idx, idx)] = M
    t = [i for i in range(3) if i in coords]
    m = float(np.mean([full[i, i] for i in t]))
    # Unknown c: -m [c]x[i, j-3] = M[i, j] for translation i, rotation j present.
    rows, rhs = [], []
    for i in t:
        for j in (3, 4, 5):
            if j in coords:
                a = np.zeros(3)
                for k in range(3):
                    e = np.zeros(3)
                    e[k] = 1
                    a[k] = -m * _skew(e)[i, j - 3]
                rows.append(a)
                rhs.append(full[i, j])
    c = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0] if rows else np.zeros(3)
    A = np.eye(6)
    A[:3, 3:] = -_skew(c)  # t_G = t - [c]x rho
    return A[np.ix_(idx, idx)], m, c


def modes_from_matrices(M: np.ndarray, C: np.ndarray, K: np.ndarray, coords: tuple[int, ...],
                        model: str = "spatial", crank_angle: float = 0.0,
                        extra: tuple[str, ...] = ()) -> Modes:
    """Modes of ``M q'' + C q' + K q = 0`` in the block coordinates ``coords`` (indices
    into :data:`DIRECTIONS`, about the frame origin), then the coordinates ``extra``
    (labels) a receiver adds after them: their shares are taken as they are, the
    block's at its centre of mass."""
    M, C, K = (np.asarray(a, float) for a in (M, C, K))
    nb = len(coords)
    n = nb + len(extra)
    T0, mass, c = to_centre_of_mass(M[:nb, :nb], coords)
    T = np.eye(n)
    T[:nb, :nb] = T0
    Ti = np.linalg.inv(T)
    MG, KG = Ti.T @ M @ Ti, Ti.T @ K @ Ti
    lam, vec = _generalized_eig(KG, MG)
    order = np.argsort(lam)
    lam, vec = lam[order], vec[:, order]
    freqs = np.sqrt(np.maximum(lam, 0)) / (2 * np.pi)
    rows = [*coords, *range(6, 6 + len(extra))]  # rows of the block's six, then extra
    shapes = np.zeros((6 + len(extra), n))
    energy = np.zeros((6 + len(extra), n))
    for j in range(n):
        v = vec[:, j] / np.sqrt(vec[:, j] @ MG @ vec[:, j])
        v = v * np.sign(v[np.argmax(np.abs(v))])
        share = v * (MG @ v) / (v @ MG @ v) * 100
        shapes[rows, j] = v
        energy[rows, j] = share
    damped = _damped(M, C, K, Ti @ (vec / np.sqrt(np.einsum("ij,ij->j", vec, MG @ vec))))
    rot = [k for k, i in enumerate(coords) if i >= 3]
    inertia, tra, angle = None, np.array([1.0, 0.0, 0.0]), None
    if len(rot) == 3:
        inertia = MG[np.ix_(rot, rot)]
        tra = np.linalg.solve(inertia, [1.0, 0.0, 0.0])
        tra /= np.linalg.norm(tra)
        roll = int(np.argmax(energy[3]))
        axis = shapes[3:6, roll]
        angle = float(np.degrees(np.arccos(min(1.0, abs(axis @ tra) / np.linalg.norm(axis)))))
    ec, res = (None, None)
    if nb == 6:
        # of the block on its mounts, the receiver held: the mounts' elastic centre
        ec, res = elastic_centre(K[:6, :6])
    return Modes(model=model, crank_angle=crank_angle, coords=tuple(coords),
                 frequencies_hz=freqs, mode_shapes=shapes, kinetic_energy_percent=energy,
                 damped_frequencies_hz=damped["fd"], damping_ratios=damped["zeta"],
                 overdamped=damped["overdamped"], roots_per_s=damped["roots"],
                 damped_shape_mac=damped["mac"], mass=mass,
                 centre_of_mass=c, inertia=inertia, torque_roll_axis=tra,
                 roll_axis_angle_deg=angle, elastic_centre=ec, elastic_centre_residual=res,
                 matrices={"M": M, "C": C, "K": K}, extra=tuple(extra))


def _generalized_eig(K: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenpairs of K v = lam M v for symmetric K, positive definite M (Cholesky)."""
    L = np.linalg.cholesky(0.5 * (M + M.T))
    Li = np.linalg.inv(L)
    A = Li @ (0.5 * (K + K.T)) @ Li.T
    lam, w = np.linalg.eigh(0.5 * (A + A.T))
    return lam, Li.T @ w


def _damped(M: np.ndarray, C: np.ndarray, K: np.ndarray, phi: np.ndarray) -> dict:
    """The roots of ``M q'' + C q' + K q = 0`` matched to the undamped modes by shape.

    ``phi`` (n, n): the undamped mode shapes (columns) in the coordinates of ``M``.
    Every eigenvector of the state matrix ``[[0, I], [-M^-1 K, -M^-1 C]]`` is compared
    with every mode by the mass-weighted MAC of its displacement part ``x``,
    ``|phi_j^T M x|^2 / ((phi_j^T M phi_j)(x^H M x))`` (in [0, 1]; the MACs of one
    eigenvector with all modes sum to 1). A mode takes either one complex pair (an
    oscillating mode) or two real roots (an over-damped one); the assignment maximises
    the summed MAC (a real pair counts the mean of its two): with p complex pairs,
    every choice of the n - p over-damped modes is tried, each with an optimal
    assignment (:func:`scipy.optimize.linear_sum_assignment`) of the pairs and of the
    real roots.

    Returns arrays per mode: ``fd`` damped frequency (Hz; NaN where over-damped),
    ``zeta`` damping ratio (``-Re(lambda)/|lambda|``; over-damped ``-(l1 + l2) /
    (2 sqrt(l1 l2))`` > 1), ``overdamped`` (bool), ``roots`` (n, 2) complex, the two
    roots (1/s; the pair ``lambda``, ``conj(lambda)``, or the real roots, slower
    first), ``mac`` (the match's MAC; a real pair: the smaller of its two).
    """
    from itertools import combinations

    from scipy.optimize import linear_sum_assignment

    n = M.shape[0]
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, -Mi @ C]])
    lam, V = np.linalg.eig(A)
    X = V[:n]  # displacement parts
    Ms = 0.5 * (M + M.T)
    num = np.abs(phi.T @ Ms @ X) ** 2
    den = np.outer(np.einsum("ij,ij->j", phi, Ms @ phi),
                   np.real(np.einsum("ij,ij->j", X.conj(), Ms @ X)))
    mac = num / np.maximum(den, 1e-300)  # (mode, eigenvalue)
    is_real = np.abs(lam.imag) <= 1e-9 * np.abs(lam)
    cplx = np.flatnonzero(~is_real & (lam.imag > 0))
    real = np.flatnonzero(is_real)
    k = n - len(cplx)  # over-damped modes (2 n eigenvalues: 2 k real roots)
    if k < 0 or len(real) != 2 * k:  # cannot happen for real matrices; be explicit
        raise RuntimeError(f"state matrix: {len(cplx)} complex pairs and {len(real)} "
                           f"real roots for {n} modes")
    best = None
    for od in combinations(range(n), k):
        osc = [j for j in range(n) if j not in od]
        r1, c1 = linear_sum_assignment(mac[np.ix_(osc, cplx)], maximize=True)
        slots = [j for j in od for _ in range(2)]
        r2, c2 = linear_sum_assignment(mac[np.ix_(slots, real)], maximize=True)
        score = (mac[np.ix_(osc, cplx)][r1, c1].sum()
                 + 0.5 * mac[np.ix_(slots, real)][r2, c2].sum())
        if best is None or score > best[0] + 1e-12:
            best = (score, {osc[a]: [cplx[b]] for a, b in zip(r1, c1, strict=True)},
                    [(slots[a], real[b]) for a, b in zip(r2, c2, strict=True)])
    _, match, reals = best
    for j, i in reals:
        match.setdefault(j, []).append(i)
    fd, zeta = np.full(n, np.nan), np.zeros(n)
    over, roots, quality = np.zeros(n, bool), np.zeros((n, 2), complex), np.zeros(n)
    for j in range(n):
        idx = match[j]
        if len(idx) == 1:
            v = lam[idx[0]]
            fd[j] = v.imag / (2 * np.pi)
            zeta[j] = -v.real / abs(v)
            roots[j] = (v, v.conjugate())
            quality[j] = mac[j, idx[0]]
        else:
            l1, l2 = sorted(lam[idx].real, reverse=True)  # slower (closer to 0) first
            over[j] = True
            zeta[j] = -(l1 + l2) / (2 * np.sqrt(l1 * l2))
            roots[j] = (l1, l2)
            quality[j] = min(mac[j, i] for i in idx)
    return {"fd": fd, "zeta": zeta, "overdamped": over, "roots": roots, "mac": quality}


def elastic_centre(K: np.ndarray) -> tuple[np.ndarray, float]:
    """The point through which a force gives translation only, and how exactly.

    With the compliance ``F = K^-1`` about the origin, a force ``f`` through ``e``
    rotates the block by ``(F_rt + F_rr [e]x) f``; ``e`` solves ``F_rt + F_rr [e]x = 0``
    in the least-squares sense (exactly for a mount set with such a point). Returns
    ``(e, residual)``, the residual relative to ``|F_rt|`` (0: a true elastic centre).
    """
    F = np.linalg.inv(K)
    Frt, Frr = F[3:, :3], F[3:, 3:]
    rows, rhs = [], []
    for a in range(3):
        for b in range(3):
            row = np.zeros(3)
            for k in range(3):
                e = np.zeros(3)
                e[k] = 1
                row[k] = (Frr @ _skew(e))[a, b]
            rows.append(row)
            rhs.append(-Frt[a, b])
    e, *_ = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)
    res = np.linalg.norm(Frt + Frr @ _skew(e)) / max(np.linalg.norm(Frt), 1e-300)
    return e, float(res)


def engine_modes(engine: Engine, params: np.ndarray | None = None, crank_angle: float = 0.0,
                 model=None) -> Modes:
    """Modes of an engine (its body kind's: the source held at ``crank_angle``, rad,
    where the body's modes depend on it).

    ``model``: an already built model of ``engine`` (built here if None); ``params``
    its parameter vector (default the engine's values).
    """
    return engine.parts.body.modes(engine, params, crank_angle, model)
