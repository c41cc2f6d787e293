"""The two engine mounts A and B as springs and dampers (paper eqs 26-29).

Mount A sits at block coordinate ``u = -D/2`` and B at ``u = +D/2`` (front view, the
crank turning counter-clockwise): a positive roll (the crank's sense) lowers A and
raises B. That is the paper's labelling: its eq (26), ``y_A = y_c + (D/2) phi``, has
``y_c`` positive *down* (eq 1) and the roll in the crank's sense (eqs 19-20), so a
positive roll moves A down. mountopt's bounce ``y`` is positive up, hence
``y_A = y - (D/2) phi`` here (docs/model.md, section 1).
"""

from __future__ import annotations

from mountopt.model.kinematics import Expr

#: Block-frame u coordinate of each mount in units of D/2.
MOUNT_SIDE = {"A": -1.0, "B": 1.0}


def mount_displacements(y: Expr, phi: Expr, D: Expr) -> tuple[Expr, Expr]:
    """Upward displacements (m) of mounts A and B: ``y -/+ (D/2) phi`` (eqs 26-27).

    The paper's downward ``y_A = y_c + (D/2) phi`` with ``y_c = -y``, sign flipped.
    """
    return y + MOUNT_SIDE["A"] * D / 2 * phi, y + MOUNT_SIDE["B"] * D / 2 * phi


def mount_forces(y: Expr, phi: Expr, y_dot: Expr, phi_dot: Expr, D: Expr,
                 k_a: Expr, c_a: Expr, k_b: Expr, c_b: Expr) -> tuple[Expr, Expr]:
    """Forces (N) of mounts A and B **on the block**, positive upward (eqs 28-29).

    ``F_A = -k_A y_A - c_A dy_A/dt``; the vehicle receives the reaction ``-F_A``. The
    paper's F_A (eq 28) is positive along its downward ``y_c``: it is ``-F_A`` here.
    """
    y_a, y_b = mount_displacements(y, phi, D)
    v_a, v_b = mount_displacements(y_dot, phi_dot, D)
    return -k_a * y_a - c_a * v_a, -k_b * y_b - c_b * v_b


def mount_moment(f_a: Expr, f_b: Expr, D: Expr) -> Expr:
    """Moment (N m, counter-clockwise) of the vertical mount forces about the crank
    centre: ``sum u_i F_i = (D/2)(F_B - F_A)``."""
    return D / 2 * (MOUNT_SIDE["A"] * f_a + MOUNT_SIDE["B"] * f_b)


def mount_potential(y: Expr, phi: Expr, D: Expr, k_a: Expr, k_b: Expr) -> Expr:
    """Elastic energy (J) stored in the two mounts."""
    y_a, y_b = mount_displacements(y, phi, D)
    return 0.5 * k_a * y_a**2 + 0.5 * k_b * y_b**2


def lateral_mount_displacement(x: Expr, phi: Expr, height: Expr) -> Expr:
    """Rightward displacement (m) of both mount points: ``x - h phi`` (small roll).

    The mounts sit ``h = mounts.height`` above the crank centre; a counter-clockwise
    roll moves a point above the centre to the left.
    """
    return x - height * phi


def lateral_mount_forces(x: Expr, phi: Expr, x_dot: Expr, phi_dot: Expr, height: Expr,
                         k_a: Expr, c_a: Expr, k_b: Expr, c_b: Expr
                         ) -> tuple[Expr, Expr]:
    """Lateral forces (N) of mounts A and B **on the block**, positive right (+X).

    ``F_Ax = -k_A,lat (x - h phi) - c_A,lat (x' - h phi')``; their moment about the
    crank centre is ``-h (F_Ax + F_Bx)`` (counter-clockwise positive).
    """
    d = lateral_mount_displacement(x, phi, height)
    v = lateral_mount_displacement(x_dot, phi_dot, height)
    return -k_a * d - c_a * v, -k_b * d - c_b * v


def lateral_mount_potential(x: Expr, phi: Expr, height: Expr, k_a: Expr, k_b: Expr) -> Expr:
    """Elastic energy (J) of the two mounts' lateral springs."""
    d = lateral_mount_displacement(x, phi, height)
    return 0.5 * (k_a + k_b) * d**2
