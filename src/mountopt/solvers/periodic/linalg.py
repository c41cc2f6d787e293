"""The structured factorisation of the collocation Jacobian.

The Jacobian of the collocation equations (:mod:`.collocation`) has, in the layout of
:class:`~mountopt.solvers.periodic.collocation.CollocationLayout`, this block structure per
interval k (``m = d nz`` point unknowns ``X_k``, ``nz`` start unknowns ``y_k``, one last
unknown ``xi``: load torque or cycle time)::

    collocation rows (m):    L_k y_k  + M_k X_k                 + G_k xi = -Rc_k
    continuity rows (nz):    E0_k y_k + E_k X_k + F_k y_{k+1}   + H_k xi = -Rd_k
    time anchor (1 row):     a . y_0                            + a_xi xi = -R_a

with ``y_N = y_0`` (the periodic wrap: the corner of the matrix). The solve is done in
two stages, both with partial pivoting, both reusing a fixed symbolic structure:

1. **Condensing** (per interval, batched over the N intervals): the collocation rows
   give ``X_k = a_k + P_k y_k + q_k xi`` with ``P_k = -M_k^-1 L_k``, ``q_k = -M_k^-1 G_k``,
   ``a_k = -M_k^-1 Rc_k`` (``M_k`` is the small ``m x m`` stage matrix of the collocation
   method, ``I (x) C - h J``, well conditioned for any dissipative model and mesh
   step). This is the local parameter elimination of COLNEW-type collocation solvers.
2. **The reduced cyclic system** in ``(y_0 .. y_{N-1}, xi)``, ``nz N + 1`` unknowns:
   ``Phi_k y_k + F_k y_{k+1} + psi_k xi = f_k`` plus the anchor. Two things keep it
   from being banded: the corner (``y_{N-1}`` to ``y_0``) and the last unknown, a
   dense column when the speed is given (the load torque appears in every
   collocation row). The corner goes by a *folded* ordering of the blocks (0, N-1, 1,
   N-2, ...): every block row then couples block columns at most two positions
   away. The dense column goes by giving every block its own copy ``xi_k`` of the
   last unknown, tied by ``xi_{k+1} - xi_k = 0`` (the classic treatment of unknown
   parameters in boundary-value solvers: a constant carried as a state); the anchor
   takes the place of the missing last tie. The result is one banded matrix of order
   ``(nz + 1) N`` with ``kl = ku = 3 (nz + 1) - 1``, factorised by LAPACK's banded LU
   with partial pivoting (``dgbtrf``); no bordering, no Schur complement, no row
   chosen by hand.

Cost per factorisation: one batched ``m x m`` inversion over N intervals, a few batched
small products and one banded LU of order ``(nz + 1) N``: for the default mesh (N = 60,
d = 4, nz = 6) about 2.5 Mflop, a millisecond, against CSparse's general sparse LU of
the 1801-unknown system (5 ms). A factorisation is reused for further right-hand sides
(simplified Newton): :meth:`Factorisation.solve` costs batched mat-vecs and one banded
back-substitution (0.1 ms).

Stability: stage 1 inverts the small stage matrices (well conditioned; an explicit
inverse there costs a factor cond(M_k), about 1e2-1e4, in the backward error of the
step, far below what Newton needs); stage 2 is Gaussian elimination with partial
pivoting on the whole reduced system (no recursion over the cycle, so no growth like
the product of transfer matrices in condensing to single shooting).
tests/test_periodic_linalg.py checks the backward error against dense LU on random
systems with the solver's sparsity and on the solver's own Jacobians.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack


class SingularJacobian(ArithmeticError):
    """The structured factorisation met a singular stage matrix or reduced band."""


@dataclass
class Blocks:
    """The blocks of a collocation Jacobian (shapes for N intervals, ``m = d nz``).

    ``M (N, m, m)``, ``L (N, m, nz)``, ``G (N, m)``: collocation rows on the points, the
    interval start and the last unknown; ``E0 (N, nz, nz)``, ``E (N, nz, m)``,
    ``F (N, nz, nz)``, ``H (N, nz)``: continuity rows on the start, the points, the next
    start and the last unknown; ``anchor (nz,)`` and ``anchor_last``: the final row on
    y_0 and on the last unknown.
    """

    M: np.ndarray
    L: np.ndarray
    G: np.ndarray
    E0: np.ndarray
    E: np.ndarray
    F: np.ndarray
    H: np.ndarray
    anchor: np.ndarray
    anchor_last: float


class StructuredSolver:
    """Factorisations of collocation Jacobians of one mesh (``N`` intervals, ``d``
    points per interval, ``nz`` unknowns per node).

    Everything that depends on the structure only (the folded ordering, the band
    positions of every block entry) is computed here, once.
    """

    def __init__(self, n_intervals: int, degree: int, nz: int):
        N, d = int(n_intervals), int(degree)
        self.N, self.d, self.nz, self.m = N, d, nz, d * nz
        self.n_w = nz * (d + 1) * N + 1
        half = (N + 1) // 2
        pos = np.empty(N, dtype=np.int64)  # folded position of block k
        for k in range(N):
            pos[k] = 2 * k if k < half else 2 * (N - 1 - k) + 1
        self.pos = pos
        b = nz + 1  # band block: y_k, then the copy xi_k of the last unknown
        self.n = n = b * N
        self.kl = self.ku = 3 * b - 1
        self.ldab = 2 * self.kl + self.ku + 1
        r = np.arange(nz)
        nxt = np.roll(pos, -1)
        rows = pos[:, None] * b + r[None, :]         # continuity rows of block k
        cols_y = pos[:, None] * b + r[None, :]       # y_k
        cols_next = nxt[:, None] * b + r[None, :]    # y_{k+1}
        col_xi = pos * b + nz                        # xi_k
        row_extra = pos * b + nz                     # copy row k (k < N-1), anchor (N-1)

        def band_index(ri, ci):
            # LAPACK band storage: AB[kl + ku + i - j, j] = A[i, j] (row-major flat).
            ri, ci = np.broadcast_arrays(ri, ci)
            if np.any(np.abs(ri - ci) > self.kl):
                raise RuntimeError("bug: a block falls outside the folded band")
            return (self.kl + self.ku + ri - ci) * n + ci

        RI = rows[:, :, None]
        self._idx_phi = band_index(RI, cols_y[:, None, :])       # (N, nz, nz)
        self._idx_f = band_index(RI, cols_next[:, None, :])      # (N, nz, nz)
        self._idx_psi = band_index(rows, col_xi[:, None])        # (N, nz)
        # Copies xi_{k+1} - xi_k = 0 (k < N - 1): constant entries.
        k = np.arange(N - 1)
        self._idx_copy = np.concatenate([band_index(row_extra[k], col_xi[k]),
                                         band_index(row_extra[k], col_xi[k + 1])])
        self._val_copy = np.concatenate([-np.ones(N - 1), np.ones(N - 1)])
        self._idx_anchor = band_index(np.full(nz, row_extra[N - 1]), cols_y[0])
        self._idx_anchor_last = int(band_index(row_extra[N - 1], col_xi[N - 1]))
        self._rows = rows.ravel()                    # band row of continuity row (k, r)
        self._y = cols_y.ravel()                     # band index of y_k[r]
        self._xi = col_xi                            # band index of xi_k
        self._anchor_row = int(row_extra[N - 1])
        self._copy_rows = row_extra[k]

    # -- blocks from a matrix (tests, generic callers) --------------------------------
    def blocks_from_matrix(self, J) -> Blocks:
        """The :class:`Blocks` of a matrix (dense or scipy sparse) with this structure;
        raises ``ValueError`` if it has a nonzero outside the structure."""
        N, d, nz, m = self.N, self.d, self.nz, self.m
        J = sp.coo_matrix(J)
        if J.shape != (self.n_w, self.n_w):
            raise ValueError(f"matrix of shape {J.shape}: expected {(self.n_w,) * 2}")
        i, j, v = J.row, J.col, J.data
        keep = v != 0
        i, j, v = i[keep], j[keep], v[keep]
        stride = (d + 1) * nz
        last = self.n_w - 1
        M = np.zeros((N, m, m))
        L = np.zeros((N, m, nz))
        G = np.zeros((N, m))
        E0 = np.zeros((N, nz, nz))
        E = np.zeros((N, nz, m))
        F = np.zeros((N, nz, nz))
        H = np.zeros((N, nz))
        anchor = np.zeros(nz)
        anchor_last = 0.0
        placed = np.zeros(i.size, bool)
        # Column classes: the last unknown, or (interval, start or point, offset).
        is_last = j == last
        ci = np.where(is_last, -1, j // stride)
        within = np.where(is_last, -1, j % stride)
        start = ~is_last & (within < nz)
        point = ~is_last & (within >= nz)
        # Collocation rows of interval k.
        colloc = i < N * m
        k, a = i // m, i % m
        sel = colloc & point & (ci == k)
        M[k[sel], a[sel], within[sel] - nz] = v[sel]
        placed |= sel
        sel = colloc & start & (ci == k)
        L[k[sel], a[sel], within[sel]] = v[sel]
        placed |= sel
        sel = colloc & is_last
        G[k[sel], a[sel]] = v[sel]
        placed |= sel
        # Continuity rows of interval k.
        cont = ~colloc & (i < N * m + N * nz)
        k, a = (i - N * m) // nz, (i - N * m) % nz
        sel = cont & point & (ci == k)
        E[k[sel], a[sel], within[sel] - nz] = v[sel]
        placed |= sel
        own = cont & start & (ci == k)
        nxt = cont & start & (ci == (k + 1) % N) & ~own  # (N > 1: never both)
        E0[k[own], a[own], within[own]] = v[own]
        F[k[nxt], a[nxt], within[nxt]] = v[nxt]
        placed |= own | nxt
        sel = cont & is_last
        H[k[sel], a[sel]] = v[sel]
        placed |= sel
        # The anchor (last row): on y_0 and the last unknown.
        row_a = i == self.n_w - 1
        sel = row_a & start & (ci == 0)
        anchor[within[sel]] = v[sel]
        placed |= sel
        sel = row_a & is_last
        if np.any(sel):
            anchor_last = float(v[sel].sum())
        placed |= sel
        if not np.all(placed):
            raise ValueError("matrix has nonzeros outside the collocation structure")
        return Blocks(M, L, G, E0, E, F, H, anchor, anchor_last)

    # -- factorisation ----------------------------------------------------------------
    def factor(self, b: Blocks) -> Factorisation:
        """Factorise the matrix of ``b``; raises :class:`SingularJacobian`."""
        with np.errstate(all="ignore"):
            try:
                Minv = np.linalg.inv(b.M)
            except np.linalg.LinAlgError:
                raise SingularJacobian("singular collocation stage matrix") from None
            P = -(Minv @ b.L)                                  # (N, m, nz)
            q = -np.einsum("kij,kj->ki", Minv, b.G)            # (N, m)
            Phi = b.E0 + b.E @ P                               # (N, nz, nz)
            psi = b.H + np.einsum("kij,kj->ki", b.E, q)        # (N, nz)
        if not (np.all(np.isfinite(Phi)) and np.all(np.isfinite(psi))):
            raise SingularJacobian("non-finite condensed blocks")
        ab = np.zeros((self.ldab, self.n))
        flat = ab.reshape(-1)
        flat[self._idx_phi] = Phi
        flat[self._idx_f] = b.F
        flat[self._idx_psi] = psi
        flat[self._idx_copy] = self._val_copy
        flat[self._idx_anchor] = b.anchor
        flat[self._idx_anchor_last] = b.anchor_last
        lu, piv, info = lapack.dgbtrf(ab, self.kl, self.ku, overwrite_ab=True)
        if info != 0:
            raise SingularJacobian(f"singular reduced band (dgbtrf info {info})")
        return Factorisation(self, b, Minv, P, q, lu, piv)


class Factorisation:
    """A factorised collocation Jacobian: :meth:`solve` gives ``J^-1 r``."""

    def __init__(self, s: StructuredSolver, b: Blocks, Minv, P, q, lu, piv):
        self.s, self.b = s, b
        self.Minv, self.P, self.q = Minv, P, q
        self.lu, self.piv = lu, piv

    def solve(self, r: np.ndarray) -> np.ndarray:
        """``x`` with ``J x = r`` (``r`` of length ``n_w``)."""
        s, b = self.s, self.b
        N, nz, m = s.N, s.nz, s.m
        r = np.asarray(r, float)
        rc = r[:N * m].reshape(N, m)
        rd = r[N * m:N * m + N * nz].reshape(N, nz)
        a = np.einsum("kij,kj->ki", self.Minv, rc)            # M^-1 rc
        rhs = np.zeros(s.n)
        rhs[s._rows] = (rd - np.einsum("kij,kj->ki", b.E, a)).ravel()
        rhs[s._anchor_row] = r[-1]
        x, info = lapack.dgbtrs(self.lu, s.kl, s.ku, rhs, self.piv)
        if info != 0:
            raise SingularJacobian(f"dgbtrs info {info}")
        y = x[s._y].reshape(N, nz)
        xi = x[s._xi]                                         # the copies, equal
        X = a + np.einsum("kij,kj->ki", self.P, y) + self.q * xi[:, None]
        out = np.empty(s.n_w)
        body = out[:-1].reshape(N, (s.d + 1) * nz)
        body[:, :nz] = y
        body[:, nz:] = X
        out[-1] = xi[0]
        return out
