"""Periodic steady state by direct collocation in crank angle.

With the crank angle as independent variable (d/dt = theta_dot d/dtheta) the period
in theta is fixed at 4 pi. Unknowns ``w``: at every node (the start and the
collocation points of ``n_intervals`` equal intervals, Radau or Legendre points of
``degree``) the vector ``z`` = (the states after the crank angle, in the model's
order; then the time t), and one last unknown: the load torque (speed given) or the
cycle time T (load given). Equations: collocation, continuity, periodicity z(4 pi) =
z(0) in the mechanical states, t(0) = 0 and t(4 pi) = T.

The equations have a public structure (:meth:`CollocationSolver.point_residual`,
:meth:`CollocationSolver.affine`, :class:`CollocationLayout`)::

    R(w; p, target) = A w + c target + sum_i E_i phi(z_i, theta_i, load, p)

an affine part (collocation differences, continuity, periodicity, the time
conditions) plus, at each collocation point i, the scaled dynamics
``phi = -h [xdot(x_i, p, u)[1:]; 1] / (omega_i s)``, which depends on that point's
unknowns only (and the load); E_i places its rows. Newton's method solves R = 0
(:mod:`.newton`: simplified Newton while it contracts) with the Jacobian from the
per-point blocks of :mod:`.pointwise` (one small Function of a point mapped over the
mesh, compiled when JIT is on; its part that depends only on the crank angle and the
parameters evaluated once per solve) and the structured factorisation of
:mod:`.linalg` (interval condensing, then one folded banded LU); the design NLP
differentiates R through the same per-point blocks
(:mod:`mountopt.design.structured`). Built once per model and mesh, reused for any
parameter values and warm starts; CasADi's generic rootfinder on the whole residual
(:meth:`CollocationSolver.mode`) remains for implicit differentiation through a solve
(:mod:`mountopt.design.sensitivity`).
"""

from __future__ import annotations

import time as _time
import weakref
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sps

from mountopt.errors import MountoptInputError
from mountopt.infra.compiled import Bound, maybe_compiled
from mountopt.infra.fncache import cached
from mountopt.model import EngineModel
from mountopt.solvers.periodic.base import GUESS_SAMPLES, PeriodicSolver, SolveStep
from mountopt.solvers.periodic.linalg import Blocks, Factorisation, StructuredSolver
from mountopt.solvers.periodic.newton import newton
from mountopt.solvers.periodic.pointwise import (
    PointDerivatives,
    point_derivatives,
    scatter,
    split_fixed,
)
from mountopt.solvers.periodic.solution import CYCLE, OperatingPoint, PeriodicSolution

DEFAULT_INTERVALS = 60
DEFAULT_DEGREE = 4
DEFAULT_SCHEME = "legendre"
#: Gauss-Legendre points per interval at which solutions are reported.
DEFAULT_SAMPLES_PER_INTERVAL = 8
#: Residual scaling: z / (z_scale / RESIDUAL_SCALE), so that Newton's tolerance means
#: the same relative accuracy for every unknown.
RESIDUAL_SCALE = 300.0


@dataclass(frozen=True)
class CollocationLayout:
    """Where each unknown of the collocation vector ``w`` sits.

    ``w = [z(node 0), z(node 1), ..., z(node n_nodes - 1), last]``; node ``k (d + 1)``
    starts interval k, nodes ``k (d + 1) + 1 .. k (d + 1) + d`` are its collocation
    points. ``z`` has ``nz`` rows: the model's states after the crank angle (crank
    speed at row ``speed_row``), then time (row ``time_row``). ``last`` is the load
    torque (speed mode) or the cycle time (load mode). Residual rows: the collocation
    rows of point i are ``i nz .. i nz + nz - 1`` (points in ``col_idx`` order),
    followed by the continuity/periodicity rows and the time condition.
    """

    n_intervals: int
    degree: int
    nz: int
    speed_row: int
    time_row: int
    theta_nodes: np.ndarray
    col_idx: np.ndarray

    @property
    def n_nodes(self) -> int:
        return (self.degree + 1) * self.n_intervals

    @property
    def n_w(self) -> int:
        return self.nz * self.n_nodes + 1

    @property
    def n_points(self) -> int:
        """Collocation points (where the dynamics is evaluated)."""
        return self.degree * self.n_intervals

    @property
    def last(self) -> int:
        """Index of the load torque / cycle time in ``w``."""
        return self.n_w - 1

    def node(self, k: int) -> slice:
        """Slice of ``w`` holding z at node ``k``."""
        return slice(k * self.nz, (k + 1) * self.nz)

    def point_unknowns(self) -> np.ndarray:
        """(n_points, nz) indices in ``w`` of z at each collocation point."""
        return self.col_idx[:, None] * self.nz + np.arange(self.nz)[None, :]

    def point_rows(self) -> np.ndarray:
        """(n_points, nz) residual rows of each collocation point's dynamics."""
        return np.arange(self.n_points)[:, None] * self.nz + np.arange(self.nz)[None, :]

    def node_values(self, w: np.ndarray) -> np.ndarray:
        """(n_nodes, nz) z at the nodes from the unknowns."""
        return np.asarray(w)[:-1].reshape(self.n_nodes, self.nz)


