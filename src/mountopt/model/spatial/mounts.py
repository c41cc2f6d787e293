"""Mounts of the spatial model: linear spring-dampers between a block point and the
ground, with three principal rates along their own local axes.

A mount at block point ``r`` (engine frame, at rest) sees the linearised displacement
``d = t + rho x r`` (``t`` translation of the frame origin, ``rho`` the block's small
rotation, :func:`~.frame.small_rotation_displacement`). Its local axes are the columns
of ``A = Rz(rz) Ry(ry) Rx(rx)``; the force **of the mount on the block** is, in global
components, ``F = -A (K_loc A^T d + C_loc A^T d')`` with ``K_loc = diag(k_u, k_v, k_w)``,
``C_loc`` likewise. Springs enter the equations through their potential, dampers
through Rayleigh's dissipation function, so energy is exact for the linear mount.
"""

from __future__ import annotations

import casadi as ca

from mountopt.model.spatial.frame import Expr, rotation, small_rotation_displacement
from mountopt.model.spatial.layout import MountSpec


def mount_axes(m: MountSpec) -> Expr:
    """3 x 3 matrix whose columns are the mount's local axes u, v, w (engine frame)."""
    return rotation(*m.angles)


def deflection(m: MountSpec, t: Expr, rho: Expr) -> Expr:
    """Global displacement (m) of the mount's block point, linearised."""
    return small_rotation_displacement(t, rho, ca.vertcat(*m.point))


def local(m: MountSpec, v: Expr) -> Expr:
    """Local (u, v, w) components of a global vector ``v``."""
    return mount_axes(m).T @ v


def force(m: MountSpec, t: Expr, rho: Expr, t_dot: Expr, rho_dot: Expr,
          far: Expr | None = None, far_dot: Expr | None = None) -> Expr:
    """Force (N) of the mount on the block, global components; ``far``, ``far_dot``:
    the displacement and velocity of the receiver point it sits on (None: ground)."""
    A = mount_axes(m)
    d, v = deflection(m, t, rho), deflection(m, t_dot, rho_dot)
    if far is not None:
        d, v = d - far, v - far_dot
    d_loc = A.T @ d
    v_loc = A.T @ v
    f_loc = -ca.vertcat(*[k * d for k, d in zip(m.k, ca.vertsplit(d_loc), strict=True)]) \
        - ca.vertcat(*[c * v for c, v in zip(m.c, ca.vertsplit(v_loc), strict=True)])
    return A @ f_loc


def potential(m: MountSpec, t: Expr, rho: Expr, far: Expr | None = None) -> Expr:
    """Elastic energy (J) of the mount: ``1/2 sum k_i d_i^2`` in local components
    (``far``: the displacement of the receiver point it sits on; None: ground)."""
    d = deflection(m, t, rho)
    d_loc = mount_axes(m).T @ (d if far is None else d - far)
    return 0.5 * sum(k * d_loc[i] ** 2 for i, k in enumerate(m.k))


def dissipation(m: MountSpec, t_dot: Expr, rho_dot: Expr, far_dot: Expr | None = None
                ) -> Expr:
    """Rayleigh dissipation function (W / 2) of the mount's dampers (``far_dot``: the
    velocity of the receiver point it sits on; None: ground)."""
    v = deflection(m, t_dot, rho_dot)
    v_loc = mount_axes(m).T @ (v if far_dot is None else v - far_dot)
    return 0.5 * sum(c * v_loc[i] ** 2 for i, c in enumerate(m.c))
