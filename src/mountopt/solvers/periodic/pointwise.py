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
NLP (:mod:`mountopt.design.structured`, ``v = (scaled z, scaled load, design
variables)``, blocks scattered into CasADi MX sparsities). Both map the point
Functions over the mesh with CasADi ``map`` (serial: the per-point code runs in a
loop, compiled once when JIT is on, :mod:`mountopt.infra.compiled`).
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


@dataclass
class FixedPart:
    """``phi(v, f) = post(v, pre(f))``: the subexpressions of ``phi`` that depend only on
    the fixed inputs ``f`` computed once by ``pre``.

    ``pre`` (SX column, expressions of the fixed symbols) and ``symbols`` (SX column,
    the same length): the hoisted values and the symbols that stand for them in
    ``post`` (an SX expression of the varying symbols and ``symbols``).
    """

    pre: ca.SX
    symbols: ca.SX
    post: ca.SX


def split_fixed(phi: ca.SX, varying: list[ca.SX], fixed: list[ca.SX]) -> FixedPart:
    """Hoist out of ``phi`` every largest subexpression that depends on ``fixed``
    symbols only (partial evaluation).

    In Newton's iterations on the collocation equations the crank angle of each point
    and the parameters stay fixed, and about 90 % of the model's transcendental
    operations (the crank train's kinematics, the gas forces) depend on nothing else;
    evaluating them once per solve instead of once per residual and Jacobian makes
    both several times cheaper. The operations are the same, in the same order: the
    values agree to the last bit up to the compiler's contractions.
    """
    var = {e.element_hash() for s in varying for e in ca.vertsplit(ca.vec(s))}
    fix = {e.element_hash() for s in fixed for e in ca.vertsplit(ca.vec(s))}
    depends: dict[int, bool] = {}
    rebuilt: dict[int, ca.SX] = {}
    pre: list[ca.SX] = []
    syms: list[ca.SX] = []

    def visit(root: ca.SX) -> None:
        stack = [(root, False)]
        while stack:
            e, expanded = stack.pop()
            h = e.element_hash()
            if h in depends:
                continue
            if e.is_symbolic():
                if h not in var and h not in fix:
                    raise ValueError(f"split_fixed: free symbol {e} in neither set")
                depends[h] = h in var
            elif e.is_constant():
                depends[h] = False
            elif not expanded:
                stack.append((e, True))
                stack.extend((e.dep(i), False) for i in range(e.n_dep()))
            else:
                depends[h] = any(depends[e.dep(i).element_hash()] for i in range(e.n_dep()))

    def build(root: ca.SX) -> ca.SX:
        stack = [(root, False)]
        while stack:
            e, expanded = stack.pop()
            h = e.element_hash()
            if h in rebuilt:
                continue
            if e.is_constant() or (e.is_symbolic() and depends[h]):
                rebuilt[h] = e
            elif not depends[h]:
                s = ca.SX.sym(f"f{len(syms)}")
                pre.append(e)
                syms.append(s)
                rebuilt[h] = s
            elif not expanded:
                stack.append((e, True))
                stack.extend((e.dep(i), False) for i in range(e.n_dep()))
            else:
                args = [rebuilt[e.dep(i).element_hash()] for i in range(e.n_dep())]
                rebuilt[h] = (ca.SX.unary(e.op(), args[0]) if len(args) == 1
                              else ca.SX.binary(e.op(), args[0], args[1]))
        return rebuilt[root.element_hash()]

    elements = ca.vertsplit(ca.vec(phi))
    for e in elements:
        visit(e)
    post = ca.vertcat(*[build(e) for e in elements])
    return FixedPart(ca.vertcat(*pre) if pre else ca.SX(0, 1),
                     ca.vertcat(*syms) if syms else ca.SX(0, 1), ca.reshape(post, phi.shape))