class CollocationSolver(PeriodicSolver):
    """Collocation solver for one model, mesh and scheme.

    Parameters
    ----------
    model
        Built engine model.
    n_intervals, degree, scheme
        Mesh of equal intervals over 4 pi, collocation polynomial degree, point set
        ("radau" or "legendre"). Defaults from the convergence study in
        docs/periodic.md.
    tol
        Newton stopping tolerance on the scaled residual (max-norm).
    samples_per_interval
        Solutions are reported at this many Gauss-Legendre points per interval,
        states and outputs interpolated by the interval polynomials from their values
        at the interval's nodes (start and collocation points). Max/min metrics are
        taken over these points and means integrated with their Gauss weights, here
        and in the optimiser alike.
    jit
        Compile the per-point residual and Jacobian (mapped over the mesh) and the
        outputs to C (:mod:`mountopt.infra.compiled`, cached on disk); default
        ``model.jit``. The results agree with the interpreted ones to rounding.

    A solver evaluates into arrays it owns (no conversions per call): use one solver
    per thread (sweeps use one per process).
    """

    method = "collocation"

    def __init__(self, model: EngineModel, n_intervals: int = DEFAULT_INTERVALS,
                 degree: int = DEFAULT_DEGREE, scheme: str = DEFAULT_SCHEME,
                 tol: float = 1e-10, max_iter: int = 50,
                 samples_per_interval: int = DEFAULT_SAMPLES_PER_INTERVAL,
                 jit: bool | None = None):
        if not (isinstance(n_intervals, int | np.integer) and n_intervals >= 4):
            raise MountoptInputError(f"n_intervals = {n_intervals}: an integer >= 4")
        if not (isinstance(degree, int | np.integer) and 1 <= degree <= 9):
            raise MountoptInputError(f"degree = {degree}: an integer in 1..9")
        if scheme not in ("radau", "legendre"):
            raise MountoptInputError(f"scheme = {scheme!r}: must be 'radau' or 'legendre'")
        if not (isinstance(samples_per_interval, int | np.integer)
                and samples_per_interval >= 1):
            raise MountoptInputError(
                f"samples_per_interval = {samples_per_interval}: an integer >= 1")
        if not (np.isfinite(tol) and tol > 0):
            raise MountoptInputError(f"tol = {tol}: a finite number > 0")
        if not (isinstance(max_iter, int | np.integer) and max_iter >= 1):
            raise MountoptInputError(f"max_iter = {max_iter}: an integer >= 1")
        if jit is not None and not isinstance(jit, bool):
            raise MountoptInputError(f"jit = {jit!r}: True, False or None (the model's)")
        super().__init__(model)
        if jit is not None:
            self.jit = jit
        self.N, self.d, self.scheme = int(n_intervals), int(degree), scheme
        self.tol, self.max_iter = float(tol), int(max_iter)
        self.samples_per_interval = int(samples_per_interval)
        tau = ca.collocation_points(self.d, scheme)
        self.tau = np.array(tau)
        self.h = CYCLE / self.N
        N, d, nz = self.N, self.d, self.nz
        theta_nodes = np.concatenate(
            [self.h * (k + np.concatenate([[0.0], self.tau])) for k in range(N)])
        col_idx = np.array([k * (d + 1) + 1 + j for k in range(N) for j in range(d)])
        self.layout = CollocationLayout(N, d, nz, self.speed_row, self.time_row,
                                        theta_nodes, col_idx)
        self.theta_nodes, self.col_idx = theta_nodes, col_idx
        self.n_w = self.layout.n_w
        self.residual_scale = self.z_scale / RESIDUAL_SCALE
        self._point_residual, self._point, self._hoisted = self._build_point_functions()
        self._affine = {mode: self._build_affine(mode) for mode in ("speed", "load")}
        self._w = ca.MX.sym("w", self.n_w)
        self._p = ca.MX.sym("p", len(model.p0))
        self._target = ca.MX.sym("target")  # speed mode: cycle time T; load mode: M_Q
        self._modes: dict[str, tuple[ca.Function, ca.Function]] = {}
        self._residuals: dict[str, ca.Function] = {}
        self._build_sampling()
        Z = ca.reshape(self._w[:-1], nz, self.layout.n_nodes)
        # Node states as functions of the unknowns (for NLPs using this transcription).
        self.nodes_function = ca.Function(
            "nodes", [self._w], [ca.vertcat(ca.DM(theta_nodes).T, Z[:self.time_row, :]),
                                 Z[self.time_row, :], self._w[-1]],
            ["w"], ["x", "t", "last"])
        self.structured = StructuredSolver(N, d, nz)
        self._newton: dict[str, _NewtonSystem] = {}
        self._jac: Bound | None = None
        self._fixed: Bound | None = None
        self.jit_notice: str | None = None
        #: The factorisation of the last converged solve, with that solution (a warm
        #: start from it begins with this Jacobian: simplified Newton across solves).
        self._reuse: tuple[weakref.ref, str, Factorisation] | None = None
        #: Work counts and times of the last solve (benchmarks/periodic.py).
        self.last_stats: dict = {}

    @property
    def settings(self) -> dict:
        return {"n_intervals": self.N, "degree": self.d, "scheme": self.scheme,
                "tol": self.tol, "samples_per_interval": self.samples_per_interval}

    # -- the equations: public structure ----------------------------------------------
    def _build_point_functions(self):
        model, nz = self.model, self.nz
        z = ca.SX.sym("z", nz)
        theta = ca.SX.sym("theta")
        load = ca.SX.sym("load")
        p = ca.SX.sym("p", len(model.p0))
        nu = model.dynamics.size1_in(2)
        u = ca.vertcat(load, ca.SX.zeros(nu - 1))
        xdot = model.dynamics(ca.vertcat(theta, z[:self.time_row]), p, u)
        # Time is the last row of z (dt/dtheta = 1/omega): keeps the Jacobian banded.
        coef = ca.DM(self.h / self.residual_scale)
        phi = -coef * ca.vertcat(xdot[1:], 1) / z[self.speed_row]
        args, names = [z, theta, load, p], ["z", "theta", "load", "p"]

        def derive() -> list:
            f = ca.Function("point_residual", args, [phi], names, ["phi"], {"cse": True})
            # The per-point blocks d phi / d (z, load) (jacobian_matrix).
            plain = point_derivatives(phi, ca.vertcat(z, load), args, names, "colloc_point")
            # Newton's: what depends only on the point's crank angle and the parameters
            # (the kinematics and gas forces, ~90 % of the transcendental operations)
            # once per solve, the rest per residual and Jacobian (pointwise.split_fixed).
            fixed = split_fixed(phi, [z, load], [theta, p])
            pre = ca.Function("newton_fixed", [theta, p], [fixed.pre], ["theta", "p"],
                              ["fixed"], {"cse": True})
            post = point_derivatives(fixed.post, ca.vertcat(z, load),
                                     [z, load, fixed.symbols], ["z", "load", "fixed"],
                                     "newton_point")
            if post.jac_sparsity != plain.jac_sparsity:
                raise RuntimeError("bug: hoisting changed the point Jacobian's sparsity")
            return [f, plain.phi, plain.jac, plain.jac_sparsity, pre, post.phi, post.jac,
                    post.jac_sparsity]

        # Derived once per model and mesh, then loaded (mountopt.infra.fncache).
        f, phi_f, jac_f, sp, pre, post_phi, post_jac, post_sp = cached(
            "newton_point", [ca.Function("newton_key", args, [phi])], derive)
        return (f, PointDerivatives(phi_f, jac_f, sp),
                (pre, PointDerivatives(post_phi, post_jac, post_sp)))

    def point_residual(self) -> ca.Function:
        """``phi(z, theta, load, p)``: the nonlinear rows of one collocation point.

        ``-h [xdot[1:]; 1] / (omega s)`` with ``s`` the residual scale of z's rows; the
        point's residual rows are its collocation difference (affine) plus ``phi``.
        """
        return self._point_residual

    def _build_affine(self, mode: str) -> tuple[ca.DM, ca.DM, ca.Function]:
        """(A, c, f) of the affine part ``A w + c target`` of the residual in ``mode``;
        ``f(w, target)`` evaluates it from differences (below)."""
        N, d, nz = self.N, self.d, self.nz
        C, D, _ = (np.array(m) for m in ca.collocation_coeff(list(self.tau)))
        rows_c, cols_c, vals_c, rows_d, cols_d, vals_d = [], [], [], [], [], []
        for k in range(N):
            for r in range(d + 1):
                for j in range(d):
                    rows_c.append(k * (d + 1) + r)
                    cols_c.append(k * d + j)
                    vals_c.append(C[r, j])
                rows_d.append(k * (d + 1) + r)
                cols_d.append(k)
                vals_d.append(D[r, 0])
        Mc = _triplet(rows_c, cols_c, vals_c, (d + 1) * N, d * N)
        Md = _triplet(rows_d, cols_d, vals_d, (d + 1) * N, N)
        # Differences to the interval's start, exact in floating point for nearby
        # values: the collocation sums then add small numbers (sum_r C_rj = 0,
        # sum_r D_r = 1), so the residual's rounding error does not grow with the
        # size of the states (the time reaches 1.2 s at 100 r/min, its scale is 0.04 s).
        # Sparse constant matrices (MX): compact generated code, quick to compile.
        starts = _triplet(list(range(0, (d + 1) * N, d + 1)), list(range(N)), [1.0] * N,
                          (d + 1) * N, N)
        spread = _triplet([k for k in range(N) for _ in range(d + 1)],
                          list(range((d + 1) * N)), [1.0] * ((d + 1) * N), N, (d + 1) * N)
        step = _triplet(list(range(N)) + [(k + 1) % N for k in range(N)],
                        list(range(N)) * 2, [1.0] * N + [-1.0] * N, N, N)
        w = ca.MX.sym("w", self.n_w)
        target = ca.MX.sym("target")
        Z = ca.reshape(w[:-1], nz, (d + 1) * N)
        Z0 = Z @ starts                                   # interval starts (nz x N)
        Zrel = Z - Z0 @ spread
        inv = ca.DM(1.0 / self.residual_scale)
        col = (Zrel @ Mc) * ca.repmat(inv, 1, N * d)
        period = target if mode == "speed" else w[-1]
        wrap = ca.DM.zeros(nz, N)
        wrap[self.time_row, N - 1] = 1.0
        cont = (Zrel @ Md + Z0 @ step - period * wrap) * ca.repmat(inv, 1, N)
        g = ca.vertcat(ca.vec(col), ca.vec(cont), Z[self.time_row, 0] / self.residual_scale[-1])
        f = ca.Function(f"affine_{mode}", [w, target], [g], ["w", "target"], ["g"])
        jac = ca.Function("affine_jac", [w, target], [ca.jacobian(g, w), ca.jacobian(g, target)])
        A, c = jac(0, 0)
        return ca.sparsify(A), ca.sparsify(c), f

    def affine(self, mode: str = "speed") -> tuple[ca.DM, ca.DM]:
        """``(A, c)``: constant sparse matrix and column of the residual's affine part
        ``A w + c target`` in ``mode`` ("speed": target = T; "load": target = M_Q)."""
        return self._affine[mode][:2]

    def _point_args(self, w, load, p):
        """(Z at the points (nz x n), theta (1 x n), load, p) for a mapped point Function."""
        lay = self.layout
        Zc = ca.reshape(w[lay.point_unknowns().ravel().tolist()], self.nz, lay.n_points)
        theta_c = ca.DM(self.theta_nodes[self.col_idx]).T
        return Zc, theta_c, load, p

    def residual_expression(self, mode: str, w, p, target):
        """The residual ``R(w; p, target)`` as an expression of the given symbols."""
        n = self.layout.n_points
        load = w[-1] if mode == "speed" else target
        # load and p are the same at every point: not repeated (map's reduce_in).
        fmap = self._point_residual.map("point_residual_map", "serial", n, [2, 3], [])
        phi = fmap(*self._point_args(w, load, p))
        rows = ca.vertcat(ca.vec(phi), ca.DM.zeros(self.n_w - n * self.nz, 1))
        return self._affine[mode][2](w, target) + rows

    def residual(self, mode: str = "speed") -> ca.Function:
        """``g(w, p, target)``: the scaled collocation equations (zero at a solution).

        ``target`` is the cycle time T (speed mode) or the load torque (load mode).
        """
        if mode not in self._residuals:
            w, p, target = self._w, self._p, self._target
            self._residuals[mode] = ca.Function(
                f"newton_res_{mode}", [w, p, target],
                [ca.densify(self.residual_expression(mode, w, p, target))],
                ["w", "p", "target"], ["g"])
        return self._residuals[mode]

    def jacobian_function(self) -> ca.Function:
        """``(w, load, p) -> J``: the nonzeros of every point's block ``d phi / d (z,
        load)`` (``nnz x n_points``, in :attr:`point_sparsity` order), the per-point
        Function mapped over the mesh."""
        w, p, load = self._w, self._p, ca.MX.sym("load")
        n = self.layout.n_points
        fmap = self._point.jac.map("colloc_jac_map", "serial", n, [2, 3], [])
        return ca.Function("colloc_jac", [w, load, p],
                           [ca.densify(fmap(*self._point_args(w, load, p)))],
                           ["w", "load", "p"], ["jac"])

    def _newton_functions(self, mode: str) -> tuple[ca.Function, ca.Function, ca.Function]:
        """Newton's mesh Functions: ``fixed(p) -> S`` (the hoisted values at every
        point), ``res(w, S, target) -> R`` and ``jac(w, load, S) -> J`` (the per-point
        blocks), each the per-point Function mapped over the mesh."""
        pre, post = self._hoisted
        n = self.layout.n_points
        w, p, target, load = self._w, self._p, self._target, ca.MX.sym("load")
        S = ca.MX.sym("S", pre.numel_out(0), n)
        Zc = self._point_args(w, load, p)[0]
        theta_c = ca.DM(self.theta_nodes[self.col_idx]).T
        fixed = ca.Function("newton_fixed_mesh", [p], [pre.map(
            "newton_fixed_map", "serial", n, [1], [])(theta_c, p)], ["p"], ["S"])
        phi = post.phi.map("newton_phi_map", "serial", n, [1], [])(
            Zc, w[-1] if mode == "speed" else target, S)
        rows = ca.vertcat(ca.vec(phi), ca.DM.zeros(self.n_w - n * self.nz, 1))
        res = ca.Function(f"newton_res_{mode}", [w, S, target],
                          [ca.densify(self._affine[mode][2](w, target) + rows)],
                          ["w", "S", "target"], ["g"])
        jac = ca.Function("newton_jac", [w, load, S], [ca.densify(
            post.jac.map("newton_jac_map", "serial", n, [1], [])(Zc, load, S))],
            ["w", "load", "S"], ["jac"])
        return fixed, res, jac

    @property
    def point_sparsity(self) -> ca.Sparsity:
        """Sparsity of a point's block ``d phi / d (z, load)`` (nz x (nz + 1))."""
        return self._point.jac_sparsity

    def jacobian_matrix(self, mode: str, w: np.ndarray, p: np.ndarray,
                        target: float) -> sps.csc_matrix:
        """The Jacobian ``dR/dw`` at ``w``, assembled from the per-point blocks
        (:mod:`.pointwise`) and the affine part: what Newton factorises, as a sparse
        matrix (for checks; Newton itself goes to the blocks of :mod:`.linalg`)."""
        lay = self.layout
        w = np.asarray(w, float)
        load = w[-1] if mode == "speed" else float(target)
        J = np.array(self.jacobian_function()(w, load, p)).T  # (n_points, nnz)
        br, bc = self._point.jac_triplets()
        last = np.full((lay.n_points, 1), lay.last)
        cols = np.hstack([lay.point_unknowns(), last])
        rows, cols = scatter(lay.point_rows(), cols, br, bc)
        vals = J.ravel()
        if mode == "load":  # the load is the target, not an unknown
            keep = bc[None, :].repeat(lay.n_points, 0).ravel() < self.nz
            rows, cols, vals = rows[keep], cols[keep], vals[keep]
        A = _to_scipy(self._affine[mode][0])
        return (A + sps.csc_matrix((vals, (rows, cols)), shape=A.shape)).tocsc()

    def mode(self, mode: str) -> tuple[ca.Function, ca.Function]:
        """(CasADi Newton rootfinder, residual Function) of a mode, built on first use.

        :meth:`solve` does not use the rootfinder; it is the solve as a CasADi
        Function, which CasADi differentiates by the implicit function theorem
        (:mod:`mountopt.design.sensitivity`). Its answers agree with :meth:`solve`
        to the tolerance."""
        if mode not in self._modes:
            w, p, target = self._w, self._p, self._target
            g = self.residual_expression(mode, w, p, target)
            rf = ca.rootfinder(f"periodic_{mode}", "newton",
                               {"x": w, "p": ca.vertcat(p, target), "g": g},
                               {"linear_solver": "csparse", "abstol": self.tol,
                                "max_iter": self.max_iter, "error_on_fail": False,
                                "print_iteration": False})
            self._modes[mode] = (rf, self.residual(mode))
        return self._modes[mode]

    def variable_scale(self) -> np.ndarray:
        """Typical magnitude of each unknown (for scaling NLP variables to order one)."""
        return np.concatenate([np.tile(self.z_scale, self.layout.n_nodes), [30.0]])

    # -- reporting samples ------------------------------------------------------------
    def _build_sampling(self) -> None:
        """Gauss-Legendre points of each interval; values there from those at the
        interval's nodes by the interval's Lagrange polynomial."""
        N, d, m = self.N, self.d, self.samples_per_interval
        gl, glw = np.polynomial.legendre.leggauss(m)
        tau_s, w_s = (gl + 1) / 2, glw / 2
        node_tau = np.concatenate([[0.0], self.tau])
        L = np.zeros((d + 1, m))
        for r in range(d + 1):
            basis = np.ones(m)
            for q in range(d + 1):
                if q != r:
                    basis *= (tau_s - node_tau[q]) / (node_tau[r] - node_tau[q])
            L[r] = basis
        rows, cols, vals = [], [], []
        for k in range(N):
            for r in range(d + 1):
                for j in range(m):
                    rows.append(k * (d + 1) + r)
                    cols.append(k * m + j)
                    vals.append(L[r, j])
        self.interp = _triplet(rows, cols, vals, (d + 1) * N, m * N)
        # samples x nodes, sparse: each sample depends on the d + 1 nodes of its interval.
        self._interp_T = sps.csr_matrix((vals, (cols, rows)), shape=(m * N, (d + 1) * N))
        self.sample_theta = np.concatenate([self.h * (k + tau_s) for k in range(N)])
        self.sample_weights = np.tile(w_s * self.h, N)

    def to_samples(self, node_values: np.ndarray) -> np.ndarray:
        """Values at the reporting samples from values at the nodes (rows = nodes)."""
        return np.asarray(self._interp_T @ np.asarray(node_values, float))

    # -- guesses ---------------------------------------------------------------------
    def initial_guess(self, op: OperatingPoint, p: np.ndarray) -> np.ndarray:
        """Constant speed, block at its static position under the load."""
        z, load, omega = self.guess(op, p)
        w = np.tile(z, self.layout.n_nodes)
        w[self.time_row::self.nz] = self.theta_nodes / omega
        return np.concatenate([w, [load if op.is_speed else CYCLE / omega]])

    # -- Newton ----------------------------------------------------------------------
    def _system(self, mode: str) -> _NewtonSystem:
        """The Newton system of a mode: its residual and Jacobian evaluators (compiled
        on first use when JIT is on) and the constant blocks of its Jacobian."""
        if mode not in self._newton:
            fixed, res, jac = self._newton_functions(mode)
            first = self._jac is None
            fns = [res, jac, fixed] if first else [res]
            # The cold guess's outputs compile with them (the compiles run in parallel).
            evaluator = self.output_evaluator
            guess = (tuple(self.model.drive), GUESS_SAMPLES) if self.model.drive else None
            if guess is not None and not evaluator.has(*guess):
                fns.append(evaluator.function(*guess))
            fns, notice = maybe_compiled(fns, self.jit)
            self.jit_notice = self.jit_notice or notice
            if guess is not None and not evaluator.has(*guess):
                evaluator.install(*guess, fns.pop())
            if first:
                self._fixed = Bound(fns[2])
                self._fixed.bind(0, np.full(len(self.model.p0), np.nan))  # none yet
                S = self._fixed.out[0]  # written by set_parameters, read by res and jac
                self._jac = Bound(fns[1])
                self._jac.bind(0, np.zeros(self.n_w))
                self._jac.bind(1, np.zeros(1))
                self._jac.bind(2, S)
            res = Bound(fns[0])
            res.bind(0, np.zeros(self.n_w))
            res.bind(1, self._fixed.out[0])
            res.bind(2, np.zeros(1))
            const = self.structured.blocks_from_matrix(_to_scipy(self._affine[mode][0]))
            self._newton[mode] = _NewtonSystem(self, mode, res, self._jac, self._fixed, const)
        return self._newton[mode]

    # -- solve -----------------------------------------------------------------------
    def _prepare(self, mode: str) -> None:
        self._system(mode)  # built (compiled) on first use, with the guess's outputs

    def warm_start(self, warm, op: OperatingPoint) -> np.ndarray:
        """A previous solution's raw unknowns (same mesh); between the modes the last
        unknown turns from the load (speed given) into the period (load given)."""
        w0 = np.array(warm.raw if isinstance(warm, PeriodicSolution) else warm, float)
        if w0.shape != (self.n_w,):
            raise MountoptInputError("warm start: from a solver with a different mesh")
        if isinstance(warm, PeriodicSolution) and warm.operating_point.is_speed != (
                op.is_speed):
            w0[-1] = warm.period if not op.is_speed else warm.load_torque
        return w0

    def _iterate(self, op: OperatingPoint, p: np.ndarray, mode: str, w0: np.ndarray,
                 warm) -> SolveStep:
        target = CYCLE / op.speed_rad_s if op.is_speed else op.load_torque_Nm
        system = self._system(mode)
        factor = None
        reuse = self._reuse
        if warm is not None and reuse is not None and reuse[0]() is warm and reuse[1] == mode:
            factor = reuse[2]  # the warm solution's own Jacobian factorisation
        t0 = _time.perf_counter()
        system.set_parameters(p, target)
        result = newton(system.residual, system.factorise, w0, self.tol, self.max_iter,
                        factor)
        elapsed = _time.perf_counter() - t0
        w, res, iters = result.w, result.residual, result.iterations
        details = {"residual": res, "tol": self.tol, "max_iter": self.max_iter}
        status = result.status
        if status == "non_finite":
            details = {"detail": "Newton iterate" if not np.all(np.isfinite(w))
                       else "residual"}
        elif status in ("newton_failed", "stalled"):
            details["detail"] = result.detail
        self.last_stats = {"mode": mode, "reused_factorisation": factor is not None,
                           "iterations": iters, **result.counts,
                           **{f"t_{k}": v for k, v in result.times.items()},
                           "t_total": elapsed}
        return SolveStep(w, status, details, iters, res,
                         extra={"mode": mode, "factor": result.factor})

    def _result(self, op: OperatingPoint, p: np.ndarray, step: SolveStep,
                outputs: list[str] | None) -> PeriodicSolution:
        sol = self._package(step.w, p, op, step.status, step.details, step.iterations,
                            step.residual, step.elapsed, outputs)
        factor = step.extra["factor"]
        self._reuse = ((weakref.ref(sol), step.extra["mode"], factor)
                       if sol.converged and factor is not None else None)
        return sol

    def _package(self, w, p, op, status, details, iters, res, elapsed,
                 outputs=None) -> PeriodicSolution:
        Z = self.layout.node_values(w)  # rows: all nodes (starts and collocation points)
        node_states = np.column_stack([self.theta_nodes, Z])
        if op.is_speed:
            load, period = w[-1], CYCLE / op.speed_rad_s
        else:
            load, period = op.load_torque_Nm, w[-1]
        with np.errstate(all="ignore"):
            sampled = self.to_samples(node_states)
        states = np.ascontiguousarray(sampled[:, :-1])
        states[:, 0] = self.sample_theta
        t = sampled[:, -1].copy()
        return self.package(
            op, p, status=status, details=details, theta=self.sample_theta,
            weights=self.sample_weights, states=states, time=t, period=period, load=load,
            raw=w, iterations=iters, residual=res, elapsed=elapsed,
            node_speeds=Z[:, self.speed_row], outputs=outputs)


