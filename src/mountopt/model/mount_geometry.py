"""The mounts' geometry as numbers: each mount's local axes and the mount set's 6 x 6
stiffness about the origin (what validation, static load cases and drawings read;
the model builds its own from the same formulas, :mod:`mountopt.model.spatial.mounts`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from mountopt.description.engine import Engine


def mount_axes(rx: float, ry: float, rz: float) -> np.ndarray:
    """R = Rz(rz) Ry(ry) Rx(rx): its columns are the mount's local axes u, v, w."""
    cx, sx, cy, sy, cz, sz = (math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry),
                              math.cos(rz), math.sin(rz))
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def mount_stiffness_matrix(engine: Engine) -> np.ndarray:
    """6 x 6 stiffness (N/m, N, N m/rad) of the mounts in (t, rotation) about the origin.

    Numeric twin of the model's mount potential (:mod:`mountopt.model.spatial.mounts`),
    used only to validate the input; the model builds its own from the same formula.
    """
    K = np.zeros((6, 6))
    for m in engine.mount:
        R = mount_axes(m.rx, m.ry, m.rz)
        Kg = R @ np.diag([m.k_u, m.k_v, m.k_w]) @ R.T
        r = np.array([m.x, m.y, m.z])
        A = np.hstack([np.eye(3), -_skew(r)])  # d = t + rho x r = t - [r]x rho
        K += A.T @ Kg @ A
    return K


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
