"""The engine frame and rotations (docs/model.md, "Spatial model", section 13.1).

Engine frame: origin on the crank axis in the plane of cylinder 1's crank throw; x
along the crank axis from cylinder 1 towards the flywheel; z up along the cylinder
axis of an upright engine; y = z x x. The crank turns positively about +x. All
functions take and return CasADi expressions (numbers work too, giving ``DM``).

Angles about +x are measured from +z: the unit vector at angle ``a`` is
``radial(a) = (0, -sin a, cos a)`` (``Rx(a) e_z``); the planar model's block axes
(u right, v up) are the spatial (y, z), so ``radial`` is the planar pin direction
``(-sin a, cos a)`` written in (y, z).
"""

from __future__ import annotations

import casadi as ca

Expr = ca.SX | ca.MX | ca.DM


def rot_x(a: Expr) -> Expr:
    """Rotation by ``a`` (rad) about +x."""
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def rot_y(a: Expr) -> Expr:
    """Rotation by ``a`` (rad) about +y."""
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def rot_z(a: Expr) -> Expr:
    """Rotation by ``a`` (rad) about +z."""
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def rotation(rx: Expr, ry: Expr, rz: Expr) -> Expr:
    """``Rz(rz) Ry(ry) Rx(rx)``: the block's attitude (and a mount's local axes, its
    columns). To first order ``I + [r]x`` with ``r = (rx, ry, rz)``."""
    return rot_z(rz) @ rot_y(ry) @ rot_x(rx)


def body_angular_velocity(r: Expr, r_dot: Expr) -> Expr:
    """Angular velocity (rad/s) in block axes of the attitude ``rotation(*r)``.

    Exact: ``omega = (rx' - rz' sin ry, ry' cos rx + rz' cos ry sin rx,
    -ry' sin rx + rz' cos ry cos rx)``. The first entry is the block's rate about its
    own crank axis, which the crankshaft's spin adds to (gyroscopic coupling).
    """
    rx, ry = r[0], r[1]
    a, b, c = r_dot[0], r_dot[1], r_dot[2]
    return ca.vertcat(a - c * ca.sin(ry),
                      b * ca.cos(rx) + c * ca.cos(ry) * ca.sin(rx),
                      -b * ca.sin(rx) + c * ca.cos(ry) * ca.cos(rx))


def radial(a: Expr) -> Expr:
    """Unit vector at angle ``a`` about +x from +z: ``(0, -sin a, cos a)``."""
    return ca.vertcat(0, -ca.sin(a), ca.cos(a))


def cylinder_axes(bank: Expr) -> tuple[Expr, Expr]:
    """(e_u, e_v) of a cylinder banked by ``bank`` about +x: e_v along the cylinder axis
    (crank to head), e_u = Rx(bank) e_y, the planar model's "right"."""
    return ca.vertcat(0, ca.cos(bank), ca.sin(bank)), radial(bank)


def cross(a: Expr, b: Expr) -> Expr:
    """a x b for 3-vectors."""
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                      a[0] * b[1] - a[1] * b[0])


def small_rotation_displacement(t: Expr, r: Expr, point: Expr) -> Expr:
    """Linearised displacement ``t + r x point`` (m) of a block point (docs: valid while
    |r| |point| stays small against the mounts' linear range, i.e. mm and mrad)."""
    return t + cross(r, point)
