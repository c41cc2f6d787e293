"""Per-point derivatives of the collocation equations, shared by Newton and the optimiser.

The collocation residual (:mod:`.collocation`) is ``R(w) = A w + c target + sum_i E_i
phi(z_i, theta_i, load, p)``: a constant sparse part plus, at each collocation point
i, the scaled dynamics ``phi``, which depends only on that point's unknowns, the load
and the parameters. Every derivative of R is therefore the constant ``A`` plus one
small dense block per point. This module builds those blocks once, as small SX
Functions of *one* point (their size, and so their compile time, does not grow with
the mesh), and says where their entries go in the global matrices:

* :func:`point_derivatives`: ``phi`` of one point and the structural nonzeros of its
  Jacobian (and optionally of the lower triangle of its Lagrangian Hessian
  ``d2 (lam' phi) / dv2``) with respect to chosen variables ``v``;
* :func:`scatter` : the global (row, column) of every nonzero of every point's block,
  point-major, from the per-point row and variable indices.

Users: the periodic Newton solver (:class:`~.collocation.CollocationSolver`, ``v = (z,
load)``, blocks scattered into the stage matrices of :mod:`.linalg`) and the design
NLP (:mod:`mountopt.optimize.structured`, ``v = (scaled z, scaled load, design
variables)``, blocks scattered into CasADi MX sparsities). Both map the point
Functions over the mesh with CasADi ``map`` (serial: the per-point code runs in a
loop, compiled once when JIT is on, :mod:`mountopt.compiled`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass
class PointDerivatives:
    """Per-point Functions and the sparsity of their blocks.

    ``phi(args) -> phi``; ``jac(args) -> nonzeros of d phi / d v`` (column vector, in
    the order of ``jac_sparsity``); ``hess(args, lam) -> nonzeros of the lower
    triangle of d2 (lam' phi) / d v2`` (or None).
    """

    phi: ca.Function
    jac: ca.Function
    jac_sparsity: ca.Sparsity
    hess: ca.Function | None = None
    hess_sparsity: ca.Sparsity | None = None

    def jac_triplets(self) -> tuple[np.ndarray, np.ndarray]:
        """(row, variable) of each Jacobian nonzero within the point block."""
        r, c = self.jac_sparsity.get_triplet()
        return np.asarray(r, np.int64), np.asarray(c, np.int64)

    def hess_triplets(self) -> tuple[np.ndarray, np.ndarray]:
        r, c = self.hess_sparsity.get_triplet()
        return np.asarray(r, np.int64), np.asarray(c, np.int64)


def point_derivatives(phi: ca.SX, v: ca.SX, args: list[ca.SX], names: list[str],
                      prefix: str, hessian: bool = False) -> PointDerivatives:
    """The per-point Functions of ``phi`` (an SX expression of ``args``) and its
    derivatives with respect to ``v`` (an SX vector of symbols among ``args`` or
    expressions of them). With ``hessian`` the Lagrangian Hessian block is added,
    with an extra input ``lam`` (multipliers of phi's rows)."""
    opts = {"cse": True}
    J = ca.jacobian(phi, v)
    f_phi = ca.Function(f"{prefix}_phi", args, [phi], names, ["phi"], opts)
    f_jac = ca.Function(f"{prefix}_jac", args, [ca.vertcat(*J.nonzeros())], names,
                        ["jac"], opts)
    out = PointDerivatives(f_phi, f_jac, J.sparsity())
    if hessian:
        lam = ca.SX.sym("lam", phi.shape[0])
        H = ca.tril(ca.hessian(ca.dot(lam, phi), v)[0])
        out.hess = ca.Function(f"{prefix}_hess", [*args, lam],
                               [ca.vertcat(*H.nonzeros())], [*names, "lam"], ["hess"], opts)
        out.hess_sparsity = H.sparsity()
    return out


def scatter(rows: np.ndarray, cols: np.ndarray, block_rows: np.ndarray,
            block_cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Global (row, column) of every block nonzero, point-major.

    ``rows (Q, nr)``: global row of each of a point's block rows; ``cols (Q, nv)``:
    global column of each block variable; ``block_rows``, ``block_cols``: the
    nonzeros' positions within a block. Entry ``q nnz + e`` of the result is nonzero
    e of point q, the order in which a mapped ``jac`` Function returns them.
    """
    return rows[:, block_rows].ravel(), cols[:, block_cols].ravel()
