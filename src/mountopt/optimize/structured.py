"""Exact derivatives of the design NLP that exploit the collocation structure.

The collocation equations of an operating point are ``R(w, p) = A w + b + Phi(w, p)``:
an affine part (collocation, continuity, periodicity, speed condition) plus, at each
collocation point i, the scaled dynamics ``Phi_i = -h inv_scale [xdot(x_i, p, u); 1]
/ omega_i``, which depends only on that point's states, the load torque and the
design variables. So

* the constraint Jacobian is the constant ``A`` plus one small dense block per point,
* the Hessian of the Lagrangian gets one small dense block per point
  (``sum_r lambda_ir d2 Phi_ir``),

each block from a per-point SX Function mapped over the points and scattered with a
known sparsity. CasADi's generic MX derivatives of the whole NLP colour the full
matrices instead and push every colour through every point (about 4x the work per
point, 8 or more colours). The rest of the NLP (metric epigraphs, means, static and
modal constraints: cheap) keeps CasADi's generic derivatives.

The NLP's values still come from ``CollocationSolver.residual`` itself; only the
derivatives use the per-point reconstruction, and it is checked when built: ``R -
Phi`` must be affine (second differences zero to rounding along random directions)
and ``A`` must reproduce its first differences. If the check fails (the collocation
transcription changed), :class:`StructureError` is raised and the caller falls back
to the generic derivatives.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..compiled import CompileError, compile_functions
from ..periodic import CollocationSolver
from .design import DesignVariable

#: How the per-point derivative Functions are mapped ("thread", (2,) halves their wall
#: time on two idle cores; serial is the default: the same CPU time, no contention).
MAP_MODE, MAP_ARGS = "serial", ()


class StructureError(RuntimeError):
    """The per-point reconstruction does not match the collocation equations."""


def _nz(solver: CollocationSolver) -> int:
    return int(getattr(solver, "nz", solver.n_per // (solver.d + 1)))


def point_functions(solver: CollocationSolver, variables: list[DesignVariable],
                    p0: np.ndarray) -> tuple[ca.Function, ca.Function, ca.Function,
                                             ca.Sparsity, ca.Sparsity]:
    """Per collocation point: ``phi``, its Jacobian and its Lagrangian Hessian.

    Inputs ``zt`` (scaled z of the point), ``theta``, ``lt`` (scaled load), ``s``
    (unit design variables) [, ``lam`` (multipliers of the point's rows)]; outputs the
    structural nonzeros (column vectors) of ``d phi / d v`` and of the lower triangle
    of ``d2 (lam' phi) / d v2``, ``v = (zt, lt, s)``, with their sparsity patterns.
    """
    model = solver.model
    nz = _nz(solver)
    nm = nz - 1
    iw = int(getattr(solver, "_iw", 2))
    nv = len(variables)
    w_scale = np.asarray(solver.variable_scale(), float)
    zscale = w_scale[:nz]
    if not np.allclose(w_scale[:-1].reshape(-1, nz), zscale, rtol=0, atol=0):
        raise StructureError("variable scale differs between nodes")
    lscale = float(w_scale[-1])
    coef = solver.h / np.asarray(solver._scales(model), float).ravel()
    if coef.size != nz:
        raise StructureError("residual scale size != state size")
    zt = ca.SX.sym("zt", nz)
    theta = ca.SX.sym("theta")
    lt = ca.SX.sym("lt")
    s = ca.SX.sym("s", nv)
    lam = ca.SX.sym("lam", nz)
    z = zt * ca.DM(zscale)
    entries = [ca.SX(float(v)) for v in p0]
    for i, var in enumerate(variables):
        entries[model.param_index(var.key)] = var.from_unit(s[i])
    p = ca.vertcat(*entries)
    nu = model.dynamics.size1_in(2)
    u = ca.vertcat(lt * lscale, ca.SX.zeros(nu - 1))
    x = ca.vertcat(theta, z[:nm])
    xdot = model.dynamics(x, p, u)
    phi = -ca.DM(coef) * ca.vertcat(xdot[1:], 1) / z[iw]
    v = ca.vertcat(zt, lt, s)
    J = ca.jacobian(phi, v)
    H = ca.tril(ca.hessian(ca.dot(lam, phi), v)[0])
    opts = {"cse": True}
    f_phi = ca.Function("colloc_phi", [zt, theta, lt, s], [phi],
                        ["zt", "theta", "lt", "s"], ["phi"], opts)
    f_jac = ca.Function("colloc_jac", [zt, theta, lt, s], [ca.vertcat(*J.nonzeros())],
                        ["zt", "theta", "lt", "s"], ["jac"], opts)
    f_hess = ca.Function("colloc_hess", [zt, theta, lt, s, lam],
                         [ca.vertcat(*H.nonzeros())],
                         ["zt", "theta", "lt", "s", "lam"], ["hess"], opts)
    return f_phi, f_jac, f_hess, J.sparsity(), H.sparsity()


class CollocationDerivatives:
    """Structured Jacobian and Hessian of the collocation rows of a design NLP.

    ``blocks``: per operating point, (offset of its unknowns in ``x``, its residual
    expression); the residuals are the first rows of ``g``, in this order, and the
    design variables are ``x[:nv]``. ``lam`` (MX) holds the multipliers of those rows.
    ``jit``: evaluate the per-point Jacobian and Hessian by compiled C code
    (:mod:`mountopt.compiled`, cached on disk); if that fails, :attr:`jit_notice` says
    why and the interpreted Functions are used.
    """

    def __init__(self, solver: CollocationSolver, variables: list[DesignVariable],
                 p0: np.ndarray, x: ca.MX, x0: np.ndarray, lam: ca.MX,
                 blocks: list[tuple[int, ca.MX]], jit: bool = False):
        nz = _nz(solver)
        nv = len(variables)
        n_x = x.shape[0]
        res = ca.vertcat(*[b for _, b in blocks])
        n_rows = res.shape[0]
        n_res = n_rows // len(blocks)
        if lam.shape[0] != n_rows or any(b.shape[0] != n_res for _, b in blocks):
            raise StructureError("residual blocks of unequal size")
        f_phi, f_jac, f_hess, sp_j, sp_h = point_functions(solver, variables, p0)
        self.jit_notice, self.jit_compiled = None, 0
        if jit:
            try:
                (f_jac, f_hess), self.jit_compiled = compile_functions([f_jac, f_hess])
            except CompileError as err:
                self.jit_notice = str(err)
        self.functions = (f_phi, f_jac, f_hess)
        n_pts = solver.N * solver.d
        col_idx = np.asarray(solver.col_idx)
        theta_col = np.asarray(solver.theta_nodes)[col_idx]
        # Global indices of v = (zt, lt, s) and of the rows, per point, all ops.
        v_idx, r_idx = [], []
        for j, (x_off, _) in enumerate(blocks):
            for q in range(n_pts):
                zi = x_off + col_idx[q] * nz + np.arange(nz)
                v_idx.append(np.concatenate([zi, [x_off + solver.n_w - 1], np.arange(nv)]))
                r_idx.append(j * n_res + q * nz + np.arange(nz))
        v_idx, r_idx = np.array(v_idx), np.array(r_idx)  # (Q, len(v)), (Q, nz)
        Q = v_idx.shape[0]
        self.n_points = Q
        theta = ca.DM(np.tile(theta_col, len(blocks))).T
        ZT = ca.reshape(x[v_idx[:, :nz].ravel().tolist()], nz, Q)
        LT = ca.reshape(x[v_idx[:, nz].tolist()], 1, Q)
        S = ca.repmat(x[:nv], 1, Q)
        LAM = ca.reshape(lam[r_idx.ravel().tolist()], nz, Q)
        args = (ZT, theta, LT, S)
        # -- Jacobian: per-point blocks, a permutation of their nonzeros ---------------
        jr, jc = (np.array(a, dtype=np.int64) for a in sp_j.get_triplet())
        rows, cols = r_idx[:, jr].ravel(), v_idx[:, jc].ravel()  # point-major
        order = np.lexsort((rows, cols))  # column-major (CCS) order
        sp_pt = ca.Sparsity.triplet(n_rows, n_x, rows[order].tolist(), cols[order].tolist())
        if sp_pt.nnz() != rows.size:
            raise StructureError("per-point Jacobian blocks overlap")
        jvals = ca.vec(f_jac.map(Q, MAP_MODE, *MAP_ARGS)(*args))
        J_pt = ca.MX(sp_pt, jvals[order.tolist()])
        # -- Hessian: lower-triangle blocks -> upper triangle, duplicates summed -------
        hr, hc = (np.array(a, dtype=np.int64) for a in sp_h.get_triplet())
        gi, gj = v_idx[:, hr].ravel(), v_idx[:, hc].ravel()
        ui, uj = np.minimum(gi, gj), np.maximum(gi, gj)
        keys = uj * n_x + ui  # column-major order of the upper triangle
        uniq, inverse = np.unique(keys, return_inverse=True)
        summ = ca.DM(ca.Sparsity.triplet(uniq.size, keys.size, inverse.tolist(),
                                         list(range(keys.size))), 1.0)
        hvals = summ @ ca.vec(f_hess.map(Q, MAP_MODE, *MAP_ARGS)(*args, LAM))
        self.H = ca.MX(ca.Sparsity.triplet(n_x, n_x, (uniq % n_x).tolist(),
                                           (uniq // n_x).tolist()), hvals)
        # -- the affine part A, and the check that R - Phi is affine -------------------
        place = ca.DM(ca.Sparsity.triplet(n_rows, Q * nz, r_idx.ravel().tolist(),
                                          list(range(Q * nz))), 1.0)
        affine = res - place @ ca.vec(f_phi.map(Q, "serial")(*args))
        f_aff = ca.Function("affine", [x], [affine, res])
        A = ca.sparsify(ca.Function("affine_jac", [x], [ca.jacobian(affine, x)])(x0))
        e0, r0 = (np.array(v).ravel() for v in f_aff(x0))
        rng = np.random.default_rng(0)
        used = np.unique(v_idx)
        for _ in range(2):
            d = np.zeros(n_x)
            d[used] = 0.05 * rng.standard_normal(used.size)
            ep, rp = f_aff(x0 + d)
            em, rm = f_aff(x0 - d)
            ep, em = np.array(ep).ravel(), np.array(em).ravel()
            second = np.max(np.abs(ep + em - 2 * e0))
            second_r = np.max(np.abs(np.array(rp).ravel() + np.array(rm).ravel() - 2 * r0))
            first = np.max(np.abs(0.5 * (ep - em) - np.array(A @ ca.DM(d)).ravel()))
            tol = 1e-7 * second_r + 1e-11
            if not (np.isfinite(second) and second <= tol
                    and first <= 1e-9 * (1 + np.max(np.abs(ep - em)))):
                raise StructureError(
                    "collocation residual minus per-point dynamics is not affine (second "
                    f"difference {second:.2e} > {tol:.2e} or first {first:.2e})")
        self.J = J_pt + A