class _NewtonSystem:
    """Residual and factorised Jacobian of one mode at given parameters, for
    :func:`~.newton.newton`: evaluators bound to preallocated arrays."""

    def __init__(self, solver: CollocationSolver, mode: str, res: Bound, jac: Bound,
                 fixed: Bound, const: Blocks):
        self.solver, self.mode, self.res, self.jac, self.const = solver, mode, res, jac, const
        self.fixed = fixed
        lay = solver.layout
        N, d, nz, m = lay.n_intervals, lay.degree, lay.nz, lay.degree * lay.nz
        br, bc = solver._hoisted[1].jac_triplets()
        # Within its interval, point j's rows and columns start at j nz: scatter the
        # block entries into the stage matrices M (N, m, m) and the load column G (N, m).
        j_of = np.arange(lay.n_points) % d
        k_of = np.arange(lay.n_points) // d
        local = (j_of * nz)[:, None] + np.arange(nz)[None, :]          # (n_points, nz)
        rows, cols = scatter(local, np.hstack([local, np.full((lay.n_points, 1), -1)]),
                             br, bc)
        kk = np.repeat(k_of, br.size)
        on_z = np.tile(bc < nz, lay.n_points)
        self._sel_z, self._sel_load = on_z, ~on_z
        self._idx_m = kk[on_z] * m * m + rows[on_z] * m + cols[on_z]
        self._idx_g = kk[~on_z] * m + rows[~on_z]
        self.nnz = br.size
        self.N, self.m = N, m

    def set_parameters(self, p: np.ndarray, target: float) -> None:
        """Fix the parameters and the target: evaluates the hoisted part of every
        point (read by the residual and the Jacobian from the same array)."""
        if not np.array_equal(self.fixed.arg[0], p):  # else S holds them already
            self.fixed.arg[0][:] = p
            self.fixed()
        self.res.arg[2][0] = target
        self.target = float(target)

    def residual(self, w: np.ndarray) -> np.ndarray:
        self.res.arg[0][:] = w
        return self.res()[0]

    def blocks(self, w: np.ndarray) -> Blocks:
        """The Jacobian's blocks at ``w`` (constant part plus the per-point blocks)."""
        self.jac.arg[0][:] = w
        self.jac.arg[1][0] = w[-1] if self.mode == "speed" else self.target
        vals = self.jac()[0]  # point-major: nnz entries per point
        c = self.const
        M = c.M.copy()
        M.reshape(-1)[self._idx_m] += vals[self._sel_z]
        G = c.G.copy()
        if self.mode == "speed":  # the load is an unknown only with the speed given
            G.reshape(-1)[self._idx_g] += vals[self._sel_load]
        return Blocks(M, c.L, G, c.E0, c.E, c.F, c.H, c.anchor, c.anchor_last)

    def factorise(self, w: np.ndarray) -> Factorisation:
        return self.solver.structured.factor(self.blocks(w))


def _to_scipy(A: ca.DM) -> sps.csc_matrix:
    """A CasADi sparse DM as a scipy CSC matrix (same structural nonzeros)."""
    sp = A.sparsity()
    return sps.csc_matrix((np.array(A.nonzeros(), float), np.array(sp.row()),
                           np.array(sp.colind())), shape=A.shape)


def _triplet(rows: list, cols: list, vals: list, n_rows: int, n_cols: int) -> ca.DM:
    """Sparse DM from triplets, summing duplicates (exact zeros dropped)."""
    m = sps.coo_matrix((np.asarray(vals, float), (np.asarray(rows, np.int64),
                                                  np.asarray(cols, np.int64))),
                       shape=(n_rows, n_cols)).tocsc()
    m.sum_duplicates()
    m.eliminate_zeros()
    m.sort_indices()
    sp = ca.Sparsity(n_rows, n_cols, m.indptr.tolist(), m.indices.tolist())
    return ca.DM(sp, m.data.tolist())
