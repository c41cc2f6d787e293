"""Complex modes with the mounts' internal states (issue 15, item 4)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from mountopt.cli import main
from mountopt.description.engine import load_engine
from mountopt.model.modes import engine_modes
from mountopt.model.mount_modes import augmented_modes, dynamic_stiffness_matrix

HYD = {"piston_area": 5e-3, "compliance_upper": 8e-11, "compliance_lower": 1e-8,
       "track_inertance": 2e6, "track_resistance": 1.2e8}
PLANAR_HYD = {"mounts.model": "hydraulic", **{f"mounts.{k}": v for k, v in HYD.items()}}


def _spatial_mixed():
    e = load_engine("inline4-transverse")
    o = {"mount.engine.model_w": "hydraulic",
         **{f"mount.engine.{k}_w": v for k, v in HYD.items()},
         "mount.transmission.model_u": "maxwell", "mount.transmission.k1_u": 4e4,
         "mount.transmission.tau1_u": 2e-3}
    return e.with_values(o)


@pytest.mark.parametrize("name", ["karabulut2012", "inline4-transverse"])
def test_kelvin_voigt_augmented_modes_are_the_damped_modes(name):
    """No internal states: the augmented system is [[0, I], [-M^-1 K, -M^-1 C]], whose
    eigenvalues `mountopt modes` already reports as damped frequencies and ratios."""
    e = load_engine(name)
    m, a = engine_modes(e), augmented_modes(e)
    rows = a.table()
    assert a.n_internal == 0 and len(rows) == m.n
    assert [r["damped_frequency_hz"] for r in rows] == pytest.approx(
        np.sort(m.damped_frequencies_hz), rel=1e-10)
    by_f = np.argsort(m.damped_frequencies_hz)
    assert [r["damping_ratio"] for r in rows] == pytest.approx(
        np.asarray(m.damping_ratios)[by_f], rel=1e-9)
    assert all(r["kind"] == "block" and r["block_share"] == 1.0 for r in rows)


@pytest.mark.parametrize("which", ["planar hydraulic", "spatial hydraulic + maxwell"])
def test_augmented_eigenvalues_solve_the_frequency_dependent_problem(which):
    """Each eigenvalue lambda of the augmented system makes lambda^2 M + lambda C + K(lambda)
    singular, K(lambda) from the mounts' closed-form dynamic stiffness: the smallest
    singular value is below 1e-9 of the largest (rounding of an eigen-solve of a matrix
    with entries from 1e-3 to 1e10 and of the closed forms: ~1e-12 observed)."""
    e = load_engine().with_values(PLANAR_HYD) if which.startswith("planar") else \
        _spatial_mixed()
    a = augmented_modes(e)
    assert a.n_internal > 0
    lams = a.eigenvalues
    assert np.all(lams.real < 0)  # every mode decays: the mounts are passive
    for lam in lams:
        s = np.linalg.svd(dynamic_stiffness_matrix(e, lam), compute_uv=False)
        assert s[-1] < 1e-9 * s[0], lam
    # there is the fluid mode of each hydromount: a mostly-internal complex pair
    assert any(r["kind"] == "mount" for r in a.table())


def test_modes_command_reports_the_complex_modes():
    args = ["modes", *[f"--set={k}={v}" for k, v in PLANAR_HYD.items()]]
    out = CliRunner().invoke(main, args)
    assert out.exit_code == 0, out.output
    assert "complex modes with the mounts' internal states" in out.stdout
    js = CliRunner().invoke(main, [*args, "--json"])
    data = json.loads(js.stdout)
    rows = data["augmented_modes"]["oscillatory"]
    assert rows and {"damped_frequency_hz", "damping_ratio", "block_share"} <= set(rows[0])
    plain = json.loads(CliRunner().invoke(main, ["modes", "--json"]).stdout)
    assert "augmented_modes" not in plain


def test_static_load_is_carried_at_the_static_rates():
    """`mountopt static` with a hydromount: the block settles on the static rates K(0)
    (k + A_p^2/(C_1 + C_2) for the hydraulic direction) and the mount forces reported
    balance the weight (to rounding of the 6 x 6 solve)."""
    from mountopt.model.spatial.static import G0, LoadCase, static_cases

    e = _spatial_mixed()
    (res,) = static_cases(e, [LoadCase("gravity")])
    total = sum(m["force_N"] for m in res.mounts.values())
    weight = engine_modes(e).mass * G0
    assert total[2] == pytest.approx(weight, rel=1e-10)
    assert np.abs(total[:2]).max() < 1e-9 * weight
