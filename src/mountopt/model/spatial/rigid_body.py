"""The 6 x 6 matrices of a bare rigid body (no crank train) on mounts, from the spatial
model's own kinetic energy and mount functions: for checks that transform a whole
description (a rotated or mirrored powertrain; tests/test_spatial_modes.py)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from mountopt.model.spatial import mounts as mount_model
from mountopt.model.spatial import powertrain
from mountopt.model.spatial.layout import MountSpec


def rigid_body_matrices(mass: float, centre_of_mass, inertia, mounts: list[dict]
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, C, K) 6 x 6 about the origin of a rigid body (no crank train) on mounts,
    from the spatial model's own kinetic energy and mount functions.

    ``mounts``: dicts with ``x, y, z, k_u, k_v, k_w, c_u, c_v, c_w, rx, ry, rz``. For
    checks that transform a whole description (the crank train is fixed to the x axis
    by definition of the frame, so it cannot be rotated with it).
    """

    I = np.asarray(inertia, float)
    P = {"powertrain.mass": float(mass)}
    P.update({f"powertrain.centre_of_mass.{a}": float(v)
              for a, v in zip("xyz", centre_of_mass, strict=True)})
    for k, (i, j) in {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1),
                      "xz": (0, 2), "yz": (1, 2)}.items():
        P[f"powertrain.inertia.{k}"] = float(I[i, j])
    q, qd = ca.SX.sym("q", 7), ca.SX.sym("qd", 7)
    T = powertrain.kinetic_energy(q, qd, powertrain.described(P))
    specs = [MountSpec(str(i), tuple(m[a] for a in "xyz"), tuple(m[f"k_{a}"] for a in "uvw"),
                       tuple(m[f"c_{a}"] for a in "uvw"),
                       tuple(m.get(f"r{a}", 0.0) for a in "xyz")) for i, m in enumerate(mounts)]
    V = sum(mount_model.potential(s, q[1:4], q[4:7]) for s in specs)
    D = sum(mount_model.dissipation(s, qd[1:4], qd[4:7]) for s in specs)
    f = ca.Function("rb", [q, qd], [ca.hessian(T, qd[1:])[0], ca.hessian(D, qd[1:])[0],
                                    ca.hessian(V, q[1:])[0]])
    M, C, K = (np.array(a) for a in f(np.zeros(7), np.zeros(7)))
    return M, C, K
