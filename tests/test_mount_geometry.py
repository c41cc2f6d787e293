"""Mount A is the paper's mount A: a positive roll moves it the way eq (26) says.

Karabulut (2012) eq (26): ``y_A = y_c + (D/2) phi``, ``y_B = y_c - (D/2) phi``, with
``y_c`` positive **down** (eq 1: the piston's downward travel is
``y = R + l + y_c - cos(phi) s``) and the roll ``phi`` in the crank's sense (eqs 19-20:
the starter and the main-bearing friction act with opposite signs on crank and block).
Eq (28), ``F_A = -k_A y_A - C_A y_A'``, is the force on the block along ``y_c``.
mountopt's bounce ``y`` is up (``y = -y_c``) and its mount forces are positive up, so
in its variables the paper's equations read

    y_A(up) = y - (D/2) phi,    F_A(up) = -k_A (y - (D/2) phi) - c_A (y' - (D/2) phi'),

i.e. a positive roll lowers mount A (it sits at u = -D/2) and raises B. The expected
values below are written from these equations, not from ``model/mounts.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from mountopt.description.engine import load_engine
from mountopt.model import build_model
from mountopt.model.modal import static_deflection
from mountopt.model.mounts import mount_displacements
from mountopt.model.params import Params

FORMS = ("paper", "consistent")
K_A, K_B, C_A, C_B = 2.5e5, 6.0e5, 2000.0, 3500.0  # mount B deliberately different
D = 0.24


def paper_mount_forces(y_c, phi, y_c_dot, phi_dot):
    """Eqs (26)-(29) in the paper's variables: forces along y_c (down) on the block."""
    y_a, y_b = y_c + D / 2 * phi, y_c - D / 2 * phi
    v_a, v_b = y_c_dot + D / 2 * phi_dot, y_c_dot - D / 2 * phi_dot
    return -K_A * y_a - C_A * v_a, -K_B * y_b - C_B * v_b


def test_positive_roll_lowers_mount_a():
    """The displacement function alone: +roll moves A down and B up, bounce both."""
    y_a, y_b = mount_displacements(0.0, 0.01, D)
    assert y_a == pytest.approx(-D / 2 * 0.01, rel=1e-15) and y_a < 0
    assert y_b == pytest.approx(+D / 2 * 0.01, rel=1e-15)
    assert mount_displacements(1e-3, 0.0, D) == (1e-3, 1e-3)
    # Rigid-body check: the block point at u = -D/2 (block axes e_u = (cos phi,
    # sin phi), docs/model.md) rises by -(D/2) sin(phi): the linearisation's value.
    phi = 1e-4
    assert mount_displacements(0.0, phi, D)[0] == pytest.approx(-D / 2 * np.sin(phi),
                                                               rel=1e-8)


@pytest.mark.parametrize("form", FORMS)
def test_model_mount_forces_are_the_papers_eqs_26_to_29(form):
    """The built model's outputs ``mount_a_force_N`` / ``mount_b_force_N`` at random
    states equal the paper's eqs (26)-(29) with y_c = -y and the force sign flipped,
    with mount B's own k_b, c_b: k_b lands on the paper's B. Exact up to round-off."""
    eng = load_engine(None, {"model.formulation": form, "mounts.k": K_A, "mounts.c": C_A,
                             "mounts.k_b": K_B, "mounts.c_b": C_B, "mounts.spacing": D})
    m = build_model(eng)
    rng = np.random.default_rng(7)
    ia, ib = m.output_names.index("mount_a_force_N"), m.output_names.index(
        "mount_b_force_N")
    for _ in range(10):
        x = np.array([rng.uniform(0, 4 * np.pi), rng.uniform(-0.01, 0.01),
                      rng.uniform(-1e-3, 1e-3), rng.uniform(50, 400),
                      rng.uniform(-1, 1), rng.uniform(-0.1, 0.1)])
        out = np.array(m.outputs(x, m.p0, [0.0, 0.0])).ravel()
        f_a, f_b = paper_mount_forces(-x[2], x[1], -x[5], x[4])
        assert out[ia] == pytest.approx(-f_a, rel=1e-12, abs=1e-9)
        assert out[ib] == pytest.approx(-f_b, rel=1e-12, abs=1e-9)
    # A pure positive roll compresses mount A (pushes the block up) and stretches B.
    out = np.array(m.outputs([0, 0.01, 0, 0, 0, 0], m.p0, [0, 0])).ravel()
    assert out[ia] == pytest.approx(K_A * D / 2 * 0.01, rel=1e-12) and out[ia] > 0
    assert out[ib] == pytest.approx(-K_B * D / 2 * 0.01, rel=1e-12)


def test_static_deflection_with_unequal_mounts():
    """Static roll and bounce under the load torque from the paper's mount potential.

    In the paper's variables V = k_A (y_c + D phi/2)^2 / 2 + k_B (y_c - D phi/2)^2 / 2 and
    the mounts carry the roll moment -M_Q: solve dV/d(phi, y_c) = (-M_Q, 0) by hand, then
    y = -y_c. With B stiffer, the block, leaning back (phi < 0), lifts the soft mount A
    and the crank centre rises: y_c < 0, y > 0.
    """
    eng = load_engine(None, {"mounts.k": K_A, "mounts.k_b": K_B, "mounts.spacing": D})
    m = build_model(eng)
    M_Q = 35.0
    a = D / 2
    Kpp, Kpy, Kyy = (K_A + K_B) * a**2, (K_A - K_B) * a, K_A + K_B  # d2V / d(phi, y_c)
    det = Kpp * Kyy - Kpy**2
    phi = -M_Q * Kyy / det
    y_c = M_Q * Kpy / det
    got_phi, got_y = static_deflection(Params(m.param_keys, m.p0), M_Q)
    assert float(got_phi) == pytest.approx(phi, rel=1e-12) and phi < 0
    assert float(got_y) == pytest.approx(-y_c, rel=1e-12) and float(got_y) > 0
