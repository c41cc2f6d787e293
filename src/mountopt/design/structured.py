"""Exact derivatives of the design NLP that exploit the collocation structure.

The collocation equations of an operating point have the public structure of
:mod:`mountopt.solvers.periodic.collocation`: ``R(w) = A w + c T + sum_i E_i phi(z_i, theta_i,
load, p)``, an affine part plus, at each collocation point i, the scaled dynamics
``phi`` (:meth:`CollocationSolver.point_residual`), which depends only on that
point's unknowns, the load torque and the design variables. So

* the constraint Jacobian is the constant ``A`` plus one small dense block per point,
* the Hessian of the Lagrangian gets one small dense block per point
  (``sum_r lambda_ir d2 phi_ir``),

each block from a per-point SX Function mapped over the points and scattered with a
known sparsity (:meth:`CollocationLayout.point_unknowns`, ``point_rows``): the same
per-point derivative code as the periodic Newton solver's
(:mod:`mountopt.solvers.periodic.pointwise`), here with respect to the NLP's scaled unknowns
and the design variables. CasADi's
generic MX derivatives of the whole NLP colour the full matrices instead and push
every colour through every point (about 4x the work per point, 8 or more colours).
The rest of the NLP (metric epigraphs, means, static and modal constraints: cheap)
keeps CasADi's generic derivatives. tests/test_optimize_speedups.py checks both
against CasADi's own derivatives of the whole NLP.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mountopt.design.design import DesignVariable, design_parameters
from mountopt.infra.compiled import CompileError, compile_functions
from mountopt.infra.fncache import cached
from mountopt.solvers.periodic import CollocationSolver
from mountopt.solvers.periodic.pointwise import point_derivatives, scatter

#: How the per-point derivative Functions are mapped ("thread", (2,) halves their wall
#: time on two idle cores; serial is the default: the same CPU time, no contention).
MAP_MODE, MAP_ARGS = "serial", ()


def point_functions(solver: CollocationSolver, variables: list[DesignVariable],
                    p0: np.ndarray, follow: dict | None = None
                    ) -> tuple[ca.Function, ca.Function, ca.Function, ca.Sparsity,
                               ca.Sparsity]:
    """Per collocation point: ``phi``, its Jacobian and its Lagrangian Hessian.

    Inputs ``zt`` (scaled z of the point), ``theta``, ``lt`` (scaled load), ``s``
    (unit design variables), ``mult``, ``add`` (the point's scenario: parameters
    ``p(s) * mult + add``) [, ``lam`` (multipliers of the point's rows)]; outputs the
    structural nonzeros (column vectors) of ``d phi / d v`` and of the lower triangle
    of ``d2 (lam' phi) / d v2``, ``v = (zt, lt, s)``, with their sparsity patterns.
    """
    model, nz = solver.model, solver.layout.nz
    nv = len(variables)
    w_scale = np.asarray(solver.variable_scale(), float)
    zscale, lscale = w_scale[:nz], float(w_scale[-1])
    zt = ca.SX.sym("zt", nz)
    theta = ca.SX.sym("theta")
    lt = ca.SX.sym("lt")
    s = ca.SX.sym("s", nv)
    n_p = len(p0)
    mult, add = ca.SX.sym("mult", n_p), ca.SX.sym("add", n_p)
    p = design_parameters(model, variables, s, follow, base=p0) * mult + add
    phi = solver.point_residual()(zt * ca.DM(zscale), theta, lt * lscale, p)
    args, names = [zt, theta, lt, s, mult, add], ["zt", "theta", "lt", "s", "mult", "add"]

    def derive() -> list:
        pd = point_derivatives(phi, ca.vertcat(zt, lt, s), args, names, "colloc",
                               hessian=True)
        return [pd.phi, pd.jac, pd.hess, pd.jac_sparsity, pd.hess_sparsity]

    # Keyed by phi as a function of the point's inputs: the model, the design
    # variables and their bounds, the scaling (fncache).
    return tuple(cached("colloc_point", [ca.Function("colloc_key", args, [phi])], derive))


class CollocationDerivatives:
    """Structured Jacobian and Hessian of the collocation rows of a design NLP.

    ``blocks``: per case (operating point and scenario), (offset of its scaled unknowns
    ``w / w_scale`` in ``x``, its residual expression in speed mode, the scenario's
    ``mult`` and ``add`` vectors); the residuals are the first rows of ``g``, in this
    order, and the design variables are ``x[:nv]``. ``lam`` (MX) holds
    the multipliers of those rows.
    ``jit``: evaluate the per-point Jacobian and Hessian by compiled C code
    (:mod:`mountopt.infra.compiled`, cached on disk); if that fails, :attr:`jit_notice` says
    why and the interpreted Functions are used.
    """

    def __init__(self, solver: CollocationSolver, variables: list[DesignVariable],
                 p0: np.ndarray, x: ca.MX, lam: ca.MX, blocks: list[tuple],
                 jit: bool = False, follow: dict | None = None):
        lay = solver.layout
        nz = lay.nz
        nv = len(variables)
        n_x = x.shape[0]
        res = ca.vertcat(*[b[1] for b in blocks])
        n_rows = res.shape[0]
        n_res = n_rows // len(blocks)
        if lam.shape[0] != n_rows or any(b[1].shape[0] != n_res for b in blocks):
            raise RuntimeError("bug: collocation residual blocks of unequal size")
        f_phi, f_jac, f_hess, sp_j, sp_h = point_functions(solver, variables, p0, follow)
        self.jit_notice, self.jit_compiled = None, 0
        if jit:
            try:
                (f_jac, f_hess), self.jit_compiled = compile_functions([f_jac, f_hess])
            except CompileError as err:
                self.jit_notice = str(err)
        self.functions = (f_phi, f_jac, f_hess)
        n_pts = lay.n_points
        theta_col = lay.theta_nodes[lay.col_idx]
        # Global indices of v = (zt, lt, s) and of the rows, per point, all ops.
        pu, pr = lay.point_unknowns(), lay.point_rows()
        v_idx = np.vstack([np.hstack([x_off + pu, np.full((n_pts, 1), x_off + lay.last),
                                      np.tile(np.arange(nv), (n_pts, 1))])
                           for x_off, *_ in blocks])
        r_idx = np.vstack([j * n_res + pr for j in range(len(blocks))])  # (Q, nz)
        Q = v_idx.shape[0]
        self.n_points = Q
        theta = ca.DM(np.tile(theta_col, len(blocks))).T
        ZT = ca.reshape(x[v_idx[:, :nz].ravel().tolist()], nz, Q)
        LT = ca.reshape(x[v_idx[:, nz].tolist()], 1, Q)
        S = ca.repmat(x[:nv], 1, Q)
        MULT = ca.horzcat(*[ca.repmat(ca.DM(b[2]), 1, n_pts) for b in blocks])
        ADD = ca.horzcat(*[ca.repmat(ca.DM(b[3]), 1, n_pts) for b in blocks])
        LAM = ca.reshape(lam[r_idx.ravel().tolist()], nz, Q)
        args = (ZT, theta, LT, S, MULT, ADD)
        # -- Jacobian: per-point blocks, a permutation of their nonzeros ---------------
        jr, jc = (np.array(a, dtype=np.int64) for a in sp_j.get_triplet())
        rows, cols = scatter(r_idx, v_idx, jr, jc)  # point-major
        order = np.lexsort((rows, cols))  # column-major (CCS) order
        sp_pt = ca.Sparsity.triplet(n_rows, n_x, rows[order].tolist(), cols[order].tolist())
        if sp_pt.nnz() != rows.size:
            raise RuntimeError("bug: per-point Jacobian blocks overlap")
        jvals = ca.vec(f_jac.map(Q, MAP_MODE, *MAP_ARGS)(*args))
        J_pt = ca.MX(sp_pt, jvals[order.tolist()])
        # -- Hessian: lower-triangle blocks -> upper triangle, duplicates summed -------
        hr, hc = (np.array(a, dtype=np.int64) for a in sp_h.get_triplet())
        gi, gj = scatter(v_idx, v_idx, hr, hc)
        ui, uj = np.minimum(gi, gj), np.maximum(gi, gj)
        keys = uj * n_x + ui  # column-major order of the upper triangle
        uniq, inverse = np.unique(keys, return_inverse=True)
        summ = ca.DM(ca.Sparsity.triplet(uniq.size, keys.size, inverse.tolist(),
                                         list(range(keys.size))), 1.0)
        hvals = summ @ ca.vec(f_hess.map(Q, MAP_MODE, *MAP_ARGS)(*args, LAM))
        self.H = ca.MX(ca.Sparsity.triplet(n_x, n_x, (uniq % n_x).tolist(),
                                           (uniq // n_x).tolist()), hvals)
        # -- the affine part: the solver's A in the NLP's scaled unknowns, per block -----
        A_w, _ = solver.affine("speed")
        A_w = A_w @ ca.diag(ca.DM(solver.variable_scale()))
        ar, ac = (np.array(t, dtype=np.int64) for t in A_w.sparsity().get_triplet())
        av = np.array(A_w.nonzeros())
        rows_a = np.concatenate([j * n_res + ar for j in range(len(blocks))])
        cols_a = np.concatenate([x_off + ac for x_off, *_ in blocks])
        A = ca.DM(ca.Sparsity.triplet(n_rows, n_x, rows_a.tolist(), cols_a.tolist()),
                  np.tile(av, len(blocks)))
        self.J = J_pt + A


def rest_derivatives(x: ca.MX, p: ca.MX, f: ca.MX, g_rest: ca.MX, lam_f: ca.MX,
                     lam_g: ca.MX) -> tuple[ca.MX, ca.MX]:
    """Jacobian of ``g_rest`` and upper triangle of the Hessian of ``lam_f f + lam_g'
    g_rest`` (the NLP's rows other than the collocation equations), from an SX copy.

    Those rows (metric epigraphs and sums over the 480 samples, static, modal and user
    constraints) are built as MX graphs around mapped output Functions; CasADi's MX AD
    colours the whole NLP and cannot see the structural zeros inside the maps (an
    output at a sample is nearly linear in the interpolated states), so it took
    ~120 ms per Hessian and ~90 ms per Jacobian (one speed, k and c free). Expanded
    to SX and differentiated symbolically they cost ~1-2 ms each, same values to
    rounding; the expansion and differentiation cost ~0.4 s once per NLP build, kept in
    the disk cache of :mod:`mountopt.infra.fncache` (a rebuild of the same NLP loads them in
    ~0.14 s). If the
    graph cannot be expanded (a node without an SX form), CasADi's MX derivatives are
    used.
    """
    rest = ca.Function("nlp_rest", [x, p], [f, g_rest])

    def derive() -> list:
        sx = rest.expand()
        xs, ps = ca.SX.sym("x", x.shape[0]), ca.SX.sym("p", p.shape[0])
        fs, gs = sx(xs, ps)
        lf, lg = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", gs.shape[0])
        # No CSE here: it would cost ~0.9 s per build to save ~1 ms per IPOPT iteration.
        jac = ca.Function("nlp_rest_jac", [xs, ps], [ca.jacobian(gs, xs)])
        hess = ca.Function("nlp_rest_hess", [xs, ps, lf, lg],
                           [ca.triu(ca.hessian(lf * fs + ca.dot(lg, gs), xs)[0])])
        return [jac, hess]

    try:
        source = rest.serialize()
    except RuntimeError:  # a node CasADi cannot serialise: derived afresh, not cached
        source = None
    try:
        jac, hess = derive() if source is None else cached("nlp_rest", [source], derive)
    except RuntimeError:
        L = lam_f * f + ca.dot(lam_g, g_rest)
        return ca.jacobian(g_rest, x), ca.triu(ca.hessian(L, x)[0])
    return jac(x, p), hess(x, p, lam_f, lam_g)
