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
unknowns only (and the load); E_i places its rows. Newton's method (CasADi
rootfinder, sparse LU) solves R = 0; the design NLP differentiates it point by point
(:mod:`mountopt.optimize.structured`). Built once per model and mesh, reused for any
parameter values and warm starts.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import MountoptInputError
from ..model import EngineModel
from .base import PeriodicSolver
from .solution import CYCLE, OperatingPoint, PeriodicSolution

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
    """

    method = "collocation"

    def __init__(self, model: EngineModel, n_intervals: int = DEFAULT_INTERVALS,
                 degree: int = DEFAULT_DEGREE, scheme: str = DEFAULT_SCHEME,
                 tol: float = 1e-10, max_iter: int = 50,
                 samples_per_interval: int = DEFAULT_SAMPLES_PER_INTERVAL):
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
        super().__init__(model)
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
        self._point_residual = self._build_point_residual()
        self._affine = {mode: self._build_affine(mode) for mode in ("speed", "load")}
        self._w = ca.MX.sym("w", self.n_w)
        self._p = ca.MX.sym("p", len(model.p0))
        self._target = ca.MX.sym("target")  # speed mode: cycle time T; load mode: M_Q
        self._g = {mode: self.residual_expression(mode, self._w, self._p, self._target)
                   for mode in ("speed", "load")}
        self._modes: dict[str, tuple[ca.Function, ca.Function]] = {}
        self._build_sampling()
        Z = ca.reshape(self._w[:-1], nz, self.layout.n_nodes)
        # Node states as functions of the unknowns (for NLPs using this transcription).
        self.nodes_function = ca.Function(
            "nodes", [self._w], [ca.vertcat(ca.DM(theta_nodes).T, Z[:self.time_row, :]),
                                 Z[self.time_row, :], self._w[-1]],
            ["w"], ["x", "t", "last"])

    @property
    def settings(self) -> dict:
        return {"n_intervals": self.N, "degree": self.d, "scheme": self.scheme,
                "tol": self.tol, "samples_per_interval": self.samples_per_interval}

    # -- the equations: public structure ----------------------------------------------
    def _build_point_residual(self) -> ca.Function:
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
        return ca.Function("point_residual", [z, theta, load, p], [phi],
                           ["z", "theta", "load", "p"], ["phi"], {"cse": True})

    def point_residual(self) -> ca.Function:
        """``phi(z, theta, load, p)``: the nonlinear rows of one collocation point.

        ``-h [xdot[1:]; 1] / (omega s)`` with ``s`` the residual scale of z's rows; the
        point's residual rows are its collocation difference (affine) plus ``phi``.
        """
        return self._point_residual

    def _build_affine(self, mode: str) -> tuple[ca.DM, ca.DM]:
        """(A, c) of the affine part ``A w + c target`` of the residual in ``mode``."""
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
            rows_d.append(((k + 1) % N) * (d + 1))
            cols_d.append(k)
            vals_d.append(-1.0)
        Mc = _triplet(rows_c, cols_c, vals_c, (d + 1) * N, d * N)
        Md = _triplet(rows_d, cols_d, vals_d, (d + 1) * N, N)
        w = ca.SX.sym("w", self.n_w)
        target = ca.SX.sym("target")
        Z = ca.reshape(w[:-1], nz, (d + 1) * N)
        inv = ca.DM(1.0 / self.residual_scale)
        col = (Z @ Mc) * ca.repmat(inv, 1, N * d)
        period = target if mode == "speed" else w[-1]
        wrap = ca.DM.zeros(nz, N)
        wrap[self.time_row, N - 1] = 1.0
        cont = (Z @ Md - period * wrap) * ca.repmat(inv, 1, N)
        g = ca.vertcat(ca.vec(col), ca.vec(cont), Z[self.time_row, 0] / self.residual_scale[-1])
        f = ca.Function("affine", [w, target], [ca.jacobian(g, w), ca.jacobian(g, target)])
        A, c = f(0, 0)
        return ca.sparsify(A), ca.sparsify(c)

    def affine(self, mode: str = "speed") -> tuple[ca.DM, ca.DM]:
        """``(A, c)``: constant sparse matrix and column of the residual's affine part
        ``A w + c target`` in ``mode`` ("speed": target = T; "load": target = M_Q)."""
        return self._affine[mode]

    def residual_expression(self, mode: str, w, p, target):
        """The residual ``R(w; p, target)`` as an expression of the given symbols."""
        A, c = self._affine[mode]
        lay = self.layout
        Zc = ca.reshape(w[lay.point_unknowns().ravel().tolist()], self.nz, lay.n_points)
        load = w[-1] if mode == "speed" else target
        n = lay.n_points
        fmap = self._point_residual.map(n, "serial")
        theta_c = ca.DM(self.theta_nodes[self.col_idx]).T
        phi = fmap(Zc, theta_c, ca.repmat(load, 1, n), ca.repmat(p, 1, n))
        rows = ca.vertcat(ca.vec(phi), ca.DM.zeros(self.n_w - n * self.nz, 1))
        return ca.mtimes(A, w) + c * target + rows

    def residual(self, mode: str = "speed") -> ca.Function:
        """``g(w, p, target)``: the scaled collocation equations (zero at a solution).

        ``target`` is the cycle time T (speed mode) or the load torque (load mode).
        """
        return self.mode(mode)[1]

    def mode(self, mode: str) -> tuple[ca.Function, ca.Function]:
        """(Newton rootfinder, residual Function) of a mode, built on first use."""
        if mode not in self._modes:
            w, p, target = self._w, self._p, self._target
            g = self._g[mode]
            rf = ca.rootfinder(f"periodic_{mode}", "newton",
                               {"x": w, "p": ca.vertcat(p, target), "g": g},
                               {"linear_solver": "csparse", "abstol": self.tol,
                                "max_iter": self.max_iter, "error_on_fail": False,
                                "print_iteration": False})
            self._modes[mode] = (rf, ca.Function(f"residual_{mode}", [w, p, target], [g]))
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
        self._interp_np = np.array(ca.densify(self.interp)) if (d + 1) * N * m * N < 4e7 \
            else None
        self.sample_theta = np.concatenate([self.h * (k + tau_s) for k in range(N)])
        self.sample_weights = np.tile(w_s * self.h, N)

    def to_samples(self, node_values: np.ndarray) -> np.ndarray:
        """Values at the reporting samples from values at the nodes (rows = nodes)."""
        if self._interp_np is not None:
            return self._interp_np.T @ node_values
        return np.array(ca.mtimes(self.interp.T, ca.DM(node_values)))

    # -- guesses ---------------------------------------------------------------------
    def initial_guess(self, op: OperatingPoint, p: np.ndarray) -> np.ndarray:
        """Constant speed, block at its static position under the load."""
        z, load, omega = self.guess(op, p)
        w = np.tile(z, self.layout.n_nodes)
        w[self.time_row::self.nz] = self.theta_nodes / omega
        return np.concatenate([w, [load if op.is_speed else CYCLE / omega]])

    # -- solve -----------------------------------------------------------------------
    def solve(self, op: OperatingPoint, params: np.ndarray | None = None,
              warm: PeriodicSolution | np.ndarray | None = None) -> PeriodicSolution:
        """Periodic steady state at ``op``; warm-started from ``warm`` if given."""
        p = self.model.p0 if params is None else np.asarray(params, float)
        mode = "speed" if op.is_speed else "load"
        rf, resf = self.mode(mode)
        target = CYCLE / op.speed_rad_s if op.is_speed else op.load_torque_Nm
        if warm is None:
            w0 = self.initial_guess(op, p)
        else:
            w0 = np.array(warm.raw if isinstance(warm, PeriodicSolution) else warm, float)
            if w0.shape != (self.n_w,):
                raise MountoptInputError("warm start: from a solver with a different mesh")
            if isinstance(warm, PeriodicSolution) and warm.operating_point.is_speed != (
                    op.is_speed):
                w0[-1] = warm.period if not op.is_speed else warm.load_torque
        t0 = _time.perf_counter()
        w = np.array(rf(w0, np.concatenate([p, [target]]))).ravel()
        elapsed = _time.perf_counter() - t0
        stats = rf.stats()
        with np.errstate(all="ignore"):
            res = float(np.max(np.abs(np.array(resf(w, p, target)))))
        iters = int(stats.get("iter_count", -1))
        details = {"residual": res, "tol": self.tol, "max_iter": self.max_iter}
        if bool(stats.get("success", False)) and np.isfinite(res) and res < 1e3 * self.tol:
            status = "converged"
        elif not np.all(np.isfinite(w)):
            status, details = "non_finite", {"detail": "Newton iterate"}
        elif stats.get("return_status"):
            status, details["detail"] = "newton_failed", stats["return_status"]
        else:
            # CasADi's Newton also stops early, with an empty status, once its step is
            # below abstolStep (1e-12): the iteration stalled, max_iter was not reached.
            status = "max_iter" if iters >= self.max_iter else "stalled"
        return self._package(w, p, op, status, details, iters, res, elapsed)

    def _package(self, w, p, op, status, details, iters, res, elapsed) -> PeriodicSolution:
        Z = self.layout.node_values(w)  # rows: all nodes (starts and collocation points)
        node_states = np.column_stack([self.theta_nodes, Z[:, :self.time_row]])
        if op.is_speed:
            load, period = w[-1], CYCLE / op.speed_rad_s
        else:
            load, period = op.load_torque_Nm, w[-1]
        with np.errstate(all="ignore"):
            states = self.to_samples(node_states)
            states[:, 0] = self.sample_theta
            t = self.to_samples(Z[:, -1:])[:, 0]
        return self.package(
            op, p, status=status, details=details, theta=self.sample_theta,
            weights=self.sample_weights, states=states, time=t, period=period, load=load,
            raw=w, iterations=iters, residual=res, elapsed=elapsed,
            node_speeds=Z[:, self.speed_row])


def _triplet(rows: list, cols: list, vals: list, n_rows: int, n_cols: int) -> ca.DM:
    """Sparse DM from triplets, summing duplicates."""
    dense = np.zeros((n_rows, n_cols))
    np.add.at(dense, (rows, cols), vals)
    return ca.sparsify(ca.DM(dense))
