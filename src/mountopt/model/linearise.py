"""The model's own equations linearised about rest with the crank held to the block.

The numerical counterpart of the closed forms in :mod:`mountopt.model.modal`: built
from the formulation's residual, so comparing the two checks the equations of motion.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mountopt.model.cylinders import cylinders
from mountopt.model.gas import GasTable
from mountopt.model.params import Params
from mountopt.model.system import FORMULATIONS, EngineModel


def held_crank_state_matrix(model: EngineModel, params: np.ndarray | None = None
                            ) -> np.ndarray:
    """State matrix of the block coordinates (phi, y[, x]) and their rates about rest,
    crank held (theta = theta' = theta'' = 0), gas and load as in the engine at rest.

    Holding the crank is a constraint with gradient e_theta: its reaction enters only
    the crank equation, so the other rows of the residual, with qdd[0] = 0 imposed and
    solved for the block accelerations, are the held-crank dynamics. This holds for the
    Lagrangian residual and is how the paper's simultaneous equations (19), (20), (23)
    reduce when (19) is replaced by theta'' = 0.
    """
    n = model.n_q
    P = Params(model.param_keys, ca.SX.sym("p", len(model.param_keys)))
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    cyls = cylinders(q[0], qd[0], qdd[0], P, GasTable.from_engine(model.engine))
    equations = FORMULATIONS[model.engine.model.formulation]
    res, _, _ = equations(q, qd, qdd, [ca.SX(0), ca.SX(0)], cyls, P, ca.SX(0), ca.SX(0))
    held = ca.substitute(res[1:], ca.vertcat(q[0], qd[0], qdd[0]), ca.DM.zeros(3))
    J = ca.jacobian(held, qdd[1:])
    acc = -ca.solve(J, ca.substitute(held, qdd[1:], ca.DM.zeros(n - 1)))
    A = ca.jacobian(ca.vertcat(qd[1:], acc), ca.vertcat(q[1:], qd[1:]))
    p = model.p0 if params is None else params
    return np.array(ca.Function("A", [q, qd, P.vector], [A])(0, 0, p))
