"""The structured factorisation of the collocation Jacobian.

The Jacobian of the collocation equations (:mod:`.collocation`) has, in the layout of
:class:`~mountopt.periodic.collocation.CollocationLayout`, this block structure per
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
   ``Phi_k y_k + F_k y_{k+1} + psi_k xi = f_k``. Its corner (``y_{N-1}`` to ``y_0``) is
   removed by a *folded* ordering of the blocks (0, N-1, 1, N-2, ...): every block row
   then couples block columns at most two positions away, so the matrix is banded
   with ``kl = ku = 3 nz - 1`` and is factorised by LAPACK's banded LU with partial
   pivoting (``dgbtrf``). The one dense column (the load torque appears in every
   collocation row) is a border, eliminated by block elimination with a scalar Schur
   complement. The border row is the time wrap ``t(4 pi) = t(0) + T`` (row
   ``time_row`` of the last continuity block) and the time anchor takes its place in
   the band: with the last unknown held fixed, the remaining equations are the
   periodic mechanical state under a given load plus the forward time integration,
   which is regular wherever the load-given problem is. (Taking the anchor as the
   border row instead would leave a singular band: time shifted by a constant
   satisfies every other equation.)

Cost per factorisation: one batched ``m x m`` inversion over N intervals, a few batched
small products and one banded LU of order ``nz N`` with bandwidth ``3 nz - 1``: for the
default mesh (N = 60, d = 4, nz = 6) about 1.5 Mflop, against CSparse's general sparse
LU of the 1801-unknown system. A factorisation is reused for further right-hand sides
(simplified Newton): :meth:`Factorisation.solve` costs only batched mat-vecs and one
banded back-substitution.

Stability: stage 1 inverts the well-conditioned stage matrices; stage 2 is Gaussian
elimination with partial pivoting on a banded matrix (no recursion over the cycle, so
no growth like the product of transfer matrices in condensing to single shooting);
the bordering is stable when the band part is well conditioned, which holds away from
turning points of the load-speed curve. tests/test_periodic_linalg.py checks the
solves against dense LU on random systems with the solver's sparsity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack


class SingularJacobian(ArithmeticError):
    """The structured factorisation met a singular block, band or Schur complement."""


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
    points per interval, ``nz`` unknowns per node), with the border row taken from row
    ``border_row`` (the time row) of the last continuity block.

    Everything that depends on the structure only (the folded ordering, the band
    positions of every block entry) is computed here, once.
    """

    def __init__(self, n_intervals: int, degree: int, nz: int, border_row: int):
        N, d = int(n_intervals), int(degree)
        self.N, self.d, self.nz, self.m = N, d, nz, d * nz
        self.n_w = nz * (d + 1) * N + 1
        self.border_row = int(border_row)
        half = (N + 1) // 2
        pos = np.empty(N, dtype=np.int64)  # folded position of block k
        for k in range(N):
            pos[k] = 2 * k if k < half else 2 * (N - 1 - k) + 1
        self.pos = pos
        n = nz * N
        self.n = n
        self.kl = self.ku = 3 * nz - 1
        self.ldab = 2 * self.kl + self.ku + 1
        r = np.arange(nz)
        # Band rows of continuity block k = rows pos(k) nz + r; the border row (block
        # N-1, row border_row) is replaced by the anchor in the band.
        rows = pos[:, None] * nz + r[None, :]  # (N, nz)
        cols_k = pos[:, None] * nz + r[None, :]
        cols_next = np.roll(pos, -1)[:, None] * nz + r[None, :]
        self._rows = rows
        self._cols_k, self._cols_next = cols_k, cols_next
        keep = np.ones((N, nz), bool)
        keep[N - 1, self.border_row] = False
        self._keep = keep

        def band_index(ri, ci):
            # LAPACK band storage: AB[kl + ku + i - j, j] = A[i, j] (row-major flat).
            off = self.kl + self.ku + ri - ci
            if np.any(np.abs(ri - ci) > self.kl):
                raise RuntimeError("bug: a block falls outside the folded band")
            return off * n + ci

        # (N, nz, nz) flat band indices of Phi_k (rows of block k x cols of y_k) and
        # of F_k (x cols of y_{k+1}); entries of the border row map to -1.
        RI = rows[:, :, None]
        self._idx_phi = band_index(RI, cols_k[:, None, :])
        self._idx_f = band_index(RI, cols_next[:, None, :])
        self._idx_phi[~keep] = -1
        self._idx_f[~keep] = -1
        self._anchor_row = int(rows[N - 1, self.border_row])
        self._idx_anchor = band_index(np.full(nz, self._anchor_row), cols_k[0])
        # Where the band's solution entries go: y_k = x[pos(k) nz + r].
        self._y_from_band = cols_k.ravel()  # band index of y_k[r], (N nz,) in k-major
        self._f_to_band = rows.ravel()      # band row of continuity row (k, r)

    # -- blocks from a matrix (tests, generic callers) --------------------------------
    def blocks_from_matrix(self, J) -> Blocks:
        """The :class:`Blocks` of a matrix (dense or scipy sparse) with this structure;
        raises ``ValueError`` if it has a nonzero outside the structure."""
        N, d, nz, m = self.N, self.d, self.nz, self.m
        J = sp.csr_matrix(J)
        if J.shape != (self.n_w, self.n_w):
            raise ValueError(f"matrix of shape {J.shape}: expected {(self.n_w,) * 2}")
        stride = (d + 1) * nz
        D = np.asarray(J.todense())
        seen = np.zeros(D.shape, bool)
        M = np.empty((N, m, m))
        L = np.empty((N, m, nz))
        G = np.empty((N, m))
        E0 = np.empty((N, nz, nz))
        E = np.empty((N, nz, m))
        F = np.empty((N, nz, nz))
        H = np.empty((N, nz))
        last = self.n_w - 1
        for k in range(N):
            rc = slice(k * m, (k + 1) * m)
            rd = slice(N * m + k * nz, N * m + (k + 1) * nz)
            c0 = slice(k * stride, k * stride + nz)
            cx = slice(k * stride + nz, (k + 1) * stride)
            k1 = (k + 1) % N
            cn = slice(k1 * stride, k1 * stride + nz)
            M[k], L[k], G[k] = D[rc, cx], D[rc, c0], D[rc, last]
            E0[k], E[k], F[k], H[k] = D[rd, c0], D[rd, cx], D[rd, cn], D[rd, last]
            for rs in (rc, rd):
                for cs in (c0, cx):
                    seen[rs, cs] = True
                seen[rs, last] = True
            seen[rd, cn] = True
        anchor = D[-1, :nz].copy()
        seen[-1, :nz] = seen[-1, last] = True
        if np.any(D[~seen] != 0):
            raise ValueError("matrix has nonzeros outside the collocation structure")
        return Blocks(M, L, G, E0, E, F, H, anchor, float(D[-1, last]))

    # -- factorisation ----------------------------------------------------------------
    def factor(self, b: Blocks) -> Factorisation:
        """Factorise the matrix of ``b``; raises :class:`SingularJacobian`."""
        N, nz = self.N, self.nz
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
        keep = self._keep
        flat[self._idx_phi[keep]] = Phi[keep]
        flat[self._idx_f[keep]] = b.F[keep]
        flat[self._idx_anchor] = b.anchor
        lu, piv, info = lapack.dgbtrf(ab, self.kl, self.ku, overwrite_ab=True)
        if info != 0:
            raise SingularJacobian(f"singular reduced band (dgbtrf info {info})")
        # Border column (coefficients of xi in the band rows) and border row.
        col = np.empty(self.n)
        col[self._f_to_band] = psi.ravel()
        col[self._anchor_row] = b.anchor_last
        br = self.border_row
        row_k = Phi[N - 1, br]       # on y_{N-1}
        row_next = b.F[N - 1, br]    # on y_0
        corner = float(psi[N - 1, br])
        xb, info = lapack.dgbtrs(lu, self.kl, self.ku, col, piv)
        if info != 0:
            raise SingularJacobian(f"dgbtrs info {info}")
        yb = xb[self._y_from_band].reshape(N, nz)
        schur = corner - row_k @ yb[N - 1] - row_next @ yb[0]
        scale = abs(corner) + np.abs(row_k) @ np.abs(yb[N - 1]) + np.abs(row_next) @ np.abs(yb[0])
        if not np.isfinite(schur) or abs(schur) <= 1e-14 * max(scale, 1e-300):
            raise SingularJacobian("singular border (Schur complement)")
        return Factorisation(self, b, Minv, P, q, lu, piv, yb, row_k, row_next, schur)


