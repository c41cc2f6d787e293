"""Damped modes matched to the undamped ones by shape (issue 26, class A).

The reference in every test is computed here: the state matrix ``[[0, I], [-M^-1 K,
-M^-1 C]]`` from the matrices ``Modes.matrices`` exposes, its roots by
``numpy.linalg.eig``, the undamped shapes by ``scipy.linalg.eigh(K, M)`` and the
mass-weighted MAC between them. Where the MACs leave no doubt (every root has one mode
it resembles most and each mode gets exactly a conjugate pair or two real roots) the
reported roots must be those; where heavy damping mixes the shapes, the reported
assignment must be the best one by brute force over every admissible assignment.

Tolerances: a root lambda_i of A moves by at most ``kappa_i ||dA||`` under a perturbation
dA (kappa_i = ||w_i|| ||v_i|| / |w_i v_i| its condition number, w_i the left
eigenvector); building A (inverse or solve) and a backward-stable eigen-solve perturb
it by a few n eps ||A||, so roots are compared to ``1e3 kappa_i eps ||A||_2`` (n = 12
and the two ways of forming M^-1 K covered with a margin of ~10).
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
import scipy.linalg
from click.testing import CliRunner

from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.model.modes import engine_modes
from mountopt.model.mount_modes import augmented_modes

EPS = np.finfo(float).eps
I4 = "inline4-transverse"
I4_MOUNTS = ("engine", "transmission", "torque_rod")
EXAMPLE = {"mount.engine.c_w": 2e4, "mount.transmission.c_w": 2e4}  # issue 26's report
SOFT = {**{f"mount.{m}.k_{a}": 0.1 * v for m, rates in (
    ("engine", (1.2e5, 1e5, 2.5e5)), ("transmission", (1.5e5, 8e4, 2e5)),
    ("torque_rod", (2e5, 1e4, 1e4))) for a, v in zip("uvw", rates, strict=True)},
    **EXAMPLE}  # a tenth of the built-in rates, the example's dampers

#: layouts whose MACs single out one owner per root (name, overrides, over-damped modes)
CLEAR = {
    "example c_w 2e4": (I4, EXAMPLE, 2),
    "soft mounts": (I4, SOFT, 2),
    "mount far out": (I4, {"mount.engine.x": -4.7, "mount.engine.c_w": 2e4}, 1),
    "torque rod 5 m out": (I4, {"mount.torque_rod.x": 5.0}, 0),
    "planar c 1e5": ("karabulut2012", {"mounts.c": 1e5}, 2),
    "planar lateral c 1e5": ("karabulut2012", {"mounts.c": 1e5, "model.lateral": True,
                                               "model.formulation": "consistent"}, 2),
    "paper spatial c_w 1e5": ("karabulut2012-spatial", {
        f"mount.{m}.c_w": 1e5 for m in ("A_front", "A_rear", "B_front", "B_rear")}, 3),
    "built-in": (I4, {}, 0),
}
#: layouts where damping mixes the shapes (MAC ~0.5): the optimum by brute force
MIXED = {
    "c_w 1e5 on every mount": (I4, {f"mount.{m}.c_w": 1e5 for m in I4_MOUNTS}),
    "planar c 1e5, k_b soft": ("karabulut2012", {"mounts.c": 1e5, "mounts.k_b": 5e4}),
}


def reference(modes):
    """(roots, tolerance per root, MAC (mode, root)) computed here from the matrices."""
    M, C, K = (np.asarray(modes.matrices[k], float) for k in "MCK")
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)  # rows: left eigenvectors with w_i v_i = 1
    kappa = np.linalg.norm(W, axis=1) * np.linalg.norm(V, axis=0)
    tol = 1e3 * kappa * EPS * np.linalg.norm(A, 2)
    w2, phi = scipy.linalg.eigh(K, M)
    assert np.allclose(np.sqrt(w2) / (2 * np.pi), modes.frequencies_hz, rtol=1e-9)
    X = V[:n]
    num = np.abs(phi.T @ M @ X) ** 2
    den = np.outer(np.einsum("ij,ij->j", phi, M @ phi),
                   np.einsum("ij,ij->j", X.conj(), M @ X).real)
    return lam, tol, num / den


def reported_roots(modes, j):
    r = modes.roots_per_s[j]
    return r if not modes.overdamped[j] else r.real.astype(complex)


def assert_same_roots(got, want, tol):
    """Two roots each, as multisets, within the reference tolerance."""
    for g in got:
        k = int(np.argmin(np.abs(want - g)))
        assert abs(want[k] - g) <= tol[k], (got, want, tol)
        want, tol = np.delete(want, k), np.delete(tol, k)


def check_consistent(modes, lam, tol):
    """Per mode: a conjugate pair (damped frequency Im/2pi, ratio -Re/|lambda| < 1) or two
    real roots (no damped frequency, ratio -(l1 + l2)/(2 sqrt(l1 l2)) >= 1); together the
    2n roots of the direct solve, each once."""
    used = np.zeros(len(lam), bool)
    for j in range(modes.n):
        r = modes.roots_per_s[j]
        if modes.overdamped[j]:
            assert np.all(r.imag == 0) and math.isnan(modes.damped_frequencies_hz[j])
            l1, l2 = r.real
            assert l1 < 0 and l2 < 0
            assert modes.damping_ratios[j] == pytest.approx(
                -(l1 + l2) / (2 * math.sqrt(l1 * l2)), rel=1e-12)
            assert modes.damping_ratios[j] >= 1 - 1e-12  # (|l1| + |l2|)/2 >= sqrt(l1 l2)
        else:
            assert r[0] == r[1].conjugate() and r[0].imag > 0
            assert modes.damped_frequencies_hz[j] == r[0].imag / (2 * np.pi)
            assert modes.damping_ratios[j] == pytest.approx(-r[0].real / abs(r[0]),
                                                            rel=1e-12)
            assert 0 <= modes.damping_ratios[j] < 1
        for g in reported_roots(modes, j):
            free = np.flatnonzero(~used)
            k = free[int(np.argmin(np.abs(lam[free] - g)))]
            assert abs(lam[k] - g) <= tol[k], (j, g, lam[k], tol[k])
            used[k] = True
    assert used.all()


@pytest.mark.parametrize("case", list(CLEAR))
def test_damped_roots_are_the_ones_whose_shape_matches(case):
    """Each root goes to the mode it resembles most (largest MAC over the modes, computed
    here); the reported roots are exactly those, over-damped modes included."""
    name, overrides, n_over = CLEAR[case]
    modes = engine_modes(load_engine(name, overrides))
    lam, tol, mac = reference(modes)
    owner = np.argmax(mac, axis=0)
    assert np.bincount(owner, minlength=modes.n).tolist() == [2] * modes.n, mac
    check_consistent(modes, lam, tol)
    for j in range(modes.n):
        mine = lam[owner == j]
        real = np.all(np.abs(mine.imag) <= tol[owner == j])
        assert bool(modes.overdamped[j]) == bool(real), (j, mine)
        assert_same_roots(reported_roots(modes, j), mine, tol[owner == j])
    assert int(modes.overdamped.sum()) == n_over
    print(case, "damped (Hz):", modes.damped_frequencies_hz, "MAC:", modes.damped_shape_mac)


def _best_by_brute_force(mac, lam, tol):
    """The largest summed MAC over every admissible assignment (a mode takes a conjugate
    pair, scored by its MAC, or two real roots, scored by their mean MAC)."""
    n = mac.shape[0]
    real = [i for i in range(len(lam)) if abs(lam[i].imag) <= tol[i]]
    pairs = [i for i in range(len(lam)) if lam[i].imag > tol[i]]
    k = n - len(pairs)
    assert len(real) == 2 * k
    best = -1.0
    for od in itertools.combinations(range(n), k):
        osc = [j for j in range(n) if j not in od]
        s_osc = max((sum(mac[j, i] for j, i in zip(osc, perm, strict=True))
                     for perm in itertools.permutations(pairs)), default=0.0)
        s_od = 0.0
        if k:
            s_od = max(sum(0.5 * (mac[j, perm[2 * a]] + mac[j, perm[2 * a + 1]])
                           for a, j in enumerate(od))
                       for perm in itertools.permutations(real))
        best = max(best, s_osc + s_od)
    return best


@pytest.mark.parametrize("case", list(MIXED))
def test_heavily_damped_assignment_is_the_best_one(case):
    """Heavy damping mixes the shapes (some root resembles two modes about equally): the
    reported assignment is admissible, uses every root once and has the largest summed
    MAC of all admissible ones (to 1e-9: sums of six MACs, each from dot products of
    unit-scale vectors)."""
    name, overrides = MIXED[case]
    modes = engine_modes(load_engine(name, overrides))
    lam, tol, mac = reference(modes)
    check_consistent(modes, lam, tol)
    score = 0.0
    for j in range(modes.n):
        cols = [int(np.argmin(np.abs(lam - g))) for g in reported_roots(modes, j)]
        score += mac[j, cols[0]] if not modes.overdamped[j] else 0.5 * mac[j, cols].sum()
    best = _best_by_brute_force(mac, lam, tol)
    print(case, "summed MAC", score, "best", best, "over-damped", modes.overdamped)
    assert score >= best - 1e-9
    assert modes.overdamped.any()


@pytest.mark.parametrize("name", ["karabulut2012", "karabulut2012-spatial", I4])
def test_lightly_damped_builtins_damped_close_to_undamped(name):
    """The built-in engines (zeta 0.05..0.34): |f_d - f| <= zeta^2 f for every mode. With
    classical damping f_d = f sqrt(1 - zeta^2), so f - f_d lies in [zeta^2/2, zeta^2] f;
    the coupling by non-proportional damping is of second order too and, with these
    modes apart, smaller: a root matched to the wrong mode misses by far more (the
    nearest modes of inline4-transverse are 6 % apart, zeta^2 < 1 %)."""
    modes = engine_modes(load_engine(name))
    assert not modes.overdamped.any()
    f, fd, z = modes.frequencies_hz, modes.damped_frequencies_hz, modes.damping_ratios
    rel = np.abs(fd - f) / f
    print(name, "relative shift", rel, "zeta^2", z**2)
    assert np.all(rel <= z**2)
    assert np.all(modes.damped_shape_mac > 0.99)


def test_kelvin_voigt_overdamped_roots_in_the_augmented_modes_are_block_roots():
    """With Kelvin-Voigt mounts the augmented system is the state matrix itself: its real
    roots are the over-damped modes' roots, labelled "block" (not a mount's relaxation)."""
    e = load_engine(I4, EXAMPLE)
    modes, aug = engine_modes(e), augmented_modes(e)
    relax = aug.relaxation_table()
    want = np.sort(np.concatenate([modes.roots_per_s[j].real for j in range(modes.n)
                                   if modes.overdamped[j]]))
    got = np.sort([r["root_per_s"] for r in relax])
    assert got == pytest.approx(want, rel=1e-9)
    assert all(r["kind"] == "block" for r in relax)
    assert aug.to_dict()["relaxation_time_constants_s"] == pytest.approx(
        [-1 / r for r in [r["root_per_s"] for r in relax]], rel=1e-15)


def test_maxwell_branch_relaxation_is_a_mount_root():
    """A Maxwell branch (k1 = 4e4 N/m, tau1 = 2 ms) on a stiff direction of a mount relaxes
    near -1/tau1 with almost nothing of the block in its eigenvector: "mount"."""
    e = load_engine(I4, {"mount.transmission.model_u": "maxwell",
                         "mount.transmission.k1_u": 4e4, "mount.transmission.tau1_u": 2e-3})
    relax = augmented_modes(e).relaxation_table()
    near = [r for r in relax if abs(r["time_constant_s"] - 2e-3) < 0.2e-3]
    assert len(near) == 1 and near[0]["kind"] == "mount", relax


def test_cli_reports_overdamped_modes_explicitly(tmp_path):
    """The example of issue 26 on every output: text ``overdamp`` and the real roots,
    JSON null damped frequency with ``overdamped`` and ``real_roots_per_s``, CSV column
    ``overdamped`` with the roots and an empty damped frequency; the numbers are the
    library's, which the tests above check."""
    modes = engine_modes(load_engine(I4, EXAMPLE))
    over = [j for j in range(modes.n) if modes.overdamped[j]]
    assert len(over) == 2
    sets = [a for k, v in EXAMPLE.items() for a in ("--set", f"{k}={v}")]
    csv = tmp_path / "modes.csv"
    runner = CliRunner()
    text = runner.invoke(main, ["modes", "--engine", I4, *sets])
    assert text.exit_code == 0, text.output
    row = next(line for line in text.stdout.splitlines() if line.startswith("damped (Hz)"))
    cells = row[22:]
    cols = [cells[9 * j:9 * (j + 1)].strip() for j in range(modes.n)]
    for j in range(modes.n):
        if j in over:
            assert cols[j] == "overdamp"
            r1, r2 = modes.roots_per_s[j].real
            assert f"mode {j + 1} over-damped (no damped frequency): real roots {r1:.4g} " \
                   f"and {r2:.4g} 1/s" in text.stdout
        else:
            assert float(cols[j]) == pytest.approx(modes.damped_frequencies_hz[j], abs=5e-4)
    js = runner.invoke(main, ["modes", "--engine", I4, *sets, "--json", "--out", str(csv)])
    assert js.exit_code == 0, js.output
    doc = json.loads(js.stdout)
    assert doc["overdamped"] == [j in over for j in range(modes.n)]
    for j in range(modes.n):
        if j in over:
            assert doc["damped_frequencies_hz"][j] is None
            assert doc["real_roots_per_s"][j] == pytest.approx(
                list(modes.roots_per_s[j].real), rel=1e-15)
            assert doc["damping_ratios"][j] > 1
        else:
            assert doc["real_roots_per_s"][j] is None
            assert doc["damped_frequencies_hz"][j] == pytest.approx(
                modes.damped_frequencies_hz[j], rel=1e-15)
    import pandas as pd

    table = pd.read_csv(csv)
    assert table["overdamped"].tolist() == [j in over for j in range(modes.n)]
    assert table["damped_frequency_hz"].isna().tolist() == [j in over for j in range(modes.n)]
    for j in over:
        assert [table["root_1_real_per_s"][j], table["root_2_real_per_s"][j]] == \
            pytest.approx(list(modes.roots_per_s[j].real), rel=1e-12)
        assert table["root_imag_per_s"][j] == 0