class Factorisation:
    """A factorised collocation Jacobian: :meth:`solve` gives ``J^-1 r``."""

    def __init__(self, s: StructuredSolver, b: Blocks, Minv, P, q, lu, piv, yb, row_k,
                 row_next, schur):
        self.s, self.b = s, b
        self.Minv, self.P, self.q = Minv, P, q
        self.lu, self.piv, self.yb = lu, piv, yb
        self.row_k, self.row_next, self.schur = row_k, row_next, schur

    def solve(self, r: np.ndarray) -> np.ndarray:
        """``x`` with ``J x = r`` (``r`` of length ``n_w``)."""
        s, b = self.s, self.b
        N, nz, m = s.N, s.nz, s.m
        r = np.asarray(r, float)
        rc = r[:N * m].reshape(N, m)
        rd = r[N * m:N * m + N * nz].reshape(N, nz)
        ra = r[-1]
        a = np.einsum("kij,kj->ki", self.Minv, rc)            # M^-1 rc
        f = rd - np.einsum("kij,kj->ki", b.E, a)              # reduced right-hand side
        rhs = np.empty(s.n)
        rhs[s._f_to_band] = f.ravel()
        br = s.border_row
        g = f[N - 1, br]
        rhs[s._anchor_row] = ra
        xf, info = lapack.dgbtrs(self.lu, s.kl, s.ku, rhs, self.piv)
        if info != 0:
            raise SingularJacobian(f"dgbtrs info {info}")
        yf = xf[s._y_from_band].reshape(N, nz)
        xi = (g - self.row_k @ yf[N - 1] - self.row_next @ yf[0]) / self.schur
        y = yf - xi * self.yb
        X = a + np.einsum("kij,kj->ki", self.P, y) + self.q * xi
        out = np.empty(s.n_w)
        body = out[:-1].reshape(N, (s.d + 1) * nz)
        body[:, :nz] = y
        body[:, nz:] = X
        out[-1] = xi
        return out
